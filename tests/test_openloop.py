"""Open-loop plant validation on the shared trial (Sec. 2.3, Table 2.4)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from conftest import contract_schema

from pygait.cli import main

TRIAL = "gait10dof18musc-subject01"

#: Measured RMSE (deg) of the committed subject01 parameters, one continuous SSP + DSP run.
#: The issue's target is <= 5 deg everywhere; it is NOT met (see docs/openloop.md), so these
#: assert that the committed set keeps (at least) its measured quality.
MEASURED_IDENTIFIED = {  # the packaged load-dependent set (docs/openloop.md)
    "stance_ankle": {"ssp": 1.67, "dsp": 7.15},
    "stance_knee": {"ssp": 4.72, "dsp": 6.36},
    "stance_hip": {"ssp": 4.12, "dsp": 5.65},
    "swing_ankle": {"ssp": 3.68, "dsp": 1.38},
    "swing_knee": {"ssp": 2.52, "dsp": 6.97},
    "swing_hip": {"ssp": 0.78, "dsp": 9.46},
}
MARGIN_DEG = 0.5
TARGET_DEG = 5.0



def test_select_window_and_roles(shared_data):
    from pygait.analysis.openloop import role_joint_indices, select_window
    from pygait.core.coordinates import COORDINATES
    from pygait.core.errors import DataError
    from pygait.data import Trial

    trial = Trial.load(shared_data / TRIAL)
    ssp, dsp = select_window(trial)
    assert (ssp.stance_side, dsp.trailing_side, dsp.leading_side) == ("left", "left", "right")
    assert dsp.start == ssp.end
    # DSP "stance" is the trailing leg, the SSP's stance leg (Table 2.4)
    idx = role_joint_indices(dsp, "dsp")
    assert COORDINATES[idx["stance_knee"]] == "knee_angle_l"
    assert COORDINATES[idx["swing_hip"]] == "hip_flexion_r"
    ssp2, _ = select_window(trial, start=0.7)
    assert ssp2.stance_side == "right" and ssp2.start > 0.7
    with pytest.raises(DataError, match="no complete single support"):
        select_window(trial, start=0.2, end=0.7)


def test_floor_offset_carries_the_measured_load(shared_data):
    from pygait.analysis.openloop import select_window
    from pygait.data import Trial
    from pygait.model import HumanModel
    from pygait.plant.parameters import table_2_3
    from pygait.sim.initial_state import floor_offset
    from pygait.subject.from_trial import subject_from_trial

    trial = Trial.load(shared_data / TRIAL)
    human = HumanModel(subject_from_trial(trial))
    ssp, _ = select_window(trial)
    q0 = human.from_coordinates(trial.state_at(ssp.start)[0])
    params = table_2_3()
    d = floor_offset(human, trial, q0, ssp.start, params)
    q = q0.copy()
    q[human.index("pelvis_ty")] += d
    z = human.contact_positions(q)[2:, 2]  # left (stance) heel, toe
    kz = params.heel.vertical_stiffness
    load = np.interp(ssp.start, trial.grf["left"].time, trial.grf["left"].force[:, 2])
    assert np.sum(kz * np.maximum(0.0, -z)) == pytest.approx(load, rel=1e-6)
    assert -0.06 < d < -0.03  # the data's floor sits ~4-5 cm above the model's soles


@pytest.mark.slow
def test_openloop_identified_params(shared_data, tmp_path):
    """The committed identified set, one continuous SSP + DSP run: JSON per the contract."""
    out = tmp_path / "ol.json"
    png = tmp_path / "ol.png"
    rc = main(["openloop", "--trial", str(shared_data / TRIAL), "--json", str(out),
               "--plot", str(png)])
    assert rc == 0
    payload = json.loads(out.read_text())
    jsonschema.validate(payload, contract_schema("openloop"))
    assert png.stat().st_size > 10_000
    rmse = payload["rmse_deg"]
    assert set(rmse) == {"stance_ankle", "stance_knee", "stance_hip", "swing_ankle",
                         "swing_knee", "swing_hip"}
    misses = {}
    for key, per in rmse.items():
        assert set(per) == {"ssp", "dsp"}
        for phase, value in per.items():
            # never worse than what the committed set measured when it was identified
            assert value <= MEASURED_IDENTIFIED[key][phase] + MARGIN_DEG, (key, phase, value)
            if value > TARGET_DEG:
                misses[f"{key}.{phase}"] = round(value, 2)
    # the 5 deg target is missed (reported in docs/openloop.md); keep the miss visible
    print(f"entries above the {TARGET_DEG} deg target: {misses}")


@pytest.mark.parametrize("params, per_phase", [
    # ONE set for both phases, each phase from its own measured start (the protocol of the
    # dissertation's Table 2.4)
    ("subject01-each", False),
    # the fallback: one set per phase, each phase from its own measured start
    ("subject01-per-phase", True),
])
def test_openloop_meets_target(shared_data, tmp_path, params, per_phase):
    """The issue's target, asserted: every joint of both phases within 5 deg."""
    out = tmp_path / "ol.json"
    rc = main(["openloop", "--trial", str(shared_data / TRIAL), "--params", params,
               "--phase", "each", "--json", str(out)])
    assert rc == 0
    payload = json.loads(out.read_text())
    jsonschema.validate(payload, contract_schema("openloop"))
    assert payload["per_phase_params"] is per_phase
    values = {f"{k}.{p}": v for k, per in payload["rmse_deg"].items() for p, v in per.items()}
    assert len(values) == 12
    assert max(values.values()) <= TARGET_DEG, values


@pytest.mark.slow
def test_openloop_table_2_3_start_values(shared_data, tmp_path):
    """The Table 2.3 start values' RMSE is computed (and is worse than the identified set's)."""
    out = tmp_path / "ol.json"
    rc = main(["openloop", "--trial", str(shared_data / TRIAL), "--params", "table2.3",
               "--json", str(out)])
    assert rc == 0
    payload = json.loads(out.read_text())
    jsonschema.validate(payload, contract_schema("openloop"))
    assert payload["params_source"].startswith("Table 2.3")
    worst = payload["max_rmse_deg"]
    assert worst > max(v for per in MEASURED_IDENTIFIED.values() for v in per.values())


def test_openloop_single_phase_json(shared_data, tmp_path):
    out = tmp_path / "dsp.json"
    rc = main(["openloop", "--trial", str(shared_data / TRIAL), "--phase", "dsp",
               "--json", str(out)])
    assert rc == 0
    payload = json.loads(out.read_text())
    jsonschema.validate(payload, contract_schema("openloop"))
    assert all(set(per) == {"dsp"} for per in payload["rmse_deg"].values())
    assert payload["roles"]["dsp"] == {"stance": "left", "swing": "right"}


def _copy_trial(shared_data: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "trial"
    shutil.copytree(shared_data / TRIAL, dst)
    return dst


def test_missing_column_exits_2(shared_data, tmp_path, capsys):
    dst = _copy_trial(shared_data, tmp_path)
    ik = dst / "subject01_walk_IK.mot"
    lines = ik.read_text().splitlines()
    header_end = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    cols = lines[header_end + 1].split("\t")
    drop = cols.index("knee_angle_l")
    rows = [line.split("\t") for line in lines[header_end + 1:]]
    kept = ["\t".join(c for j, c in enumerate(r) if j != drop) for r in rows]
    text = "\n".join(lines[:header_end + 1] + kept) + "\n"
    ik.write_text(text.replace(f"nColumns={len(cols)}", f"nColumns={len(cols) - 1}"))
    rc = main(["openloop", "--trial", str(dst), "--json", str(tmp_path / "x.json")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and "knee_angle_l" in err
    assert not (tmp_path / "x.json").exists()


def test_window_without_ssp_exits_2(shared_data, tmp_path, capsys):
    rc = main(["openloop", "--trial", str(shared_data / TRIAL), "--start", "0.2",
               "--end", "0.7", "--json", str(tmp_path / "x.json")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and "no complete single support" in err


def test_bad_params_file_exits_2(shared_data, tmp_path, capsys):
    bad = tmp_path / "p.json"
    bad.write_text('{"joints": {}}')
    rc = main(["openloop", "--trial", str(shared_data / TRIAL), "--params", str(bad)])
    assert rc == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
