"""Pieces shared by the SSP and DSP internal models: the MPC sample, passive joints and the
linearly implicit step."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import casadi as cs
import numpy as np

from pygait.plant.parameters import PlantParameters
from pygait.subject.anthropometry import Subject

__all__ = ["MPC_SAMPLE", "PassiveJoints", "integrator_step", "linearly_implicit_velocity"]

#: The MPC sample time (s): the controller is re-solved at 120 Hz (Sec. 5.2, 8.3 ms).
MPC_SAMPLE = 1.0 / 120.0


@dataclass(frozen=True)
class PassiveJoints:
    """Spring-dampers of the internal model's joints: the plant's law (Fig. 2.2) in CasADi.

    One entry per modelled joint, each taken from the plant joint it stands for (so a
    prosthetic side override carries over). Arrays are in the order of ``names``.

    Attributes
    ----------
    names : tuple of str
        Plant joint names (e.g. ``ankle_angle_l``) in the internal model's order.
    stiffness, damping, equilibrium, lower, upper : numpy.ndarray
        N m/rad, N m s/rad, rad, rad, rad.
    limit_stiffness, limit_damping, limit_width : float
        The range-of-motion stiffening ``K_rom`` (N m), ``B_rom`` (N m s/rad), ``w`` (rad).
    limits : bool
        Whether the range-of-motion stiffening is on.
    """

    names: tuple[str, ...]
    stiffness: np.ndarray
    damping: np.ndarray
    equilibrium: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    limit_stiffness: float
    limit_damping: float
    limit_width: float
    limits: bool = True

    @classmethod
    def from_parameters(cls, params: PlantParameters, subject: Subject,
                        names: Sequence[str]) -> PassiveJoints:
        """The plant's passive law for the plant joints ``names`` (``hip_flexion_r``, ...)."""
        K, B, Q = params.joint_arrays(tuple(names))
        joints = [name.split("_")[0] for name in names]
        lower = np.array([math.radians(subject.rom_deg[j][0]) for j in joints])
        upper = np.array([math.radians(subject.rom_deg[j][1]) for j in joints])
        return cls(tuple(names), K, B, Q, lower, upper, params.limit_stiffness,
                   params.limit_damping, params.limit_width, params.joint_limits)

    def same_law(self, other: PassiveJoints) -> bool:
        """Whether ``other`` applies the same moments (joint names aside)."""
        arrays = ("stiffness", "damping", "equilibrium", "lower", "upper")
        scalars = ("limit_stiffness", "limit_damping", "limit_width", "limits")
        return (all(np.array_equal(getattr(self, a), getattr(other, a)) for a in arrays)
                and all(getattr(self, k) == getattr(other, k) for k in scalars))

    def without_damping(self) -> PassiveJoints:
        """Springs only: no linear damping and no range-of-motion stiffening (energy checks)."""
        zero = np.zeros_like(self.damping)
        return replace(self, damping=zero, limits=False)

    def torque(self, angle: cs.SX, rate: cs.SX, linear_damping: bool = True) -> cs.SX:
        """Passive moments (N m) at joint angles ``angle`` and rates ``rate``.

        Same law as :func:`pygait.plant.passive.passive_joint_torque`; ``fmax`` gives the
        excess beyond the range, so the moment is continuous and piecewise smooth.
        ``linear_damping=False`` leaves out ``-B rate`` (the predictors take it implicitly).
        """
        tau = -self.stiffness * (angle - self.equilibrium)
        if linear_damping:
            tau = tau - self.damping * rate
        if self.limits:
            grow_hi = cs.exp(cs.fmax(angle - self.upper, 0) / self.limit_width) - 1
            grow_lo = cs.exp(cs.fmax(self.lower - angle, 0) / self.limit_width) - 1
            tau = tau - self.limit_stiffness * (grow_hi - grow_lo) \
                - self.limit_damping * rate * (grow_hi + grow_lo)
        return tau

    def energy(self, angle: cs.SX) -> cs.SX:
        """Potential energy of the linear springs (J); valid when :attr:`limits` is off."""
        return 0.5 * cs.sum1(self.stiffness * (angle - self.equilibrium) ** 2)


def linearly_implicit_velocity(M: cs.SX, v: cs.SX, h: cs.SX, D: cs.SX, K: cs.SX,
                               force: cs.SX) -> cs.SX:
    """``v+`` of one linearly implicit Euler step, ``(M + h D + h^2 K) v+ = M v + h force``:
    the damping ``D`` acts at ``v+`` and the stiffness ``K`` at ``q + h v+`` (the force's
    Jacobians), ``force`` is the rest of the generalised force at the step's start. Stable
    at the MPC sample for stiff contacts and dampers (``q+ = q + h v+``)."""
    return cs.solve(M + h * D + h * h * K, M @ v + h * force)


def integrator_step(step: Callable[[cs.SX, cs.SX], cs.SX], x: cs.SX, dt: cs.SX,
                    substeps: int) -> cs.SX:
    """``substeps`` applications of a one-step map ``step(x, h)`` with ``h = dt/substeps``."""
    if substeps < 1:
        raise ValueError("substeps must be >= 1")
    h = dt / substeps
    for _ in range(substeps):
        x = step(x, h)
    return x
