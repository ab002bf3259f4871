"""``pygait study speeds|prosthesis``: the dissertation's Ch. 7 studies on a subject."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from pygait.cli import TaskFailed
from pygait.cli.walk import Progress, walk_arguments, walk_settings_of
from pygait.core.errors import InputError
from pygait.core.files import write_json, write_text_atomic
from pygait.plant.prosthesis import (
    DEFAULT_SPRING_SOURCE,
    DEFAULT_SPRING_STIFFNESS,
    SPRING_REFERENCE_SUBJECT,
    default_spring_stiffness,
)
from pygait.studies.walk import STARTS

EXAMPLES = """examples:
  pygait study speeds --trial ../shared/data/gait10dof18musc-subject01 --out speeds/
  pygait study prosthesis --trial ../shared/data/gait10dof18musc-subject01 --out amputee/
  pygait study speeds --steps 1 --out quick/        # the embedded default walker
  pygait study prosthesis --side right --repeats 5 --out amputee5/   # with the spread
  pygait study robustness --state-noise 0.5 --seeds 20 --out noise/
  pygait study robustness --bisect --steps 4 --out pushes/

speeds: slow, self-selected (ssws) and fast walking (Sec. 7.1), only the references
changed: the self-selected ones from the trial (mean of its steps) or the default walker,
slow/fast at 0.866/1.155 x its COM velocity, the step length by the linear step length-speed
relation L/L_ss = 0.3068 + 0.6932 v/v_ss (Tanawongsuwan & Bobick 2004 as the dissertation's
Table 7.1 uses it). Writes Tables 7.2-7.3 (reference vs achieved) and the trend checks of
Sec. 7.1.2 as numbers.
prosthesis: a transtibial prosthesis (Sec. 7.2) on the right, the left (--side) or, by
default, each side in turn: a walk without a prosthesis, and per side a passive one (no ankle
moment) and one with the default torsional spring (540 N m/rad at 72.6 kg and 1.8034 m,
scaled by mass x height), at the self-selected references; Tables 7.4-7.7 (prosthesis in
stance / intact limb in stance). With both sides, each table has a first step (the trial's
first stance leg carries the prosthesis in one walk and swings it in the other).

--repeats N: one walk is one sample of a spread (references changed by 0.01 % move the
errors by up to a point in a stride, docs/mpc.md). Every variant is walked N times, the
first as above and the others with one reference at a time scaled by 1 -+ 0.0001 (then
0.0002, ...); the tables, checks and figures are the first walk's, and a spread table gives
each variant's per-step error mean, SD, min and max over its N walks. Compare variants
against it.

robustness: how many walks survive (take every step, whatever their reference errors)
with --plant-mismatch FRACTION and/or --state-noise DEG over seeds 1..--seeds, with 0.1 s
pelvis pushes of --push-fractions x body weight forward and backward at the planned middle
of step 2's single and double support, and with --bisect the largest push survived in
those four cases (bisection to 0.02 x body weight). Writes table.md/table.json (survival
rates, largest pushes) and runs/<key>.json; runs on Dask like population; exit code 0 when
it ran, 3 when a walk raised an error (listed in raised).

Outputs in --out: table.md, table.json, <study>_angles.png, <study>_moments.png (the
variants' mean step overlaid, Figs. 7.1-7.12) and runs/<variant>.npz + .json (each walk;
repeats runs/<variant>~K.json). Exit codes: 0 every run ok (repeats included), 2 bad input,
3 some run was not ok (the tables are written).
"""

STUDIES = ("speeds", "prosthesis", "population", "robustness")


def register(sub) -> None:
    p = sub.add_parser("study", help="Ch. 7 studies (speeds, prosthesis), population, robustness",
                       description="Run a predictive study (a set of walks), write its "
                                   "table (Markdown + JSON) and comparison figures.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("study", choices=STUDIES, help="which study")
    p.add_argument("--trial", type=Path, help="trial folder or trial.toml (default: the "
                                              "embedded default walker)")
    p.add_argument("--steps", type=int,
                   help="steps per walk (default 2, a stride; population, robustness: 10)")
    p.add_argument("--side", default="both", choices=("both", "right", "left"),
                   help="prosthesis study: the prosthetic side (default both, one after "
                        "the other)")
    walk_arguments(p)
    p.add_argument("--repeats", type=int, default=1,
                   help="walks per variant, the references nudged by 0.01 %% in the "
                        "repeats (default 1); the spread table summarises them")
    p.add_argument("--plant-mismatch", type=float, metavar="FRACTION",
                   help="robustness: a plant mismatch per seed")
    p.add_argument("--state-noise", type=float, metavar="DEG",
                   help="robustness: a state noise per seed")
    p.add_argument("--seeds", type=int, default=10,
                   help="robustness: seeds 1..N of the mismatch or noise (default 10)")
    p.add_argument("--start", choices=STARTS, default="mid-gait", metavar="FROM",
                   help="robustness seeds: the walks begin mid-gait (default) or from "
                        "standing")
    p.add_argument("--push-fractions", metavar="F[,F...]",
                   help="robustness: push magnitudes as fractions of the body weight")
    p.add_argument("--bisect", action="store_true",
                   help="robustness: find the largest survived push in each case")
    p.add_argument("--workers", type=int,
                   help="population, robustness: LocalCluster worker processes (default: "
                        "one per core)")
    p.add_argument("--scheduler",
                   help="population, robustness: address of an existing Dask scheduler")
    p.add_argument("--json", type=Path,
                   help="population, robustness: write the table JSON here too")
    p.add_argument("--out", type=Path, required=True, help="output folder (created)")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(run=run)


def _variants(study: str, trial: Path | None, params: str, steps: int,
              sides: tuple[str, ...] | None = None, trunk: str = "model",
              prior: str = "effort"):
    """``(specs, context)`` of a study."""
    from pygait.studies import prosthesis as pros
    from pygait.studies import speeds
    from pygait.studies.walk import WalkSpec, prepare

    setup = prepare(trial, params, trunk=trunk, prior=prior)
    ssws = speeds.self_selected(setup.plan)
    trial_s = None if trial is None else str(Path(trial).resolve())
    context: dict[str, Any] = {"self_selected": ssws.to_dict(),
                               "subject": setup.subject.name,
                               "trial": None if setup.trial is None else setup.trial.name,
                               # how the HAT was folded (with a trial; as each walk's JSON)
                               "trunk": None if setup.trial is None else trunk}
    specs = []
    if study == "speeds":
        for name in speeds.PRESETS:
            ref = speeds.preset(name, ssws)
            specs.append(WalkSpec(key=name, trial=trial_s, params=params, steps=steps,
                                  step_length=ref.step_length, com_velocity=ref.com_velocity,
                                  trunk=trunk, prior=prior, meta={"speed": name}))
        context["relation"] = {
            "citation": speeds.CITATION,
            "form": "L / L_ss = ALPHA + BETA * v / v_ss",
            "alpha": speeds.ALPHA, "beta": speeds.BETA,
            "absolute_form_dissertation_subject": {"intercept_m": speeds.INTERCEPT,
                                                   "slope_s": speeds.SLOPE},
            "preset_ratios": dict(speeds.PRESET_RATIOS),
            "dissertation_points": [list(p) for p in speeds.DISSERTATION_POINTS]}
    else:
        sides = pros.SIDES if sides is None else sides
        for label, (kind, spec, side) in pros.study_variants(sides).items():
            specs.append(WalkSpec(key=label, trial=trial_s, params=params, steps=steps,
                                  step_length=ssws.step_length,
                                  com_velocity=ssws.com_velocity, prosthesis=spec,
                                  trunk=trunk, prior=prior,
                                  meta={"variant": kind, "side": side}))
        context["prosthesis_sides"] = list(sides)
        context["default_spring"] = {
            "stiffness_nm_per_rad": default_spring_stiffness(setup.subject.mass,
                                                             setup.subject.height),
            "source": DEFAULT_SPRING_SOURCE,
            "scaled_from": {"stiffness_nm_per_rad": DEFAULT_SPRING_STIFFNESS,
                            "mass_kg": SPRING_REFERENCE_SUBJECT[0],
                            "height_m": SPRING_REFERENCE_SUBJECT[1]}}
    return specs, context, setup.trial


def _run_row(spec, result) -> dict[str, Any]:
    s = result.summary
    return {"label": spec.key, "prosthesis": spec.prosthesis,
            "references": {"step_length": spec.step_length,
                           "com_velocity": spec.com_velocity},
            "steps": [{k: step[k] for k in ("side", "step_length", "com_velocity")
                       if k in step} for step in s["steps"]],
            "status": s["status"], "message": s.get("message", ""),
            "wall_time_s": s["wall_time_s"], "simulated_time_s": s["simulated_time_s"],
            "mpc": {k: s["mpc"][k] for k in ("solves", "median_solve_ms", "max_solve_ms",
                                             "failures")},
            **({"rmse_deg": s["rmse_deg"]} if "rmse_deg" in s else {})}


def _error_row(spec, exc: BaseException, wall: float) -> dict[str, Any]:
    return {"label": spec.key, "prosthesis": spec.prosthesis,
            "references": {"step_length": spec.step_length,
                           "com_velocity": spec.com_velocity},
            "steps": [], "status": "error",
            "message": " ".join(f"{type(exc).__name__}: {exc}".split()),
            "wall_time_s": wall, "simulated_time_s": 0.0,
            "mpc": {"solves": 0, "median_solve_ms": 0.0, "max_solve_ms": 0.0, "failures": 0}}


def _run_population(args) -> int:
    """``pygait study population``: the grid of Winter-scaled subjects on Dask."""
    from pygait.studies.population import (
        format_population,
        population_rows,
        population_specs,
        population_summary,
    )
    from pygait.studies.sweep import run_sweep

    if args.trial is not None:
        raise InputError("the population study walks Winter-scaled subjects: no --trial")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be >= 1, got {args.workers}")
    settings = walk_settings_of(args).to_dict()
    specs = population_specs(steps=args.steps, params=args.params, settings=settings,
                             prior=args.prior)
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out: cannot create {args.out}: {exc.strerror or exc}") from None
    done = [0]

    def on_row(row: dict, skipped: bool) -> None:
        done[0] += 1
        if not args.quiet:
            what = "done before" if skipped else f"{row['wall_time_s']:.1f} s"
            print(f"[{done[0]}/{len(specs)}] {row['key']}: {row['status']}, {what}",
                  flush=True)

    outcome = run_sweep(specs, args.out, scheduler=args.scheduler, workers=args.workers,
                        on_row=on_row)
    rows = population_rows(outcome["rows"])
    summary = population_summary(rows)
    payload = {"study": "population", "steps": args.steps, "params": args.params,
               "prior": args.prior, "settings": settings, "summary": summary, "rows": rows,
               "wall_time_s": outcome["wall_time_s"], "workers": outcome["workers"]}
    write_json(args.out / "table.json", payload)
    text = format_population(rows, summary)
    write_text_atomic(args.out / "table.md", text)
    if args.json is not None:
        write_json(args.json, payload)
    print(text)
    failed = [r["subject"] for r in rows if r["status"] != "ok"]
    if failed:
        raise TaskFailed(f"{len(failed)} of {len(rows)} subjects not ok: {', '.join(failed)}")
    return 0


def _fractions(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if not values or not all(0.0 < v < 10.0 for v in values):
        raise InputError(f"--push-fractions takes fractions of the body weight in (0, 10), "
                         f"comma-separated, got {text!r}")
    return values


def _run_robustness(args) -> int:
    """``pygait study robustness``: survival over seeds and pushes, and the largest push
    survived, on Dask."""
    from pygait.control.state_noise import StateNoise
    from pygait.plant.mismatch import PlantMismatch
    from pygait.studies import robustness as rb
    from pygait.studies.sweep import dask_client, run_sweep
    from pygait.studies.walk import WalkSpec, prepare

    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be >= 1, got {args.workers}")
    if args.seeds < 1:
        raise InputError(f"--seeds must be >= 1, got {args.seeds}")
    fractions = None if args.push_fractions is None else _fractions(args.push_fractions)
    if args.plant_mismatch is not None:
        PlantMismatch(args.plant_mismatch)  # a bad fraction: one line, exit 2
    if args.state_noise is not None:
        StateNoise(args.state_noise)
    if args.start != "mid-gait" and (fractions is not None or args.bisect):
        raise InputError("--start standing: pushes are timed from a walk's mid-gait start; "
                         "use --plant-mismatch or --state-noise")
    if (args.plant_mismatch is None and args.state_noise is None and fractions is None
            and not args.bisect):
        raise InputError("the robustness study needs --plant-mismatch, --state-noise, "
                         "--push-fractions or --bisect")
    t0 = time.perf_counter()
    settings = walk_settings_of(args).to_dict()
    trial = None if args.trial is None else str(Path(args.trial).resolve())
    setup = prepare(trial, args.params, trunk=args.trunk, prior=args.prior)
    weight = rb.body_weight(setup.subject.mass)
    base = WalkSpec(key="base", trial=trial, params=args.params, steps=args.steps,
                    trunk=args.trunk, prior=args.prior, settings=settings, start=args.start)
    specs = []
    if args.plant_mismatch is not None or args.state_noise is not None:
        specs += rb.seed_specs(base, range(1, args.seeds + 1), args.plant_mismatch,
                               args.state_noise)
    if fractions is not None:
        specs += rb.push_specs(base, fractions, weight, setup.plan)
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out: cannot create {args.out}: {exc.strerror or exc}") from None

    raised: list[str] = []  # walks that raised instead of walking: a defect, not a fall

    def on_row(row: dict, skipped: bool) -> None:
        if row["status"] == "error":
            raised.append(row["key"])
        if not args.quiet:
            what = "done before" if skipped else f"{row['wall_time_s']:.1f} s"
            alive = "survived" if rb.survived(row) else "did not survive"
            print(f"{row['key']}: {row['status']}, {alive}, {what}", flush=True)

    client, cluster = dask_client(args.scheduler, args.workers)
    try:
        workers = len(client.scheduler_info().get("workers", {}))
        rows = []
        if specs:
            rows = run_sweep(specs, args.out, on_row=on_row, client=client)["rows"]
        largest = None
        if args.bisect:
            def walk(batch):
                return run_sweep(batch, args.out, on_row=on_row, client=client)["rows"]

            def on_round(k: int, last: dict) -> None:
                if not args.quiet:
                    print(f"bisection round {k}: " + ", ".join(
                        f"{name} {w['fraction_of_weight']:g} "
                        f"{'survived' if w['survived'] else 'not survived'}"
                        for name, w in last.items()), flush=True)

            largest = rb.bisect_pushes(base, weight, setup.plan, walk, on_round=on_round)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    payload = {"study": "robustness", "subject": setup.subject.name,
               "trial": None if setup.trial is None else setup.trial.name,
               "steps": args.steps, "params": args.params, "prior": args.prior,
               "start": args.start, "settings": settings, "body_weight_n": weight,
               "push": {"step": rb.PUSH_STEP, "duration_s": rb.PUSH_DURATION,
                        "times_s": {phase: rb.push_time(setup.plan, phase)
                                    for phase in ("ssp", "dsp")}},
               "survival": rb.survival_table(rows), "rows": rows,
               "largest_push": largest, "tolerance": rb.BISECT_TOLERANCE,
               "raised": raised, "wall_time_s": time.perf_counter() - t0, "workers": workers}
    write_json(args.out / "table.json", payload)
    text = rb.format_robustness(payload)
    write_text_atomic(args.out / "table.md", text)
    if args.json is not None:
        write_json(args.json, payload)
    print(text)
    if raised:
        raise TaskFailed(f"{len(raised)} walk(s) raised an error instead of walking (their "
                         f"rows in {args.out / 'runs'} name it): {', '.join(raised)}")
    return 0


def run(args) -> int:
    from pygait.studies.walk import run_walk

    if args.steps is None:
        args.steps = 10 if args.study in ("population", "robustness") else 2
    if args.study in ("population", "robustness"):
        if args.steps < 1:
            raise InputError(f"--steps must be >= 1, got {args.steps}")
        return _run_population(args) if args.study == "population" else \
            _run_robustness(args)

    t0 = time.perf_counter()
    if args.steps < 1:
        raise InputError(f"--steps must be >= 1, got {args.steps}")
    repeats = getattr(args, "repeats", 1)
    if repeats < 1:
        raise InputError(f"--repeats must be >= 1, got {repeats}")
    settings = walk_settings_of(args)
    out = args.out
    from pygait.studies.prosthesis import SIDES

    sides = SIDES if args.side == "both" else (args.side,)
    specs, context, trial = _variants(args.study, args.trial, args.params, args.steps, sides,
                                      args.trunk, args.prior)
    try:
        (out / "runs").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out: cannot create {out}: {exc.strerror or exc}") from None
    from pygait.studies.spread import REPEAT_SCALE, repeated, spread

    walks = [(spec, copy) for spec in specs for copy in repeated(spec, repeats)]
    results: dict[str, Any] = {}
    rows: list[dict[str, Any]] = []
    repeat_rows: dict[str, list[dict[str, Any]]] = {spec.key: [] for spec in specs}
    for i, (spec, copy) in enumerate(walks, 1):
        progress = None
        if not args.quiet:
            progress = Progress(False, f"[{i}/{len(walks)}] {copy.key}")
        w0 = time.perf_counter()
        try:
            result = run_walk(copy, settings, progress=progress)
        except Exception as exc:  # noqa: BLE001 - a crashed walk is a failed run, recorded
            if progress is not None:
                progress.done()
            row = _error_row(copy, exc, time.perf_counter() - w0)
        else:
            if progress is not None:
                progress.done()
            if copy is spec:  # the repeats keep their summaries only
                result.save(out / "runs" / f"{copy.key}.npz")
                results[spec.key] = result
            write_json(out / "runs" / f"{copy.key}.json", result.summary)
            row = _run_row(copy, result)
        if copy is spec:
            rows.append(row)
        repeat_rows[spec.key].append(row)
    payload: dict[str, Any] = {"study": args.study, **context, "steps": args.steps,
                               "params": args.params, "settings": settings.to_dict(),
                               "runs": rows}
    if repeats > 1:
        payload["repeats"] = {"walks": repeats, "scale": REPEAT_SCALE,
                              "runs": [r for rs in repeat_rows.values() for r in rs[1:]],
                              "spread": {key: spread(rs) for key, rs in repeat_rows.items()}}
    if args.study == "speeds":
        from pygait.studies.speeds import speed_trends

        payload["trends"] = speed_trends(results,
                                         order=[s.key for s in specs if s.key in results])
    else:
        from pygait.studies.prosthesis import prosthesis_checks, prosthesis_rows

        table = []
        for spec in specs:
            if spec.key not in results:
                continue
            # the walk without a prosthesis is the baseline of each side's roles
            for side in ([spec.meta["side"]] if spec.meta["side"] else sides):
                table += prosthesis_rows(spec.key, results[spec.key].summary, side,
                                         kind=spec.meta["variant"])
        payload["tables"] = table
        payload["checks"] = prosthesis_checks(table)
    payload["figures"], payload["figures_left_out"] = _figures(args.study, results, out,
                                                               trial)
    failed = [r["label"] for rs in repeat_rows.values() for r in rs if r["status"] != "ok"]
    payload["failed"] = failed
    payload["wall_time_s"] = time.perf_counter() - t0
    write_json(out / "table.json", payload)
    text = format_study(payload)
    write_text_atomic(out / "table.md", text)
    print(text)
    if failed:
        raise TaskFailed(f"{len(failed)} of {len(walks)} runs not ok: {', '.join(failed)} "
                         f"(tables in {out})")
    return 0


def _figures(study: str, results: dict, out: Path, trial) -> tuple[list[str], list[str]]:
    """Overlay figures of the walks that have a complete step; the others are named."""
    from pygait.sim.result import step_windows
    from pygait.viz.figures import plot_variants

    usable = {k: r for k, r in results.items() if step_windows(r)}
    left_out = [k for k in results if k not in usable]
    if not usable:
        return [], left_out
    files = plot_variants(list(usable.values()), list(usable), out, trial=trial,
                          prefix=study)
    return [p.name for p in files], left_out


# ---------------------------------------------------------------------- Markdown
def _fmt(x, spec: str = ".4f") -> str:
    return "-" if x is None else format(x, spec)


def _reference_table(steps: list[dict]) -> list[str]:
    lines = ["| step | stance leg | quantity | MPC control reference | actual model output "
             "| percentage error |", "| --- | --- | --- | ---: | ---: | ---: |"]
    for k, step in enumerate(steps, 1):
        k = step.get("step", k)
        for key, label in (("step_length", "step length (m)"),
                           ("com_velocity", "velocity of the COM (m/s)")):
            if key in step:
                c = step[key]
                lines.append(f"| {k} | {step.get('side', step.get('stance_side'))} | {label} "
                             f"| {c['reference']:.4f} | {c['achieved']:.4f} "
                             f"| {c['error_pct']:.2f} % |")
    return lines


def _holds(flag) -> str:
    return {True: "holds", False: "does not hold", None: "not checked"}[flag]


def format_study(payload: dict[str, Any]) -> str:
    """The Markdown page of a study (``table.md``)."""
    study = payload["study"]
    ss = payload["self_selected"]
    who = payload.get("trial") or f"default walker ({payload.get('subject')})"
    lines = [f"# pygait study {study}: {who}", "",
             f"Self-selected references (mean of the plan's steps): COM velocity "
             f"{ss['com_velocity']:.4f} m/s, step length {ss['step_length']:.4f} m. "
             f"{payload['steps']} step(s) per walk, parameters {payload['params']}"
             + (", the HAT folded at the trial's trunk posture (--trunk trial)"
                if payload.get("trunk") == "trial" else "") + ".", ""]
    if study == "speeds":
        rel = payload["relation"]
        lines += [f"Step length - speed relation: L / L_ss = {rel['alpha']:.4f} + "
                  f"{rel['beta']:.4f} v / v_ss (for the dissertation's subject L = "
                  f"{rel['absolute_form_dissertation_subject']['intercept_m']:.4f} m + "
                  f"{rel['absolute_form_dissertation_subject']['slope_s']:.4f} s x v); "
                  f"{rel['citation']}.", ""]
    else:
        d = payload["default_spring"]
        lines += [f"Prosthesis on the {' and then the '.join(payload['prosthesis_sides'])} "
                  f"ankle; spring "
                  f"{d['stiffness_nm_per_rad']:g} N m/rad ({d['source']}).", ""]
    lines += ["## Runs", "", "| run | reference step length m | reference COM velocity m/s "
              "| status | wall time s | MPC failures / solves |",
              "| --- | ---: | ---: | --- | ---: | ---: |"]
    for r in payload["runs"]:
        ref = r["references"]
        lines.append(f"| {r['label']} | {_fmt(ref['step_length'])} | "
                     f"{_fmt(ref['com_velocity'])} | {r['status']} | "
                     f"{r['wall_time_s']:.1f} | {r['mpc']['failures']} / {r['mpc']['solves']} |")
    lines.append("")
    if study == "speeds":
        for r in payload["runs"]:
            lines += [f"## {r['label']}: model output vs control reference (Tables 7.2-7.3)",
                      ""] + _reference_table(r["steps"])
            if r.get("message"):
                lines += ["", f"Status {r['status']}: {r['message']}"]
            lines.append("")
        lines += _trends_markdown(payload["trends"])
    else:
        titles = {("passive", "stance"): "Table 7.4: prosthetic limb in stance, pure passive",
                  ("passive", "swing"): "Table 7.5: intact limb in stance, pure passive",
                  ("spring", "stance"): "Table 7.6: prosthetic limb in stance, spring",
                  ("spring", "swing"): "Table 7.7: intact limb in stance, spring",
                  ("none", "stance"): "No prosthesis: the prosthetic side's step",
                  ("none", "swing"): "No prosthesis: the other side's step"}
        for (variant, role), title in titles.items():
            lines += [f"## {title}", ""]
            any_rows = False
            for side in payload["prosthesis_sides"]:
                rows = [r for r in payload["tables"] if r["variant"] == variant
                        and r["prosthesis_role"] == role and r["prosthesis_side"] == side]
                if rows:
                    any_rows = True
                    lines += [f"Prosthetic side {side}:", ""] + _reference_table(rows) + [""]
            if not any_rows:
                lines += ["(no such step in these walks: they ended earlier or have fewer "
                          "steps)", ""]
        lines += ["## Expectations of Sec. 7.2", ""]
        c = payload["checks"]
        ps = c["passive_stance_short"]
        lines.append(f"- passive prosthesis in stance: COM velocity error "
                     f"{_fmt(ps['error_pct'], '.2f')} % in step {_fmt(ps['step'], 'd')} "
                     f"(no prosthesis "
                     f"{_fmt(ps['without_prosthesis_pct'], '.2f')} %; "
                     f"dissertation -42.6 %): falls short, {_holds(ps['holds'])}")
        sp = c["spring_stance_short"]
        lines.append(f"- spring prosthesis in stance: "
                     f"{_fmt(sp['error_pct'], '.2f')} % in step {_fmt(sp['step'], 'd')} "
                     f"(no prosthesis {_fmt(sp['without_prosthesis_pct'], '.2f')} %; "
                     f"dissertation "
                     f"-23.4 %): falls short, {_holds(sp['holds'])}")
        lines.append(f"- the spring reduces the shortfall: "
                     f"{_holds(c['spring_reduces_shortfall']['holds'])}")
        ch = c["intact_barely_affected"]["change_pct_points"]
        lines.append(f"- the intact side is barely affected (COM velocity error change within "
                     f"{c['intact_barely_affected']['tolerance_pct_points']:g} points: passive "
                     f"{_fmt(ch.get('passive'), '+.2f')}, spring {_fmt(ch.get('spring'), '+.2f')}"
                     f"): {_holds(c['intact_barely_affected']['holds'])}")
        lines.append("")
    if payload.get("repeats"):
        lines += _spread_markdown(payload["repeats"])
    if payload.get("figures"):
        lines += ["## Figures", ""] + [f"- {f}" for f in payload["figures"]]
        if payload.get("figures_left_out"):
            lines.append(f"- left out (no complete step): "
                         f"{', '.join(payload['figures_left_out'])}")
        lines.append("")
    failed = payload.get("failed", [])
    lines.append(f"Runs not ok: {', '.join(failed) if failed else 'none'}. Study wall time "
                 f"{payload.get('wall_time_s', 0.0):.1f} s.")
    return "\n".join(lines) + "\n"


def _spread_markdown(rep: dict[str, Any]) -> list[str]:
    """The spread table of ``--repeats``: per variant and step, the errors' mean +- SD
    (min to max) over its walks."""
    lines = [f"## Spread over {rep['walks']} walks per variant", "",
             f"Every variant walked {rep['walks']} times, the repeats with one reference at "
             f"a time scaled by 1 -+ {rep['scale']:g} (then twice that, ...). Errors in %: "
             "mean +- SD (min to max). A difference between variants inside these spreads is "
             "one walk's noise.", "",
             "| run | walks ok | step | walks reaching it | step length error | COM velocity "
             "error |", "| --- | ---: | ---: | ---: | --- | --- |"]

    def cell(st) -> str:
        if st is None:
            return "-"
        return (f"{st['mean']:+.2f} +- {st['sd']:.2f} ({st['min']:+.2f} to "
                f"{st['max']:+.2f})")

    for label, sp in rep["spread"].items():
        if not sp["steps"]:
            lines.append(f"| {label} | {sp['ok']} / {sp['walks']} | - | 0 | - | - |")
        for st in sp["steps"]:
            lines.append(f"| {label} | {sp['ok']} / {sp['walks']} | {st['step']} | {st['n']} "
                         f"| {cell(st['step_length'])} | {cell(st['com_velocity'])} |")
    lines.append("")
    return lines


def _trends_markdown(tr: dict[str, Any]) -> list[str]:
    lines = ["## Literature trends of Sec. 7.1.2, as numbers", "",
             f"Computed on each walk's mean complete step (speeds used: "
             f"{', '.join(tr['speeds']) or 'none'}"
             + (f"; without a complete step: {', '.join(tr['skipped'])}" if tr["skipped"]
                else "") + ").", ""]
    a = tr["hip_ankle_angle_rms_deg"]
    lines += [f"1. Hip and ankle angle curves nearly speed-independent (RMS difference < "
              f"{a['tolerance_deg']:g} deg): **{_holds(a['holds'])}** "
              f"(largest {_fmt(a['max'], '.2f')} deg).", "",
              "   | speeds | stance hip | stance ankle | swing hip | swing ankle |",
              "   | --- | ---: | ---: | ---: | ---: |"]
    for pair, row in a["pairs"].items():
        lines.append(f"   | {pair} | {row['stance_hip']:.2f} | {row['stance_ankle']:.2f} | "
                     f"{row['swing_hip']:.2f} | {row['swing_ankle']:.2f} |")
    k = tr["swing_knee_peak_flexion_deg"]
    per = ", ".join(f"{s} {v:.1f}" for s, v in k["per_speed"].items())
    lines += ["", f"2. Swing knee peak flexion increases with speed: **{_holds(k['holds'])}** "
              f"(deg: {per}).", ""]
    m = tr["peak_moments_nm"]
    lines.append(f"3. Peak knee and hip moments increase with speed: **{_holds(m['holds'])}**")
    lines += ["", "   | joint | " + " | ".join(tr["speeds"]) + " | increasing |",
              "   | --- |" + " ---: |" * len(tr["speeds"]) + " --- |"]
    for joint in ("knee", "hip"):
        lines.append(f"   | {joint} peak abs N m | "
                     + " | ".join(f"{m[joint]['per_speed'][s]:.1f}" for s in tr["speeds"])
                     + f" | {_holds(m[joint]['holds'])} |")
        for name, d in m[joint]["detail"].items():
            lines.append(f"   | {joint} {name.replace('_', ' ')} | "
                         + " | ".join(f"{d['per_speed'][s]:.1f}" for s in tr["speeds"])
                         + f" | {_holds(d['holds'])} |")
    lines.append("")
    return lines
