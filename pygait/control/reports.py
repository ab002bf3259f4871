"""What a walk achieved, step by step (:class:`StepReport`): each reference against what the
plant did, and how long each phase lasted."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ReferenceCheck", "PhaseDuration", "StepReport"]


@dataclass(frozen=True)
class ReferenceCheck:
    """A reference and what the plant achieved.

    Attributes
    ----------
    reference, achieved : float
        The reference and the plant's value (m or m/s).
    at : str
        Where the value was taken, when that is not where the reference applies
        (``"double_support_end"``, ``"single_support_end"``: the walk stopped before its
        double support, ``"fall"``, ``"stop"``: a stop's quiet standing); empty for a step
        length.
    scale : float or None
        The error's denominator where the reference is zero (a stop's: the walking COM
        velocity it brings to rest); ``None``: the reference.
    """

    reference: float
    achieved: float
    at: str = ""
    scale: float | None = None

    @property
    def error_pct(self) -> float:
        """``100 (achieved - reference) / scale`` (``scale`` the reference unless given;
        NaN for a zero one)."""
        scale = self.reference if self.scale is None else self.scale
        if not scale:
            return math.nan
        return 100.0 * (self.achieved - self.reference) / scale

    def to_dict(self) -> dict:
        out = {"reference": float(self.reference), "achieved": float(self.achieved),
               "error_pct": float(self.error_pct)}
        if self.at:
            out["at"] = self.at
        if self.scale is not None:
            out["scale"] = float(self.scale)
        return out


@dataclass(frozen=True)
class PhaseDuration:
    """A phase's planned and achieved duration (s) and, for a double support, what ended it
    (``"planned"``: its planned or chosen end; ``"velocity"``: the COM velocity reached the
    reference)."""

    planned: float
    achieved: float
    ended_by: str = ""

    def to_dict(self) -> dict:
        out = {"planned": float(self.planned), "achieved": float(self.achieved)}
        if self.ended_by:
            out["ended_by"] = self.ended_by
        return out


@dataclass
class StepReport:
    """One step's outcome; a single support fills its part, the double support the rest.

    Attributes
    ----------
    side : str
        The step's stance side (the trailing leg of its double support).
    step_length : ReferenceCheck
        At the single support's touch-down.
    ssp_duration : PhaseDuration
    touched_down : bool
        Whether the single support ended with the swing foot's touch-down.
    com_velocity : ReferenceCheck or None
        At the double support's end (or where the walk stopped).
    dsp_duration : PhaseDuration or None
    """

    side: str
    step_length: ReferenceCheck
    ssp_duration: PhaseDuration
    touched_down: bool = False
    com_velocity: ReferenceCheck | None = None
    dsp_duration: PhaseDuration | None = None

    def errors_pct(self) -> list[float]:
        """The step's reference errors (%): step length, and COM velocity where it has one."""
        checks = [self.step_length] + ([self.com_velocity] if self.com_velocity else [])
        return [c.error_pct for c in checks]

    def to_dict(self) -> dict:
        """The walk JSON's step entry."""
        out = {"side": self.side, "step_length": self.step_length.to_dict(),
               "ssp_duration": self.ssp_duration.to_dict(),
               "touched_down": self.touched_down}
        if self.com_velocity is not None:
            out["com_velocity"] = self.com_velocity.to_dict()
        if self.dsp_duration is not None:
            out["dsp_duration"] = self.dsp_duration.to_dict()
        return out
