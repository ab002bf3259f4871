"""The closed loop of Fig. 5.1: :class:`Walker` assembles the plant, the phases and the phase
machine, and turns a walk into a :class:`~pygait.sim.result.WalkResult`.

Each phase (:mod:`pygait.control.phases`) composes its internal model
(:mod:`pygait.internal`), its end-point MPC (:mod:`pygait.control.ssp_mpc`,
:mod:`pygait.control.dsp_mpc`) and its PD loops (:mod:`pygait.control.pd`); the machine
(:mod:`pygait.control.machine`) runs them: the single support of the first stance leg, the
double support that follows, the single support of the other leg, and so on, the leading
leg of each double support becoming the next stance leg.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from pygait.control.dsp_mpc import DSP_MAX_RATES, DSPController
from pygait.control.graphs import share_graphs
from pygait.control.machine import FallDetector, PhaseMachine
from pygait.control.mpc import MomentLimits
from pygait.control.pd import LOOP_LIMIT
from pygait.control.pendulum import START_VELOCITY_FRACTION
from pygait.control.phases import DoubleSupport, Phase, SingleSupport, Start, Stop
from pygait.control.plan import GaitPlan, StepReference
from pygait.control.run import WalkRun
from pygait.control.scale import BodyScale
from pygait.control.settings import WalkSettings
from pygait.control.ssp_mpc import SSP_MAX_RATES, SSPController
from pygait.control.state_estimate import StateEstimator
from pygait.control.state_noise import StateNoise, rotational_coordinates
from pygait.core.errors import InputError
from pygait.core.sides import check_side, letter, other_side
from pygait.internal.dsp_contact import DSPContactModel
from pygait.internal.ssp import SSPModel
from pygait.model import HumanModel
from pygait.plant.disturbances import Push
from pygait.plant.dynamics import Plant
from pygait.plant.integrator import Simulator
from pygait.plant.mismatch import PlantMismatch
from pygait.plant.parameters import PlantParameters, walking_default
from pygait.sim.initial_state import standing_state
from pygait.sim.metrics import pd_tracking
from pygait.sim.recovery import push_responses
from pygait.sim.result import WalkResult
from pygait.subject.anthropometry import Subject
from pygait.urdf import plant_urdf

__all__ = ["Walker"]

#: A plan counts as violating its (soft) path constraints above this summed violation.
VIOLATION_REPORTED = 1e-3


class Walker:
    """Closed-loop walking of the plant under the end-point MPCs and PD loops.

    Parameters
    ----------
    subject
        The walker (plant and internal models are built from it).
    params
        Plant passive parameters (default
        :func:`~pygait.plant.parameters.walking_default`, one set for the whole cycle); the
        internal models take the same joint springs.
    settings
        The walk's settings.
    prosthesis_side
        A transtibial prosthesis on this side (``"right"``/``"left"``): its ankle has no
        active moment (the MPC's bound on it is zero in every role); its passive law is the
        one in ``params`` (a spring, or nothing).
    phase_params
        Optional ``phase_params(kind, stance_side) -> PlantParameters``: parameters that
        change with the phase (``"ssp"``/``"dsp"``) and the leg roles (``stance_side``: the
        stance leg, in double support the trailing one), as the dissertation's Table 2.3
        (:func:`~pygait.plant.parameters.table_2_3_roles`); the plant switches at every
        phase change and each phase's internal model uses that phase's set. ``params`` is
        then only the initial set.
    plant_mismatch
        Optional :class:`~pygait.plant.mismatch.PlantMismatch`: the plant's segments and
        passive parameters scaled by its factors, the internal models nominal.
    """

    def __init__(self, subject: Subject, params: PlantParameters | None = None,
                 settings: WalkSettings | None = None,
                 prosthesis_side: str | None = None,
                 phase_params: Callable[[str, str], PlantParameters] | None = None,
                 plant_mismatch: PlantMismatch | None = None) -> None:
        if prosthesis_side is not None:
            try:
                check_side(prosthesis_side)
            except ValueError:
                raise InputError(f"prosthesis side must be right or left, got "
                                 f"{prosthesis_side!r}") from None
        self.subject = subject
        self.params = params or walking_default()
        self.settings = settings or WalkSettings()
        self.prosthesis_side = prosthesis_side
        self.phase_params = phase_params
        self.human = HumanModel(subject)
        self.plant_mismatch = plant_mismatch
        #: the plant's model: the subject's, or its segments scaled by the mismatch
        self.plant_human = self.human if plant_mismatch is None else HumanModel(
            subject, urdf=plant_mismatch.urdf(self.human.urdf))
        self.plant = Plant(self.plant_human, self._plant_params(self.params))
        self.fall_detector = FallDetector(self.human, self.settings.simulation.fall_height)
        #: the subject's units of the settings' moments, rates and gains
        self.scale = BodyScale.of(subject)
        self._plants: dict[tuple[str, str], Plant] = {}
        self._nominal_plants: dict[tuple[str, str] | None, Plant] = {}
        self._phases: dict[tuple[str, str], Phase] = {}

    # ------------------------------------------------------------------ assembly
    def single_support(self, stance: str) -> SingleSupport:
        """The (cached) single support with ``stance`` as stance leg."""
        key = ("ssp", stance)
        if key not in self._phases:
            s = self.settings
            model = SSPModel(self.subject, self._params("ssp", stance), stance_side=stance)
            mpc = SSPController(model, s.ssp.basis,
                                self._limits(s.ssp.max_moments, SSP_MAX_RATES, model),
                                s.solver.effort_weight, s.ssp.touchdown_band,
                                s.solver.max_iter, compiled=s.simulation.compiled)
            share_graphs(mpc)
            self._phases[key] = SingleSupport(self._plant_for("ssp", stance), mpc, s.pd,
                                              self.scale, s.simulation.overrun)
        return self._phases[key]

    def _double_support(self, leading: str, stop: bool) -> DoubleSupport:
        """A new double support with ``leading`` as leading leg: a walking one, or a stop's
        braking (no velocity trigger, the trailing toe kept loaded)."""
        s = self.settings
        trailing = other_side(leading)
        model = DSPContactModel(self.subject, self._params("dsp", trailing),
                                leading_side=leading)
        mpc = DSPController(model, s.dsp.basis,
                            self._limits(s.dsp.max_moments, DSP_MAX_RATES, model),
                            s.solver.effort_weight, s.dsp.lead_knee_max_deg,
                            s.dsp.min_lead_load, s.solver.max_iter, trailing_toe_pushes=stop,
                            compiled=s.simulation.compiled)
        share_graphs(mpc)
        return DoubleSupport(self._plant_for("dsp", trailing), mpc, s.pd, self.scale, s.dsp,
                             velocity_trigger=not stop)

    def double_support(self, leading: str) -> DoubleSupport:
        """The (cached) double support with ``leading`` as leading leg."""
        key = ("dsp", leading)
        if key not in self._phases:
            self._phases[key] = self._double_support(leading, stop=False)
        return self._phases[key]

    def stop(self, leading: str) -> Stop:
        """The (cached) stop with ``leading`` as leading leg: a double support of its own
        MPC without the velocity trigger, then the standing balanced on both feet."""
        key = ("stop", leading)
        if key not in self._phases:
            self._phases[key] = Stop(self._double_support(leading, stop=True),
                                     self.settings.pd, self.scale,
                                     self._standing_ankle_limits())
        return self._phases[key]

    def start(self, plan: GaitPlan) -> Start:
        """A start from quiet standing for ``plan`` (its references before
        :meth:`GaitPlan.ramped <pygait.control.plan.GaitPlan.ramped>`): the
        lean ends at :data:`~pygait.control.pendulum.START_VELOCITY_FRACTION` of the first
        step's COM velocity; a prosthetic ankle has no active moment."""
        return Start(self._plant_for("dsp", other_side(plan.first_stance)), self.settings.pd,
                     self.scale, START_VELOCITY_FRACTION * plan.step(0).com_velocity,
                     self._standing_ankle_limits())

    def _standing_ankle_limits(self) -> tuple[float, float]:
        """The right and left ankle moments' bounds on two flat feet (N m): the PD loops'
        bound, zero at a prosthetic ankle."""
        bound = self.scale.torque(LOOP_LIMIT)
        return tuple(0.0 if side == self.prosthesis_side else bound
                     for side in ("right", "left"))

    def standing_state(self, plan: GaitPlan) -> tuple[np.ndarray, np.ndarray]:
        """Quiet standing with the HAT at the plan's reference
        (:func:`~pygait.sim.initial_state.standing_state`): where a walk from standing
        begins."""
        return standing_state(self.human, self._params("dsp", other_side(plan.first_stance)),
                              plan.hat_reference)

    def schedule(self, plan: GaitPlan, steps: int, stop: bool = False,
                 start: Start | None = None) -> Iterator[tuple[Phase, StepReference]]:
        """The phases of ``steps`` steps, each with its step's references, after ``start``
        if one is given; with ``stop`` the last step's double support is a
        :class:`~pygait.control.phases.Stop`."""
        if start is not None:
            yield start, plan.step(0)
        for k in range(steps):
            step = plan.step(k)
            yield self.single_support(step.stance_side), step
            if stop and k == steps - 1:
                yield self.stop(step.swing_side), step
            else:
                yield self.double_support(step.swing_side), step

    def _limits(self, moments: tuple[float, ...], rates: tuple[float, ...], model
                ) -> tuple[MomentLimits, ...]:
        """A controller's moment limits in newton metres (the settings' and the rates' units
        are the subject's), and zero at the prosthetic ankle, whatever its role."""
        limits = tuple(MomentLimits(self.scale.torque(m), self.scale.torque_rate(r))
                       for m, r in zip(moments, rates, strict=True))
        if self.prosthesis_side is None:
            return limits
        prosthetic = f"ankle_angle_{letter(self.prosthesis_side)}"
        return tuple(MomentLimits(0.0, 0.0) if joint == prosthetic else limit
                     for joint, limit in zip(model.plant_joints, limits, strict=True))

    def _params(self, kind: str, stance: str) -> PlantParameters:
        """The passive parameters in phase ``kind`` with ``stance`` as stance/trailing leg."""
        if self.phase_params is None:
            return self.params
        return self.phase_params(kind, stance)

    def _plant_for(self, kind: str, stance: str) -> Plant:
        if self.phase_params is None:
            return self.plant
        key = (kind, stance)
        if key not in self._plants:
            self._plants[key] = Plant(self.plant_human,
                                      self._plant_params(self._params(kind, stance)))
        return self._plants[key]

    def nominal_plant(self, plant: Plant) -> Plant:
        """The controller's model of ``plant`` (a phase's): the subject's own segments and
        the controller's passive parameters, and none of the plant's pushes."""
        key = next((k for k, p in self._plants.items() if p is plant), None)
        if key not in self._nominal_plants:
            params = self.params if key is None else self._params(*key)
            self._nominal_plants[key] = Plant(self.human, params)
        return self._nominal_plants[key]

    def _plant_params(self, params: PlantParameters) -> PlantParameters:
        """The plant's passive parameters for the controller's ``params``."""
        return params if self.plant_mismatch is None else self.plant_mismatch.params(params)

    def _time_split(self, before: dict[tuple[str, str], dict[str, float]], plant_s: float,
                    estimator_s: float, wall: float) -> dict[str, float]:
        """Where a walk's wall time went (s): building the NLPs (``build``), in the solves
        evaluating the internal models' residuals, constraints and Jacobians
        (``model_evaluation``), solving the QPs (``qp``) and the rest of the SQP
        (``sqp_other``), integrating the plant (``plant``, with the PD loops' moments the
        integrator evaluates at its stages), estimating the state from noisy measurements
        (``estimator``: its predictions on the nominal plant; 0 without state noise), and
        everything else (``other``: the phases' bookkeeping, state maps, recording). ``before``
        holds the phases' solver times (:meth:`SolveStats.times
        <pygait.control.mpc.SolveStats.times>`) at the walk's start."""
        solver = dict.fromkeys(("build", "solve", "evaluation", "qp"), 0.0)
        for key, phase in self._phases.items():
            start = before.get(key, {})
            for name, value in phase.mpc.stats.times().items():
                solver[name] += value - start.get(name, 0.0)
        return {"build": solver["build"], "model_evaluation": solver["evaluation"],
                "qp": solver["qp"],
                "sqp_other": solver["solve"] - solver["evaluation"] - solver["qp"],
                "plant": plant_s, "estimator": estimator_s,
                "other": wall - solver["build"] - solver["solve"] - plant_s - estimator_s}

    def _params_record(self) -> dict:
        if self.phase_params is None:
            return self.params.to_dict()
        return {"per_phase_role": {f"{kind}_{side}": self._params(kind, side).to_dict()
                                   for kind in ("ssp", "dsp") for side in ("left", "right")}}

    # ------------------------------------------------------------------ the walk
    def walk(self, q0: np.ndarray, v0: np.ndarray, plan: GaitPlan, steps: int = 2,
             progress: Callable[[float, str], None] | None = None,
             pushes: Sequence[Push] = (), state_noise: StateNoise | None = None,
             stop: bool = False,
             watch: Callable[[float, np.ndarray], None] | None = None,
             from_standing: bool = False) -> WalkResult:
        """Walk ``steps`` steps (a single and a double support each) from the plant state
        ``(q0, v0)``.

        Parameters
        ----------
        q0, v0
            Plant state (Pinocchio order) at the start of the first single support, or
            with ``from_standing`` quiet standing (:meth:`standing_state`).
        plan
            References, phase durations, PD references.
        steps
            Number of steps (>= 1; 2 = a stride).
        progress
            Called as ``progress(fraction, message)`` after every sample.
        pushes
            Forces on the plant's bodies (:class:`~pygait.plant.disturbances.Push`, times
            from the walk's start, within its planned duration); the controller is not told
            of them. ``summary["pushes"]`` records each with its response
            (:func:`~pygait.sim.recovery.push_responses`).
        state_noise
            Errors on the angles and rates the controller measures
            (:class:`~pygait.control.state_noise.StateNoise`), or ``None``.
        stop
            End in quiet standing: the last step's double support is a
            :class:`~pygait.control.phases.Stop`, the references before it ramped down
            (:meth:`GaitPlan.ramped <pygait.control.plan.GaitPlan.ramped>`);
            ``summary["stop"]`` records its outcome.
        watch
            ``watch(t, q)`` after every sample with the plant's time and configuration
            (:class:`~pygait.viz.live.LiveView`), or ``None``.
        from_standing
            Begin with a :class:`~pygait.control.phases.Start` (:meth:`start`) from the
            standing state ``(q0, v0)``, the references ramped up over the first steps
            (:meth:`GaitPlan.ramped <pygait.control.plan.GaitPlan.ramped>`);
            ``summary["start"]`` records the start's outcome.

        Returns
        -------
        WalkResult
            With ``status`` ``"ok"``, ``"fell"`` or ``"infeasible"`` and the per-step
            reference checks in ``summary["steps"]``.
        """
        if steps < 1:
            raise InputError(f"steps must be >= 1, got {steps}")
        start = None
        planned = plan.duration(steps)
        if from_standing:
            if np.max(np.abs(v0)) > 1e-9:
                raise InputError("a walk from standing starts at rest (v0 = 0)")
            start = self.start(plan)
            try:
                planned += start.controller(self.human, q0, v0)[1]
            except ValueError as exc:
                raise InputError(f"no start from this state: {exc}") from None
        if from_standing or stop:
            plan = plan.ramped(steps, start=from_standing, stop=stop)
        for push in pushes:
            if push.time >= planned:
                raise InputError(f"a push at {push.time:g} s starts after the walk's planned "
                                 f"{planned:.3f} s ({steps} step(s))")
        wall0 = time.perf_counter()
        # the phases are kept between walks: their solvers' times so far are not this walk's
        before = {key: phase.mpc.stats.times() for key, phase in self._phases.items()}
        s = self.settings
        sim = Simulator(self.plant, tolerance=s.simulation.tolerance)
        estimator = None
        if state_noise is not None:
            first = plan.step(0)
            noise = state_noise.sampler(
                np.array([self.human.index(name) for name in rotational_coordinates()]),
                2.0 * (first.ssp_duration + first.dsp_duration))
            estimator = StateEstimator(noise, self.nominal_plant, self.plant,
                                       s.simulation.tolerance)
        run = WalkRun(self.human, sim, sim.initial_state(q0, v0), self.fall_detector,
                      progress, planned, tuple(pushes), self.plant_human, estimator,
                      s.simulation.record_every, watch)
        machine = PhaseMachine(s.simulation.reference_tolerance_pct)
        try:
            outcome = machine.run(run, plan, self.schedule(plan, steps, stop, start), steps)
        finally:
            # a push that outlasts the walk must not reach the next walk of these plants
            for plant in (self.plant, *self._plants.values()):
                plant.set_external_forces([])
        # the final state, with the last moments held
        run.record(run.last_tau(), last=True)
        rec = run.rec
        ms = np.asarray(run.solve_ms, dtype=float)
        wall = time.perf_counter() - wall0
        simulated = float(run.state.t - float(rec["time"][0]))
        summary = {
            "status": outcome.status, "message": outcome.message,
            "steps": [r.to_dict() for r in run.step_reports],
            "wall_time_s": wall,
            "simulated_time_s": simulated,
            "real_time_factor": simulated / wall,
            "mpc": {"solves": len(run.solve_ms), "nlp_solves": run.nlp_solves,
                    "median_solve_ms": float(np.median(ms)) if ms.size else 0.0,
                    "max_solve_ms": float(ms.max()) if ms.size else 0.0,
                    "failures": int(len(run.solve_ok) - sum(run.solve_ok)),
                    "iteration_limit": sum(s == "max_iter" for s in run.solve_status),
                    "constraints_violated": int(np.sum(np.asarray(run.violations)
                                                       > VIOLATION_REPORTED))},
            "settings": s.to_dict(),
            "plan": {"source": plan.source, "hat_reference": plan.hat_reference,
                     "knee_reference": plan.knee_reference,
                     "knee_pattern": list(plan.knee_pattern)},
            "pd_tracking": pd_tracking(rec, run.phases, plan, s.pd.knee_ramp),
            "plant": {"steps": sim.steps, "rejected": sim.rejected, "events": sim.events},
            "time_split_s": self._time_split(before, run.plant_s, run.estimator_s, wall),
        }
        if self.plant_mismatch is not None:
            summary["plant_mismatch"] = self.plant_mismatch.to_dict()
        if stop:
            summary["stop"] = run.stop
        if start is not None:
            # a walk that fell while leaning has no start record
            summary["start"] = run.start or {"reached": False}
        if state_noise is not None:
            summary["state_noise"] = state_noise.to_dict()
        if pushes:
            summary["pushes"] = push_responses(pushes, float(rec["time"][0]), run.phases,
                                               summary["steps"], outcome.status)
        arrays = {k: np.asarray(v) for k, v in rec.items()}
        arrays["phase_index"] = arrays["phase_index"].astype(np.int64)
        return WalkResult(**arrays, solve_ms=ms,
                          solve_ok=np.asarray(run.solve_ok, dtype=bool),
                          predicted_end=np.asarray(run.predicted_end, dtype=float),
                          urdf=plant_urdf(self.subject), phases=run.phases,
                          references=[plan.step(k).to_dict() for k in range(steps)],
                          summary=summary, subject=self.subject.summary(),
                          params=self._params_record(), settings=s.to_dict(),
                          status=outcome.status, message=outcome.message)
