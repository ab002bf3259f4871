"""A plant that differs from the controller's model (``--plant-mismatch``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pygait.cli import main
from pygait.core.errors import InputError
from pygait.model import HumanModel, default_subject
from pygait.plant.mismatch import PlantMismatch, parse_mismatch
from pygait.plant.parameters import JOINTS, SIDES, table_2_3_load_dependent, walking_default
from pygait.sim.result import ARRAY_FIELDS

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _ratios(human: HumanModel, other: HumanModel) -> np.ndarray:
    """Per body: the other model's mass, COM offset and inertia over the first's."""
    out = []
    for a, b in zip(human.model.inertias[1:], other.model.inertias[1:], strict=True):
        if a.mass == 0.0:
            continue
        lever = np.flatnonzero(a.lever)
        out.append([b.mass / a.mass, *(b.lever[lever] / a.lever[lever]),
                    b.inertia[1, 1] / a.inertia[1, 1]])
    return np.array([r for row in out for r in row])


def test_each_segment_and_passive_parameter_is_scaled_within_the_fraction():
    human = HumanModel(default_subject())
    mismatch = PlantMismatch(0.05, seed=3)
    plant = HumanModel(human.subject, urdf=mismatch.urdf(human.urdf))
    ratios = _ratios(human, plant)
    assert np.all(np.abs(ratios - 1.0) <= 0.05 + 1e-12)
    assert np.std(ratios) > 0.01  # independent factors, not one
    # the kinematics the controller measures are the nominal ones
    q = human.standing_configuration()
    np.testing.assert_allclose(plant.contact_positions(q), human.contact_positions(q),
                               atol=1e-12)
    nominal = walking_default()
    scaled = mismatch.params(nominal)
    for joint in JOINTS:
        for side in SIDES:
            a, b = nominal.joint(joint, side), scaled.joint(joint, side)
            assert abs(b.stiffness / a.stiffness - 1.0) <= 0.05 + 1e-12
            assert abs(b.damping / a.damping - 1.0) <= 0.05 + 1e-12
    assert abs(scaled.heel.vertical_stiffness / nominal.heel.vertical_stiffness - 1) <= 0.05
    assert scaled.heel.friction == nominal.heel.friction
    # a seed names one plant
    assert mismatch.urdf(human.urdf) == PlantMismatch(0.05, seed=3).urdf(human.urdf)
    assert mismatch.urdf(human.urdf) != PlantMismatch(0.05, seed=4).urdf(human.urdf)
    with pytest.raises(InputError, match="follow the foot load"):
        mismatch.params(table_2_3_load_dependent())


@pytest.mark.parametrize("text, message", [
    ("x", "FRACTION"), ("0.05:a", "FRACTION"), ("1.2", "in \\[0, 1\\)"),
    ("-0.1", "in \\[0, 1\\)"), ("0.05:-1", "seed must be"), ("nan", "in \\[0, 1\\)")])
def test_malformed_mismatches_are_input_errors(text, message):
    with pytest.raises(InputError, match=message):
        parse_mismatch(text)


def test_a_mismatch_reads_back_its_plain_form():
    mismatch = PlantMismatch(0.05, 3)
    assert PlantMismatch.from_dict(mismatch.to_dict()) == mismatch
    assert PlantMismatch.from_dict({"fraction": 0.1}) == PlantMismatch(0.1, 0)
    with pytest.raises(InputError, match="takes 'fraction' and 'seed'"):
        PlantMismatch.from_dict({"fraction": 0.1, "sead": 2})


def test_a_bad_mismatch_exits_2_with_one_line(capsys):
    assert main(["walk", "--steps", "1", "--quiet", "--plant-mismatch", "0.05:x"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--plant-mismatch takes FRACTION[:SEED]" in err and len(err.splitlines()) == 1


def test_the_controller_keeps_the_nominal_model():
    from pygait.sim.walker import Walker

    nominal = Walker(default_subject())
    mismatched = Walker(default_subject(), plant_mismatch=PlantMismatch(0.05, 1))
    for stance in ("left", "right"):
        assert mismatched.single_support(stance).model.same_dynamics(
            nominal.single_support(stance).model)
        assert mismatched.double_support(stance).model.same_dynamics(
            nominal.double_support(stance).model)
    assert mismatched.plant_human.total_mass != pytest.approx(nominal.human.total_mass)
    assert mismatched.human.total_mass == nominal.human.total_mass


def test_no_mismatch_walks_the_nominal_walk_and_a_mismatch_is_recorded(tmp_path):
    """A zero fraction builds the nominal plant: the walk is the nominal one bit for bit;
    the walk JSON records the mismatch it walked with."""
    from pygait.sim.walker import Walker
    from pygait.studies.walk import prepare

    setup = prepare(None)
    plain = Walker(setup.subject, setup.params).walk(setup.q0, setup.v0, setup.plan, steps=1)
    zero = Walker(setup.subject, setup.params, plant_mismatch=PlantMismatch(0.0, 7)).walk(
        setup.q0, setup.v0, setup.plan, steps=1)
    for field in ARRAY_FIELDS:
        if field != "solve_ms":
            assert np.array_equal(getattr(plain, field), getattr(zero, field),
                                  equal_nan=True), field
    assert zero.summary["plant_mismatch"] == {"fraction": 0.0, "seed": 7}
    main(["walk", "--steps", "1", "--quiet", "--plant-mismatch", "0.05:2",
          "--json", str(tmp_path / "w.json")])
    payload = json.loads((tmp_path / "w.json").read_text())
    assert payload["plant_mismatch"] == {"fraction": 0.05, "seed": 2}
    assert len(payload["steps"]) == 1
