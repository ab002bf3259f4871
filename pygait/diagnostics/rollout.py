"""A single-support model stepped open loop through a phase beside the plant it predicts.

From the plant state at a sample of a saved walk's single support, the SSP internal model is
stepped open loop under the moments the plant received, sample after sample to the phase's
end; its COM velocity and swing-heel height are reported beside the plant's, mapped into the
model. :mod:`~pygait.diagnostics.mismatch` measures one sample ahead; this measures what a
whole plan sees.
"""

from __future__ import annotations

import os

import numpy as np

from pygait.core.errors import InputError
from pygait.diagnostics.rebuild import walker_of_walk
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.state_maps import plant_to_ssp
from pygait.model import joint_values
from pygait.sim.result import WalkResult

__all__ = ["ssp_rollout"]


def ssp_rollout(result: WalkResult, trial: str | os.PathLike | None = None, start: int = 20,
                phase: int = 0) -> list[dict]:
    """Per sample ahead (from 0): ``ahead``, ``time``, and ``model`` and ``plant``
    ``(com_velocity_x, heel_height)`` (m/s; m above the model's ground).

    Parameters
    ----------
    result
        The walk.
    trial
        The trial the walk was made from (``None``: the embedded default walker).
    start
        The first sample, counted from the phase's start.
    phase
        The single support, as an index into the walk's phases.

    Raises
    ------
    InputError
        ``phase`` is not a single support of the walk, or ``start`` is not in it.
    """
    if not 0 <= phase < len(result.phases) or result.phases[phase]["kind"] != "ssp":
        raise InputError(f"phase {phase} is not a single support of this walk")
    samples = np.nonzero(result.phase_index == phase)[0]
    if not 0 <= start < len(samples):
        raise InputError(f"start {start}: the phase has {len(samples)} samples")
    walker = walker_of_walk(result, trial)
    human = walker.human
    stance = result.phases[phase]["stance_side"]
    model = walker.single_support(stance).model
    step = model.predictor()

    def mapped(i):
        return plant_to_ssp(human, human.from_coordinates(result.q[i]),
                            human.from_coordinates(result.v[i]), stance, model).x

    def observed(x):
        _sl, heel, _toe, _com, vcom = (np.array(v).ravel() for v in model.outputs(x))
        return float(vcom[0]), float(heel[0])

    rows, x = [], mapped(samples[start])
    for k, i in enumerate(samples[start:]):
        if k:
            x = np.array(step(x, joint_values(result.tau_command[i - 1], model.plant_joints),
                              MPC_SAMPLE)).ravel()
        rows.append({"ahead": k, "time": float(result.time[i]), "model": observed(x),
                     "plant": observed(mapped(i))})
    return rows
