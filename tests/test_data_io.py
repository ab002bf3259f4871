"""OpenSim .mot/.sto reading and writing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pygait.core.errors import DataError
from pygait.data import Table, read_table, write_table

TRIAL = "gait10dof18musc-subject01"

SMALL = """demo table
version=1
nRows=3
nColumns=3
endheader
time\ta\tb
0.0\t1.0\t2.0
0.1\t1.5\t2.5
0.2\t2.0\t3.0
"""


def _write(tmp_path: Path, text: str, name: str = "t.sto") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_read_ik(shared_data: Path) -> None:
    t = read_table(shared_data / TRIAL / "subject01_walk_IK.mot")
    assert t.name == "Coordinates"
    assert t.data.shape == (151, 11)
    assert t.columns[0] == "time" and "knee_angle_r" in t.columns
    assert t.in_degrees
    assert t.header["nRows"] == "151"
    assert t.time[0] == 0.0 and t.time[-1] == pytest.approx(2.5)
    assert t.column("knee_angle_r")[0] == pytest.approx(-5.12860733)
    assert "Angles are in degrees." in t.comments


def test_round_trip_ik(shared_data: Path, tmp_path: Path) -> None:
    t = read_table(shared_data / TRIAL / "subject01_walk_IK.mot")
    out = write_table(t, tmp_path / "copy.mot")
    u = read_table(out)
    np.testing.assert_array_equal(u.data, t.data)
    assert u.columns == t.columns
    assert u.name == t.name
    assert u.header == t.header
    assert u.comments == t.comments


def test_grf_trailing_tabs(shared_data: Path) -> None:
    t = read_table(shared_data / TRIAL / "subject01_walk_grf.mot")
    assert t.name == "subject01_walk1_grf.mot"
    assert t.data.shape == (1501, 19)
    assert t.header["nColumns"] == "19"  # no trailing tab in the value
    assert t.columns[-1] == "1_ground_torque_z"


def test_id_not_in_degrees(shared_data: Path) -> None:
    t = read_table(shared_data / TRIAL / "subject01_walk_ID.sto")
    assert not t.in_degrees
    assert t.time[0] == pytest.approx(-5e-7)


def test_in_degrees_anywhere_and_default(tmp_path: Path) -> None:
    t = read_table(_write(tmp_path, SMALL))
    assert not t.in_degrees  # absent -> no
    moved = SMALL.replace("version=1\n", "version=1\nsome free text\ninDegrees=yes\n")
    t = read_table(_write(tmp_path, moved.replace("nColumns=3\n", "nColumns=3\n\n")))
    assert t.in_degrees
    assert t.comments == ["some free text"]


def test_in_memory_table_write(tmp_path: Path) -> None:
    t = Table("made", ["time", "x"], np.array([[0.0, 1 / 3], [0.1, np.pi]]), {"inDegrees": "no"})
    u = read_table(write_table(t, tmp_path / "m.sto"))
    np.testing.assert_array_equal(u.data, t.data)
    assert u.header["nRows"] == "2" and u.header["nColumns"] == "2"
    np.testing.assert_array_equal(u.time, [0.0, 0.1])


def test_missing_column_names_file(tmp_path: Path) -> None:
    p = _write(tmp_path, SMALL)
    with pytest.raises(DataError, match=r"t\.sto.*'zz'"):
        read_table(p).column("zz")


@pytest.mark.parametrize(
    ("text", "pattern"),
    [
        (SMALL.replace("endheader\n", ""), "no 'endheader'"),
        (SMALL.replace("0.1\t1.5\t2.5", "0.1\t1.5"), r"line 8 .*ragged"),
        (SMALL.replace("1.5", "abc"), r"line 8, column 'a': non-numeric value 'abc'"),
        (SMALL.replace("2.5", "NaN"), r"line 8, column 'b': NaN"),
        (SMALL.replace("nRows=3", "nRows=4"), "nRows=4 but found 3"),
        (SMALL.split("endheader")[0] + "endheader\n", "no column-name line"),
    ],
)
def test_read_errors(tmp_path: Path, text: str, pattern: str) -> None:
    p = _write(tmp_path, text)
    with pytest.raises(DataError, match=pattern) as exc:
        read_table(p)
    msg = str(exc.value)
    assert str(p) in msg and "\n" not in msg
    assert isinstance(exc.value, ValueError)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="file not found"):
        read_table(tmp_path / "nope.mot")


def test_write_rejects_nan(tmp_path: Path) -> None:
    t = Table("bad", ["time", "x"], np.array([[0.0, np.nan]]))
    with pytest.raises(DataError, match="NaN"):
        write_table(t, tmp_path / "bad.sto")
