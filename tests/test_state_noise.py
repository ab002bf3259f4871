"""Noise on what the controller measures (``--state-noise``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pygait.cli import main
from pygait.control.run import WalkRun
from pygait.control.state_noise import StateNoise, parse_state_noise, rotational_coordinates
from pygait.core.errors import InputError
from pygait.model import HumanModel, default_subject
from pygait.plant.dynamics import Plant
from pygait.plant.integrator import Simulator
from pygait.plant.parameters import walking_default
from pygait.sim.result import ARRAY_FIELDS

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _angles(human: HumanModel) -> np.ndarray:
    return np.array([human.index(name) for name in rotational_coordinates()])


def test_the_errors_have_the_stated_spread_on_the_angles_only():
    human = HumanModel(default_subject())
    sampler = StateNoise(0.5, seed=3).sampler(_angles(human), stride_period=1.2)
    draws = [sampler.draw(9) for _ in range(4000)]
    dq = np.array([d[0] for d in draws])
    dv = np.array([d[1] for d in draws])
    translations = [human.index("pelvis_tx"), human.index("pelvis_ty")]
    assert np.all(dq[:, translations] == 0.0) and np.all(dv[:, translations] == 0.0)
    angles = _angles(human)
    sigma = math.radians(0.5)
    np.testing.assert_allclose(dq[:, angles].std(axis=0), sigma, rtol=0.06)
    np.testing.assert_allclose(dv[:, angles].std(axis=0), sigma * 2 * math.pi / 1.2,
                               rtol=0.06)
    assert abs(np.corrcoef(dq[:, angles[0]], dq[:, angles[1]])[0, 1]) < 0.06
    # a seed names one sequence
    again = StateNoise(0.5, seed=3).sampler(angles, 1.2).draw(9)
    np.testing.assert_array_equal(again[0], draws[0][0])
    other = StateNoise(0.5, seed=4).sampler(angles, 1.2).draw(9)
    assert not np.array_equal(other[0], draws[0][0])


def test_without_noise_the_controller_measures_the_plant_state():
    human = HumanModel(default_subject())
    sim = Simulator(Plant(human, walking_default()))
    state = sim.initial_state(human.standing_configuration(), np.zeros(9))
    quiet = WalkRun(human, sim, state, lambda s: None, None, 1.0)

    def law(t, q, v):
        return np.zeros(6)
    assert quiet.measured() is state and quiet.sensed(law) is law


@pytest.mark.parametrize("text, message", [
    ("x", "DEG\\[:SEED\\]"), ("0.5:a", "DEG\\[:SEED\\]"), ("-0.5", ">= 0 deg"),
    ("nan", ">= 0 deg"), ("0.5:-2", "seed must be")])
def test_malformed_noises_are_input_errors(text, message):
    with pytest.raises(InputError, match=message):
        parse_state_noise(text)


def test_a_noise_reads_back_its_plain_form():
    noise = StateNoise(0.5, 3)
    assert StateNoise.from_dict(noise.to_dict()) == noise
    assert StateNoise.from_dict({"deg": 1}) == StateNoise(1, 0)
    with pytest.raises(InputError, match="takes 'deg' and 'seed'"):
        StateNoise.from_dict({"deg": 0.5, "sead": 2})


def test_a_bad_noise_exits_2_with_one_line(capsys):
    assert main(["walk", "--steps", "1", "--quiet", "--state-noise", "0.5:x"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--state-noise takes DEG[:SEED]" in err and len(err.splitlines()) == 1


def test_zero_noise_walks_the_noiseless_walk_and_a_noise_is_recorded(tmp_path):
    """Zero errors leave every sample as it was, bit for bit; a noisy walk records the
    noise it walked with and differs."""
    from pygait.sim.walker import Walker
    from pygait.studies.walk import prepare

    setup = prepare(None)
    walker = Walker(setup.subject, setup.params)
    plain = walker.walk(setup.q0, setup.v0, setup.plan, steps=1)
    zero = walker.walk(setup.q0, setup.v0, setup.plan, steps=1,
                       state_noise=StateNoise(0.0, 7))
    for field in ARRAY_FIELDS:
        if field != "solve_ms":
            assert np.array_equal(getattr(plain, field), getattr(zero, field),
                                  equal_nan=True), field
    assert zero.summary["state_noise"] == {"deg": 0.0, "seed": 7}
    main(["walk", "--steps", "1", "--quiet", "--state-noise", "0.5:2",
          "--json", str(tmp_path / "w.json")])
    payload = json.loads((tmp_path / "w.json").read_text())
    assert payload["state_noise"] == {"deg": 0.5, "seed": 2}
    # the estimate's predictions are timed apart from the rest
    assert payload["time_split_s"]["estimator"] > 0.0
    assert plain.summary["time_split_s"]["estimator"] == 0.0
    assert len(payload["steps"]) == 1
    achieved = payload["steps"][0]["step_length"]["achieved"]
    assert achieved != plain.summary["steps"][0]["step_length"]["achieved"]
