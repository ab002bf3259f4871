"""Noise on what the controller measures: the plant's joint angles and their rates.

The plant itself is unchanged; only the controller's measurements are perturbed. Each
measurement draws, per rotational coordinate (the pelvis tilt and the six joints), an angle
error from N(0, sigma^2) and a rate error from N(0, (sigma omega)^2), with omega = 2 pi /
stride period of the walk's first step: a noise on the gait's own time scale has angle and
rate errors in the ratio of the gait's angles and rates. The controller works from its
estimate of the state from these measurements
(:class:`~pygait.control.state_estimate.StateEstimator`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pygait.core.coordinates import COORDINATES, TRANSLATIONS
from pygait.core.errors import InputError
from pygait.core.seeded import parse_seeded, seeded_fields

__all__ = ["StateNoise", "NoiseSampler", "parse_state_noise", "rotational_coordinates"]


@dataclass(frozen=True)
class StateNoise:
    """Gaussian measurement noise of ``deg`` degrees (standard deviation) with ``seed``.

    Raises
    ------
    InputError
        A negative or non-finite ``deg``, or a negative seed.
    """

    deg: float
    seed: int = 0

    def __post_init__(self) -> None:
        if not (isinstance(self.deg, (int, float)) and math.isfinite(self.deg)
                and self.deg >= 0.0):
            raise InputError(f"a state noise's standard deviation must be a number >= 0 "
                             f"deg, got {self.deg!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"a state noise's seed must be an integer >= 0, got "
                             f"{self.seed!r}")

    def sampler(self, angles: np.ndarray, stride_period: float) -> NoiseSampler:
        """The per-sample errors for a walk whose rotational coordinates sit at the
        positions ``angles`` of q and v and whose stride lasts ``stride_period`` s."""
        return NoiseSampler(self, angles, stride_period)

    def to_dict(self) -> dict:
        """The plain form a walk's JSON records (:meth:`from_dict` reads it back)."""
        return {"deg": self.deg, "seed": self.seed}

    @classmethod
    def from_dict(cls, data: dict) -> StateNoise:
        """Inverse of :meth:`to_dict` (``seed`` may be left out).

        Raises
        ------
        InputError
            No ``deg``, a key other than ``deg`` and ``seed``, or values :class:`StateNoise`
            rejects.
        """
        return cls(*seeded_fields(data, "deg", "state noise"))


class NoiseSampler:
    """The errors of one walk, drawn in measurement order from the noise's seed.

    Parameters
    ----------
    noise
        The noise.
    angles
        Positions in q (and v) of the rotational coordinates.
    stride_period
        The stride's duration (s): the rate errors' scale.
    """

    def __init__(self, noise: StateNoise, angles: np.ndarray, stride_period: float) -> None:
        if not (math.isfinite(stride_period) and stride_period > 0):
            raise ValueError(f"stride period must be > 0 s, got {stride_period!r}")
        self.angles = np.asarray(angles, dtype=int)
        self.sigma = math.radians(noise.deg)
        self.rate_sigma = self.sigma * 2.0 * math.pi / stride_period
        self._rng = np.random.default_rng([noise.seed, 2])

    def draw(self, nv: int) -> tuple[np.ndarray, np.ndarray]:
        """The next measurement's angle and rate errors as full q and v vectors (zero at the
        translations)."""
        dq, dv = np.zeros(nv), np.zeros(nv)
        n = len(self.angles)
        dq[self.angles] = self.sigma * self._rng.standard_normal(n)
        dv[self.angles] = self.rate_sigma * self._rng.standard_normal(n)
        return dq, dv


def rotational_coordinates() -> tuple[str, ...]:
    """The coordinates the noise perturbs: all but the pelvis translations."""
    return tuple(name for name in COORDINATES if name not in TRANSLATIONS)


def parse_state_noise(text: str) -> StateNoise:
    """A :class:`StateNoise` of ``pygait walk --state-noise DEG[:SEED]``.

    Raises
    ------
    InputError
        Not a number and an optional integer separated by a colon, or values
        :class:`StateNoise` rejects.
    """
    return StateNoise(*parse_seeded(text, "--state-noise",
                                    "DEG[:SEED] (a number >= 0, an integer)"))
