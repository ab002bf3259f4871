"""How closely the PD loops held their references in a walk (per step, deg)."""

from __future__ import annotations

import numpy as np

from pygait.control.plan import GaitPlan
from pygait.core.coordinates import COORDINATES
from pygait.core.sides import LETTER
from pygait.internal.common import MPC_SAMPLE

__all__ = ["pd_tracking", "KNEE_SETTLE"]


#: The stance-knee loop is judged after this much of each single support (s): it starts
#: from the knee angle the double support left and ramps to its reference.
KNEE_SETTLE = 0.1


def pd_tracking(rec: dict, phases: list[dict], plan: GaitPlan,
                knee_ramp: float) -> list[dict]:
    """Per step, the largest PD-loop errors (deg): HAT pitch against its reference over the
    whole step, and the stance knee in the single support after its first
    :data:`KNEE_SETTLE` s (the targets are 3 deg each).

    The knee is judged twice: against its target, the plan's knee pattern over the planned
    duration (``stance_knee_max_error_deg``), and against the reference the loop was given
    in each sample (``stance_knee_loop_error_deg``: the pattern stretched to the planned
    samples plus what is left of the ramp from the knee the double support left, time
    constant ``knee_ramp``). The difference is the ramp's own remainder."""
    time = np.asarray(rec["time"])
    q = np.asarray(rec["q"])
    index = np.asarray(rec["phase_index"])
    tilt = q[:, COORDINATES.index("pelvis_tilt")] if len(q) else q
    out: dict[int, dict] = {}
    for n, phase in enumerate(phases):
        mask = index == n
        if not mask.any():
            continue
        row = out.setdefault(phase["step"], {"step": phase["step"] + 1})
        hat = float(np.degrees(np.abs(tilt[mask] - plan.hat_reference).max()))
        row["hat_max_error_deg"] = max(row.get("hat_max_error_deg", 0.0), hat)
        if phase["kind"] == "ssp":
            knee = q[:, COORDINATES.index(f"knee_angle_{LETTER[phase['stance_side']]}")]
            late = mask & (time >= phase["start"] + KNEE_SETTLE)
            planned = plan.step(phase["step"]).ssp_duration
            target = plan.knee_target((time[late] - phase["start"]) / planned)
            row["stance_knee_max_error_deg"] = (
                float(np.degrees(np.abs(knee[late] - target).max()))
                if late.any() else None)
            # the loop's own reference, sample by sample, as SingleSupport gives it
            samples = np.nonzero(mask)[0]
            elapsed = time[samples] - phase["start"]
            n_planned = max(1, int(round(planned / MPC_SAMPLE)))
            offset = knee[samples[0]] - plan.knee_target(0.0)
            given = plan.knee_target(np.arange(len(samples)) / n_planned) + \
                offset * np.exp(-elapsed / knee_ramp)
            settled = elapsed >= KNEE_SETTLE
            row["stance_knee_loop_error_deg"] = (
                float(np.degrees(np.abs(knee[samples] - given)[settled].max()))
                if settled.any() else None)
    return [out[k] for k in sorted(out)]
