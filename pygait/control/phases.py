"""The phases of a walk (Fig. 5.1): each composes its internal model, its end-point MPC and
its PD loops behind one interface, :class:`Phase`.

Every MPC sample (1/120 s) a phase measures the plant, maps its state to the internal model
(:mod:`pygait.internal.state_maps`), re-solves its end-point MPC from it, and applies the
plan's first sample with the PD loops for one sample. The phase machine
(:class:`~pygait.control.machine.PhaseMachine`) runs the phases one after the other:
``begin``, then ``sample`` until it says the phase is over, then ``end``.

* :class:`SingleSupport` (Eq. 5.5): the MPC drives the swing heel to the reference step
  length at touch-down; the HAT loop on the stance hip, the knee loop on the stance knee.
* :class:`DoubleSupport` (Eq. 5.6): the MPC drives the COM velocity to its reference at the
  phase's end, which it also chooses; the HAT loop on both hips.
* :class:`Start`: gait initiation from quiet standing, before the first single support:
  the body leans forward on flat feet, its centre of pressure chosen by an end-point
  controller on an inverted pendulum, until the COM reaches a forward velocity.
* :class:`Stop`: the walk's last double support brings the walker to quiet standing: its
  MPC drives the COM velocity to zero, then both feet stand under a capture-point balance.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, replace

import numpy as np

from pygait.control.dsp_mpc import DSPController
from pygait.control.mpc import EndPointMPC
from pygait.control.pd import (
    LOOP_LIMIT,
    BalanceTorque,
    DoubleSupportTorque,
    HatLoop,
    SingleSupportTorque,
    StanceKneeLoop,
)
from pygait.control.pendulum import (
    LeanController,
    StandingBalance,
    ankle_moments,
    cop_range,
)
from pygait.control.plan import GaitPlan, StepReference
from pygait.control.reports import PhaseDuration, ReferenceCheck, StepReport
from pygait.control.run import WalkRun
from pygait.control.scale import BodyScale
from pygait.control.settings import DoubleSupportSettings, PDSettings
from pygait.control.ssp_mpc import SSPController
from pygait.core.gravity import GRAVITY
from pygait.core.sides import LETTER, other_side
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.dsp_contact import contact_parameters
from pygait.internal.state_maps import plant_to_dsp, plant_to_ssp
from pygait.model import ACTUATED_JOINTS, HumanModel, actuated_values, foot_points
from pygait.plant.dynamics import Plant
from pygait.plant.integrator import PlantState

__all__ = ["Phase", "PhaseEnd", "SingleSupport", "DoubleSupport", "Start", "Stop",
           "STANDING_SPEED", "OVERSHOOT", "overshoot_guarded"]

#: A free double-support end moves only when another end's predicted COM velocity is closer
#: to the reference by more than this (m/s), so that the end does not chatter.
END_TOLERANCE = 0.002
#: A walking double support ends at the start of any sample (after its first) at which the
#: measured COM velocity has passed its reference by more than this fraction and is rising
#: (:func:`overshoot_guarded`).
OVERSHOOT = 0.03
#: A single support's plan end moves only when another end's predicted step length is closer
#: to the reference by more than this (m).
SSP_END_TOLERANCE = 0.001
#: A stop brakes the COM at about this fraction of g: its double support is planned to last
#: the COM velocity over this deceleration.
STOP_DECELERATION = 0.3
#: Quiet standing: the COM speed (m/s) stays below this ...
STANDING_SPEED = 0.05
#: ... for this long (s).
STANDING_TIME = 0.1
#: A stop that has not come to rest this long (s) after its braking is ``"infeasible"``.
STANDING_LIMIT = 3.0


def overshoot_guarded(plan: GaitPlan, step: StepReference) -> bool:
    """Whether ``step``'s double support has the overshoot guard (:data:`OVERSHOOT`): not
    in a planned slow-down, where the previous step's reference is above the guard's
    threshold, the single support hands over more speed by design and the MPC brakes it."""
    if step.step == 0:
        return True
    return (1.0 + OVERSHOOT) * step.com_velocity >= plan.step(step.step - 1).com_velocity


@dataclass(frozen=True)
class PhaseEnd:
    """How a phase ended: ``ok``, or not with a ``message`` (the walk is then
    ``"infeasible"``)."""

    ok: bool = True
    message: str = ""


class Phase(ABC):
    """A phase of the walk: its plant, its internal model, its MPC and its PD loops.

    One object serves every step in which its leg roles occur; :meth:`begin` resets it.
    """

    #: ``"ssp"``, ``"dsp"``, ``"start"`` or ``"stop"``.
    kind = ""
    #: The phase's end-point MPC (its statistics say where the solves' time went); ``None``
    #: for the start, whose end-point controller has a closed form.
    mpc: EndPointMPC | None

    @abstractmethod
    def begin(self, run: WalkRun, plan: GaitPlan, step: StepReference) -> None:
        """Start the phase from ``run``'s plant state for ``step``."""

    @abstractmethod
    def sample(self, run: WalkRun) -> bool:
        """One MPC sample (measure, solve, apply, advance the plant); ``True`` when the phase
        is over (then without advancing the plant)."""

    @abstractmethod
    def end(self, run: WalkRun) -> PhaseEnd:
        """Close the phase and complete the step's report."""


def _hat_loop(pd: PDSettings, scale: BodyScale, reference: float) -> HatLoop:
    return HatLoop(scale.stiffness(pd.hat_kp), scale.damping(pd.hat_kd), reference)


def _knees(human: HumanModel) -> list[int]:
    return [human.index(f"knee_angle_{s}") for s in ("r", "l")]


def _feet(human: HumanModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The right and left heel points' and toe points' world x (m)."""
    points = human.contact_positions(q)
    return (points[[foot_points(s)[0] for s in ("right", "left")], 0],
            points[[foot_points(s)[1] for s in ("right", "left")], 0])


def _foot_loads(plant: Plant, state: PlantState) -> np.ndarray:
    """The right and left feet's vertical ground forces (N) at the measured ``state``."""
    _fx, fz = plant.contact_forces(state.q, state.v, state.anchors)
    return np.array([fz[foot_points(s)].sum() for s in ("right", "left")])


def _standing_torque(human: HumanModel, q: np.ndarray, cop: float, ankle_limits: np.ndarray,
                     hat: HatLoop, knee_targets: np.ndarray, pd: PDSettings,
                     scale: BodyScale, loads: np.ndarray | None = None) -> BalanceTorque:
    """One sample's moments on two flat feet: the ankles put the centre of pressure at
    ``cop`` (the right and left feet carrying ``loads``, N; equal shares without them), the
    knees are held at ``knee_targets``, the hips hold the HAT."""
    base = np.zeros(6)
    base[[ACTUATED_JOINTS.index(f"ankle_angle_{s}") for s in ("r", "l")]] = ankle_moments(
        human.total_mass * GRAVITY, human.ankle_positions(q)[:, 0], cop, ankle_limits, loads)
    return BalanceTorque(human, base, hat, knee_targets, scale.stiffness(pd.knee_kp),
                         scale.damping(pd.knee_kd), scale.torque(LOOP_LIMIT))


class SingleSupport(Phase):
    """A single support with ``mpc.model.stance_side`` as stance leg.

    Its MPC plans the landing within half the planned duration and the planned duration.
    The phase ends when a swing-foot point touches the plant's ground: the heel from half
    its planned duration on, the toe from 80 % (earlier it is a scuff); without a touch-down
    within ``overrun`` x the planned duration the step has not landed. The achieved step
    length is the heel-to-heel distance at the touch-down (DESIGN.md).

    Parameters
    ----------
    plant
        The plant during this phase (its passive parameters may be the phase's).
    mpc
        The end-point MPC, on its internal model.
    pd
        The PD loops' gains (in the subject's units).
    scale
        The subject's units.
    overrun
        The longest single support, as a multiple of the planned duration.
    """

    kind = "ssp"

    def __init__(self, plant: Plant, mpc: SSPController, pd: PDSettings, scale: BodyScale,
                 overrun: float) -> None:
        self.plant = plant
        self.mpc = mpc
        self.model = mpc.model
        self.pd = pd
        self.scale = scale
        self.overrun = overrun
        self.stance = self.model.stance_side
        self.swing = other_side(self.stance)

    def begin(self, run: WalkRun, plan: GaitPlan, step: StepReference) -> None:
        if step.stance_side != self.stance:
            raise ValueError(f"step {step.step + 1} stands on the {step.stance_side} leg, "
                             f"this phase on the {self.stance}")
        run.use_plant(self.plant)
        self.mpc.reset()
        self.step = step
        self.u_prev = run.last_moments(self.model.plant_joints)
        run.begin_phase({"kind": "ssp", "step": step.step, "stance_side": self.stance,
                         "swing_side": self.swing})
        self.start = run.state.t
        self.n_planned = max(1, int(round(step.ssp_duration / MPC_SAMPLE)))
        self.n_max = int(math.ceil(self.overrun * self.n_planned))
        self.j = 0
        self.n_end = self.n_planned
        self.touched = False
        self.hat = _hat_loop(self.pd, self.scale, plan.hat_reference)
        self.knee = StanceKneeLoop(self.scale.stiffness(self.pd.knee_kp),
                                   self.scale.damping(self.pd.knee_kd))
        self.plan = plan
        # the knee's reference starts at the knee the double support left and moves to its
        # target with the ramp's time constant
        knee = run.measured().q[run.human.index(f"knee_angle_{LETTER[self.stance]}")]
        self.knee_offset = float(knee) - plan.knee_target(0.0)

    def knee_reference(self, j: int, elapsed: float) -> float:
        """The stance-knee loop's reference in sample ``j``, ``elapsed`` s into the phase."""
        return float(self.plan.knee_target(j / self.n_planned)) + \
            self.knee_offset * math.exp(-elapsed / self.pd.knee_ramp)

    def sample(self, run: WalkRun) -> bool:
        if self.j >= self.n_max:
            return True
        human, state = run.human, run.measured()
        x = plant_to_ssp(human, state.q, state.v, self.stance, self.model).x
        # the plant's ground in the model's frame: as high as the stance foot has sunk
        # into the penalty ground
        ground = max(0.0, -float(np.min(
            human.contact_positions(state.q)[foot_points(self.stance), 2])))
        j = self.j
        # the plan ends where the MPC chooses: at its current end, one sample later or
        # earlier (never before the next sample, never after the planned duration: a slow
        # walker that waits for its step length stalls over its stance toe), whichever
        # lands closest to the reference; the phase itself ends at the plant's touch-down,
        # and the overrun is the plant's lag
        latest = max(self.n_planned, j + 1)
        n_end = min(max(self.n_end, j + 1), latest)
        ends = [n_end] + [n for n in (n_end + 1, n_end - 1)
                          if max(self.n_planned // 2, j + 1) <= n <= latest]
        context = self.mpc.context(x, ground, self.plan.knee_reference)
        solves = self.mpc.stats.solves
        plan, left, ms = self.mpc.solve_end_time(
            x, [n - j for n in ends], self.step.step_length, self.u_prev, "step_length",
            SSP_END_TOLERANCE, params=self.mpc.parameters(context), context=context,
            prior=lambda samples: self.plan.prior("ssp", j, samples))
        plan.solve_ms = ms
        self.n_end = j + left
        run.count(plan, self.mpc.stats.solves - solves, "step_length")
        self.u_prev = plan.moments[0]
        torque = SingleSupportTorque(human, self.stance,
                                     actuated_values(self.model.plant_joints, self.u_prev),
                                     self.hat, self.knee,
                                     self.knee_reference(j, state.t - self.start),
                                     self.scale.torque(LOOP_LIMIT))
        run.record(torque(state.t, state.q, state.v))
        run.advance(run.sensed(torque))
        run.report()
        self.j += 1
        heel_down, toe_down = np.isfinite(run.state.anchors[foot_points(self.swing)])
        # a heel strike ends the phase; a toe strike only late (else a scuff)
        if (heel_down and self.j >= self.n_planned // 2) or \
                (toe_down and self.j >= int(0.8 * self.n_planned)):
            self.touched = True
            return True
        return False

    def end(self, run: WalkRun) -> PhaseEnd:
        duration = run.end_phase()
        state = run.state
        heel_sw, heel_st = foot_points(self.swing)[0], foot_points(self.stance)[0]
        points = run.human.contact_positions(state.q)
        heel_x = state.anchors[heel_sw] if np.isfinite(state.anchors[heel_sw]) \
            else points[heel_sw, 0]
        report = StepReport(self.stance,
                            ReferenceCheck(self.step.step_length,
                                           float(heel_x - points[heel_st, 0])),
                            PhaseDuration(self.step.ssp_duration, duration),
                            touched_down=self.touched)
        run.step_reports.append(report)
        if self.touched:
            return PhaseEnd()
        # no double support follows: the report's COM velocity is where the walk stopped
        report.com_velocity = ReferenceCheck(self.step.com_velocity,
                                             run.achieved_com_velocity(),
                                             at="single_support_end")
        return PhaseEnd(False, f"step {self.step.step + 1}: the swing foot did not touch "
                               f"down within {self.overrun:g} x the planned single support")


class DoubleSupport(Phase):
    """A double support with ``mpc.model.leading_side`` as leading leg.

    Its MPC also chooses the phase's end, within ``settings.end_range`` x the planned
    duration: every sample it solves for the current end and for one sample later and
    earlier, and keeps the plan whose predicted COM velocity is closest to the reference
    (:meth:`~pygait.control.mpc.EndPointMPC.solve_end_time`). Within the last planned
    sample the phase ends at the first tenth of it at which the measured COM velocity
    reaches the reference (at its start if it already has); still below it and rising at
    the planned end, it gets one sample more, up to the end of the range. At any sample's
    start after its first, a COM velocity more than :data:`OVERSHOOT` above the reference
    and rising ends it (``ended_by`` ``"overshoot"``), unless the step slows down by plan:
    its reference more than :data:`OVERSHOOT` below the previous step's.

    Parameters
    ----------
    plant
        The plant during this phase.
    mpc
        The end-point MPC, on its internal model.
    pd
        The PD loops' gains (in the subject's units).
    scale
        The subject's units.
    settings
        The double support's settings (its end range).
    velocity_trigger
        End at the velocity trigger and lengthen a phase still speeding up (else the phase
        ends where its MPC chose: a stop's).
    """

    kind = "dsp"

    def __init__(self, plant: Plant, mpc: DSPController, pd: PDSettings, scale: BodyScale,
                 settings: DoubleSupportSettings, velocity_trigger: bool = True) -> None:
        self.plant = plant
        self.mpc = mpc
        self.velocity_trigger = velocity_trigger
        self.model = mpc.model
        self.pd = pd
        self.scale = scale
        self.end_range = settings.end_range
        self.leading = self.model.leading_side
        self.trailing = other_side(self.leading)

    def begin(self, run: WalkRun, plan: GaitPlan, step: StepReference) -> None:
        if step.swing_side != self.leading:
            raise ValueError(f"step {step.step + 1} lands on the {step.swing_side} leg, "
                             f"this phase on the {self.leading}")
        run.use_plant(self.plant)
        self.mpc.reset()
        self.step = step
        self.plan = plan
        run.begin_phase({"kind": "dsp", "step": step.step, "leading_side": self.leading,
                         "trailing_side": self.trailing})
        self.n_planned = max(1, int(round(step.dsp_duration / MPC_SAMPLE)))
        self.n_end = self.n_planned
        # a free end moves by at most one sample per sample, within the range
        self.n_lo = max(1, int(round(self.end_range[0] * self.n_planned)))
        self.n_hi = max(self.n_planned, int(round(self.end_range[1] * self.n_planned)))
        self.u_prev = run.last_moments(self.model.plant_joints)
        self.hat = _hat_loop(self.pd, self.scale, plan.hat_reference)
        self.ended_by = "planned"
        self.guarded = overshoot_guarded(plan, step)
        self.last_velocity = math.inf
        self.j = 0

    def sample(self, run: WalkRun) -> bool:
        j, target = self.j, self.step.com_velocity
        if j >= self.n_end:
            return True
        velocity = run.com_velocity()
        rising, self.last_velocity = velocity > self.last_velocity, velocity
        if self.velocity_trigger and j > 0:
            # reached a sample before the planned end (a phase lasts one sample at least)
            if j + 1 >= self.n_end and velocity >= target:
                self.ended_by = "velocity"
                return True
            # already well past the reference and still speeding up: pushing on only hands
            # the next single support more speed than it can step for
            if self.guarded and rising and velocity >= (1.0 + OVERSHOOT) * target:
                self.ended_by = "overshoot"
                return True
        human, state = run.human, run.measured()
        x = plant_to_dsp(human, state.q, state.v, self.leading, self.model).x
        params = contact_parameters(human, state.q, state.anchors, self.leading)
        ends = [self.n_end] + [n for n in (self.n_end + 1, self.n_end - 1)
                               if max(self.n_lo, j + 1) <= n <= self.n_hi]
        solves = self.mpc.stats.solves
        plan, left, ms = self.mpc.solve_end_time(
            x, [n - j for n in ends], target, self.u_prev, "com_velocity", END_TOLERANCE,
            params=params, prior=lambda samples: self.plan.prior("dsp", j, samples))
        plan.solve_ms = ms
        self.n_end = j + left
        run.count(plan, self.mpc.stats.solves - solves, "com_velocity")
        self.j = j = j + 1
        self.u_prev = plan.moments[0]
        torque = DoubleSupportTorque(human, actuated_values(self.model.plant_joints, self.u_prev),
                                     self.hat, self.scale.torque(LOOP_LIMIT))
        run.record(torque(state.t, state.q, state.v))
        # the planned end's sample, or one more
        armed = self.velocity_trigger and j >= self.n_end
        before = run.com_velocity() if armed else 0.0
        if armed:
            reached = run.advance_to(run.sensed(torque), target)
        else:
            run.advance(run.sensed(torque))
            reached = False
        run.report()
        if reached:
            self.ended_by = "velocity"
            return True
        if armed and j == self.n_end < self.n_hi and run.com_velocity() > before:
            self.n_end += 1  # short of it and still speeding up: one more sample
        return False

    def end(self, run: WalkRun) -> PhaseEnd:
        duration = run.end_phase()
        report = run.step_reports[-1]
        report.com_velocity = ReferenceCheck(self.step.com_velocity,
                                             run.achieved_com_velocity(),
                                             at="double_support_end")
        report.dsp_duration = PhaseDuration(self.step.dsp_duration, duration, self.ended_by)
        return PhaseEnd()


class Stop(Phase):
    """The walk's last double support, which brings the walker to quiet standing.

    Its end-point MPC (a :class:`DoubleSupport` without the velocity trigger) drives the COM
    velocity to zero at its end, planned :data:`STOP_DECELERATION` g of braking away. Then
    both feet stand: the ankles place the centre of pressure by the capture-point balance
    (:class:`~pygait.control.pendulum.StandingBalance`, re-solved every sample from the
    measured COM and the feet's measured loads), the knees hold the angles the braking
    left (the stance-knee loop's gains) and the hips the HAT (the HAT loop), until the COM
    speed has stayed below :data:`STANDING_SPEED` for :data:`STANDING_TIME`. Not at rest within
    :data:`STANDING_LIMIT`, or a foot off the ground, the walk is ``"infeasible"``.

    Parameters
    ----------
    braking
        The double support that brakes (``velocity_trigger=False``).
    pd
        The PD loops' gains (in the subject's units).
    scale
        The subject's units.
    ankle_limits
        The right and left ankle moments' bounds while standing (N m; zero at a prosthetic
        ankle).
    """

    kind = "stop"

    def __init__(self, braking: DoubleSupport, pd: PDSettings, scale: BodyScale,
                 ankle_limits: tuple[float, float]) -> None:
        if braking.velocity_trigger:
            raise ValueError("a stop brakes with a double support without velocity trigger")
        self.braking = braking
        self.mpc = braking.mpc
        self.model = braking.model
        self.plant = braking.plant
        self.pd = pd
        self.scale = scale
        self.ankle_limits = np.asarray(ankle_limits, dtype=float)
        self.leading = braking.leading

    def begin(self, run: WalkRun, plan: GaitPlan, step: StepReference) -> None:
        speed = abs(run.com_velocity())
        self.planned = max(MPC_SAMPLE, speed / (STOP_DECELERATION * GRAVITY))
        self.step = step
        self.braking.begin(run, plan, replace(step, com_velocity=0.0,
                                              dsp_duration=self.planned))
        run.phases[-1]["stop"] = True
        self.hat = _hat_loop(self.pd, self.scale, plan.hat_reference)
        self.knee_targets: np.ndarray | None = None
        self.calm = 0
        self.braked = 0.0

    def sample(self, run: WalkRun) -> bool:
        human = run.human
        if self.knee_targets is None:
            if not self.braking.sample(run):
                return False
            self.braked = run.end_phase()
            run.begin_phase({"kind": "stand", "step": self.step.step,
                             "leading_side": self.leading,
                             "trailing_side": self.braking.trailing})
            self.knee_targets = run.measured().q[_knees(human)].copy()
        elif self.calm * MPC_SAMPLE >= STANDING_TIME - 1e-9 or \
                run.state.t - run.phases[-1]["start"] >= STANDING_LIMIT:
            return True
        state = run.measured()
        com, vcom = human.com(state.q, state.v)
        feet, loads = _feet(human, state.q), _foot_loads(self.plant, state)
        balance = StandingBalance(float(com[2]), cop_range(*feet, loads),
                                  rest=float(np.mean(cop_range(*feet))))
        cop = balance.centre_of_pressure(float(com[0]), float(vcom[0]))
        torque = _standing_torque(human, state.q, cop, self.ankle_limits, self.hat,
                                  self.knee_targets, self.pd, self.scale, loads)
        run.record(torque(state.t, state.q, state.v))
        run.advance(run.sensed(torque))
        run.report()
        self.calm = self.calm + 1 if abs(run.com_velocity()) < STANDING_SPEED else 0
        return False

    def end(self, run: WalkRun) -> PhaseEnd:
        standing = run.end_phase() if run.phase_open() else 0.0
        report = run.step_reports[-1]
        report.dsp_duration = PhaseDuration(self.planned, self.braked, "stop")
        at_rest = self.calm * MPC_SAMPLE >= STANDING_TIME - 1e-9
        anchored = np.isfinite(run.state.anchors)
        feet = all(anchored[foot_points(side)].any() for side in (self.leading,
                                                                   self.braking.trailing))
        velocity = run.achieved_com_velocity()
        # the error in per cent of the walking velocity the stop brought to rest
        report.com_velocity = ReferenceCheck(0.0, velocity, at="stop",
                                             scale=self.step.com_velocity)
        run.stop = {"com_velocity": velocity, "braking_s": self.braked,
                    "standing_s": standing, "at_rest": at_rest, "both_feet_down": feet}
        if not at_rest:
            return PhaseEnd(False, f"the stop did not come to rest within {STANDING_LIMIT:g} "
                                   f"s (COM velocity {velocity:.3f} m/s)")
        if not feet:
            return PhaseEnd(False, "the stop ended with a foot off the ground")
        return PhaseEnd()


class Start(Phase):
    """Gait initiation from quiet standing: the walk's first phase with ``pygait walk
    --start standing``, before the first single support.

    Both feet stay flat while the body leans forward on them as an inverted pendulum: its
    end-point controller (:class:`~pygait.control.pendulum.LeanController`) chooses, every
    sample from the measured COM, the centre of pressure that brings the COM velocity to
    ``target_velocity`` at the planned end, within the feet's length less
    :data:`~pygait.control.pendulum.COP_MARGIN` at either end; the ankles place it, the knees
    hold their angles (the stance-knee loop's gains) and the hips the HAT (the HAT loop).
    The target is ``target_velocity``, or less where the feet are short: at most the
    velocity at which the planned lean brings the COM above the front of the feet
    (:meth:`~pygait.control.pendulum.LeanController.front_velocity`), so that the first single
    support does not begin with the body falling over its toes. The phase ends at the first
    tenth of a sample at which the measured COM velocity reaches the target; not there
    within twice the planned lean, the walk is ``"infeasible"``. ``run.start`` records the
    outcome.

    Parameters
    ----------
    plant
        The plant during this phase.
    pd
        The PD loops' gains (in the subject's units).
    scale
        The subject's units.
    target_velocity
        The COM velocity (m/s) at which the first single support begins (at most).
    ankle_limits
        The right and left ankle moments' bounds (N m; zero at a prosthetic ankle, whose
        share the other ankle then carries).
    """

    kind = "start"
    mpc = None

    def __init__(self, plant: Plant, pd: PDSettings, scale: BodyScale, target_velocity: float,
                 ankle_limits: tuple[float, float]) -> None:
        if not target_velocity > 0.0:
            raise ValueError(f"the start's COM velocity must be > 0, got {target_velocity!r}")
        self.plant = plant
        self.pd = pd
        self.scale = scale
        self.target_velocity = target_velocity
        self.ankle_limits = np.asarray(ankle_limits, dtype=float)

    def controller(self, human: HumanModel, q: np.ndarray, v: np.ndarray
                   ) -> tuple[LeanController, float]:
        """The lean's controller for the standing state ``(q, v)`` and its planned
        duration (s) (its centre of pressure within
        :func:`~pygait.control.pendulum.cop_range` of the feet)."""
        com, vcom = human.com(q, v)
        x, dx = float(com[0]), float(vcom[0])
        lean = LeanController(float(com[2]), self.target_velocity,
                              cop_range(*_feet(human, q)))
        if not lean.cop_range[0] < x < lean.cop_range[1]:
            raise ValueError("a start needs the COM above the feet")
        lean = replace(lean, target_velocity=min(self.target_velocity,
                                                 lean.front_velocity(x, dx)))
        return lean, lean.planned_duration(x, dx)

    def begin(self, run: WalkRun, plan: GaitPlan, step: StepReference) -> None:
        human, state = run.human, run.measured()
        run.use_plant(self.plant)
        run.begin_phase({"kind": "start", "step": step.step})
        self.lean, self.planned = self.controller(human, state.q, state.v)
        self.start = state.t
        self.end_time = self.start + self.planned
        self.hat = _hat_loop(self.pd, self.scale, plan.hat_reference)
        self.knee_targets = state.q[_knees(human)].copy()
        self.reached = False

    def sample(self, run: WalkRun) -> bool:
        if self.reached:
            return True
        human, state = run.human, run.measured()
        if state.t - self.start >= 2.0 * self.planned:
            return True
        com, vcom = human.com(state.q, state.v)
        cop = self.lean.centre_of_pressure(float(com[0]), float(vcom[0]),
                                           self.end_time - state.t)
        torque = _standing_torque(human, state.q, cop, self.ankle_limits, self.hat,
                                  self.knee_targets, self.pd, self.scale)
        run.record(torque(state.t, state.q, state.v))
        self.reached = run.advance_to(run.sensed(torque), self.lean.target_velocity)
        run.report()
        return False

    def end(self, run: WalkRun) -> PhaseEnd:
        duration = run.end_phase()
        velocity = run.achieved_com_velocity()
        target = self.lean.target_velocity
        run.start = {"com_velocity_target": target, "com_velocity": velocity,
                     "planned_s": self.planned, "duration_s": duration,
                     "reached": self.reached}
        if not self.reached:
            return PhaseEnd(False, f"the start did not reach a COM velocity of "
                                   f"{target:.3f} m/s within "
                                   f"{2.0 * self.planned:.2f} s ({velocity:.3f} m/s)")
        return PhaseEnd()
