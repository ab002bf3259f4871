"""Double-support end-point MPC (Eq. 5.6): reach the reference COM velocity at toe-off.

Controlled moments (:data:`~pygait.internal.dsp.DSP_INPUTS` order): trailing ankle, trailing
knee, leading knee, leading ankle; the hips are the PD loops' (Sec. 5.5). Objective
``((v_COM,x(x_N) - R_v) / 1 cm/s)^2`` plus the effort term (:mod:`pygait.control.mpc`).

The model is a :class:`~pygait.internal.dsp.DSPModel` (the leading foot pinned: flat, or at
its heel) or a :class:`~pygait.internal.dsp_contact.DSPContactModel` (the walker's default:
the leading foot free on the plant's contact, whose parameters -- ground and anchors -- the
walker measures every sample). A pinned model can get a *pulling* ground wrong, so its
leading-foot multiplier is constrained to push (``lambda_z >= 0`` at every predicted sample,
which Eq. 5.6 leaves implicit); a pinned flat foot also bounds the ankle moments by its
centre-of-pressure limits (the trailing foot carrying ``W - lambda_z``). With a foot that
turns about its heel or is free, the leading toe stays out of the ground and is down by the
end. ``min_lead_load``: weight acceptance, the leading foot's vertical force at the last
sample at least that fraction of the body weight. ``trailing_ankle_weight`` adds a second
end-point row, the trailing ankle's angle at the phase end against a target (the habit's),
``w (a_N - a_target) / 1 deg``; the target is the NLP's last parameter.
``velocity_ceiling``: the COM velocity at no predicted sample above
``R_v + ceiling |R_v|`` (or above the current velocity, where that is higher), so that the
plan approaches the reference from below instead of overshooting it and braking back.
"""

from __future__ import annotations

import math

import casadi as cs
import numpy as np

from pygait.control.laguerre import Laguerre
from pygait.control.mpc import EndPointMPC, MomentLimits
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.dsp import DSP_INPUTS, DSPModel
from pygait.internal.dsp_contact import DSPContactModel
from pygait.internal.urdf_models import sagittal

__all__ = ["DSPController", "DEFAULT_DSP_LIMITS"]

#: Moment and rate limits (trailing ankle, trailing knee, leading knee, leading ankle);
#: see :data:`~pygait.control.ssp_mpc.DEFAULT_SSP_LIMITS`. The trailing leg's are above
#: that rule: the data's motion on this plant needs active moments of up to 195 N m at the
#: trailing knee (subject01's inverse-dynamics moments minus the plant's passive ones,
#: ``pygait.sim.plans.nominal_from_trial``), and 250 N m at the trailing ankle walked
#: both walkers more reliably than 200 or 300 (docs/mpc.md, "Where the heel lands").
#: ``WalkSettings.dsp_max_moments`` overrides the moments.
DEFAULT_DSP_LIMITS = (MomentLimits(250.0, 3000.0), MomentLimits(200.0, 3000.0),
                      MomentLimits(120.0, 3000.0), MomentLimits(120.0, 3000.0))


class DSPController(EndPointMPC):
    """End-point MPC of a double support, on :class:`~pygait.internal.dsp.DSPModel` or
    :class:`~pygait.internal.dsp_contact.DSPContactModel`.

    Parameters
    ----------
    model
        The internal model (its leading side is the controller's).
    basis
        Laguerre basis of every joint (default ``a = 0.7, M = 6``, docs/mpc.md).
    limits
        Per joint :class:`MomentLimits`.
    effort_weight
        Weight of the effort regularisation.
    substeps, max_iter
        Predictor substeps per sample; SQP iterations per solve.
    min_lead_load
        Weight acceptance (fraction of the body weight on the leading foot at the end; 0:
        none).
    lead_knee_max
        Upper bound of the leading knee's flexion at every predicted sample (rad; ``None``:
        none). The leading knee is the next single support's stance knee: folded, it
        starts that phase bent (docs/mpc.md, "The leading knee kept from folding").
    trailing_min_load
        The trailing toe pushes with at least this fraction of the body weight at every
        predicted sample (``None``: no bound). The model pins the toe, and a pin can pull;
        the plant's toe cannot. Its force is the vertical impulse the model's COM takes
        over the sample less the leading foot's (the mean of its forces at the sample's two
        ends) and gravity's.
    lead_path_load
        Weight acceptance along the phase: the leading foot's vertical force at least this
        fraction of the body weight at every predicted sample (0: none). On the free-foot
        model the first sample's force is fixed by the current state, so the bound starts
        at the second.
    trailing_ankle_weight
        Weight ``w`` of the trailing-ankle end-point row (0: none), per degree against the
        COM velocity's per cm/s; :meth:`solve` then needs
        ``context["trailing_ankle_target"]`` (rad).
    velocity_ceiling
        The COM velocity stays at or below ``R_v + velocity_ceiling |R_v|`` at every
        predicted sample (``R_v`` the reference), or at or below the current velocity where that is
        higher (``None``: no bound). Eq. 5.6 constrains only the end; a plan that
        overshoots and means to brake back leaves the phase past the reference when it
        ends early (docs/mpc.md, "A ceiling on the double support's speed").
    predictor_method
        The model's ``predictor(method=...)`` (``None``: the model's default; for the
        free-foot model ``"extrapolated"``, second order).
    """

    def __init__(self, model: DSPModel | DSPContactModel, basis: Laguerre | None = None,
                 limits: tuple[MomentLimits, ...] = DEFAULT_DSP_LIMITS,
                 effort_weight: float = 1e-3, substeps: int = 1, max_iter: int = 8,
                 min_lead_load: float = 0.0, lead_knee_max: float | None = None,
                 predictor_method: str | None = None,
                 trailing_min_load: float | None = None,
                 lead_path_load: float = 0.0, trailing_ankle_weight: float = 0.0,
                 velocity_ceiling: float | None = None) -> None:
        basis = basis or Laguerre(0.7, 6)
        scale = np.array([lim.max_moment for lim in limits])
        super().__init__(DSP_INPUTS, (basis,) * 4, limits, MPC_SAMPLE, effort_weight, scale,
                         max_iter)
        self.model = model
        self.n_state = 2 * model.nq
        self.trailing_ankle_weight = float(trailing_ankle_weight)
        if not (math.isfinite(self.trailing_ankle_weight) and self.trailing_ankle_weight >= 0):
            raise ValueError(f"trailing_ankle_weight must be >= 0, got {trailing_ankle_weight}")
        # the model's parameters, and with a trailing-ankle term its target
        self.n_param = model.n_param + (1 if self.trailing_ankle_weight else 0)
        #: the leading foot is free on the plant's contact (DSPContactModel)
        self.free_foot = model.leading_foot == "contact"
        self.foot_flat = 0.01  # m: leading toe height at the end of the phase, at most
        if model.leading_foot in ("heel", "contact"):
            qs = cs.SX.sym("q", model.nq)
            self._lead_toe = cs.Function(
                "lead_toe_height", [qs], [model.backend.frame_position("lead_toe")(qs)[2]])
        self.substeps = int(substeps)
        self.predictor_method = predictor_method
        self.min_lead_load = float(min_lead_load)
        self.trailing_min_load = (None if trailing_min_load is None
                                  or math.isinf(trailing_min_load) else float(trailing_min_load))
        self.lead_knee_max = None if lead_knee_max is None else float(lead_knee_max)
        self.lead_path_load = float(lead_path_load)
        self.velocity_ceiling = None if velocity_ceiling is None else float(velocity_ceiling)
        if self.velocity_ceiling is not None and not (
                math.isfinite(self.velocity_ceiling) and self.velocity_ceiling >= 0):
            raise ValueError(f"velocity_ceiling must be >= 0 or None, got {velocity_ceiling}")
        self.heel_x = float(sagittal(model.subject.heel)[0])
        self.toe_x = float(sagittal(model.subject.toe)[0])
        n = model.nq
        xs = cs.SX.sym("x", 2 * n)
        angle, rate = model._angles(xs[:n], xs[n:])
        self._passive = cs.Function("passive_dsp", [xs], [model.passive.torque(angle, rate)])
        self._lead_knee = cs.Function("lead_knee_angle", [xs[:n]],
                                      [angle[DSP_INPUTS.index("lead_knee")]])
        self._trail_ankle = cs.Function("trail_ankle_angle", [xs[:n]],
                                        [angle[DSP_INPUTS.index("trail_ankle")]])

    def _step_function(self):
        if self.predictor_method is None:
            step = self.model.predictor(substeps=self.substeps)
        else:
            step = self.model.predictor(substeps=self.substeps, method=self.predictor_method)
        if self.n_param == self.model.n_param:
            return step
        # the target parameter does not enter the dynamics
        x, u = cs.SX.sym("x", self.n_state), cs.SX.sym("u", self.n_u)
        dt, p = cs.SX.sym("dt"), cs.SX.sym("p", self.n_param)
        return cs.Function("dsp_step_target", [x, u, dt, p],
                           step(x, u, dt, p[:self.model.n_param]))

    def solve(self, x0, samples, reference, u_prev, extra=None, context=None, prior=None):
        """:meth:`EndPointMPC.solve`; with a trailing-ankle term the target
        ``context["trailing_ankle_target"]`` (rad) joins the model's parameters ``extra``."""
        if self.trailing_ankle_weight:
            target = (context or {}).get("trailing_ankle_target")
            if target is None:
                raise ValueError("a trailing-ankle term needs "
                                 "context['trailing_ankle_target']")
            model_part = np.zeros(0) if extra is None else np.asarray(extra, float)
            extra = np.concatenate([model_part, [float(target)]])
        return super().solve(x0, samples, reference, u_prev, extra=extra, context=context,
                             prior=prior)

    def _phase_terms(self, X, U, x0, extra, reference, horizon, aux):
        outputs = self.model.outputs
        target = extra[self.model.n_param:]  # the trailing ankle's, or empty
        extra = extra[:self.model.n_param]  # the model's parameters
        _com, vcom, _phi, _dphi = outputs(X[:, -1], extra)
        residual = (vcom[0] - reference) / 0.01
        if self.trailing_ankle_weight:
            ankle = self._trail_ankle(X[:self.model.nq, -1])
            residual = cs.vertcat(residual, self.trailing_ankle_weight
                                  * (ankle - target[0]) / math.radians(1.0))
        lam = aux[0]  # (2, horizon): force on the leading leg at the start of each sample
        path = [(lam[1, :].T / 100.0, "push")]
        # both feet must not tip: centre of pressure between heel and toe (as in single
        # support); the trailing foot carries what the leading one does not (static split)
        weight = self.model.total_mass * 9.81
        f_lead, f_trail = lam[1, :].T, weight - lam[1, :].T
        start = cs.horzcat(x0, X[:, :-1])
        passive = self._passive.map(horizon)(start)  # (4, horizon), DSP_INPUTS order
        net = U + passive
        for moment, force, side in ((net[3, :].T, f_lead, "lead"),
                                    (net[0, :].T, f_trail, "trail")):
            if side == "trail" and self.model.trailing_foot in ("toe", "contact"):
                continue  # the toe pivot is in the model: the foot tips as it does
            if side == "lead" and self.model.leading_foot in ("heel", "contact"):
                continue  # the leading foot turns about its heel (or is free) in the model
            path += [((moment + self.toe_x * force) / 100.0, f"cop_toe_{side}"),
                     ((-self.heel_x * force - moment) / 100.0, f"cop_heel_{side}")]
        if self.model.trailing_foot == "toe":
            path.append((X[0, :].T, "heel_rise"))  # the trailing heel stays above ground
        # (a free trailing foot's heel is on the contact law: the model keeps it up)
        if self.model.leading_foot in ("heel", "contact"):
            n = self.model.nq
            toe = self._lead_toe.map(horizon)(X[:n, :])
            if self.free_foot:
                toe = toe - extra[0]  # above the plant's ground
            # the leading toe stays out of the ground and is down (foot flat) at the end,
            # so that the next single support starts on a flat stance foot
            path += [(toe.T, "lead_toe"), (self.foot_flat - toe[-1], "foot_flat")]
        first = 1 if self.free_foot else 0
        if self.lead_path_load and horizon > first:
            # the free foot's force at the first sample is the current state's (a penalty
            # law): the floor starts after it; a pin's multiplier depends on the moments too
            path.append((lam[1, first:].T / weight - self.lead_path_load, "lead_path_load"))
        if self.lead_knee_max is not None:
            knee = self._lead_knee.map(horizon)(X[:self.model.nq, :])
            path.append(((self.lead_knee_max - knee.T), "lead_knee_max"))
        if self.trailing_min_load is not None:
            # the trailing toe only pushes: m dv_z = (F_toe + F_lead - m g) dt per sample
            vz = outputs.map(horizon)(X, cs.repmat(extra, 1, horizon))[1][1, :]
            dv = vz - cs.horzcat(outputs(x0, extra)[1][1], vz[:, :-1])
            lead = 0.5 * (lam[1, :] + cs.horzcat(lam[1, 1:], lam[1, -1]))
            mass = self.model.total_mass
            toe = mass * dv + (mass * 9.81 - lead - self.trailing_min_load * weight) * \
                self.sample_lengths
            path.append((toe.T / (100.0 * MPC_SAMPLE), "trail_load"))
        if self.velocity_ceiling is not None:
            # approach the reference from below: no predicted sample faster than the
            # ceiling, or than now where the COM is already past it
            v_now = outputs(x0, extra)[1][0]
            v_path = outputs.map(horizon)(X, cs.repmat(extra, 1, horizon))[1][0, :]
            ceiling = cs.fmax(reference + self.velocity_ceiling * cs.fabs(reference), v_now)
            path.append(((ceiling - v_path.T) / 0.01, "velocity_ceiling"))
        if self.min_lead_load:
            # weight acceptance: the leading foot carries a share of the body weight when
            # the double support ends (the force at the start of the last sample)
            path.append((lam[1, -1] / weight - self.min_lead_load, "lead_load"))
        return residual, path, {"com_velocity": vcom[0], "lead_force_z": lam[1, 0]}

    def _graph_options(self) -> tuple:
        return (self.substeps, self.predictor_method, self.foot_flat, self.min_lead_load,
                self.lead_knee_max, self.trailing_min_load, self.lead_path_load,
                self.trailing_ankle_weight, self.velocity_ceiling)

    def _bounds(self, kind, size, active, context):
        if kind == "lead_toe":
            return np.full(size, -0.005)
        if kind == "foot_flat":
            return np.zeros(size)
        if kind == "heel_rise":
            return np.full(size, -0.02)  # rad: a flat foot at heel strike may sit at ~0
        return np.zeros(size)
