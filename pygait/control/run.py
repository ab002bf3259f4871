"""What a walk carries from phase to phase (:class:`WalkRun`): the plant's simulator and
state, the record of every MPC sample, the phases and step reports so far, and the MPC's
statistics."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from pygait.control.mpc import Plan
from pygait.control.reports import StepReport
from pygait.control.state_estimate import StateEstimator
from pygait.internal.common import MPC_SAMPLE
from pygait.model import HumanModel, joint_values
from pygait.plant.disturbances import Push
from pygait.plant.dynamics import Plant
from pygait.plant.integrator import PlantState, Simulator

__all__ = ["WalkRun", "Fell", "TRIGGER_SUBSAMPLES"]

#: The velocity trigger watches the COM velocity this many times per MPC sample.
TRIGGER_SUBSAMPLES = 10


class Fell(Exception):  # noqa: N818 - an outcome
    """The plant fell (or its state became non-finite): the walk ends with status
    ``"fell"``."""


class WalkRun:
    """The state of a walk in progress, handed from phase to phase.

    The phases advance the plant only through :meth:`advance` and :meth:`advance_to`, which
    check for a fall, and record each sample with :meth:`record`.

    Parameters
    ----------
    human
        The plant model.
    sim
        The plant's simulator (each phase sets its plant, :meth:`use_plant`).
    state
        The plant state at the start of the walk.
    fall_check
        ``fall_check(state)`` raises :class:`Fell` when the walker has fallen.
    progress
        ``progress(fraction, message)`` after every sample, or ``None``.
    planned
        The walk's planned duration (s), for the progress fraction.
    pushes
        Forces on the plant's bodies (:class:`~pygait.plant.disturbances.Push`, their times
        from ``state.t``); the plant is integrated up to each one's start and end.
    plant_human
        The plant's own model where it differs from the controller's ``human`` (a plant
        mismatch): the reference checks read the COM velocity the plant achieved through
        it (:meth:`achieved_com_velocity`), the controller the one it measures through
        ``human`` (:meth:`com_velocity`).
    estimator
        What the controller measures when its measurements are noisy: the estimate of the
        plant's state from them (:meth:`measured`, :meth:`sensed`); ``None``: it measures
        the plant's state.
    record_every
        :meth:`record` keeps every this-many-th sample (the walk's end is always kept).
    watch
        ``watch(t, q)`` after every sample with the plant's time and configuration (a live
        view), or ``None``.
    """

    RECORDED = ("time", "q", "v", "tau", "tau_command", "tau_passive", "grf", "points",
                "anchors", "phase_index")

    def __init__(self, human: HumanModel, sim: Simulator, state: PlantState,
                 fall_check: Callable[[PlantState], None],
                 progress: Callable[[float, str], None] | None, planned: float,
                 pushes: tuple[Push, ...] = (), plant_human: HumanModel | None = None,
                 estimator: StateEstimator | None = None, record_every: int = 1,
                 watch: Callable[[float, np.ndarray], None] | None = None) -> None:
        self.human = human
        self.plant_human = plant_human or human
        #: the pushes as ``(start, end, frame, fx, fz)`` in the plant's time
        self._pushes = [(state.t + push.time, state.t + push.end, push.frame, push.force_x,
                         push.force_z) for push in pushes]
        self.sim = sim
        self.state = state
        self.estimator = estimator
        self.record_every = record_every
        self.watch = watch
        self.samples = 0  # MPC samples so far (recorded or not)
        self._last_tau: np.ndarray | None = None
        self.fall_check = fall_check
        self.progress = progress
        self.planned = planned
        self.rec: dict[str, list] = {k: [] for k in self.RECORDED}
        self.phases: list[dict] = []
        self.step_reports: list[StepReport] = []
        #: a stop's outcome (``Stop.end``), or ``None``
        self.stop: dict | None = None
        #: a start's outcome (``Start.end``), or ``None``
        self.start: dict | None = None
        self.solve_ms: list[float] = []  # per MPC sample (a free end solves several NLPs)
        self.solve_ok: list[bool] = []
        self.solve_status: list[str] = []  # per sample: the kept plan's SQP status
        self.violations: list[float] = []  # per sample: its path-constraint violation
        self.predicted_end: list[float] = []  # per sample: the kept plan's end-point output
        self.nlp_solves = 0
        self.plant_s = 0.0  # wall time integrating the plant (s)
        self.estimator_s = 0.0  # wall time estimating the state from noisy measurements (s)
        self._wall0 = time.perf_counter()
        self._t0 = state.t

    # ------------------------------------------------------------------ measurement
    def measured(self) -> PlantState:
        """The plant state as the controller knows it now: the plant's, or the estimate
        from the noisy measurements (its time and contact anchors are the plant's)."""
        if self.estimator is None:
            return self.state
        start = time.perf_counter()
        try:
            return self.estimator.estimate(self.state)
        finally:
            self.estimator_s += time.perf_counter() - start

    def sensed(self, torque: Callable) -> Callable:
        """``torque`` (a feedback law of the plant state) fed what the controller knows:
        the plant's state plus the current estimate's error, held while the plant is
        integrated."""
        if self.estimator is None:
            return torque
        known, st = self.measured(), self.state
        return _Sensed(torque, known.q - st.q, known.v - st.v)

    # ------------------------------------------------------------------ the plant
    def use_plant(self, plant: Plant) -> None:
        """Integrate with ``plant`` from now on (a phase's passive parameters)."""
        self.sim.plant = plant
        if self.estimator is not None:
            self.estimator.use_plant(plant)

    def record(self, tau: np.ndarray, last: bool = False) -> None:
        """Record the current state with the moments ``tau`` about to be commanded (and those
        the joints produce for them): every :attr:`record_every`-th sample, and the walk's
        ``last`` state."""
        self._last_tau = tau.copy()
        keep = last or self.samples % self.record_every == 0
        if not last:
            self.samples += 1
        if not keep:
            return
        st, rec = self.state, self.rec
        ev = self.sim.plant.evaluate(st.q, st.v, tau, st.anchors)
        rec["time"].append(st.t)
        rec["q"].append(self.human.to_coordinates(st.q))
        rec["v"].append(self.human.to_coordinates(st.v))
        rec["tau"].append(ev.tau_active.copy())
        rec["tau_command"].append(tau.copy())
        rec["tau_passive"].append(ev.tau_passive.copy())
        rec["grf"].append(np.stack([ev.fx, ev.fz], axis=1))
        rec["points"].append(ev.points.copy())
        rec["anchors"].append(st.anchors.copy())
        rec["phase_index"].append(max(len(self.phases) - 1, 0))

    def advance(self, torque: Callable, duration: float = MPC_SAMPLE) -> None:
        """Integrate the plant over ``duration`` under ``torque``, with the pushes that act
        in it (up to each one's start and end); a fall raises :class:`Fell`."""
        if not self._pushes:
            self._integrate(torque, duration)
            return
        t, end = self.state.t, self.state.t + duration
        edges = sorted({e for p in self._pushes for e in p[:2] if t + 1e-12 < e < end - 1e-12})
        for stop in [*edges, end]:
            middle = 0.5 * (self.state.t + stop)
            self.sim.plant.set_external_forces([(frame, fx, fz) for start, finish, frame, fx, fz
                                                in self._pushes if start <= middle < finish])
            self._integrate(torque, stop - self.state.t)

    def _integrate(self, torque: Callable, duration: float) -> None:
        start = time.perf_counter()
        try:
            new = self.sim.advance(self.state, duration, torque)
        except FloatingPointError as exc:
            raise Fell(f"plant state became non-finite ({exc})") from None
        finally:
            self.plant_s += time.perf_counter() - start
        if self.estimator is not None:
            self.estimator.applied(torque.torque if isinstance(torque, _Sensed) else torque,
                                   duration)
        self.fall_check(new)
        self.state = new

    def advance_to(self, torque: Callable, reference: float) -> bool:
        """One sample, ended early at the first of its :data:`TRIGGER_SUBSAMPLES` at which
        the COM velocity reaches ``reference`` (the velocity trigger); ``True`` if it did."""
        for _ in range(TRIGGER_SUBSAMPLES):
            self.advance(torque, MPC_SAMPLE / TRIGGER_SUBSAMPLES)
            if self.com_velocity() >= reference:
                return True
        return False

    def com_velocity(self) -> float:
        """The horizontal whole-body COM velocity (m/s) the controller measures: the
        measured state (:meth:`measured`) through the controller's model."""
        st = self.measured()
        return float(self.human.com(st.q, st.v)[1][0])

    def achieved_com_velocity(self) -> float:
        """The plant's own horizontal whole-body COM velocity (m/s), for the reference
        checks (:meth:`com_velocity` unless the plant differs from the controller's
        model)."""
        return float(self.plant_human.com(self.state.q, self.state.v)[1][0])

    def last_tau(self) -> np.ndarray:
        """The six moments last commanded (ACTUATED_JOINTS order; zero before the first
        sample)."""
        return np.zeros(6) if self._last_tau is None else self._last_tau.copy()

    def last_moments(self, joints: tuple[str, ...]) -> np.ndarray:
        """The moments last applied at the named plant joints (zero before the first
        sample): where the moment-rate bound (Eq. 5.4) starts."""
        if self._last_tau is None:
            return np.zeros(len(joints))
        return joint_values(self._last_tau, joints)

    # ------------------------------------------------------------------ bookkeeping
    def report(self, done: bool = False) -> None:
        """Progress after a sample. Phases may outlast their plan (a late touch-down, a
        free double-support end): 100 % only when the walk is over."""
        if self.watch is not None:
            self.watch(self.state.t, self.state.q)
        if self.progress is not None:
            fraction = 1.0 if done else min(0.99, self.state.t / self.planned)
            wall = time.perf_counter() - self._wall0
            factor = (self.state.t - self._t0) / wall if wall > 0 else 0.0
            self.progress(fraction, f"t = {self.state.t:.3f} s, {factor:.2f} x real time")

    def count(self, plan: Plan, nlp_solves: int, output: str) -> None:
        """Add one MPC sample's solve to the statistics."""
        self.nlp_solves += nlp_solves
        self.solve_ms.append(plan.solve_ms)
        self.solve_ok.append(plan.ok)
        self.solve_status.append(plan.status)
        self.violations.append(plan.violation)
        value = plan.predicted.get(output)
        value = math.nan if value is None else float(value)
        self.predicted_end.append(value if math.isfinite(value) else math.nan)

    def begin_phase(self, phase: dict) -> None:
        """Open a phase record (``kind``, ``step``, sides); it starts now."""
        self.phases.append({**phase, "start": self.state.t})

    def end_phase(self) -> float:
        """Close the current phase now; returns its duration (s)."""
        self.phases[-1]["end"] = self.state.t
        return self.phases[-1]["end"] - self.phases[-1]["start"]

    def phase_open(self) -> bool:
        """Whether the last phase record is not closed yet."""
        return bool(self.phases) and "end" not in self.phases[-1]


class _Sensed:
    """A feedback law evaluated at the plant's state plus fixed measurement errors; its
    gains (for the integrator's implicit stage) are the law's."""

    def __init__(self, torque: Callable, dq: np.ndarray, dv: np.ndarray) -> None:
        self.torque = torque
        self.dq, self.dv = dq, dv
        gains = getattr(torque, "feedback_gains", None)
        if gains is not None:
            self.feedback_gains = gains

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.torque(t, q + self.dq, v + self.dv)
