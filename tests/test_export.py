"""``pygait export``: a walk in OpenSim's names, units and signs, read back by OpenSim.

The walks are the pinned two-step walks of ``tests/data/golden`` (the embedded default
walker and subject01), so no walk is computed here.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import run_opensim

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


#: What OpenSim reads back of the exported files (run in a process of its own).
READ_BACK = """
def table(path):
    t = osim.TimeSeriesTable(path)
    meta = t.getTableMetaDataAsString("inDegrees") if t.hasTableMetaDataKey("inDegrees") else ""
    storage = osim.Storage(path)
    return {"labels": list(t.getColumnLabels()), "inDegrees": meta,
            "time": list(t.getIndependentColumn()),
            "columns": {c: t.getDependentColumn(c).to_numpy().tolist()
                        for c in t.getColumnLabels()},
            "storage": [storage.getSize(), bool(storage.isInDegrees())]}

out = {"tables": {name: table(path) for name, path in tables.items()}}
loads = osim.ExternalLoads(external_loads, True)
out["loads"] = {"datafile": loads.getDataFileName(),
                "forces": {loads.get(i).getName(): [loads.get(i).getAppliedToBodyName(),
                                                    loads.get(i).getForceIdentifier(),
                                                    loads.get(i).getPointIdentifier()]
                           for i in range(loads.getSize())}}
# the subject's model moved by the exported coordinates: where are its calcanei?
model = osim.Model(fk_model)
state = model.initSystem()
motion = osim.TimeSeriesTable(fk_motion)
heels = []
for i in range(0, motion.getNumRows(), 5):
    row = motion.getRowAtIndex(i).to_numpy()
    for name, value in zip(motion.getColumnLabels(), row):
        translation = name in ("pelvis_tx", "pelvis_ty")
        model.getCoordinateSet().get(name).setValue(
            state, value if translation else math.radians(value), False)
    model.realizePosition(state)
    heels.append([i] + [model.getBodySet().get(f"calcn_{s}").getPositionInGround(state)
                        .to_numpy().tolist() for s in ("r", "l")])
out["heels"] = heels
"""


@pytest.fixture(scope="module")
def exported(walk, positive_knee_model: Path, shared_data: Path, tmp_path_factory) -> dict:
    """The walks exported (``pygait export``) and what OpenSim reads of them."""
    result, path = walk
    d = tmp_path_factory.mktemp("exported")
    codes = {
        "default": main(["export", str(path), "--mot", str(d / "walk.mot"), "--moments",
                         str(d / "walk.sto"), "--grf", str(d / "walk_grf.mot")]),
        "positive": main(["export", str(path), "--mot", str(d / "pos.mot"), "--moments",
                          str(d / "pos.sto"), "--model", str(positive_knee_model)]),
    }
    tables = {"mot": d / "walk.mot", "sto": d / "walk.sto", "grf": d / "walk_grf.mot",
              "pos_mot": d / "pos.mot", "pos_sto": d / "pos.sto", "s01": d / "s01.mot"}
    rajagopal = shared_data.parent / "models" / "Rajagopal2016.osim"
    if rajagopal.is_file():
        codes["rajagopal"] = main(["export", str(path), "--mot", str(d / "raj.mot"),
                                   "--model", str(rajagopal)])
        tables["raj"] = d / "raj.mot"
    s01_model = shared_data / S01 / "subject01.osim"
    export_walk(golden("subject01_2steps"), mot=d / "s01.mot", model=s01_model)
    read = run_opensim(READ_BACK, tables={k: str(v) for k, v in tables.items()},
                       external_loads=str(d / "walk_grf.xml"), fk_model=str(s01_model),
                       fk_motion=str(d / "s01.mot"))
    return {"codes": codes, "rajagopal": rajagopal, **read}


def _check_coordinates(table: dict, result: WalkResult, knee_sign: float) -> None:
    expected = _expected_opensim(result, knee_sign)
    for c in COORDINATES:
        values = np.array(table["columns"][c])
        got = values if c in TRANSLATIONS else np.radians(values)
        np.testing.assert_allclose(got, expected[c], rtol=0, atol=1e-6, err_msg=c)


def test_coordinates_round_trip_through_opensim(walk, exported) -> None:
    result, _ = walk
    assert exported["codes"]["default"] == 0
    table = exported["tables"]["mot"]
    assert table["inDegrees"] == "yes"
    assert table["labels"] == list(COORDINATES)
    assert len(table["time"]) == len(result.time) == 158
    np.testing.assert_allclose(table["time"], result.time, atol=1e-12)
    _check_coordinates(table, result, knee_sign=-1.0)  # gait10dof18musc: flexion negative
    # a flexed knee is negative in the file (pygait's knee flexion is positive)
    k = COORDINATES.index("knee_angle_r")
    i = int(np.argmax(result.q[:, k]))
    assert result.q[i, k] > math.radians(30)
    assert table["columns"]["knee_angle_r"][i] == pytest.approx(
        -math.degrees(result.q[i, k]), abs=1e-9)
    assert table["storage"] == [158, True]


def test_model_with_a_positive_knee(walk, exported, positive_knee_model: Path) -> None:
    result, _ = walk
    assert exported["codes"]["positive"] == 0
    names = opensim_names(positive_knee_model)
    assert names.reasons[0] == "knee_angle_r range 0 to 120 deg: flexion positive"
    _check_coordinates(exported["tables"]["pos_mot"], result, knee_sign=1.0)
    # the moments follow their coordinate's sign: the knee's is pygait's here
    moments = exported["tables"]["pos_sto"]["columns"]
    net = result.tau + result.tau_passive
    for c in ACTUATED_JOINTS:
        np.testing.assert_allclose(moments[f"{c}_moment"], net[:, ACTUATED_JOINTS.index(c)],
                                   atol=1e-9)


def test_rajagopal_model_knee_positive(walk, exported) -> None:
    # Rajagopal et al. 2016's generic model (shared/models): knee_angle_r 0-120 deg
    if "raj" not in exported["tables"]:
        pytest.skip(f"not found: {exported['rajagopal']}")
    result, _ = walk
    assert exported["codes"]["rajagopal"] == 0
    names = opensim_names(exported["rajagopal"])
    assert names.signs["knee_angle_r"] == names.signs["knee_angle_l"] == 1.0
    assert names.feet == {"right": "calcn_r", "left": "calcn_l"}
    table = exported["tables"]["raj"]
    _check_coordinates(table, result, knee_sign=1.0)
    assert max(table["columns"]["knee_angle_r"]) > 30.0  # flexed: positive


def test_moments_and_grf_through_opensim(walk, exported) -> None:
    result, _ = walk
    moments = exported["tables"]["sto"]
    assert moments["inDegrees"] == "no" and moments["storage"] == [158, False]
    labels = moments["labels"]
    assert labels[:3] == ["pelvis_tx_force", "pelvis_ty_force", "pelvis_tilt_moment"]
    assert labels[3:] == [f"{c}_moment" for c in ACTUATED_JOINTS]
    net = result.tau + result.tau_passive
    for c in ACTUATED_JOINTS:
        sign = -1.0 if c.startswith("knee") else 1.0
        np.testing.assert_allclose(moments["columns"][f"{c}_moment"],
                                   sign * net[:, ACTUATED_JOINTS.index(c)], atol=1e-9)
    # the ground reactions: OpenSim reads the ExternalLoads and its data file
    loads = exported["loads"]
    assert loads["datafile"] == "walk_grf.mot"
    assert loads["forces"] == {"right": ["calcn_r", "ground_force_v", "ground_force_p"],
                               "left": ["calcn_l", "1_ground_force_v", "1_ground_force_p"]}
    table = exported["tables"]["grf"]["columns"]
    for side, pre in (("right", "ground_force_"), ("left", "1_ground_force_")):
        idx = list(FOOT_POINTS[side])
        fx, fz = result.grf[:, idx, 0].sum(axis=1), result.grf[:, idx, 1].sum(axis=1)
        col = {s: np.array(table[pre + s]) for s in ("vx", "vy", "vz", "px", "py", "pz")}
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
        np.testing.assert_allclose(col["pz"], -result.points[:, idx[0], 1], atol=1e-9)
        assert (col["pz"] > 0).all() if side == "right" else (col["pz"] < 0).all()


def test_motion_plays_on_the_subjects_model(exported) -> None:
    # subject01's pinned walk on subject01's OpenSim model: OpenSim's forward kinematics of
    # the exported coordinates puts the calcanei where the plant's heels were (the plant's
    # heel is the calcaneus origin; gait10dof18musc's knee also translates the tibia a
    # little with the angle, which the plant's hinge does not)
    result = golden("subject01_2steps")
    errors, knees = [], []
    for i, right, left in exported["heels"]:
        for side, point, p in (("r", 0, right), ("l", 2, left)):
            heel = result.points[i, point]
            errors.append(max(abs(p[0] - heel[0]), abs(p[1] - heel[2])))  # OpenSim y = z
            knees.append(math.degrees(result.q[i, COORDINATES.index(f"knee_angle_{side}")]))
    errors, knees = np.array(errors), np.array(knees)
    assert errors.size == 2 * math.ceil(len(result.time) / 5)  # every fifth frame, two heels
    # the walk's stance knee holds about 6 deg, its swing knee flexes to about 44 deg
    straight = np.abs(knees) < 7.0
    assert straight.sum() >= 10 and knees.max() > 40.0
    assert errors[straight].max() < 1e-3  # m: the same leg where the knee is nearly straight
    assert errors.max() < 0.015  # measured: 8 mm at 35-45 deg of knee flexion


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
