"""The subject of a trial: its scaled OpenSim model, or Winter's tables at its mass and
height."""

from __future__ import annotations

from pygait.data.trial import Trial
from pygait.subject.anthropometry import Subject
from pygait.subject.osim_model import subject_from_osim, trunk_pose

__all__ = ["subject_from_trial", "TRUNK_POSTURES"]

#: ``trunk`` choices of :func:`subject_from_trial`
TRUNK_POSTURES = ("model", "trial")


def subject_from_trial(trial: Trial, trunk: str = "model") -> Subject:
    """The trial's scaled model if it has one, else Winter's tables at its mass and height.

    Parameters
    ----------
    trial : pygait.data.Trial
        The trial.
    trunk : str
        Where the scaled model's HAT is folded: ``"model"`` (the trunk joints at the
        model's default angles, 0) or ``"trial"`` (at their mean over the trial's
        kinematics, :func:`~pygait.subject.osim_model.trunk_pose`: subject01's lumbar spine at
        -20.8 deg). Winter's HAT has no trunk joint: ignored without a model.
    """
    if trunk not in TRUNK_POSTURES:
        raise ValueError(f"trunk must be one of {TRUNK_POSTURES}, got {trunk!r}")
    if trial.model is not None:
        pose = trunk_pose(trial.model, trial.kinematics_table) if trunk == "trial" else None
        return subject_from_osim(trial.model, name=trial.name, height=trial.height, pose=pose)
    return Subject.winter(trial.mass, trial.height, name=trial.name)
