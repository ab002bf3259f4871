"""Where a walk's references, phase timing and posture references come from.

* :func:`plan_from_trial`: a measured trial -- per-step references (step length at each heel
  strike, COM velocity at each double-support end), phase durations from the GRF events,
  and the constant posture references: the HAT's pitch (its mean over the trial) and the
  stance knee's angle (its mean over the first single support).
* :func:`default_plan`: no data at all -- the embedded gait of
  ``pygait/resources/default_gait.json`` (written by ``tools/make_default_gait.py`` from
  subject01's first single support: joint angles and rates, base velocity, phase durations,
  references).

What the controller is told depends on the prior (:data:`PRIORS`): with ``"effort"`` (the
default, predictive) only those; with ``"measured"`` also the trial's active moments of its
first single and double support (the regularisation's target and first guess,
:func:`nominal_from_trial`) and its stance knee's angle over the first single support (the
knee loop's reference), for tracking-style studies.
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

__all__ = ["plan_from_trial", "default_plan", "DEFAULT_GAIT", "PRIORS", "controller_inputs"]

#: What the MPCs' regularisation pulls towards: zero moments (``"effort"``, predictive) or
#: the trial's measured active moments (``"measured"``).
PRIORS = ("effort", "measured")


def controller_inputs(prior: str, from_standing: bool = False) -> list[str]:
    """What a walk's controller is given under ``prior`` (the walk JSON's
    ``controller_inputs``); a walk ``from_standing`` starts from a standing posture computed
    from the subject, not from the plan's initial state."""
    inputs = ["subject", "passive_parameters", "initial_state", "step_length", "com_velocity",
              "phase_durations", "posture_references"]
    if from_standing:
        inputs.remove("initial_state")
    if prior == "measured":
        inputs += ["measured_moments", "measured_stance_knee"]
    return inputs


def _check_prior(prior: str) -> None:
    if prior not in PRIORS:
        from pygait.core.errors import InputError

        raise InputError(f"prior must be one of {', '.join(PRIORS)}, got {prior!r}")

DEFAULT_GAIT = "default_gait.json"
#: Points of the habitual stance-knee pattern over a single support.
KNEE_PATTERN_POINTS = 41


def plan_from_trial(trial: Trial, human: HumanModel, params: PlantParameters | None = None,
                    prior: str = "effort") -> GaitPlan:
    """The gait plan of a trial, starting at its first complete single support.

    With ``prior="measured"`` the plan also carries the trial's active moments (``params``,
    default Table 2.3, set the passive moments subtracted from the measured ones,
    :func:`nominal_from_trial`) and its stance knee's angle over the first single support.
    """
    _check_prior(prior)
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
    measured = {}
    if prior == "measured":
        from pygait.plant.parameters import table_2_3

        measured = {"nominal": nominal_from_trial(trial, human, params or table_2_3()),
                    "knee_pattern": tuple(float(trial.state_at(t)[0][knee_col]) for t in
                                          np.linspace(s0.start, s0.end, KNEE_PATTERN_POINTS))}
    return GaitPlan(step_length=tuple(lengths), com_velocity=tuple(velocities),
                    ssp_duration=tuple(p.duration for p in ssp),
                    dsp_duration=tuple(p.duration for p in dsp),
                    first_stance=s0.stance_side, hat_reference=tilt,
                    knee_reference=max(knee, 0.0), source=f"trial {trial.name}", **measured)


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


def default_plan(subject=None, prior: str = "effort") -> tuple[GaitPlan, dict, dict]:
    """The embedded gait, for ``subject``: ``(plan, coordinates, rates)`` at the first single
    support.

    The gait is one dimensionless gait (Froude similarity): for a subject of leg length
    ``L`` against the recorded subject's ``L0`` (``leg_length`` in the resource), lengths
    scale with ``L / L0``, velocities with ``sqrt(L / L0)``, durations with ``sqrt(L0 /
    L)`` and angular rates with ``sqrt(L0 / L)``; joint angles are the same. With
    ``prior="measured"`` the plan also carries the recorded active moments (stored per kg,
    scaled with the subject's mass) and stance-knee angle.

    Parameters
    ----------
    subject : pygait.subject.anthropometry.Subject, optional
        The walker (default: the recorded subject's own leg length and mass).
    prior : str
        :data:`PRIORS`.
    """
    _check_prior(prior)
    text = (Path(__file__).resolve().parents[1] / "resources" / DEFAULT_GAIT).read_text()
    data = json.loads(text)
    mass = data["mass"] if subject is None else float(subject.mass)
    scale = 1.0 if subject is None else float(subject.leg_length) / float(data["leg_length"])
    speed, tempo = math.sqrt(scale), 1.0 / math.sqrt(scale)
    measured = {}
    if prior == "measured":
        measured = {"nominal": {kind: np.asarray(data["nominal_per_kg"][kind]) * mass
                                for kind in ("ssp", "dsp")},
                    "knee_pattern": tuple(math.radians(k) for k in data["knee_pattern_deg"])}
    plan = GaitPlan(step_length=(data["step_length"] * scale,),
                    com_velocity=(data["com_velocity"] * speed,),
                    ssp_duration=(data["ssp_duration"] * tempo,),
                    dsp_duration=(data["dsp_duration"] * tempo,),
                    first_stance=data["first_stance"],
                    hat_reference=math.radians(data["hat_reference_deg"]),
                    knee_reference=math.radians(data["knee_reference_deg"]),
                    source=f"default ({data['source']})", **measured)
    rates = {name: value * (speed if name in ("pelvis_tx", "pelvis_ty") else tempo)
             for name, value in data["rates"].items()}
    return plan, data["coordinates"], rates
