"""The phases of a walk (Fig. 5.1), one object each: :class:`SingleSupport` and
:class:`DoubleSupport`.

Each phase has one small interface, ``run(walk)``: from the plant state ``walk`` carries, it
runs its sample loop -- measure the plant, map the state to the phase's internal model,
re-solve the phase's end-point MPC, apply its first sample with the PD loops for one sample
-- until the phase ends, and leaves the plant state, the record of every sample and its
step report in ``walk`` for the next phase. :class:`WalkRun` is that shared context; the
phase machine that strings the phases together is :meth:`pygait.sim.walker.Walker.walk`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from pygait.control.mpc import EndPointMPC, Plan
from pygait.control.pd import PDGains
from pygait.core.sides import LETTER, other_side
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.dsp_contact import contact_parameters
from pygait.internal.state_maps import plant_to_dsp, plant_to_ssp
from pygait.model import ACTUATED_JOINTS, HumanModel, foot_points
from pygait.plant.integrator import Simulator

if TYPE_CHECKING:
    from pygait.control.plan import GaitPlan
    from pygait.sim.walker import Walker

__all__ = ["WalkRun", "SingleSupport", "DoubleSupport"]

#: The velocity trigger watches the COM velocity this many times per MPC sample.
TRIGGER_SUBSAMPLES = 10


class Fell(Exception):  # noqa: N818 - an outcome
    """The plant fell (or its state became non-finite): the walk ends with status
    ``"fell"``."""


class WalkRun:
    """What a walk carries from phase to phase.

    The plant's simulator and current state, the record of every MPC sample (time, state,
    moments, ground forces, contact points), the phases and step reports so far, and the
    MPC's statistics. The phases advance the plant only through :meth:`advance` and
    :meth:`advance_to`, which check for a fall, and record each sample with :meth:`record`.

    Parameters
    ----------
    walker
        The walker whose plant, controllers and settings the phases use.
    sim
        The plant's simulator (its ``plant`` is switched by each phase).
    state
        The plant state at the start of the walk.
    plan
        The gait plan.
    progress
        ``progress(fraction, message)`` after every sample, or ``None``.
    planned
        The walk's planned duration (s), for the progress fraction.
    initial_guess
        Optional first-solve coefficients per phase kind (``{"ssp": c, "dsp": c}``).
    """

    RECORDED = ("time", "q", "v", "tau", "tau_passive", "grf", "points", "anchors",
                "phase_index")

    def __init__(self, walker: Walker, sim: Simulator, state, plan: GaitPlan,
                 progress: Callable[[float, str], None] | None, planned: float,
                 initial_guess: dict | None = None) -> None:
        self.walker = walker
        self.human: HumanModel = walker.human
        self.sim = sim
        self.state = state
        self.plan = plan
        self.progress = progress
        self.planned = planned
        self.guesses = dict(initial_guess or {})
        self.rec: dict[str, list] = {k: [] for k in self.RECORDED}
        self.phases: list[dict] = []
        self.step_reports: list[dict] = []
        self.reference: dict = {}  # the current step's references
        self.solve_ms: list[float] = []  # per MPC sample (a free end solves several NLPs)
        self.solve_ok: list[bool] = []
        self.predicted_end: list[float] = []  # per sample: the kept plan's end-point output
        self.nlp_solves = 0

    # ------------------------------------------------------------------ the plant
    def record(self, tau: np.ndarray) -> None:
        """Record the current state with the moments ``tau`` about to be applied."""
        st, rec = self.state, self.rec
        ev = self.sim.plant.evaluate(st.q, st.v, tau, st.anchors)
        rec["time"].append(st.t)
        rec["q"].append(self.human.to_coordinates(st.q))
        rec["v"].append(self.human.to_coordinates(st.v))
        rec["tau"].append(tau.copy())
        rec["tau_passive"].append(ev.tau_passive.copy())
        rec["grf"].append(np.stack([ev.fx, ev.fz], axis=1))
        rec["points"].append(ev.points.copy())
        rec["anchors"].append(st.anchors.copy())
        rec["phase_index"].append(max(len(self.phases) - 1, 0))

    def advance(self, torque: Callable, duration: float = MPC_SAMPLE) -> None:
        """Integrate the plant over ``duration`` under ``torque``; a fall raises
        :class:`Fell`."""
        try:
            new = self.sim.advance(self.state, duration, torque)
        except FloatingPointError as exc:
            raise Fell(f"plant state became non-finite ({exc})") from None
        self.walker._check_fall(new)
        self.state = new

    def advance_to(self, torque: Callable, reference: float) -> bool:
        """One sample, ended early at the first of its :data:`TRIGGER_SUBSAMPLES` at which
        the COM velocity reaches ``reference`` (the velocity trigger); ``True`` if it did."""
        for _ in range(TRIGGER_SUBSAMPLES):
            self.advance(torque, MPC_SAMPLE / TRIGGER_SUBSAMPLES)
            if self.com_velocity() >= reference:
                return True
        return False

    def vertical_load(self, points: list[int]) -> float:
        """The plant's vertical ground force (N) on the contact points ``points``
        (:data:`~pygait.model.CONTACT_POINTS` indices) in the current state."""
        st = self.state
        _, fz = self.sim.plant.contact_forces(st.q, st.v, st.anchors)
        return float(np.sum(fz[points]))

    def com_velocity(self) -> float:
        """The plant's horizontal whole-body COM velocity (m/s)."""
        return float(self.human.com(self.state.q, self.state.v)[1][0])

    def last_moments(self, joints: tuple[str, ...]) -> np.ndarray:
        """The moments last applied at the named plant joints (zero before the first
        sample): where the moment-rate bound (Eq. 5.4) starts."""
        if not self.rec["tau"]:
            return np.zeros(len(joints))
        return _gather(joints, self.rec["tau"][-1])

    # ------------------------------------------------------------------ bookkeeping
    def report(self, done: bool = False) -> None:
        """Progress after a sample. Phases may outlast their plan (a late touch-down, a
        free double-support end): 100 % only when the walk is over."""
        if self.progress is not None:
            fraction = 1.0 if done else min(0.99, self.state.t / self.planned)
            self.progress(fraction, f"t = {self.state.t:.3f} s")

    def count(self, plan: Plan, nlp_solves: int, output: str) -> None:
        """Add one MPC sample's solve to the statistics."""
        self.nlp_solves += nlp_solves
        self.solve_ms.append(plan.solve_ms)
        self.solve_ok.append(plan.ok)
        self.predicted_end.append(_finite_or_nan(plan.predicted.get(output)))

    def begin(self, phase: dict) -> None:
        """Open a phase record (``kind``, ``step``, sides); it starts now."""
        self.phases.append({**phase, "start": self.state.t})

    def end_phase(self) -> float:
        """Close the current phase now; returns its duration (s)."""
        self.phases[-1]["end"] = self.state.t
        return self.phases[-1]["end"] - self.phases[-1]["start"]


class SingleSupport:
    """One single support (Eq. 5.5): the SSP MPC drives the swing heel to the reference
    step length at touch-down; the PD loops hold the HAT (stance hip) and the stance knee.

    It ends when a swing-foot point touches the plant's ground: the heel from half its
    planned duration on, the toe from 80 % (earlier it is a scuff). Without a touch-down
    within ``WalkSettings.overrun`` x the planned duration the step is reported as not
    touched down.

    Parameters
    ----------
    walker
        The walker (plant, controllers, settings).
    step
        The step (0-based): its references and stance side come from the plan.
    """

    kind = "ssp"

    def __init__(self, walker: Walker, step: int) -> None:
        self.walker = walker
        self.step = step

    def run(self, walk: WalkRun) -> bool:
        """Run the phase from ``walk``'s state; ``True`` if the swing foot touched down.

        Appends the phase and the step's report (its step length) to ``walk``.
        """
        walker, human, s, plan = self.walker, walk.human, self.walker.settings, walk.plan
        ref = walk.reference = plan.step(self.step)
        stance, swing = ref["stance_side"], other_side(ref["stance_side"])
        walk.sim.plant = walker._plant_for("ssp", stance)
        ctrl = walker.ssp_controller(stance, plan.hat_reference)
        ctrl.reset()
        ctrl.end_limits = (walker._end_limits(ctrl, walker.dsp_controller(swing))
                           if s.moment_continuity else None)
        u_prev = walk.last_moments(ctrl.model.plant_joints)
        if "ssp" in walk.guesses:
            ctrl.warm_start(walk.guesses["ssp"])
        walk.begin({"kind": "ssp", "step": self.step, "stance_side": stance,
                    "swing_side": swing})
        n_planned = max(1, int(round(ref["ssp_duration"] / MPC_SAMPLE)))
        n_max = int(math.ceil(s.overrun * n_planned))
        swing_points, stance_points = foot_points(swing), foot_points(stance)
        # the knee reference starts at the knee the double support left and moves to its
        # target with the ramp's time constant
        knee_offset = float(walk.state.q[human.index(f"knee_angle_{LETTER[stance]}")]) \
            - plan.knee_target(0.0)

        def knee_reference(j, elapsed):
            return float(plan.knee_target(j / n_planned)) + \
                knee_offset * math.exp(-elapsed / s.knee_ramp)

        # with a COM-velocity term: the habitual velocity at the phase end, scaled with the
        # step's COM velocity reference
        target = tuple(r * ref["com_velocity"] for r in plan.ssp_end_velocity_ratio)

        def context(x, ground):
            out = ctrl.heights(x, ground)
            if s.ssp_com_velocity_weight:
                out["com_velocity_target"] = target
            return out

        touched = False
        n_end = n_planned
        for j in range(n_max):
            state = walk.state
            x = plant_to_ssp(human, state.q, state.v, stance, ctrl.model,
                             velocity=s.ssp_velocity_map).x
            ground = 0.0
            if s.ssp_ground == "plant":
                # the plant's ground in the model's frame: as high as the stance foot has
                # sunk into the penalty ground
                ground = max(0.0, -float(np.min(
                    human.contact_positions(state.q)[stance_points, 2])))
            # the plan ends at n_end, never before the next sample: the phase itself ends
            # at the plant's touch-down
            plan_, n_end, solved = _solve_sample(
                ctrl, x, j, max(n_end, j + 1), s.ssp_end == "free", (n_planned // 2, n_max),
                ref["step_length"], u_prev, "step_length", s.ssp_end_tolerance,
                lambda left, j=j: plan.prior("ssp", j, left), context=context(x, ground))
            walk.count(plan_, solved, "step_length")
            u_prev = plan_.moments[0]
            mpc = _scatter(ctrl.model.plant_joints, u_prev)
            elapsed = state.t - walk.phases[-1]["start"]
            knee_ref = knee_reference(j, elapsed)
            knee_rate = ((knee_reference(j + 1, elapsed + MPC_SAMPLE) - knee_ref)
                         / MPC_SAMPLE if s.stance_knee_rate else 0.0)
            torque = _PhaseTorque(human, s.gains, "ssp", stance, mpc, plan.hat_reference,
                                  knee_ref, hip_limit=250.0, knee_rate=knee_rate, t0=state.t)
            walk.record(torque(state.t, state.q, state.v))
            walk.advance(torque)
            walk.report()
            heel_down, toe_down = np.isfinite(walk.state.anchors[swing_points])
            # a heel strike ends the phase; a toe strike only late (else a scuff)
            if (heel_down and j + 1 >= n_planned // 2) or \
                    (toe_down and j + 1 >= int(0.8 * n_planned)):
                touched = True
                break
        duration = walk.end_phase()
        state = walk.state
        heel_sw, heel_st = swing_points[0], stance_points[0]
        points = human.contact_positions(state.q)
        heel_x = state.anchors[heel_sw] if np.isfinite(state.anchors[heel_sw]) \
            else points[heel_sw, 0]
        achieved_sl = float(heel_x - points[heel_st, 0])
        walk.step_reports.append({
            "side": stance, "step_length": _check(ref["step_length"], achieved_sl),
            "ssp_duration": {"planned": ref["ssp_duration"], "achieved": duration}})
        return touched


class DoubleSupport:
    """One double support (Eq. 5.6): the DSP MPC drives the COM velocity to its reference
    at toe-off; the PD loop holds the HAT with both hips.

    With ``WalkSettings.dsp_end = "free"`` its MPC also chooses the phase's end, within
    ``dsp_end_range`` x the planned duration; with ``dsp_end_trigger = "velocity"`` the
    phase ends inside its planned last sample, at the first tenth of it at which the COM
    velocity has reached the reference (docs/mpc.md).

    Parameters
    ----------
    walker
        The walker (plant, controllers, settings).
    step
        The step (0-based) whose single support this double support follows.
    """

    kind = "dsp"

    def __init__(self, walker: Walker, step: int) -> None:
        self.walker = walker
        self.step = step

    def run(self, walk: WalkRun) -> None:
        """Run the phase from ``walk``'s state; completes the step's report (its COM
        velocity at the end, the phase's duration)."""
        walker, human, s, plan = self.walker, walk.human, self.walker.settings, walk.plan
        ref = walk.reference = plan.step(self.step)
        stance, swing = ref["stance_side"], other_side(ref["stance_side"])
        walk.sim.plant = walker._plant_for("dsp", stance)
        dctrl = walker.dsp_controller(swing)
        dctrl.reset()
        dctrl.end_limits = (
            walker._end_limits(dctrl, walker.ssp_controller(swing, plan.hat_reference))
            if s.moment_continuity else None)
        if "dsp" in walk.guesses:
            dctrl.warm_start(walk.guesses["dsp"])
        walk.begin({"kind": "dsp", "step": self.step, "leading_side": swing,
                    "trailing_side": stance})
        n_dsp = max(1, int(round(ref["dsp_duration"] / MPC_SAMPLE)))
        # a free end moves by at most one sample per sample, within the range
        n_lo = max(1, int(round(s.dsp_end_range[0] * n_dsp)))
        n_hi = max(n_dsp, int(round(s.dsp_end_range[1] * n_dsp)))
        u_prev = walk.last_moments(dctrl.model.plant_joints)
        trigger = s.dsp_end_trigger == "velocity"
        target = ref["com_velocity"]
        # with a trailing-ankle term: the habit's angle at this double support's end
        context = ({"trailing_ankle_target": plan.trailing_ankle_target(self.step)}
                   if s.dsp_trailing_ankle_weight else None)
        trailing_points = foot_points(stance)
        ended_by = "planned"
        j = 0
        while j < n_dsp:
            # reached a sample before the planned end (a phase lasts one sample at least)
            if trigger and j > 0 and j + 1 >= n_dsp and walk.com_velocity() >= target:
                ended_by = "velocity"
                break
            if s.dsp_toe_off and j > 0 and walk.vertical_load(trailing_points) <= 0.0:
                ended_by = "toe_off"
                break
            state = walk.state
            ist = plant_to_dsp(human, state.q, state.v, swing, dctrl.model,
                               velocity=s.dsp_velocity_map)
            extra = (contact_parameters(human, state.q, state.anchors, swing,
                                        dctrl.model.trailing_foot)
                     if dctrl.free_foot else ist.p)
            plan_, n_dsp, solved = _solve_sample(
                dctrl, ist.x, j, n_dsp, s.dsp_end == "free", (n_lo, n_hi), target, u_prev,
                "com_velocity", s.dsp_end_tolerance,
                lambda left, j=j: plan.prior("dsp", j, left), extra=extra, context=context)
            walk.count(plan_, solved, "com_velocity")
            j += 1
            u_prev = plan_.moments[0]
            mpc = _scatter(dctrl.model.plant_joints, u_prev)
            torque = _PhaseTorque(human, s.gains, "dsp", stance, mpc, plan.hat_reference,
                                  plan.knee_reference, hip_limit=250.0)
            walk.record(torque(state.t, state.q, state.v))
            armed = trigger and j >= n_dsp  # the planned end's sample, or one more
            before = walk.com_velocity() if armed else 0.0
            if armed:
                reached = walk.advance_to(torque, target)
            else:
                walk.advance(torque)
                reached = False
            walk.report()
            if reached:
                ended_by = "velocity"
                break
            if armed and j == n_dsp < n_hi and walk.com_velocity() > before:
                n_dsp += 1  # short of it and still speeding up: one more sample
        duration = walk.end_phase()
        report = walk.step_reports[-1]
        report["touched_down"] = True
        report["com_velocity"] = _check(target, walk.com_velocity(), at="double_support_end")
        report["dsp_duration"] = {"planned": ref["dsp_duration"], "achieved": duration,
                                  "ended_by": ended_by}


class _PhaseTorque:
    """Plant torque input of one MPC sample: the MPC moments held, the PD loops live."""

    def __init__(self, human: HumanModel, gains: PDGains, phase: str, stance: str,
                 mpc: np.ndarray, hat_ref: float, knee_ref: float, hip_limit: float,
                 knee_rate: float = 0.0, t0: float = 0.0) -> None:
        self.base = mpc
        self.gains = gains
        self.phase = phase
        self.i_tilt = human.index("pelvis_tilt")
        self.hat_ref = hat_ref
        self.knee_ref = knee_ref
        self.knee_rate = knee_rate  # the reference moves at this rate from t0 (rad/s)
        self.t0 = t0
        self.hip_limit = hip_limit
        st, sw = LETTER[stance], LETTER[other_side(stance)]
        self.a_st_hip = ACTUATED_JOINTS.index(f"hip_flexion_{st}")
        self.a_sw_hip = ACTUATED_JOINTS.index(f"hip_flexion_{sw}")
        self.a_st_knee = ACTUATED_JOINTS.index(f"knee_angle_{st}")
        self.i_st_knee = human.index(f"knee_angle_{st}")
        kp, kd = np.zeros(6), np.zeros(6)
        if phase == "ssp":  # the stance-knee loop is a joint PD: implicit in the integrator
            kp[self.a_st_knee], kd[self.a_st_knee] = gains.knee_kp, gains.knee_kd
        self.feedback_gains = (kp, kd)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        g = self.gains
        tau = self.base.copy()
        hat = g.hat_kp * (q[self.i_tilt] - self.hat_ref) + g.hat_kd * v[self.i_tilt]
        lim = self.hip_limit
        if self.phase == "ssp":
            tau[self.a_st_hip] = min(lim, max(-lim, hat - tau[self.a_sw_hip]))
            i = self.i_st_knee
            target = self.knee_ref + self.knee_rate * (t - self.t0)
            knee = g.knee_kp * (target - q[i]) + g.knee_kd * (self.knee_rate - v[i])
            tau[self.a_st_knee] = min(lim, max(-lim, knee))
        else:
            half = min(lim, max(-lim, 0.5 * hat))
            tau[self.a_st_hip] = half
            tau[self.a_sw_hip] = half
        return tau


def _solve_sample(ctrl: EndPointMPC, x: np.ndarray, j: int, n_end: int, free: bool,
                  end_range: tuple[int, int], reference: float, u_prev: np.ndarray,
                  output: str, tolerance: float, prior: Callable, extra=None, context=None
                  ) -> tuple[Plan, int, int]:
    """One MPC sample ``j`` of a phase whose plan ends at sample ``n_end``.

    A planned end is the one candidate; a free end also tries one sample later and earlier,
    within ``end_range`` (and never before the next sample), and keeps the plan closest to
    ``reference`` (:meth:`~pygait.control.mpc.EndPointMPC.solve_end_time`).

    Returns
    -------
    plan, n_end, nlp_solves
        The kept plan (its ``solve_ms`` is the sample's MPC time, all its NLPs), the phase
        end it chose, and how many NLPs the sample solved.
    """
    ends = [n_end]
    if free:
        lo, hi = end_range
        ends += [n for n in (n_end + 1, n_end - 1) if max(lo, j + 1) <= n <= hi]
    solved = ctrl.stats.solves
    plan, left, ms = ctrl.solve_end_time(x, [n - j for n in ends], reference, u_prev, output,
                                         tolerance, extra=extra, context=context,
                                         prior=prior)
    plan.solve_ms = ms
    return plan, j + left, ctrl.stats.solves - solved


def _finite_or_nan(value) -> float:
    """A plan's predicted output as a float; NaN where it has none or it is not finite."""
    if value is None:
        return math.nan
    value = float(value)
    return value if math.isfinite(value) else math.nan


def _scatter(joints: tuple[str, ...], values: np.ndarray) -> np.ndarray:
    """Six plant moments (ACTUATED_JOINTS order) with ``values`` at the named joints."""
    tau = np.zeros(6)
    for name, value in zip(joints, values, strict=True):
        tau[ACTUATED_JOINTS.index(name)] = value
    return tau


def _gather(joints: tuple[str, ...], tau: np.ndarray) -> np.ndarray:
    """The moments of the named plant joints out of six (ACTUATED_JOINTS order)."""
    return np.array([tau[ACTUATED_JOINTS.index(name)] for name in joints])


def _check(reference: float, achieved: float, **labels: str) -> dict:
    """A step report entry: reference, achieved, error in %, and any ``labels``."""
    error = 100.0 * (achieved - reference) / reference if reference else float("nan")
    return {"reference": float(reference), "achieved": float(achieved),
            "error_pct": float(error), **labels}
