"""Benchmark: wall time to simulate 1 s of the plant under recorded joint moments, with contact.

    python tools/bench_plant.py [--runs 5] [--duration 1.0] [--trial DIR] [--params JSON]

The walker starts from subject01's measured state at the start of its first single support
(pelvis height shifted so that the lowest contact point touches the ground) and is driven open
loop by the measured inverse-dynamics moments with Table 2.3 passive parameters (or those of
``--params``, e.g. ``pygait/resources/subject01_fixed_params.json``). Without the
shared data it uses the embedded default subject standing under a PD hold. Prints the median
and the spread over ``--runs`` runs (the machines are shared and noisy: one run means
nothing; the CPU time per run shows how much of a slow run was the machine), plus steps,
rejected steps, touch-down events and dynamics evaluations per run.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from _paths import default_trial

ROOT = Path(__file__).resolve().parents[1]


def _setup(trial_dir: Path | None, params_path: Path | None = None):
    from pygait.model import HumanModel
    from pygait.plant.feedback import JointPD
    from pygait.plant.parameters import PlantParameters, table_2_3

    params = table_2_3() if params_path is None else PlantParameters.load(params_path)
    if trial_dir is not None and (trial_dir / "trial.toml").exists():
        from pygait.data import Trial
        from pygait.subject.from_trial import subject_from_trial

        trial = Trial.load(trial_dir)
        human = HumanModel(subject_from_trial(trial))
        ssp, _ = trial.first_ssp_dsp()
        q, v = (human.from_coordinates(x) for x in trial.state_at(ssp.start))
        q[human.index("pelvis_ty")] -= human.contact_positions(q)[:, 2].min()
        t0 = ssp.start

        from pygait.plant.feedback import RecordedMoments

        torque = RecordedMoments(trial.time, trial.moments[:, 3:])  # ACTUATED_JOINTS order
        label = f"{trial.name}: recorded moments from t={t0:.3f} s"
        return human, params, q, v, t0, torque, label
    human = HumanModel.from_subject()
    q = human.standing_configuration(0.01)
    return (human, params, q, np.zeros(9), 0.0, JointPD(human.actuated, 1500.0, 100.0),
            "default subject standing (no trial data found)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--duration", type=float, default=1.0)
    parser.add_argument("--trial", type=Path, default=default_trial())
    parser.add_argument("--params", type=Path, default=None,
                        help="plant parameters JSON (default: Table 2.3)")
    args = parser.parse_args()

    from pygait.plant.dynamics import Plant
    from pygait.plant.integrator import Simulator

    human, params, q, v, t0, torque, label = _setup(args.trial, args.params)
    which = "Table 2.3" if args.params is None else str(args.params)
    print(f"scenario: {label}; parameters: {which}; {args.duration} s simulated, "
          f"{args.runs} runs")
    walls = []
    for run in range(args.runs):
        plant = Plant(human, params)
        sim = Simulator(plant)
        state = sim.initial_state(q, v, t0)
        start, cpu = time.perf_counter(), time.process_time()
        try:
            state = sim.advance(state, args.duration, torque)
            status = "ok"
        except FloatingPointError as exc:
            status = f"diverged ({exc})"
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        walls.append(wall)
        print(f"run {run + 1}: {wall:.3f} s wall ({cpu:.3f} s CPU), {sim.steps} steps, "
              f"{sim.rejected} rejected, "
              f"{sim.events} touch-downs, {plant.evaluations} evaluations, {status}")
    print(f"median wall time per simulated second: "
          f"{statistics.median(walls) / args.duration:.3f} s "
          f"(min {min(walls) / args.duration:.3f}, max {max(walls) / args.duration:.3f})")


if __name__ == "__main__":
    main()
