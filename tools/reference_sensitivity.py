"""How sensitive a walk is to its references: the same walk with every step's references
scaled, one at a time.

    python tools/reference_sensitivity.py [--trial DIR | --default] [--steps 2]
                                          [--scale 0.02] [--params P]
                                          [--prosthesis SPEC] [--trunk model|trial]
                                          [--dsp-end free|planned] [--workers 2]
                                          [--walks 5] [--set FIELD=VALUE ...]

Walks the plan as measured, then with every step's COM velocity reference and then every
step's step-length reference multiplied by ``1 - scale`` and ``1 + scale`` (five walks, run
in ``--workers`` processes; ``--walks N`` goes on with ``2 scale``, ``3 scale`` and so on,
as :func:`pygait.studies.spread.perturbations`). Prints one Markdown row per walk (step
length / COM velocity errors in % per step, and the status), then how many walks are "ok"
and the largest COM-velocity error per step, then each step's mean and standard deviation
of both errors over the walks, and of the PD loops' largest errors (HAT / stance knee,
deg); with a trial, also each joint role's full-step kinematic RMSE against it (deg).
``--set`` changes any other
:class:`~pygait.sim.walker.WalkSettings` field (e.g. ``--set ssp_end=free``);
``--prosthesis`` and ``--trunk`` are ``pygait walk``'s. One walk's errors are a single sample of a
spread of several points (docs/mpc.md, "How robust the first stride is to its references");
this measures the spread. With a tiny ``--scale`` (``0.0001``: references changed by
0.07 mm and 0.1 mm/s) it measures the noise floor of one walk (docs/mpc.md, "One walk is one
sample: the noise floor").
"""

from __future__ import annotations

import argparse
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from _paths import default_trial

from pygait.studies.spread import perturbations
from pygait.subject.from_trial import TRUNK_POSTURES


def walk(trial: str | None, params: str, steps: int, settings: dict,
         step_length: float, com_velocity: float, prosthesis: str = "none",
         trunk: str = "model") -> dict:
    """The summary of one walk with the plan's references scaled by these factors."""
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    from pygait.sim.walker import WalkSettings
    from pygait.studies.walk import WalkSpec, run_walk

    spec = WalkSpec("sensitivity", trial=trial, params=params, steps=steps,
                    prosthesis=prosthesis, trunk=trunk)
    return run_walk(spec, WalkSettings(**settings),
                    reference_scale=(step_length, com_velocity)).summary


def settings_from(pairs: list[str]) -> dict:
    """``FIELD=VALUE`` pairs as WalkSettings keyword arguments, each value converted to its
    field's default's type (a tuple field takes comma-separated values)."""
    from dataclasses import fields

    from pygait.sim.walker import WalkSettings

    defaults = WalkSettings()
    names = {f.name for f in fields(WalkSettings)}
    out = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        if not sep or name not in names:
            raise SystemExit(f"--set {pair!r}: expected FIELD=VALUE with a WalkSettings field")
        default = getattr(defaults, name)
        if isinstance(default, bool):  # bool("off") is True
            if value.lower() not in ("true", "false", "on", "off", "1", "0"):
                raise SystemExit(f"--set {pair!r}: expected a boolean (true/false)")
            out[name] = value.lower() in ("true", "on", "1")
            continue
        try:
            if default is None:  # an optional number (e.g. dsp_velocity_ceiling)
                out[name] = None if value.lower() == "none" else float(value)
            else:
                out[name] = (tuple(type(default[0])(v) for v in value.split(","))
                             if isinstance(default, tuple) else type(default)(value))
        except ValueError:
            kind = "a number or 'none'" if default is None else (
                f"comma-separated {type(default[0]).__name__} values"
                if isinstance(default, tuple) else f"a value of type {type(default).__name__}")
            raise SystemExit(f"--set {pair!r}: expected {kind}") from None
    return out


def label(step_length: float, com_velocity: float) -> str:
    """A walk's row label from its two reference factors."""
    if step_length == 1.0 and com_velocity == 1.0:
        return "as planned"
    if step_length == 1.0:
        return f"COM velocity x {com_velocity:.6g}"
    return f"step length x {step_length:.6g}"


def row(label: str, summary: dict, steps: int = 0) -> str:
    """A Markdown table row: per step ``step length / COM velocity`` errors (%), then the
    status; with ``steps``, a ``-`` cell for each step the walk did not reach."""
    cells = []
    for step in summary["steps"]:
        com = step.get("com_velocity", {}).get("error_pct")
        com = "-" if com is None else f"{com:+.2f}"
        cells.append(f"{step['step_length']['error_pct']:+.2f} / {com}")
    cells += ["-"] * (steps - len(cells))
    return f"| {label} | " + " | ".join(cells) + f" | {summary['status']} |"


def spread(summaries: list[dict], steps: int) -> list[str]:
    """Per step, ``mean +- SD`` (sample standard deviation, %) of the step-length and the
    COM-velocity errors over the walks that reached that step (``n`` of them), from
    :func:`pygait.studies.spread.spread`."""
    from pygait.studies.spread import spread as summarise

    per_step = summarise(summaries)["steps"]
    lines = []
    for k in range(steps):
        entry = per_step[k] if k < len(per_step) else {"n": 0}
        cells = []
        for name in ("step_length", "com_velocity"):
            st = entry.get(name)
            cells.append(f"{name} -" if st is None else
                         f"{name} {st['mean']:+.2f} +- {st['sd']:.2f}")
        lines.append(f"step {k + 1} (n = {entry['n']}): " + ", ".join(cells))
    return lines


def tracking_and_rmse(summaries: list[dict], steps: int) -> list[str]:
    """The PD loops' largest errors per step (HAT / stance knee, ``mean +- SD`` deg) and,
    for walks compared with a trial, each joint role's full-step RMSE (``mean +- SD`` deg)."""
    from pygait.studies.spread import spread as summarise

    out = summarise(summaries)
    lines = []
    for entry in out["steps"][:steps]:
        cells = [f"{label} {st['mean']:.2f} +- {st['sd']:.2f} (max {st['max']:.2f})"
                 for name, label in (("hat_max_error_deg", "hat"),
                                     ("stance_knee_max_error_deg", "stance_knee"),
                                     ("stance_knee_loop_error_deg", "its loop reference"))
                 if (st := entry.get(name))]
        if cells:
            lines.append(f"PD step {entry['step']}: " + ", ".join(cells))
    if "rmse_deg" in out:
        lines.append("full-step RMSE, deg: " + ", ".join(
            f"{joint} {st['mean']:.2f} +- {st['sd']:.2f}"
            for joint, st in out["rmse_deg"].items()))
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trial", type=Path, default=default_trial())
    parser.add_argument("--default", action="store_true", help="the embedded default walker")
    parser.add_argument("--steps", type=int, default=2)
    parser.add_argument("--scale", type=float, default=0.02)
    parser.add_argument("--params", default=None, help="as pygait walk (default: its default)")
    parser.add_argument("--prosthesis", default="none", help="as pygait walk --prosthesis")
    parser.add_argument("--trunk", choices=TRUNK_POSTURES, default="model",
                        help="as pygait walk --trunk")
    parser.add_argument("--dsp-end", choices=("free", "planned"), default="free")
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="another WalkSettings field (repeatable), e.g. ssp_ground=model")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--walks", type=int, default=5,
                        help="walks (default 5: as planned, then each reference down and up)")
    args = parser.parse_args()
    if args.params is None:
        from pygait.plant.parameters import WALKING_DEFAULT

        args.params = WALKING_DEFAULT
    settings = {"dsp_end": args.dsp_end, **settings_from(args.set)}
    trial = None if args.default else str(args.trial)
    s = args.scale
    if args.walks < 1:
        raise SystemExit(f"--walks {args.walks}: need at least one walk")
    cases = [(label(sl, v), sl, v) for sl, v in perturbations(args.walks, s)]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = [pool.submit(walk, trial, args.params, args.steps, settings, sl, v,
                               args.prosthesis, args.trunk) for _, sl, v in cases]
        summaries = [f.result() for f in futures]
    print(f"{'default walker' if trial is None else Path(trial).name}, {args.steps} steps, "
          f"--params {args.params}, --prosthesis {args.prosthesis}, --trunk {args.trunk}, "
          f"--scale {s:g}, "
          f"settings {settings}; step length / COM velocity "
          "errors in %")
    print("| references | " + " | ".join(f"step {k + 1}" for k in range(args.steps)) +
          " | status |")
    print("|---" * (args.steps + 2) + "|")
    for (name, _, _), summary in zip(cases, summaries, strict=True):
        print(row(name, summary))
    ok = sum(sm["status"] == "ok" for sm in summaries)
    worst = []
    for k in range(args.steps):
        errors = [abs(sm["steps"][k]["com_velocity"]["error_pct"]) for sm in summaries
                  if len(sm["steps"]) > k and "com_velocity" in sm["steps"][k]]
        worst.append(f"step {k + 1} {max(errors):.2f} %" if errors else f"step {k + 1} -")
    print(f"{ok} of {len(summaries)} walks ok; largest |COM velocity error|: "
          + ", ".join(worst))
    print("errors in %, mean +- SD over the walks:")
    for line in spread(summaries, args.steps):
        print("  " + line)
    for line in tracking_and_rmse(summaries, args.steps):
        print("  " + line)


if __name__ == "__main__":
    main()
