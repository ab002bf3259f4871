"""Benchmark: wall time of a full walking step (SSP + DSP) and its MPC solves.

    python tools/bench_walk.py [--runs 3] [--steps 1] [--trial DIR | --default]
    python tools/bench_walk.py --report [--runs 3] [--steps 1]
    python tools/bench_walk.py --compiled [--runs 3] [--steps 10] [--trial DIR | --default]
                               [--baseline SRC]

Runs ``--runs`` walks (subject01 from its first single support when the shared data is
there, else the embedded default walker) and prints, per run and as median / spread: wall
time per simulated step, median and max MPC solve time, solves and failures, plant steps.
Each run is a cold walk (no NLP built yet in the process) followed by a warm one (the NLPs
reused, as a study's or sweep worker's later walks do).

``--report`` walks subject01 (when the shared data is there) and the embedded default
walker, cold and warm, and prints a Markdown table of where the milliseconds of an MPC
sample go (the walk's ``time_split_s`` per sample: building the NLPs, the internal models'
evaluations, the QPs, the rest of the SQP, the plant, everything else) and the real-time
factor (simulated over wall time), medians over the runs.
Cold there starts with an empty ``$PYGAIT_CACHE``: building includes compiling the
prediction models.

``--compiled`` walks ``--steps`` steps, each walk in a new process: interpreted
(``simulation.compiled = false``, the figure before compiling), compiled with an empty
``$PYGAIT_CACHE`` (cold: compilation included) and compiled with the cache the cold walk
filled (warm). Per kind it prints the medians over the runs of the wall time, the real-time
factor and the median and 99th percentile of the MPC's time per sample, and the largest
difference of a step's reference errors from the interpreted walk's (percentage points).
``--baseline SRC`` adds, first in every run, the same walk by the ``pygait walk`` of another
source tree (a checkout of an earlier commit: the figures before a change, in the same run).
The machines are shared and noisy: one run means nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from _paths import default_trial


def main() -> None:
    default = default_trial()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--steps", type=int, default=1)
    parser.add_argument("--trial", type=Path, default=default)
    parser.add_argument("--default", action="store_true", help="the embedded default walker")
    parser.add_argument("--report", action="store_true",
                        help="where a sample's time goes, subject01 and the default walker")
    parser.add_argument("--compiled", action="store_true",
                        help="interpreted against compiled (cold, warm), new processes")
    parser.add_argument("--baseline", type=Path,
                        help="with --compiled: also walk the pygait of this source tree")
    parser.add_argument("--child", choices=("interpreted", "compiled"),
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    trial = None if args.default or not (args.trial / "trial.toml").exists() else args.trial
    if args.child:
        print(json.dumps(child_walk(trial, args.steps, args.child == "compiled")))
        return
    if args.report:
        report(args.runs, args.steps, args.trial)
        return
    if args.compiled:
        compare_compiled(trial, args.runs, args.steps, args.baseline)
        return

    from pygait.sim.walker import Walker
    from pygait.studies.walk import prepare

    # what ``pygait walk`` runs: the subject, its carried-over parameters, plan and state
    setup = prepare(trial)
    subject, params, plan, q0, v0 = setup.subject, setup.params, setup.plan, setup.q0, setup.v0
    label = setup.trial.name if setup.trial is not None else "default walker"
    from pygait.control.graphs import clear_shared_graphs

    def one_walk(label_run: str) -> tuple[float, dict]:
        walker = Walker(subject, params)
        start = time.perf_counter()
        result = walker.walk(q0, v0, plan, steps=args.steps)
        wall = time.perf_counter() - start
        s = result.summary
        done = max(1, len(s["steps"]))
        print(f"{label_run}: {wall:.1f} s wall for {s['simulated_time_s']:.3f} s simulated "
              f"({done} step(s), status {s['status']}); MPC {s['mpc']['solves']} solves, "
              f"median {s['mpc']['median_solve_ms']:.1f} ms, max {s['mpc']['max_solve_ms']:.1f}"
              f" ms, {s['mpc']['failures']} failures; plant {s['plant']['steps']} steps")
        return wall / done, s["mpc"]

    cold, warm, medians, maxima = [], [], [], []
    for run in range(args.runs):
        # cold: no NLP built yet in this process (a first walk, or a new subject)
        clear_shared_graphs()
        per_step, mpc = one_walk(f"run {run + 1} cold")
        cold.append(per_step)
        medians.append(mpc["median_solve_ms"])
        maxima.append(mpc["max_solve_ms"])
        # warm: the next walk of the same subject and parameters reuses those NLPs (a study's
        # or a sweep worker's later walks)
        per_step, _ = one_walk(f"run {run + 1} warm")
        warm.append(per_step)

    def spread(values):
        return (f"median {statistics.median(values):.1f} s (min {min(values):.1f}, "
                f"max {max(values):.1f})")

    print(f"{label}: wall per step, cold (building the NLPs) {spread(cold)}, warm (NLPs "
          f"reused) {spread(warm)} over {args.runs} runs; MPC solve median "
          f"{statistics.median(medians):.1f} ms, max {max(maxima):.1f} ms")


#: the report's columns: ``time_split_s`` keys and their headings
COLUMNS = (("build", "build"), ("model_evaluation", "model evaluation"), ("qp", "QP"),
           ("sqp_other", "rest of SQP"), ("plant", "plant"), ("other", "other"))


def report(runs: int, steps: int, trial: Path) -> None:
    """Print the time-split table (see the module docstring)."""
    import dataclasses

    from pygait.control.graphs import clear_shared_graphs
    from pygait.control.settings import WalkSettings
    from pygait.sim.walker import Walker
    from pygait.studies.walk import prepare

    walkers = [(None, "embedded default walker")]
    if (trial / "trial.toml").exists():
        walkers.insert(0, (trial, trial.name))
    rows, evaluations = [], []
    for source, label in walkers:
        setup = prepare(source)
        split = {"cold": [], "warm": []}
        for run in range(runs):
            # cold: nothing built in this process, nothing compiled in the cache
            os.environ["PYGAIT_CACHE"] = tempfile.mkdtemp(prefix="pygait-bench-")
            clear_shared_graphs()
            for kind in ("cold", "warm"):
                summary = Walker(setup.subject, setup.params).walk(
                    setup.q0, setup.v0, setup.plan, steps=steps).summary
                samples = max(1, summary["mpc"]["solves"])
                split[kind].append({**{k: 1e3 * v / samples
                                       for k, v in summary["time_split_s"].items()},
                                    "wall": 1e3 * summary["wall_time_s"] / samples,
                                    "factor": summary["real_time_factor"],
                                    "samples": samples, "status": summary["status"]})
                print(f"{label}, run {run + 1} {kind}: {summary['wall_time_s']:.1f} s wall, "
                      f"{samples} samples, {summary['real_time_factor']:.3f} x real time, "
                      f"status {summary['status']}", flush=True)
        for kind, values in split.items():
            rows.append((label, kind, {k: statistics.median(v[k] for v in values)
                                       for k in values[0] if k != "status"}))
        kinds = {}
        for compiled in (False, True):
            settings = WalkSettings()
            settings = dataclasses.replace(settings, simulation=dataclasses.replace(
                settings.simulation, compiled=compiled))
            walker = Walker(setup.subject, setup.params, settings=settings)
            kinds[compiled] = (walker.single_support(setup.plan.first_stance),
                               walker.double_support(setup.plan.step(0).swing_side))
        for interpreted, compiled in zip(*kinds.values(), strict=True):
            # the buckets a step's phases use (a double support is shorter)
            for bucket in (8, 16, 32, 64) if interpreted.kind == "ssp" else (8, 16, 32):
                slow, fast = (p.mpc._solver_for(bucket) for p in (interpreted, compiled))
                evaluations.append((label, interpreted.kind.upper(), bucket,
                                    slow["terms"].function.n_instructions(), _evaluation_ms(slow),
                                    _evaluation_ms(fast)))
    print(f"\nms per MPC sample (1/120 s of walking), medians of {runs} runs of {steps} "
          "step(s):\n")
    print("| walker | start | " + " | ".join(h for _, h in COLUMNS)
          + " | wall | real-time factor |")
    print("|---|---|" + "---:|" * (len(COLUMNS) + 2))
    for label, kind, m in rows:
        print(f"| {label} | {kind} | " + " | ".join(f"{m[k]:.1f}" for k, _ in COLUMNS)
              + f" | {m['wall']:.1f} | {m['factor']:.3f} |")
    print("\nOne evaluation of an NLP's residuals, constraints and Jacobians (the SQP's "
          "per-iteration model evaluation), by horizon bucket, median of 20:\n")
    print("| walker | phase | horizon (samples) | instructions (interpreted) | interpreted "
          "(ms) | compiled (ms) | ratio |")
    print("|---|---|---:|---:|---:|---:|---:|")
    for label, kind, bucket, instructions, slow, fast in evaluations:
        print(f"| {label} | {kind} | {bucket} | {instructions:,} | {slow:.2f} | {fast:.2f} | "
              f"{slow / fast:.1f} |")


def child_walk(trial: Path | None, steps: int, compiled: bool) -> dict:
    """One walk in this (new) process: its wall time, real-time factor, MPC time per sample
    and reference errors."""
    import dataclasses

    from pygait.control.settings import WalkSettings
    from pygait.sim.walker import Walker
    from pygait.studies.walk import prepare

    setup = prepare(trial)
    settings = WalkSettings()
    settings = dataclasses.replace(settings, simulation=dataclasses.replace(
        settings.simulation, compiled=compiled))
    start = time.perf_counter()
    result = Walker(setup.subject, setup.params, settings=settings).walk(
        setup.q0, setup.v0, setup.plan, steps=steps)
    wall = time.perf_counter() - start
    s = result.summary
    return {**_walk_figures(s, result.solve_ms, wall), "build": s["time_split_s"]["build"],
            "simulated": s["simulated_time_s"]}


def _walk_figures(summary: dict, solve_ms, wall: float) -> dict:
    """A walk's wall time, real-time factor, status, MPC time per sample (median, 99th
    percentile) and per-step reference errors."""
    per_sample = np.asarray(solve_ms, dtype=float)
    errors = [[step[k]["error_pct"] for k in ("step_length", "com_velocity") if k in step]
              for step in summary["steps"]]
    return {"wall": wall, "factor": summary["real_time_factor"], "status": summary["status"],
            "median_ms": float(np.median(per_sample)),
            "p99_ms": float(np.percentile(per_sample, 99)), "errors": errors}


def _print_walk(label: str, kind: str, out: dict) -> None:
    print(f"{label}, {kind}: {out['wall']:.1f} s wall, {out['factor']:.3f} x real time, "
          f"MPC per sample median {out['median_ms']:.1f} ms, p99 {out['p99_ms']:.1f} ms, "
          f"status {out['status']}", flush=True)


def baseline_walk(source: Path, trial: Path | None, steps: int) -> dict:
    """One walk by ``pygait walk`` of the source tree ``source``, in a new process."""
    with tempfile.TemporaryDirectory(prefix="pygait-baseline-") as tmp:
        out, summary = Path(tmp) / "walk.npz", Path(tmp) / "walk.json"
        command = [sys.executable, "-m", "pygait.cli", "walk", "--steps", str(steps),
                   "--quiet", "--json", str(summary), "--out", str(out)]
        command += ["--trial", str(trial.resolve())] if trial is not None else []
        # run from the temporary folder: ``python -m`` puts the working directory first
        subprocess.run(command, capture_output=True, text=True, cwd=tmp,
                       env={**os.environ, "PYTHONPATH": str(source.resolve())})
        s = json.loads(summary.read_text())
        with np.load(out) as npz:
            per_sample = np.asarray(npz["solve_ms"], dtype=float)
    return _walk_figures(s, per_sample, s["wall_time_s"])


def compare_compiled(trial: Path | None, runs: int, steps: int,
                     baseline: Path | None = None) -> None:
    """Print the ``--compiled`` comparison (see the module docstring)."""
    label = trial.name if trial is not None else "embedded default walker"
    kinds = {"interpreted": [], "compiled, cold": [], "compiled, warm": []}
    if baseline is not None:
        kinds = {f"baseline ({baseline})": [], **kinds}

    def walk(kind: str, cache: str) -> dict:
        command = [sys.executable, __file__, "--steps", str(steps), "--child",
                   "interpreted" if kind == "interpreted" else "compiled"]
        command += ["--trial", str(trial)] if trial is not None else ["--default"]
        done = subprocess.run(command, check=True, capture_output=True, text=True,
                              env={**os.environ, "PYGAIT_CACHE": cache})
        out = json.loads(done.stdout.strip().splitlines()[-1])
        _print_walk(label, kind, out)
        return out

    for _ in range(runs):
        if baseline is not None:
            out = baseline_walk(baseline, trial, steps)
            _print_walk(label, "baseline", out)
            kinds[f"baseline ({baseline})"].append(out)
        with tempfile.TemporaryDirectory(prefix="pygait-bench-") as cache:
            kinds["interpreted"].append(walk("interpreted", cache))
            kinds["compiled, cold"].append(walk("compiled, cold", cache))
            kinds["compiled, warm"].append(walk("compiled, warm", cache))
    print(f"\n{label}, {steps} steps, medians of {runs} runs (each walk a new process):\n")
    print("| walk | wall (s) | real-time factor | MPC per sample, median (ms) | p99 (ms) | "
          "largest reference-error difference (pp) | status |")
    print("|---|---:|---:|---:|---:|---:|---|")
    for kind, outs in kinds.items():
        differences = [_largest_difference(out["errors"], base["errors"])
                       for out, base in zip(outs, kinds["interpreted"], strict=True)]
        print(f"| {kind} | {statistics.median(o['wall'] for o in outs):.1f} | "
              f"{statistics.median(o['factor'] for o in outs):.3f} | "
              f"{statistics.median(o['median_ms'] for o in outs):.1f} | "
              f"{statistics.median(o['p99_ms'] for o in outs):.1f} | "
              f"{statistics.median(differences):.2f} | "
              f"{', '.join(o['status'] for o in outs)} |")


def _largest_difference(errors: list, base: list) -> float:
    """The largest difference of two walks' step errors (pp); a step one walk did not reach
    counts as infinitely different."""
    if len(errors) != len(base) or any(len(a) != len(b)
                                       for a, b in zip(errors, base, strict=True)):
        return float("inf")
    return max((abs(a - b) for e, f in zip(errors, base, strict=True)
                for a, b in zip(e, f, strict=True)), default=0.0)


def _evaluation_ms(nlp: dict, calls: int = 20) -> float:
    """The median wall time of one call of ``nlp["terms"]`` (ms); the SX virtual machine's
    cost does not depend on the input's values."""
    terms = nlp["terms"]
    c, p = (np.full(terms.function.size1_in(i), 0.01) for i in (0, 1))
    times = []
    for _ in range(calls):
        start = time.perf_counter()
        terms(c, p)
        times.append(1e3 * (time.perf_counter() - start))
    return statistics.median(times)


if __name__ == "__main__":
    main()
