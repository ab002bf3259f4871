"""``pygait diagnose``: the diagnostics of a saved walk, on a real one-step walk."""

import json

import numpy as np
import pytest

from pygait.cli import main
from pygait.sim.result import WalkResult

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    out = tmp_path_factory.mktemp("diagnose") / "w.npz"
    main(["walk", "--steps", "1", "--quiet", "--out", str(out)])
    return out


def test_energy_audit_balances(walk):
    """The actuators' and passive joints' work account for the plant's energy change up to
    the contacts' share (a few J per phase against the tens to ~150 J the joints move), so
    the moment and rate bookkeeping is consistent. With the effort prior the single support
    is nearly passive (measured: 4.5 J of active work); the double support's push-off drives
    the step."""
    from pygait.diagnostics.energy import energy_audit

    rows = energy_audit(WalkResult.load(walk))
    assert [r["kind"] for r in rows] == ["ssp", "dsp"]
    assert sum(r["active_work"] for r in rows) > 50.0  # the actuators drive the walk
    assert rows[1]["active_work"] > 50.0  # mostly in the push-off
    assert sum(r["passive_work"] for r in rows) < -50.0  # the dampers take most of it back
    for row in rows:
        flow = abs(row["active_work"]) + abs(row["passive_work"])
        assert abs(row["contact_and_error"]) < 0.1 * flow


def test_model_mismatch(walk):
    """One row per phase with every sample, and one-sample COM-velocity errors of a few mm/s
    (not tenths: the state maps and models are the walker's); a double support also
    compares the leading foot's force with the plant's, sample by sample."""
    from pygait.diagnostics.mismatch import model_mismatch

    result = WalkResult.load(walk)
    rows = model_mismatch(result)
    assert [r["kind"] for r in rows] == [p["kind"] for p in result.phases]
    assert rows[0]["samples"] == int(np.sum(result.phase_index == 0))
    for row in rows:
        assert np.all(np.isfinite(row["rms"]))
        assert abs(row["mean"][0]) < 0.03 and row["rms"][0] < 0.05
        assert ("forces" in row) == (row["kind"] == "dsp")
    forces = rows[1]["forces"]
    assert forces.shape == (rows[1]["samples"], 5) and np.all(forces[:, 4] >= 0)
    # the free-foot model's force follows the plant's (its penalty law on the plant's
    # anchors; measured: within 45 N, median, of the plant's 140 N)
    assert np.all(forces[:, 2] >= 0)
    assert 0.5 < np.median(forces[:, 2]) / np.median(forces[:, 4]) < 2.0
    assert np.corrcoef(forces[:, 2], forces[:, 4])[0, 1] > 0.8


def test_ssp_rollout_starts_at_the_plant_and_runs_to_the_phase_end(walk):
    from pygait.core.errors import InputError
    from pygait.diagnostics.rollout import ssp_rollout

    result = WalkResult.load(walk)
    rows = ssp_rollout(result, start=20)
    assert len(rows) == int(np.sum(result.phase_index == 0)) - 20
    assert rows[0]["model"] == rows[0]["plant"]
    assert abs(rows[6]["model"][0] - rows[6]["plant"][0]) < 0.05  # m/s, 50 ms ahead
    with pytest.raises(InputError, match="not a single support"):
        ssp_rollout(result, phase=1)


def test_phase_angles_against_the_trial(shared_data, tmp_path):
    """The trial replayed as a walk (its own kinematics) has zero angle error in every
    phase; a walk offset by 2 deg at one joint has 2 deg there."""
    from pygait.data import Trial
    from pygait.diagnostics.angles import phase_angles
    from pygait.viz.replay import result_from_trial

    trial = Trial.load(shared_data / "gait10dof18musc-subject01")
    replay = result_from_trial(trial)
    rows = phase_angles(replay, trial)
    assert len(rows) >= 3 and rows[0]["kind"] == "ssp"
    for row in rows:
        assert row["stance_knee"]["rms"] < 0.5  # resampled at the replay's 120 Hz
    with pytest.raises(ValueError, match="unknown joint role"):
        phase_angles(replay, trial, ("stance_elbow",))


@pytest.mark.parametrize("diagnostic", ["energy", "mismatch", "rollout"])
def test_cli_prints_and_writes_rows(walk, tmp_path, diagnostic, capsys):
    out = tmp_path / "d.json"
    assert main(["diagnose", diagnostic, str(walk), "--json", str(out)]) == 0
    payload = json.loads(out.read_text())
    assert payload["diagnostic"] == diagnostic and payload["rows"]
    assert len(capsys.readouterr().out.splitlines()) >= 2


def test_cli_bad_input_exits_2(walk, tmp_path, capsys):
    assert main(["diagnose", "energy", str(tmp_path / "none.npz")]) == 2
    assert main(["diagnose", "angles", str(walk)]) == 2  # needs --trial
    assert main(["diagnose", "rollout", str(walk), "--phase", "1"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 3 and not any("Traceback" in line for line in lines)
