"""What the walker is asked to do: references, phase durations and posture references per
step (:class:`GaitPlan`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from pygait.core.sides import other_side

__all__ = ["GaitPlan"]


def _per_step(values: tuple[float, ...], k: int) -> float:
    """Step ``k``'s value of a per-step plan entry (the last value repeats)."""
    return float(values[min(k, len(values) - 1)])


@dataclass(frozen=True)
class GaitPlan:
    """What the walker is asked to do, step by step.

    Attributes
    ----------
    step_length : tuple of float
        Reference step length of each step's single support (m); the last value repeats.
    com_velocity : tuple of float
        Reference horizontal COM velocity at the end of each step's double support (m/s).
    ssp_duration, dsp_duration : tuple of float
        Planned phase durations per step (s); the last value repeats.
    first_stance : str
        Stance side of the first single support.
    hat_reference : float
        HAT pitch held by the PD loop (``pelvis_tilt``, rad).
    knee_reference : float
        Stance knee angle held in single support (rad), with
        ``WalkSettings.stance_knee="constant"``.
    knee_pattern : tuple of float
        The habitual stance-knee angle over a single support (rad, evenly spaced from its
        start to its end; the trial's first single support): the stance-knee reference with
        ``WalkSettings.stance_knee="pattern"``, stretched to each step's planned duration.
    ssp_end_velocity_ratio : tuple of float
        The habitual whole-body COM velocity at the end of a single support, forward and
        vertical, as fractions of the step's COM velocity reference (subject01: 0.866 and
        -0.094); the target of the SSP MPC's COM-velocity term
        (:attr:`WalkSettings.ssp_com_velocity_weight`). Empty: none.
    dsp_end_trailing_ankle : tuple of float
        The habitual trailing-ankle angle at the end of each step's double support (rad,
        clinical sign: dorsiflexion positive; the last value repeats; subject01: -2.8,
        -4.3 and -3.3 deg): the target of the DSP MPC's trailing-ankle term
        (:attr:`WalkSettings.dsp_trailing_ankle_weight`). Empty: none.
    source : str
        Where the plan came from (``"trial NAME"``, ``"default"``).
    nominal : dict
        Optional habitual active-moment patterns per phase kind, ``(samples, 4)`` arrays at
        the MPC rate from the phase start, in the controllers' joint order (SSP: stance
        ankle, swing hip, swing knee, swing ankle; DSP: trailing ankle, trailing knee,
        leading knee, leading ankle): the MPC regularisation's ``u0`` and first guess.
    """

    step_length: tuple[float, ...]
    com_velocity: tuple[float, ...]
    ssp_duration: tuple[float, ...]
    dsp_duration: tuple[float, ...]
    first_stance: str = "left"
    hat_reference: float = 0.0
    knee_reference: float = math.radians(5.0)
    knee_pattern: tuple[float, ...] = field(default=(), repr=False)
    ssp_end_velocity_ratio: tuple[float, ...] = ()
    dsp_end_trailing_ankle: tuple[float, ...] = ()
    source: str = ""
    nominal: dict = field(default_factory=dict, compare=False, repr=False)

    def prior(self, kind: str, start: int, samples: int) -> np.ndarray | None:
        """Nominal moments of phase ``kind`` for samples ``start .. start + samples``."""
        pattern = self.nominal.get(kind)
        if pattern is None or len(pattern) == 0:
            return None
        idx = np.clip(np.arange(start, start + samples), 0, len(pattern) - 1)
        return np.asarray(pattern)[idx]

    def knee_target(self, fraction: float | np.ndarray) -> float | np.ndarray:
        """Stance-knee reference (rad) at ``fraction`` (0-1, clamped) of a single support:
        the habitual pattern, interpolated, or without one the constant
        :attr:`knee_reference`."""
        if not self.knee_pattern:
            return self.knee_reference
        values = np.asarray(self.knee_pattern, dtype=float)
        grid = np.linspace(0.0, 1.0, len(values))
        return np.interp(np.clip(fraction, 0.0, 1.0), grid, values)

    def step(self, k: int) -> dict:
        """References and durations of step ``k`` (0-based)."""
        def pick(values):
            return _per_step(values, k)
        stance = self.first_stance if k % 2 == 0 else other_side(self.first_stance)
        return {"step_length": pick(self.step_length), "com_velocity": pick(self.com_velocity),
                "ssp_duration": pick(self.ssp_duration), "dsp_duration": pick(self.dsp_duration),
                "stance_side": stance}

    def trailing_ankle_target(self, k: int) -> float | None:
        """:attr:`dsp_end_trailing_ankle` of step ``k`` (0-based; rad), ``None`` without."""
        values = self.dsp_end_trailing_ankle
        return _per_step(values, k) if values else None

    def scaled(self, step_length: float = 1.0, com_velocity: float = 1.0) -> GaitPlan:
        """The plan with every step's references multiplied by these factors (how sensitive
        a walk is to its references: ``tools/reference_sensitivity.py``)."""
        return replace(self, step_length=tuple(step_length * v for v in self.step_length),
                       com_velocity=tuple(com_velocity * v for v in self.com_velocity))

    def with_references(self, step_length: float | None = None,
                        com_velocity: float | None = None) -> GaitPlan:
        """The plan with constant references replaced (``None`` keeps them)."""
        out = self
        if step_length is not None:
            out = replace(out, step_length=(float(step_length),))
        if com_velocity is not None:
            out = replace(out, com_velocity=(float(com_velocity),))
        return out
