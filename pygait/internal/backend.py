"""Symbolic rigid-body backend for the internal models: URDF -> CasADi functions.

The internal MPC models are *fixed-base, revolute-only* trees (their root link is the
ground, called ``world``), so the backend interface is the fixed-base one: ``q`` and ``v``
are the joint positions and velocities in the order of the joint names given at
construction. Every quantity is a :class:`casadi.Function` built from ``SX`` so callers can
embed it in larger expressions and ``expand`` the result.

:class:`SymbolicBackend` is the interface; :class:`AdamBackend` implements it with
``adam.casadi.KinDynComputations`` (DESIGN.md, "Symbolic dynamics": ``pinocchio.casadi`` is
not in the PyPI wheels). A ``pinocchio.casadi`` backend would implement the same methods.

adam is a floating-base library. For a fixed base we pass the identity as the base
transform and a zero base twist, and keep the joint blocks: the joint-joint block of the
floating-base mass matrix is the fixed-base mass matrix, and the joint rows of the bias
with zero base velocity are the fixed-base Coriolis + gravity terms. Frame velocities are in
adam's *mixed* representation, which for a frame is Pinocchio's ``LOCAL_WORLD_ALIGNED``:
linear velocity of the frame origin and angular velocity, both in world axes.
"""

from __future__ import annotations

import sys
import types
from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import casadi as cs
import numpy as np

from pygait.core.gravity import GRAVITY as G

__all__ = ["SymbolicBackend", "AdamBackend", "BackendFactory", "GRAVITY"]

#: Gravity as adam's 6-vector (linear, angular). Pinocchio's default is 9.81; adam's own
#: default is 9.80665, so it is always passed explicitly.
GRAVITY = np.array([0.0, 0.0, -G, 0.0, 0.0, 0.0])


def _adam_kindyn():
    """``adam.casadi.KinDynComputations``, importable without ``liecasadi``.

    adam-robotics 0.5.0's ``adam.casadi`` package imports its inverse-kinematics helper,
    which needs ``liecasadi``, a package adam does not declare as a dependency. The dynamics
    do not use it, so when it is missing the helper module is replaced by an empty one.
    """
    try:
        from adam.casadi import KinDynComputations
    except ModuleNotFoundError as exc:
        if exc.name != "liecasadi":
            raise
        stub = types.ModuleType("adam.casadi.inverse_kinematics")
        stub.InverseKinematics = stub.TargetType = None
        sys.modules["adam.casadi.inverse_kinematics"] = stub
        sys.modules.pop("adam.casadi", None)
        from adam.casadi import KinDynComputations
    return KinDynComputations


@runtime_checkable
class SymbolicBackend(Protocol):
    """What the internal models need from a symbolic rigid-body library.

    All methods return :class:`casadi.Function` objects over ``SX`` with inputs ``q``
    (and ``v``), each of length :attr:`nq`, ordered as :attr:`joint_names`.
    """

    joint_names: tuple[str, ...]
    nq: int
    total_mass: float

    def mass_matrix(self) -> cs.Function:
        """``M(q)``, (nq x nq)."""

    def bias(self) -> cs.Function:
        """``h(q, v) = C(q, v) v + g(q)`` (nq), so that ``M a + h = tau``."""

    def frame_position(self, frame: str) -> cs.Function:
        """World position (3) of a frame's origin, ``p(q)``."""

    def frame_rotation(self, frame: str) -> cs.Function:
        """World rotation matrix (3 x 3) of a frame, ``R(q)``."""

    def frame_jacobian(self, frame: str) -> cs.Function:
        """(6 x nq) Jacobian of a frame, rows (linear; angular), world axes, ``J(q)``."""

    def frame_velocity(self, frame: str) -> cs.Function:
        """World linear velocity (3) of a frame's origin, ``(q, v) -> J_lin(q) v``."""

    def com_position(self) -> cs.Function:
        """Centre of mass (3) of all the tree's links, ``c(q)``."""


class AdamBackend:
    """:class:`SymbolicBackend` on ``adam.casadi.KinDynComputations``.

    Parameters
    ----------
    urdf
        URDF text of a fixed-base tree whose root link is the ground. Every joint must carry
        an explicit ``<origin>`` and be revolute or fixed (adam-robotics 0.5.0's CRBA fails
        with prismatic joints: its prismatic motion subspace has 12 rows, not 6).
    joint_names
        The moving joints, in the order of ``q``.
    """

    def __init__(self, urdf: str, joint_names: Sequence[str]) -> None:
        KinDynComputations = _adam_kindyn()
        self.joint_names = tuple(joint_names)
        self.nq = len(self.joint_names)
        self._kd = KinDynComputations(urdf, list(self.joint_names), gravity=GRAVITY)
        # adam derives the frame velocity convention from this setting; mixed is the one
        # that equals Pinocchio's LOCAL_WORLD_ALIGNED (see the module docstring).
        from adam.core.constants import Representations

        self._kd.set_frame_velocity_representation(Representations.MIXED_REPRESENTATION)
        self.total_mass = float(self._kd.get_total_mass())
        self._q = cs.SX.sym("q", self.nq)
        self._v = cs.SX.sym("v", self.nq)
        self._H = cs.SX.eye(4)
        self._twist = cs.SX.zeros(6)
        self._cache: dict[tuple[str, str], cs.Function] = {}

    def _cached(self, key: tuple[str, str], build) -> cs.Function:
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    def mass_matrix(self) -> cs.Function:
        """``M(q)``, (nq x nq), the joint block of adam's floating-base CRBA."""
        def build() -> cs.Function:
            M = self._kd.mass_matrix_fun()(self._H, self._q)
            return cs.Function("M", [self._q], [M[6:, 6:]], ["q"], ["M"])
        return self._cached(("M", ""), build)

    def bias(self) -> cs.Function:
        """``h(q, v)``: Coriolis, centrifugal and gravity terms (zero base twist)."""
        def build() -> cs.Function:
            h = self._kd.bias_force_fun()(self._H, self._q, self._twist, self._v)
            return cs.Function("h", [self._q, self._v], [h[6:]], ["q", "v"], ["h"])
        return self._cached(("h", ""), build)

    def _transform(self, frame: str) -> cs.SX:
        return self._kd.forward_kinematics_fun(frame)(self._H, self._q)

    def frame_position(self, frame: str) -> cs.Function:
        """World position of ``frame``'s origin."""
        def build() -> cs.Function:
            p = self._transform(frame)[:3, 3]
            return cs.Function(f"p_{frame}", [self._q], [p], ["q"], ["p"])
        return self._cached(("p", frame), build)

    def frame_rotation(self, frame: str) -> cs.Function:
        """World rotation matrix of ``frame``."""
        def build() -> cs.Function:
            R = self._transform(frame)[:3, :3]
            return cs.Function(f"R_{frame}", [self._q], [R], ["q"], ["R"])
        return self._cached(("R", frame), build)

    def frame_jacobian(self, frame: str) -> cs.Function:
        """(6 x nq) world-aligned Jacobian of ``frame`` (joint columns of adam's)."""
        def build() -> cs.Function:
            J = self._kd.jacobian_fun(frame)(self._H, self._q)
            return cs.Function(f"J_{frame}", [self._q], [J[:, 6:]], ["q"], ["J"])
        return self._cached(("J", frame), build)

    def frame_velocity(self, frame: str) -> cs.Function:
        """World linear velocity of ``frame``'s origin."""
        def build() -> cs.Function:
            J = self.frame_jacobian(frame)(self._q)
            return cs.Function(f"v_{frame}", [self._q, self._v], [J[:3, :] @ self._v],
                               ["q", "v"], ["v_frame"])
        return self._cached(("v", frame), build)

    def com_position(self) -> cs.Function:
        """Centre of mass of the tree's links (world)."""
        def build() -> cs.Function:
            c = self._kd.CoM_position_fun()(self._H, self._q)
            return cs.Function("com", [self._q], [c], ["q"], ["com"])
        return self._cached(("com", ""), build)


#: Builds a model's backend from its URDF text and moving joint names (:class:`AdamBackend`
#: by default).
BackendFactory = Callable[[str, tuple[str, ...]], SymbolicBackend]
