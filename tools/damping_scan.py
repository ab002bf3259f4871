"""Closed-loop scan of the passive joint damping: walks with Table 2.3's set and its ankle and
knee damping replaced, both walkers.

    python tools/damping_scan.py [--ankle 10,20,35,65] [--knee 5,15,27.5] [--steps 4]
                                 [--trial DIR] [--workers 2] [--out DIR]

For every ``(ankle, knee)`` damping pair (N m s/rad) it writes the parameter file
``DIR/damping_A_K.json`` (Table 2.3's SSP column, stance/swing averaged, with those two
values; ``--out``, default a temporary folder) and walks subject01 and the embedded default
walker ``--steps`` steps with it (``pygait walk --params FILE``), in ``--workers``
processes. Prints one Markdown row per walk: status, step length / COM velocity errors in %
per step, the stance knee's largest PD error per step after 0.1 s (deg), and for subject01
the full-step kinematic RMSE per joint role (deg). This is the first step of identifying
the passive set in closed loop (docs/mpc.md, "Lighter damping in closed loop"); one walk is
one sample of a spread (``tools/reference_sensitivity.py --scale 0.0001`` measures it). The
walks use the default controller settings: the scan's table in docs/mpc.md was measured with
the ninth session's, before the landing, leading-knee and trailing-leg defaults of "Where
the heel lands".
"""

from __future__ import annotations

import argparse
import json
import tempfile
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from _paths import default_trial
from reference_sensitivity import row


def parameter_file(folder: Path, ankle: float, knee: float) -> Path:
    """Table 2.3's SSP column (stance/swing averaged) with the ankle and knee damping
    replaced (N m s/rad), written as a ``--params`` file; returns its path."""
    from pygait.plant.parameters import table_2_3

    params = table_2_3("ssp")
    params = params.with_joint("ankle", None, damping=ankle)
    params = params.with_joint("knee", None, damping=knee)
    path = Path(folder) / f"damping_{ankle:g}_{knee:g}.json"
    path.write_text(json.dumps(params.to_dict(), indent=1))
    return path


def walk(trial: str | None, params: str, steps: int) -> dict:
    """The ``pygait walk --json`` summary of one walk with the default settings."""
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    from pygait.studies.walk import WalkSpec, run_walk

    return run_walk(WalkSpec("damping-scan", trial=trial, params=params, steps=steps)).summary


def scan_row(label: str, summary: dict, steps: int) -> str:
    """A Markdown row: per step ``step length / COM velocity`` errors (%; ``-`` for a step
    not reached), the status, the stance knee's PD errors (deg) and the full-step RMSE."""
    knee = ", ".join("-" if x["stance_knee_max_error_deg"] is None
                     else f"{x['stance_knee_max_error_deg']:.1f}"
                     for x in summary["pd_tracking"])
    rmse = ", ".join(f"{v['full']:.1f}" for v in (summary.get("rmse_deg") or {}).values())
    return row(label, summary, steps) + f" {knee or '-'} | {rmse or '-'} |"


def floats(text: str) -> list[float]:
    """``"10,20"`` -> ``[10.0, 20.0]``."""
    return [float(x) for x in text.split(",") if x.strip()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ankle", type=floats, default=floats("10,20,35,65"))
    parser.add_argument("--knee", type=floats, default=floats("5,15,27.5"))
    parser.add_argument("--steps", type=int, default=4)
    parser.add_argument("--trial", type=Path, default=default_trial())
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    folder = args.out or Path(tempfile.mkdtemp(prefix="pygait-damping-"))
    folder.mkdir(parents=True, exist_ok=True)
    cases = []
    for ankle in args.ankle:
        for knee in args.knee:
            path = str(parameter_file(folder, ankle, knee))
            for trial in (str(args.trial), None):
                cases.append((ankle, knee, trial, path))
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = [pool.submit(walk, trial, path, args.steps) for _, _, trial, path in cases]
        summaries = [f.result() for f in futures]
    print(f"{args.steps} steps; parameter files in {folder}; step length / COM velocity "
          "errors in %, then the stance knee's PD error per step (deg) and subject01's "
          "full-step RMSE (deg: stance ankle, knee, hip, swing ankle, knee, hip)")
    print("| ankle / knee damping | walker | " +
          " | ".join(f"step {k + 1}" for k in range(args.steps)) + " | status | knee | RMSE |")
    print("|---" * (args.steps + 5) + "|")
    for (ankle, knee, trial, _), summary in zip(cases, summaries, strict=True):
        label = f"{ankle:g} / {knee:g} | {'subject01' if trial else 'default'}"
        print(scan_row(label, summary, args.steps))


if __name__ == "__main__":
    main()
