"""A saved walk's joint angles against a trial's, phase by phase.

Phase ``i`` of the walk is set against phase ``i`` of the trial on a phase-normalised time
axis, with the roles of the step, as the RMSE of :mod:`pygait.analysis.compare` is. Per
phase and joint: the angle at the first sample, a quarter, half and three quarters of the
way through and the last recorded sample, beside the data's at the same fractions, and the
RMS error over the phase.
"""

from __future__ import annotations

import numpy as np

from pygait.core.coordinates import COORDINATES
from pygait.core.sides import ROLE_JOINTS, role_coordinate
from pygait.data.trial import Trial
from pygait.sim.result import WalkResult

__all__ = ["phase_angles", "FRACTIONS"]

#: Where in each phase the angles are reported (fractions of its samples).
FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)


def phase_angles(result: WalkResult, trial: Trial, joints: tuple[str, ...] = ROLE_JOINTS
                 ) -> list[dict]:
    """Per compared phase: ``kind``, ``stance`` (the step's stance side), ``duration`` (s)
    and per ``<role>_<joint>`` key ``sim`` and ``data`` (deg, at :data:`FRACTIONS`) and
    ``rms`` (deg)."""
    for joint in joints:
        role_coordinate(joint, "right")  # refuses an unknown key
    measured = trial.phases()
    measured = measured[next(i for i, p in enumerate(measured) if p.kind == "ssp"):]
    out = []
    for i, phase in enumerate(result.phases):
        if i >= len(measured) or measured[i].kind != phase["kind"]:
            break
        idx = np.nonzero(result.phase_index[:-1] == i)[0]
        if idx.size == 0:
            continue
        stance = phase["stance_side"] if phase["kind"] == "ssp" else phase["trailing_side"]
        span = phase["end"] - phase["start"]
        times = measured[i].start + (result.time[idx] - phase["start"]) / span \
            * measured[i].duration
        times = np.clip(times, trial.time[0], trial.time[-1])
        q_data = np.array([trial.state_at(t)[0] for t in times])
        picks = [int(round(f * (idx.size - 1))) for f in FRACTIONS]
        row = {"kind": phase["kind"], "stance": stance, "duration": span}
        for joint in joints:
            j = COORDINATES.index(role_coordinate(joint, stance))
            sim, ref = np.degrees(result.q[idx, j]), np.degrees(q_data[:, j])
            row[joint] = {"sim": sim[picks], "data": ref[picks],
                          "rms": float(np.sqrt(np.mean((sim - ref) ** 2)))}
        out.append(row)
    return out
