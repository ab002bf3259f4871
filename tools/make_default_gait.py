"""Write ``pygait/resources/default_gait.json``: the embedded gait of ``pygait walk``.

    python tools/make_default_gait.py [--trial DIR]

From the trial's first single support (subject01 by default): joint angles and rates and
the base velocity at its start, the phase durations, the step length and COM velocity
references, the HAT and stance-knee PD references (the constant and the pattern over the
phase) and the nominal active moment patterns (N m/kg) of the single and the following
double support. With these, ``pygait walk`` runs
without any data for any subject (the joint angles are subject-independent; the moments
scale with body mass).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from _paths import default_trial

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    default = default_trial()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trial", type=Path, default=default)
    args = parser.parse_args()

    from pygait.core.coordinates import COORDINATES
    from pygait.data import Trial
    from pygait.model import HumanModel
    from pygait.plant.parameters import table_2_3
    from pygait.sim.plans import plan_from_trial
    from pygait.subject.from_trial import subject_from_trial

    trial = Trial.load(args.trial)
    human = HumanModel(subject_from_trial(trial))
    plan = plan_from_trial(trial, human, table_2_3())
    ssp, _ = trial.first_ssp_dsp()
    q, v = trial.state_at(ssp.start)
    skip = ("pelvis_tx", "pelvis_ty")
    data = {
        "source": f"{trial.name}, first single support at t = {ssp.start:.4f} s",
        "mass": trial.mass,
        "leg_length": human.subject.leg_length,
        "first_stance": plan.first_stance,
        "step_length": plan.step_length[0],
        "com_velocity": plan.com_velocity[0],
        "ssp_duration": plan.ssp_duration[0],
        "dsp_duration": plan.dsp_duration[0],
        "hat_reference_deg": math.degrees(plan.hat_reference),
        "knee_reference_deg": math.degrees(plan.knee_reference),
        "knee_pattern_deg": [round(math.degrees(k), 4) for k in plan.knee_pattern],
        "coordinates": {n: float(x) for n, x in zip(COORDINATES, q, strict=True)
                        if n not in skip},
        "rates": {n: float(x) for n, x in zip(COORDINATES, v, strict=True) if n != "pelvis_ty"},
        "nominal_per_kg": {k: np.round(np.asarray(plan.nominal[k]) / trial.mass, 6).tolist()
                           for k in ("ssp", "dsp")},
    }
    data["rates"]["pelvis_ty"] = float(v[COORDINATES.index("pelvis_ty")])
    out = ROOT / "pygait" / "resources" / "default_gait.json"
    out.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
