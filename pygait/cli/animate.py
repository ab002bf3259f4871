"""``pygait animate``: play a walk result in meshcat, live or as a static HTML page."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from pygait.core.errors import InputError

EXAMPLES = """examples:
  pygait animate walk.npz --html walk.html
  pygait animate walk.npz --html walk.html --trial ../shared/data/gait10dof18musc-subject01
  pygait animate walk.npz            # live: starts a local meshcat server, prints its URL

The static page (--html) embeds the meshcat/three.js viewer and the whole animation: open it
in any browser, offline, no server. The walker is drawn with ground reaction forces at the
heels and toes (red, 1 m per 1000 N), the centre of mass (yellow) and the gait phase above
it; --trial adds the measured walk as a translucent grey ghost, aligned at the first single
support.
"""


def register(sub) -> None:
    p = sub.add_parser("animate", help="animate a walk result in the browser (meshcat)",
                       description="Play a walk result (pygait walk --out) in meshcat: write a "
                                   "self-contained HTML page, or serve it live.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("result", type=Path, metavar="RESULT", help="walk result file (.npz)")
    p.add_argument("--html", type=Path, help="write a static HTML page here instead of serving")
    p.add_argument("--trial", type=Path, help="trial folder: draw the measured walk as a ghost")
    p.add_argument("--fps", type=float, default=30.0, help="animation frame rate (default 30)")
    p.add_argument("--open", action="store_true", help="live mode: open the default browser")
    p.set_defaults(run=run)


def load_result(path: Path):
    """Read a walk result; a missing or bad file is an :class:`InputError`."""
    from pygait.core.errors import ResultError
    from pygait.sim.result import WalkResult

    try:
        return WalkResult.load(path)
    except ResultError as exc:
        raise InputError(str(exc)) from None


def run(args) -> int:
    from pygait.viz.animation import animate_result

    if not (args.fps > 0 and args.fps <= 240):
        raise InputError(f"--fps must be in (0, 240], got {args.fps:g}")
    if args.html is not None:
        if args.html.suffix.lower() not in (".html", ".htm"):
            raise InputError(f"--html must name a .html file, got {args.html}")
        if not args.html.parent.is_dir():
            raise InputError(f"output folder does not exist: {args.html.parent}")
    result = load_result(args.result)
    trial = None
    if args.trial is not None:
        from pygait.data import Trial

        trial = Trial.load(args.trial)
    if args.html is not None:
        path = animate_result(result, html=args.html, trial=trial, fps=args.fps)
        print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB, "
              f"{result.time[-1] - result.time[0]:.2f} s of walk)")
        return 0
    vis = animate_result(result, trial=trial, fps=args.fps, open_browser=args.open)
    print(f"pygait animate: serving {vis.url()} (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        return 0
