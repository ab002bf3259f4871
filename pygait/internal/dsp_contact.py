"""Double-support internal model (Sec. 4.3): the trailing foot rolls over its toe, the
leading foot is free on the plant's ground contact.

The tree (:func:`~pygait.internal.urdf_models.dsp_urdf`, joints
:data:`~pygait.internal.urdf_models.DSP_JOINTS`) is rooted at the trailing toe point, pinned
to the ground: ``q = (trail_toe, trail_ankle, trail_knee, hip, lead_knee, lead_ankle)``,
plant angles with clinical signs (``trail_toe`` the trailing foot's pitch, heel up
positive; ``hip`` the leading hip flexion minus the trailing one, so the HAT's tilt
cancels). No loop is closed: the leading heel and toe feel the plant's penalty law
(:mod:`pygait.plant.contact`),

    Fz = max(0, -Kz z - Bz dz),   Fx = clip(Kx (x0 - x) - Bx dx, -mu Fz, mu Fz),

with the plant's contact parameters, on the plant's ground and from the plant's *anchors*
``x0`` (where each point touched down), which are model parameters measured every sample
(:func:`contact_parameters`). A point that is not anchored feels the law only below ground,
from its position at the start of the prediction.

The dissertation pins both ankles over flat feet and closes the five-bar chain with
Lagrange multipliers (Eqs. 4.16-4.20). Here the trailing foot pivots about its toe, because
with both knees nearly straight at heel strike the flat-foot chain is singular, and the
leading foot is on the plant's one-sided contact, because a pin there lets the MPC pull the
body forward through a heel the plant has unloaded (docs/internal_models.md).

The contact is far too stiff for an explicit step at the 1/120 s sample, so the predictor is
linearly implicit in the contact's and the joints' stiffness and damping (the Jacobians of
the point forces, mapped through the point Jacobians), and extrapolated once to second order.

Inputs ``u`` (:data:`DSP_INPUTS`): the plant's moments at the trailing ankle, trailing knee,
leading knee and leading ankle (N m, plant signs). The hips are the PD loops' job (Sec.
4.1.3): the chain's hip joint is passive and has no spring.

Parameters ``p`` (model frame: origin at the trailing toe point, world axes):
``(ground_z, heel_x0, heel_anchored, toe_x0, toe_anchored)`` for the leading foot's points.
"""

from __future__ import annotations

import pickle
from functools import cached_property

import casadi as cs
import numpy as np

from pygait.core.sides import LETTER, other_side
from pygait.internal.backend import GRAVITY, AdamBackend, BackendFactory
from pygait.internal.common import PassiveJoints, linearly_implicit_velocity
from pygait.internal.urdf_models import DSP_JOINTS, dsp_urdf
from pygait.plant.actuators import TorqueVelocity
from pygait.plant.parameters import PlantParameters, table_2_3
from pygait.subject.anthropometry import Subject

__all__ = ["DSPContactModel", "contact_parameters", "DSP_INPUTS"]

#: The inputs (the plant joints' moments and passive moments, in this order).
DSP_INPUTS = ("trail_ankle", "trail_knee", "lead_knee", "lead_ankle")

G = float(np.linalg.norm(GRAVITY[:3]))  # m/s^2


def _point_force(kz: float, bz: float, kx: float, bx: float, mu: float) -> cs.Function:
    """``(x, z, dx, dz, x0, anchored) -> F (2,)``: the plant's law for one point."""
    x, z, dx, dz, x0, on = (cs.SX.sym(n) for n in ("x", "z", "dx", "dz", "x0", "on"))
    active = cs.fmax(on, z < 0)  # an unanchored point is pushed only below ground
    fz = active * cs.fmax(0, -kz * z - bz * dz)
    limit = mu * fz
    fx = cs.fmin(cs.fmax(kx * (x0 - x) - bx * dx, -limit), limit)
    return cs.Function("point_force", [x, z, dx, dz, x0, on], [cs.vertcat(fx, fz)])


class DSPContactModel:
    """Double-support internal model of a subject, for one leading side: the trailing foot
    pivots about its toe point, pinned to the ground; the leading foot is free on the
    plant's penalty contact.

    Parameters
    ----------
    subject
        The walker.
    params
        Plant passive parameters: the joints' springs and dampers and the heel's and toe's
        contact values (default :func:`~pygait.plant.parameters.table_2_3` ``("dsp")``).
        With a load-dependent set (``unloaded`` given) each leg blends its unloaded and
        loaded values by its foot's load, as the plant does: the leading foot's is the
        model's contact force, the trailing foot carries the rest of the weight.
    leading_side
        ``"right"`` or ``"left"``: the plant leg that struck last.
    passive
        Override of the passive joint law (e.g. ``model.passive.without_damping()``).
    backend
        Factory ``(urdf, joint_names) -> SymbolicBackend``.
    """

    #: number of coordinates (:data:`~pygait.internal.urdf_models.DSP_JOINTS`)
    nq = 6
    #: number of model parameters ``p`` (:func:`contact_parameters`)
    n_param = 5

    def __init__(self, subject: Subject, params: PlantParameters | None = None,
                 leading_side: str = "right", passive: PassiveJoints | None = None,
                 backend: BackendFactory = AdamBackend) -> None:
        self.subject = subject
        self.leading_side = leading_side
        self.trailing_side = other_side(leading_side)
        tr, ld = LETTER[self.trailing_side], LETTER[leading_side]
        #: plant joints of the four inputs / passive moments, in DSP_INPUTS order
        self.plant_joints = (f"ankle_angle_{tr}", f"knee_angle_{tr}", f"knee_angle_{ld}",
                             f"ankle_angle_{ld}")
        params = params or table_2_3("dsp")
        if params.heel is None or params.toe is None:
            raise ValueError("the contact model needs the heel's and toe's contact values")
        self.contact = tuple((c.vertical_stiffness, c.vertical_damping,
                              c.horizontal_stiffness, c.horizontal_damping, c.friction)
                             for c in (params.heel, params.toe))
        loaded = params.with_loads(("right", "left"))
        self.passive = passive or PassiveJoints.from_parameters(loaded, subject,
                                                                self.plant_joints)
        #: a load-dependent set (``PlantParameters.unloaded``): the law of unloaded legs and
        #: the foot force (N) of a full load; the model's leading-foot force is explicit, so
        #: its legs follow their load as the plant's do
        self.unloaded_passive = None
        if passive is None and params.load_dependent:
            self.unloaded_passive = PassiveJoints.from_parameters(params.with_loads(()),
                                                                  subject, self.plant_joints)
        self.urdf = dsp_urdf(subject)
        self.backend = backend(self.urdf, DSP_JOINTS)
        eye = np.eye(self.nq)
        #: generalised force = S @ u (DSP_INPUTS order: q[1], q[2], q[4], q[5])
        self.S = np.column_stack([eye[:, 1], eye[:, 2], eye[:, 4], eye[:, 5]])
        #: the inputs' moment generators, as the plant's (None: ideal)
        self.actuators = TorqueVelocity(self.plant_joints) if params.torque_velocity else None
        self.total_mass = self.backend.total_mass
        self.full_load_n = params.full_load * self.total_mass * G

    def same_dynamics(self, other) -> bool:
        """Whether ``other`` is the same model up to the plant joints it stands for (the two
        leading sides of a symmetric walker): its MPC graphs can be shared."""
        def same(a, b):
            return (a is None and b is None) or (a is not None and b is not None
                                                 and a.same_law(b))
        return (isinstance(other, DSPContactModel) and self.urdf == other.urdf
                and pickle.dumps(self.subject) == pickle.dumps(other.subject)
                and self.passive.same_law(other.passive) and self.contact == other.contact
                and same(self.unloaded_passive, other.unloaded_passive)
                and self.full_load_n == other.full_load_n
                and (self.actuators is None) == (other.actuators is None))

    # ------------------------------------------------------------------ symbols
    @cached_property
    def _sym(self) -> dict:
        q = cs.SX.sym("q", self.nq)
        v = cs.SX.sym("v", self.nq)
        u = cs.SX.sym("u", 4)
        p = cs.SX.sym("p", self.n_param)
        return {"q": q, "v": v, "u": u, "p": p, "M": self.backend.mass_matrix()(q),
                "h": self.backend.bias()(q, v)}

    def joint_angles(self, q, v):
        """Plant joint angles and rates of the four inputs (DSP_INPUTS order)."""
        k = [1, 2, 4, 5]
        return cs.vertcat(*(q[i] for i in k)), cs.vertcat(*(v[i] for i in k))

    @cached_property
    def _contact_terms(self) -> tuple[cs.SX, cs.SX, cs.SX, cs.SX]:
        """Generalised contact force, its damping and stiffness matrices, and the leading
        foot's force (x, z)."""
        S = self._sym
        q, v, p = S["q"], S["v"], S["p"]
        tau = cs.SX.zeros(self.nq)
        D = cs.SX.zeros(self.nq, self.nq)
        K = cs.SX.zeros(self.nq, self.nq)
        total = cs.SX.zeros(2)
        point = [cs.SX.sym(n) for n in ("xs", "zs", "dxs", "dzs", "x0", "on")]
        # the points on the law, in ``p`` order (anchor and flag from p[1])
        for k, (frame, values) in enumerate(zip(("lead_heel", "lead_toe"), self.contact,
                                                strict=True)):
            law = _point_force(*values)
            F_s = law(*point)
            # the force's slopes in the point's position and velocity (the stiff terms)
            slopes = cs.Function("slopes", point, [cs.jacobian(F_s, cs.vertcat(*point[:2])),
                                                   cs.jacobian(F_s, cs.vertcat(*point[2:4]))])
            pos = self.backend.frame_position(frame)(q)[[0, 2]]
            J = self.backend.frame_jacobian(frame)(q)[[0, 2], :]
            vel = J @ v
            args = (pos[0], pos[1] - p[0], vel[0], vel[1], p[1 + 2 * k], p[2 + 2 * k])
            F = law(*args)
            dF_dpos, dF_dvel = slopes(*args)
            tau += J.T @ F
            D -= J.T @ dF_dvel @ J
            K -= J.T @ dF_dpos @ J
            total += F
        return tau, D, K, total

    def _active(self, u, rate):
        """The moments the inputs' generators produce at the joints' rates."""
        return u if self.actuators is None else self.actuators.symbolic(u, rate)

    def _passive_law(self, angle, rate, lead_fz) -> tuple[cs.SX, cs.SX]:
        """Passive moments without linear damping, and the linear damping (DSP_INPUTS
        order). With a load-dependent set each leg blends its unloaded and loaded values by
        its foot's load, as the plant does: the leading foot's force is the model's contact
        force, the trailing foot's the rest of the body weight (static split)."""
        loaded = self.passive.torque(angle, rate, linear_damping=False)
        if self.unloaded_passive is None:
            return loaded, cs.DM(self.passive.damping)
        weight = self.total_mass * G
        lead = cs.fmin(1, lead_fz / self.full_load_n)
        trail_fz = cs.fmax(0, weight - lead_fz)
        trail = cs.fmin(1, trail_fz / self.full_load_n)
        share = cs.vertcat(trail, trail, lead, lead)  # trailing ankle, knee; leading knee, ankle
        unloaded = self.unloaded_passive.torque(angle, rate, linear_damping=False)
        Bu, Bl = cs.DM(self.unloaded_passive.damping), cs.DM(self.passive.damping)
        return unloaded + share * (loaded - unloaded), Bu + share * (Bl - Bu)

    # ------------------------------------------------------------------ functions
    @cached_property
    def mass_matrix(self) -> cs.Function:
        """``M(q)`` of the tree."""
        return self.backend.mass_matrix()

    def predictor(self, substeps: int = 1) -> cs.Function:
        """Discrete-time model ``dsp_step(x, u, dt, p) -> (x_next, force)``.

        The step is linearly implicit Euler: ``(M + h D + h^2 K) v+ = M v + h (f + D_c v)``,
        ``q+ = q + h v+``, with ``D``, ``K`` the joints' damping and the contact's damping
        and stiffness (``D_c`` the contact's, whose force ``f`` holds at ``v``), taken
        ``substeps`` times per sample and extrapolated once, ``2 x(h/2, twice) - x(h)``:
        second order, and stable however stiff the contact, as the Euler step is (the entry
        ``T22`` of the extrapolated linearly implicit Euler method with the step sequence
        1, 2; Deuflhard 1985, Hairer & Wanner, *Solving ODEs II*, Sec. IV.9). Three Euler
        evaluations per substep. Over the last sample of subject01's double supports the
        Euler step alone is 0.027 m/s of COM velocity off the plant's, the extrapolated one
        0.002 (docs/mpc.md, "The double support's predictor is second order").

        ``force`` is the leading foot's ground force (x, z; N) at the start of the sample.
        """
        if substeps < 1:
            raise ValueError("substeps must be >= 1")
        x = cs.SX.sym("x", 2 * self.nq)
        u = cs.SX.sym("u", 4)
        dt = cs.SX.sym("dt")
        p = cs.SX.sym("p", self.n_param)
        g = self._semi_implicit

        def euler(n):
            # the first substep's foot force is the one at the start of the sample: one
            # evaluation of the contact serves the step and the output
            x_next, force = g(x, u, p, dt / n)
            for _ in range(n - 1):
                x_next = g(x_next, u, p, dt / n)[0]
            return x_next, force

        x_next, force = euler(substeps)
        x_next = 2 * euler(2 * substeps)[0] - x_next
        # the Euler steps from x share M(q), the bias and the contact Jacobians: eliminated
        # once here, not in every sample of an NLP
        F = cs.Function("dsp_contact_step", [x, u, dt, p], [x_next, force],
                        ["x", "u", "dt", "p"], ["x_next", "force"], {"cse": True})
        return F.expand()

    @cached_property
    def _semi_implicit(self) -> cs.Function:
        S = self._sym
        h = cs.SX.sym("h")
        x = cs.vertcat(S["q"], S["v"])
        angle, rate = self.joint_angles(S["q"], S["v"])
        Sel = cs.DM(self.S)
        tau_c, D_c, K_c, total = self._contact_terms
        passive, damping = self._passive_law(angle, rate, total[1])
        active = Sel @ self._active(S["u"], rate)
        tau = active + Sel @ passive + tau_c
        # the contact's force and the generators' hold at v, their slopes act at v+ (the
        # generators' loss with speed is a damper)
        D_a = -cs.jacobian(active, S["v"])
        D = Sel @ cs.diag(damping) @ Sel.T + D_c + D_a
        v_next = linearly_implicit_velocity(S["M"], S["v"], h, D, K_c,
                                            tau - S["h"] + (D_c + D_a) @ S["v"])
        return cs.Function("dsp_contact_semi_implicit", [x, S["u"], S["p"], h],
                           [cs.vertcat(S["q"] + h * v_next, v_next), total])

    @cached_property
    def dynamics(self) -> cs.Function:
        """``dsp_dynamics(x, u, p) -> (a, tau, force)``: the model's accelerations in
        continuous time, the generalised forces (inputs, passive moments, contact) that give
        them, ``M a + h = tau``, and the leading foot's ground force (x, z; N)."""
        S = self._sym
        x = cs.vertcat(S["q"], S["v"])
        angle, rate = self.joint_angles(S["q"], S["v"])
        tau_c, _D, _K, total = self._contact_terms
        passive, damping = self._passive_law(angle, rate, total[1])
        tau = cs.DM(self.S) @ (self._active(S["u"], rate) + passive - damping * rate) + tau_c
        a = cs.solve(S["M"], tau - S["h"])
        return cs.Function("dsp_contact_dynamics", [x, S["u"], S["p"]], [a, tau, total],
                           ["x", "u", "p"], ["a", "tau", "force"])

    @cached_property
    def outputs(self) -> cs.Function:
        """``dsp_outputs(x, p) -> (com, vcom)``: whole-body COM (x, z) and its velocity in the
        model frame."""
        S = self._sym
        x = cs.vertcat(S["q"], S["v"])
        com = self.backend.com_position()(S["q"])[[0, 2]]
        vcom = cs.jtimes(com, S["q"], S["v"])
        return cs.Function("dsp_outputs", [x, S["p"]], [com, vcom], ["x", "p"],
                           ["com", "vcom"])

    @cached_property
    def com_jacobian(self) -> cs.Function:
        """``J_com(q)`` (2 x nq): COM velocity = J_com v."""
        S = self._sym
        J = cs.jacobian(self.backend.com_position()(S["q"])[[0, 2]], S["q"])
        return cs.Function("dsp_com_jacobian", [S["q"]], [J], ["q"], ["J_com"])


def contact_parameters(human, q: np.ndarray, anchors: np.ndarray, leading: str) -> np.ndarray:
    """The model parameters ``p`` of a plant state: the plant's ground height and the
    leading heel's and toe's anchors in the model frame (origin at the trailing toe).

    Parameters
    ----------
    human : pygait.model.HumanModel
        The plant model.
    q : numpy.ndarray
        Plant positions (Pinocchio order).
    anchors : numpy.ndarray
        The plant's contact anchors (world x, NaN when not anchored), CONTACT_POINTS order.
    leading : str
        The leading side.

    Returns
    -------
    numpy.ndarray
        ``(ground_z, heel_x0, heel_anchored, toe_x0, toe_anchored)``; a point that is not
        anchored has its own x as ``x0``.
    """
    from pygait.model import CONTACT_POINTS

    ld, tr = LETTER[leading], LETTER[other_side(leading)]
    points = human.contact_positions(q)
    origin = points[CONTACT_POINTS.index(f"toe_{tr}")]
    p = [-origin[2]]
    for name in (f"heel_{ld}", f"toe_{ld}"):
        k = CONTACT_POINTS.index(name)
        anchored = bool(np.isfinite(anchors[k]))
        x0 = anchors[k] if anchored else points[k, 0]
        p += [float(x0 - origin[0]), float(anchored)]
    return np.array(p)
