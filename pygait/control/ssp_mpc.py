"""Single-support end-point MPC (Eq. 5.5): reach the reference step length at touch-down.

Controlled moments (:data:`~pygait.internal.ssp.SSP_COORDINATES` order): stance ankle, swing
hip, swing knee, swing ankle. The problem (:mod:`pygait.control.terms`):

* end point: the step length where the swing heel meets the plant's ground
  (:class:`~pygait.control.terms.StepLengthAtLanding`), per cm;
* path: the swing heel and toe above the ground, by a clearance in mid swing; the heel on
  the ground, at most ``touchdown_band`` above it, and landing softly at the phase end; the
  stance heel out of the ground (the model's stance foot rolls over its toe); the swing knee
  not hyperextended, and at touch-down near the stance knee's posture reference.

The plant's ground in the model's frame is the NLP's parameter: the model's ground passes
through its stance toe, and the plant's stance foot sinks a few mm into its penalty ground,
so the plant's ground lies that much higher (:meth:`SSPController.context`'s ``ground``,
from :class:`~pygait.control.phases.SingleSupport`).
"""

from __future__ import annotations

import casadi as cs
import numpy as np

from pygait.control.laguerre import Laguerre
from pygait.control.mpc import EndPointMPC, MomentLimits
from pygait.control.terms import (
    Horizon,
    StanceHeelRise,
    StepLengthAtLanding,
    SwingFootClearance,
    SwingKneeAtTouchdown,
    SwingKneeRange,
    TouchdownBand,
    TouchdownHeight,
    TouchdownSpeed,
)
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.ssp import SSP_COORDINATES, SSPModel

__all__ = ["SSPController", "SSP_MAX_RATES"]

#: Rate bounds in units of ``m g L / sqrt(L / g)`` (:class:`~pygait.control.scale.BodyScale`):
#: stance ankle, swing hip, swing knee, swing ankle; a few kN m/s for an adult.
SSP_MAX_RATES = (1.376, 1.376, 1.376, 0.917)


class SSPController(EndPointMPC):
    """End-point MPC of a single support, on :class:`~pygait.internal.ssp.SSPModel` with a
    stance foot that rolls over its toe.

    Parameters
    ----------
    model
        The internal model (its stance side is the controller's).
    basis
        Laguerre basis of every joint.
    limits
        Per joint :class:`~pygait.control.mpc.MomentLimits`.
    effort_weight
        Weight of the effort regularisation.
    touchdown_band
        Upper bound of the heel height at the phase end (m).
    max_iter
        SQP iterations per solve.
    compiled
        Evaluate the predictor as compiled C (:class:`~pygait.control.mpc.EndPointMPC`).
    """

    def __init__(self, model: SSPModel, basis: Laguerre, limits: tuple[MomentLimits, ...],
                 effort_weight: float, touchdown_band: float, max_iter: int = 8,
                 compiled: bool = False) -> None:
        scale = np.array([lim.max_moment for lim in limits])
        terms = (StepLengthAtLanding(),)
        constraints = (SwingFootClearance("heel"), SwingFootClearance("toe"),
                       TouchdownHeight(), TouchdownBand(float(touchdown_band)),
                       TouchdownSpeed(), StanceHeelRise(-model.heel_support_depth),
                       SwingKneeRange(),
                       SwingKneeAtTouchdown())
        super().__init__(SSP_COORDINATES, (basis,) * 4, limits, MPC_SAMPLE, effort_weight,
                         scale, terms, constraints, max_iter, compiled=compiled)
        self.model = model
        self._model_outputs = model.outputs
        self.n_state = 2 * model.nq
        self.n_param = 1  # the plant's ground in the model's frame
        n = model.nq
        xs = cs.SX.sym("x", 2 * n)
        heel = model.point("swing_heel")
        self._heel_velocity = cs.Function(
            "swing_heel_velocity", [xs], [cs.jtimes(heel(xs), xs[:n], xs[n:])])
        self._stance_heel = model.point("stance_heel")

    def _step_function(self) -> cs.Function:
        # the ground parameter does not enter the dynamics
        step = self.model.predictor()
        x, u = cs.SX.sym("x", self.n_state), cs.SX.sym("u", self.n_u)
        dt, ground = cs.SX.sym("dt"), cs.SX.sym("ground", self.n_param)
        return cs.Function("ssp_step", [x, u, dt, ground], [step(x, u, dt)])

    def _sample_functions(self) -> tuple[cs.Function, ...]:
        return (self._model_outputs, self._heel_velocity, self._stance_heel)

    def _quantities(self, h: Horizon) -> None:
        outputs = self._use(self._model_outputs)
        _step_length, heel, toe, _com, _vcom = outputs.map(h.samples)(h.X)
        final = h.X[:, -1]
        step_length_end, heel_end, _toe, _c, vcom_end = outputs(final)
        velocity = self._use(self._heel_velocity)(final)
        stance_heel = self._use(self._stance_heel).map(h.samples)(h.X)
        o = self.model.nq - 4
        h.quantities.update(heel_path=heel, toe_path=toe, step_length_end=step_length_end,
                            heel_end=heel_end, heel_vx=velocity[0], heel_vz=velocity[1],
                            com_velocity_end=vcom_end[0], swing_knee_path=h.X[o + 2, :],
                            stance_heel_path=stance_heel[1, :])

    def _outputs(self, h: Horizon) -> dict:
        return {"heel_height": h["heel_end"]}

    def parameters(self, context: dict) -> np.ndarray:
        """The NLP's parameters of a sample's ``context`` (:meth:`context`): the ground."""
        return np.array([context.get("ground", 0.0)])

    def solve_sample(self, x0: np.ndarray, samples: int, reference: float, u_prev: np.ndarray,
                     context: dict, prior: np.ndarray | None = None):
        """:meth:`~pygait.control.mpc.EndPointMPC.solve` with the plant's ground of
        ``context`` (from :meth:`context`) as the NLP's parameter."""
        return self.solve(x0, samples, reference, u_prev, params=self.parameters(context),
                          context=context, prior=prior)

    def context(self, x0: np.ndarray, ground: float = 0.0, knee_reference: float = 0.0
                ) -> dict:
        """A sample's measured context of the constraints' bounds.

        Parameters
        ----------
        x0
            Internal-model state.
        ground
            Height of the plant's ground in the model's frame (m).
        knee_reference
            The stance knee's posture reference (rad), where the swing knee lands.

        Returns
        -------
        dict
            ``heel_height``, ``toe_height`` (model frame, m), ``ground`` and
            ``knee_reference``.
        """
        _sl, heel, toe, _c, _v = self._model_outputs(x0)
        return {"heel_height": float(heel), "toe_height": float(toe), "ground": float(ground),
                "knee_reference": float(knee_reference)}
