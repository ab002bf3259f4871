"""A saved walk's joint angles against the trial's, phase by phase.

    python tools/phase_angles.py RESULT.npz [--trial DIR] [--joints swing_ankle,stance_ankle]

For every phase the walk and the trial share (compared as ``pygait.analysis.compare`` does:
phase ``i`` against phase ``i``, on a phase-normalised time axis, the roles of the step), it
prints each joint's angle (deg) at the first sample, a quarter, half and three quarters of
the way through and the last recorded sample, beside the data's at the same fractions, and
its RMS error over the phase. docs/mpc.md ("The push-off's ankle") quotes it: the default
walk's push-off plantarflexes the trailing ankle to -33.7 deg against the data's -2.6, and
the next swing starts from that foot.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)


def phase_angles(path: Path, trial: Path, joints: tuple[str, ...]) -> list[dict]:
    """Per compared phase: ``kind``, ``stance`` (the step's stance side), ``duration`` and per
    joint ``sim`` and ``data`` (deg, at :data:`FRACTIONS` of its samples) and ``rms``."""
    from pygait.analysis.compare import ROLE_JOINTS, _column
    from pygait.core.coordinates import COORDINATES
    from pygait.data.trial import Trial
    from pygait.sim.result import WalkResult

    unknown = [j for j in joints if j not in ROLE_JOINTS]
    if unknown:
        raise SystemExit(f"unknown joint role(s) {unknown}; choose from {ROLE_JOINTS}")
    result, data = WalkResult.load(path), Trial.load(trial)
    measured = data.phases()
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
        times = np.clip(times, data.time[0], data.time[-1])
        q_data = np.array([data.state_at(t)[0] for t in times])
        picks = [int(round(f * (idx.size - 1))) for f in FRACTIONS]
        row = {"kind": phase["kind"], "stance": stance, "duration": span}
        for joint in joints:
            j = COORDINATES.index(_column(joint, stance))
            sim, ref = np.degrees(result.q[idx, j]), np.degrees(q_data[:, j])
            row[joint] = {"sim": sim[picks], "data": ref[picks],
                          "rms": float(np.sqrt(np.mean((sim - ref) ** 2)))}
        out.append(row)
    return out


def main() -> None:
    from _paths import default_trial

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("result", type=Path)
    parser.add_argument("--trial", type=Path, default=default_trial())
    parser.add_argument("--joints", default="swing_ankle,stance_ankle")
    args = parser.parse_args()
    joints = tuple(j.strip() for j in args.joints.split(",") if j.strip())
    for k, row in enumerate(phase_angles(args.result, args.trial, joints)):
        print(f"phase {k}: {row['kind']}, {row['stance']} stance, {row['duration']:.3f} s "
              f"(deg at {', '.join(f'{f:g}' for f in FRACTIONS)} of the phase)")
        for joint in joints:
            r = row[joint]
            print(f"  {joint:<13} walk {' '.join(f'{v:6.1f}' for v in r['sim'])}"
                  f" | data {' '.join(f'{v:6.1f}' for v in r['data'])} | RMS {r['rms']:5.2f}")


if __name__ == "__main__":
    main()
