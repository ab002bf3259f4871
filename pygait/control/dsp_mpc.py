"""Double-support end-point MPC (Eq. 5.6): reach the reference COM velocity at the phase end.

Controlled moments (:data:`~pygait.internal.dsp_contact.DSP_INPUTS` order): trailing ankle, trailing
knee, leading knee, leading ankle; the hips are the PD loops' (Sec. 5.5). The model is a
:class:`~pygait.internal.dsp_contact.DSPContactModel`: the trailing foot pivots about its
toe, the leading foot is free on the plant's penalty contact, whose parameters (the ground
and the contact anchors) the walker measures every sample. The problem
(:mod:`pygait.control.terms`):

* end point: the horizontal COM velocity (:class:`~pygait.control.terms.ComVelocityAtEnd`),
  per cm/s;
* path: the ground only pushes on the leading foot; the trailing heel out of the ground; the
  leading toe out of the ground and down by the end (a flat foot for the next single
  support); the leading knee, the next stance knee, below its bound; weight acceptance, the
  leading foot carrying a share of the body weight at the end.
"""

from __future__ import annotations

import math

import casadi as cs
import numpy as np

from pygait.control.laguerre import Laguerre
from pygait.control.mpc import EndPointMPC, MomentLimits
from pygait.control.terms import (
    ComVelocityAtEnd,
    Horizon,
    LeadingFootFlat,
    LeadingFootPushes,
    LeadingKneeBound,
    LeadingToeClear,
    TrailingHeelRise,
    TrailingToePushes,
    WeightAcceptance,
)
from pygait.core.gravity import GRAVITY
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.dsp_contact import DSP_INPUTS, DSPContactModel

__all__ = ["DSPController", "DSP_MAX_RATES"]

#: Rate bounds in units of ``m g L / sqrt(L / g)``: trailing ankle, trailing knee, leading
#: knee, leading ankle.
DSP_MAX_RATES = (1.376, 1.376, 1.376, 1.376)


class DSPController(EndPointMPC):
    """End-point MPC of a double support, on
    :class:`~pygait.internal.dsp_contact.DSPContactModel`.

    Parameters
    ----------
    model
        The internal model (its leading side is the controller's).
    basis
        Laguerre basis of every joint.
    limits
        Per joint :class:`~pygait.control.mpc.MomentLimits`.
    effort_weight
        Weight of the effort regularisation.
    lead_knee_max_deg
        Bound of the leading knee's flexion at every predicted sample (deg).
    min_lead_load
        Weight acceptance: the fraction of the body weight on the leading foot at the end.
    max_iter
        SQP iterations per solve.
    trailing_toe_pushes
        Also keep the trailing toe loaded (:class:`~pygait.control.terms.TrailingToePushes`;
        a stop's braking).
    compiled
        Evaluate the predictor as compiled C (:class:`~pygait.control.mpc.EndPointMPC`).
    """

    def __init__(self, model: DSPContactModel, basis: Laguerre,
                 limits: tuple[MomentLimits, ...], effort_weight: float,
                 lead_knee_max_deg: float, min_lead_load: float, max_iter: int = 8,
                 trailing_toe_pushes: bool = False, compiled: bool = False) -> None:
        scale = np.array([lim.max_moment for lim in limits])
        weight = model.total_mass * GRAVITY
        terms = (ComVelocityAtEnd(),)
        constraints = (LeadingFootPushes(), TrailingHeelRise(), LeadingToeClear(),
                       LeadingFootFlat(), LeadingKneeBound(math.radians(lead_knee_max_deg)),
                       WeightAcceptance(float(min_lead_load), weight))
        if trailing_toe_pushes:
            constraints += (TrailingToePushes(),)
        super().__init__(DSP_INPUTS, (basis,) * 4, limits, MPC_SAMPLE, effort_weight, scale,
                         terms, constraints, max_iter, compiled=compiled)
        self.model = model
        self.n_state = 2 * model.nq
        self.n_param = model.n_param
        n = model.nq
        xs = cs.SX.sym("x", 2 * n)
        angle, _rate = model.joint_angles(xs[:n], xs[n:])
        self._lead_knee = cs.Function("lead_knee_angle", [xs[:n]],
                                      [angle[DSP_INPUTS.index("lead_knee")]])
        qs = cs.SX.sym("q", n)
        self._lead_toe = cs.Function(
            "lead_toe_height", [qs], [model.backend.frame_position("lead_toe")(qs)[2]])

    def _step_function(self) -> cs.Function:
        return self.model.predictor()

    def _sample_functions(self) -> tuple[cs.Function, ...]:
        return (self.model.outputs, self._lead_toe, self._lead_knee)

    def _quantities(self, h: Horizon) -> None:
        outputs = self._use(self.model.outputs)
        _com, vcom = outputs(h.X[:, -1], h.params)
        n = self.model.nq
        # the leading toe's height above the plant's ground
        toe = self._use(self._lead_toe).map(h.samples)(h.X[:n, :]) - h.params[0]
        knee = self._use(self._lead_knee).map(h.samples)(h.X[:n, :])
        # the force on the leading leg at the start of each sample
        h.quantities.update(com_velocity_end=vcom[0], lead_force=h.aux[0],
                            lead_toe_path=toe, lead_knee_path=knee)
        if any(isinstance(c, TrailingToePushes) for c in self.constraints):
            # the COM's vertical velocity at the start and the end of every sample
            states = cs.horzcat(h.x0, h.X)
            vz = outputs.map(h.samples + 1)(
                states, cs.repmat(h.params, 1, h.samples + 1))[1][1, :]
            mass = self.model.total_mass
            impulse = mass * (vz[1:] - vz[:-1]) + \
                (mass * GRAVITY - h["lead_force"][1, :]) * h["dt"]
            h.quantities["trail_impulse_z"] = impulse / (100.0 * MPC_SAMPLE)
