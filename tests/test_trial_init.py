"""Trials as labs have them: overlapping time ranges, treadmill detection, GRF columns, and
``pygait trial init`` (the Gait2354 folder as OpenSim ships it)."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from pygait.cli import main
from pygait.core.coordinates import COORDINATES
from pygait.core.errors import DataError, InputError
from pygait.data import Trial, read_table, write_table
from pygait.data.external_loads import external_loads_xml, foot_prefixes, read_external_loads
from pygait.subject.osim_model import knee_flexion_sign, standing_height
from pygait.subject.trial_init import init_trial

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

G2354 = "opensim-gait2354-subject01-walk1"
S01 = "gait10dof18musc-subject01"
KNEE = COORDINATES.index("knee_angle_r")


@pytest.fixture(scope="module")
def g2354(shared_data: Path) -> Path:
    folder = shared_data / G2354
    if not (folder / "subject01_walk1_ik.mot").is_file():
        msg = f"reference data not found: {folder}"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return folder


def _copy(src: Path, dst: Path) -> None:
    """A writable copy of a (read-only) data folder."""
    shutil.copytree(src, dst)
    dst.chmod(0o755)
    for p in dst.iterdir():
        p.chmod(0o644)


def _manifest(path: Path, folder: Path, extra: str = "", right: str = "ground_force_") -> Path:
    """A hand-written manifest for the Gait2354 files (absolute paths)."""
    path.write_text(
        f'name = "g2354"\nmass = 72.6\nheight = 1.8\n{extra}\n'
        f'model = "{folder / "subject01_simbody.osim"}"\n'
        f'kinematics = "{folder / "subject01_walk1_ik.mot"}"\n'
        f'moments = "{folder / "inverse_dynamics.sto"}"\n'
        f'grf = "{folder / "subject01_walk1_grf.mot"}"\n'
        f'[grf_columns]\nright = "{right}"\nleft = "1_ground_force_"\n'
        '[coordinates]\nknee_angle_r = "-knee_angle_r"\nknee_angle_l = "-knee_angle_l"\n')
    return path


def _one_line_exit_2(argv: list[str], capsys) -> str:
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


# ---------------------------------------------------------------- common time range
def test_overlapping_ranges_read_on_the_common_range(g2354: Path, tmp_path: Path) -> None:
    # IK and ID 0.4-1.6 s, GRF 0-2.5 s: read on 0.4-1.6 s, events only inside it
    trial = Trial.load(_manifest(tmp_path / "trial.toml", g2354, "treadmill_speed = 1.08"))
    assert trial.time[0] == pytest.approx(0.4) and trial.time[-1] == pytest.approx(1.6)
    assert trial.time.size == 73
    for side in ("right", "left"):
        g = trial.grf[side].time
        assert g[0] == pytest.approx(0.4) and g[-1] == pytest.approx(1.6)
        assert g.size == 721  # 600 Hz
    events = [(round(e.time, 3), e.side, e.kind) for e in trial.events]
    assert events == [(0.618, "right", "on"), (0.788, "left", "off"),
                      (1.247, "left", "on"), (1.41, "right", "off")]
    ssp, dsp = trial.first_ssp_dsp()
    assert (ssp.stance_side, round(ssp.start, 3), round(dsp.end, 3)) == ("right", 0.788, 1.41)
    # the raw tables keep their whole time; the coordinates are those of the IK rows
    assert trial.grf_table.time[-1] == pytest.approx(2.5)
    raw = trial.kinematics_table.column("knee_angle_r")
    np.testing.assert_allclose(trial.coordinates[:, KNEE], -np.radians(raw), rtol=1e-12)


def test_grf_shorter_than_kinematics_crops_the_kinematics(shared_data: Path,
                                                          tmp_path: Path) -> None:
    folder = tmp_path / S01
    _copy(shared_data / S01, folder)
    grf = read_table(folder / "subject01_walk_grf.mot")
    keep = (grf.time >= 0.5) & (grf.time <= 2.0)
    grf.data = grf.data[keep]
    write_table(grf, folder / "subject01_walk_grf.mot")
    trial = Trial.load(folder)
    assert trial.time[0] >= 0.5 - 1e-9 and trial.time[-1] <= 2.0 + 1e-9
    assert trial.time.size == 91  # 0.5-2.0 s at 60 Hz
    assert all(0.5 <= e.time <= 2.0 for e in trial.events)
    # the right foot's off at 0.165 s lies outside: the first complete single support is
    # now the right-stance one at 0.788 s
    assert trial.first_ssp_dsp()[0].start == pytest.approx(0.788, abs=1 / 600)


def test_no_common_range(shared_data: Path, tmp_path: Path) -> None:
    folder = tmp_path / S01
    _copy(shared_data / S01, folder)
    grf = read_table(folder / "subject01_walk_grf.mot")
    grf.data[:, 0] += 10.0  # the GRF recorded 10 s later
    write_table(grf, folder / "subject01_walk_grf.mot")
    with pytest.raises(DataError, match=r"no common time range \(kinematics 0-2.5 s, moments "
                                        r"-5e-07-2.5 s, grf 10-12.5 s\)") as exc:
        Trial.load(folder)
    assert "\n" not in str(exc.value)


# ---------------------------------------------------------------- treadmill
def test_treadmill_without_speed_is_refused(g2354: Path, tmp_path: Path, capsys) -> None:
    path = _manifest(tmp_path / "trial.toml", g2354)
    with pytest.raises(DataError, match="looks like treadmill walking .* no treadmill_speed"):
        Trial.load(path)
    line = _one_line_exit_2(["model", "--trial", str(path), "--out",
                             str(tmp_path / "m.urdf")], capsys)
    assert "treadmill_speed" in line and "-0.01 m/s" in line and "-0.79 m/s" in line
    assert not (tmp_path / "m.urdf").exists()


def test_progression_speeds(g2354: Path, shared_data: Path, tmp_path: Path) -> None:
    trial = Trial.load(_manifest(tmp_path / "trial.toml", g2354, "treadmill_speed = 1.08"))
    pelvis, cop = trial.progression()  # in the lab: the treadmill's own figures
    assert pelvis == pytest.approx(-0.0087, abs=1e-3)
    assert cop == pytest.approx(-0.79, abs=0.02)
    # an explicit 0 states over-ground walking and is taken as said
    plain = Trial.load(_manifest(tmp_path / "t0.toml", g2354, "treadmill_speed = 0"))
    assert plain.treadmill_speed == 0.0


def test_over_ground_trial_needs_no_speed(shared_data: Path, tmp_path: Path) -> None:
    # subject01 moved into the belt's frame in its files: over-ground walking, no speed
    folder = tmp_path / S01
    _copy(shared_data / S01, folder)
    ik = read_table(folder / "subject01_walk_IK.mot")
    ik.data[:, ik.columns.index("pelvis_tx")] += 1.08 * ik.time
    write_table(ik, folder / "subject01_walk_IK.mot")
    grf = read_table(folder / "subject01_walk_grf.mot")
    for pre in ("ground_force_", "1_ground_force_"):
        grf.data[:, grf.columns.index(pre + "px")] += 1.08 * grf.time
    write_table(grf, folder / "subject01_walk_grf.mot")
    manifest = folder / "trial.toml"
    manifest.write_text(manifest.read_text().replace("treadmill_speed = 1.08", ""))
    over_ground = Trial.load(folder)
    pelvis, cop = over_ground.progression()
    assert pelvis == pytest.approx(1.07, abs=0.02) and cop > 0.2
    treadmill = Trial.load(shared_data / S01)
    np.testing.assert_allclose(over_ground.coordinates, treadmill.coordinates, atol=1e-12)
    assert [e.time for e in over_ground.events] == [e.time for e in treadmill.events]


# ---------------------------------------------------------------- GRF columns
def test_grf_columns_that_do_not_match_list_the_columns(g2354: Path, tmp_path: Path,
                                                        capsys) -> None:
    path = _manifest(tmp_path / "trial.toml", g2354, "treadmill_speed = 1.08", right="r_")
    with pytest.raises(DataError, match=r"missing column 'r_vx' \(grf_columns.right = 'r_' "
                                        r"needs r_vx\|vy\|vz\|px\|py\|pz\); columns found: "
                                        r"time, ground_force_vx, ground_force_vy"):
        Trial.load(path)
    line = _one_line_exit_2(["model", "--trial", str(path), "--out",
                             str(tmp_path / "m.urdf")], capsys)
    assert line.endswith("1_ground_torque_x, 1_ground_torque_y, 1_ground_torque_z")


# ---------------------------------------------------------------- ExternalLoads, model facts
def test_external_loads_feet(g2354: Path, tmp_path: Path) -> None:
    feet = foot_prefixes(g2354 / "subject01_walk1_grf.xml")
    assert {s: f.prefix for s, f in feet.items()} == {"right": "ground_force_",
                                                       "left": "1_ground_force_"}
    assert feet["left"].body == "calcn_l"
    # what pygait writes reads back the same (names, bodies, the datafile)
    xml = tmp_path / "loads.xml"
    xml.write_text(external_loads_xml("walk_grf.mot", {"right": "a_", "left": "b_"},
                                      {"right": "foot_r", "left": "foot_l"}))
    forces, datafile = read_external_loads(xml)
    assert datafile == "walk_grf.mot"
    assert [(f.side, f.prefix, f.body) for f in forces] == [("right", "a_", "foot_r"),
                                                            ("left", "b_", "foot_l")]
    bad = tmp_path / "bad.xml"
    bad.write_text(xml.read_text().replace("foot_l", "foot_r").replace('"left"', '"other"'))
    with pytest.raises(DataError, match="expected one external force on the right foot, found 2"):
        foot_prefixes(bad)


def test_model_height_and_knee_sign(g2354: Path, tmp_path: Path) -> None:
    osim = g2354 / "subject01_simbody.osim"
    height, rule = standing_height(osim)
    assert height == pytest.approx(1.779, abs=1e-3)  # the subject is 1.803 m
    assert "Top.Head" in rule
    assert knee_flexion_sign(osim, "r") == (-1.0, "knee_angle_r range -120 to 10 deg: "
                                                  "flexion negative")
    # a knee measured as Rajagopal's (0 to 120 deg) is flexion positive
    text = osim.read_text().replace("<range>-2.0943950999999998 0.17453293</range>",
                                    "<range>0 2.0943950999999998</range>")
    rajagopal = tmp_path / "positive_knee.osim"
    rajagopal.write_text(text)
    assert knee_flexion_sign(rajagopal, "l")[0] == 1.0
    # without the head marker: the leg length over Winter's 0.530
    no_head = tmp_path / "no_head.osim"
    no_head.write_text(text.replace('<Marker name="Top.Head">', '<Marker name="Chin">'))
    h2, rule2 = standing_height(no_head)
    assert "no top-of-head marker" in rule2 and h2 == pytest.approx(1.751, abs=1e-3)


# ---------------------------------------------------------------- pygait trial init
def test_trial_init_gait2354(g2354: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "g2354" / "trial.toml"
    out.parent.mkdir()
    # without the belt speed: refused, naming the option, and nothing written
    line = _one_line_exit_2(["trial", "init", str(g2354), "--out", str(out)], capsys)
    assert "--treadmill-speed" in line and "looks like treadmill walking" in line
    assert not out.exists()
    assert main(["trial", "init", str(g2354), "--out", str(out),
                 "--treadmill-speed", "1.08"]) == 0
    printed = capsys.readouterr().out.splitlines()
    guesses = dict(line.split(" = ", 1) for line in printed[:-1])
    assert printed[-1] == f"wrote {out}"
    assert guesses["grf_columns.right"].startswith('"ground_force_": subject01_walk1_grf.xml '
                                                   "applies ground_force_v/ground_force_p to "
                                                   "calcn_r")
    assert guesses["grf_columns.left"].startswith('"1_ground_force_"')
    assert guesses["coordinates.knee_angle_r"].startswith(
        '"-knee_angle_r": the model\'s knee_angle_r range -120 to 10 deg')
    assert guesses["mass"].startswith("72.6: the sum of the model's 12 body masses")
    assert guesses["height"].startswith("1.7788: marker Top.Head")
    assert "read on 0.4-1.6 s, the files' common range" in guesses["kinematics"]
    doc = tomllib.loads(out.read_text())
    assert doc["treadmill_speed"] == 1.08 and doc["mass"] == 72.6
    assert doc["model"] == str(g2354.resolve() / "subject01_simbody.osim")  # outside: absolute
    assert doc["coordinates"] == {"knee_angle_r": "-knee_angle_r", "knee_angle_l": "-knee_angle_l"}
    trial = Trial.load(out)
    # the same trial as subject01's gait10dof18musc manifest over the common range
    ref = Trial.load(g2354.parent / S01)
    rows = (ref.time >= 0.4 - 1e-9) & (ref.time <= 1.6 + 1e-9)
    knee, knee_ref = np.degrees(trial.coordinates[:, KNEE]), np.degrees(
        ref.coordinates[rows, KNEE])
    assert knee.max() == pytest.approx(knee_ref.max(), abs=2.0)  # 69.6 and 69.4 deg
    assert np.corrcoef(knee, knee_ref)[0, 1] > 0.99
    # an existing manifest is kept unless --force
    before = out.read_text()
    line = _one_line_exit_2(["trial", "init", str(g2354), "--out", str(out),
                             "--treadmill-speed", "1.08", "--height", "1.8"], capsys)
    assert line.endswith(f"{out} exists: pass --force to replace it")
    assert out.read_text() == before
    assert main(["trial", "init", str(g2354), "--out", str(out.parent), "--treadmill-speed",
                 "1.08", "--height", "1.8", "--force"]) == 0
    assert tomllib.loads(out.read_text())["height"] == 1.8


def test_trial_init_in_the_folder_relative_paths(g2354: Path, tmp_path: Path) -> None:
    folder = tmp_path / "copy"
    _copy(g2354, folder)
    (folder / "subject01_walk1_grf.xml").unlink()  # no ExternalLoads: feet from the COP
    done = init_trial(folder, treadmill_speed=1.08)
    assert done.manifest == folder / "trial.toml"
    doc = tomllib.loads(done.manifest.read_text())
    assert doc["kinematics"] == "subject01_walk1_ik.mot"  # inside the folder: relative
    assert doc["grf_columns"] == {"right": "ground_force_", "left": "1_ground_force_"}
    reason = {g.key: g.reason for g in done.guesses}["grf_columns.right"]
    assert reason.startswith("no ExternalLoads XML: subject01_walk1_grf.mot's loaded centre "
                             "of pressure of ground_force_ lies 0.200 m right of 1_ground_force_'s")


def test_trial_init_knee_positive_model(g2354: Path, tmp_path: Path) -> None:
    # a Rajagopal-like knee (0-120 deg, flexion positive) with kinematics in its convention
    folder = tmp_path / "positive"
    folder.mkdir()
    text = (g2354 / "subject01_simbody.osim").read_text()
    (folder / "model.osim").write_text(text.replace(
        "<range>-2.0943950999999998 0.17453293</range>", "<range>0 2.0943950999999998</range>"))
    ik = read_table(g2354 / "subject01_walk1_ik.mot")
    for c in ("knee_angle_r", "knee_angle_l"):
        ik.data[:, ik.columns.index(c)] *= -1
    write_table(ik, folder / "ik.mot")
    moments = read_table(g2354 / "inverse_dynamics.sto")
    for c in ("knee_angle_r_moment", "knee_angle_l_moment"):
        moments.data[:, moments.columns.index(c)] *= -1
    write_table(moments, folder / "id.sto")
    shutil.copy(g2354 / "subject01_walk1_grf.mot", folder / "grf.mot")
    shutil.copy(g2354 / "subject01_walk1_grf.xml", folder / "grf.xml")
    done = init_trial(folder, treadmill_speed=1.08)
    assert "coordinates" not in tomllib.loads(done.manifest.read_text())
    assert {g.key: g.value for g in done.guesses}["coordinates.knee_angle_l"] == "knee_angle_l"
    ref = Trial.load(_manifest(tmp_path / "ref.toml", g2354, "treadmill_speed = 1.08"))
    np.testing.assert_allclose(done.trial.coordinates, ref.coordinates, atol=1e-12)
    np.testing.assert_allclose(done.trial.moments, ref.moments, atol=1e-9)


def test_trial_init_bad_inputs(g2354: Path, tmp_path: Path, capsys) -> None:
    # the data folder is read-only (even to root): the manifest needs --out
    line = _one_line_exit_2(["trial", "init", str(g2354), "--treadmill-speed", "1.08"],
                            capsys)
    assert line.endswith("(read-only): give the manifest's path with --out")
    assert not (g2354 / "trial.toml").exists()
    line = _one_line_exit_2(["trial", "init", str(tmp_path / "nowhere")], capsys)
    assert line.endswith(f"trial folder not found: {tmp_path / 'nowhere'}")
    empty = tmp_path / "empty"
    empty.mkdir()
    line = _one_line_exit_2(["trial", "init", str(empty)], capsys)
    assert "no inverse-kinematics file" in line and "--ik" in line
    two = tmp_path / "two"
    _copy(g2354, two)
    shutil.copy(g2354 / "subject01_walk1_ik.mot", two / "other_ik.mot")
    line = _one_line_exit_2(["trial", "init", str(two), "--out", str(tmp_path / "t.toml"),
                             "--treadmill-speed", "1.08"], capsys)
    assert line.endswith("several inverse-kinematics files (other_ik.mot, "
                         "subject01_walk1_ik.mot): choose one with --ik")
    # choosing resolves it (a name inside the folder)
    assert main(["trial", "init", str(two), "--out", str(tmp_path / "t.toml"), "--ik",
                 "subject01_walk1_ik.mot", "--treadmill-speed", "1.08"]) == 0
    with pytest.raises(InputError, match="--mass must be positive"):
        init_trial(g2354, mass=-1.0, out=tmp_path / "x.toml")
    assert not (tmp_path / "x.toml").exists()
