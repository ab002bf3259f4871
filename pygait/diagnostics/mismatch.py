"""One-sample model mismatch of a walk: each internal model's prediction against the plant.

For every recorded MPC sample of a saved walk, the plant state is mapped into the phase's
internal model as the walker maps it, the model predicts one sample ahead under the moments
the plant received, and its COM velocity is compared with the plant's next recorded state
mapped the same way. A mean error that stays positive sample after sample is a model that is
too optimistic about the speed the phase will end with. In a double support the model's
leading-foot force is reported beside the plant's ground force on that foot.
"""

from __future__ import annotations

import os

import numpy as np

from pygait.diagnostics.rebuild import walker_of_walk
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.dsp_contact import contact_parameters
from pygait.internal.state_maps import plant_to_dsp, plant_to_ssp
from pygait.model import foot_points, joint_values
from pygait.sim.result import WalkResult

__all__ = ["model_mismatch"]


def model_mismatch(result: WalkResult, trial: str | os.PathLike | None = None) -> list[dict]:
    """Per phase: ``kind``, ``step`` (1-based), ``samples``, ``mean`` and ``rms`` of
    ``predicted - plant`` COM velocity (x, z; m/s), and ``errors``: per sample ``(time,
    error x, error z)``; a double support also has ``forces``: per sample ``(time, model F_x,
    F_z, plant F_x, F_z)`` on the leading foot (N).

    ``trial``: the trial the walk was made from (its subject); ``None``: the embedded
    default walker.
    """
    walker = walker_of_walk(result, trial)
    human = walker.human
    rows = []
    for index, phase in enumerate(result.phases):
        samples = np.where(result.phase_index == index)[0]
        samples = samples[samples + 1 < len(result.time)]
        if samples.size == 0:
            continue
        if phase["kind"] == "ssp":
            model = walker.single_support(phase["stance_side"]).model
            step = model.predictor()

            def mapped(i, model=model, stance=phase["stance_side"]):
                x = plant_to_ssp(human, human.from_coordinates(result.q[i]),
                                 human.from_coordinates(result.v[i]), stance, model).x
                return x, None, np.array(model.outputs(x)[4]).ravel()
        else:
            model = walker.double_support(phase["leading_side"]).model
            step = model.predictor()

            def mapped(i, model=model, leading=phase["leading_side"]):
                q = human.from_coordinates(result.q[i])
                x = plant_to_dsp(human, q, human.from_coordinates(result.v[i]), leading,
                                 model).x
                # the free-foot model's parameters are the plant's ground and anchors
                p = contact_parameters(human, q, result.anchors[i], leading)
                return x, p, np.array(model.outputs(x, p)[1]).ravel()
        # every sample mapped once: it starts one prediction and ends another
        states = {i: mapped(i) for i in np.union1d(samples, samples + 1)}
        errors, forces = [], []
        for i in samples:
            x, p, _ = states[i]
            u = joint_values(result.tau_command[i], model.plant_joints)
            if p is None:
                x_next = np.array(step(x, u, MPC_SAMPLE)).ravel()
                predicted = np.array(model.outputs(x_next)[4]).ravel()
            else:
                x_next, force = (np.array(v).ravel() for v in step(x, u, MPC_SAMPLE, p))
                predicted = np.array(model.outputs(x_next, p)[1]).ravel()
                plant = result.grf[i][foot_points(phase["leading_side"])].sum(axis=0)
                forces.append((float(result.time[i]), *force, *plant))
            errors.append(predicted - states[i + 1][2])
        errors = np.array(errors)
        row = {"kind": phase["kind"], "step": phase["step"] + 1,
               "samples": len(errors), "mean": errors.mean(axis=0),
               "rms": np.sqrt(np.mean(errors ** 2, axis=0)),
               "errors": np.column_stack([result.time[samples], errors])}
        if forces:
            row["forces"] = np.array(forces)
        rows.append(row)
    return rows
