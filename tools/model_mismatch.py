"""One-step model mismatch of a walk: each internal model's prediction against the plant.

    python tools/model_mismatch.py RESULT.npz [--trial DIR] [--forces] [--samples]
        [--dsp-predictor extrapolated|euler] [--dsp-substeps N]

For every recorded MPC sample of a saved walk (``pygait walk --out RESULT.npz``) it maps the
plant state into the phase's internal model (as the walker does), predicts one sample ahead
with the moments the plant received, maps the plant's next recorded state, and compares the
two COM velocities. Per phase it prints the mean and RMS of ``predicted - plant`` (m/s, x
and z). A mean that stays positive sample after sample is a model that is too optimistic;
docs/mpc.md ("What limits it") quotes this tool. ``--trial`` rebuilds the trial's subject
(the walk's models need its anthropometry); without it the default subject. ``--forces``
also prints, per double-support sample, the DSP model's leading-foot force (the pinned
models' multiplier, the free-foot model's contact force from the recorded anchors), x and
z, beside the plant's leading-foot ground force: where the plant's foot carries nothing a
pinned model still draws a horizontal force from its heel (docs/mpc.md).
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import numpy as np


def mismatch(path: Path, trial: Path | None = None, dsp_predictor: str | None = None,
             dsp_substeps: int = 1) -> list[dict]:
    """Per phase: ``kind``, ``step``, ``samples``, ``mean`` and ``rms`` (x, z) in m/s, and
    ``errors``: per sample ``(time, error x, error z)``; a double support also has
    ``forces``: per sample ``(time, model lambda_x, lambda_z, plant F_x, plant F_z)`` of the
    leading foot (N). ``dsp_predictor`` (``None``: the walk's) and ``dsp_substeps`` choose
    how the free-foot DSP model steps."""
    from pygait.internal.common import MPC_SAMPLE
    from pygait.internal.dsp_contact import contact_parameters
    from pygait.internal.state_maps import plant_to_dsp, plant_to_ssp
    from pygait.model import CONTACT_POINTS, HumanModel
    from pygait.plant.parameters import PlantParameters
    from pygait.sim.result import WalkResult
    from pygait.sim.walker import Walker, WalkSettings, _gather
    from pygait.studies.walk import subject_of_walk

    result = WalkResult.load(path)
    subject = subject_of_walk(result.summary, trial)
    if "per_phase_role" in result.params:
        raise SystemExit("per-phase parameter sets are not supported by this tool")
    # a walk recorded before the leading foot (the DSP predictor) was in the settings used
    # the heel model (the Euler step)
    recorded = {"dsp_leading_foot": "heel", "dsp_predictor": "euler", **result.settings}
    if recorded["dsp_leading_foot"] != "contact":
        recorded["dsp_predictor"] = "extrapolated"  # the setting's default; not used
        if dsp_predictor is not None or dsp_substeps != 1:
            raise SystemExit("--dsp-predictor and --dsp-substeps need a walk with the "
                             "free-foot DSP model")
    elif dsp_predictor is not None:
        recorded["dsp_predictor"] = dsp_predictor
    settings = WalkSettings(**{k: recorded[k] for k in (
        "dsp_velocity_map", "ssp_velocity_map", "ssp_stance_foot", "dsp_trailing_foot",
        "dsp_leading_foot", "dsp_predictor", "ssp_hat") if k in recorded})
    walker = Walker(subject, PlantParameters.from_dict(result.params), settings)
    human = HumanModel(subject)
    rows = []
    for index, phase in enumerate(result.phases):
        samples = np.where(result.phase_index == index)[0]
        samples = samples[samples + 1 < len(result.time)]
        if phase["kind"] == "ssp":
            model = walker.ssp_controller(phase["stance_side"],
                                          result.settings.get("hat_reference")).model

            def velocity(i, model=model, stance=phase["stance_side"]):
                x = plant_to_ssp(human, human.from_coordinates(result.q[i]),
                                 human.from_coordinates(result.v[i]), stance, model,
                                 velocity=settings.ssp_velocity_map).x
                return x, None, np.array(model.outputs(x)[4]).ravel()
        else:
            model = walker.dsp_controller(phase["leading_side"]).model

            def velocity(i, model=model, leading=phase["leading_side"]):
                q = human.from_coordinates(result.q[i])
                st = plant_to_dsp(human, q, human.from_coordinates(result.v[i]), leading,
                                  model, velocity=settings.dsp_velocity_map)
                # the free-foot model's parameters are the plant's ground and anchors
                p = (contact_parameters(human, q, result.anchors[i], leading,
                                        model.trailing_foot)
                     if model.leading_foot == "contact" else st.p)
                return st.x, p, np.array(model.outputs(st.x, p)[1]).ravel()
        step = (model.predictor(substeps=dsp_substeps, method=settings.dsp_predictor)
                if getattr(model, "leading_foot", None) == "contact" else model.predictor())
        # every sample mapped once: it is the start of one prediction and the end of another
        mapped = {i: velocity(i) for i in np.union1d(samples, samples + 1)}
        errors, forces = [], []
        if phase["kind"] == "dsp":
            letter = phase["leading_side"][0]
            feet = [CONTACT_POINTS.index(f"{point}_{letter}") for point in ("heel", "toe")]
        for i in samples:
            x, p, _ = mapped[i]
            u = _gather(model.plant_joints, result.tau[i])
            if p is None:
                x_next = np.array(step(x, u, MPC_SAMPLE)).ravel()
                predicted = np.array(model.outputs(x_next)[4]).ravel()
            else:
                x_next, lam = (np.array(v).ravel() for v in step(x, u, MPC_SAMPLE, p))
                predicted = np.array(model.outputs(x_next, p)[1]).ravel()
                plant = result.grf[i][feet].sum(axis=0)  # (F_x, F_z) on the leading foot
                forces.append((float(result.time[i]), *lam, *plant))
            errors.append(predicted - mapped[i + 1][2])
        errors = np.array(errors)
        row = {"kind": phase["kind"], "step": phase["step"] + 1,
               "samples": len(errors), "mean": errors.mean(axis=0),
               "rms": np.sqrt(np.mean(errors ** 2, axis=0)),
               "errors": np.column_stack([result.time[samples], errors])}
        if forces:
            row["forces"] = np.array(forces)
        rows.append(row)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("result", type=Path, help="a walk result (.npz) from pygait walk --out")
    parser.add_argument("--trial", type=Path, help="the trial the walk was made from")
    parser.add_argument("--forces", action="store_true",
                        help="also print the DSP model's leading-foot force beside the plant's")
    parser.add_argument("--samples", action="store_true",
                        help="also print every sample's error (every phase)")
    parser.add_argument("--dsp-predictor", choices=("extrapolated", "euler"),
                        help="step the free-foot DSP model this way (default: the walk's)")
    parser.add_argument("--dsp-substeps", type=int, default=1,
                        help="substeps of the DSP predictor per sample (default 1)")
    args = parser.parse_args()
    if args.dsp_substeps < 1:
        parser.error("--dsp-substeps must be >= 1")
    warnings.filterwarnings("ignore", category=DeprecationWarning)
    print(f"{'phase':<8}{'samples':>8}{'mean vx':>9}{'mean vz':>9}{'rms vx':>9}{'rms vz':>9}"
          "   (predicted - plant, m/s per 1/120 s sample)")
    rows = mismatch(args.result, args.trial, args.dsp_predictor, args.dsp_substeps)
    for row in rows:
        print(f"{row['kind']} {row['step']:<4}{row['samples']:8d}"
              + "".join(f"{v:9.4f}" for v in (*row["mean"], *row["rms"])))
    if args.samples:
        for row in rows:
            print(f"\n{row['kind']} {row['step']}: predicted - plant COM velocity, m/s  "
                  "(t s, x, z)")
            for t, ex, ez in row["errors"]:
                print(f"  {t:7.3f} {ex:+8.4f} {ez:+8.4f}")
    if args.forces:
        for row in rows:
            if "forces" not in row:
                continue
            print(f"\ndsp {row['step']}: leading-foot force, N  (t s, model lambda_x, "
                  "lambda_z | plant F_x, F_z)")
            for t, lx, lz, fx, fz in row["forces"]:
                print(f"  {t:7.3f} {lx:8.0f} {lz:8.0f} | {fx:8.0f} {fz:8.0f}")


if __name__ == "__main__":
    main()
