"""Data consistency of the subject model with the measured trial, and trial references."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, filtfilt

from pygait.data import Trial
from pygait.model import HumanModel
from pygait.sim.references import com_trajectory, com_velocity_at, step_lengths
from pygait.subject.from_trial import subject_from_trial


@pytest.fixture(scope="module")
def trial_and_model(shared_data):
    trial = Trial.load(shared_data / "gait10dof18musc-subject01")
    return trial, HumanModel(subject_from_trial(trial))


def com_acceleration_errors(trial, human):
    """COM acceleration of the model moved through the IK motion minus (GRF - m g) / m.

    The GRF is low-passed with the same 6 Hz Butterworth the kinematics get (zero phase), so
    both sides of the comparison have the same bandwidth. The first and last 0.1 s are left
    out (filter edge effects).
    """
    times = trial.time[(trial.time > trial.time[0] + 0.1) & (trial.time < trial.time[-1] - 0.1)]
    _, _, acc = com_trajectory(trial, human, times)
    right, left = trial.grf["right"], trial.grf["left"]
    force = right.force + left.force
    rate = 1.0 / np.mean(np.diff(right.time))
    b, a = butter(4, 6.0 / (0.5 * rate))
    force = filtfilt(b, a, force, axis=0)
    force = np.column_stack([np.interp(times, right.time, force[:, k]) for k in range(3)])
    expected = force / human.total_mass - np.array([0.0, 0.0, 9.81])
    return acc - expected


def test_com_acceleration_matches_grf(trial_and_model):
    """Catches mapping, sign and anthropometry errors at once (issue 2)."""
    trial, human = trial_and_model
    err = com_acceleration_errors(trial, human)
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert rms[0] < 1.5 and rms[2] < 1.5, f"RMS x {rms[0]:.3f}, z {rms[2]:.3f} m/s^2"


def test_step_lengths_and_com_velocity(trial_and_model):
    trial, human = trial_and_model
    steps = step_lengths(trial, human)
    assert [s.side for s in steps] == ["right", "left", "right", "left"]
    # heel-marker step lengths in the data's README: 0.650, 0.664, 0.665 m
    for s in steps:
        assert 0.62 < s.step_length < 0.70
    # over-ground COM velocity ~ treadmill speed 1.08 m/s on average over a stride
    t = np.linspace(0.62, 1.85, 60)
    mean_v = np.mean([com_velocity_at(trial, human, ti) for ti in t])
    assert mean_v == pytest.approx(1.08, abs=0.05)


def test_plan_knee_pattern_is_the_measured_stance_knee(trial_and_model):
    """With the measured prior the plan's habitual stance-knee pattern samples the measured
    stance knee over the first single support, from its start to its end; the predictive
    default carries no pattern."""
    from pygait.core.coordinates import COORDINATES
    from pygait.sim.plans import KNEE_PATTERN_POINTS, plan_from_trial

    trial, human = trial_and_model
    assert plan_from_trial(trial, human).knee_pattern == ()
    plan = plan_from_trial(trial, human, prior="measured")
    ssp = next(p for p in trial.phases() if p.kind == "ssp")
    column = COORDINATES.index(f"knee_angle_{ssp.stance_side[0]}")
    assert len(plan.knee_pattern) == KNEE_PATTERN_POINTS
    for fraction in (0.0, 0.5, 1.0):
        measured = trial.state_at(ssp.start + fraction * ssp.duration)[0][column]
        assert plan.knee_target(fraction) == pytest.approx(measured, abs=1e-9)
    # the mean of the pattern is the constant reference (subject01's is positive)
    assert np.mean(plan.knee_pattern) == pytest.approx(plan.knee_reference, abs=0.01)
