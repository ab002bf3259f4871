"""The controller's estimate of the plant state from noisy measurements."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pygait.control.run import WalkRun
from pygait.control.state_estimate import MEASUREMENT_GAIN, StateEstimator
from pygait.control.state_noise import StateNoise, rotational_coordinates
from pygait.internal.common import MPC_SAMPLE
from pygait.model import ACTUATED_JOINTS, HumanModel, default_subject
from pygait.plant.dynamics import Plant
from pygait.plant.integrator import Simulator
from pygait.plant.mismatch import PlantMismatch
from pygait.plant.parameters import walking_default
from pygait.sim.walker import Walker

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _standing_run(deg: float, seed: int = 1) -> tuple[WalkRun, HumanModel, np.ndarray]:
    human = HumanModel(default_subject())
    walker = Walker(default_subject(), walking_default())
    angles = np.array([human.index(name) for name in rotational_coordinates()])
    noise = StateNoise(deg, seed).sampler(angles, stride_period=1.2)
    estimator = StateEstimator(noise, walker.nominal_plant, walker.plant, 1e-6)
    sim = Simulator(walker.plant)
    q0 = human.standing_configuration()
    run = WalkRun(human, sim, sim.initial_state(q0, np.zeros(9)), lambda s: None, None, 1.0,
                  estimator=estimator)
    return run, human, angles


def _hold(human: HumanModel, q0: np.ndarray):
    """A stiff PD law holding the joints at ``q0``'s angles."""
    joints = np.array([human.index(name) for name in ACTUATED_JOINTS])

    def law(t, q, v):
        return -800.0 * (q[joints] - q0[joints]) - 40.0 * v[joints]
    law.feedback_gains = (np.full(6, 800.0), np.full(6, 40.0))
    return law


def test_the_estimate_is_closer_to_the_plant_than_the_measurements_are():
    """On the controller's exact model the estimate's error is well below the
    measurements' (about sqrt(g / (2 - g)) of it), while the plant moves under a feedback
    law fed the estimate."""
    deg = 0.5
    run, human, angles = _standing_run(deg)
    law = _hold(human, run.state.q.copy())
    errors = []
    for _ in range(120):
        known = run.measured()
        errors.append(known.q[angles] - run.state.q[angles])
        run.advance(run.sensed(law))
    errors = np.array(errors[20:])  # after the first measurements' transient
    ratio = np.sqrt(np.mean(errors ** 2)) / math.radians(deg)
    expected = math.sqrt(MEASUREMENT_GAIN / (2.0 - MEASUREMENT_GAIN))
    assert ratio < 0.6
    assert ratio == pytest.approx(expected, rel=0.35)


def test_one_estimate_per_time_and_the_loops_are_fed_its_error():
    run, human, _ = _standing_run(1.0)
    first = run.measured()
    state = run.state
    assert not np.array_equal(first.q, state.q)
    assert run.measured() is first  # one measurement per time
    assert first.t == state.t and first.anchors is state.anchors
    law = _hold(human, state.q.copy())
    sensed = run.sensed(law)
    assert sensed.feedback_gains is law.feedback_gains
    np.testing.assert_array_equal(sensed(0.0, state.q, state.v), law(0.0, first.q, first.v))
    run.advance(sensed, MPC_SAMPLE)
    later = run.measured()
    assert later.t == run.state.t and later is not first


def test_the_estimate_predicts_with_the_nominal_subject_without_the_pushes():
    """The estimator's model of a mismatched plant is the nominal subject with the
    controller's parameters, a separate plant that the pushes on the plant do not reach."""
    subject = default_subject()
    walker = Walker(subject, walking_default(), plant_mismatch=PlantMismatch(0.05, 3))
    nominal = walker.nominal_plant(walker.plant)
    assert nominal is not walker.plant and nominal is walker.nominal_plant(walker.plant)
    assert nominal.model is not walker.plant.model
    assert nominal.params == walker.params
    plain = Plant(HumanModel(subject), walker.params)
    masses = [[inertia.mass for inertia in p.model.inertias] for p in (nominal, plain,
                                                                     walker.plant)]
    assert masses[0] == masses[1] != masses[2]


def test_where_the_model_diverges_the_estimate_is_the_measurement(monkeypatch):
    run, human, angles = _standing_run(0.5, seed=4)
    law = _hold(human, run.state.q.copy())
    run.measured()
    run.advance(run.sensed(law))

    def diverges(*args, **kwargs):
        raise FloatingPointError("overflow")
    monkeypatch.setattr(run.estimator.sim, "advance", diverges)
    replay = StateNoise(0.5, 4).sampler(angles, stride_period=1.2)
    replay.draw(9)  # the first measurement's errors
    dq, dv = replay.draw(9)
    known = run.measured()
    np.testing.assert_allclose(known.q, run.state.q + dq, rtol=0, atol=1e-15)
    np.testing.assert_allclose(known.v, run.state.v + dv, rtol=0, atol=1e-15)
