"""Joint-space PD feedback usable as a plant torque input (its gains enter the implicit stage
of the integrator, see :meth:`pygait.plant.integrator.Simulator.advance`)."""

from __future__ import annotations

import numpy as np

__all__ = ["JointPD", "RecordedMoments"]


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


class RecordedMoments:
    """Joint moments played back from a recording (open-loop drive), linear in time.

    Called once per integrator stage, so it avoids per-call spline or ``np.interp`` overhead:
    samples must be uniformly spaced (as OpenSim's inverse dynamics output is); outside the
    recording the end values are held.

    Parameters
    ----------
    times
        Sample times, s, uniformly spaced.
    moments
        Moments (n x 6), ACTUATED_JOINTS order, N m.
    """

    def __init__(self, times: np.ndarray, moments: np.ndarray) -> None:
        times = np.asarray(times, float)
        moments = np.asarray(moments, float)
        if moments.shape != (len(times), 6) or len(times) < 2:
            raise ValueError("moments must be an (n, 6) array matching n >= 2 sample times")
        steps = np.diff(times)
        if np.ptp(steps) > 1e-6 * steps.mean():
            raise ValueError("recorded moments must be uniformly sampled")
        self.t0 = float(times[0])
        self.dt = float(steps.mean())
        self.moments = moments
        self._last = len(times) - 1

    def __call__(self, t: float, q: np.ndarray | None = None,
                 v: np.ndarray | None = None) -> np.ndarray:
        s = (t - self.t0) / self.dt
        if s <= 0.0:
            return self.moments[0]
        i = int(s)
        if i >= self._last:
            return self.moments[self._last]
        f = s - i
        return self.moments[i] * (1.0 - f) + self.moments[i + 1] * f
