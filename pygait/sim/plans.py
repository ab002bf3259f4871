"""Where a walk's references, phase timing and initial state come from.

* :func:`plan_from_trial`: a measured trial -- per-step references (step length at each heel
  strike, COM velocity at each double-support end), phase durations from the GRF events,
  HAT and stance-knee PD references from the measured posture, and the measured state at
  the start of the first single support (floor height matched to the contact model).
* :func:`default_plan`: no data at all -- the embedded gait of
  ``pygait/resources/default_gait.json`` (written by ``tools/make_default_gait.py`` from
  subject01's first single support: joint angles and rates, base velocity, phase durations,
  references), placed on the ground for any subject.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from pygait.control.plan import GaitPlan
from pygait.core.coordinates import COORDINATES
from pygait.data.trial import Trial
from pygait.model import HumanModel
from pygait.plant.parameters import PlantParameters
from pygait.sim.references import com_velocity_at, step_lengths

__all__ = ["plan_from_trial", "default_plan", "DEFAULT_GAIT"]

DEFAULT_GAIT = "default_gait.json"
#: Points of the habitual stance-knee pattern over a single support.
KNEE_PATTERN_POINTS = 41


def plan_from_trial(trial: Trial, human: HumanModel, params: PlantParameters | None = None
                    ) -> GaitPlan:
    """The gait plan of a trial, starting at its first complete single support.

    ``params`` (default Table 2.3) set the passive moments subtracted from the measured
    moments for the nominal patterns (:func:`nominal_from_trial`).
    """
    from pygait.plant.parameters import table_2_3

    nominal = nominal_from_trial(trial, human, params or table_2_3())
    phases = trial.phases()
    first = next((i for i, p in enumerate(phases) if p.kind == "ssp"), None)
    if first is None:
        raise ValueError(f"{trial.name}: no single support found")
    phases = phases[first:]
    ssp = [p for p in phases if p.kind == "ssp"]
    dsp = [p for p in phases if p.kind == "dsp"]
    strikes = step_lengths(trial, human)
    lengths = []
    for p in ssp:
        # the heel strike that ends this single support
        match = [m for m in strikes if abs(m.time - p.end) < 1e-6]
        if match:
            lengths.append(match[0].step_length)
    velocities = [com_velocity_at(trial, human, p.end) for p in dsp]
    if not lengths or not velocities:
        raise ValueError(f"{trial.name}: needs at least one single support followed by a "
                         "double support")
    s0 = ssp[0]
    mask = (trial.time >= s0.start) & (trial.time <= s0.end)
    tilt = float(np.mean(trial.coordinates[:, COORDINATES.index("pelvis_tilt")]))
    knee_col = COORDINATES.index(f"knee_angle_{s0.stance_side[0]}")
    knee = float(np.mean(trial.coordinates[mask, knee_col]))
    pattern = tuple(float(trial.state_at(t)[0][knee_col])
                    for t in np.linspace(s0.start, s0.end, KNEE_PATTERN_POINTS))
    return GaitPlan(step_length=tuple(lengths), com_velocity=tuple(velocities),
                    ssp_duration=tuple(p.duration for p in ssp),
                    dsp_duration=tuple(p.duration for p in dsp),
                    first_stance=s0.stance_side, hat_reference=tilt,
                    knee_reference=max(knee, 0.0), knee_pattern=pattern,
                    source=f"trial {trial.name}",
                    nominal=nominal)


def nominal_from_trial(trial: Trial, human: HumanModel, params: PlantParameters) -> dict:
    """Measured *active* moments (inverse dynamics minus the plant's passive moments) of the
    trial's first single and double support, in the controllers' joint order, at 120 Hz."""
    from pygait.internal.common import MPC_SAMPLE
    from pygait.model import ACTUATED_JOINTS
    from pygait.plant.dynamics import Plant

    plant = Plant(human, params)
    ssp, dsp = trial.first_ssp_dsp()
    out = {}
    for phase, names in (
            (ssp, ("ankle_angle_{st}", "hip_flexion_{sw}", "knee_angle_{sw}",
                   "ankle_angle_{sw}")),
            (dsp, ("ankle_angle_{st}", "knee_angle_{st}", "knee_angle_{sw}",
                   "ankle_angle_{sw}"))):
        stance = phase.stance_side if phase.kind == "ssp" else phase.trailing_side
        st, sw = stance[0], ("l" if stance == "right" else "r")
        cols = [ACTUATED_JOINTS.index(n.format(st=st, sw=sw)) for n in names]
        rows = []
        for t in np.arange(phase.start, phase.end, MPC_SAMPLE):
            q, v = (human.from_coordinates(x) for x in trial.state_at(t))
            active = trial.moments_at(t)[3:] - plant.passive_torque(q, v)
            rows.append(active[cols])
        out[phase.kind] = np.array(rows)
    return out


def default_plan(mass: float | None = None) -> tuple[GaitPlan, dict, dict]:
    """The embedded gait: ``(plan, coordinates, rates)`` at the first single support.

    ``mass`` (kg) scales the nominal moment patterns (stored per kg); default: the mass of
    the subject they were measured on.
    """
    text = (Path(__file__).resolve().parents[1] / "resources" / DEFAULT_GAIT).read_text()
    data = json.loads(text)
    mass = data["mass"] if mass is None else float(mass)
    nominal = {kind: np.asarray(data["nominal_per_kg"][kind]) * mass
               for kind in ("ssp", "dsp")}
    plan = GaitPlan(step_length=(data["step_length"],), com_velocity=(data["com_velocity"],),
                    ssp_duration=(data["ssp_duration"],), dsp_duration=(data["dsp_duration"],),
                    first_stance=data["first_stance"],
                    hat_reference=math.radians(data["hat_reference_deg"]),
                    knee_reference=math.radians(data["knee_reference_deg"]),
                    knee_pattern=tuple(math.radians(k)
                                       for k in data.get("knee_pattern_deg", ())),
                    source=f"default ({data['source']})", nominal=nominal)
    return plan, data["coordinates"], data["rates"]
