"""Open-loop validation of the plant against a measured trial (Sec. 2.3, Table 2.4).

The plant starts from the measured state at the start of a single support phase (SSP),
is driven by the measured inverse-dynamics moments of the six joints (linear interpolation
in time, applied as produced moments: no torque-velocity factor; the three base DOFs are
unactuated) and runs through the double support phase (DSP)
that follows, in one continuous simulation. Its joint angles are compared with the measured
ones per joint *role* (Table 2.4): in the SSP ``stance`` is the supporting leg and ``swing``
the other; in the DSP ``stance`` is the trailing leg (the SSP's stance leg, pushing off) and
``swing`` the leading leg.

Measured reference
    The measured angles and the initial state come from :meth:`Trial.state_at` (the 6 Hz
    zero-phase low-pass of the trial's ID setup, then a cubic spline), i.e. the same signal
    the inverse-dynamics moments were computed from; the initial velocities are that spline's
    derivative. Errors are evaluated on a uniform 120 Hz grid over each phase (phase
    boundaries included).

Floor height
    The trial's kinematics place the subject's foot points (heel = calcaneus origin, toe =
    MTP joint, from the scaled ``.osim``) some centimetres above the plant's ground ``z = 0``
    (for subject01 the stance points sit about 4.3 cm up). :func:`floor_offset` lowers
    ``pelvis_ty`` so that, at the start pose, the contact springs of the feet that are
    measured in contact carry the measured vertical GRF statically: the offset ``d`` solves
    ``sum_i Kz_i max(0, -(z_i + d)) = Fz_measured(t0)``. So the offset is the measured floor
    height plus the static spring penetration, and it depends (slightly) on ``Kz``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from pygait.core.coordinates import COORDINATES
from pygait.core.errors import DataError
from pygait.core.sides import JOINTS, LETTER, ROLE_JOINTS
from pygait.data import Phase, Trial
from pygait.model import ACTUATED_JOINTS, FOOT_POINTS, HumanModel
from pygait.plant.dynamics import Plant
from pygait.plant.integrator import Simulator, Trajectory
from pygait.plant.parameters import ParameterSets, PlantParameters
from pygait.sim.initial_state import floor_offset

__all__ = ["OpenLoopResult", "select_window", "simulate_openloop", "role_joint_indices",
           "run_openloop", "merged_rmse"]

PhaseName = Literal["ssp", "dsp", "both"]


#: Error evaluation rate (Hz): twice the kinematics' 60 Hz, so short phases get enough samples.
EVAL_RATE = 120.0
#: Recording interval of the plotted trajectory (s).
RECORD_EVERY = 1.0 / 480.0


# ---------------------------------------------------------------------- window
def select_window(trial: Trial, start: float | None = None,
                  end: float | None = None) -> tuple[Phase, Phase]:
    """The first complete SSP (starting at or after ``start``) and the DSP that follows it
    (ending at or before ``end``).

    Raises
    ------
    DataError
        If the window holds no complete SSP followed by a complete DSP.
    """
    lo = -math.inf if start is None else float(start)
    hi = math.inf if end is None else float(end)
    if lo >= hi:
        raise DataError(f"empty window: start {lo:g} s is not before end {hi:g} s")
    phases = trial.phases()
    eps = 1e-9
    for a, b in zip(phases, phases[1:], strict=False):
        if (a.kind == "ssp" and b.kind == "dsp" and abs(b.start - a.end) < eps
                and a.start >= lo - eps and b.end <= hi + eps):
            return a, b
    where = "" if start is None and end is None else f" between {lo:g} and {hi:g} s"
    raise DataError(f"{trial.name}: no complete single support followed by a double support"
                    f"{where}")


def role_joint_indices(phase: Phase, which: Literal["ssp", "dsp"]) -> dict[str, int]:
    """``{"stance_ankle": index in COORDINATES, ...}`` for a phase (roles as Table 2.4)."""
    if which == "ssp":
        sides = {"stance": phase.stance_side, "swing": phase.swing_side}
    else:
        # DSP: the trailing leg is the previous SSP's stance leg (Table 2.4's "stance")
        sides = {"stance": phase.trailing_side, "swing": phase.leading_side}
    out = {}
    for key in ROLE_JOINTS:
        role, joint = key.split("_")
        out[key] = COORDINATES.index(f"{JOINTS[joint]}_{LETTER[sides[role]]}")
    return out


# ---------------------------------------------------------------------- simulation
@dataclass
class OpenLoopResult:
    """Outcome of one open-loop run.

    Attributes
    ----------
    rmse_deg
        ``{"stance_ankle": {"ssp": x, "dsp": y}, ...}`` (phases simulated only).
    t
        Evaluation times (s), 120 Hz grid over the simulated phases.
    simulated, measured
        Angles at ``t`` (rad), ``(n, 9)`` in COORDINATES order.
    phase_of
        ``{"ssp": mask, "dsp": mask}`` boolean masks over ``t``.
    roles
        ``{"ssp": {"stance": side, "swing": side}, "dsp": {...}}``.
    floor_offset_m
        Shift applied to ``pelvis_ty`` (see :func:`floor_offset`).
    failed
        ``None``, or why the simulation stopped early (fell, blew up); samples after the stop
        hold the last simulated state in ``simulated`` (so errors stay finite).
    trajectory
        The recorded plant trajectory (for plots and GRF), Pinocchio order.
    grf
        Simulated vs measured GRF per side (see :func:`_grf_summary`).
    wall_time_s
        Wall time of the simulation.
    simulated_until
        Time (s) the simulation reached (the window end unless it failed).
    phases
        ``{"ssp": {"start": s, "end": e}, ...}`` of the simulated phases.
    """

    rmse_deg: dict
    t: np.ndarray
    simulated: np.ndarray
    measured: np.ndarray
    phase_of: dict
    roles: dict
    floor_offset_m: float
    failed: str | None
    trajectory: dict = field(repr=False)
    grf: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    simulated_until: float = 0.0
    phases: dict = field(default_factory=dict)

    @property
    def max_rmse_deg(self) -> float:
        """Largest RMSE entry (deg)."""
        return max(v for d in self.rmse_deg.values() for v in d.values())


class _MomentInput:
    """Measured joint moments, linearly interpolated (ACTUATED_JOINTS order)."""

    def __init__(self, trial: Trial) -> None:
        cols = [COORDINATES.index(name) for name in ACTUATED_JOINTS]
        self.t = trial.time
        self.m = trial.moments[:, cols]
        self.dt = np.diff(self.t)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        # one searchsorted for all six joints (np.interp per joint costs 6x the calls)
        i = int(np.clip(np.searchsorted(self.t, t) - 1, 0, self.t.size - 2))
        s = (t - self.t[i]) / self.dt[i]
        s = min(max(s, 0.0), 1.0)
        return self.m[i] + s * (self.m[i + 1] - self.m[i])


def _grid(phases: list[tuple[str, Phase]]) -> tuple[np.ndarray, dict]:
    times = []
    for _, ph in phases:
        n = max(2, int(math.ceil(ph.duration * EVAL_RATE)) + 1)
        times.append(np.linspace(ph.start, ph.end, n))
    t = np.unique(np.round(np.concatenate(times), 12))
    masks = {name: (t >= ph.start - 1e-9) & (t <= ph.end + 1e-9) for name, ph in phases}
    return t, masks


def _fell(human: HumanModel, q: np.ndarray, q0: np.ndarray) -> str | None:
    """A reason when the plant has obviously fallen (no point continuing)."""
    iy, it = human.index("pelvis_ty"), human.index("pelvis_tilt")
    if q[iy] < q0[iy] - 0.3:
        return "fell: pelvis dropped more than 0.3 m"
    if abs(q[it] - q0[it]) > math.radians(60.0):
        return "fell: pelvis tilted more than 60 deg from its start"
    return None


def simulate_openloop(trial: Trial, human: HumanModel, params: PlantParameters,
                      ssp: Phase, dsp: Phase, phase: PhaseName = "both", *,
                      max_steps: int = 200_000, record: bool = True) -> OpenLoopResult:
    """Run the plant open loop under the measured moments and compare with the measurement.

    Parameters
    ----------
    trial, human, params
        Measured trial, plant model of its subject, passive parameters.
    ssp, dsp
        A single support phase and the double support that follows it
        (:func:`select_window`).
    phase
        ``"both"``: one continuous run from the SSP start through the DSP end;
        ``"ssp"`` or ``"dsp"``: that phase alone, from its own measured start state.
    max_steps
        Integration step budget; a run that needs more (a stiff blow-up) is stopped and
        marked failed.
    record
        Keep the fine trajectory (plots, GRF); off during identification.

    Returns
    -------
    OpenLoopResult
        Failures (fall, non-finite state, step budget) are reported in ``failed``, never
        raised.
    """
    if phase not in ("ssp", "dsp", "both"):
        raise ValueError(f"phase must be 'ssp', 'dsp' or 'both', got {phase!r}")
    wall = time.perf_counter()
    run = [("ssp", ssp), ("dsp", dsp)] if phase == "both" else [(phase, ssp if phase == "ssp"
                                                                     else dsp)]
    t, masks = _grid(run)
    t0 = t[0]
    qm, vm = trial.state_at(t)  # COORDINATES order
    q0 = human.from_coordinates(qm[0])
    v0 = human.from_coordinates(vm[0])
    offset = floor_offset(human, trial, q0, t0, params)
    q0[human.index("pelvis_ty")] += offset

    # inverse-dynamics moments are what the joints produced: applied as they are, not
    # commands for the moment generators to reduce with speed
    plant = Plant(human, replace(params, torque_velocity=False))
    sim = Simulator(plant)
    torque = _MomentInput(trial)
    state = sim.initial_state(q0, v0, t0)
    traj = Trajectory() if record else None
    simulated = np.full_like(qm, np.nan)
    simulated[0] = human.to_coordinates(q0)
    failed = None
    for k in range(1, t.size):
        try:
            state = sim.advance(state, t[k] - state.t, torque, record=traj,
                                record_every=RECORD_EVERY if record else 0.0)
        except (FloatingPointError, np.linalg.LinAlgError, ValueError) as exc:
            failed = f"blew up: {exc}"
            break
        simulated[k] = human.to_coordinates(state.q)
        failed = _fell(human, state.q, q0)
        if failed is None and sim.steps > max_steps:
            failed = f"step budget of {max_steps} integration steps exceeded"
        if failed:
            break
    if failed:
        # freeze the state at the stop so the errors stay finite (and large) for the rest
        last = np.flatnonzero(np.all(np.isfinite(simulated), axis=1))[-1]
        simulated[last + 1:] = simulated[last]
    # undo the floor shift on the reported pelvis height so it compares with the data
    simulated[:, COORDINATES.index("pelvis_ty")] -= offset

    roles = {}
    rmse: dict[str, dict[str, float]] = {key: {} for key in ROLE_JOINTS}
    for name, ph in run:
        idx = role_joint_indices(ph, name)
        if name == "ssp":
            roles[name] = {"stance": ph.stance_side, "swing": ph.swing_side}
        else:
            roles[name] = {"stance": ph.trailing_side, "swing": ph.leading_side}
        m = masks[name]
        for key, j in idx.items():
            err = simulated[m, j] - qm[m, j]
            rmse[key][name] = math.degrees(math.sqrt(float(np.mean(err**2))))
    arrays = traj.arrays() if traj is not None else {}
    grf = _grf_summary(trial, arrays, run) if record and arrays.get("t", np.empty(0)).size else {}
    return OpenLoopResult(rmse_deg=rmse, t=t, simulated=simulated, measured=qm,
                          phase_of=masks, roles=roles, floor_offset_m=offset, failed=failed,
                          trajectory=arrays, grf=grf,
                          wall_time_s=time.perf_counter() - wall, simulated_until=state.t,
                          phases={name: {"start": ph.start, "end": ph.end} for name, ph in run})


def _grf_summary(trial: Trial, arrays: dict, run: list[tuple[str, Phase]]) -> dict:
    """Per side and phase: RMSE and peaks of simulated vs measured GRF (N)."""
    t = arrays["t"]
    grf = arrays["grf"]  # n x 4 x 2 (fx, fz) per contact point
    out: dict = {}
    for side, (a, b) in FOOT_POINTS.items():
        sim_fx = grf[:, a, 0] + grf[:, b, 0]
        sim_fz = grf[:, a, 1] + grf[:, b, 1]
        g = trial.grf[side]
        meas_fx = np.interp(t, g.time, g.force[:, 0])
        meas_fz = np.interp(t, g.time, g.force[:, 2])
        per = {}
        for name, ph in run:
            m = (t >= ph.start) & (t <= ph.end)
            if not m.any():
                continue
            per[name] = {
                "fx_rmse_n": float(np.sqrt(np.mean((sim_fx[m] - meas_fx[m]) ** 2))),
                "fz_rmse_n": float(np.sqrt(np.mean((sim_fz[m] - meas_fz[m]) ** 2))),
                "fz_peak_simulated_n": float(sim_fz[m].max()),
                "fz_peak_measured_n": float(meas_fz[m].max()),
                "fz_mean_simulated_n": float(sim_fz[m].mean()),
                "fz_mean_measured_n": float(meas_fz[m].mean()),
            }
        out[side] = per
    return out


def run_openloop(trial: Trial, human: HumanModel, sets: ParameterSets, ssp: Phase,
                 dsp: Phase, phase: PhaseName | Literal["each"] = "both"
                 ) -> list[OpenLoopResult]:
    """:func:`simulate_openloop` with one set (one continuous run for ``"both"``; each phase
    from its own measured start for ``"each"``, the protocol of the dissertation's Table 2.4)
    or with per-phase sets (each phase from its own measured start, with its own set).
    """
    if isinstance(sets, PlantParameters):
        if phase == "each":
            return [simulate_openloop(trial, human, sets, ssp, dsp, n) for n in ("ssp", "dsp")]
        return [simulate_openloop(trial, human, sets, ssp, dsp, phase)]
    names = ("ssp", "dsp") if phase in ("both", "each") else (phase,)
    return [simulate_openloop(trial, human, sets[n], ssp, dsp, n) for n in names]


def merged_rmse(results: list[OpenLoopResult]) -> dict:
    """``rmse_deg`` of several runs merged into one Table 2.4 dict."""
    out: dict[str, dict[str, float]] = {key: {} for key in ROLE_JOINTS}
    for r in results:
        for key, per in r.rmse_deg.items():
            out[key].update(per)
    return out
