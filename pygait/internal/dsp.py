"""Double-support internal model (Sec. 4.3): a five-bar chain closed by Lagrange multipliers.

Both feet are fixed to the ground and the ankles are pinned: the trailing ankle at the
origin, the leading ankle at ``p = (dx, dz)`` (an input, measured at the start of the phase).
The open tree (:func:`~pygait.internal.urdf_models.dsp_urdf`) is the chain from the trailing
ankle to the leading ankle; its four coordinates (:data:`DSP_COORDINATES`) are plant angles:

* ``trail_ankle``: trailing ankle angle of a flat trailing foot (minus the shank's pitch);
* ``trail_knee``: trailing knee angle;
* ``hip``: leading hip flexion minus trailing hip flexion (the HAT's tilt cancels);
* ``lead_knee``: leading knee angle.

The leading ankle angle (of a flat leading foot) is the linear function ``c^T q`` whose
row ``c`` is the angular (y) row of the leading shank's Jacobian (constant: all axes are
parallel). The loop is closed by the leading-ankle position constraint
``phi(q) = p_lead_ankle(q) - p = 0`` (x and z rows, Eq. 4.16), enforced at the acceleration
level with Baumgarte stabilisation (Eqs. 4.17, 4.20)::

    [M  J^T] [  a    ]   [ S u + tau_passive - h                       ]
    [J   0 ] [-lambda] = [ -dJ v - 2 omega J v - omega^2 phi(q)          ]

so ``M a + h = S u + tau_passive + J^T lambda``: ``lambda`` is the force (x, z; N) the
ground exerts on the leading leg at the ankle. ``omega`` (default 20 rad/s, i.e.
``K_p = 400 1/s^2``, ``K_d = 40 1/s``, a critically damped error) returns drift to zero
within about 0.2 s; at consistent states (``phi = 0``, ``J v = 0``) the gains do not enter.

Inputs ``u``: plant moments at the trailing ankle, trailing knee, leading knee, leading
ankle (N m, plant signs); ``S`` maps them to generalised forces (the leading ankle acts
between the fixed foot and the leading shank, so through ``c``). The hips are the PD loops'
job (Sec. 4.1.3): the hip joint of the chain is passive and has no spring here.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from functools import cached_property

import casadi as cs
import numpy as np

from pygait.core.sides import LETTER, other_side
from pygait.internal.backend import GRAVITY, AdamBackend, SymbolicBackend
from pygait.internal.common import METHODS, MPC_SAMPLE, PassiveJoints, integrator_step, rk4
from pygait.internal.urdf_models import (
    DSP_JOINTS,
    DSP_TOE_HEEL_JOINTS,
    DSP_TOE_JOINTS,
    dsp_urdf,
    sagittal,
)
from pygait.plant.parameters import PlantParameters, table_2_3
from pygait.subject.anthropometry import Subject

__all__ = ["DSPModel", "DSP_COORDINATES", "DSP_INPUTS"]

DSP_COORDINATES = ("trail_ankle", "trail_knee", "hip", "lead_knee")
DSP_INPUTS = ("trail_ankle", "trail_knee", "lead_knee", "lead_ankle")

BackendFactory = Callable[[str, tuple[str, ...]], SymbolicBackend]


class TreeAccessors:
    """What both double-support models (:class:`DSPModel`, :class:`~pygait.internal.
    dsp_contact.DSPContactModel`) answer alike from their tree's ``backend``."""

    @cached_property
    def mass_matrix(self) -> cs.Function:
        """``M(q)`` of the tree (an open chain: no loop closed)."""
        return self.backend.mass_matrix()

    @property
    def sample(self) -> float:
        """The MPC sample time (s)."""
        return MPC_SAMPLE


class DSPModel(TreeAccessors):
    """Double-support internal model of a subject, for one leading side.

    Parameters
    ----------
    subject
        The walker.
    params
        Plant passive parameters (default :func:`~pygait.plant.parameters.table_2_3`
        ``("dsp")``); the four modelled joints take their springs/dampers from them.
    leading_side
        ``"right"`` or ``"left"``: the plant leg that struck last.
    omega
        Baumgarte natural frequency (rad/s): ``K_p = omega^2``, ``K_d = 2 omega``.
    passive
        Override of the passive joint law.
    backend
        Factory ``(urdf, joint_names) -> SymbolicBackend``.
    trailing_foot
        ``"flat"`` (Sec. 4.3: four coordinates, the trailing ankle pinned) or ``"toe"``: the
        trailing foot pivots about its toe through a fifth, passive coordinate
        ``trail_toe`` (first in ``q``; positive lifts the heel); the chain's origin is then
        the trailing toe point and ``p`` is the leading ankle relative to it. With both
        knees straight the flat-foot chain is kinematically singular (both leg lengths
        are stationary, so the hip cannot move at first order), which is how a walker
        arrives at heel strike; the toe pivot removes that singularity and lets the model
        push off on the forefoot as the plant does.
    """

    #: model parameters ``p``: the leading ankle (or heel) relative to the chain's origin
    n_param = 2

    def __init__(self, subject: Subject, params: PlantParameters | None = None,
                 leading_side: str = "right", omega: float = 20.0,
                 passive: PassiveJoints | None = None,
                 backend: BackendFactory = AdamBackend, trailing_foot: str = "flat",
                 leading_foot: str = "flat",
                 toe_contact: tuple[float, float, float] = (0.0, 0.0, 1e-3)) -> None:
        if trailing_foot not in ("flat", "toe"):
            raise ValueError(f"trailing_foot must be 'flat' or 'toe', got {trailing_foot!r}")
        if leading_foot not in ("flat", "heel"):
            raise ValueError(f"leading_foot must be 'flat' or 'heel', got {leading_foot!r}")
        if leading_foot == "heel" and trailing_foot != "toe":
            raise ValueError("leading_foot='heel' needs trailing_foot='toe'")
        self.subject = subject
        self.trailing_foot = trailing_foot
        self.leading_foot = leading_foot
        heel = leading_foot == "heel"
        self.nq = (5 if trailing_foot == "toe" else 4) + int(heel)
        #: index of trail_ankle in q (the toe coordinate, if any, comes first)
        self._o = 1 if trailing_foot == "toe" else 0
        joints = DSP_TOE_HEEL_JOINTS if heel else (
            DSP_TOE_JOINTS if trailing_foot == "toe" else DSP_JOINTS)
        #: the point where the loop closes: the leading ankle, or (heel) the leading heel
        self.closure_frame = "lead_heel" if heel else "lead_ankle"
        #: one-sided contact of the leading toe (heel only): K (N/m), B (N s/m), width (m);
        #: off by default: a stiff one is unstable at the MPC sample (the controller bounds
        #: the toe height instead)
        self.toe_contact = tuple(float(v) for v in toe_contact)
        self.leading_side = leading_side
        self.trailing_side = other_side(leading_side)
        self.omega = float(omega)
        tr, ld = LETTER[self.trailing_side], LETTER[leading_side]
        #: plant joints of the four inputs / passive moments, in DSP_INPUTS order
        self.plant_joints = (f"ankle_angle_{tr}", f"knee_angle_{tr}", f"knee_angle_{ld}",
                             f"ankle_angle_{ld}")
        # a load-dependent set: both legs loaded (the model pins both feet)
        params = (params or table_2_3("dsp")).with_loads(("right", "left"))
        self.passive = passive or PassiveJoints.from_parameters(params, subject,
                                                                self.plant_joints)
        self.urdf = dsp_urdf(subject, trailing_foot=trailing_foot, leading_foot=leading_foot)
        self.backend = backend(self.urdf, joints)
        n, o = self.nq, self._o
        eye = np.eye(n)
        if heel:
            #: leading ankle angle = c @ q: a coordinate of its own
            self.c = eye[n - 1].copy()
        else:
            J0 = np.array(self.backend.frame_jacobian("lead_ankle")(np.zeros(n)))
            #: leading ankle angle = c @ q (angular y row of the leading shank's Jacobian)
            self.c = J0[4, :].copy()
        #: generalised force = S @ u
        self.S = np.column_stack([eye[:, o], eye[:, o + 1], eye[:, o + 3], self.c])
        foot = sagittal(subject.foot.com)
        self._foot = (subject.foot.mass, foot)
        #: feet outside the tree (fixed masses on the ground)
        self._fixed_feet = (trailing_foot == "flat") + (leading_foot == "flat")
        self.total_mass = self.backend.total_mass + self._fixed_feet * subject.foot.mass

    def same_dynamics(self, other: DSPModel) -> bool:
        """Whether ``other`` is the same model up to the plant joints it stands for (the two
        leading sides of a symmetric walker): its MPC graphs can be shared."""
        return (isinstance(other, DSPModel) and self.urdf == other.urdf
                and pickle.dumps(self.subject) == pickle.dumps(other.subject)
                and self.passive.same_law(other.passive) and self.omega == other.omega
                and self.toe_contact == other.toe_contact
                and np.array_equal(self.S, other.S) and np.array_equal(self.c, other.c))

    def with_passive(self, passive: PassiveJoints) -> DSPModel:
        """A copy with another passive law (the symbolic backend is shared)."""
        new = object.__new__(DSPModel)
        new.__dict__.update({k: v for k, v in self.__dict__.items() if k not in _CACHED})
        new.passive = passive
        return new

    # ------------------------------------------------------------------ symbols
    @cached_property
    def _sym(self) -> dict:
        q = cs.SX.sym("q", self.nq)
        v = cs.SX.sym("v", self.nq)
        u = cs.SX.sym("u", 4)
        p = cs.SX.sym("p", 2)
        b = self.backend
        M = b.mass_matrix()(q)
        h = b.bias()(q, v)
        J = b.frame_jacobian(self.closure_frame)(q)[[0, 2], :]
        phi = b.frame_position(self.closure_frame)(q)[[0, 2]] - p
        Jv = J @ v
        dJv = cs.jtimes(Jv, q, v)  # dJ/dt v = (d(J v)/dq) v
        return {"q": q, "v": v, "u": u, "p": p, "M": M, "h": h, "J": J, "phi": phi,
                "Jv": Jv, "dJv": dJv}

    def _toe_force(self) -> cs.SX:
        """Generalised force of the leading toe's one-sided ground contact (heel model)."""
        S = self._sym
        k, b, w = self.toe_contact
        if self.leading_foot != "heel" or (k == 0 and b == 0):
            return cs.SX.zeros(self.nq)
        toe = self.backend.frame_position("lead_toe")(S["q"])[2]  # ground through the origin
        J = self.backend.frame_jacobian("lead_toe")(S["q"])[2, :]
        dz = J @ S["v"]
        force = k * w * cs.log1p(cs.exp(-toe / w)) - b * dz / (1 + cs.exp(toe / w))
        return J.T * force

    def joint_angles(self, q: cs.SX, v: cs.SX) -> tuple[cs.SX, cs.SX]:
        """Plant joint angles and rates of the four inputs (DSP_INPUTS order)."""
        c, o = cs.DM(self.c), self._o
        return (cs.vertcat(q[o], q[o + 1], q[o + 3], c.T @ q),
                cs.vertcat(v[o], v[o + 1], v[o + 3], c.T @ v))

    @cached_property
    def _kkt(self) -> tuple[cs.SX, cs.SX]:
        S = self._sym
        angle, rate = self.joint_angles(S["q"], S["v"])
        tau = cs.DM(self.S) @ (S["u"] + self.passive.torque(angle, rate)) + self._toe_force()
        w = self.omega
        A = cs.blockcat([[S["M"], S["J"].T], [S["J"], cs.SX.zeros(2, 2)]])
        rhs = cs.vertcat(tau - S["h"], -S["dJv"] - 2 * w * S["Jv"] - w**2 * S["phi"])
        sol = cs.solve(A, rhs)
        return sol[:self.nq], -sol[self.nq:]

    # ------------------------------------------------------------------ functions
    @cached_property
    def dynamics(self) -> cs.Function:
        """``dsp_ode(x, u, p) -> (dx/dt, lambda)``."""
        S = self._sym
        a, lam = self._kkt
        x = cs.vertcat(S["q"], S["v"])
        return cs.Function("dsp_ode", [x, S["u"], S["p"]], [cs.vertcat(S["v"], a), lam],
                           ["x", "u", "p"], ["xdot", "lambda"])

    def predictor(self, substeps: int = 1, method: str = "semi-implicit",
                  projections: int = 1, expand: bool = True) -> cs.Function:
        """Discrete-time model ``dsp_step(x, u, dt, p) -> (x_next, lambda)``.

        ``u`` held over the sample; ``lambda`` is the multiplier at the start of the sample
        (from the continuous-time KKT system). ``method`` one of
        :data:`~pygait.internal.common.METHODS`; the semi-implicit step solves the KKT
        system at the velocity level, ``[M + hD, J^T; J, 0] [v+; -h lambda] =
        [M v + h (tau - h_bias); J v + h (-dJ v - 2 omega J v - omega^2 phi)]``.
        Being first order, it lets the loop drift by about 1e-3 m over 0.3 s, so after each
        sample ``projections`` Gauss-Newton steps put the positions back on the constraint
        (``q <- q - J^+ phi(q)``) and the velocities are projected onto ``J v = 0`` in the
        kinetic-energy metric (as :func:`~pygait.internal.state_maps.plant_to_dsp` does).
        SX, ready for ``.map(N)``.
        """
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        x = cs.SX.sym("x", 2 * self.nq)
        u = cs.SX.sym("u", 4)
        dt = cs.SX.sym("dt")
        p = cs.SX.sym("p", 2)
        f = self.dynamics
        if method == "rk4":
            x_next = integrator_step(lambda z, h: rk4(lambda y: f(y, u, p)[0], z, h), x, dt,
                                     substeps)
        else:
            g = self._semi_implicit
            x_next = integrator_step(lambda z, h: g(z, u, p, h), x, dt, substeps)
            if projections > 0:
                x_next = self._project(x_next, p, projections)
        lam = f(x, u, p)[1]
        F = cs.Function("dsp_step", [x, u, dt, p], [x_next, lam],
                        ["x", "u", "dt", "p"], ["x_next", "lambda"])
        return F.expand() if expand else F

    def _project(self, x: cs.SX, p: cs.SX, steps: int) -> cs.SX:
        """Positions onto ``phi = 0`` (Gauss-Newton), velocities onto ``J v = 0`` (M-metric)."""
        q, v = x[:self.nq], x[self.nq:]
        pos = self.backend.frame_position(self.closure_frame)
        jac = self.backend.frame_jacobian(self.closure_frame)
        for _ in range(steps):
            J = jac(q)[[0, 2], :]
            q = q - J.T @ cs.solve(J @ J.T, pos(q)[[0, 2]] - p)
        J = jac(q)[[0, 2], :]
        Minv_Jt = cs.solve(self.backend.mass_matrix()(q), J.T)
        v = v - Minv_Jt @ cs.solve(J @ Minv_Jt, J @ v)
        return cs.vertcat(q, v)

    @cached_property
    def _semi_implicit(self) -> cs.Function:
        S = self._sym
        h = cs.SX.sym("h")
        x = cs.vertcat(S["q"], S["v"])
        angle, rate = self.joint_angles(S["q"], S["v"])
        Sel = cs.DM(self.S)
        tau = Sel @ (S["u"] + self.passive.torque(angle, rate, linear_damping=False)) + \
            self._toe_force()
        D = Sel @ cs.diag(cs.DM(self.passive.damping)) @ Sel.T
        w = self.omega
        A = cs.blockcat([[S["M"] + h * D, S["J"].T], [S["J"], cs.SX.zeros(2, 2)]])
        rhs = cs.vertcat(S["M"] @ S["v"] + h * (tau - S["h"]),
                         S["Jv"] + h * (-S["dJv"] - 2 * w * S["Jv"] - w**2 * S["phi"]))
        v_next = cs.solve(A, rhs)[:self.nq]
        return cs.Function("dsp_semi_implicit", [x, S["u"], S["p"], h],
                           [cs.vertcat(S["q"] + h * v_next, v_next)])

    @cached_property
    def outputs(self) -> cs.Function:
        """``dsp_outputs(x, p) -> (com, vcom, phi, dphi)``.

        Whole-body COM (x, z) and its velocity in the trailing-ankle frame, the feet counted
        as fixed masses on the ground; ``phi``, ``dphi``: the loop-closure residuals (m, m/s).
        """
        S = self._sym
        x = cs.vertcat(S["q"], S["v"])
        m_tree = self.backend.total_mass
        mf, cf = self._foot
        tree = self.backend.com_position()(S["q"])[[0, 2]]
        # feet outside the tree rest on the ground: the leading one at p, the trailing one
        # (flat) at the origin
        feet = cs.DM.zeros(2)
        if self.leading_foot == "flat":
            feet = feet + mf * (cs.DM(cf[[0, 2]]) + S["p"])
        if self.trailing_foot == "flat":
            feet = feet + mf * cs.DM(cf[[0, 2]])
        com = (m_tree * tree + feet) / self.total_mass
        vcom = cs.jtimes(com, S["q"], S["v"])
        return cs.Function("dsp_outputs", [x, S["p"]], [com, vcom, S["phi"], S["Jv"]],
                           ["x", "p"], ["com", "vcom", "phi", "dphi"])

    @cached_property
    def energy(self) -> cs.Function:
        """``dsp_energy(x) -> (kinetic, potential)`` (J): gravity + linear springs."""
        S = self._sym
        x = cs.vertcat(S["q"], S["v"])
        kinetic = 0.5 * S["v"].T @ S["M"] @ S["v"]
        z_tree = self.backend.com_position()(S["q"])[2]
        angle, _ = self.joint_angles(S["q"], S["v"])
        potential = -GRAVITY[2] * self.backend.total_mass * z_tree + self.passive.energy(angle)
        return cs.Function("dsp_energy", [x], [kinetic, potential], ["x"],
                           ["kinetic", "potential"])

    @cached_property
    def constraint(self) -> cs.Function:
        """``dsp_constraint(q) -> (p_lead_ankle (x, z), J (2 x 4))`` of the open chain."""
        S = self._sym
        p = self.backend.frame_position(self.closure_frame)(S["q"])[[0, 2]]
        return cs.Function("dsp_constraint", [S["q"]], [p, S["J"]], ["q"], ["p", "J"])

    @cached_property
    def com_jacobian(self) -> cs.Function:
        """``dsp_com_jacobian(q) -> J_com`` (2 x 4): whole-body COM velocity = J_com v."""
        S = self._sym
        tree = self.backend.com_position()(S["q"])[[0, 2]]
        J = cs.jacobian(tree, S["q"]) * (self.backend.total_mass / self.total_mass)
        return cs.Function("dsp_com_jacobian", [S["q"]], [J], ["q"], ["J_com"])


_CACHED = {"_sym", "_kkt", "dynamics", "outputs", "energy", "constraint",
           "_semi_implicit"}
