"""The walker of a saved walk, rebuilt for diagnostics that re-run its internal models."""

from __future__ import annotations

import os

from pygait.control.settings import WalkSettings
from pygait.core.errors import InputError
from pygait.data.trial import Trial
from pygait.model import default_subject
from pygait.plant.parameters import PlantParameters
from pygait.sim.result import WalkResult
from pygait.sim.walker import Walker
from pygait.subject.anthropometry import Subject
from pygait.subject.from_trial import subject_from_trial

__all__ = ["subject_of_walk", "walker_of_walk"]


def subject_of_walk(result: WalkResult, trial: str | os.PathLike | None = None) -> Subject:
    """The subject ``result`` walked with: the trial's (its HAT folded as the walk's
    ``trunk`` says) or, without a trial, the embedded default subject."""
    if trial is None:
        return default_subject()
    trunk = result.summary.get("trunk") or "model"
    return subject_from_trial(Trial.load(trial), trunk=trunk)


def walker_of_walk(result: WalkResult, trial: str | os.PathLike | None = None) -> Walker:
    """A :class:`~pygait.sim.walker.Walker` with the subject, passive parameters and
    settings of ``result``; its phases' internal models are the walk's."""
    if "per_phase_role" in result.params:
        raise InputError("walks with per-phase parameter sets (table2.3-phases) are not "
                         "supported by the diagnostics")
    settings = WalkSettings.from_dict(result.settings)
    return Walker(subject_of_walk(result, trial), PlantParameters.from_dict(result.params),
                  settings)
