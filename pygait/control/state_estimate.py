"""The controller's estimate of the plant state from noisy measurements: a fixed-gain
observer on the controller's own model of the plant.

At every measurement the estimate is first predicted from the previous one: the
controller's plant model (the nominal subject, its passive parameters and ground contact)
is integrated under the moments the controller applied since, its PD loops fed the
predicted state. The prediction then moves the fraction :data:`MEASUREMENT_GAIN` of the way
to the measurement, on the measured angles and rates; the translations, which are measured
without error, and the contact anchors are taken as measured. A model-based prediction
follows the heel strikes' velocity jumps, which a filter of the measurements alone lags
through (``docs/decisions.md``). Pushes are not in the model: the estimate learns of them
through the measurements only.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from pygait.control.state_noise import NoiseSampler
from pygait.plant.dynamics import Plant
from pygait.plant.integrator import PlantState, Simulator

__all__ = ["StateEstimator", "MEASUREMENT_GAIN"]

#: The share of a measurement's difference from the prediction the estimate takes. With
#: white measurement errors and an exact prediction the estimate's error is
#: ``sqrt(g / (2 - g))`` of the measurement's (0.38 at 0.25), and a model error decays
#: by ``1 - g`` per measurement (to a tenth within eight MPC samples).
MEASUREMENT_GAIN = 0.25


class StateEstimator:
    """The estimate of a walk's plant state from its noisy measurements.

    Parameters
    ----------
    noise
        The measurement errors (one draw per measurement).
    nominal
        ``nominal(plant)``: the controller's model of the plant a phase integrates (the
        nominal subject's, whatever the plant's own segments).
    plant
        The plant the walk starts on.
    tolerance
        The prediction's integration tolerance (the plant simulator's).
    """

    def __init__(self, noise: NoiseSampler, nominal: Callable[[Plant], Plant], plant: Plant,
                 tolerance: float) -> None:
        self.noise = noise
        self.nominal = nominal
        self.sim = Simulator(nominal(plant), tolerance=tolerance)
        self.angles = noise.angles
        self._estimate: PlantState | None = None
        self._applied: list[tuple[Callable | np.ndarray, float]] = []

    def use_plant(self, plant: Plant) -> None:
        """Predict with the model of ``plant`` from now on (a phase's plant)."""
        self.sim.plant = self.nominal(plant)

    def applied(self, law: Callable | np.ndarray, duration: float) -> None:
        """The controller applied ``law`` (moments, or a feedback law of the state) for
        ``duration`` s since the last measurement."""
        self._applied.append((law, duration))

    def estimate(self, state: PlantState) -> PlantState:
        """The estimate at the plant's time ``state.t``, from a measurement of ``state``
        (one per time: a second call at the same time returns the same estimate)."""
        last = self._estimate
        if last is not None and last.t == state.t:
            return last
        dq, dv = self.noise.draw(len(state.v))
        q, v = state.q + dq, state.v + dv
        if self.noise.sigma > 0.0 and last is not None:
            predicted = self._predict(last)
            if predicted is not None and abs(predicted.t - state.t) < 1e-9:
                g, a = MEASUREMENT_GAIN, self.angles
                q[a] = predicted.q[a] + g * (q[a] - predicted.q[a])
                v[a] = predicted.v[a] + g * (v[a] - predicted.v[a])
        self._applied.clear()
        self._estimate = PlantState(state.t, q, v, state.anchors)
        return self._estimate

    def _predict(self, last: PlantState) -> PlantState | None:
        state = last
        try:
            for law, duration in self._applied:
                state = self.sim.advance(state, duration, law)
        except (FloatingPointError, ValueError):
            return None  # the model diverged: the measurement alone
        if not (np.all(np.isfinite(state.q)) and np.all(np.isfinite(state.v))):
            return None
        return state
