"""Benchmark: how far each MPC solve's plan is from the fully converged solver's.

    python tools/bench_solver.py [--steps 2] [--iterations 1,2,3,4] [--trial DIR | --default]

Walks subject01 (when the shared data is there) and the embedded default walker with the
default controller. At every NLP solve of the walk, the same NLP is solved again from the
same warm start and parameters: by the fully converged solver (up to 100 Gauss-Newton
iterations with a relative stop of 1e-8; most such solves end when the line search finds no
further descent, the best iterate reachable) and with each iteration limit of
``--iterations``. The walk itself is the default's (its plans drive the plant), so every
solver sees the same problems, and the comparison is free of the closed loop's
amplification of small differences (docs/mpc.md, "One walk is one sample").

For each walker, phase and solver it prints a Markdown row: the solves compared, the
difference of the predicted end-point error (step length in single support, COM velocity in
double support, % of the reference) from the converged solver's, in percentage points
(median, 90th percentile, largest, share within 0.1 pp), and the largest difference of the
moments applied at the sample (N m, median and 90th percentile).
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np
from _paths import default_trial

#: The fully converged reference: iterations until the line search finds no descent.
CONVERGED = {"max_iter": 100, "step_tolerance": 1e-8}


class ComparingSolver:
    """An MPC's solver that solves every NLP as the default does and then again with the
    converged solver and each alternative, recording the differences of the plans.

    Parameters
    ----------
    mpc
        The controller whose solver it replaces (its ``solver`` keeps driving the walk).
    alternatives
        Iteration limits to compare.
    rows
        Where each solve's comparison is appended.
    """

    def __init__(self, mpc, alternatives: list[int], rows: list[dict]) -> None:
        from pygait.control.sqp import GaussNewtonSQP

        self.default = mpc.solver
        self.converged = GaussNewtonSQP(**CONVERGED)
        self.alternatives = {n: GaussNewtonSQP(max_iter=n) for n in alternatives}
        self.phase = type(mpc).__name__.removesuffix("Controller")
        self.output = mpc.terms[0].name
        self.reference_index = mpc.n_state + mpc.n_param
        self.n_u = mpc.n_u
        self.rows = rows

    def solve(self, nlp: dict, c, p, *args, stop=None):
        result = self.default.solve(nlp, c, p, *args, stop=stop)
        if result.status == "cancelled":
            return result
        reference = float(p[self.reference_index])
        converged = self.converged.solve(nlp, c, p, *args)
        row = {"phase": self.phase}
        error, applied = self._plan(nlp, converged.c, p, reference)
        for name, solver in (("default", None), *self.alternatives.items()):
            alternative = result if solver is None else solver.solve(nlp, c, p, *args)
            e, u = self._plan(nlp, alternative.c, p, reference)
            row[name] = (abs(e - error), float(np.max(np.abs(u - applied))))
        self.rows.append(row)
        return result

    def _plan(self, nlp: dict, c: np.ndarray, p: np.ndarray, reference: float
              ) -> tuple[float, np.ndarray]:
        """The plan's predicted end-point error (% of the reference) and its moments at the
        sample (the first of each joint's ``horizon`` rows)."""
        predicted = dict(zip(nlp["names"], nlp["predicted"].call([c, p]), strict=True))
        value = float(np.asarray(predicted[self.output]).ravel()[0])
        moments = (nlp["B"] @ c).reshape(self.n_u, nlp["horizon"])[:, 0]
        return 100.0 * (value - reference) / reference, moments


def compare(trial: Path | None, steps: int, alternatives: list[int]) -> list[dict]:
    """One default walk with every MPC's solves compared (see the module docstring)."""
    from pygait.sim.walker import Walker
    from pygait.studies.walk import prepare

    setup = prepare(trial)
    walker = Walker(setup.subject, setup.params)
    rows: list[dict] = []
    for side in ("left", "right"):
        for phase in (walker.single_support(side), walker.double_support(side)):
            # one thread: the helper's speculative solves would interleave the comparisons
            phase.mpc.concurrent_candidates = False
            phase.mpc.solver = ComparingSolver(phase.mpc, alternatives, rows)
    result = walker.walk(setup.q0, setup.v0, setup.plan, steps=steps)
    print(f"<!-- {setup.trial.name if setup.trial else 'embedded default walker'}: "
          f"status {result.summary['status']}, {len(rows)} solves compared -->")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2)
    parser.add_argument("--iterations", default="1,2,3,4",
                        help="iteration limits to compare with the default (comma-separated)")
    parser.add_argument("--trial", type=Path, default=default_trial())
    parser.add_argument("--default", action="store_true",
                        help="only the embedded default walker")
    args = parser.parse_args()
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    alternatives = [int(n) for n in args.iterations.split(",")]
    from pygait.control.settings import WalkSettings

    default_label = f"default ({WalkSettings().solver.max_iter})"
    walkers = [(None, "embedded default walker")]
    if not args.default and (args.trial / "trial.toml").exists():
        walkers.insert(0, (args.trial, args.trial.name))
    print("| walker | phase | solver | solves | end-point error difference, median / p90 / "
          "max (pp) | within 0.1 pp | applied moments' difference, median / p90 (N m) |")
    print("|---|---|---|---:|---:|---:|---:|")
    for trial, label in walkers:
        rows = compare(trial, args.steps, alternatives)
        for phase in ("SSP", "DSP"):
            mine = [row for row in rows if row["phase"] == phase]
            for name in ("default", *alternatives):
                d = np.array([row[name][0] for row in mine])
                u = np.array([row[name][1] for row in mine])
                solver = default_label if name == "default" else f"{name} iteration(s)"
                print(f"| {label} | {phase} | {solver} | {len(mine)} | "
                      f"{np.median(d):.3f} / {np.percentile(d, 90):.3f} / {d.max():.2f} | "
                      f"{100 * np.mean(d <= 0.1):.0f} % | "
                      f"{np.median(u):.2f} / {np.percentile(u, 90):.2f} |")


if __name__ == "__main__":
    main()
