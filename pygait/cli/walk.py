"""``pygait walk``: closed-loop MPC walking of the plant (the project's main job)."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from pygait.cli import TaskFailed
from pygait.core.errors import InputError
from pygait.core.files import write_json
from pygait.plant.parameters import WALKING_DEFAULT
from pygait.studies.walk import STARTS

EXAMPLES = """examples:
  pygait walk --json walk.json                      # embedded default subject, no data needed
  pygait walk --trial ../shared/data/gait10dof18musc-subject01 --steps 2 --out s01.npz \\
      --json s01.json
  pygait walk --step-length 0.75 --com-velocity 1.4 --steps 2
  pygait walk --prosthesis spring:300:left --steps 2
  pygait walk --steps 4 --push 0.3:150 --push 1.6:-100:0:0.2
  pygait walk --config s01.json --steps 10          # s01.json's walk again, ten steps

Without --trial: the default subject (Winter's tables, 72.6 kg, 1.8034 m) from the embedded
gait. With --trial: subject, references, timing, posture references and initial state from
the trial, and the RMSE against it. --config: a settings TOML or a walk JSON to repeat.
Exit codes: 0 ok, 2 bad input, 3 fell or missed a reference (JSON and --out still written).
"""


def register(sub) -> None:
    p = sub.add_parser("walk", help="walk the plant under end-point MPC and PD loops",
                       description="Closed-loop walking: end-point MPC (single support: step "
                                   "length; double support: COM velocity) re-solved every "
                                   "1/120 s from the measured plant state, PD loops keeping "
                                   "the HAT upright and the stance knee at its reference.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    subject = p.add_mutually_exclusive_group()
    subject.add_argument("--trial", type=Path, help="trial folder or trial.toml")
    subject.add_argument("--osim", type=Path,
                         help="a scaled OpenSim model (walks the embedded gait)")
    p.add_argument("--mass", type=float, help="with --height: Winter's tables (kg)")
    p.add_argument("--height", type=float, help="body height (m)")
    p.add_argument("--step-length", type=_references, metavar="M[,M...]",
                   help="reference step length(s), m: one for all steps or one per step "
                        "(the last repeats)")
    p.add_argument("--com-velocity", type=_references, metavar="MPS[,MPS...]",
                   help="reference COM velocity(ies) at each double support's end, m/s")
    p.add_argument("--steps", type=int, help="number of steps (default 2, a stride)")
    p.add_argument("--prosthesis",
                   help="a transtibial prosthesis: none | passive[:SIDE] | "
                        "spring[:K_NM_PER_RAD[:SIDE]] (SIDE right|left, default right; K "
                        "default the subject's, docs/studies.md)")
    p.add_argument("--push", action="append", default=[], metavar="T:FX[:FZ[:DURATION]]",
                   help="push the pelvis (s from the start, N forward, N up: 0, s: 0.1); "
                        "repeatable")
    p.add_argument("--plant-mismatch", metavar="FRACTION[:SEED]",
                   help="plant segments and passive parameters x U(1-f, 1+f)")
    p.add_argument("--state-noise", metavar="DEG[:SEED]",
                   help="N(0, DEG) errors on the angles the controller measures")
    p.add_argument("--start", choices=STARTS, metavar="FROM",
                   help="mid-gait (default) or standing (quiet standing)")
    p.add_argument("--stop", action="store_true", default=None,
                   help="the last step ends in quiet standing")
    p.add_argument("--live", action="store_true",
                   help="show the walker in meshcat as it walks (<= real time)")
    walk_arguments(p, config_help="a settings TOML or a walk JSON to repeat")
    # unset flags take a repeated walk's values (--config walk.json), else WalkSpec's
    p.set_defaults(params=None, trunk=None, prior=None)
    p.add_argument("--out", type=Path, help="write the result (.npz) here")
    p.add_argument("--json", type=Path, help="write the summary JSON here")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(run=run)


def _references(text: str) -> tuple[float, ...]:
    """``A[,B,...]``: references > 0 (argparse reports a bad one on one line)."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if not values or not all(math.isfinite(v) and v > 0 for v in values):
        raise argparse.ArgumentTypeError(f"expected one or more numbers > 0, got {text!r}")
    return values


def walk_arguments(p: argparse.ArgumentParser,
                   config_help: str = "settings: a TOML file or a walk JSON (its settings)"
                   ) -> None:
    """What ``pygait walk``, ``pygait study`` and ``pygait sweep`` share: the passive
    parameters, the trunk's fold, the settings file and the solver's iterations
    (:func:`walk_settings_of`)."""
    from pygait.sim.plans import PRIORS
    from pygait.subject.from_trial import TRUNK_POSTURES

    p.add_argument("--params", default=WALKING_DEFAULT,
                   help="passive parameters: 'table2.3-ankle11' (default), 'table2.3', "
                        "'table2.3-phases', 'table2.3-load', 'subject01' or a JSON file "
                        "from 'pygait identify' (docs/cli.md)")
    p.add_argument("--trunk", default="model", choices=TRUNK_POSTURES,
                   help="with --trial: fold the HAT with the trunk joints at the model's "
                        "defaults (default) or their trial mean")
    p.add_argument("--config", type=Path, metavar="FILE",
                   help=config_help)
    p.add_argument("--prior", default="effort", choices=PRIORS,
                   help="the MPCs' regularisation's target: 'effort' (default, predictive: "
                        "no measured motion) or 'measured' (the trial's moments and knee)")
    p.add_argument("--max-iter", type=int, default=None,
                   help="SQP iterations per MPC solve (default 8)")


def walk_settings_of(args):
    """The settings ``args`` give: ``--config``'s (or the defaults), with ``--max-iter``
    over them."""
    from pygait.control.settings import WalkSettings, load_settings

    settings = load_settings(args.config) if args.config is not None else WalkSettings()
    if args.max_iter is not None:
        settings = WalkSettings.from_dict({"solver": {"max_iter": args.max_iter}}, settings)
    return settings


class Progress:
    """A one-line progress bar on stderr (silent when ``quiet``)."""

    def __init__(self, quiet: bool, label: str) -> None:
        self.quiet = quiet
        self.label = label
        self.last = -1.0
        self.start = time.perf_counter()

    def __call__(self, fraction: float, message: str) -> None:
        if self.quiet:
            return
        now = time.perf_counter()
        if fraction < 1.0 and now - self.last < 0.5:
            return
        self.last = now
        bar = "#" * int(30 * fraction)
        sys.stderr.write(f"\r{self.label} [{bar:<30}] {100 * fraction:5.1f}%  {message}  "
                         f"{now - self.start:6.1f} s")
        sys.stderr.flush()

    def done(self) -> None:
        if not self.quiet:
            sys.stderr.write("\n")


def _one_or_list(values: tuple[float, ...] | None):
    if values is None:
        return None
    return values[0] if len(values) == 1 else list(values)


def walk_spec_of(args):
    """The walk ``args`` ask for: a repeated walk's (``--config walk.json``,
    :func:`~pygait.studies.walk.recorded_walk`) or the defaults, with every flag given over
    it. The subject's flags (``--trial``, ``--osim``, ``--mass``, ``--height``) replace its
    subject together, and ``--push`` its pushes."""
    from dataclasses import replace

    from pygait.control.state_noise import parse_state_noise
    from pygait.plant.disturbances import parse_push
    from pygait.plant.mismatch import parse_mismatch
    from pygait.studies.walk import WalkSpec, recorded_walk

    spec = recorded_walk(args.config) if args.config is not None else None
    given = {}
    if any(v is not None for v in (args.trial, args.osim, args.mass, args.height)):
        given.update(trial=None if args.trial is None else str(args.trial),
                     osim=None if args.osim is None else str(args.osim),
                     mass=args.mass, height=args.height)
    for name in ("params", "steps", "prosthesis", "trunk", "prior", "start", "stop"):
        if getattr(args, name) is not None:
            given[name] = getattr(args, name)
    for name in ("step_length", "com_velocity"):
        if getattr(args, name) is not None:
            given[name] = _one_or_list(getattr(args, name))
    if args.push:
        given["pushes"] = [parse_push(text).to_dict() for text in args.push]
    if args.plant_mismatch is not None:
        given["plant_mismatch"] = parse_mismatch(args.plant_mismatch).to_dict()
    if args.state_noise is not None:
        given["state_noise"] = parse_state_noise(args.state_noise).to_dict()
    return replace(spec if spec is not None else WalkSpec(key="walk"), **given)


def run(args) -> int:
    from pygait.studies.walk import run_walk

    for path, flag in ((args.out, "--out"), (args.json, "--json")):
        if path is not None and not path.parent.exists():
            raise InputError(f"{flag}: output folder does not exist: {path.parent}")
    settings = walk_settings_of(args)
    spec = walk_spec_of(args)
    if spec.steps < 1:
        raise InputError(f"--steps must be >= 1, got {spec.steps}")
    progress = Progress(args.quiet, f"walk {spec.steps} step(s)")
    viewer = None
    if args.live:
        from pygait.viz.live import LiveView

        viewer = LiveView
    result = run_walk(spec, settings, progress=progress, viewer=viewer)
    progress.done()
    summary = result.summary
    if args.out is not None:
        result.save(args.out)
    if args.json is not None:
        write_json(args.json, summary)
    print(format_summary(summary))
    if result.status != "ok":
        raise TaskFailed(f"status {result.status}: {result.message}")
    return 0


def format_summary(summary: dict) -> str:
    """Table 6.2 layout per step, then the MPC statistics."""
    lines = [f"status: {summary['status']}" + (f" ({summary['message']})"
                                               if summary.get("message") else "")]
    lines.append(f"{'step':<6}{'side':<7}{'quantity':<16}{'reference':>11}{'achieved':>11}"
                 f"{'error %':>9}")
    for k, step in enumerate(summary["steps"], 1):
        for key, label in (("step_length", "step length m"), ("com_velocity", "COM vel. m/s")):
            if key in step:
                c = step[key]
                lines.append(f"{k:<6}{step['side']:<7}{label:<16}{c['reference']:11.4f}"
                             f"{c['achieved']:11.4f}{c['error_pct']:9.2f}")
    start = summary.get("start", {})
    if start.get("kind") == "standing" and "com_velocity" in start:
        lines.append(f"start: from standing to a COM velocity of {start['com_velocity']:.3f} "
                     f"m/s (target {start['com_velocity_target']:.3f}) in "
                     f"{start['duration_s']:.3f} s (planned {start['planned_s']:.3f})")
    stop = summary.get("stop")
    if stop:
        lines.append(f"stop: COM velocity {stop['com_velocity']:.4f} m/s after "
                     f"{stop['braking_s']:.3f} s of braking and {stop['standing_s']:.3f} s "
                     f"standing; " + ("at rest" if stop["at_rest"] else "not at rest")
                     + ("" if stop["both_feet_down"] else ", a foot off the ground"))
    mpc = summary["mpc"]
    nlp = mpc.get("nlp_solves")
    nlp = "" if nlp is None or nlp == mpc["solves"] else f" ({nlp} NLPs)"
    lines.append(f"MPC: {mpc['solves']} solves{nlp}, median {mpc['median_solve_ms']:.1f} ms, "
                 f"max {mpc['max_solve_ms']:.1f} ms, {mpc['failures']} failures; wall "
                 f"{summary['wall_time_s']:.1f} s for {summary['simulated_time_s']:.3f} s")
    split = summary.get("time_split_s")
    if split:
        lines.append("wall time s: " + ", ".join(f"{name.replace('_', ' ')} {value:.1f}"
                                                 for name, value in split.items())
                     + f"; {summary['real_time_factor']:.3f} x real time")
    durations = []
    for k, step in enumerate(summary["steps"], start=1):
        parts = [f"{name} {d['planned']:.3f} / {d['achieved']:.3f}"
                 for name, d in (("SSP", step.get("ssp_duration")),
                                 ("DSP", step.get("dsp_duration")))
                 if isinstance(d, dict)]
        if parts:
            durations.append(f"step {k} " + ", ".join(parts))
    if durations:
        lines.append("phase durations s (planned / achieved): " + "; ".join(durations))
    tracking = summary.get("pd_tracking") or []
    if tracking:
        def deg(x):
            return "-" if x is None else f"{x:.2f}"
        lines.append("PD loops, largest error deg (HAT / stance knee after 0.1 s, against "
                     "its target and its loop's reference): " + ", ".join(
                         f"step {t['step']} {deg(t.get('hat_max_error_deg'))} / "
                         f"{deg(t.get('stance_knee_max_error_deg'))}, "
                         f"{deg(t.get('stance_knee_loop_error_deg'))}" for t in tracking))
    if "rmse_deg" in summary:
        lines.append(f"{'joint':<14}{'full':>8}{'SSP':>8}{'DSP':>8}  RMSE deg | N m")
        for rj, row in summary["rmse_deg"].items():
            m = summary["moment_rmse_nm"].get(rj, {})
            cells = "".join(f"{row[p]:8.2f}" if p in row else f"{'-':>8}"
                            for p in ("full", "ssp", "dsp"))
            mcells = "".join(f"{m[p]:8.1f}" if p in m else f"{'-':>8}"
                             for p in ("full", "ssp", "dsp"))
            lines.append(f"{rj.replace('_', ' '):<14}{cells}  |{mcells}")
    return "\n".join(lines)
