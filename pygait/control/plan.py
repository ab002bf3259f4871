"""What the walker is asked to do: each step's references and planned phase durations
(:class:`StepReference`), and the posture references of the PD loops (:class:`GaitPlan`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from pygait.core.errors import InputError
from pygait.core.sides import check_side, other_side

__all__ = ["GaitPlan", "StepReference", "INITIATION_STEP_LENGTH", "INITIATION_COM_VELOCITY"]

#: A walk from standing reaches its references over its first steps: step ``k``'s step
#: length and COM velocity are these fractions of the references (steps beyond them: 1),
#: shorter and slower first steps instead of the walking speed at once. A walk that ends in
#: quiet standing slows down in the mirror image (:meth:`GaitPlan.ramped`).
INITIATION_STEP_LENGTH = (0.8, 0.9)
INITIATION_COM_VELOCITY = (0.7, 0.85)


def _per_step(values: tuple[float, ...], k: int) -> float:
    """Step ``k``'s value of a per-step plan entry (the last value repeats)."""
    return float(values[min(k, len(values) - 1)])


@dataclass(frozen=True)
class StepReference:
    """One step: a single support and the double support that follows it.

    Attributes
    ----------
    step : int
        The step's index (0-based).
    stance_side : str
        The stance leg of the single support, the trailing leg of the double support.
    step_length : float
        Reference step length at the single support's touch-down (m, heel to heel).
    com_velocity : float
        Reference horizontal COM velocity at the double support's end (m/s).
    ssp_duration, dsp_duration : float
        Planned phase durations (s).
    """

    step: int
    stance_side: str
    step_length: float
    com_velocity: float
    ssp_duration: float
    dsp_duration: float

    @property
    def swing_side(self) -> str:
        """The swing leg of the single support, the leading leg of the double support."""
        return other_side(self.stance_side)

    def to_dict(self) -> dict:
        """The plain form a result records."""
        return {"step_length": self.step_length, "com_velocity": self.com_velocity,
                "ssp_duration": self.ssp_duration, "dsp_duration": self.dsp_duration,
                "stance_side": self.stance_side}


def _values(name: str, value: float | Sequence[float]) -> tuple[float, ...]:
    values = (value,) if isinstance(value, (int, float)) else tuple(value)
    if not values or not all(math.isfinite(v) and v > 0 for v in values):
        raise InputError(f"{name} must be one or more finite values > 0, got {value!r}")
    return tuple(float(v) for v in values)


@dataclass(frozen=True)
class GaitPlan:
    """What the walker is asked to do, step by step.

    Attributes
    ----------
    step_length : tuple of float
        Reference step length of each step's single support (m); the last value repeats.
    com_velocity : tuple of float
        Reference horizontal COM velocity at the end of each step's double support (m/s);
        the last value repeats.
    ssp_duration, dsp_duration : tuple of float
        Planned phase durations per step (s); the last value repeats.
    first_stance : str
        Stance side of the first single support.
    hat_reference : float
        HAT pitch held by the PD loop (``pelvis_tilt``, rad).
    knee_reference : float
        The stance knee's mean angle over a single support (rad).
    knee_pattern : tuple of float
        The stance knee's angle over a single support (rad, evenly spaced from its start to
        its end), the stance-knee loop's target stretched to each step's planned duration;
        empty: :attr:`knee_reference` throughout.
    source : str
        Where the plan came from (``"trial NAME"``, ``"default"``).
    nominal : dict
        Active-moment patterns per phase kind, ``(samples, 4)`` arrays at the MPC rate from
        the phase start, in the controllers' joint order (SSP: stance ankle, swing hip,
        swing knee, swing ankle; DSP: trailing ankle, trailing knee, leading knee, leading
        ankle): the MPC regularisation's target and first guess. Empty: zero moments.
    """

    step_length: tuple[float, ...]
    com_velocity: tuple[float, ...]
    ssp_duration: tuple[float, ...]
    dsp_duration: tuple[float, ...]
    first_stance: str = "left"
    hat_reference: float = 0.0
    knee_reference: float = math.radians(5.0)
    knee_pattern: tuple[float, ...] = field(default=(), repr=False)
    source: str = ""
    nominal: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("step_length", "com_velocity", "ssp_duration", "dsp_duration"):
            object.__setattr__(self, name, _values(name, getattr(self, name)))
        check_side(self.first_stance)

    def step(self, k: int) -> StepReference:
        """References and durations of step ``k`` (0-based)."""
        stance = self.first_stance if k % 2 == 0 else other_side(self.first_stance)
        return StepReference(k, stance, _per_step(self.step_length, k),
                             _per_step(self.com_velocity, k), _per_step(self.ssp_duration, k),
                             _per_step(self.dsp_duration, k))

    def duration(self, steps: int) -> float:
        """The planned duration of the first ``steps`` steps (s)."""
        return sum(self.step(k).ssp_duration + self.step(k).dsp_duration
                   for k in range(steps))

    def prior(self, kind: str, start: int, samples: int) -> np.ndarray | None:
        """Nominal moments of phase ``kind`` for samples ``start .. start + samples``."""
        pattern = self.nominal.get(kind)
        if pattern is None or len(pattern) == 0:
            return None
        idx = np.clip(np.arange(start, start + samples), 0, len(pattern) - 1)
        return np.asarray(pattern)[idx]

    def knee_target(self, fraction: float | np.ndarray) -> float | np.ndarray:
        """Stance-knee reference (rad) at ``fraction`` (0-1, clamped) of a single support:
        the pattern, interpolated, or without one :attr:`knee_reference`."""
        if not self.knee_pattern:
            return self.knee_reference
        values = np.asarray(self.knee_pattern, dtype=float)
        grid = np.linspace(0.0, 1.0, len(values))
        return np.interp(np.clip(fraction, 0.0, 1.0), grid, values)

    def with_references(self, step_length: float | Sequence[float] | None = None,
                        com_velocity: float | Sequence[float] | None = None) -> GaitPlan:
        """The plan with its references replaced, by one value or one per step (the last
        repeats); ``None`` keeps them."""
        out = self
        if step_length is not None:
            out = replace(out, step_length=_values("step_length", step_length))
        if com_velocity is not None:
            out = replace(out, com_velocity=_values("com_velocity", com_velocity))
        return out

    def ramped(self, steps: int, start: bool = False, stop: bool = False) -> GaitPlan:
        """The plan for a walk of ``steps`` steps from quiet standing (``start``) and/or to
        quiet standing (``stop``): the references ramp up over the first steps and down
        before the stop, each step at the smaller of the two ramps' fractions.

        From standing, step ``k``'s step length and COM velocity are
        :data:`INITIATION_STEP_LENGTH` ``[k]`` and :data:`INITIATION_COM_VELOCITY` ``[k]``
        x the references. To standing the same ramp runs in reverse, so that the walker
        slows down before it brakes: the last step's single support at
        ``INITIATION_STEP_LENGTH[0]``, the one before at ``[1]``; the double support before
        the last step at ``INITIATION_COM_VELOCITY[0]``, the one before that at ``[1]`` (the
        last step's double support is the stop's, which brakes to rest).
        """
        def fraction(ramp: tuple[float, ...], k: int, last: int) -> float:
            f = 1.0
            if start and k < len(ramp):
                f = min(f, ramp[k])
            if stop and 0 <= last - k < len(ramp):
                f = min(f, ramp[last - k])
            return f

        def values(per_step: tuple[float, ...], ramp: tuple[float, ...], last: int
                   ) -> tuple[float, ...]:
            return tuple(_per_step(per_step, k) * fraction(ramp, k, last)
                         for k in range(steps)) + (_per_step(per_step, steps),)

        return replace(self,
                       step_length=values(self.step_length, INITIATION_STEP_LENGTH, steps - 1),
                       com_velocity=values(self.com_velocity, INITIATION_COM_VELOCITY,
                                           steps - 2))
