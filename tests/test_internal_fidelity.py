"""Internal models on subject01 (issue 4, "Show": fidelity).

The figures themselves: tools/internal_model_report.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from pygait.data import Trial
from pygait.internal import plant_to_ssp
from pygait.internal.fidelity import dsp_fidelity, ssp_fidelity
from pygait.model import HumanModel
from pygait.subject.osim_model import subject_from_osim


@pytest.fixture(scope="module")
def trial_setup(shared_data):
    trial = Trial.load(shared_data / "gait10dof18musc-subject01")
    subject = subject_from_osim(trial.model, height=trial.height)
    return trial, HumanModel(subject), *trial.first_ssp_dsp()


def test_ssp_predicts_step_length(trial_setup):
    """Driven by the measured moments, the SSP model's step length is within 3 % of the
    data's heel-to-heel distance (measured: +1.7 % at one semi-implicit step per sample)."""
    trial, human, ssp, _ = trial_setup
    f = ssp_fidelity(trial, human, ssp)
    assert f.steps == round(ssp.duration * 120)
    assert abs(f.initial_in_model - f.initial_data) < 0.01  # the state map at the start
    assert abs(f.error_pct) < 3.0, f


def test_ssp_map_of_measured_state_is_consistent(trial_setup):
    """The swing heel in the model equals the plant's heel relative to the stance ankle up
    to the stance-leg shortening of a bent knee (a few cm)."""
    trial, human, ssp, _ = trial_setup
    from pygait.internal import SSPModel

    model = SSPModel(human.subject, stance_side=ssp.stance_side)
    q, v = trial.state_at(0.5 * (ssp.start + ssp.end))
    q, v = human.from_coordinates(q), human.from_coordinates(v)
    st = plant_to_ssp(human, q, v, ssp.stance_side)
    heel = human.frame_position(q, "heel_r" if ssp.swing_side == "right" else "heel_l")
    p = np.array(model.point("swing_heel")(st.x)).ravel()
    assert np.abs(p - (heel - st.anchor)[[0, 2]]).max() < 0.05


def test_dsp_fidelity_runs_and_starts_at_the_data(trial_setup):
    """The DSP prediction starts at the data's COM velocity (rate map "com") and stays
    finite. Its end value is far from the data (tools/internal_model_report.py): the
    pinned flat trailing foot turns the push-off moment into a braking one."""
    trial, human, _, dsp = trial_setup
    f = dsp_fidelity(trial, human, dsp)
    assert f.initial_in_model == pytest.approx(f.initial_data, abs=1e-9)
    assert np.isfinite(f.predicted)
    assert f.data_in_model == pytest.approx(f.data, abs=1e-9)
