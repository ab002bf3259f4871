"""``pygait diagnose``: diagnostics of a saved walk (``pygait walk --out RESULT.npz``)."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from pygait.core.errors import InputError
from pygait.core.files import write_json

EXAMPLES = """examples:
  pygait diagnose energy walk.npz
  pygait diagnose mismatch s01.npz --trial ../shared/data/gait10dof18musc-subject01
  pygait diagnose angles s01.npz --trial ../shared/data/gait10dof18musc-subject01 \\
      --joints swing_ankle,stance_ankle
  pygait diagnose rollout walk.npz --phase 0 --start 20

energy: per phase, the change of the plant's mechanical energy and the work of the active
and passive joint moments (the rest is the ground's work and quadrature error).
mismatch: per phase, each internal model's one-sample COM-velocity prediction against the
plant (mean and RMS of predicted - plant, m/s).
angles: per phase, joint angles at 0, 1/4, 1/2, 3/4 and the end of the phase against the
trial's, and their RMS error (deg).
rollout: a single-support model stepped open loop from one sample to the phase's end beside
the plant (COM velocity, swing-heel height).
With --trial the walk's subject is the trial's (mismatch, rollout need it for a trial's
walk); without, the embedded default walker.
"""

DIAGNOSTICS = ("energy", "mismatch", "angles", "rollout")


def register(sub) -> None:
    p = sub.add_parser("diagnose", help="diagnostics of a saved walk",
                       description="Diagnostics of a saved walk: energy flow, internal-model "
                                   "mismatch, joint angles against a trial, open-loop rollout.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("diagnostic", choices=DIAGNOSTICS, help="which diagnostic")
    p.add_argument("result", type=Path, help="a walk result (.npz) from pygait walk --out")
    p.add_argument("--trial", type=Path, help="the trial the walk was made from")
    p.add_argument("--joints", default="swing_ankle,stance_ankle",
                   help="angles: <role>_<joint> keys (default swing_ankle,stance_ankle)")
    p.add_argument("--phase", type=int, default=0,
                   help="rollout: the single support, as a phase index (default 0)")
    p.add_argument("--start", type=int, default=20,
                   help="rollout: the first sample in the phase (default 20)")
    p.add_argument("--json", type=Path, help="write the rows as JSON here")
    p.set_defaults(run=run)


def run(args) -> int:
    from pygait.sim.result import WalkResult

    result = WalkResult.load(args.result)
    every = (result.settings or {}).get("simulation", {}).get("record_every", 1)
    if every != 1:
        raise InputError(f"{args.result}: recorded every {every} samples; the diagnostics "
                         f"need every sample (simulation.record_every = 1)")
    if args.trial is None and args.diagnostic == "angles":
        raise InputError("angles needs --trial (the data to compare with)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        rows, lines = _DIAGNOSTICS[args.diagnostic](result, args)
    if args.json is not None:
        write_json(args.json, {"diagnostic": args.diagnostic, "rows": rows})
    print("\n".join(lines))
    return 0


def _energy(result, args):
    from pygait.diagnostics.energy import energy_audit

    rows = energy_audit(result)
    lines = [f"{'phase':<10}{'dE J':>9}{'active':>9}{'passive':>9}{'rest':>9}"]
    lines += [f"{r['kind']} {r['step']:<6}{r['delta_energy']:9.1f}{r['active_work']:9.1f}"
              f"{r['passive_work']:9.1f}{r['contact_and_error']:9.1f}" for r in rows]
    return rows, lines


def _mismatch(result, args):
    from pygait.diagnostics.mismatch import model_mismatch

    rows = model_mismatch(result, args.trial)
    lines = [f"{'phase':<8}{'samples':>8}{'mean vx':>9}{'mean vz':>9}{'rms vx':>9}"
             f"{'rms vz':>9}   (predicted - plant, m/s per 1/120 s sample)"]
    lines += [f"{r['kind']} {r['step']:<4}{r['samples']:8d}"
              + "".join(f"{v:9.4f}" for v in (*r["mean"], *r["rms"])) for r in rows]
    return rows, lines


def _angles(result, args):
    from pygait.data.trial import Trial
    from pygait.diagnostics.angles import FRACTIONS, phase_angles

    joints = tuple(j.strip() for j in args.joints.split(",") if j.strip())
    try:
        rows = phase_angles(result, Trial.load(args.trial), joints)
    except ValueError as exc:
        raise InputError(f"--joints: {exc}") from None
    lines = []
    for k, row in enumerate(rows):
        lines.append(f"phase {k}: {row['kind']}, {row['stance']} stance, "
                     f"{row['duration']:.3f} s (deg at {', '.join(f'{f:g}' for f in FRACTIONS)}"
                     " of the phase)")
        for joint in joints:
            r = row[joint]
            lines.append(f"  {joint:<13} walk {' '.join(f'{v:6.1f}' for v in r['sim'])}"
                         f" | data {' '.join(f'{v:6.1f}' for v in r['data'])}"
                         f" | RMS {r['rms']:5.2f}")
    return rows, lines


def _rollout(result, args):
    from pygait.diagnostics.rollout import ssp_rollout

    rows = ssp_rollout(result, args.trial, start=args.start, phase=args.phase)
    lines = ["ahead  t s    COM velocity m/s model / plant   heel height mm model / plant"]
    for row in rows[::6]:
        (vm, hm), (vp, hp) = row["model"], row["plant"]
        lines.append(f"{row['ahead']:5d}  {row['time']:.3f}  {vm:8.3f} / {vp:.3f}"
                     f"              {1000 * hm:7.1f} / {1000 * hp:.1f}")
    return rows, lines


_DIAGNOSTICS = {"energy": _energy, "mismatch": _mismatch, "angles": _angles,
                "rollout": _rollout}
