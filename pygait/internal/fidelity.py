"""Fidelity of the internal models on a measured trial (issue 4, "Show": fidelity).

Start from the measured state at the start of a phase, drive the internal model with the
measured (inverse-dynamics) moments of its joints, sampled at the MPC rate and held over
each sample, and compare the predicted end-point quantity with the data's:

* SSP: step length at the end of single support (heel strike of the swing foot). The data's
  step length is the heel-to-heel distance at heel strike (DESIGN.md); the model's is swing
  heel minus the flat stance foot's heel, so the data's value in the model's own definition
  (the measured end state mapped into the model) is reported too: it separates the
  definition and mapping error from the prediction error.
* DSP: horizontal whole-body COM velocity at the end of double support (toe off of the
  trailing foot), data from the plant model's COM of the measured state.

The ID moments are the *total* joint moments, so by default the internal model's passive
joint moments are switched off (adding them would count the joints' passive part twice);
``passive=True`` keeps them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pygait.core.coordinates import COORDINATES
from pygait.core.sides import LETTER
from pygait.data.trial import Phase, Trial
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.dsp import DSPModel
from pygait.internal.ssp import SSPModel
from pygait.internal.state_maps import plant_to_dsp, plant_to_ssp
from pygait.model import HumanModel

__all__ = ["PhaseFidelity", "ssp_fidelity", "dsp_fidelity"]


@dataclass(frozen=True)
class PhaseFidelity:
    """Predicted vs measured end-point quantity of one phase.

    Attributes
    ----------
    quantity : str
        ``"step_length"`` (m) or ``"com_velocity"`` (m/s).
    predicted : float
        The internal model's prediction at the end of the phase.
    data : float
        The data's value (heel-to-heel / plant-model COM velocity of the measured state).
    data_in_model : float
        The measured end state mapped into the internal model, its output there.
    initial_in_model, initial_data : float
        The same quantity at the start of the phase (model of the mapped state; data).
    steps : int
        Predictor calls (samples).
    dt : float
        Sample (s): the phase duration divided into whole samples near the MPC rate.
    """

    quantity: str
    predicted: float
    data: float
    data_in_model: float
    initial_in_model: float
    initial_data: float
    steps: int
    dt: float

    @property
    def error(self) -> float:
        """``predicted - data``."""
        return self.predicted - self.data

    @property
    def error_pct(self) -> float:
        """``100 (predicted - data) / data``."""
        return 100.0 * self.error / self.data


def _samples(phase: Phase) -> tuple[int, float]:
    n = max(1, round(phase.duration / MPC_SAMPLE))
    return n, phase.duration / n


def _moments(trial: Trial, t: float, names: tuple[str, ...]) -> np.ndarray:
    m = trial.moments_at(t)
    return np.array([m[COORDINATES.index(name)] for name in names])


def _plant_state(trial: Trial, human: HumanModel, t: float) -> tuple[np.ndarray, np.ndarray]:
    q, v = trial.state_at(t)
    return human.from_coordinates(q), human.from_coordinates(v)


def ssp_fidelity(trial: Trial, human: HumanModel, phase: Phase, model: SSPModel | None = None,
                 passive: bool = False, method: str = "semi-implicit", substeps: int = 1,
                 inputs: str = "measured") -> PhaseFidelity:
    """Predicted vs measured step length over the single support ``phase`` of ``trial``.

    ``inputs="zero"`` drives the model with no joint moments.
    """
    stance = phase.stance_side
    model = model or SSPModel(human.subject, stance_side=stance)
    if model.stance_side != stance:
        raise ValueError(f"model is for stance {model.stance_side}, phase has {stance}")
    if not passive:
        model = model.with_passive(model.passive.off())
    F = model.predictor(substeps=substeps, method=method)
    n, dt = _samples(phase)
    x = plant_to_ssp(human, *_plant_state(trial, human, phase.start), stance).x
    initial = float(model.outputs(x)[0])
    for k in range(n):
        u = _moments(trial, phase.start + k * dt, model.plant_joints)
        x = np.array(F(x, u if inputs == "measured" else 0 * u, dt)).ravel()
    predicted = float(model.outputs(x)[0])
    st, sw = LETTER[stance], LETTER[phase.swing_side]

    def heel_to_heel(t: float) -> float:
        q, _ = _plant_state(trial, human, t)
        return float(human.frame_position(q, f"heel_{sw}")[0]
                     - human.frame_position(q, f"heel_{st}")[0])

    end = plant_to_ssp(human, *_plant_state(trial, human, phase.end), stance).x
    return PhaseFidelity("step_length", predicted, heel_to_heel(phase.end),
                         float(model.outputs(end)[0]), initial, heel_to_heel(phase.start),
                         n, dt)


def dsp_fidelity(trial: Trial, human: HumanModel, phase: Phase, model: DSPModel | None = None,
                 passive: bool = False, method: str = "semi-implicit", substeps: int = 1,
                 velocity: str = "com", inputs: str = "measured") -> PhaseFidelity:
    """Predicted vs measured COM velocity (x) over the double support ``phase``.

    ``velocity`` is the rate map of :func:`~pygait.internal.state_maps.plant_to_dsp`;
    ``inputs="zero"`` drives the model with no joint moments (what the pinned five-bar does
    on its own), ``"measured"`` with the ID moments.
    """
    leading = phase.leading_side
    model = model or DSPModel(human.subject, leading_side=leading)
    if model.leading_side != leading:
        raise ValueError(f"model is for leading {model.leading_side}, phase has {leading}")
    if not passive:
        model = model.with_passive(model.passive.off())
    F = model.predictor(substeps=substeps, method=method)
    n, dt = _samples(phase)
    start = plant_to_dsp(human, *_plant_state(trial, human, phase.start), leading, model,
                         velocity)
    x, p = start.x, start.p
    initial = float(model.outputs(x, p)[1][0])
    for k in range(n):
        u = _moments(trial, phase.start + k * dt, model.plant_joints)
        x = np.array(F(x, u if inputs == "measured" else 0 * u, dt, p)[0]).ravel()
        if not np.all(np.isfinite(x)):
            return PhaseFidelity("com_velocity", math.nan, math.nan, math.nan, initial,
                                 math.nan, k, dt)
    predicted = float(model.outputs(x, p)[1][0])

    def com_velocity(t: float) -> float:
        return float(human.com(*_plant_state(trial, human, t))[1][0])

    end = plant_to_dsp(human, *_plant_state(trial, human, phase.end), leading, model)
    return PhaseFidelity("com_velocity", predicted, com_velocity(phase.end),
                         float(model.outputs(end.x, end.p)[1][0]), initial,
                         com_velocity(phase.start), n, dt)
