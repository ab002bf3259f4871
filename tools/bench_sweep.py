"""Benchmark: a small design sweep on 1 and on 2 Dask workers (the parallel speed-up).

    python tools/bench_sweep.py [--runs 3] [--stiffness 0,540] [--speed slow,ssws]
                                [--trial DIR | --default] [--workers 1,2]

Runs the sweep grid ``--runs`` times per worker count, alternating the counts so that a
change in the machine's load falls on both, each time into a fresh output folder and on a
fresh ``LocalCluster`` (so every run starts cold: no NLP built in any worker). Prints each
run's wall time and its walks' times, then per worker count the median (min-max) and the
ratio of the medians to the first count's. The machines are shared and noisy: one run
means nothing, and nothing else should run beside it.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import warnings
from pathlib import Path

from _paths import default_trial


def main() -> None:
    default = default_trial()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--stiffness", default="0,540")
    parser.add_argument("--speed", default="slow,ssws")
    parser.add_argument("--workers", default="1,2")
    parser.add_argument("--steps", type=int, default=2)
    parser.add_argument("--trial", type=Path, default=default)
    parser.add_argument("--default", action="store_true", help="the embedded default walker")
    args = parser.parse_args()
    warnings.filterwarnings("ignore", category=DeprecationWarning)

    from pygait.studies.speeds import parse_speeds
    from pygait.studies.sweep import run_sweep, sweep_specs
    from pygait.studies.walk import self_selected_references

    trial = None if args.default or not (args.trial / "trial.toml").exists() else args.trial
    speeds = parse_speeds(args.speed, self_selected_references(trial))
    stiffness = [float(k) for k in args.stiffness.split(",")]
    specs = sweep_specs(stiffness, speeds, trial=None if trial is None else str(trial),
                        steps=args.steps)
    counts = [int(w) for w in args.workers.split(",")]
    print(f"sweep of {len(specs)} walks ({', '.join(s.key for s in specs)}), "
          f"{'trial ' + trial.name if trial else 'default walker'}, {args.steps} steps")
    walls: dict[int, list[float]] = {w: [] for w in counts}
    for run in range(1, args.runs + 1):
        for w in counts:
            with tempfile.TemporaryDirectory() as out:
                outcome = run_sweep(specs, Path(out), workers=w)
            walls[w].append(outcome["wall_time_s"])
            per_walk = ", ".join(f"{r['key']} {r['wall_time_s']:.1f} s ({r['status']})"
                                 for r in outcome["rows"])
            print(f"run {run}, {w} worker(s): {outcome['wall_time_s']:.1f} s | {per_walk}")
    first = statistics.median(walls[counts[0]])
    for w in counts:
        med = statistics.median(walls[w])
        print(f"{w} worker(s): median {med:.1f} s ({min(walls[w]):.1f}-{max(walls[w]):.1f}), "
              f"ratio to {counts[0]}: {med / first:.2f}")


if __name__ == "__main__":
    main()
