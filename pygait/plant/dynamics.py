"""Forward dynamics of the plant: Pinocchio ABA under joint moments, passive joint
moments and penalty ground reaction forces.

``M(q) a + h(q, v) = S^T (tau_active + tau_passive) + sum_i J_i(q)^T F_i + sum_k J_k(q)^T P_k``

with ``S`` selecting the six actuated joints, ``tau_active`` the moments the joints produce
for the commanded ``tau`` at their rates (:mod:`pygait.plant.actuators`), ``J_i`` the
(x, z) rows of the world-aligned Jacobian of contact point ``i`` and ``F_i`` its ground
force, and ``P_k`` the external forces held on bodies (pushes, :meth:`Plant.set_external_forces`,
at the origin ``k`` of the body's frame). Pinocchio's ABA solves for
``a`` in O(n); the contact Jacobians come from one ``computeJointJacobians`` call per
evaluation. At this size the Pinocchio calls take a few microseconds and the Python around
them dominates, so the hot path (:meth:`Plant.acceleration`, called at every integrator
stage) makes few numpy calls and evaluates the contact law point by point
(:func:`pygait.plant.contact.point_force`, the same law as the vectorised
:func:`~pygait.plant.contact.contact_forces`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pygait.model import ACTUATED_JOINTS, CONTACT_POINTS, HumanModel
from pygait.plant.actuators import TorqueVelocity
from pygait.plant.contact import point_force, released, slide_anchors
from pygait.plant.parameters import PlantParameters
from pygait.plant.passive import passive_joint_torque

__all__ = ["Plant", "Evaluation"]


@dataclass
class Evaluation:
    """Everything one dynamics evaluation computes (reused by the integrator)."""

    a: np.ndarray  # generalised accelerations (Pinocchio order)
    points: np.ndarray  # contact point positions, 4 x 3
    point_velocities: np.ndarray  # 4 x 3
    fx: np.ndarray  # ground forces on the points, 4
    fz: np.ndarray
    tau_passive: np.ndarray  # 6, ACTUATED_JOINTS order
    tau_active: np.ndarray  # 6: the moments the joints produce for the commanded ones
    Jxz: np.ndarray  # 8 x 9: rows (x, z) of each contact point's world Jacobian


class Plant:
    """The 9-DOF walker's forward dynamics (a Pinocchio model plus passive parameters).

    Parameters
    ----------
    human
        The subject's Pinocchio model.
    params
        Passive joint and contact parameters.
    """

    def __init__(self, human: HumanModel, params: PlantParameters) -> None:
        self.human = human
        self.params = params
        self.model = human.model
        self.data = self.model.createData()
        self.actuated = human.actuated
        K, B, Q = params.joint_arrays(ACTUATED_JOINTS)
        self._K, self._B, self._Q = K, B, Q
        #: load-dependent impedance: unloaded values, the foot (0 right, 1 left) of each
        #: joint, and the vertical foot force (N) that gives the loaded values
        self._load_dependent = params.load_dependent
        if self._load_dependent:
            self._Ku, self._Bu = params.unloaded_joint_arrays(ACTUATED_JOINTS)
            self._leg = np.array([0 if name.endswith("_r") else 1 for name in ACTUATED_JOINTS])
            self._full_load_n = (params.full_load * human.total_mass
                                 * float(np.linalg.norm(self.model.gravity.linear)))
        self._lower = self.model.lowerPositionLimit[self.actuated].copy()
        self._upper = self.model.upperPositionLimit[self.actuated].copy()
        c = params.contact_arrays()
        self._kz, self._bz, self._kx, self._bx, self._mu = (c["kz"], c["bz"], c["kx"],
                                                           c["bx"], c["mu"])
        # the same parameters as Python floats, per point, for the point-by-point hot path
        self._point_params = [tuple(float(c[k][i]) for k in ("kz", "bz", "kx", "bx", "mu"))
                              for i in range(len(CONTACT_POINTS))]
        self._frames = human.contact_frames
        self._limit_law = (params.limit_stiffness, params.limit_damping, params.limit_width,
                           params.joint_limits)
        self._contact = params.contact
        nv = self.model.nv
        self._zeros4 = np.zeros(len(CONTACT_POINTS))
        self._lower_tri = np.tril_indices(nv, -1)
        self._act_diag = self.actuated * (nv + 1)  # flat indices of the actuated diagonal
        self._actuators = (TorqueVelocity(ACTUATED_JOINTS) if params.torque_velocity
                           else None)
        self.evaluations = 0
        self._external: list[tuple[int, float, float]] = []

    # ------------------------------------------------------------------ pieces
    def set_external_forces(self, forces: list[tuple[str, float, float]]) -> None:
        """Hold world-frame forces ``(frame, fx, fz)`` (N) on the origins of the named
        frames until the next call (an empty list removes them); the integrator must not
        step across a change (the walk integrates up to each push's start and end)."""
        for frame, _, _ in forces:
            if not self.model.existFrame(frame):
                raise ValueError(f"the plant has no frame {frame!r}")
        self._external = [(self.model.getFrameId(frame), float(fx), float(fz))
                          for frame, fx, fz in forces]

    def _external_force(self, q: np.ndarray) -> np.ndarray:
        """The generalised force of the held external forces at ``q``."""
        gen = np.zeros(self.model.nv)
        for fid, fx, fz in self._external:
            J = pin.computeFrameJacobian(self.model, self.data, q, fid, pin.LOCAL_WORLD_ALIGNED)
            gen += fx * J[0] + fz * J[2]
        return gen

    def joint_impedance(self, fz: np.ndarray | list | None = None
                        ) -> tuple[np.ndarray, np.ndarray]:
        """Linear joint stiffness and damping (ACTUATED_JOINTS order) under the vertical
        contact forces ``fz`` (4, CONTACT_POINTS order; None: no foot loaded)."""
        if not self._load_dependent:
            return self._K, self._B
        if fz is None:
            share = np.zeros(len(self._leg))
        else:
            feet = np.array([fz[0] + fz[1], fz[2] + fz[3]])
            share = np.minimum(feet * (1.0 / self._full_load_n), 1.0)[self._leg]
        return (self._Ku + share * (self._K - self._Ku), self._Bu + share * (self._B - self._Bu))

    def passive_torque(self, q: np.ndarray, v: np.ndarray,
                       fz: np.ndarray | list | None = None) -> np.ndarray:
        """Passive moments of the six joints (ACTUATED_JOINTS order), N m, with the contact
        forces ``fz`` for a load-dependent impedance (:meth:`joint_impedance`)."""
        idx = self.actuated
        K, B = self.joint_impedance(fz)
        return passive_joint_torque(q[idx], v[idx], K, B, self._Q, self._lower,
                                    self._upper, *self._limit_law)

    def active_torque(self, tau: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The moments the joints produce (ACTUATED_JOINTS order) for the commanded ``tau``
        at the generalised velocity ``v`` (:mod:`pygait.plant.actuators`)."""
        if self._actuators is None:
            return np.asarray(tau, dtype=float)
        return self._actuators.apply(tau, v[self.actuated])

    def _kinematics(self, q: np.ndarray, v: np.ndarray):
        """Contact point positions (list of four 3-vectors), the stacked (x, z) Jacobian rows
        (8 x 9: rows 2i (x), 2i+1 (z)) and the point velocities ``Jxz v`` (8)."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        frames = self._frames
        points = [pin.updateFramePlacement(model, data, f).translation for f in frames]
        Jxz = np.concatenate([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[0:3:2]
                              for f in frames])
        return points, Jxz, Jxz @ v

    def _ground_force(self, points, vxz: np.ndarray, anchors: np.ndarray):
        """Ground forces as a list (fx0, fz0, fx1, fz1, ...), or None when nothing pushes."""
        force = None
        vel = None
        for i, x0 in enumerate(anchors.tolist()):
            if x0 != x0:  # NaN: not anchored
                continue
            if vel is None:
                vel = vxz.tolist()
            p = points[i]
            fx, fz = point_force(float(p[0]), float(p[2]), vel[2 * i], vel[2 * i + 1], x0,
                                 *self._point_params[i])
            if fz != 0.0:
                if force is None:
                    force = [0.0] * (2 * len(points))
                force[2 * i] = fx
                force[2 * i + 1] = fz
        return force

    def contact_forces(self, q: np.ndarray, v: np.ndarray,
                       anchors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal and vertical ground force (N) on each contact point at (q, v): the
        ``fx``, ``fz`` of :meth:`evaluate`, without the dynamics (not counted in
        :attr:`evaluations`)."""
        if not self._contact:
            return self._zeros4, self._zeros4
        points, _, vxz = self._kinematics(q, v)
        force = self._ground_force(points, vxz, anchors)
        if force is None:
            return self._zeros4, self._zeros4
        return np.array(force[0::2]), np.array(force[1::2])

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                     anchors: np.ndarray) -> np.ndarray:
        """Generalised accelerations at (q, v) under joint moments ``tau`` (6): the ``a`` of
        :meth:`evaluate`, without the rest (the integrator's stages need only this)."""
        model, data = self.model, self.data
        self.evaluations += 1
        gen = np.zeros(model.nv)
        force = None
        if self._contact:
            points, Jxz, vxz = self._kinematics(q, v)
            force = self._ground_force(points, vxz, anchors)
            if force is not None:
                gen += np.dot(force, Jxz)
        # the vertical forces only matter to a load-dependent impedance (a hot path)
        fz = force[1::2] if force is not None and self._load_dependent else None
        gen[self.actuated] += self.active_torque(tau, v) + self.passive_torque(q, v, fz)
        if self._external:
            gen += self._external_force(q)
        return pin.aba(model, data, q, v, gen).copy()

    def evaluate(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                 anchors: np.ndarray) -> Evaluation:
        """Accelerations and contact quantities at (q, v) under joint moments ``tau`` (6)."""
        model, data = self.model, self.data
        self.evaluations += 1
        points, Jxz, vxz = self._kinematics(q, v)
        gen = np.zeros(model.nv)
        fx = fz = self._zeros4
        if self._contact:
            force = self._ground_force(points, vxz, anchors)
            if force is not None:
                gen += np.dot(force, Jxz)
                fx = np.array(force[0::2])
                fz = np.array(force[1::2])
        tau_passive = self.passive_torque(q, v, fz)
        tau_active = self.active_torque(tau, v)
        gen[self.actuated] += tau_active + tau_passive
        if self._external:
            gen += self._external_force(q)
        a = pin.aba(model, data, q, v, gen).copy()
        vel = np.zeros((len(points), 3))
        vel[:, 0] = vxz[0::2]
        vel[:, 2] = vxz[1::2]
        return Evaluation(a, np.array(points), vel, fx, fz, tau_passive, tau_active, Jxz)

    def stiff_terms(self, ev: Evaluation, q: np.ndarray, v: np.ndarray,
                    anchors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Generalised stiffness and damping of the stiff passive forces at ``ev``.

        Returns ``(K, D)`` (9 x 9) with ``d tau / d q ~ -K`` and ``d tau / d v ~ -D`` for the
        contact springs/dampers of the pushed points and the joint springs/dampers including
        the range-of-motion stiffening. A sticking point contributes its horizontal and
        vertical spring-dampers; a sliding point its vertical one and the friction force
        ``+-mu Fz`` that follows it (so K and D are not symmetric then: leaving this
        coupling out made the step collapse while a toe slid). Gravity, Coriolis and the
        geometric ``dJ^T/dq F`` terms are not stiff and are left out. The integrator's
        W-method needs these terms only approximately.
        """
        nv = self.model.nv
        pushed = False
        if self._contact:
            # d(force)/d(point x, z) of each pushed point, as 8 x 8 matrices over the stacked
            # (x, z) rows: a sticking point's horizontal spring-damper, the vertical one, and
            # for a sliding point the friction force +-mu Fz, which follows the vertical one
            fx, fz = ev.fx.tolist(), ev.fz.tolist()
            for i, x0 in enumerate(anchors.tolist()):
                if x0 != x0 or fz[i] <= 0.0:
                    continue
                if not pushed:
                    pushed = True
                    Fk = np.zeros((2 * len(fz), 2 * len(fz)))
                    Fb = np.zeros_like(Fk)
                kz, bz, kx, bx, mu = self._point_params[i]
                ix, iz = 2 * i, 2 * i + 1
                if abs(fx[i]) < mu * fz[i]:  # sticking: the horizontal spring acts
                    Fk[ix, ix] = kx
                    Fb[ix, ix] = bx
                else:
                    s = mu if fx[i] > 0.0 else -mu
                    Fk[ix, iz] = s * kz
                    Fb[ix, iz] = s * bz
                Fk[iz, iz] = kz
                Fb[iz, iz] = bz
        if pushed:
            J = ev.Jxz
            Jt = J.T
            K = Jt @ Fk @ J
            D = Jt @ Fb @ J
        else:
            K = np.zeros((nv, nv))
            D = np.zeros((nv, nv))
        kj, bj = self.joint_impedance(ev.fz)
        if self.params.joint_limits:
            qa = q[self.actuated]
            excess = qa - np.minimum(np.maximum(qa, self._lower), self._upper)
            if excess.any():
                k_rom, b_rom, width, _ = self._limit_law
                grow = np.expm1(np.abs(excess) / width)
                kj = kj + (k_rom / width) * (grow + 1.0) * (excess != 0)
                bj = bj + b_rom * grow
        K.flat[self._act_diag] += kj
        D.flat[self._act_diag] += bj
        return K, D

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) (CRBA), full symmetric."""
        M = pin.crba(self.model, self.data, q).copy()
        lower = self._lower_tri
        M[lower] = M.T[lower]  # CRBA fills the upper triangle
        return M

    def slide(self, ev: Evaluation, anchors: np.ndarray) -> np.ndarray:
        """Anchors after Coulomb sliding at the state of ``ev``."""
        if not self._contact:
            return anchors
        return slide_anchors(ev.points[:, 0], ev.points[:, 2], ev.point_velocities[:, 0],
                             ev.point_velocities[:, 2], anchors, self._kz, self._bz,
                             self._kx, self._bx, self._mu)

    def released(self, ev: Evaluation, anchors: np.ndarray) -> np.ndarray:
        """Mask of anchored points that have lifted off at the state of ``ev``."""
        return released(ev.points[:, 2], ev.point_velocities[:, 2], anchors, self._kz,
                        self._bz)

    def initial_anchors(self, q: np.ndarray) -> np.ndarray:
        """Anchors for a starting state: points already below ground anchor where they are."""
        points = self.human.contact_positions(q, self.data)
        return np.where(points[:, 2] < 0.0, points[:, 0], np.nan)

    def total_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Kinetic + gravitational energy (J); with passive elements off it is conserved."""
        return self.human.mechanical_energy(q, v, self.data)
