"""Control on flat feet by the centre of pressure, on a linear inverted pendulum: the start's
lean (:class:`LeanController`, :class:`~pygait.control.phases.Start`) and the stop's
standing balance (:class:`StandingBalance`, :class:`~pygait.control.phases.Stop`).

The internal model is the linear inverted pendulum of the whole-body COM over the centre of
pressure ``p`` (horizontal, m), at the COM's height ``h``: ``x'' = omega^2 (x - p)``,
``omega = sqrt(g / h)``. For a constant ``p`` over the time ``T`` left, the COM velocity at
the end is ``v(T) = (x - p) omega sinh(omega T) + v cosh(omega T)``; the lean solves this for
``p`` from the measured ``(x, v)`` every sample (the end-point MPC of this model, in closed
form). The balance places ``p`` at the capture point ``xi = x + v / omega`` (where the
pendulum comes to rest) plus its offset from the middle of the feet, so that the capture
point returns to the middle at the pendulum's own rate. Both bound ``p`` to the feet less a
margin at either end (:func:`cop_range`), so that heels and toes stay loaded. The ankles place
``p`` (:func:`ankle_moments`): with the feet's mass neglected, the ground's force on the feet
balances the ankle moments, ``sum tau_ankle = m g (x_ankle - p)`` (dorsiflexion positive,
``x_ankle`` the ankles' mean weighted by the feet's shares of the weight). The lean starts
from two feet side by side and takes the shares as equal. The standing after a stop weighs
the bounds and the moments by the feet's measured loads, because the braking can leave the
weight on one foot, and an equal split then puts them half a step away from where the
ground's force can be; it brings the COM to rest above the middle of the equal shares'
bounds, where both feet carry the body.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pygait.core.gravity import GRAVITY

__all__ = ["LeanController", "StandingBalance", "cop_range", "ankle_moments",
           "START_VELOCITY_FRACTION", "COP_MARGIN"]

#: The start ends when the COM moves forward at this fraction of the first step's COM
#: velocity: the first single support begins well below walking speed, its step and the
#: next speeding the walker up (docs/decisions.md has the fractions measured).
START_VELOCITY_FRACTION = 1.0 / 3.0
#: The centre of pressure stays this fraction of the foot's length (heel to toe point)
#: inside either end of the feet.
COP_MARGIN = 0.1


def _omega(com_height: float) -> float:
    return math.sqrt(GRAVITY / com_height)


def _shares(loads: np.ndarray | None) -> np.ndarray:
    """The two feet's shares of the weight: in proportion to ``loads`` (N), equal without
    them or when the feet carry nothing."""
    if loads is None:
        return np.full(2, 0.5)
    loads = np.maximum(np.asarray(loads, dtype=float), 0.0)
    total = float(loads.sum())
    return loads / total if total > 0.0 else np.full(2, 0.5)


def cop_range(heels: np.ndarray, toes: np.ndarray, loads: np.ndarray | None = None
              ) -> tuple[float, float]:
    """The centre of pressure's bounds (m, world x) on two feet: between the heel points'
    and the toe points' means weighted by the feet's ``loads`` (N; equal shares without
    them), each :data:`COP_MARGIN` of the shorter foot inside."""
    heels, toes = np.asarray(heels, dtype=float), np.asarray(toes, dtype=float)
    w = _shares(loads)
    margin = COP_MARGIN * float(np.min(toes - heels))
    return float(w @ heels) + margin, float(w @ toes) - margin


def ankle_moments(weight: float, ankles_x: np.ndarray, cop: float, limits: np.ndarray,
                  loads: np.ndarray | None = None) -> np.ndarray:
    """The two ankle moments (N m, dorsiflexion positive) that put the centre of pressure
    at ``cop`` under a body of ``weight`` (N) whose ankles are at ``ankles_x`` (m), the feet
    carrying ``loads`` (N; equal shares without them): ``weight (x_ankle - cop)``, with
    ``x_ankle`` the ankles' mean weighted by the shares, shared in proportion to the loads,
    each within its bound ``limits`` (what one cannot carry, a prosthetic ankle's share,
    the other takes up to its own)."""
    w = _shares(loads)
    total = weight * (float(w @ np.asarray(ankles_x, dtype=float)) - cop)
    limits = np.asarray(limits, dtype=float)
    share = np.clip(w * total, -limits, limits)
    for i in range(2):
        share[i] = np.clip(share[i] + total - share.sum(), -limits[i], limits[i])
    return share


@dataclass(frozen=True)
class StandingBalance:
    """The capture-point balance on two feet: the centre of pressure at
    ``xi + (xi - rest)``, ``xi = x + v / omega``, within ``cop_range``; the capture point
    then obeys ``xi' = -omega (xi - rest)``.

    Parameters
    ----------
    com_height
        The COM's height above the ground (m).
    cop_range
        The centre of pressure's bounds ``(back, front)`` (m, world x).
    rest
        Where the COM comes to rest (m, world x; default: the middle of ``cop_range``).
    """

    com_height: float
    cop_range: tuple[float, float]
    rest: float | None = None

    def centre_of_pressure(self, x: float, v: float) -> float:
        """The centre of pressure (m) for the COM at ``x`` moving at ``v``."""
        back, front = self.cop_range
        rest = 0.5 * (back + front) if self.rest is None else self.rest
        xi = x + v / _omega(self.com_height)
        return min(front, max(back, 2.0 * xi - rest))


@dataclass(frozen=True)
class LeanController:
    """Closed-form end-point control of a linear inverted pendulum by its centre of pressure:
    the start's lean to a forward COM velocity.

    Parameters
    ----------
    com_height
        The COM's height above the ground (m).
    target_velocity
        The COM velocity to reach (m/s, forward).
    cop_range
        The centre of pressure's bounds ``(back, front)`` (m, world x).
    """

    com_height: float
    target_velocity: float
    cop_range: tuple[float, float]

    @property
    def omega(self) -> float:
        """The pendulum's rate ``sqrt(g / h)`` (1/s)."""
        return _omega(self.com_height)

    def planned_cop(self, x: float) -> float:
        """The planned lean's centre of pressure for the COM at ``x``: half-way between
        ``x`` and the back bound, the other half the controller's room to correct."""
        return 0.5 * (x + self.cop_range[0])

    def front_velocity(self, x: float, v: float) -> float:
        """The COM velocity (m/s) at which the planned lean from ``(x, v)``
        (:meth:`planned_cop`) brings the COM above the front bound: a faster start would
        hand the first single support a body already falling over its toes."""
        p = self.planned_cop(x)
        return math.sqrt(v ** 2 + self.omega ** 2 * ((self.cop_range[1] - p) ** 2 - (x - p) ** 2))

    def planned_duration(self, x: float, v: float) -> float:
        """The time (s) the planned lean (:meth:`planned_cop`) takes from ``(x, v)`` to the
        target velocity."""
        p = self.planned_cop(x)
        d = x - p
        if d <= 0.0:
            raise ValueError("the COM is behind the centre of pressure's back bound")
        w = self.omega
        # (x - p) w sinh(wT) + v cosh(wT) = target: solve for e = exp(wT)
        a, b = d * w + v, v - d * w
        disc = self.target_velocity ** 2 - a * b
        e = (self.target_velocity + math.sqrt(disc)) / a
        return max(0.0, math.log(e) / w)

    def centre_of_pressure(self, x: float, v: float, time_left: float) -> float:
        """The constant centre of pressure (m) that brings ``(x, v)`` to the target velocity
        in ``time_left`` s, within the bounds (at the back bound once no time is left)."""
        back, front = self.cop_range
        if time_left <= 0.0:
            return back if v < self.target_velocity else front
        w = self.omega
        p = x - (self.target_velocity - v * math.cosh(w * time_left)) / \
            (w * math.sinh(w * time_left))
        return min(front, max(back, p))
