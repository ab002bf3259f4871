"""A subject's units: the controller's moments, gains and rates are numbers in them, so that
they scale with the subject (body mass ``m`` and leg length ``L``, gravity ``g``).

A joint moment is a multiple of ``m g L`` (the moment of the body's weight about the foot at
a leg's length), a time a multiple of ``sqrt(L / g)`` (the leg's pendulum time). So a moment
bound ``s`` is ``s m g L`` newton metres, a moment rate ``r`` is ``r m g L / sqrt(L / g)``, a
stiffness ``k`` (per rad) is ``k m g L`` and a damping ``d`` (per rad/s) is ``d m g L
sqrt(L / g)`` (dynamic similarity, as the passive parameters carry over between subjects,
:meth:`~pygait.plant.parameters.PlantParameters.scaled`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pygait.core.gravity import GRAVITY
from pygait.subject.anthropometry import Subject

__all__ = ["BodyScale"]


@dataclass(frozen=True)
class BodyScale:
    """The unit moment (N m) and the unit time (s) of a subject.

    Attributes
    ----------
    moment : float
        ``m g L``.
    time : float
        ``sqrt(L / g)``.
    """

    moment: float
    time: float

    @classmethod
    def of(cls, subject: Subject) -> BodyScale:
        """The units of ``subject`` (its body mass and leg length)."""
        length = float(subject.leg_length)
        return cls(float(subject.mass) * GRAVITY * length, math.sqrt(length / GRAVITY))

    def torque(self, value: float) -> float:
        """A moment (N m) of ``value`` units."""
        return value * self.moment

    def torque_rate(self, value: float) -> float:
        """A moment rate (N m/s) of ``value`` units."""
        return value * self.moment / self.time

    def stiffness(self, value: float) -> float:
        """A rotational stiffness (N m/rad) of ``value`` units."""
        return value * self.moment

    def damping(self, value: float) -> float:
        """A rotational damping (N m s/rad) of ``value`` units."""
        return value * self.moment * self.time
