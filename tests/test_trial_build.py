"""``pygait trial build``: OpenSim's scaling, IK and ID on markers the test makes.

The subject is gait10dof18musc's subject01 model scaled by known factors (thighs and shanks
1.06, every other body 1.03) to 75 kg; its markers are computed by OpenSim's forward
kinematics at the default pose (the static trial) and along subject01's measured
coordinates over 0.3-1.5 s (the walk, 60 Hz), with subject01's ground reactions. The build
starts from the unscaled model, so it has to find the scale factors and the motion.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import require, run_opensim

from pygait.cli import main
from pygait.core.coordinates import COORDINATES
from pygait.data import Trial, read_table
from pygait.data.c3d import LOAD_THRESHOLD
from pygait.data.trc import Markers, read_trc, write_trc
from pygait.subject.trial_build import scale_measurements

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

S01 = "gait10dof18musc-subject01"
T0, T1 = 0.3, 1.5
FACTORS = {"femur": 1.06, "tibia": 1.06}  # every other body 1.03
#: Some markers carry their Plug-in Gait names in the C3D trial.
PIG = {"R.ASIS": "RASI", "L.ASIS": "LASI", "V.Sacral": "SACR", "R.Knee.Lat": "RKNE",
       "L.Heel": "LHEE", "R.Heel": "RHEE", "R.Ankle.Lat": "RANK"}


def factor(body: str) -> float:
    return next((f for k, f in FACTORS.items() if body.startswith(k)), 1.03)


#: The subject's markers by OpenSim's forward kinematics (run in a process of its own).
MAKE_MARKERS = """
from pygait.data.trc import Markers, write_trc

model = osim.Model(generic)
state = model.initSystem()
scales = osim.ScaleSet()
for i in range(model.getBodySet().getSize()):
    s = osim.Scale()
    s.setSegmentName(model.getBodySet().get(i).getName())
    f = factors[s.getSegmentName()]
    s.setScaleFactors(osim.Vec3(f, f, f))
    s.setApply(True)
    scales.cloneAndAppend(s)
model.scale(state, scales, True, 75.0)
state = model.initSystem()
markers = model.getMarkerSet()
names = [markers.get(i).getName() for i in range(markers.getSize())]

def now():
    model.realizePosition(state)
    return [markers.get(i).getLocationInGround(state).to_numpy() for i in range(len(names))]

static = np.repeat(np.array(now())[None], 10, axis=0)
write_trc(Markers(names, np.arange(10) / 60.0, static), folder + "/static.trc")
frames = []
for row in motion:
    for name, value in zip(columns, row):
        translation = name in ("pelvis_tx", "pelvis_ty")
        model.getCoordinateSet().get(name).setValue(
            state, value if translation else math.radians(value), False)
    frames.append(now())
write_trc(Markers(names, np.array(time), np.array(frames)), folder + "/walk.trc")
# and OpenSim's own reader of what pygait wrote
table = osim.TimeSeriesTableVec3(folder + "/walk.trc")
heel = table.getDependentColumn("R.Heel")
out = {"rows": table.getNumRows(), "columns": table.getNumColumns(),
       "units": table.getTableMetaDataAsString("Units"),
       "heel": [heel[i].to_numpy().tolist() for i in (0, 40, 72)]}
"""


@pytest.fixture(scope="module")
def synthetic(shared_data: Path, tmp_path_factory) -> dict:
    """The subject's static and walking markers (.trc) and the truth they come from."""
    folder = tmp_path_factory.mktemp("markers")
    generic = shared_data / S01 / "subject01.osim"
    ik = read_table(shared_data / S01 / "subject01_walk_IK.mot")
    rows = np.flatnonzero((ik.time >= T0 - 1e-9) & (ik.time <= T1 + 1e-9))
    bodies = ["pelvis", "femur_r", "tibia_r", "talus_r", "calcn_r", "toes_r", "femur_l",
              "tibia_l", "talus_l", "calcn_l", "toes_l", "torso"]
    opensim_read = run_opensim(MAKE_MARKERS, generic=str(generic), folder=str(folder),
                               factors={b: factor(b) for b in bodies},
                               columns=ik.columns[1:], motion=ik.data[rows, 1:].tolist(),
                               time=ik.time[rows].tolist())
    truth = {c: ik.column(c)[rows] for c in ik.columns[1:]}
    return {"folder": folder, "static": read_trc(folder / "static.trc"),
            "walk": read_trc(folder / "walk.trc"), "truth": truth, "opensim": opensim_read,
            "grf": shared_data / S01 / "subject01_walk_grf.mot",
            "xml": shared_data / S01 / "subject01_walk_grf.xml", "model": generic}


def _ik_error_deg(folder: Path, truth: dict) -> float:
    ik = read_table(folder / "walk_ik.mot")
    assert ik.time[0] == pytest.approx(T0) and ik.time[-1] == pytest.approx(T1)
    return max(float(np.abs(ik.column(c) - truth[c]).max()) for c in truth
               if c not in ("pelvis_tx", "pelvis_ty"))


def _scales(folder: Path) -> dict[str, float]:
    import xml.etree.ElementTree as ET

    root = ET.parse(folder / "scale_factors.xml").getroot()
    return {s.findtext("segment").strip(): float(s.findtext("scales").split()[0])
            for s in root.iter("Scale")}


def test_trc_round_trip_through_opensim(synthetic: dict) -> None:
    read = synthetic["opensim"]
    assert (read["rows"], read["columns"], read["units"]) == (73, 39, "m")
    walk = synthetic["walk"]
    assert walk.xyz.shape == (73, 39, 3)
    for k, i in enumerate((0, 40, 72)):
        np.testing.assert_allclose(read["heel"][k], walk.marker("R.Heel")[i], atol=1e-12)
    # pygait's reader gives back what it wrote, to the last bit
    path = synthetic["folder"] / "rewritten.trc"
    write_trc(walk, path)
    back = read_trc(path)
    np.testing.assert_array_equal(back.xyz, walk.xyz)
    np.testing.assert_array_equal(back.time, walk.time)


def test_build_from_trc(synthetic: dict, tmp_path: Path, capsys) -> None:
    out = tmp_path / "subject"
    code = main(["trial", "build", "--static", str(synthetic["folder"] / "static.trc"),
                 "--walk", str(synthetic["folder"] / "walk.trc"), "--grf",
                 str(synthetic["grf"]), "--external-loads", str(synthetic["xml"]), "--mass",
                 "75", "--model", str(synthetic["model"]), "--treadmill-speed", "1.08",
                 "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert "markers: 39 matched to the model's" in printed
    assert f"wrote {out / 'trial.toml'}" in printed
    # the scale factors found are the subject's (bodies without markers follow their
    # parent: the tali the tibiae's 1.06 where the subject's are 1.03)
    scales = _scales(out)
    for body in ("pelvis", "femur_r", "tibia_l", "calcn_r", "toes_l", "torso"):
        assert scales[body] == pytest.approx(factor(body), abs=1e-4), body
    assert scales["talus_r"] == pytest.approx(1.06, abs=1e-4)
    # inverse kinematics recovers the motion within 1 deg (0.27 deg measured)
    assert _ik_error_deg(out, synthetic["truth"]) < 1.0
    # the trial folder loads: mass, the scaled model, the knee convention, the ID moments
    doc = tomllib.loads((out / "trial.toml").read_text())
    assert doc["model"] == "subject01_scaled.osim" and doc["mass"] == 75.0
    assert doc["coordinates"]["knee_angle_r"] == "-knee_angle_r"
    trial = Trial.load(out)
    assert trial.time.size == 73 and trial.first_ssp_dsp()[0].stance_side == "right"
    # inverse dynamics of the same motion and forces on a heavier, longer model: the
    # moments follow subject01's, bigger
    ref = Trial.load(synthetic["model"].parent)
    rows = (ref.time >= T0 - 1e-9) & (ref.time <= T1 + 1e-9)
    hip = COORDINATES.index("hip_flexion_l")
    r = np.corrcoef(trial.moments[:, hip], ref.moments[rows, hip])[0, 1]
    assert r > 0.95
    # the model: 75 kg, its segments 3-6 % longer than subject01's
    from pygait.subject.osim_model import subject_from_osim

    built = subject_from_osim(out / "subject01_scaled.osim")
    generic = subject_from_osim(synthetic["model"])
    assert built.mass == pytest.approx(75.0)
    assert built.shank.length / generic.shank.length == pytest.approx(1.06, abs=1e-3)


def _write_c3d(markers: Markers, path: Path, rename: dict[str, str],
               grf: Path | None = None) -> None:
    """``markers`` (OpenSim axes, m) as a C3D in a z-up laboratory whose +y is the walking
    direction (mm), with one force plate per foot (a split-belt treadmill) from ``grf``; the
    left plate reports the force on the plate (the foot's reaction negated), as plates do."""
    ezc3d = require("ezc3d")
    from ezc3d import ezc3d as swig

    def to_lab(v: np.ndarray) -> np.ndarray:  # OpenSim (x fwd, y up, z right) -> lab
        return np.stack([v[..., 2], v[..., 0], v[..., 1]], axis=-1)

    c = ezc3d.c3d()
    rate = round(markers.rate)
    c["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(rename.get(n, n) for n in markers.names)
    lab = to_lab(markers.xyz) * 1000.0
    points = np.ones((4, len(markers.names), markers.time.size))
    points[:3] = np.transpose(lab, (2, 1, 0))
    c["data"]["points"] = points
    c["header"]["points"]["first_frame"] = round(markers.time[0] * rate)
    if grf is None:
        c["parameters"]["ANALOG"]["RATE"]["value"] = [rate]
        c["parameters"]["ANALOG"]["LABELS"]["value"] = ()
        c["data"]["analogs"] = np.zeros((1, 0, markers.time.size))
        c.write(str(path))
        return
    g = read_table(grf)
    ratio = 10  # 600 Hz
    start = int(np.argmin(np.abs(g.time - markers.time[0])))
    rows = slice(start, start + ratio * markers.time.size)
    channels = []
    plates = []
    for k, pre in enumerate(("ground_force_", "1_ground_force_")):
        F = to_lab(np.column_stack([g.column(pre + s)[rows] for s in ("vx", "vy", "vz")]))
        P = to_lab(np.column_stack([g.column(pre + s)[rows] for s in ("px", "py", "pz")]))
        centre = np.array([(-0.25 if k else 0.25), 0.6, 0.0])  # m: right belt, left belt
        P[:, 2] = 0.0
        M = np.cross((P - centre) * 1000.0, F)  # N mm about the plate's centre
        sign = -1.0 if k else 1.0
        channels += [sign * F, sign * M]
        plates.append(centre * 1000.0)
    c["parameters"]["ANALOG"]["RATE"]["value"] = [rate * ratio]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(f"ch{i}" for i in range(12))
    data = np.concatenate(channels, axis=1).T  # (12, k): Fx Fy Fz Mx My Mz per plate
    c["data"]["analogs"] = data[None]

    def add(name, value, integer=False):
        c.add_parameter("FORCE_PLATFORM", name, value)
        if integer:
            c["parameters"]["FORCE_PLATFORM"][name]["type"] = swig.INT

    add("USED", 2)
    add("TYPE", [2.0, 2.0], True)
    add("ZERO", [1.0, 0.0], True)
    square = np.array([[250, 250, 0], [-250, 250, 0], [-250, -250, 0], [250, -250, 0]], float)
    corners = np.stack([(centre + square).T for centre in plates], axis=2)  # (3, 4, 2)
    add("CORNERS", corners)
    add("ORIGIN", np.zeros((3, 2)))
    add("CHANNEL", np.arange(1.0, 13.0).reshape(2, 6).T, True)
    add("CAL_MATRIX", np.zeros((6, 6, 2)))
    c.write(str(path))


def test_build_from_c3d(synthetic: dict, tmp_path: Path, capsys) -> None:
    static, walk = tmp_path / "static.c3d", tmp_path / "walk.c3d"
    _write_c3d(synthetic["static"], static, PIG)
    _write_c3d(synthetic["walk"], walk, PIG, grf=synthetic["grf"])
    out = tmp_path / "subject"
    code = main(["trial", "build", "--static", str(static), "--walk", str(walk), "--mass",
                 "75", "--model", str(synthetic["model"]), "--treadmill-speed", "1.08",
                 "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    # Plug-in Gait names matched to the same landmarks of the model's marker set
    assert "RASI->R.ASIS" in printed and "LHEE->L.Heel" in printed and "39 matched" in printed
    assert "ground reactions: 2 force plates of walk.c3d -> walk_grf.mot" in printed
    # the lab's axes turned into OpenSim's: the same motion within 1 deg
    assert _ik_error_deg(out, synthetic["truth"]) < 1.0
    # one reaction per foot: each plate's force given to the foot above it
    got, ref = read_table(out / "walk_grf.mot"), read_table(synthetic["grf"])
    rows = [int(np.argmin(np.abs(ref.time - t))) for t in got.time]
    for pre in ("ground_force_", "1_ground_force_"):
        loaded = ref.column(pre + "vy")[rows] > LOAD_THRESHOLD  # below it: dropped, 0
        assert 200 < loaded.sum() < 700
        for s in ("vx", "vy", "vz", "px", "pz"):
            np.testing.assert_allclose(got.column(pre + s)[loaded],
                                       ref.column(pre + s)[rows][loaded], atol=1e-3)
            assert np.all(got.column(pre + s)[~loaded] == 0.0)
    assert Trial.load(out).first_ssp_dsp()[0].stance_side == "right"


def test_build_bad_inputs(synthetic: dict, tmp_path: Path, capsys) -> None:
    folder = synthetic["folder"]

    def one_line(argv: list[str]) -> str:
        assert main(["trial", "build", *argv]) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1, lines
        return lines[0]

    base = ["--static", str(folder / "static.trc"), "--mass", "75", "--model",
            str(synthetic["model"]), "--out", str(tmp_path / "o")]
    assert "--grf is needed with a .trc walk" in one_line(
        [*base, "--walk", str(folder / "walk.trc")])
    assert "--walk: expected a .trc or .c3d file" in one_line(
        [*base, "--walk", str(synthetic["grf"]), "--grf", str(synthetic["grf"])])
    # markers that match nothing of the model's
    odd = synthetic["walk"].renamed({n: f"M{i}" for i, n in enumerate(synthetic["walk"].names)})
    write_trc(odd, tmp_path / "odd.trc")
    line = one_line([*base, "--walk", str(tmp_path / "odd.trc"), "--grf",
                     str(synthetic["grf"])])
    assert line.endswith("give --markers") and "only 0 of the trials' markers match" in line


def test_scale_measurements_rule() -> None:
    parent = {"pelvis": "ground", "femur": "pelvis", "tibia": "femur", "talus": "tibia",
              "calcn": "talus"}
    bodies = list(parent)
    positions = {"asis_r": np.array([0.0, 0.0, 0.1]), "asis_l": np.array([0.0, 0.0, -0.1]),
                 "knee": np.array([0.0, -0.4, 0.05]), "thigh": np.array([0.0, -0.2, 0.06]),
                 "ankle": np.array([0.0, -0.8, 0.05]), "heel": np.array([-0.05, -0.85, 0.0]),
                 "toe": np.array([0.15, -0.85, 0.0])}
    where = {"asis_r": "pelvis", "asis_l": "pelvis", "knee": "femur", "thigh": "femur",
             "ankle": "tibia", "heel": "calcn", "toe": "calcn"}
    m = scale_measurements(where, parent, bodies, positions)
    assert m["pelvis"] == ([("asis_l", "asis_r")], ["pelvis"])  # 0.2 m apart
    assert m["femur"][0] == [("knee", "thigh")]  # its own pair, 0.2 m apart
    assert m["tibia"] == ([("knee", "ankle"), ("thigh", "ankle")], ["tibia", "talus"])
    assert m["calcn"][0] == [("heel", "toe")]
