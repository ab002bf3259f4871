"""Forward dynamics of the plant: Pinocchio ABA under joint moments, passive joint
moments and penalty ground reaction forces.

``M(q) a + h(q, v) = S^T (tau + tau_passive) + sum_i J_i(q)^T F_i``

with ``S`` selecting the six actuated joints, ``J_i`` the (x, z) rows of the world-aligned
Jacobian of contact point ``i`` and ``F_i`` its ground force. Pinocchio's ABA solves for
``a`` in O(n); the contact Jacobians come from one ``computeJointJacobians`` call per
evaluation (Python call count, not flops, dominates at this size).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pygait.model import ACTUATED_JOINTS, CONTACT_POINTS, HumanModel
from pygait.plant.contact import contact_forces, released, slide_anchors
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
        self._lower = self.model.lowerPositionLimit[self.actuated].copy()
        self._upper = self.model.upperPositionLimit[self.actuated].copy()
        c = params.contact_arrays()
        self._kz, self._bz, self._kx, self._bx, self._mu = (c["kz"], c["bz"], c["kx"],
                                                           c["bx"], c["mu"])
        self._frames = human.contact_frames
        self._limit_law = (params.limit_stiffness, params.limit_damping, params.limit_width,
                           params.joint_limits)
        self._contact = params.contact
        self._tau = np.zeros(self.model.nv)
        self._force = np.zeros(2 * len(CONTACT_POINTS))
        self._zeros4 = np.zeros(len(CONTACT_POINTS))
        self.evaluations = 0

    # ------------------------------------------------------------------ pieces
    def passive_torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Passive moments of the six joints (ACTUATED_JOINTS order), N m."""
        idx = self.actuated
        return passive_joint_torque(q[idx], v[idx], self._K, self._B, self._Q, self._lower,
                                    self._upper, *self._limit_law)

    def evaluate(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                 anchors: np.ndarray) -> Evaluation:
        """Accelerations and contact quantities at (q, v) under joint moments ``tau`` (6)."""
        model, data = self.model, self.data
        self.evaluations += 1
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        frames = self._frames
        oMf = data.oMf
        # (x, z) rows of the world-aligned linear Jacobians, stacked: rows 2i (x), 2i+1 (z)
        Jxz = np.vstack([pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[0:3:2]
                         for f in frames])
        points = np.array([oMf[f].translation for f in frames])  # 4 x 3
        vxz = Jxz @ v
        tau_passive = self.passive_torque(q, v)
        gen = self._tau
        gen[self.actuated] = tau + tau_passive
        if self._contact:
            fx, fz = contact_forces(points[:, 0], points[:, 2], vxz[0::2], vxz[1::2], anchors,
                                    self._kz, self._bz, self._kx, self._bx, self._mu)
            force = self._force
            force[0::2] = fx
            force[1::2] = fz
            gen = gen + Jxz.T @ force
        else:
            fx = fz = self._zeros4
        a = pin.aba(model, data, q, v, gen).copy()
        vel = np.zeros((len(frames), 3))
        vel[:, 0] = vxz[0::2]
        vel[:, 2] = vxz[1::2]
        return Evaluation(a, points, vel, fx, fz, tau_passive, Jxz)

    def stiff_terms(self, ev: Evaluation, q: np.ndarray, v: np.ndarray,
                    anchors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Generalised stiffness and damping of the stiff passive forces at ``ev``.

        Returns ``(K, D)`` (9 x 9) with ``d tau / d q ~ -K`` and ``d tau / d v ~ -D`` for the
        contact springs/dampers of the points in contact (a clipped, sliding direction
        contributes nothing) and the joint springs/dampers including the range-of-motion
        stiffening. The integrator's implicit stage uses them; they need not be exact.
        """
        nv = self.model.nv
        K = np.zeros((nv, nv))
        D = np.zeros((nv, nv))
        if self._contact:
            z = ev.points[:, 2]
            # only points that are pushed: a zero-force (lifting) point has no stiffness, and a
            # W with stiffness the dynamics lack spoils the step's error estimate
            in_contact = (anchors == anchors) & (ev.fz > 0.0)
            if in_contact.any():
                sticking = in_contact & (np.abs(ev.fx) < self._mu * ev.fz)
                row_k = np.zeros(2 * len(z))
                row_b = np.zeros(2 * len(z))
                row_k[0::2] = self._kx * sticking
                row_b[0::2] = self._bx * sticking
                row_k[1::2] = self._kz * in_contact
                row_b[1::2] = self._bz * in_contact
                J = ev.Jxz
                K += J.T @ (row_k[:, None] * J)
                D += J.T @ (row_b[:, None] * J)
        idx = self.actuated
        kj = self._K.copy()
        bj = self._B.copy()
        if self.params.joint_limits:
            qa = q[idx]
            excess = qa - np.minimum(np.maximum(qa, self._lower), self._upper)
            if excess.any():
                k_rom, b_rom, width, _ = self._limit_law
                grow = np.expm1(np.abs(excess) / width)
                kj += (k_rom / width) * (grow + 1.0) * (excess != 0)
                bj += b_rom * grow
        K[idx, idx] += kj
        D[idx, idx] += bj
        return K, D

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) (CRBA), full symmetric."""
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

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
