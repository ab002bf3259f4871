"""Data consistency of the subject model with the measured trial, and trial references."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import butter, filtfilt

from pygait.cli.model import subject_from_trial
from pygait.data import Trial
from pygait.data.references import com_trajectory, com_velocity_at, step_lengths
from pygait.model import HumanModel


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
