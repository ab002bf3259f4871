"""``pygait export``: a walk in OpenSim's names, units and signs, read back by OpenSim.

The walks are the pinned two-step walks of ``tests/data/golden`` (the embedded default
walker and subject01), so no walk is computed here.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pygait.cli import main
from pygait.core.coordinates import COORDINATES, TRANSLATIONS
from pygait.data import Trial
from pygait.model import ACTUATED_JOINTS, FOOT_POINTS
from pygait.sim.export import export_walk, opensim_names
from pygait.sim.result import ARRAY_FIELDS, WalkResult

GOLDEN = Path(__file__).resolve().parent / "data" / "golden"
S01 = "gait10dof18musc-subject01"
KNEE_RANGE = "<range>-2.0943950999999998 0.17453293</range>"


def golden(name: str) -> WalkResult:
    """A pinned walk as a WalkResult (its arrays; no metadata)."""
    with np.load(GOLDEN / f"{name}.npz") as npz:
        arrays = {k: npz[k] for k in ARRAY_FIELDS if k in npz.files}
    arrays.setdefault("solve_ms", np.zeros(len(arrays["solve_ok"])))
    return WalkResult(**arrays, urdf="")


@pytest.fixture(scope="module")
def walk(tmp_path_factory) -> tuple[WalkResult, Path]:
    result = golden("default_2steps")
    path = tmp_path_factory.mktemp("export") / "walk.npz"
    result.save(path)
    return result, path


@pytest.fixture(scope="module")
def positive_knee_model(shared_data: Path, tmp_path_factory) -> Path:
    """subject01's model with Rajagopal's knee convention (0 to 120 deg: flexion positive)."""
    text = (shared_data / S01 / "subject01.osim").read_text()
    assert text.count(KNEE_RANGE) == 2
    path = tmp_path_factory.mktemp("model") / "positive_knee.osim"
    path.write_text(text.replace(KNEE_RANGE, "<range>0 2.0943950999999998</range>"))
    return path


def _expected_opensim(result: WalkResult, knee_sign: float) -> dict[str, np.ndarray]:
    """pygait's coordinates converted by hand: radians and metres, OpenSim signs."""
    out = {}
    for j, c in enumerate(COORDINATES):
        sign = knee_sign if c.startswith("knee_angle") else 1.0
        out[c] = sign * result.q[:, j]
    return out


def test_coordinates_round_trip_through_opensim(walk, opensim, tmp_path: Path) -> None:
    result, path = walk
    mot = tmp_path / "walk.mot"
    assert main(["export", str(path), "--mot", str(mot)]) == 0
    table = opensim.TimeSeriesTable(str(mot))
    assert table.getTableMetaDataAsString("inDegrees") == "yes"
    assert list(table.getColumnLabels()) == list(COORDINATES)
    assert table.getNumRows() == len(result.time) == 171
    time = np.array(table.getIndependentColumn())
    np.testing.assert_allclose(time, result.time, atol=1e-12)
    expected = _expected_opensim(result, knee_sign=-1.0)  # gait10dof18musc: flexion negative
    for c in COORDINATES:
        values = table.getDependentColumn(c).to_numpy()
        got = values if c in TRANSLATIONS else np.radians(values)
        np.testing.assert_allclose(got, expected[c], rtol=0, atol=1e-6, err_msg=c)
    # a flexed knee is negative in the file (pygait's knee flexion is positive)
    k = COORDINATES.index("knee_angle_r")
    i = int(np.argmax(result.q[:, k]))
    assert result.q[i, k] > math.radians(30)
    assert table.getDependentColumn("knee_angle_r").to_numpy()[i] == pytest.approx(
        -math.degrees(result.q[i, k]), abs=1e-9)
    storage = opensim.Storage(str(mot))
    assert storage.isInDegrees() and storage.getSize() == 171


def test_model_with_a_positive_knee(walk, opensim, positive_knee_model: Path,
                                    tmp_path: Path, capsys) -> None:
    result, path = walk
    mot, sto = tmp_path / "walk.mot", tmp_path / "walk_moments.sto"
    assert main(["export", str(path), "--mot", str(mot), "--moments", str(sto),
                 "--model", str(positive_knee_model)]) == 0
    assert "knee sign: knee_angle_r range 0 to 120 deg: flexion positive" in capsys.readouterr().out
    table = opensim.TimeSeriesTable(str(mot))
    expected = _expected_opensim(result, knee_sign=1.0)
    for c in COORDINATES:
        values = table.getDependentColumn(c).to_numpy()
        got = values if c in TRANSLATIONS else np.radians(values)
        np.testing.assert_allclose(got, expected[c], rtol=0, atol=1e-6, err_msg=c)
    # the moments follow their coordinate's sign: the knee's is pygait's here
    moments = opensim.TimeSeriesTable(str(sto))
    net = result.tau + result.tau_passive
    for c in ACTUATED_JOINTS:
        np.testing.assert_allclose(moments.getDependentColumn(f"{c}_moment").to_numpy(),
                                   net[:, ACTUATED_JOINTS.index(c)], atol=1e-9)


def test_rajagopal_model_knee_positive(walk, opensim, shared_data: Path, tmp_path: Path
                                       ) -> None:
    # Rajagopal et al. 2016's generic model (shared/models): knee_angle_r 0-120 deg
    model = shared_data.parent / "models" / "Rajagopal2016.osim"
    if not model.is_file():
        pytest.skip(f"not found: {model}")
    result, path = walk
    mot = tmp_path / "walk.mot"
    names = opensim_names(model)
    assert names.signs["knee_angle_r"] == names.signs["knee_angle_l"] == 1.0
    assert names.feet == {"right": "calcn_r", "left": "calcn_l"}
    assert main(["export", str(path), "--mot", str(mot), "--model", str(model)]) == 0
    table = opensim.TimeSeriesTable(str(mot))
    expected = _expected_opensim(result, knee_sign=1.0)
    for c in COORDINATES:
        values = table.getDependentColumn(c).to_numpy()
        got = values if c in TRANSLATIONS else np.radians(values)
        np.testing.assert_allclose(got, expected[c], rtol=0, atol=1e-6, err_msg=c)
    assert table.getDependentColumn("knee_angle_r").to_numpy().max() > 30.0  # flexed: +


def test_moments_and_grf_through_opensim(walk, opensim, tmp_path: Path) -> None:
    result, path = walk
    sto, grf = tmp_path / "m.sto", tmp_path / "grf.mot"
    assert main(["export", str(path), "--moments", str(sto), "--grf", str(grf)]) == 0
    moments = opensim.TimeSeriesTable(str(sto))
    labels = list(moments.getColumnLabels())
    assert labels[:3] == ["pelvis_tx_force", "pelvis_ty_force", "pelvis_tilt_moment"]
    assert labels[3:] == [f"{c}_moment" for c in ACTUATED_JOINTS]
    net = result.tau + result.tau_passive
    for c in ACTUATED_JOINTS:
        sign = -1.0 if c.startswith("knee") else 1.0
        np.testing.assert_allclose(moments.getDependentColumn(f"{c}_moment").to_numpy(),
                                   sign * net[:, ACTUATED_JOINTS.index(c)], atol=1e-9)
    # the ground reactions: OpenSim reads the ExternalLoads and its data file
    loads = opensim.ExternalLoads(str(grf.with_suffix(".xml")), True)
    assert loads.getDataFileName() == "grf.mot"
    forces = {loads.get(i).getName(): loads.get(i) for i in range(loads.getSize())}
    assert forces["right"].getAppliedToBodyName() == "calcn_r"
    assert forces["left"].getForceIdentifier() == "1_ground_force_v"
    table = opensim.TimeSeriesTable(str(grf))
    for side, pre in (("right", "ground_force_"), ("left", "1_ground_force_")):
        idx = list(FOOT_POINTS[side])
        fx, fz = result.grf[:, idx, 0].sum(axis=1), result.grf[:, idx, 1].sum(axis=1)
        col = {s: table.getDependentColumn(pre + s).to_numpy()
               for s in ("vx", "vy", "vz", "px", "py", "pz")}
        np.testing.assert_allclose(col["vx"], fx, atol=1e-9)
        np.testing.assert_allclose(col["vy"], fz, atol=1e-9)  # OpenSim's y is up
        assert np.all(col["vz"] == 0) and np.all(col["py"] == 0)
        # the centre of pressure: no sagittal moment of the heel and toe forces about it
        loaded = fz > 1.0
        assert loaded.sum() > 40
        x, z = result.points[:, idx, 0], result.points[:, idx, 2]
        moment = (z * result.grf[:, idx, 0] - (x - col["px"][:, None]) * result.grf[:, idx, 1])
        np.testing.assert_allclose(moment.sum(axis=1)[loaded], 0.0, atol=1e-6)
        heel, toe = x[:, 0], x[:, 1]
        inside = (col["px"][loaded] >= np.minimum(heel, toe)[loaded] - 0.01) & (
            col["px"][loaded] <= np.maximum(heel, toe)[loaded] + 0.01)
        assert inside.all()
        # right foot on the right: OpenSim z points right
        lateral = -result.points[:, idx[0], 1]
        np.testing.assert_allclose(col["pz"], lateral, atol=1e-9)
        assert (col["pz"] > 0).all() if side == "right" else (col["pz"] < 0).all()


def test_exported_files_load_as_a_pygait_trial(walk, tmp_path: Path) -> None:
    # the three files and the XML's prefixes make a trial pygait reads back exactly
    result, _ = walk
    export_walk(result, mot=tmp_path / "walk.mot", moments=tmp_path / "walk.sto",
                grf=tmp_path / "walk_grf.mot")
    (tmp_path / "trial.toml").write_text(
        'name = "exported"\nmass = 72.6\nheight = 1.8034\nkinematics = "walk.mot"\n'
        'moments = "walk.sto"\ngrf = "walk_grf.mot"\ntreadmill_speed = 0\n'
        '[grf_columns]\nright = "ground_force_"\nleft = "1_ground_force_"\n'
        '[coordinates]\nknee_angle_r = "-knee_angle_r"\nknee_angle_l = "-knee_angle_l"\n')
    trial = Trial.load(tmp_path)
    np.testing.assert_allclose(trial.coordinates, result.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(trial.moments[:, 3:], result.tau + result.tau_passive,
                               atol=1e-12)
    np.testing.assert_array_equal(trial.moments[:, :3], 0.0)
    fz = result.grf[:, list(FOOT_POINTS["left"]), 1].sum(axis=1)
    np.testing.assert_allclose(trial.grf["left"].force[:, 2], fz, atol=1e-12)


def test_motion_plays_on_the_subjects_model(shared_data: Path, opensim, tmp_path: Path) -> None:
    # subject01's pinned walk on subject01's OpenSim model: OpenSim's forward kinematics of
    # the exported coordinates puts the calcanei where the plant's heels were (the plant's
    # heel is the calcaneus origin; gait10dof18musc's knee also translates the tibia a
    # little with the angle, which the plant's hinge does not)
    result = golden("subject01_2steps")
    model_path = shared_data / S01 / "subject01.osim"
    mot = tmp_path / "s01.mot"
    export_walk(result, mot=mot, model=model_path)
    model = opensim.Model(str(model_path))
    state = model.initSystem()
    table = opensim.TimeSeriesTable(str(mot))
    coords = model.getCoordinateSet()
    errors, knees = [], []
    for i in range(0, table.getNumRows(), 5):
        row = table.getRowAtIndex(i).to_numpy()
        for name, value in zip(table.getColumnLabels(), row, strict=True):
            c = coords.get(name)
            c.setValue(state, value if name in TRANSLATIONS else math.radians(value), False)
        model.realizePosition(state)
        for side, point in (("r", 0), ("l", 2)):
            p = model.getBodySet().get(f"calcn_{side}").getPositionInGround(state).to_numpy()
            heel = result.points[i, point]
            errors.append(max(abs(p[0] - heel[0]), abs(p[1] - heel[2])))  # OpenSim y = z
            knees.append(math.degrees(result.q[i, COORDINATES.index(f"knee_angle_{side}")]))
    errors, knees = np.array(errors), np.array(knees)
    assert errors.size == 66  # 33 frames, two heels
    straight = np.abs(knees) < 5.0
    assert straight.sum() >= 10 and knees.max() > 60.0
    assert errors[straight].max() < 1e-3  # m: the same leg where the knee is straight
    assert errors.max() < 0.015  # 14 mm at 65 deg of knee flexion


def test_export_bad_inputs(walk, tmp_path: Path, capsys, shared_data: Path) -> None:
    _, path = walk

    def one_line(argv: list[str]) -> str:
        assert main(argv) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1
        return lines[0]

    assert one_line(["export", str(path)]).endswith(
        "nothing to export: give --mot, --moments and/or --grf")
    assert "result file not found" in one_line(["export", str(tmp_path / "no.npz"), "--mot",
                                               str(tmp_path / "a.mot")])
    assert "output folder does not exist" in one_line(
        ["export", str(path), "--mot", str(tmp_path / "no" / "a.mot")])
    assert "the GRF file is a .mot" in one_line(["export", str(path), "--grf",
                                                 str(tmp_path / "a.xml")])
    # a model without pygait's coordinates: named, and nothing written
    text = (shared_data / S01 / "subject01.osim").read_text()
    odd = tmp_path / "odd.osim"
    odd.write_text(text.replace('"hip_flexion_r"', '"hip_r"').replace(
        ">hip_flexion_r<", ">hip_r<"))
    line = one_line(["export", str(path), "--mot", str(tmp_path / "a.mot"), "--model",
                     str(odd)])
    assert "the model has no coordinate hip_flexion_r (its coordinates: pelvis_tilt" in line
    assert not (tmp_path / "a.mot").exists()
    assert opensim_names().signs["knee_angle_l"] == -1.0
