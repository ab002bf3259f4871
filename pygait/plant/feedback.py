"""Joint-space PD feedback usable as a plant torque input (its gains enter the implicit stage
of the integrator, see :meth:`pygait.plant.integrator.Simulator.advance`)."""

from __future__ import annotations

import numpy as np

__all__ = ["JointPD"]


class JointPD:
    """``tau = feedforward + kp (target - q) - kd dq`` on the six actuated joints.

    Parameters
    ----------
    actuated
        Indices in q/v of the actuated joints (``HumanModel.actuated``).
    kp, kd
        Gains per joint (N m/rad, N m s/rad), scalars or six values.
    target
        Joint angles held (rad), six values; zero (standing) by default.
    feedforward
        Constant moments added (N m), six values.
    """

    def __init__(self, actuated: np.ndarray, kp, kd, target=None, feedforward=None) -> None:
        self.actuated = np.asarray(actuated)
        self.kp = np.broadcast_to(np.asarray(kp, float), (6,)).copy()
        self.kd = np.broadcast_to(np.asarray(kd, float), (6,)).copy()
        self.target = np.zeros(6) if target is None else np.asarray(target, float)
        self.feedforward = np.zeros(6) if feedforward is None else np.asarray(feedforward, float)
        self.feedback_gains = (self.kp, self.kd)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        idx = self.actuated
        return self.feedforward + self.kp * (self.target - q[idx]) - self.kd * v[idx]
