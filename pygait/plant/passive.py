"""Passive joint moments: linear spring-damper inside the range of motion, exponential
stiffening beyond it (Fig. 2.2). The law and its parameters are documented in
:mod:`pygait.plant.parameters`."""

from __future__ import annotations

import numpy as np

__all__ = ["passive_joint_torque"]


def passive_joint_torque(q: np.ndarray, dq: np.ndarray, stiffness: np.ndarray,
                         damping: np.ndarray, equilibrium: np.ndarray, lower: np.ndarray,
                         upper: np.ndarray, limit_stiffness: float, limit_damping: float,
                         limit_width: float, limits: bool = True) -> np.ndarray:
    """Passive moment of each joint (N m), vectorised over joints.

    Parameters
    ----------
    q, dq
        Joint angles (rad) and rates (rad/s).
    stiffness, damping, equilibrium
        Linear spring (N m/rad), damper (N m s/rad) and spring rest angle (rad) per joint.
    lower, upper
        Range of motion per joint (rad).
    limit_stiffness, limit_damping, limit_width
        ``K_rom`` (N m), ``B_rom`` (N m s/rad) and ``w`` (rad) of the exponential stiffening.
    limits
        False disables the range-of-motion stiffening.
    """
    tau = -stiffness * (q - equilibrium) - damping * dq
    if limits:
        # signed excess beyond the range: positive above, negative below, zero inside
        excess = q - np.minimum(np.maximum(q, lower), upper)
        if excess.any():
            # expm1(|d|/w) is zero at the limit, so the moment is continuous across it
            grow = np.expm1(np.abs(excess) * (1.0 / limit_width))
            tau -= (limit_stiffness * np.sign(excess) + limit_damping * dq) * grow
    return tau
