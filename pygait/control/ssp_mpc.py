"""Single-support end-point MPC (Eq. 5.5): reach the reference step length at touch-down.

Controlled moments (:data:`~pygait.internal.ssp.SSP_COORDINATES` order): stance ankle, swing
hip, swing knee, swing ankle. Objective ``((f_sl(x_N) - R_sl) / 1 cm)^2`` (a residual, for
the Gauss-Newton SQP) plus the documented effort term (:mod:`pygait.control.mpc`). Path
constraints (Eq. 5.5): the swing heel and toe stay above the ground at every predicted sample
and the heel touches down at the phase end
(``d <= heel height <= d + touchdown_tolerance`` at ``N``). The step length is where the
heel is at ``N`` (``landing="end"``, the dissertation's ``f_sl``) or where it meets the
ground ``d``, extrapolated along its final velocity (``landing="ground"``): a heel that
ends its plan ``h`` above the ground still travels ``h v_x / |v_z|`` before the plant's
touch-down (docs/mpc.md, "Where the heel lands"). With ``com_velocity_weight`` ``w > 0`` the
residual has two more rows, ``w (v_COM(x_N) - R_v) / 1 cm/s`` in x and z: the COM velocity
at the phase end against a target (the habit's, :attr:`GaitPlan.ssp_end_velocity_ratio
<pygait.sim.walker.GaitPlan.ssp_end_velocity_ratio>`), which then enters the NLP as two
more parameters (docs/mpc.md, "The single support can end at the data's speed").
``d`` is the plant's ground in the model's frame (the walker passes how far the plant's
stance foot has sunk into its penalty ground, :meth:`SSPController.heights`; 0: the
model's own ground). At the phase start the
swing toe has just left the ground, so for the first samples the lower bound is relaxed to
the measured height (it may be a few mm below the ground). The model pins
a flat stance foot, which can transmit any ankle moment; the plant's foot cannot, it tips
about its heel or toe. So the stance-ankle moment is bounded by the centre-of-pressure
limits ``-x_toe W <= tau <= -x_heel W`` (``W`` body weight, ``x`` relative to the ankle,
``tau`` the net active + passive ankle moment). The default pivoting model has the toe side
of that in its dynamics (the foot rolls over its toe) but not the heel side (a foot rocking
back on its heel, toe up); ``heel_cop=True`` adds the heel bound ``tau <= -x_heel W`` (it
binds on the embedded default walker, and with a COM-velocity term; docs/mpc.md).
"""

from __future__ import annotations

import math

import casadi as cs
import numpy as np

from pygait.control.laguerre import Laguerre
from pygait.control.mpc import EndPointMPC, MomentLimits
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.ssp import SSP_COORDINATES, SSPModel
from pygait.internal.urdf_models import sagittal

__all__ = ["SSPController", "DEFAULT_SSP_LIMITS"]

#: predicted step lengths (:class:`SSPController` ``landing``)
LANDINGS = ("end", "ground")
#: m/s: the heel speed under which the landing extrapolation stops growing
LANDING_SPEED_FLOOR = 0.1

#: Moment and rate limits (stance ankle, swing hip, knee, ankle): about 1.5x the peaks of
#: healthy walking (Winter 2009: ankle plantarflexion ~1.6 N m/kg, hip/knee ~1 N m/kg for a
#: 73 kg walker) and a rate of torque development of a few kN m/s. The swing knee's bound
#: is on the *active* moment, below the up to 197 N m that subject01's own late swing needs
#: against the plant's knee damper; 200 N m (``WalkSettings.ssp_max_moments``) brings the
#: kinematics closer to the data and the COM velocity less often within 0.5 % (docs/mpc.md,
#: "The swing knee's bound").
DEFAULT_SSP_LIMITS = (MomentLimits(200.0, 3000.0), MomentLimits(150.0, 3000.0),
                      MomentLimits(150.0, 3000.0), MomentLimits(80.0, 2000.0))


class SSPController(EndPointMPC):
    """End-point MPC of a single support, on :class:`~pygait.internal.ssp.SSPModel`.

    Parameters
    ----------
    model
        The internal model (its stance side is the controller's).
    basis
        Laguerre basis of every joint (default ``a = 0.9, M = 6``: see docs/mpc.md for the
        fit to measured moments that chose it).
    limits
        Per joint :class:`MomentLimits`.
    effort_weight
        Weight of the effort regularisation.
    touchdown_tolerance
        Upper bound of the heel height at the phase end (m).
    landing
        The predicted step length: ``"end"`` (the heel at the phase end, Eq. 5.5's
        ``f_sl``) or ``"ground"`` (where the heel meets the plant's ground, extrapolated
        along the heel's final velocity; see the module docstring).
    relaxed_samples
        Samples at the phase start whose foot-height bound is the measured height.
    clearance, approach_samples
        Swing heel and toe stay ``clearance`` (m) above the ground except in the first
        ``relaxed_samples`` and the last ``approach_samples`` before touch-down.
    min_swing_knee
        Lower bound of the predicted swing knee angle (rad): its range of motion.
    com_velocity_weight
        Weight of the COM-velocity end-point term (0: none; see the module docstring).
    heel_cop
        With the pivoting model, also bound the stance-ankle moment by the heel side of
        the centre-of-pressure limits.
    touchdown_speed
        ``(vx_max, vz_max)`` (m/s): at touch-down the swing heel moves forward at most
        ``vx_max`` and down at most ``vz_max`` (``None``: no bound; Eq. 5.5 has none).
    """

    def __init__(self, model: SSPModel, basis: Laguerre | None = None,
                 limits: tuple[MomentLimits, ...] = DEFAULT_SSP_LIMITS,
                 effort_weight: float = 1e-3, touchdown_tolerance: float = 0.003,
                 relaxed_samples: int = 4, substeps: int = 1, max_iter: int = 8,
                 clearance: float = 0.01, approach_samples: int = 8,
                 min_swing_knee: float = 0.0,
                 touchdown_speed: tuple[float, float] | None = (0.8, 0.3),
                 landing: str = "end", com_velocity_weight: float = 0.0,
                 heel_cop: bool = False) -> None:
        if landing not in LANDINGS:
            raise ValueError(f"landing must be one of {LANDINGS}, got {landing!r}")
        basis = basis or Laguerre(0.9, 6)
        scale = np.array([lim.max_moment for lim in limits])
        super().__init__(SSP_COORDINATES, (basis,) * 4, limits, MPC_SAMPLE, effort_weight,
                         scale, max_iter)
        self.model = model
        self.touchdown_tolerance = float(touchdown_tolerance)
        self.landing = landing
        self.relaxed_samples = int(relaxed_samples)
        self.clearance = float(clearance)
        self.approach_samples = int(approach_samples)
        self.min_swing_knee = float(min_swing_knee)
        self.touchdown_speed = None if touchdown_speed is None else tuple(
            float(v) for v in touchdown_speed)
        self.substeps = int(substeps)
        self._outputs = model.outputs
        self.n_state = 2 * model.nq
        self.heel_cop = bool(heel_cop)
        self.com_velocity_weight = float(com_velocity_weight)
        if not (math.isfinite(self.com_velocity_weight) and self.com_velocity_weight >= 0):
            raise ValueError(f"com_velocity_weight must be >= 0, got {com_velocity_weight}")
        # the plant's ground in the model's frame (SSPController.heights), and with a
        # COM-velocity term its target (x, z)
        self.n_param = 3 if self.com_velocity_weight else 1
        self.pivot = model.nq == 5
        #: heel and toe x relative to the ankle (m), for the centre-of-pressure bounds
        self.heel_x = float(sagittal(model.subject.heel)[0])
        self.toe_x = float(sagittal(model.subject.toe)[0])
        n, o = model.nq, model.nq - 4
        xs = cs.SX.sym("x", 2 * n)
        self._passive_ankle = cs.Function(
            "passive_stance_ankle", [xs], [model.passive.torque(xs[o:n], xs[n + o:])[0]])
        heel = model.point("swing_heel")
        self._heel_velocity = cs.Function(
            "swing_heel_velocity", [xs], [cs.jtimes(heel(xs), xs[:n], xs[n:])])

    def _step_function(self) -> cs.Function:
        # the ground parameter does not enter the dynamics, only the landing output
        step = self.model.predictor(substeps=self.substeps)
        x, u = cs.SX.sym("x", self.n_state), cs.SX.sym("u", self.n_u)
        dt, ground = cs.SX.sym("dt"), cs.SX.sym("ground", self.n_param)
        return cs.Function("ssp_step", [x, u, dt, ground], [step(x, u, dt)])

    def solve(self, x0, samples, reference, u_prev, extra=None, context=None, prior=None):
        """:meth:`EndPointMPC.solve`, with the ground of ``context`` (from
        :meth:`heights`) as the NLP's parameter unless ``extra`` gives it; with a
        COM-velocity term, ``context["com_velocity_target"]`` (x, z; m/s) as well."""
        if extra is None:
            extra = [(context or {}).get("ground", 0.0)]
            if self.com_velocity_weight:
                target = (context or {}).get("com_velocity_target")
                if target is None:
                    raise ValueError("a COM-velocity term needs context['com_velocity_target']")
                extra += [float(target[0]), float(target[1])]
            extra = np.array(extra)
        return super().solve(x0, samples, reference, u_prev, extra=extra, context=context,
                             prior=prior)

    def _phase_terms(self, X, U, x0, extra, reference, horizon, aux):
        out = self._outputs.map(horizon)
        step_length, heel, toe, _com, _vcom = out(X)
        final = X[:, -1]
        sl_end, heel_end, _toe_end, _c, vcom_end = self._outputs(final)
        heel_velocity = self._heel_velocity(final)
        vx, vz = heel_velocity[0], heel_velocity[1]
        if self.landing == "ground":
            # the heel still travels h v_x / |v_z| before it meets the ground; the 0.1 m/s
            # keeps a heel that hovers (v_z ~ 0) from an infinite step
            sl_end = sl_end + (heel_end - extra[0]) * vx / cs.sqrt(
                vz ** 2 + LANDING_SPEED_FLOOR ** 2)
        residual = (sl_end - reference) / 0.01
        if self.com_velocity_weight:
            w = self.com_velocity_weight
            residual = cs.vertcat(residual, w * (vcom_end[0] - extra[1]) / 0.01,
                                  w * (vcom_end[1] - extra[2]) / 0.01)
        path = [(heel.T, "heel"), (toe.T, "toe"), (heel_end, "touchdown"),
                (-heel_end, "touchdown_max")]
        if self.touchdown_speed is not None:
            # a soft landing: the plant's heel pad is heavily damped (Table 2.3), so a heel
            # that arrives fast stops dead and takes the body's momentum with it
            path += [(vz + self.touchdown_speed[1], "touchdown_vz"),
                     (self.touchdown_speed[0] - vx, "touchdown_vx")]
        # the flat stance foot must not tip: centre of pressure between heel and toe
        # (tau_ankle = -x_cop F_z, F_z ~ body weight; docs/mpc.md)
        weight = self.model.total_mass * 9.81
        o = self.model.nq - 4
        # the net ankle moment (active + passive) decides where the centre of pressure is
        start = cs.horzcat(x0, X[:, :-1])
        net = (U[0, :] + self._passive_ankle.map(horizon)(start)).T
        if self.pivot:
            # the foot's roll over its toe is in the model: keep the heel out of the ground,
            # and with heel_cop the foot from rocking back on its heel
            path.append((X[0, :].T, "heel_rise"))
            if self.heel_cop:
                path.append(((-self.heel_x * weight - net) / 100.0, "cop_heel"))
        else:
            path += [((net + self.toe_x * weight) / 100.0, "cop_toe"),
                     ((-self.heel_x * weight - net) / 100.0, "cop_heel")]
        path.append((X[o + 2, :].T - self.min_swing_knee, "swing_knee"))  # no hyperextension
        predicted = {"step_length": sl_end, "heel_height": heel_end, "com_velocity": vcom_end[0]}
        return residual, path, predicted

    def _graph_options(self) -> tuple:
        return (self.substeps, self.min_swing_knee, self.touchdown_speed, self.landing,
                self.com_velocity_weight, self.heel_cop)

    def _bounds(self, kind, size, active, context):
        ground = context.get("ground", 0.0)  # the plant's, in the model's frame
        if kind == "touchdown":
            return np.full(1, ground)
        if kind == "heel_rise":
            return np.full(size, -0.02)  # rad: the soft heel pad lets it dip a little
        if kind.startswith("cop") or kind in ("swing_knee", "touchdown_vz", "touchdown_vx"):
            return np.zeros(size)
        if kind == "touchdown_max":
            return np.full(1, -ground - self.touchdown_tolerance)
        start = context.get(f"{kind}_height", 0.0)
        lo = np.full(size, ground)
        # clearance in mid swing: a margin for what the ground estimate misses (the stance
        # heel's rise changes over the phase)
        lo[self.relaxed_samples:max(active - self.approach_samples, 0)] = ground + self.clearance
        lo[:self.relaxed_samples] = min(ground, start) - 1e-3
        return lo

    def heights(self, x0: np.ndarray, ground: float = 0.0) -> dict:
        """The foot-height bounds' context: the measured swing heel/toe heights, and the ground.

        Parameters
        ----------
        x0
            Internal-model state.
        ground
            Height of the plant's ground in the model's frame (m). The model's ground passes
            through its stance foot; the plant's stance foot sinks into its penalty ground,
            so the plant's ground lies that much higher (a few mm under body weight). The
            swing foot touches down on, and must clear, the plant's ground.

        Returns
        -------
        dict
            ``heel_height``, ``toe_height`` (model frame, m) and ``ground``.
        """
        _sl, heel, toe, _c, _v = self._outputs(x0)
        return {"heel_height": float(heel), "toe_height": float(toe), "ground": float(ground)}
