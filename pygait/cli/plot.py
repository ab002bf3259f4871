"""``pygait plot``: figures of a walk result (angles, moments, GRF, stick figures)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pygait.core.errors import InputError

EXAMPLES = """examples:
  pygait plot walk.npz --out figs
  pygait plot walk.npz --trial ../shared/data/gait10dof18musc-subject01 --out figs
  pygait plot walk.npz --out figs --format png,pdf
  pygait plot slow.npz --compare normal.npz fast.npz --out figs   # + variants_*.png

Writes angles, moments (joint angles and moments by role: stance/swing leg x hip/knee/ankle,
as the dissertation's Figs. 6.1-6.12), grf (vertical and horizontal per foot) and stick (a
stick-figure strip of the first step), each in every --format. --trial adds the measured
curves, aligned at the first single support. --compare overlays further results' mean step.
"""


def register(sub) -> None:
    p = sub.add_parser("plot", help="figures of a walk result",
                       description="Plot a walk result (pygait walk --out): joint angles and "
                                   "moments by role, ground reactions and stick figures, "
                                   "optionally against a measured trial.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("result", type=Path, metavar="RESULT", help="walk result file (.npz)")
    p.add_argument("--trial", type=Path, help="trial folder: draw the measured curves too")
    p.add_argument("--out", type=Path, required=True, help="output folder (created if missing)")
    p.add_argument("--format", default="png",
                   help="comma-separated formats among png, svg, pdf (default png)")
    p.add_argument("--compare", type=Path, nargs="+", metavar="RESULT",
                   help="further results: also write variants_angles/variants_moments "
                        "overlaying every result's mean step")
    p.set_defaults(run=run)


def run(args) -> int:
    from pygait.cli.animate import load_result
    from pygait.viz.figures import FORMATS, plot_result, plot_variants

    formats = [f.strip().lower() for f in args.format.split(",") if f.strip()]
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise InputError(f"--format: unsupported {', '.join(bad) or '(empty)'}; "
                         f"choose from {', '.join(FORMATS)}")
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out is not a folder: {args.out}")
    result = load_result(args.result)
    others = [load_result(p) for p in (args.compare or [])]
    trial = None
    if args.trial is not None:
        from pygait.data import Trial

        trial = Trial.load(args.trial)
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create --out {args.out}: {exc.strerror or exc}") from None
    written = plot_result(result, args.out, trial=trial, formats=formats)
    if others:
        labels = [p.stem for p in (args.result, *args.compare)]
        try:
            written += plot_variants([result, *others], labels, args.out, trial=trial,
                                     formats=formats)
        except ValueError as exc:
            raise InputError(str(exc)) from None
    for path in written:
        print(f"wrote {path}")
    return 0
