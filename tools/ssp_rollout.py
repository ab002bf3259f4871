"""Open-loop rollout of a single-support model against the plant it predicts.

    python tools/ssp_rollout.py RESULT.npz [--trial DIR] [--start 20] [--phase 0]
        [--ssp-hat point|held] [--every 6]

From the plant state of a saved walk (``pygait walk --out RESULT.npz``) at sample ``--start``
of single support ``--phase`` (0-based among the walk's phases), it steps the SSP internal
model open loop under the moments the plant received, sample after sample to the phase's
end, and prints, every ``--every`` samples, the model's and the plant's COM velocity (x) and
swing-heel height. ``tools/model_mismatch.py`` measures one sample ahead; this measures what
a whole plan sees. docs/mpc.md ("The single support can end at the data's speed") quotes it:
the dissertation's point-mass HAT keeps its speed while the plant loses 0.18 m/s, the held
HAT follows the plant.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np


def rollout(path: Path, trial: Path | None = None, start: int = 20, phase: int = 0,
            ssp_hat: str | None = None) -> list[dict]:
    """Per sample ahead ``k`` (from 0): ``model`` and ``plant`` ``(com_velocity_x,
    heel_height)`` (m/s, m), the heel in the model's frame (above the model's ground)."""
    from pygait.internal.common import MPC_SAMPLE
    from pygait.internal.state_maps import plant_to_ssp
    from pygait.model import HumanModel
    from pygait.plant.parameters import PlantParameters
    from pygait.sim.result import WalkResult
    from pygait.sim.walker import Walker, WalkSettings, _gather
    from pygait.studies.walk import subject_of_walk

    result = WalkResult.load(path)
    subject = subject_of_walk(result.summary, trial)
    if "per_phase_role" in result.params:
        raise SystemExit("per-phase parameter sets are not supported by this tool")
    if not 0 <= phase < len(result.phases) or result.phases[phase]["kind"] != "ssp":
        raise SystemExit(f"--phase {phase}: not a single support of this walk")
    recorded = {k: result.settings[k] for k in ("ssp_velocity_map", "ssp_stance_foot",
                                                "ssp_hat") if k in result.settings}
    if ssp_hat is not None:
        recorded["ssp_hat"] = ssp_hat
    settings = WalkSettings(**recorded)
    walker = Walker(subject, PlantParameters.from_dict(result.params), settings)
    human = HumanModel(subject)
    stance = result.phases[phase]["stance_side"]
    model = walker.ssp_controller(stance, result.settings.get("hat_reference")).model
    step = model.predictor()
    samples = np.nonzero(result.phase_index == phase)[0]
    if not 0 <= start < len(samples):
        raise SystemExit(f"--start {start}: the phase has {len(samples)} samples")

    def mapped(i):
        return plant_to_ssp(human, human.from_coordinates(result.q[i]),
                            human.from_coordinates(result.v[i]), stance, model,
                            velocity=settings.ssp_velocity_map).x

    def observed(x):
        _sl, heel, _toe, _com, vcom = (np.array(v).ravel() for v in model.outputs(x))
        return float(vcom[0]), float(heel[0])

    rows, x = [], mapped(samples[start])
    for k, i in enumerate(samples[start:]):
        if k:
            x = np.array(step(x, _gather(model.plant_joints, result.tau[i - 1]),
                              MPC_SAMPLE)).ravel()
        rows.append({"ahead": k, "time": float(result.time[i]), "model": observed(x),
                     "plant": observed(mapped(i))})
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("result", type=Path, help="a saved walk (pygait walk --out)")
    parser.add_argument("--trial", type=Path, help="the trial the walk was walked on")
    parser.add_argument("--start", type=int, default=20, help="first sample (default 20)")
    parser.add_argument("--phase", type=int, default=0,
                        help="the single support, as a phase index (default 0)")
    parser.add_argument("--ssp-hat", choices=("point", "held"), default=None,
                        help="the model's HAT (default: the walk's)")
    parser.add_argument("--every", type=int, default=6, help="print every N samples")
    args = parser.parse_args(argv)
    if not args.result.is_file():
        raise SystemExit(f"no such result: {args.result}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        rows = rollout(args.result, args.trial, args.start, args.phase, args.ssp_hat)
    print("ahead  t s    COM velocity m/s model / plant   heel height mm model / plant")
    for row in rows[::max(1, args.every)]:
        (vm, hm), (vp, hp) = row["model"], row["plant"]
        print(f"{row['ahead']:5d}  {row['time']:.3f}  {vm:8.3f} / {vp:.3f}"
              f"              {1000 * hm:7.1f} / {1000 * hp:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
