"""Disturbances applied to the plant only: the controller is not told of them.

A :class:`Push` is a horizontal and vertical force held on one body for a while, as a
perturbation platform's or a pulling cable's; :meth:`Plant.set_external_forces
<pygait.plant.dynamics.Plant.set_external_forces>` applies it, and the walk integrates the
plant up to each push's start and end, so a push acts over exactly its interval.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pygait.core.errors import InputError

__all__ = ["PUSH_BODIES", "Push", "parse_push"]

#: The bodies a push may act on, and the plant frame at whose origin it acts: the pelvis at
#: the hip (the pelvis-tilt joint), the segments at their proximal joints.
PUSH_BODIES = {"pelvis": "pelvis_tilt", "hat": "hat",
               "thigh_l": "thigh_l", "shank_l": "shank_l", "foot_l": "foot_l",
               "thigh_r": "thigh_r", "shank_r": "shank_r", "foot_r": "foot_r"}


@dataclass(frozen=True)
class Push:
    """A force held on a body of the plant, in the world frame, without a moment.

    Parameters
    ----------
    time : float
        Its start, s from the walk's start.
    force_x, force_z : float
        Horizontal (forward positive) and vertical (up positive) force, N.
    duration : float
        How long it is held, s.
    body : str
        One of :data:`PUSH_BODIES`.

    Raises
    ------
    InputError
        A negative or non-finite time, a non-finite force, a duration that is not positive,
        or an unknown body.
    """

    time: float
    force_x: float
    force_z: float = 0.0
    duration: float = 0.1
    body: str = "pelvis"

    def __post_init__(self) -> None:
        values = (self.time, self.force_x, self.force_z, self.duration)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise InputError(f"a push needs finite numbers, got time {self.time!r}, force "
                             f"{self.force_x!r}, {self.force_z!r}, duration "
                             f"{self.duration!r}")
        if self.time < 0.0:
            raise InputError(f"a push's time must be >= 0 s, got {self.time:g}")
        if self.duration <= 0.0:
            raise InputError(f"a push's duration must be > 0 s, got {self.duration:g}")
        if self.body not in PUSH_BODIES:
            raise InputError(f"a push's body must be one of {', '.join(PUSH_BODIES)}, "
                             f"got {self.body!r}")

    @property
    def end(self) -> float:
        """Its end, s from the walk's start."""
        return self.time + self.duration

    @property
    def frame(self) -> str:
        """The plant frame it acts at."""
        return PUSH_BODIES[self.body]

    def to_dict(self) -> dict:
        """The plain form a walk's JSON records (``time_s``, ``force_x_n``, ``force_z_n``,
        ``duration_s``, ``body``; :meth:`from_dict` reads it back)."""
        return {"time_s": self.time, "force_x_n": self.force_x, "force_z_n": self.force_z,
                "duration_s": self.duration, "body": self.body}

    @classmethod
    def from_dict(cls, data: dict) -> Push:
        """Inverse of :meth:`to_dict` (``force_z_n``, ``duration_s`` and ``body`` may be
        left out)."""
        try:
            return cls(data["time_s"], data["force_x_n"], data.get("force_z_n", 0.0),
                       data.get("duration_s", 0.1), data.get("body", "pelvis"))
        except KeyError as exc:
            raise InputError(f"a push needs {exc.args[0]!r}, got {data!r}") from None


def parse_push(text: str) -> Push:
    """A :class:`Push` of ``pygait walk --push T:FX[:FZ[:DURATION]]`` (s, N, N, s).

    Raises
    ------
    InputError
        Not two to four numbers separated by colons, or values :class:`Push` rejects.
    """
    parts = text.split(":")
    if not 2 <= len(parts) <= 4:
        raise InputError(f"--push takes T:FX[:FZ[:DURATION]] (s, N, N, s), got {text!r}")
    try:
        values = [float(part) for part in parts]
    except ValueError:
        raise InputError(f"--push takes T:FX[:FZ[:DURATION]] as numbers (s, N, N, s), "
                         f"got {text!r}") from None
    return Push(*values)
