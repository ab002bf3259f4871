"""Gait references measured from a trial through the subject's model: step length at each
heel strike and whole-body COM velocity at each phase end (DESIGN.md, "Trial manifest").

Step length is the heel-to-heel horizontal distance at heel strike (the striking heel ahead
of the other); it does not depend on the treadmill frame. COM velocity is the horizontal
whole-body COM velocity, in the over-ground frame (the trial's coordinates already carry the
treadmill shift).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pygait.data.trial import Trial
from pygait.model import HumanModel

__all__ = ["StepMeasure", "step_lengths", "com_velocity_at", "com_trajectory"]

_HEEL = {"right": 0, "left": 2}  # rows of HumanModel.contact_positions (heel_r, toe_r, ...)


@dataclass(frozen=True)
class StepMeasure:
    """A measured step: heel strike time and side, step length (m)."""

    time: float
    side: str  # the striking (leading) foot
    step_length: float


def _pose(trial: Trial, human: HumanModel, t: float) -> tuple[np.ndarray, np.ndarray]:
    q, v = trial.state_at(t)
    return human.from_coordinates(q), human.from_coordinates(v)


def step_lengths(trial: Trial, human: HumanModel) -> list[StepMeasure]:
    """Step length at every heel strike of the trial."""
    out = []
    for event in trial.events:
        if event.kind != "on":
            continue
        q, _ = _pose(trial, human, event.time)
        points = human.contact_positions(q)
        other = "left" if event.side == "right" else "right"
        length = points[_HEEL[event.side], 0] - points[_HEEL[other], 0]
        out.append(StepMeasure(event.time, event.side, float(length)))
    return out


def com_velocity_at(trial: Trial, human: HumanModel, t: float) -> float:
    """Horizontal whole-body COM velocity (m/s) at time ``t``."""
    return com_velocity_xz_at(trial, human, t)[0]


def com_velocity_xz_at(trial: Trial, human: HumanModel, t: float) -> tuple[float, float]:
    """Whole-body COM velocity (m/s), forward and vertical, at time ``t``."""
    q, v = _pose(trial, human, t)
    velocity = human.com(q, v)[1]
    return float(velocity[0]), float(velocity[2])


def com_trajectory(trial: Trial, human: HumanModel, times: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """COM position, velocity and acceleration (n x 3 each) along the measured motion."""
    times = np.asarray(times, dtype=float)
    q_all, v_all = trial.state_at(times)
    a_all = trial.acceleration_at(times)
    pos, vel, acc = [], [], []
    for q, v, a in zip(q_all, v_all, a_all, strict=True):
        qp, vp, ap = (human.from_coordinates(x) for x in (q, v, a))
        c, dc = human.com(qp, vp)
        pos.append(c)
        vel.append(dc)
        acc.append(human.com_acceleration(qp, vp, ap))
    return np.array(pos), np.array(vel), np.array(acc)
