"""The subject model: URDF generation, Pinocchio model, committed URDFs, `pygait model`."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pygait.core.coordinates import COORDINATES
from pygait.core.errors import SubjectError
from pygait.model import HumanModel, default_subject
from pygait.subject.anthropometry import Subject
from pygait.urdf import plant_urdf

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))


def test_default_model_layout_and_mass():
    human = HumanModel.from_subject()
    assert human.model.nq == 9 and human.model.nv == 9
    assert abs(human.total_mass - 72.6) < 1e-9 * 72.6
    # every coordinate has its own slot, and the permutation round-trips
    values = np.arange(9.0)
    assert np.array_equal(human.to_coordinates(human.from_coordinates(values)), values)
    assert sorted(human.index(n) for n in COORDINATES) == list(range(9))


def test_subject01_model(shared_data):
    from pygait.data import Trial
    from pygait.subject.from_trial import subject_from_trial

    trial = Trial.load(shared_data / "gait10dof18musc-subject01")
    human = HumanModel(subject_from_trial(trial))
    assert human.model.nq == 9 and human.model.nv == 9
    assert abs(human.total_mass - 72.6) <= 1e-9 * 72.6


def test_joint_signs_are_clinical():
    """Hip flexion moves the knee forward, knee flexion the ankle backward, dorsiflexion the
    toe up."""
    human = HumanModel.from_subject()
    q = human.standing_configuration()
    knee0 = human.frame_position(q, "shank_r")
    ankle0 = human.frame_position(q, "foot_r")
    toe0 = human.frame_position(q, "toe_r")
    q1 = q.copy()
    q1[human.index("hip_flexion_r")] = 0.3
    assert human.frame_position(q1, "shank_r")[0] > knee0[0] + 0.05
    q2 = q.copy()
    q2[human.index("knee_angle_r")] = 0.3
    assert human.frame_position(q2, "foot_r")[0] < ankle0[0] - 0.05
    q3 = q.copy()
    q3[human.index("ankle_angle_r")] = 0.2
    assert human.frame_position(q3, "toe_r")[2] > toe0[2] + 0.02


def test_standing_soles_on_ground():
    human = HumanModel.from_subject()
    points = human.contact_positions(human.standing_configuration())
    assert np.allclose(points[:, 2], 0.0, atol=1e-12)


def test_committed_default_urdf_regenerates():
    from regenerate_urdf import generated

    assert (ROOT / "urdf" / "pygait_default.urdf").read_text() == \
        generated()["pygait_default.urdf"]


def test_committed_subject01_urdf_regenerates(shared_data, monkeypatch):
    from regenerate_urdf import generated

    monkeypatch.setenv("PYGAIT_DATA", str(shared_data))
    texts = generated()
    assert (ROOT / "urdf" / "subject01.urdf").read_text() == texts["subject01.urdf"]
    model = pin.buildModelFromUrdf(str(ROOT / "urdf" / "subject01.urdf"))
    assert abs(sum(i.mass for i in model.inertias) - 72.6) <= 1e-9 * 72.6


def test_winter_fractions_and_validation():
    s = Subject.winter(80.0, 1.75)
    assert s.hat.mass + 2 * (s.thigh.mass + s.shank.mass + s.foot.mass) == pytest.approx(80.0)
    assert s.leg_length == pytest.approx(0.530 * 1.75)
    for mass, height in [(-1, 1.8), (0, 1.8), (70, 0.3), (70, 3.0), (float("nan"), 1.8),
                         (70, float("nan"))]:
        with pytest.raises(SubjectError):
            Subject.winter(mass, height)


def test_urdf_is_valid_xml_with_contact_frames():
    text = plant_urdf(default_subject())
    model = pin.buildModelFromXML(text)
    for name in ("heel_r", "toe_r", "heel_l", "toe_l"):
        assert model.existFrame(name)


def _pygait(*args):
    return subprocess.run([sys.executable, "-m", "pygait.cli", *args], capture_output=True,
                          text=True)


def test_cli_model_json(tmp_path):
    out = tmp_path / "w.urdf"
    res = _pygait("model", "--mass", "70", "--height", "1.7", "--out", str(out), "--json",
                  str(tmp_path / "m.json"))
    assert res.returncode == 0, res.stderr
    payload = json.loads((tmp_path / "m.json").read_text())
    assert payload["mass"] == 70 and payload["height"] == 1.7
    assert set(payload["segments"]) == {"hat", "thigh", "shank", "foot"}
    jsonschema = pytest.importorskip("jsonschema")
    schema = ROOT.parent / "shared" / "contract" / "model.schema.json"
    if schema.exists():
        jsonschema.validate(payload, json.loads(schema.read_text()))
    assert pin.buildModelFromUrdf(str(out)).nq == 9


@pytest.mark.parametrize("args, needle", [
    (["--mass", "-5", "--height", "1.8"], "mass"),
    (["--mass", "nan", "--height", "1.8"], "mass"),
    (["--mass", "70"], "--height"),
    (["--trial", "/nonexistent/trial"], "not found"),
    (["--osim", "/nonexistent/x.osim"], "x.osim"),
])
def test_cli_model_bad_input(tmp_path, args, needle):
    out = tmp_path / "w.urdf"
    res = _pygait("model", *args, "--out", str(out))
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], res.stderr
    assert "Traceback" not in res.stderr
    assert not out.exists()
