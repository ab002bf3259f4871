"""``pygait walk``: closed-loop MPC walking of the plant (the project's main job)."""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

from pygait.cli import TaskFailed
from pygait.core.errors import InputError
from pygait.core.files import write_json
from pygait.plant.parameters import WALKING_DEFAULT

EXAMPLES = """examples:
  pygait walk --json walk.json                      # embedded default subject, no data needed
  pygait walk --trial ../shared/data/gait10dof18musc-subject01 --steps 2 --out s01.npz \\
      --json s01.json
  pygait walk --step-length 0.75 --com-velocity 1.4 --steps 2
  pygait walk --prosthesis passive:right --steps 2
  pygait walk --prosthesis spring:300:left --steps 2

Without --trial the walker is the default subject (Winter's tables, 72.6 kg, 1.8034 m)
starting from the embedded gait state (pygait/resources/default_gait.json). With --trial
the subject, references, phase timing, PD references and initial state come from the trial
and the result is compared with its kinematics and moments (rmse_deg, moment_rmse_nm).
Exit codes: 0 ok, 2 bad input, 3 the walk fell or could not meet its references (the JSON
and --out result are still written).
"""


def register(sub) -> None:
    p = sub.add_parser("walk", help="walk the plant under end-point MPC and PD loops",
                       description="Closed-loop walking: end-point MPC (single support: step "
                                   "length; double support: COM velocity) re-solved every "
                                   "1/120 s from the measured plant state, PD loops keeping "
                                   "the HAT upright and the stance knee at its reference.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trial", type=Path, help="trial folder or trial.toml")
    p.add_argument("--params", default=WALKING_DEFAULT,
                   help="passive parameters: a JSON file from 'pygait identify', 'table2.3' "
                        "(Table 2.3 SSP column, stance/swing averaged, one set for "
                        "the cycle), 'table2.3-phases' (Table 2.3 as the dissertation used "
                        "it: per phase and leg role, switched at every phase change), "
                        "'table2.3-load' (Table 2.3 SSP column, joint values following the "
                        "foot load: stance values loaded, swing values unloaded), "
                        "'table2.3-light-ankle' (table2.3 with the DSP column's ankle "
                        "damping, 6.85 instead of 65 N m s/rad; docs/mpc.md), "
                        "'table2.3-ankle11' (default: table2.3 with the closed-loop scan's "
                        "ankle damping, 11 N m s/rad; docs/mpc.md) or "
                        "'subject01' (packaged identified set)")
    p.add_argument("--step-length", type=float, help="reference step length, m (all steps)")
    p.add_argument("--com-velocity", type=float,
                   help="reference COM velocity at double-support end, m/s (all steps)")
    p.add_argument("--steps", type=int, default=2, help="number of steps (default 2, a stride)")
    p.add_argument("--prosthesis", default="none",
                   help="none | passive[:SIDE] | spring[:K_NM_PER_RAD[:SIDE]] | spring::SIDE "
                        "(SIDE right|left, default right; K default 540 N m/rad, see "
                        "docs/studies.md): a transtibial prosthesis on that side's ankle")
    trunk_argument(p)
    controller_arguments(p)
    p.add_argument("--out", type=Path, help="write the result object (.npz) here")
    p.add_argument("--json", type=Path, help="write the summary JSON here")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(run=run)


def _positive(value: float | None, name: str) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a positive number, got {value}")


class Progress:
    """A one-line progress bar on stderr (silent when ``quiet`` or not a terminal log)."""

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


def run(args) -> int:
    from pygait.sim.walker import WalkSettings
    from pygait.studies.walk import WalkSpec, run_walk

    _positive(args.step_length, "--step-length")
    _positive(args.com_velocity, "--com-velocity")
    if args.steps < 1:
        raise InputError(f"--steps must be >= 1, got {args.steps}")
    for path, flag in ((args.out, "--out"), (args.json, "--json")):
        if path is not None and not path.parent.exists():
            raise InputError(f"{flag}: output folder does not exist: {path.parent}")
    # one assembly for the command line, the studies and the sweeps (analysis.walk)
    spec = WalkSpec(key="walk", trial=None if args.trial is None else str(args.trial),
                    params=args.params, steps=args.steps, step_length=args.step_length,
                    com_velocity=args.com_velocity, prosthesis=args.prosthesis,
                    trunk=args.trunk)
    # only what was given: the rest are WalkSettings' defaults
    settings = WalkSettings(**controller_options(args))
    progress = Progress(args.quiet, f"walk {args.steps} step(s)")
    result = run_walk(spec, settings, progress=progress)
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


def trunk_argument(p: argparse.ArgumentParser) -> None:
    """``--trunk``: where a trial's scaled model folds the HAT (``pygait walk``, ``study``,
    ``sweep``)."""
    from pygait.subject.from_trial import TRUNK_POSTURES

    p.add_argument("--trunk", default="model", choices=TRUNK_POSTURES,
                   help="with --trial: fold the scaled model's HAT with the trunk joints at "
                        "the model's defaults ('model', default: 0) or at their mean over "
                        "the trial ('trial': subject01's lumbar spine flexed 20.8 deg, the "
                        "HAT's centre of mass 9.3 cm further forward; docs/mpc.md, \"The "
                        "trunk's posture\")")


def controller_arguments(p: argparse.ArgumentParser) -> None:
    """The controller options that ``pygait walk``, ``pygait study`` and ``pygait sweep``
    share (:func:`controller_options` turns them into WalkSettings fields)."""
    p.add_argument("--max-iter", type=int, default=None,
                   help="SQP iterations per MPC solve (default 8)")
    p.add_argument("--dsp-end", choices=("free", "planned"), default=None,
                   help="double-support end: 'free' (default: the DSP MPC also chooses when "
                        "it ends, within 0.75-1.5 x the planned duration) or 'planned' (it "
                        "lasts its planned duration, as in the dissertation)")
    p.add_argument("--ssp-end", choices=("planned", "free"), default=None,
                   help="where the single-support MPC's plan ends: 'planned' (default: the "
                        "planned duration) or 'free' (it also chooses its end; closer step "
                        "lengths, further COM velocities, docs/mpc.md). The phase itself "
                        "ends at the plant's touch-down")
    p.add_argument("--dsp-lead-knee-max", default=None, metavar="DEG|none",
                   help="bound of the double support's leading knee flexion at every "
                        "predicted sample (deg; default 35; 'none': unbounded, the MPC then "
                        "folds the next stance knee; docs/mpc.md)")
    p.add_argument("--ssp-landing", choices=("ground", "end"), default=None,
                   help="the single support's predicted step length: 'ground' (default: "
                        "where the swing heel meets the ground) or 'end' (where it is at "
                        "the plan's end, the dissertation's; lands about 2 %% long)")
    p.add_argument("--ssp-touchdown-tolerance", type=float, default=None, metavar="MM",
                   help="the touch-down band: at the single support plan's end the swing heel "
                        "is at most this far above the ground (mm; default 10; 3 before the "
                        "tenth session)")
    p.add_argument("--ssp-max-moments", default=None, metavar="SA,HI,KN,AN",
                   help="the single support's moment bounds, N m: stance ankle, swing hip, "
                        "swing knee, swing ankle (default 200,150,150,80; 200,150,200,80 "
                        "admits subject01's own swing, docs/mpc.md)")
    p.add_argument("--dsp-max-moments", default=None, metavar="TA,TK,LK,LA",
                   help="the double support's moment bounds, N m: trailing ankle, trailing "
                        "knee, leading knee, leading ankle (default 250,200,120,120)")
    p.add_argument("--dsp-predictor", choices=("extrapolated", "euler"), default=None,
                   help="how the double support's model steps over a sample: "
                        "'extrapolated' (default: second order) or 'euler' (first order, "
                        "the default before the eleventh session)")
    p.add_argument("--moment-continuity", choices=("on", "off"), default=None,
                   help="'on': bound each phase's last moments by the next phase's bounds (plus "
                        "one sample of their rate bound), so the rate bound holds across the "
                        "phase switch; 'off' (default)")
    p.add_argument("--dsp-toe-off", choices=("on", "off"), default=None,
                   help="'on': the double support also ends at the first sample at which the "
                        "plant's trailing foot carries no load (its toe-off); 'off' (default)")
    p.add_argument("--stance-knee", choices=("constant", "pattern"), default=None,
                   help="the single support's stance-knee reference: 'pattern' (default: the "
                        "habitual stance-knee angle over the phase) or 'constant' (its mean, "
                        "the default before the twelfth session)")
    p.add_argument("--ssp-com-velocity-weight", type=float, default=None, metavar="W",
                   help="weight of a second single-support end-point term, the COM velocity "
                        "at the plan's end against the habit's (per cm/s against the step "
                        "length's per cm; default 0: none, the dissertation's; 0.3 with "
                        "--ssp-hat held ends subject01's single supports on the data's time "
                        "and speed, docs/mpc.md)")
    p.add_argument("--ssp-heel-cop", choices=("on", "off"), default=None,
                   help="'on': the pivoting single-support model's stance-ankle moment is also "
                        "bounded by its heel's centre-of-pressure limit (default 'off')")
    p.add_argument("--dsp-trailing-min-load", default=None, metavar="FRACTION|none",
                   help="the double support model's trailing toe pushes with at least this "
                        "fraction of the body weight at every predicted sample (default "
                        "'none': its pinned toe may pull)")
    p.add_argument("--dsp-lead-path-load", type=float, default=None, metavar="FRACTION",
                   help="weight acceptance along the double support: the model's leading "
                        "foot carries at least this fraction of the body weight at every "
                        "predicted sample (default 0: none; docs/mpc.md)")
    p.add_argument("--dsp-trailing-ankle-weight", type=float, default=None, metavar="W",
                   help="weight of a second double-support end-point term, the trailing "
                        "ankle's angle at the phase end against the habit's (per deg against "
                        "the COM velocity's per cm/s; default 0: none, the dissertation's; "
                        "docs/mpc.md)")
    p.add_argument("--dsp-velocity-ceiling", default=None, metavar="FRACTION|none",
                   help="the double support model's COM velocity at every predicted sample at "
                        "most 1 + FRACTION times the reference (or the current velocity where "
                        "higher): the plan approaches the speed from below (default 'none': "
                        "only the end-point, the dissertation's; docs/mpc.md)")
    p.add_argument("--dsp-trailing-foot", choices=("toe", "contact"), default=None,
                   help="the double support model's trailing foot: 'toe' (default: pivoting "
                        "about its toe, pinned to the ground) or 'contact' (its toe free, "
                        "heel and toe on the plant's penalty contact, so that the model sees "
                        "the foot unload and spin at push-off; docs/mpc.md)")
    p.add_argument("--stance-knee-rate", choices=("on", "off"), default=None,
                   help="'on': the stance-knee loop tracks its reference's rate as well as "
                        "its angle; 'off' (default; docs/mpc.md, PD loops)")
    p.add_argument("--ssp-hat", choices=("point", "held"), default=None,
                   help="the single support model's HAT: 'point' (default: a point mass at "
                        "the hip, the dissertation's) or 'held' (the plant's HAT body, held "
                        "at its reference pitch by the stance hip; docs/mpc.md)")
    p.add_argument("--dsp-end-trigger", choices=("sample", "velocity"), default=None,
                   help="the instant the double support ends: 'velocity' (default: at the "
                        "tenth of its planned last sample at which the measured COM velocity "
                        "reaches the reference; a short push-off still speeding up gets one "
                        "more sample) or 'sample' (at the end of the MPC sample the end falls "
                        "on, before the fifteenth session)")


def _number_or_none(text: str, option: str, expected: str, none_value: float | None,
                    valid: Callable[[float], bool]) -> float | None:
    """An option's number, or ``none_value`` for the word 'none'; :class:`InputError`
    ("OPTION: expected EXPECTED or 'none', got TEXT") where ``valid(number)`` is false or
    the text is not a number."""
    if text.strip().lower() == "none":
        return none_value
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not valid(value):
        raise InputError(f"{option}: expected {expected} or 'none', got {text!r}")
    return value


def controller_options(args) -> dict:
    """The given controller options as :class:`~pygait.sim.walker.WalkSettings`
    fields, checked (:class:`~pygait.cli.InputError` names a bad one)."""
    out = {}
    max_iter = getattr(args, "max_iter", None)
    if max_iter is not None:
        if max_iter < 1:
            raise InputError(f"--max-iter must be >= 1, got {max_iter}")
        out["max_iter"] = max_iter
    knee = getattr(args, "dsp_lead_knee_max", None)
    if knee is not None:
        if knee.strip().lower() == "none":
            out["dsp_lead_knee_max_deg"] = math.inf
        else:
            try:
                value = float(knee)
            except ValueError:
                raise InputError(f"--dsp-lead-knee-max: expected degrees or 'none', got "
                                 f"{knee!r}") from None
            if not 0.0 < value < 180.0:
                raise InputError(f"--dsp-lead-knee-max must be between 0 and 180 deg, got "
                                 f"{knee}")
            out["dsp_lead_knee_max_deg"] = value
    for name in _CHOSEN_AS_GIVEN:  # argparse checked the choice
        if getattr(args, name, None) is not None:
            out[name] = getattr(args, name)
    band = getattr(args, "ssp_touchdown_tolerance", None)
    if band is not None:
        if not (math.isfinite(band) and band > 0.0):
            raise InputError(f"--ssp-touchdown-tolerance must be > 0 mm, got {band:g}")
        out["ssp_touchdown_tolerance"] = band / 1000.0
    for name, labels in (("ssp_max_moments", "SA,HI,KN,AN"),
                         ("dsp_max_moments", "TA,TK,LK,LA")):
        moments = getattr(args, name, None)
        if moments is None:
            continue
        try:
            values = tuple(float(v) for v in moments.split(","))
        except ValueError:
            values = ()
        if len(values) != 4 or not all(math.isfinite(v) and v > 0 for v in values):
            option = "--" + name.replace("_", "-")
            raise InputError(f"{option}: expected four moments > 0 N m ({labels}), got "
                             f"{moments!r}")
        out[name] = values
    weight = getattr(args, "ssp_com_velocity_weight", None)
    if weight is not None:
        if not (math.isfinite(weight) and weight >= 0.0):
            raise InputError(f"--ssp-com-velocity-weight must be >= 0, got {weight:g}")
        out["ssp_com_velocity_weight"] = weight
    load = getattr(args, "dsp_trailing_min_load", None)
    if load is not None:
        out["dsp_trailing_min_load"] = _number_or_none(
            load, "--dsp-trailing-min-load", "a fraction 0-1 of the body weight", -math.inf,
            lambda value: 0.0 <= value < 1.0)  # also refuses NaN
    ankle_weight = getattr(args, "dsp_trailing_ankle_weight", None)
    if ankle_weight is not None:
        if not (math.isfinite(ankle_weight) and ankle_weight >= 0):
            raise InputError(f"--dsp-trailing-ankle-weight: expected a weight >= 0, got "
                             f"{ankle_weight:g}")
        out["dsp_trailing_ankle_weight"] = ankle_weight
    path_load = getattr(args, "dsp_lead_path_load", None)
    if path_load is not None:
        if not 0.0 <= path_load < 1.0:  # also refuses NaN
            raise InputError(f"--dsp-lead-path-load: expected a fraction 0-1 of the body "
                             f"weight, got {path_load:g}")
        out["dsp_lead_path_load"] = path_load
    ceiling = getattr(args, "dsp_velocity_ceiling", None)
    if ceiling is not None:
        out["dsp_velocity_ceiling"] = _number_or_none(
            ceiling, "--dsp-velocity-ceiling", "a fraction >= 0 of the reference", None,
            lambda value: math.isfinite(value) and value >= 0.0)
    for name in ("moment_continuity", "stance_knee_rate", "ssp_heel_cop",
                 "dsp_toe_off"):  # on/off
        if getattr(args, name, None) is not None:
            out[name] = getattr(args, name) == "on"
    return out


#: Controller options whose argparse choice is the WalkSettings field's value itself.
_CHOSEN_AS_GIVEN = ("dsp_end", "ssp_end", "ssp_landing", "dsp_predictor", "stance_knee",
                    "ssp_hat", "dsp_end_trigger", "dsp_trailing_foot")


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
    mpc = summary["mpc"]
    nlp = mpc.get("nlp_solves")
    nlp = "" if nlp is None or nlp == mpc["solves"] else f" ({nlp} NLPs)"
    lines.append(f"MPC: {mpc['solves']} solves{nlp}, median {mpc['median_solve_ms']:.1f} ms, "
                 f"max {mpc['max_solve_ms']:.1f} ms, {mpc['failures']} failures; wall "
                 f"{summary['wall_time_s']:.1f} s for {summary['simulated_time_s']:.3f} s")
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
