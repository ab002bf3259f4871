"""``pygait sweep``: a grid of prosthesis stiffness x walking speed on Dask."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from pygait.cli import TaskFailed
from pygait.cli.walk import walk_arguments, walk_settings_of
from pygait.core.errors import InputError

EXAMPLES = """examples:
  pygait sweep --prosthesis-stiffness 0,270,540,810 --speed slow,ssws,fast --out sweep/
  pygait sweep --prosthesis-stiffness none,0,540 --speed ssws,1.5 \\
      --trial ../shared/data/gait10dof18musc-subject01 --workers 2 --out s01-sweep/
  pygait sweep --prosthesis-stiffness 0,540 --speed ssws --scheduler tcp://10.0.0.5:8786 \\
      --out sweep/

Stiffness in N m/rad on the prosthetic ankle (--side, default right): 0 or 'passive' is the
pure passive ankle, 'spring' the subject's default spring (540 N m/rad at 72.6 kg and
1.8034 m, scaled by mass x height: docs/studies.md), 'none' the intact walker (a baseline).
Speeds: slow | ssws | fast (relative to the subject's self-selected references: the trial's
or the default walker's), a COM velocity in m/s (the step length follows the linear step
length-speed relation) or VELOCITY:STEP_LENGTH.

Every walk runs in a Dask worker (a LocalCluster of --workers processes, one thread each,
default one per core; or the workers of an existing cluster with --scheduler, which need
pygait installed and the trial at the same path). Each finished run is written to
OUT/runs/<key>.json; running the same command again skips the runs already there (delete a
file to run it again). Results: OUT/sweep.json, OUT/sweep.csv, OUT/sweep_shortfall.png.
The settings (--config, --max-iter) are pygait walk's and apply to every run; they are
part of each run's fingerprint, so changed settings walk the runs again.
Exit codes: 0 every run ok, 2 bad input, 3 some run was not ok (its row says why).
"""


def register(sub) -> None:
    p = sub.add_parser("sweep", help="prosthesis stiffness x speed grid of walks on Dask",
                       description="A design sweep: one walk per (prosthetic ankle "
                                   "stiffness, walking speed), run on dask.distributed.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--prosthesis-stiffness", required=True,
                   help="comma-separated stiffnesses, N m/rad (0|passive, spring = the "
                        "subject's default, none = no prosthesis)")
    p.add_argument("--speed", default="slow,ssws,fast",
                   help="comma-separated speeds: slow|ssws|fast, m/s, or V:L (default "
                        "slow,ssws,fast)")
    p.add_argument("--trial", type=Path, help="trial folder or trial.toml (default: the "
                                              "embedded default walker)")
    p.add_argument("--side", default="right", choices=("right", "left"),
                   help="prosthetic side (default right)")
    p.add_argument("--steps", type=int, default=2, help="steps per walk (default 2, a stride)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler")
    p.add_argument("--workers", type=int, help="LocalCluster worker processes (default: "
                                               "one per core)")
    p.add_argument("--out", type=Path, required=True, help="output folder (created)")
    p.add_argument("--quiet", action="store_true", help="no per-run lines")
    walk_arguments(p)  # every run's, as pygait walk's
    p.set_defaults(run=run)


def parse_stiffnesses(text: str, default: float) -> list[float | None]:
    """Stiffness list of ``--prosthesis-stiffness`` (``None`` = no prosthesis), ``spring``
    meaning ``default`` (the subject's default spring)."""
    out: list[float | None] = []
    for token in (t.strip() for t in text.split(",")):
        if not token:
            continue
        if token == "none":
            out.append(None)
        elif token == "passive":
            out.append(0.0)
        elif token == "spring":
            out.append(default)
        else:
            try:
                k = float(token)
            except ValueError:
                raise InputError(f"--prosthesis-stiffness: {token!r} is not a number (or "
                                 "none, passive, spring)") from None
            if not (math.isfinite(k) and k >= 0):
                raise InputError(f"--prosthesis-stiffness must be >= 0, got {token}")
            out.append(k)
    if not out:
        raise InputError("--prosthesis-stiffness: no values given")
    if len(set(out)) != len(out):
        raise InputError(f"--prosthesis-stiffness has duplicate values: {text!r}")
    return out


def _out_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out: cannot create {path}: {exc.strerror or exc}") from None
    return path


def run(args) -> int:
    from pygait.plant.prosthesis import default_spring_stiffness
    from pygait.studies.speeds import parse_speeds, self_selected
    from pygait.studies.sweep import plot_shortfall, run_sweep, sweep_specs, write_sweep
    from pygait.studies.walk import prepare

    if args.steps < 1:
        raise InputError(f"--steps must be >= 1, got {args.steps}")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be >= 1, got {args.workers}")
    if args.scheduler and args.workers is not None:
        raise InputError("--workers sizes a LocalCluster; it cannot be combined with "
                         "--scheduler")
    settings = walk_settings_of(args).to_dict()
    setup = prepare(args.trial, trunk=args.trunk)
    stiffnesses = parse_stiffnesses(args.prosthesis_stiffness, default_spring_stiffness(
        setup.subject.mass, setup.subject.height))
    ssws = self_selected(setup.plan)
    try:
        speeds = parse_speeds(args.speed, ssws)
    except ValueError as exc:
        raise InputError(f"--speed: {exc}") from None
    trial = None if args.trial is None else str(Path(args.trial).resolve())
    specs = sweep_specs(stiffnesses, speeds, trial=trial, steps=args.steps, side=args.side,
                        params=args.params, settings=settings, trunk=args.trunk,
                        prior=args.prior)
    out = _out_dir(args.out)
    total = len(specs)
    done = [0]

    def on_row(row: dict, skipped: bool) -> None:
        done[0] += 1
        if not args.quiet:
            what = "skipped (done before)" if skipped else f"{row['wall_time_s']:.1f} s"
            print(f"[{done[0]}/{total}] {row['key']}: {row['status']}, {what}", flush=True)

    try:
        outcome = run_sweep(specs, out, scheduler=args.scheduler, workers=args.workers,
                            on_row=on_row)
    except (OSError, TimeoutError) as exc:
        where = args.scheduler or "a LocalCluster"
        raise InputError(f"cannot run on {where}: {exc}") from None
    grid = {"prosthesis_stiffness_nm_per_rad": stiffnesses,
            "speeds": [s.to_dict() for s in speeds], "self_selected": ssws.to_dict(),
            "side": args.side, "steps": args.steps, "trial": trial, "params": args.params,
            "settings": settings}
    write_sweep(outcome, out, grid)
    plot_shortfall(outcome["rows"], out / "sweep_shortfall.png")
    rows = outcome["rows"]
    print(format_sweep(rows))
    print(f"{len(outcome['ran'])} run, {len(outcome['skipped'])} skipped, on "
          f"{outcome['scheduler']} ({outcome['workers']} workers), wall "
          f"{outcome['wall_time_s']:.1f} s; tables in {out}")
    failed = [r["key"] for r in rows if r["status"] != "ok"]
    if failed:
        raise TaskFailed(f"{len(failed)} of {len(rows)} runs not ok: {', '.join(failed)}")
    return 0


def format_sweep(rows: list[dict]) -> str:
    """One line per run: stiffness, speed, references, COM velocity errors, status."""
    lines = [f"{'key':<18}{'K N m/rad':>10}{'speed':>8}{'L ref':>8}{'v ref':>8}"
             f"{'v err % P':>11}{'v err % I':>11}  status"]

    def cell(x):
        return f"{x:11.2f}" if x is not None else f"{'-':>11}"

    for r in rows:
        k = r.get("stiffness_nm_per_rad")
        e = r.get("com_velocity_error_pct", {})
        ref = r["references"]
        lines.append(f"{r['key']:<18}{('none' if k is None else f'{k:g}'):>10}"
                     f"{str(r.get('speed')):>8}{ref.get('step_length') or 0:8.3f}"
                     f"{ref.get('com_velocity') or 0:8.3f}{cell(e.get('prosthesis_stance'))}"
                     f"{cell(e.get('intact_stance'))}  {r['status']}")
    lines.append("v err % P / I: COM velocity error of the steps pushed off by the prosthetic "
                 "/ the intact limb")
    return "\n".join(lines)
