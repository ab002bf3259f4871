"""Benchmark: wall time of a full walking step (SSP + DSP) and its MPC solves.

    python tools/bench_walk.py [--runs 3] [--steps 1] [--trial DIR | --default]

Runs ``--runs`` walks (subject01 from its first single support when the shared data is
there, else the embedded default walker) and prints, per run and as median / spread: wall
time per simulated step, median and max MPC solve time, solves and failures, plant steps.
Each run is a cold walk (no NLP built yet in the process) followed by a warm one (the NLPs
reused, as a study's or sweep worker's later walks do).
The machines are shared and noisy: one run means nothing.
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from pathlib import Path

from _paths import default_trial


def main() -> None:
    default = default_trial()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--steps", type=int, default=1)
    parser.add_argument("--trial", type=Path, default=default)
    parser.add_argument("--default", action="store_true", help="the embedded default walker")
    args = parser.parse_args()
    warnings.filterwarnings("ignore", category=DeprecationWarning)

    from pygait.sim.walker import Walker
    from pygait.studies.walk import prepare

    # what ``pygait walk`` runs: the subject, its carried-over parameters, plan and state
    trial = None if args.default or not (args.trial / "trial.toml").exists() else args.trial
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


if __name__ == "__main__":
    main()
