"""Single-support internal model (Sec. 4.2): stance-leg pendulum with a 3-segment swing leg.

State ``x = [s; ds]`` with the four coordinates (:data:`SSP_COORDINATES`), all plant joint
angles with clinical signs:

* ``stance_ankle``: the stance ankle angle of a flat stance foot, i.e. minus the pitch of
  the (straight) stance leg; positive when the hip is ahead of the ankle (dorsiflexion);
* ``swing_hip``: swing hip flexion relative to the upright HAT, i.e. the swing thigh's
  absolute pitch (as the dissertation's absolute angle theta_2);
* ``swing_knee``, ``swing_ankle``: the swing knee and ankle angles (relative).

Inputs ``u``: the plant's moments at the stance ankle, swing hip, swing knee and swing
ankle (N m, plant signs). With the HAT held upright the swing-hip moment does work only on
the thigh's absolute angle, so each input is exactly the generalised force of its
coordinate. The tree of :func:`~pygait.internal.urdf_models.ssp_urdf` uses the swing hip
*relative to the stance leg* (``t = T s``); the equations of motion are taken to ``s`` by
the constant map ``T``: ``T^T M(Ts) T dds + T^T h(Ts, T ds) = u + tau_passive(s, ds)``.

Outputs (origin at the stance ankle, x forward, z up): step length = swing heel x minus
stance heel x with the stance foot flat (the heel-to-heel distance that DESIGN.md defines
for the data), swing heel and toe heights above the ground (the ground lies
:attr:`SSPModel.ankle_height` below the stance ankle), whole-body COM position and velocity
(the stance foot counted as a fixed mass on the ground).
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from functools import cached_property

import casadi as cs
import numpy as np

from pygait.core.sides import LETTER, other_side
from pygait.internal.backend import GRAVITY, AdamBackend, SymbolicBackend
from pygait.internal.common import (
    METHODS,
    MPC_SAMPLE,
    PassiveJoints,
    integrator_step,
    linearly_implicit_velocity,
    rk4,
)
from pygait.internal.urdf_models import SSP_JOINTS, SSP_PIVOT_JOINTS, sagittal, ssp_urdf
from pygait.plant.parameters import PlantParameters, table_2_3
from pygait.subject.anthropometry import Subject

__all__ = ["SSPModel", "SSP_COORDINATES"]

SSP_COORDINATES = ("stance_ankle", "swing_hip", "swing_knee", "swing_ankle")

BackendFactory = Callable[[str, tuple[str, ...]], SymbolicBackend]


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
    stance_foot
        ``"ground"`` (default, Eqs. 4.1/4.11) or ``"folded"``; see
        :func:`~pygait.internal.urdf_models.ssp_urdf`.
    passive
        Override of the passive joint law (e.g. ``model.passive.without_damping()``).
    backend
        Factory ``(urdf, joint_names) -> SymbolicBackend``; :class:`AdamBackend` by default.
    hip_reaction
        Generalised force of the swing-hip moment on the stance leg's rotation (0: the
        dissertation's model, the HAT point mass takes no moment; 1: the reaction that the
        plant's HAT loop passes to the stance leg through the stance hip, see
        :mod:`pygait.control.ssp_mpc`).
    heel_stiffness, heel_damping, heel_width
        ``"pivot"`` only: the one-sided heel contact on the heel-rise coordinate,
        ``K softplus(-theta) - B dtheta sigmoid(-theta)`` (N m/rad, N m s/rad, smoothing
        width rad).
    hat_pitch
        ``None`` (default, the dissertation's model): the HAT is a point mass at the hip
        that takes no moment. A pitch (rad, the plant's ``pelvis_tilt``, positive leaning
        back): the HAT is the plant's body, its COM :attr:`hat_offset` from the hip, held
        at that pitch by the stance hip. The moment that holds it,
        ``m r x (a_hip - g)``, then reacts on the stance leg, and the swing hip's passive
        moment is taken at the plant's hip angle (the thigh's relative to the HAT) and
        reacts on the stance leg as the active one does (``hip_reaction``). Subject01's
        HAT, held at its 7.7 deg, has its COM 10 cm behind and 38 cm above the hip: the
        point mass leaves out 45-55 N m on the stance leg in late single support
        (docs/internal_models.md).

    With ``stance_foot="pivot"`` the state has a fifth coordinate first, ``heel_rise`` (the
    stance foot's pitch, positive heel up, about the toe on the ground) and
    ``stance_ankle`` is the plant's (relative) ankle angle; heights are above the ground
    through the stance toe, the step length is swing heel x minus stance heel x (as the
    plant measures it).
    """

    def __init__(self, subject: Subject, params: PlantParameters | None = None,
                 stance_side: str = "left", stance_foot: str = "ground",
                 passive: PassiveJoints | None = None,
                 backend: BackendFactory = AdamBackend, hip_reaction: float = 0.0,
                 heel_stiffness: float = 2e4, heel_damping: float = 500.0,
                 heel_width: float = 2e-3, hat_pitch: float | None = None) -> None:
        self.subject = subject
        self.hat_pitch = None if hat_pitch is None else float(hat_pitch)
        self.nq = 5 if stance_foot == "pivot" else 4
        self.hip_reaction = float(hip_reaction)
        self.heel = (float(heel_stiffness), float(heel_damping), float(heel_width))
        self.stance_side = stance_side
        self.swing_side = other_side(stance_side)
        self.stance_foot = stance_foot
        st, sw = LETTER[stance_side], LETTER[self.swing_side]
        #: the plant joints the four coordinates stand for
        self.plant_joints = (f"ankle_angle_{st}", f"hip_flexion_{sw}", f"knee_angle_{sw}",
                             f"ankle_angle_{sw}")
        # a load-dependent set: the stance leg carries the body, the swing leg nothing
        params = (params or table_2_3("ssp")).with_loads((stance_side,))
        self.passive = passive or PassiveJoints.from_parameters(params, subject,
                                                                self.plant_joints)
        self.urdf = ssp_urdf(subject, stance_foot)
        pivot = stance_foot == "pivot"
        self.backend = backend(self.urdf, SSP_PIVOT_JOINTS if pivot else SSP_JOINTS)
        o = self.nq - 4
        #: tree coordinates t = T s: the tree's swing hip is the thigh's angle relative to the
        #: stance leg, whose pitch is -(heel_rise +) stance_ankle.
        T = np.eye(self.nq)
        T[o + 1, :o + 1] = 1.0
        self.T = T
        #: generalised forces = B u (inputs: stance ankle, swing hip, knee, ankle)
        B = np.zeros((self.nq, 4))
        B[o:, :] = np.eye(4)
        B[:o + 1, 1] += self.hip_reaction  # the stance leg's rotation is s[0] (+ s[1])
        self.B = B
        heel, toe = sagittal(subject.heel), sagittal(subject.toe)
        #: height of the stance ankle above the ground with the stance foot flat (m)
        self.ankle_height = float(-0.5 * (heel[2] + toe[2]))
        #: stance heel x relative to the stance ankle, foot flat (m)
        self.stance_heel_x = float(heel[0])
        if pivot:
            self.ankle_height = 0.0  # heights are z in the toe frame, ground through the toe
        foot = subject.foot
        self._fixed_mass = foot.mass if stance_foot == "ground" else 0.0
        self._fixed_com = sagittal(foot.com)
        self.total_mass = self.backend.total_mass + self._fixed_mass

    def same_dynamics(self, other: SSPModel) -> bool:
        """Whether ``other`` is the same model up to the plant joints it stands for (the
        left and right stance models of a symmetric walker): its MPC graphs can be shared."""
        return (isinstance(other, SSPModel) and self.urdf == other.urdf
                and pickle.dumps(self.subject) == pickle.dumps(other.subject)
                and self.passive.same_law(other.passive) and self.heel == other.heel
                and self.hip_reaction == other.hip_reaction
                and self.hat_pitch == other.hat_pitch
                and np.array_equal(self.B, other.B))

    def with_passive(self, passive: PassiveJoints) -> SSPModel:
        """A copy with another passive law (the symbolic backend is shared)."""
        new = object.__new__(SSPModel)
        new.__dict__.update({k: v for k, v in self.__dict__.items()
                             if k not in _CACHED})
        new.passive = passive
        return new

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
        out = {"s": s, "ds": ds, "u": u, "t": t, "dt": dt_, "M": M, "h": h,
               "M_dyn": M, "h_dyn": h}
        if self.hat_pitch is not None:
            # The tree's HAT point mass at the hip puts the right force on the leg. The
            # moment that holds the HAT's body at its pitch, tau = m (r_z a_x - r_x (a_z +
            # g)) about +y, reacts on the stance leg's rotation (the coordinates before the
            # swing hip); it is linear in the hip's acceleration a = J dds + dJ ds, so it
            # goes into the (no longer symmetric) matrix of the equations of motion.
            r = self.hat_offset
            m_hat = self.subject.hat.mass
            hip = self.backend.frame_position("hip_point")(t)[[0, 2]]
            J = cs.jacobian(hip, s)
            dJ_ds = cs.jtimes(J @ ds, s, ds)
            o = self.nq - 4
            leg = cs.DM([1.0] * (o + 1) + [0.0] * (self.nq - o - 1))
            out["M_dyn"] = M + m_hat * leg @ (r[1] * J[0, :] - r[0] * J[1, :])
            out["h_dyn"] = h + m_hat * leg * (r[1] * dJ_ds[0] - r[0] * dJ_ds[1]
                                              + r[0] * GRAVITY[2])
        return out

    @property
    def hat_offset(self) -> np.ndarray:
        """The HAT's COM relative to the hip, (x, z) in m, with the HAT at
        :attr:`hat_pitch` (a rotation about -y, as the plant's ``pelvis_tilt``)."""
        r = (sagittal(self.subject.hat.com) - sagittal(self.subject.hip_offset))[[0, 2]]
        pitch = self.hat_pitch or 0.0
        c, sn = np.cos(pitch), np.sin(pitch)
        return np.array([c * r[0] - sn * r[1], sn * r[0] + c * r[1]])

    def _point(self, frame: str) -> cs.SX:
        return self.backend.frame_position(frame)(self._sym["t"])

    @cached_property
    def _com(self) -> cs.SX:
        tree = self.backend.com_position()(self._sym["t"])
        m_tree = self.backend.total_mass
        return (m_tree * tree + self._fixed_mass * cs.DM(self._fixed_com)) / self.total_mass

    def _forces(self, linear_damping: bool = True) -> cs.SX:
        """Generalised forces: inputs, passive joint moments and (pivot) the heel contact.

        ``linear_damping=False`` leaves out what the semi-implicit step takes implicitly:
        the joints' linear damping and the heel contact's damping.
        """
        S = self._sym
        o = self.nq - 4
        s, ds = S["s"], S["ds"]
        angle = s[o:]
        if self.hat_pitch is not None:  # the plant's hip angle: the thigh's to the HAT
            angle = angle - cs.DM([0.0, self.hat_pitch, 0.0, 0.0])
        passive = self.passive.torque(angle, ds[o:], linear_damping=linear_damping)
        tau = cs.DM(self.B) @ S["u"] + cs.vertcat(cs.SX.zeros(o), passive)
        if self.hat_pitch is not None:
            # the swing hip's passive moment reacts on the stance leg as its active one
            # does: through the HAT, held by the stance hip (hip_reaction)
            tau[:o + 1] += self.hip_reaction * passive[1]
        if o:
            k, b, w = self.heel
            theta, rate = s[0], ds[0]
            push = w * cs.log1p(cs.exp(-theta / w))  # softplus(-theta): heel below ground
            tau[0] += k * push
            if linear_damping:
                tau[0] -= b * rate / (1 + cs.exp(theta / w))
        return tau

    def _implicit_terms(self) -> tuple[cs.SX, cs.SX]:
        """``(D, K)``: damping and stiffness the semi-implicit step takes implicitly.

        The joints' linear damping and, on a pivot model's heel rise, the heel contact's
        damping and the slope of its spring. The heel pad (2e4 N m/rad) under the whole
        body is too stiff for an explicit force at the 1/120 s sample: taken explicitly,
        a heel pressed 8-17 mrad into the ground (where a walk puts it) made one sample
        predict up to 0.19 m/s more vertical COM velocity than a fine RK4 (docs/mpc.md).
        """
        o = self.nq - 4
        D = cs.SX(cs.diag(cs.DM(self._damping)))
        if self.hat_pitch is not None:  # the swing-hip damper's reaction (see _forces)
            for k in range(o + 1):
                D[k, o + 1] = self.hip_reaction * self.passive.damping[1]
        K = cs.SX.zeros(self.nq, self.nq)
        if o:
            k, b, w = self.heel
            down = 1 / (1 + cs.exp(self._sym["s"][0] / w))  # sigmoid(-theta)
            D[0, 0] = b * down
            K[0, 0] = k * down
        return D, K

    @property
    def _damping(self) -> np.ndarray:
        """Diagonal of the linear joint damping taken implicitly (0 on the heel rise)."""
        return np.r_[np.zeros(self.nq - 4), self.passive.damping]

    # ------------------------------------------------------------------ functions
    @cached_property
    def dynamics(self) -> cs.Function:
        """``ssp_ode(x, u) -> dx/dt``, the continuous-time model (Eq. 4.15)."""
        S = self._sym
        x = cs.vertcat(S["s"], S["ds"])
        tau = self._forces()
        dds = cs.solve(S["M_dyn"], tau - S["h_dyn"])
        return cs.Function("ssp_ode", [x, S["u"]], [cs.vertcat(S["ds"], dds)],
                           ["x", "u"], ["xdot"])

    def predictor(self, substeps: int = 1, method: str = "semi-implicit",
                  expand: bool = True) -> cs.Function:
        """Discrete-time model ``ssp_step(x, u, dt) -> x_next``.

        ``u`` is held constant over the sample (zero-order hold, as the MPC applies it).
        ``dt`` is an input (the MPC sample is :data:`~pygait.internal.common.MPC_SAMPLE`);
        ``substeps`` integrator steps per call; ``method`` one of
        :data:`~pygait.internal.common.METHODS`. The result is an SX function, ready for
        ``.map(N)`` over a horizon.
        """
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        x = cs.SX.sym("x", 2 * self.nq)
        u = cs.SX.sym("u", 4)
        dt = cs.SX.sym("dt")
        if method == "rk4":
            f = self.dynamics
            x_next = integrator_step(lambda z, h: rk4(lambda y: f(y, u), z, h), x, dt,
                                     substeps)
        else:
            g = self._semi_implicit
            x_next = integrator_step(lambda z, h: g(z, u, h), x, dt, substeps)
        F = cs.Function("ssp_step", [x, u, dt], [x_next], ["x", "u", "dt"], ["x_next"])
        return F.expand() if expand else F

    @cached_property
    def _semi_implicit(self) -> cs.Function:
        S = self._sym
        h = cs.SX.sym("h")
        x = cs.vertcat(S["s"], S["ds"])
        tau = self._forces(linear_damping=False)
        D, K = self._implicit_terms()
        # linearly implicit: f(s + h v+) ~ f(s) - K h v+, damping at v+
        v_next = linearly_implicit_velocity(S["M_dyn"], S["ds"], h, D, K,
                                            tau - S["h_dyn"])
        return cs.Function("ssp_semi_implicit", [x, S["u"], h],
                           [cs.vertcat(S["s"] + h * v_next, v_next)])

    @cached_property
    def outputs(self) -> cs.Function:
        """``ssp_outputs(x) -> (step_length, heel_height, toe_height, com, vcom)``.

        ``com`` and ``vcom`` are (x, z) in the stance-ankle frame (m, m/s).
        """
        S = self._sym
        x = cs.vertcat(S["s"], S["ds"])
        heel, toe = self._point("swing_heel"), self._point("swing_toe")
        com = self._com[[0, 2]]
        vcom = cs.jtimes(com, S["s"], S["ds"])
        stance_heel = self._point("stance_heel")[0] if self.nq == 5 else self.stance_heel_x
        return cs.Function(
            "ssp_outputs", [x],
            [heel[0] - stance_heel, heel[2] + self.ankle_height,
             toe[2] + self.ankle_height, com, vcom],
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
        (:meth:`PassiveJoints.without_damping`) and ``u = 0``.
        """
        S = self._sym
        x = cs.vertcat(S["s"], S["ds"])
        kinetic = 0.5 * S["ds"].T @ S["M"] @ S["ds"]
        z_tree = self.backend.com_position()(S["t"])[2]
        potential = -GRAVITY[2] * self.backend.total_mass * z_tree + \
            self.passive.energy(S["s"][self.nq - 4:])
        return cs.Function("ssp_energy", [x], [kinetic, potential], ["x"],
                           ["kinetic", "potential"])

    def point(self, frame: str) -> cs.Function:
        """World position (x, z) of a tree frame (e.g. ``"hip_point"``) as ``f(x)``."""
        S = self._sym
        x = cs.vertcat(S["s"], S["ds"])
        return cs.Function(f"ssp_{frame}", [x], [self._point(frame)[[0, 2]]], ["x"], ["p"])

    @property
    def sample(self) -> float:
        """The MPC sample time (s)."""
        return MPC_SAMPLE


_CACHED = {"_sym", "_com", "dynamics", "outputs", "energy", "_semi_implicit",
           "com_jacobian"}
