"""The phase machine (Fig. 5.1): single support, double support, single support of the other
leg, ... until the walk is done, has fallen, or a phase could not end as planned.

:class:`PhaseMachine` runs a schedule of phases (:class:`~pygait.control.phases.Phase`, each
with its step's references) on a :class:`~pygait.control.run.WalkRun`; :class:`FallDetector`
is the check the run makes after every plant step: the pelvis below a fraction of its
standing height, a knee or hip on the ground, or a non-finite state.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from pygait.control.phases import Phase
from pygait.control.plan import GaitPlan, StepReference
from pygait.control.reports import ReferenceCheck
from pygait.control.run import Fell, WalkRun
from pygait.model import HumanModel
from pygait.plant.integrator import PlantState

__all__ = ["PhaseMachine", "FallDetector", "WalkOutcome"]


class FallDetector:
    """Raises :class:`~pygait.control.run.Fell` when the walker has fallen.

    Parameters
    ----------
    human
        The plant model.
    fall_height
        A fall: the pelvis below this fraction of its standing height.
    """

    #: frames that must stay above the ground, and what a report calls them
    FRAMES = {"shank_r": "knee_r", "shank_l": "knee_l", "thigh_r": "hip_r", "thigh_l": "hip_l"}
    #: how high above the ground those frames must stay (m)
    CLEARANCE = 0.02

    def __init__(self, human: HumanModel, fall_height: float) -> None:
        self.human = human
        self.fall_height = fall_height
        q_stand = human.standing_configuration()
        self.standing_pelvis_height = float(q_stand[human.index("pelvis_ty")])

    def __call__(self, state: PlantState) -> None:
        human, q = self.human, state.q
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(state.v))):
            raise Fell("plant state became non-finite")
        pelvis = q[human.index("pelvis_ty")]
        if pelvis < self.fall_height * self.standing_pelvis_height:
            raise Fell(f"pelvis height {pelvis:.3f} m fell below {self.fall_height:g} x "
                       "standing")
        for frame, name in self.FRAMES.items():
            if human.frame_position(q, frame)[2] < self.CLEARANCE:
                raise Fell(f"{name} touched the ground")


@dataclass(frozen=True)
class WalkOutcome:
    """``status`` (``"ok"``, ``"fell"``, ``"infeasible"``) and why."""

    status: str = "ok"
    message: str = ""


class PhaseMachine:
    """Runs phases one after the other on a walk.

    Parameters
    ----------
    reference_tolerance_pct
        A walk whose every phase ended as planned but that missed a reference by more than
        this (%) is ``"infeasible"``.
    """

    def __init__(self, reference_tolerance_pct: float) -> None:
        self.reference_tolerance_pct = reference_tolerance_pct

    def run(self, run: WalkRun, plan: GaitPlan,
            schedule: Iterable[tuple[Phase, StepReference]], steps: int) -> WalkOutcome:
        """Run every phase of ``schedule`` (``begin``, ``sample`` until it is over,
        ``end``) until one does not end as planned or the walker falls; then judge the
        ``steps`` steps' references."""
        outcome, step = WalkOutcome(), None
        try:
            for phase, step in schedule:
                phase.begin(run, plan, step)
                while not phase.sample(run):
                    pass
                end = phase.end(run)
                if not end.ok:
                    outcome = WalkOutcome("infeasible", end.message)
                    break
        except Fell as exc:
            outcome = WalkOutcome("fell", str(exc))
            if run.phase_open():
                run.end_phase()
            last = run.step_reports[-1] if run.step_reports else None
            if last is not None and last.com_velocity is None and step is not None:
                # it fell in a double support: the COM velocity where the walk stopped
                last.com_velocity = ReferenceCheck(step.com_velocity, run.achieved_com_velocity(),
                                                   at="fall")
        run.report(done=True)
        if outcome.status != "ok":
            return outcome
        if len(run.step_reports) < steps:
            return WalkOutcome("infeasible", outcome.message)
        worst = max((abs(e) for r in run.step_reports for e in r.errors_pct()), default=0.0)
        if worst > self.reference_tolerance_pct:
            return WalkOutcome("infeasible", f"a reference was missed by {worst:.1f} % (more "
                                             f"than {self.reference_tolerance_pct:g} %)")
        return outcome
