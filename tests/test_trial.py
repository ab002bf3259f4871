"""Trial manifest, pygait conventions, gait events and phases."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from pygait.core.coordinates import COORDINATES
from pygait.core.errors import DataError
from pygait.data import GaitEvent, Phase, Trial, read_table

TRIAL = "gait10dof18musc-subject01"
DT_GRF = 1 / 600
MASS = 72.6


@pytest.fixture(scope="module")
def trial(shared_data: Path) -> Trial:
    return Trial.load(shared_data / TRIAL)


@pytest.fixture
def trial_copy(shared_data: Path, tmp_path: Path) -> Path:
    """A writable copy of the trial folder (for error-path tests)."""
    dst = tmp_path / TRIAL
    shutil.copytree(shared_data / TRIAL, dst)
    return dst


def test_manifest_fields(trial: Trial, shared_data: Path) -> None:
    assert trial.name == TRIAL
    assert trial.mass == MASS and trial.height == pytest.approx(1.8034)
    assert trial.treadmill_speed == pytest.approx(1.08)
    assert trial.model is not None and trial.model.name == "subject01.osim"
    assert trial.grf_columns == {"right": "ground_force_", "left": "1_ground_force_"}
    assert trial.coordinates.shape == (151, 9) == trial.moments.shape
    assert trial.grf["right"].force.shape == (1501, 3) == trial.grf["left"].cop.shape
    # Loading the toml file itself is the same as loading the folder.
    t2 = Trial.load(shared_data / TRIAL / "trial.toml")
    np.testing.assert_array_equal(t2.coordinates, trial.coordinates)


def test_coordinate_order() -> None:
    assert COORDINATES == (
        "pelvis_tx", "pelvis_ty", "pelvis_tilt",
        "hip_flexion_r", "knee_angle_r", "ankle_angle_r",
        "hip_flexion_l", "knee_angle_l", "ankle_angle_l",
    )


def test_knee_sign_and_radians(trial: Trial) -> None:
    # Row 0 of subject01_walk_IK.mot: knee_angle_r = -5.12860733 deg (gait10dof18musc: flexion
    # negative); pygait: flexion positive, radians.
    raw = trial.kinematics_table.column("knee_angle_r")[0]
    assert raw == pytest.approx(-5.12860733)
    k = COORDINATES.index("knee_angle_r")
    assert trial.coordinates[0, k] == pytest.approx(np.deg2rad(5.12860733), rel=1e-12)
    kl = COORDINATES.index("knee_angle_l")
    assert trial.coordinates[0, kl] == pytest.approx(np.deg2rad(0.62251583), rel=1e-12)
    # Knees flex in walking: pygait values mostly positive, peak swing flexion 55-75 deg.
    assert np.rad2deg(trial.coordinates[:, k].max()) == pytest.approx(65, abs=10)
    # Unlisted coordinates keep the file's sign; hip flexion row 0 = -29.10815989 deg.
    h = COORDINATES.index("hip_flexion_r")
    assert trial.coordinates[0, h] == pytest.approx(np.deg2rad(-29.10815989))
    # The moment follows its coordinate's sign: knee_angle_r_moment row 0 = -43.84569114 N m.
    assert trial.moments[0, k] == pytest.approx(43.84569114, abs=1e-3)
    assert trial.moments[0, h] == pytest.approx(16.77513537, abs=1e-3)


def test_treadmill_shift(trial: Trial) -> None:
    raw = trial.kinematics_table.column("pelvis_tx")
    i = COORDINATES.index("pelvis_tx")
    np.testing.assert_allclose(trial.coordinates[:, i], raw + 1.08 * trial.time, atol=1e-12)
    # Over the 2.5 s trial the pelvis travels ~2.7 m forward; pelvis_ty is not shifted.
    assert trial.coordinates[-1, i] - trial.coordinates[0, i] == pytest.approx(2.69, abs=0.05)
    j = COORDINATES.index("pelvis_ty")
    raw_ty = trial.kinematics_table.column("pelvis_ty")
    np.testing.assert_array_equal(trial.coordinates[:, j], raw_ty)


def test_moments_interpolated_on_kinematics_time(trial: Trial) -> None:
    assert trial.moments_table.time[0] == pytest.approx(-5e-7)
    raw = trial.moments_table.column("hip_flexion_l_moment")
    np.testing.assert_allclose(trial.moments[:, COORDINATES.index("hip_flexion_l")], raw, atol=0.05)


def test_grf_frame(trial: Trial) -> None:
    g = trial.grf_table
    for side, pre in (("right", "ground_force_"), ("left", "1_ground_force_")):
        f = trial.grf[side]
        np.testing.assert_array_equal(f.force[:, 2], g.column(pre + "vy"))
        np.testing.assert_array_equal(f.force[:, 1], -g.column(pre + "vz"))
        np.testing.assert_array_equal(f.force[:, 0], g.column(pre + "vx"))
        np.testing.assert_array_equal(f.cop[:, 1], -g.column(pre + "pz"))
        np.testing.assert_allclose(f.cop[:, 0], g.column(pre + "px") + 1.08 * g.time)
        np.testing.assert_array_equal(f.time, g.time)
    # The right foot is on the right (y < 0 in pygait's frame, y left), the left on the left.
    stance_r = trial.grf["right"].force[:, 2] > 100
    stance_l = trial.grf["left"].force[:, 2] > 100
    assert np.median(trial.grf["right"].cop[stance_r, 1]) < 0 < np.median(
        trial.grf["left"].cop[stance_l, 1])


def test_mean_vertical_grf_is_body_weight(trial: Trial) -> None:
    on = [e.time for e in trial.events if e.side == "right" and e.kind == "on"]
    t0, t1 = on[0], on[1]  # one full stride
    tg = trial.grf["right"].time
    m = (tg >= t0) & (tg < t1)
    fz = trial.grf["right"].force[m, 2] + trial.grf["left"].force[m, 2]
    assert fz.mean() == pytest.approx(MASS * 9.81, rel=0.05)
    assert (fz > 0).all()


def test_events(trial: Trial) -> None:
    expected = [
        (0.165, "right", "off"), (0.618, "right", "on"), (1.410, "right", "off"),
        (1.853, "right", "on"), (0.788, "left", "off"), (1.247, "left", "on"),
        (2.018, "left", "off"), (2.460, "left", "on"),
    ]
    ev = trial.events
    assert len(ev) == len(expected)
    assert [e.time for e in ev] == sorted(e.time for e in ev)
    assert all(isinstance(e, GaitEvent) for e in ev)
    for t, side, kind in expected:
        match = [e for e in ev if e.side == side and e.kind == kind and abs(e.time - t) <= DT_GRF]
        assert len(match) == 1, (t, side, kind)


def test_events_threshold_parameter(trial: Trial) -> None:
    hi = trial.detect_events(threshold=100.0)
    # A higher threshold: each event moves later (heel strike) or earlier (toe off), slightly.
    for a in trial.events:
        (b,) = [e for e in hi if e.side == a.side and e.kind == a.kind
                and abs(e.time - a.time) < 0.05]
        assert (b.time >= a.time) if a.kind == "on" else (b.time <= a.time)


def test_phases(trial: Trial) -> None:
    ph = trial.phases()
    assert all(isinstance(p, Phase) for p in ph)
    expected = [
        ("ssp", 0.165, 0.618, "left"),
        ("dsp", 0.618, 0.788, "right"),
        ("ssp", 0.788, 1.247, "right"),
        ("dsp", 1.247, 1.410, "left"),
        ("ssp", 1.410, 1.853, "left"),
        ("dsp", 1.853, 2.018, "right"),
        ("ssp", 2.018, 2.460, "right"),
    ]
    assert len(ph) == len(expected)
    for p, (kind, t0, t1, side) in zip(ph, expected, strict=True):
        assert p.kind == kind
        assert p.start == pytest.approx(t0, abs=DT_GRF) and p.end == pytest.approx(t1, abs=DT_GRF)
        if kind == "ssp":
            assert p.stance_side == side and p.swing_side != side and p.leading_side is None
        else:
            assert p.leading_side == side and p.trailing_side != side and p.stance_side is None
    # Each DSP's trailing foot is the stance foot of the SSP before it.
    for a, b in zip(ph, ph[1:], strict=False):
        assert a.end == b.start
        if a.kind == "ssp":
            assert b.trailing_side == a.stance_side


def test_first_ssp_dsp(trial: Trial) -> None:
    ssp, dsp = trial.first_ssp_dsp()
    assert ssp.kind == "ssp" and dsp.kind == "dsp" and dsp.start == ssp.end
    assert ssp.start == pytest.approx(0.165, abs=DT_GRF)
    assert ssp.stance_side == "left" and dsp.leading_side == "right"
    assert dsp.end == pytest.approx(0.788, abs=DT_GRF)


def test_no_ssp_dsp(trial: Trial) -> None:
    with pytest.raises(DataError, match=f"no complete single support .* in {TRIAL}"):
        trial.first_ssp_dsp(threshold=1e6)  # nothing is ever "in contact"


def test_acceleration_at(trial: Trial) -> None:
    t = np.linspace(0.2, 2.3, 211)
    _, v = trial.state_at(t)
    a = trial.acceleration_at(t)
    fd = (v[2:] - v[:-2]) / (t[2:] - t[:-2])[:, None]
    np.testing.assert_allclose(a[1:-1], fd, rtol=0.05, atol=1.0)
    assert trial.acceleration_at(1.0).shape == (9,)


def test_state_at_matches_finite_differences(trial: Trial) -> None:
    t, q = trial.time, trial.coordinates
    fd = (q[2:] - q[:-2]) / (t[2:] - t[:-2])[:, None]
    qs, v = trial.state_at(t[1:-1])
    assert v.shape == (149, 9)
    # Filtered at 6 Hz: within 0.03 rad of the raw angles, velocities within 0.3 rad/s RMS.
    assert np.abs(qs - q[1:-1]).max() < 0.03
    rms = np.sqrt(((v - fd) ** 2).mean(axis=0))
    assert rms.max() < 0.3
    # Scalar call and the treadmill speed in the pelvis velocity.
    q1, v1 = trial.state_at(1.0)
    assert q1.shape == (9,) == v1.shape
    mean_vx = trial.state_at(t)[1][:, 0].mean()
    assert mean_vx == pytest.approx(1.08, abs=0.05)


def test_state_at_unfiltered_and_acceleration(shared_data: Path) -> None:
    tr = Trial.load(shared_data / TRIAL, cutoff_hz=None)
    t, q = tr.time, tr.coordinates
    qs, v = tr.state_at(t)
    np.testing.assert_allclose(qs, q, atol=1e-12)  # interpolating spline
    fd = (q[2:] - q[:-2]) / (t[2:] - t[:-2])[:, None]
    assert np.abs(v[1:-1] - fd).max() < 0.25
    with pytest.raises(DataError, match="outside the trial"):
        tr.state_at(3.0)


# ---------------------------------------------------------------- error paths
def _edit(manifest: Path, old: str, new: str) -> None:
    text = manifest.read_text()
    assert old in text
    manifest.write_text(text.replace(old, new))


def _expect(path: Path, pattern: str) -> None:
    with pytest.raises(DataError, match=pattern) as exc:
        Trial.load(path)
    assert "\n" not in str(exc.value)


def test_manifest_missing(tmp_path: Path) -> None:
    _expect(tmp_path, "trial manifest not found")


def test_manifest_unparsable(trial_copy: Path) -> None:
    (trial_copy / "trial.toml").write_text("name = \n[[[")
    _expect(trial_copy, "cannot parse manifest")


@pytest.mark.parametrize("key", ["name", "mass", "height", "kinematics", "moments", "grf"])
def test_missing_key(trial_copy: Path, key: str) -> None:
    m = trial_copy / "trial.toml"
    lines = [ln for ln in m.read_text().splitlines() if not ln.startswith(f"{key} ")]
    m.write_text("\n".join(lines))
    _expect(trial_copy, f"missing required key.*{key}")


def test_missing_grf_columns(trial_copy: Path) -> None:
    m = trial_copy / "trial.toml"
    text = m.read_text()
    m.write_text(text.replace("[grf_columns]", "[other]"))
    _expect(trial_copy, "missing required key.*grf_columns")


def test_missing_grf_side(trial_copy: Path) -> None:
    _edit(trial_copy / "trial.toml", 'left = "1_ground_force_"', "")
    _expect(trial_copy, r"grf_columns\.left")


@pytest.mark.parametrize("mass", ["0", "-3.0"])
def test_non_positive_mass(trial_copy: Path, mass: str) -> None:
    _edit(trial_copy / "trial.toml", "mass = 72.6", f"mass = {mass}")
    _expect(trial_copy, "mass must be positive")


def test_mass_not_a_number(trial_copy: Path) -> None:
    _edit(trial_copy / "trial.toml", "mass = 72.6", 'mass = "heavy"')
    _expect(trial_copy, "mass must be a number")


@pytest.mark.parametrize("key", ["kinematics", "moments", "grf", "model"])
def test_referenced_file_missing(trial_copy: Path, key: str) -> None:
    name = {"kinematics": "subject01_walk_IK.mot", "moments": "subject01_walk_ID.sto",
            "grf": "subject01_walk_grf.mot", "model": "subject01.osim"}[key]
    (trial_copy / name).unlink()
    _expect(trial_copy, f"{key} file not found: .*{name}")


def test_kinematics_column_missing(trial_copy: Path) -> None:
    ik = trial_copy / "subject01_walk_IK.mot"
    _edit(ik, "\tknee_angle_l\t", "\tknee_l\t")
    _expect(trial_copy, r"subject01_walk_IK\.mot: missing column 'knee_angle_l'")


def test_moment_column_missing(trial_copy: Path) -> None:
    _edit(trial_copy / "subject01_walk_ID.sto", "pelvis_tx_force", "pelvis_x_force")
    _expect(trial_copy, r"subject01_walk_ID\.sto: missing column 'pelvis_tx_force'")


def test_grf_column_missing(trial_copy: Path) -> None:
    _edit(trial_copy / "trial.toml", 'left = "1_ground_force_"', 'left = "2_ground_force_"')
    _expect(trial_copy, r"subject01_walk_grf\.mot: missing column '2_ground_force_vx'")


def test_unknown_mapped_coordinate(trial_copy: Path) -> None:
    _edit(trial_copy / "trial.toml", 'knee_angle_l = "-knee_angle_l"', 'knee_l = "-knee_angle_l"')
    _expect(trial_copy, "unknown pygait coordinate.*knee_l")


def test_nan_in_data(trial_copy: Path) -> None:
    ik = trial_copy / "subject01_walk_IK.mot"
    lines = ik.read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("time")) + 5
    fields = lines[i].split("\t")
    fields[4] = "nan"
    lines[i] = "\t".join(fields)
    ik.write_text("\n".join(lines) + "\n")
    _expect(trial_copy, rf"subject01_walk_IK\.mot: line {i + 1}, column 'hip_flexion_r': NaN")


def test_mapping_renamed_column(trial_copy: Path) -> None:
    # A manifest can map to differently named columns (and their _moment columns).
    for f in ("subject01_walk_IK.mot", "subject01_walk_ID.sto"):
        _edit(trial_copy / f, "ankle_angle_r", "ankle_r")
    _edit(trial_copy / "trial.toml", "[coordinates]", '[coordinates]\nankle_angle_r = "ankle_r"')
    tr = Trial.load(trial_copy)
    raw = read_table(trial_copy / "subject01_walk_IK.mot").column("ankle_r")
    np.testing.assert_allclose(tr.coordinates[:, COORDINATES.index("ankle_angle_r")],
                               np.deg2rad(raw))
