"""Double-support internal model with the plant's ground contact under the leading foot.

:class:`~pygait.internal.dsp.DSPModel` closes the chain at the leading heel with a pin: the
ground there can pull as well as push, horizontally without limit. The plant's foot cannot
(docs/mpc.md, "The DSP model's bias is a horizontal force on an unloaded heel"): with the
pinned model the MPC flexes the leading knee to pull the body forward through the heel, and
in the plant that lifts the foot instead. This model is the same tree as the heel model
(rooted at the trailing toe, :data:`~pygait.internal.urdf_models.DSP_TOE_HEEL_JOINTS`), but
the leading foot is free: its heel and toe points feel the plant's penalty law
(:mod:`pygait.plant.contact`),

    Fz = max(0, -Kz z - Bz dz),   Fx = clip(Kx (x0 - x) - Bx dx, -mu Fz, mu Fz),

with the plant's contact parameters, on the plant's ground and from the plant's *anchors*
``x0`` (where each point touched down), which are model parameters measured every sample
(:func:`contact_parameters`). A point that is not anchored feels the law only below ground,
from its position at the start of the prediction. The trailing toe stays a pivot, or, with
``trailing_foot="contact"``, is free too: two sliders at it (:data:`~pygait.internal.
urdf_models.DSP_FREE_JOINTS`, a planar floating base) let it slide and lift, and the
trailing heel and toe feel the same law from their anchors. The pinned toe holds the
trailing foot on the ground to the phase's end, where the plant's foot unloads, lifts and
spins under the push-off's ankle moment; the free toe shows the model that.

The contact is far too stiff for an explicit step at the 1/120 s sample, so the predictor is
linearly implicit in the contact's and the joints' stiffness and damping (the Jacobians of
the point forces, mapped through the point Jacobians), and extrapolated once to second order.

Parameters ``p`` (model frame: origin at the trailing toe point, world axes):
``(ground_z, heel_x0, heel_anchored, toe_x0, toe_anchored)`` for the leading foot's points,
and with a free trailing toe ``(trail_heel_x0, trail_heel_anchored, trail_toe_x0,
trail_toe_anchored)`` after them.
"""

from __future__ import annotations

import pickle
from functools import cached_property

import casadi as cs
import numpy as np

from pygait.core.sides import LETTER, other_side
from pygait.internal.backend import GRAVITY, AdamBackend
from pygait.internal.common import PassiveJoints, linearly_implicit_velocity
from pygait.internal.dsp import BackendFactory, TreeAccessors
from pygait.internal.urdf_models import DSP_FREE_JOINTS, DSP_TOE_HEEL_JOINTS, dsp_urdf
from pygait.plant.parameters import PlantParameters, table_2_3
from pygait.subject.anthropometry import Subject

__all__ = ["DSPContactModel", "contact_parameters", "N_CONTACT_PARAMS", "CONTACT_METHODS",
           "TRAILING_FEET"]

G = float(np.linalg.norm(GRAVITY[:3]))  # m/s^2

#: Number of model parameters (``p``) with the trailing toe pinned (and free: ``+ 4``).
N_CONTACT_PARAMS = 5

#: The trailing foot's models (:class:`DSPContactModel`).
TRAILING_FEET = ("toe", "contact")

#: The predictor's integration methods (:meth:`DSPContactModel.predictor`).
CONTACT_METHODS = ("extrapolated", "euler")


def _point_force(kz: float, bz: float, kx: float, bx: float, mu: float) -> cs.Function:
    """``(x, z, dx, dz, x0, anchored) -> F (2,)``: the plant's law for one point."""
    x, z, dx, dz, x0, on = (cs.SX.sym(n) for n in ("x", "z", "dx", "dz", "x0", "on"))
    active = cs.fmax(on, z < 0)  # an unanchored point is pushed only below ground
    fz = active * cs.fmax(0, -kz * z - bz * dz)
    limit = mu * fz
    fx = cs.fmin(cs.fmax(kx * (x0 - x) - bx * dx, -limit), limit)
    return cs.Function("point_force", [x, z, dx, dz, x0, on], [cs.vertcat(fx, fz)])


class DSPContactModel(TreeAccessors):
    """Double-support model with a free leading foot on the plant's penalty contact.

    Parameters
    ----------
    subject
        The walker.
    params
        Plant passive parameters: the joints' springs and dampers and the heel's and toe's
        contact values. With a load-dependent set (``unloaded`` given) each leg blends its
        unloaded and loaded values by its foot's load, as the plant does: the leading foot's
        is the model's contact force, the trailing foot carries the rest of the weight.
    leading_side
        ``"right"`` or ``"left"``.
    passive
        Override of the passive joint law.
    backend
        Factory ``(urdf, joint_names) -> SymbolicBackend``.
    trailing_foot
        ``"toe"`` (default): the trailing foot pivots about its toe point, pinned to the
        ground. ``"contact"``: the toe is free (two sliders first in ``q``, at zero where
        the plant's toe is) and the trailing heel and toe are on the contact law too.
    """

    leading_foot = "contact"

    def __init__(self, subject: Subject, params: PlantParameters | None = None,
                 leading_side: str = "right", passive: PassiveJoints | None = None,
                 backend: BackendFactory = AdamBackend, trailing_foot: str = "toe") -> None:
        if trailing_foot not in TRAILING_FEET:
            raise ValueError(f"trailing_foot must be one of {TRAILING_FEET}, got "
                             f"{trailing_foot!r}")
        self.trailing_foot = trailing_foot
        free = trailing_foot == "contact"
        #: model parameters ``p``
        self.n_param = N_CONTACT_PARAMS + (4 if free else 0)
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
        self._full_load = params.full_load
        #: the tree (with a free toe, as Pinocchio reads it: two prismatic joints at the root)
        self.urdf = dsp_urdf(subject, trailing_foot="free" if free else "toe",
                             leading_foot="heel")
        if free:  # the toe tree on adam's floating base (adam's sliders fail, backend.py)
            self.backend = backend(dsp_urdf(subject, trailing_foot="toe", leading_foot="heel"),
                                   DSP_TOE_HEEL_JOINTS, translating_base=DSP_FREE_JOINTS[:2])
        else:
            self.backend = backend(self.urdf, DSP_TOE_HEEL_JOINTS)
        joints = self.backend.joint_names
        self.nq = len(joints)
        #: index of trail_toe (the trailing foot's pitch, heel rise positive) in q
        self.toe_index = joints.index("trail_toe")
        self._o = self.toe_index + 1  # index of trail_ankle in q
        eye = np.eye(self.nq)
        #: leading ankle angle = c @ q
        self.c = eye[self.nq - 1].copy()
        o = self._o
        #: generalised force = S @ u (DSP_INPUTS order)
        self.S = np.column_stack([eye[:, o], eye[:, o + 1], eye[:, o + 3], self.c])
        self.total_mass = self.backend.total_mass
        self.full_load_n = self._full_load * self.total_mass * G

    def same_dynamics(self, other) -> bool:
        """Whether ``other`` is the same model up to the plant joints it stands for."""
        def same(a, b):
            return (a is None and b is None) or (a is not None and b is not None
                                                 and a.same_law(b))
        return (isinstance(other, DSPContactModel) and self.urdf == other.urdf
                and self.trailing_foot == other.trailing_foot
                and pickle.dumps(self.subject) == pickle.dumps(other.subject)
                and self.passive.same_law(other.passive) and self.contact == other.contact
                and same(self.unloaded_passive, other.unloaded_passive)
                and self.full_load_n == other.full_load_n)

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
        k = [self._o, self._o + 1, self._o + 3, self._o + 4]
        return cs.vertcat(*(q[i] for i in k)), cs.vertcat(*(v[i] for i in k))

    @cached_property
    def _contact_terms(self) -> tuple[cs.SX, cs.SX, cs.SX, cs.SX, cs.SX]:
        """Generalised contact force, its damping and stiffness matrices, the leading and
        the trailing foot's force (x, z; the trailing one zero with its toe pinned)."""
        S = self._sym
        q, v, p = S["q"], S["v"], S["p"]
        tau = cs.SX.zeros(self.nq)
        D = cs.SX.zeros(self.nq, self.nq)
        K = cs.SX.zeros(self.nq, self.nq)
        totals = {"lead": cs.SX.zeros(2), "trail": cs.SX.zeros(2)}
        point = [cs.SX.sym(n) for n in ("xs", "zs", "dxs", "dzs", "x0", "on")]
        # the points on the law, in ``p`` order (anchor and flag from p[1]); each foot's
        # heel and toe take the heel's and toe's values; the trailing toe point is the
        # trailing foot's origin
        heel, toe = self.contact
        points = [("lead", "lead_heel", heel), ("lead", "lead_toe", toe)]
        if self.trailing_foot == "contact":
            points += [("trail", "trail_heel", heel), ("trail", "trail_foot", toe)]
        for k, (foot, frame, values) in enumerate(points):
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
            totals[foot] += F
        return tau, D, K, totals["lead"], totals["trail"]

    def _passive_law(self, angle, rate, lead_fz, trail_fz=None) -> tuple[cs.SX, cs.SX]:
        """Passive moments without linear damping, and the linear damping (DSP_INPUTS
        order). With a load-dependent set each leg blends its unloaded and loaded values by
        its foot's load, as the plant does: the leading foot's force is the model's contact
        force; the trailing foot's is too where its toe is free (``trail_fz``), and
        otherwise the rest of the body weight (static split)."""
        loaded = self.passive.torque(angle, rate, linear_damping=False)
        if self.unloaded_passive is None:
            return loaded, cs.DM(self.passive.damping)
        weight = self.total_mass * G
        lead = cs.fmin(1, lead_fz / self.full_load_n)
        trail_fz = cs.fmax(0, weight - lead_fz) if trail_fz is None else trail_fz
        trail = cs.fmin(1, trail_fz / self.full_load_n)
        share = cs.vertcat(trail, trail, lead, lead)  # trailing ankle, knee; leading knee, ankle
        unloaded = self.unloaded_passive.torque(angle, rate, linear_damping=False)
        Bu, Bl = cs.DM(self.unloaded_passive.damping), cs.DM(self.passive.damping)
        return unloaded + share * (loaded - unloaded), Bu + share * (Bl - Bu)

    # ------------------------------------------------------------------ functions
    def predictor(self, substeps: int = 1, method: str = "extrapolated",
                  expand: bool = True) -> cs.Function:
        """Discrete-time model ``dsp_step(x, u, dt, p) -> (x_next, force)``.

        The step is linearly implicit Euler: ``(M + h D + h^2 K) v+ = M v + h (f + D_c v)``,
        ``q+ = q + h v+``, with ``D``, ``K`` the joints' damping and the contact's damping
        and stiffness (``D_c`` the contact's, whose force ``f`` holds at ``v``).
        ``method`` (one of :data:`CONTACT_METHODS`):

        * ``"extrapolated"`` (default): one Richardson extrapolation of it, ``2 x(h/2, twice)
          - x(h)``: second order, and stable however stiff the contact, as the Euler step
          is (the entry ``T22`` of the extrapolated linearly implicit Euler method with the
          step sequence 1, 2; Deuflhard 1985, Hairer & Wanner, *Solving ODEs II*, Sec.
          IV.9). Three Euler evaluations per substep. Over the last sample of subject01's
          double supports the Euler step's COM velocity is 0.027 m/s off the plant's, this
          one's 0.002 (docs/mpc.md, "The double support's predictor is second order");
        * ``"euler"``: the Euler step itself, once per substep (first order).

        ``force`` is the leading foot's ground force (x, z; N) at the start of the sample.
        """
        if method not in CONTACT_METHODS:
            raise ValueError(f"method must be one of {CONTACT_METHODS}, got {method!r}")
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
        if method == "extrapolated":
            x_next = 2 * euler(2 * substeps)[0] - x_next
        # the Euler steps from x share M(q), the bias and the contact Jacobians: eliminated
        # once here, not in every sample of an NLP
        F = cs.Function("dsp_contact_step", [x, u, dt, p], [x_next, force],
                        ["x", "u", "dt", "p"], ["x_next", "force"], {"cse": True})
        return F.expand() if expand else F

    @cached_property
    def _semi_implicit(self) -> cs.Function:
        S = self._sym
        h = cs.SX.sym("h")
        x = cs.vertcat(S["q"], S["v"])
        angle, rate = self.joint_angles(S["q"], S["v"])
        Sel = cs.DM(self.S)
        tau_c, D_c, K_c, total, trail = self._contact_terms
        passive, damping = self._passive_law(
            angle, rate, total[1], trail[1] if self.trailing_foot == "contact" else None)
        tau = Sel @ (S["u"] + passive) + tau_c
        D = Sel @ cs.diag(damping) @ Sel.T + D_c
        v_next = linearly_implicit_velocity(S["M"], S["v"], h, D, K_c,
                                            tau - S["h"] + D_c @ S["v"])
        return cs.Function("dsp_contact_semi_implicit", [x, S["u"], S["p"], h],
                           [cs.vertcat(S["q"] + h * v_next, v_next), total])

    @cached_property
    def outputs(self) -> cs.Function:
        """``dsp_outputs(x, p) -> (com, vcom, phi, dphi)``: whole-body COM (x, z) and its
        velocity in the model frame; ``phi``, ``dphi`` are zero (no loop to close)."""
        S = self._sym
        x = cs.vertcat(S["q"], S["v"])
        com = self.backend.com_position()(S["q"])[[0, 2]]
        vcom = cs.jtimes(com, S["q"], S["v"])
        zero = cs.SX.zeros(2)
        return cs.Function("dsp_outputs", [x, S["p"]], [com, vcom, zero, zero],
                           ["x", "p"], ["com", "vcom", "phi", "dphi"])

    @cached_property
    def com_jacobian(self) -> cs.Function:
        """``J_com(q)`` (2 x nq): COM velocity = J_com v."""
        S = self._sym
        J = cs.jacobian(self.backend.com_position()(S["q"])[[0, 2]], S["q"])
        return cs.Function("dsp_com_jacobian", [S["q"]], [J], ["q"], ["J_com"])


def contact_parameters(human, q: np.ndarray, anchors: np.ndarray, leading: str,
                       trailing_foot: str = "toe") -> np.ndarray:
    """The model parameters ``p`` of a plant state: the plant's ground height and the
    leading heel's and toe's anchors in the model frame (origin at the trailing toe), and
    with ``trailing_foot="contact"`` the trailing heel's and toe's after them.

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
    trailing_foot : str
        The model's :attr:`DSPContactModel.trailing_foot`.
    """
    from pygait.model import CONTACT_POINTS

    ld, tr = LETTER[leading], LETTER[other_side(leading)]
    points = human.contact_positions(q)
    origin = points[CONTACT_POINTS.index(f"toe_{tr}")]
    p = [-origin[2]]
    names = [f"heel_{ld}", f"toe_{ld}"]
    if trailing_foot == "contact":
        names += [f"heel_{tr}", f"toe_{tr}"]
    for name in names:
        k = CONTACT_POINTS.index(name)
        anchored = bool(np.isfinite(anchors[k]))
        x0 = anchors[k] if anchored else points[k, 0]
        p += [float(x0 - origin[0]), float(anchored)]
    return np.array(p)
