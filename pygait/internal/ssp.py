"""Single-support internal model (Sec. 4.2): a stance leg rolling over its toe, a HAT point
mass at the hip and a 3-segment swing leg.

State ``x = [s; ds]`` with five coordinates, all plant angles with clinical signs:

* ``heel_rise``: the stance foot's pitch about its toe point on the ground (positive heel
  up);
* :data:`SSP_COORDINATES`: ``stance_ankle``, the plant's (relative) stance ankle angle;
  ``swing_hip``, the swing hip flexion relative to the upright HAT, i.e. the swing thigh's
  absolute pitch (as the dissertation's absolute angle theta_2); ``swing_knee``,
  ``swing_ankle``, the swing knee and ankle angles (relative).

Inputs ``u`` (:data:`SSP_COORDINATES` order): the plant's moments at the stance ankle, swing
hip, swing knee and swing ankle (N m, plant signs). The swing-hip moment acts between the
HAT and the swing thigh; the PD loop that holds the HAT upright passes its reaction to the
stance leg through the stance hip, so it is a generalised force on the swing thigh's pitch
and, with the opposite sign of its reaction, on the stance leg's rotation (``heel_rise +
stance_ankle``). The tree of :func:`~pygait.internal.urdf_models.ssp_urdf` uses the swing
hip *relative to the stance leg* (``t = T s``); the equations of motion are taken to ``s``
by the constant map ``T``: ``T^T M(Ts) T dds + T^T h(Ts, T ds) = B u + tau_passive(s, ds)
+ tau_heel(s, ds)``.

The dissertation's model pins the stance ankle over a flat foot (Eqs. 4.1, 4.11); this one
lets the foot roll over its toe, on a one-sided heel contact, so that the MPC can lift the
heel and push off before heel strike as the plant does (docs/internal_models.md).

Outputs (origin at the stance toe, x forward, z up): step length = swing heel x minus
stance heel x (as the plant measures it), swing heel and toe heights above the ground
through the stance toe, whole-body COM position and velocity.
"""

from __future__ import annotations

import pickle
from functools import cached_property

import casadi as cs
import numpy as np

from pygait.core.sides import LETTER, other_side
from pygait.internal.backend import GRAVITY, AdamBackend, BackendFactory
from pygait.internal.common import PassiveJoints, integrator_step, linearly_implicit_velocity
from pygait.internal.urdf_models import SSP_JOINTS, ssp_urdf
from pygait.plant.actuators import TorqueVelocity
from pygait.plant.parameters import PlantParameters, table_2_3
from pygait.subject.anthropometry import Subject

__all__ = ["SSPModel", "SSP_COORDINATES"]

#: The actuated coordinates, in the order of the inputs; the state has ``heel_rise`` first.
SSP_COORDINATES = ("stance_ankle", "swing_hip", "swing_knee", "swing_ankle")
#: Smoothing width of the stance heel's contact (m): the plant's penalty law on the heel
#: point's height ``z`` through the stance toe, ``kz (-z) - bz dz`` below the ground and
#: never pulling, with the plant's heel ``kz`` and ``bz`` (none when ``params.contact`` is
#: off).
HEEL_WIDTH = 5e-4


def _softplus(x: cs.SX, width: float) -> cs.SX:
    """``width log(1 + exp(x / width))``, a smooth ``max(x, 0)``, without overflow."""
    return cs.fmax(x, 0) + width * cs.log1p(cs.exp(-cs.fabs(x) / width))


class SSPModel:
    """Single-support internal model of a subject, for one stance side.

    Parameters
    ----------
    subject
        The walker (the same one the plant is built from).
    params
        Plant passive parameters; the joint springs/dampers of the four modelled joints are
        taken from them (default: :func:`~pygait.plant.parameters.table_2_3`).
    stance_side
        ``"right"`` or ``"left"``: which plant leg is the stance leg (it selects the
        passive parameters; geometry is symmetric).
    passive
        Override of the passive joint law (e.g. ``model.passive.without_damping()``).
    backend
        Factory ``(urdf, joint_names) -> SymbolicBackend``; :class:`AdamBackend` by default.
    """

    #: number of coordinates: ``heel_rise`` and :data:`SSP_COORDINATES`
    nq = 5

    def __init__(self, subject: Subject, params: PlantParameters | None = None,
                 stance_side: str = "left", passive: PassiveJoints | None = None,
                 backend: BackendFactory = AdamBackend) -> None:
        self.subject = subject
        params = params or table_2_3("ssp")
        heel = params.heel if params.contact else None
        #: the stance heel's contact: the plant's vertical stiffness (N/m) and damping
        #: (N s/m) and the smoothing width (m)
        self.heel = ((0.0, 0.0) if heel is None else
                     (float(heel.vertical_stiffness), float(heel.vertical_damping))) + (
                         HEEL_WIDTH,)
        #: how far the plant's heel pad gives under the whole body's weight (m): the depth
        #: the stance heel may reach (0 without a ground)
        self.heel_support_depth = 0.0
        self.stance_side = stance_side
        self.swing_side = other_side(stance_side)
        st, sw = LETTER[stance_side], LETTER[self.swing_side]
        #: the plant joints of the four inputs
        self.plant_joints = (f"ankle_angle_{st}", f"hip_flexion_{sw}", f"knee_angle_{sw}",
                             f"ankle_angle_{sw}")
        # a load-dependent set: the stance leg carries the body, the swing leg nothing
        params = params.with_loads((stance_side,))
        self.passive = passive or PassiveJoints.from_parameters(params, subject,
                                                                self.plant_joints)
        self.urdf = ssp_urdf(subject)
        self.backend = backend(self.urdf, SSP_JOINTS)
        #: tree coordinates t = T s: the tree's swing hip is the thigh's angle relative to the
        #: stance leg, whose pitch is -(heel_rise + stance_ankle).
        T = np.eye(self.nq)
        T[2, :2] = 1.0
        self.T = T
        #: generalised forces = B u (inputs: stance ankle, swing hip, knee, ankle); the
        #: swing-hip moment's reaction on the stance leg's rotation s[0] + s[1]
        B = np.zeros((self.nq, 4))
        B[1:, :] = np.eye(4)
        B[:2, 1] += 1.0
        self.B = B
        #: the inputs' moment generators, as the plant's (None: ideal)
        self.actuators = TorqueVelocity(self.plant_joints) if params.torque_velocity else None
        self.total_mass = self.backend.total_mass
        if self.heel[0] > 0.0:
            self.heel_support_depth = float(-GRAVITY[2]) * self.total_mass / self.heel[0]

    def same_dynamics(self, other: SSPModel) -> bool:
        """Whether ``other`` is the same model up to the plant joints it stands for (the
        left and right stance models of a symmetric walker): its MPC graphs can be shared."""
        return (isinstance(other, SSPModel) and self.urdf == other.urdf
                and pickle.dumps(self.subject) == pickle.dumps(other.subject)
                and self.passive.same_law(other.passive) and self.heel == other.heel
                and np.array_equal(self.B, other.B)
                and (self.actuators is None) == (other.actuators is None))

    # ------------------------------------------------------------------ symbols
    @cached_property
    def _sym(self) -> dict:
        s = cs.SX.sym("s", self.nq)
        ds = cs.SX.sym("ds", self.nq)
        u = cs.SX.sym("u", 4)
        T = cs.DM(self.T)
        t, dt_ = T @ s, T @ ds
        M = T.T @ self.backend.mass_matrix()(t) @ T
        h = T.T @ self.backend.bias()(t, dt_)
        return {"s": s, "ds": ds, "u": u, "t": t, "dt": dt_, "M": M, "h": h}

    def _point(self, frame: str) -> cs.SX:
        return self.backend.frame_position(frame)(self._sym["t"])

    @cached_property
    def _com(self) -> cs.SX:
        tree = self.backend.com_position()(self._sym["t"])
        return self.backend.total_mass * tree / self.total_mass

    def _forces(self, linear_damping: bool = True) -> cs.SX:
        """Generalised forces: inputs (through the moment generators), passive joint
        moments and the heel contact.

        ``linear_damping=False`` leaves out what the semi-implicit step takes implicitly:
        the joints' linear damping and the heel contact's damping.
        """
        S = self._sym
        s, ds = S["s"], S["ds"]
        passive = self.passive.torque(s[1:], ds[1:], linear_damping=linear_damping)
        tau = self._active + cs.vertcat(cs.SX.zeros(1), passive)
        if self.heel[0] > 0.0:
            force, rate_slope = self._heel_force
            if not linear_damping:
                # its damping, taken at v+ with the slope in D: the rest held
                force = force - rate_slope * ds[0]
            tau[0] += force
        return tau

    @cached_property
    def _heel_force(self) -> tuple[cs.SX, cs.SX]:
        """The stance heel contact's generalised force on the heel rise and its slope in
        the heel rise's rate (N m, N m s/rad).

        The plant's penalty law on the heel point's height ``z``: ``kz (-z) - bz dz`` below
        the ground, never pulling, each one-sided condition smoothed over the width ``w``
        (``kz w`` in force) and the whole faded out above the ground by ``sigmoid(-z/w)``;
        it acts on the heel rise through ``dz/dheel_rise``.
        """
        k, b, w = self.heel
        z, slope = self._heel_height
        rate = self._sym["ds"][0]
        below = 1 / (1 + cs.exp(z / w))  # sigmoid(-z / w)
        law = k * _softplus(-z, w) - b * slope * rate * below
        force = below * _softplus(law, k * w) * slope
        return force, cs.jacobian(force, rate)

    @cached_property
    def _heel_height(self) -> tuple[cs.SX, cs.SX]:
        """The stance heel point's height through the stance toe and its slope in
        ``heel_rise`` (m, m/rad)."""
        z = self._point("stance_heel")[2]
        return z, cs.jacobian(z, self._sym["s"][0])

    @cached_property
    def _active(self) -> cs.SX:
        """The inputs' generalised force, ``B u`` through the moment generators."""
        S = self._sym
        B = cs.DM(self.B)
        if self.actuators is None:
            return B @ S["u"]
        # the rate each input does work at: B^T ds (the swing hip's is the thigh's relative
        # to the stance leg)
        return B @ self.actuators.symbolic(S["u"], B.T @ S["ds"])

    def _implicit_terms(self) -> tuple[cs.SX, cs.SX]:
        """``(D, K)``: damping and stiffness the semi-implicit step takes implicitly.

        The joints' linear damping and, on the heel rise, the heel contact's damping and
        the slope of its spring. The plant's heel pad under the whole body is too stiff for
        an explicit force at the 1/120 s sample: taken explicitly, a heel pressed 4.7 mm
        into the ground makes one sample predict 0.056 m/s more vertical COM velocity than
        a fine RK4 (implicit: 0.003; docs/internal_models.md).
        """
        D = cs.SX(cs.diag(cs.DM(np.r_[0.0, self.passive.damping])))
        if self.actuators is not None:
            # the generators' loss with speed acts like a damper: taken at v+ as well
            D = D - cs.jacobian(self._active, self._sym["ds"])
        K = cs.SX.zeros(self.nq, self.nq)
        if self.heel[0] > 0.0:
            force, rate_slope = self._heel_force
            D[0, 0] = D[0, 0] - rate_slope
            K[0, 0] = -cs.jacobian(force, self._sym["s"][0])
        return D, K

    # ------------------------------------------------------------------ functions
    @cached_property
    def dynamics(self) -> cs.Function:
        """``ssp_ode(x, u) -> dx/dt``, the continuous-time model (Eq. 4.15) that
        :meth:`predictor` discretises."""
        S = self._sym
        x = cs.vertcat(S["s"], S["ds"])
        tau = self._forces()
        dds = cs.solve(S["M"], tau - S["h"])
        return cs.Function("ssp_ode", [x, S["u"]], [cs.vertcat(S["ds"], dds)],
                           ["x", "u"], ["xdot"])

    def predictor(self, substeps: int = 1) -> cs.Function:
        """Discrete-time model ``ssp_step(x, u, dt) -> x_next``.

        Each of ``substeps`` steps of ``h = dt / substeps`` is linearly implicit Euler,
        ``(M + h D + h^2 K) v+ = M v + h (tau - h_bias)``, ``q+ = q + h v+``, with ``D`` the
        joints' linear damping and the heel contact's, ``K`` the slope of the heel's spring
        and ``tau`` the rest of the generalised force: first order, stable at the MPC sample
        for the joint dampers (Table 2.3's stance-ankle damping on the light swing foot
        gives eigenvalues near -4e3 1/s) and the heel pad. ``u`` is held constant over the
        sample (zero-order hold, as the MPC applies it); ``dt`` is an input (the MPC sample
        is :data:`~pygait.internal.common.MPC_SAMPLE`). The result is an SX function, ready
        for ``.map(N)`` over a horizon.
        """
        x = cs.SX.sym("x", 2 * self.nq)
        u = cs.SX.sym("u", 4)
        dt = cs.SX.sym("dt")
        g = self._semi_implicit
        x_next = integrator_step(lambda z, h: g(z, u, h), x, dt, substeps)
        F = cs.Function("ssp_step", [x, u, dt], [x_next], ["x", "u", "dt"], ["x_next"])
        return F.expand()

    @cached_property
    def _semi_implicit(self) -> cs.Function:
        S = self._sym
        h = cs.SX.sym("h")
        x = cs.vertcat(S["s"], S["ds"])
        tau = self._forces(linear_damping=False)
        D, K = self._implicit_terms()
        # linearly implicit: f(s + h v+) ~ f(s) - K h v+, damping at v+
        force = tau - S["h"]
        if self.actuators is not None:
            # the generators' force holds at ds; its slope, in D, acts at v+
            force = force - cs.jacobian(self._active, S["ds"]) @ S["ds"]
        v_next = linearly_implicit_velocity(S["M"], S["ds"], h, D, K, force)
        return cs.Function("ssp_semi_implicit", [x, S["u"], h],
                           [cs.vertcat(S["s"] + h * v_next, v_next)])

    @cached_property
    def outputs(self) -> cs.Function:
        """``ssp_outputs(x) -> (step_length, heel_height, toe_height, com, vcom)``.

        Heights are the swing heel's and toe's above the ground through the stance toe;
        ``com`` and ``vcom`` are (x, z) in the model frame (origin at the stance toe; m,
        m/s).
        """
        S = self._sym
        x = cs.vertcat(S["s"], S["ds"])
        heel, toe = self._point("swing_heel"), self._point("swing_toe")
        com = self._com[[0, 2]]
        vcom = cs.jtimes(com, S["s"], S["ds"])
        stance_heel = self._point("stance_heel")[0]
        return cs.Function(
            "ssp_outputs", [x], [heel[0] - stance_heel, heel[2], toe[2], com, vcom],
            ["x"], ["step_length", "heel_height", "toe_height", "com", "vcom"])

    @cached_property
    def com_jacobian(self) -> cs.Function:
        """``ssp_com_jacobian(s) -> d(com x, z)/ds`` (2 x nq): ``vcom = J ds``."""
        S = self._sym
        return cs.Function("ssp_com_jacobian", [S["s"]],
                           [cs.jacobian(self._com[[0, 2]], S["s"])], ["s"], ["J"])

    @cached_property
    def energy(self) -> cs.Function:
        """``ssp_energy(x) -> (kinetic, potential)`` (J); potential = gravity + linear springs.

        Conserved when the passive law has no damping and no limits
        (:meth:`PassiveJoints.without_damping`), the heel contact is off and ``u = 0``.
        """
        S = self._sym
        x = cs.vertcat(S["s"], S["ds"])
        kinetic = 0.5 * S["ds"].T @ S["M"] @ S["ds"]
        z_tree = self.backend.com_position()(S["t"])[2]
        potential = -GRAVITY[2] * self.backend.total_mass * z_tree + \
            self.passive.energy(S["s"][1:])
        return cs.Function("ssp_energy", [x], [kinetic, potential], ["x"],
                           ["kinetic", "potential"])

    def point(self, frame: str) -> cs.Function:
        """World position (x, z) of a tree frame (e.g. ``"hip_point"``) as ``f(x)``."""
        S = self._sym
        x = cs.vertcat(S["s"], S["ds"])
        return cs.Function(f"ssp_{frame}", [x], [self._point(frame)[[0, 2]]], ["x"], ["p"])
