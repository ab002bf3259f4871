"""``pygait walk``: the contract (JSON schema, exit codes, result file), on real runs."""

import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from pygait.cli import main
from pygait.sim.result import ARRAY_FIELDS, WalkResult

SCHEMA = Path(__file__).resolve().parents[2] / "shared" / "contract" / "walk.schema.json"

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _schema():
    if not SCHEMA.is_file():
        import os

        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"contract schema missing: {SCHEMA}")
        pytest.skip(f"contract schema missing: {SCHEMA}")
    return json.loads(SCHEMA.read_text())


@pytest.fixture(scope="module")
def default_walk(tmp_path_factory):
    out = tmp_path_factory.mktemp("walk")
    code = main(["walk", "--steps", "1", "--quiet", "--json", str(out / "w.json"),
                 "--out", str(out / "w.npz")])
    return code, out


def test_default_walk_follows_the_contract(default_walk):
    code, out = default_walk
    payload = json.loads((out / "w.json").read_text())
    jsonschema.validate(payload, _schema())
    assert (code == 0) == (payload["status"] == "ok")
    assert code in (0, 3)
    assert len(payload["steps"]) == 1
    step = payload["steps"][0]
    # the single-support MPC meets its step length on the plant (measured: ~0.1-1 %)
    assert abs(step["step_length"]["error_pct"]) < 5.0
    assert payload["mpc"]["solves"] > 50
    assert payload["simulated_time_s"] > 0.4
    # the free double-support end (the default) stays within its range, 0.75-1.5 x the
    # planned duration (whole samples), and solves more than one NLP per sample
    dsp = step["dsp_duration"]
    assert 0.75 * dsp["planned"] - 1e-3 <= dsp["achieved"] <= 1.5 * dsp["planned"] + 1e-3
    assert payload["mpc"]["nlp_solves"] > payload["mpc"]["solves"]
    assert payload["mpc"]["dsp_end"] == "free"
    assert (payload["mpc"]["ssp_end"], payload["mpc"]["ssp_ground"]) == ("planned", "plant")


def test_pd_tracking_is_reported_and_recomputes_from_the_result(default_walk):
    """``pd_tracking``: per step the largest HAT error and the stance knee's after 0.1 s,
    the same as recomputed from the saved trajectory."""
    _, out = default_walk
    payload = json.loads((out / "w.json").read_text())
    result = WalkResult.load(out / "w.npz")
    (row,) = payload["pd_tracking"]
    ref = result.settings
    tilt = result.coordinate("pelvis_tilt")
    in_step = np.isin(result.phase_index, [i for i, p in enumerate(result.phases)
                                           if p["step"] == 0])
    assert row["step"] == 1
    assert row["hat_max_error_deg"] == pytest.approx(
        np.degrees(np.abs(tilt[in_step] - ref["hat_reference"]).max()), rel=1e-9)
    ssp = result.phases[0]
    knee = result.coordinate(f"knee_angle_{ssp['stance_side'][0]}")
    late = (result.phase_index == 0) & (result.time >= ssp["start"] + 0.1)
    if ref["stance_knee"] == "pattern":  # the habitual pattern over the planned phase
        fraction = (result.time[late] - ssp["start"]) / result.references[0]["ssp_duration"]
        pattern = np.asarray(ref["knee_pattern"])
        target = np.interp(np.clip(fraction, 0, 1), np.linspace(0, 1, len(pattern)), pattern)
    else:
        target = ref["knee_reference"]
    assert row["stance_knee_max_error_deg"] == pytest.approx(
        np.degrees(np.abs(knee[late] - target).max()), rel=1e-9)
    assert 0 < row["hat_max_error_deg"] < 10 and 0 < row["stance_knee_max_error_deg"] < 10
    # against the loop's own reference: the target over the planned samples plus what is
    # left of the 50 ms ramp from the knee the phase started with
    from pygait.internal.common import MPC_SAMPLE

    samples = np.nonzero(result.phase_index == 0)[0]
    elapsed = result.time[samples] - ssp["start"]
    n_planned = round(result.references[0]["ssp_duration"] / MPC_SAMPLE)
    fraction = np.clip(np.arange(len(samples)) / n_planned, 0, 1)
    if ref["stance_knee"] == "pattern":
        target0 = pattern[0]
        given = np.interp(fraction, np.linspace(0, 1, len(pattern)), pattern)
    else:
        target0 = given = ref["knee_reference"]
    given = given + (knee[samples[0]] - target0) * np.exp(-elapsed / ref["knee_ramp"])
    settled = elapsed >= 0.1
    assert row["stance_knee_loop_error_deg"] == pytest.approx(
        np.degrees(np.abs(knee[samples] - given)[settled].max()), rel=1e-9)


def test_double_support_ends_when_the_com_velocity_is_reached(default_walk):
    """The velocity trigger (the default): the default walker's double support ends inside
    a sample, on one of its tenths, with the plant's COM velocity just past the reference
    (measured: after 24.2 samples, +0.16 %); the velocity reported is the final state's."""
    from pygait.internal.common import MPC_SAMPLE
    from pygait.model import HumanModel, default_subject

    _, out = default_walk
    payload = json.loads((out / "w.json").read_text())
    result = WalkResult.load(out / "w.npz")
    assert payload["mpc"]["dsp_end_trigger"] == "velocity"
    dsp = result.phases[1]
    tenths = (dsp["end"] - dsp["start"]) / MPC_SAMPLE * 10
    assert tenths == pytest.approx(round(tenths), abs=1e-6)
    assert round(tenths) % 10 != 0  # inside a sample: the sample grid cannot end there
    check = payload["steps"][0]["com_velocity"]
    assert 0.0 <= check["error_pct"] < 0.3
    # the plant's COM velocity in the final state (the subject only names the URDF's owner)
    human = HumanModel(default_subject(), urdf=result.urdf)
    velocity = human.com(human.from_coordinates(result.q[-1]),
                         human.from_coordinates(result.v[-1]))[1][0]
    assert velocity == pytest.approx(check["achieved"], rel=1e-9)


def test_phases_run_on_their_own_hand_on_the_walk(default_walk):
    """The phase objects compose: a single support and a double support run by hand on one
    WalkRun hand the plant state on as the walker does (the same step as ``pygait walk
    --steps 1``, to the last digit), and each leaves its phase record and its part of the
    step report."""
    from pygait.control.phases import DoubleSupport, SingleSupport, WalkRun
    from pygait.plant.integrator import Simulator
    from pygait.sim.walker import Walker, WalkSettings
    from pygait.studies.walk import prepare

    _, out = default_walk
    expected = json.loads((out / "w.json").read_text())["steps"][0]
    setup = prepare()
    walker = Walker(setup.subject, setup.params, WalkSettings())
    settings = walker.settings
    sim = Simulator(walker.plant, tolerance=settings.tolerance)
    walk = WalkRun(walker, sim, sim.initial_state(setup.q0, setup.v0), setup.plan, None, 1.0)

    assert SingleSupport(walker, 0).run(walk)  # the swing foot touched down
    ssp = walk.phases[0]
    assert (ssp["kind"], ssp["stance_side"]) == ("ssp", setup.plan.first_stance)
    assert walk.state.t == ssp["end"] > ssp["start"] == 0.0
    report = walk.step_reports[0]
    assert report["step_length"] == expected["step_length"]
    assert "com_velocity" not in report  # the double support's part
    samples = len(walk.rec["time"])
    assert samples == len(walk.solve_ms) and set(walk.rec["phase_index"]) == {0}

    DoubleSupport(walker, 0).run(walk)
    dsp = walk.phases[1]
    assert dsp["kind"] == "dsp" and dsp["start"] == ssp["end"] < dsp["end"] == walk.state.t
    assert dsp["trailing_side"] == ssp["stance_side"]
    assert report["com_velocity"] == expected["com_velocity"]
    assert report["dsp_duration"] == expected["dsp_duration"]
    assert set(walk.rec["phase_index"][samples:]) == {1}


def test_single_support_ends_on_the_datas_time_and_speed(shared_data):
    """The held HAT with a COM-velocity end-point term and the heel's centre-of-pressure
    bound (options, docs/mpc.md): subject01's first single support ends near the data's
    duration (0.453 s) and COM velocity (1.059 m/s); the default plant lands 8.5 % late at
    0.867 m/s. The plan carries the data's velocity ratio, and a plan without one is refused."""
    from dataclasses import replace

    from pygait.data.trial import Trial
    from pygait.model import HumanModel, default_subject
    from pygait.sim.walker import Walker, WalkSettings
    from pygait.studies.walk import WalkSpec, prepare, run_walk

    trial = shared_data / "gait10dof18musc-subject01"
    settings = WalkSettings(ssp_hat="held", ssp_com_velocity_weight=0.3, ssp_heel_cop=True)
    result = run_walk(WalkSpec("fast-ssp", trial=str(trial), steps=1), settings)
    assert result.summary["mpc"]["ssp_com_velocity_weight"] == 0.3
    ssp = result.phases[0]
    measured = next(p for p in Trial.load(trial).phases() if p.kind == "ssp")
    assert ssp["end"] - ssp["start"] == pytest.approx(measured.duration, rel=0.03)
    human = HumanModel(default_subject(), urdf=result.urdf)
    end = int(np.nonzero(result.phase_index == 1)[0][0])  # the double support's first sample
    velocity = human.com(human.from_coordinates(result.q[end]),
                         human.from_coordinates(result.v[end]))[1][0]
    assert velocity == pytest.approx(1.059, rel=0.01)
    assert abs(result.summary["steps"][0]["step_length"]["error_pct"]) < 0.5
    setup = prepare(str(trial))
    assert setup.plan.ssp_end_velocity_ratio == pytest.approx((0.8655, -0.0935), abs=1e-3)
    bare = replace(setup.plan, ssp_end_velocity_ratio=())
    with pytest.raises(ValueError, match="ssp_end_velocity_ratio"):
        Walker(setup.subject, setup.params, settings).walk(setup.q0, setup.v0, bare, steps=1)


def test_plans_carry_the_habitual_trailing_ankle_at_push_off(shared_data):
    """``GaitPlan.dsp_end_trailing_ankle``: the trial's trailing-ankle angle at the end of
    each double support (subject01: -2.8, -4.3, -3.3 deg), the embedded gait's first; a
    walker with the trailing-ankle term refuses a plan without one."""
    from dataclasses import replace

    from pygait.core.coordinates import COORDINATES
    from pygait.data.trial import Trial
    from pygait.sim.plans import default_plan
    from pygait.sim.walker import Walker, WalkSettings
    from pygait.studies.walk import prepare

    trial = Trial.load(shared_data / "gait10dof18musc-subject01")
    setup = prepare(str(shared_data / "gait10dof18musc-subject01"))
    dsp = [p for p in trial.phases() if p.kind == "dsp"]
    expected = [trial.state_at(p.end)[0][COORDINATES.index(f"ankle_angle_{p.trailing_side[0]}")]
                for p in dsp]
    assert len(expected) == 3
    assert setup.plan.dsp_end_trailing_ankle == pytest.approx(expected)
    assert np.degrees(expected) == pytest.approx([-2.78, -4.30, -3.30], abs=0.01)
    assert setup.plan.trailing_ankle_target(5) == pytest.approx(expected[-1])  # repeats
    plan, _coordinates, _rates = default_plan()
    assert np.degrees(plan.dsp_end_trailing_ankle) == pytest.approx([-2.7771], abs=1e-4)
    bare = replace(setup.plan, dsp_end_trailing_ankle=())
    assert bare.trailing_ankle_target(0) is None
    walker = Walker(setup.subject, setup.params, WalkSettings(dsp_trailing_ankle_weight=0.05))
    with pytest.raises(ValueError, match="dsp_end_trailing_ankle"):
        walker.walk(setup.q0, setup.v0, bare, steps=1)


def test_sample_trigger_ends_the_double_support_on_the_sample_grid():
    """``dsp_end_trigger="sample"`` (the fourteenth session's controller): the double
    support lasts whole MPC samples."""
    from pygait.internal.common import MPC_SAMPLE
    from pygait.sim.walker import WalkSettings
    from pygait.studies.walk import WalkSpec, run_walk

    result = run_walk(WalkSpec("grid", steps=1), WalkSettings(dsp_end_trigger="sample"))
    assert result.summary["mpc"]["dsp_end_trigger"] == "sample"
    dsp = result.phases[1]
    samples = (dsp["end"] - dsp["start"]) / MPC_SAMPLE
    assert samples == pytest.approx(round(samples), abs=1e-6)


def test_result_of_version_1_loads_without_anchors(default_walk, tmp_path):
    """A result written before the anchors were recorded loads with NaN anchors."""
    _, out = default_walk
    with np.load(out / "w.npz") as npz:
        arrays = {k: npz[k] for k in npz.files if k not in ("anchors", "meta")}
        meta = json.loads(bytes(npz["meta"]).decode())
    meta["version"] = 1
    old = tmp_path / "v1.npz"
    np.savez_compressed(old, meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8),
                        **arrays)
    back = WalkResult.load(old)
    assert back.anchors.shape == (len(back.time), 4) and np.isnan(back.anchors).all()
    assert np.array_equal(back.q, arrays["q"])


def test_result_reloads_exactly(default_walk, tmp_path):
    _, out = default_walk
    result = WalkResult.load(out / "w.npz")
    assert result.q.shape[1] == 9 and np.all(np.isfinite(result.q))
    again = tmp_path / "again.npz"
    result.save(again)
    back = WalkResult.load(again)
    for name in ARRAY_FIELDS:
        a, b = getattr(result, name), getattr(back, name)
        assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), name  # NaN: no anchor
    assert np.isfinite(result.anchors).any() and np.isnan(result.anchors).any()
    assert back.summary == result.summary and back.phases == result.phases
    kinds = [p["kind"] for p in result.phases]
    assert kinds[0] == "ssp"


def test_result_records_each_plans_prediction(default_walk, tmp_path):
    """Every MPC sample records its kept plan's predicted end-point output: the step length
    in a single support, the COM velocity in a double support, each near its reference
    while the plans reach it. A result written before the field existed loads with NaN."""
    _, out = default_walk
    result = WalkResult.load(out / "w.npz")
    assert result.predicted_end.shape == result.solve_ms.shape
    assert np.all(np.isfinite(result.predicted_end))
    # one solve per recorded sample but the final state's
    assert len(result.solve_ms) == len(result.time) - 1
    phase = result.phase_index[:-1]
    reference = result.references[0]
    for index, key in ((0, "step_length"), (1, "com_velocity")):
        predicted = result.predicted_end[phase == index]
        assert predicted.size > 5
        # measured: median deviations 6e-5 % (step length) and 0.15 % (COM velocity)
        assert np.median(np.abs(predicted / reference[key] - 1.0)) < 0.01, key
    with np.load(out / "w.npz") as npz:
        arrays = {k: npz[k] for k in npz.files if k != "predicted_end"}
    older = tmp_path / "older.npz"
    np.savez_compressed(older, **arrays)
    assert np.isnan(WalkResult.load(older).predicted_end).all()


def test_impossible_step_length_exits_3_with_json(tmp_path, capsys):
    code = main(["walk", "--step-length", "3.0", "--steps", "1", "--quiet", "--json",
                 str(tmp_path / "imp.json")])
    assert code == 3
    payload = json.loads((tmp_path / "imp.json").read_text())
    jsonschema.validate(payload, _schema())
    assert payload["status"] in ("infeasible", "fell")
    if "did not touch down" in payload["message"]:
        # no double support: the COM velocity reported is where the walk stopped, marked
        step = payload["steps"][-1]
        assert step["touched_down"] is False
        assert step["com_velocity"]["at"] == "single_support_end"
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["--steps", "0"], ["--step-length", "-1"],
                                  ["--prosthesis", "spring:abc"], ["--prosthesis", "wood"],
                                  ["--params", "/nonexistent.json"],
                                  ["--json", "/nonexistent/dir/x.json"],
                                  ["--dsp-lead-knee-max", "-5"],
                                  ["--dsp-lead-knee-max", "nan"],
                                  ["--dsp-lead-knee-max", "loose"],
                                  ["--dsp-max-moments", "250,200,120"],
                                  ["--dsp-max-moments", "250,200,120,-1"],
                                  ["--dsp-max-moments", "a,b,c,d"],
                                  ["--ssp-max-moments", "200,150,200"],
                                  ["--ssp-max-moments", "200,150,200,0"],
                                  ["--ssp-max-moments", "200,150,inf,80"],
                                  ["--ssp-touchdown-tolerance", "0"],
                                  ["--ssp-touchdown-tolerance", "nan"]])
def test_bad_input_exits_2(argv, capsys):
    assert main(["walk", "--quiet", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]


def test_bad_dsp_end_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:  # argparse's own choice check, one line
        main(["walk", "--quiet", "--dsp-end", "late"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--dsp-end" in err[0]


def _tool(name: str):
    """A script of ``tools/`` imported as a module (tools are not a package)."""
    import importlib.util
    import sys

    path = Path(__file__).resolve().parents[1] / "tools" / f"{name}.py"
    if str(path.parent) not in sys.path:  # tools import their sibling _paths
        sys.path.append(str(path.parent))
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_energy_audit_balances(default_walk):
    """``tools/energy_audit.py`` on a real walk: the actuators' and passive joints' work
    account for the plant's energy change up to the contacts' share (a few J against the
    ~100 J each side moves per phase), so the moment and rate bookkeeping is consistent."""
    _, out = default_walk
    module = _tool("energy_audit")
    rows = module.audit(out / "w.npz")
    assert [r["kind"] for r in rows][:1] == ["ssp"]
    for row in rows:
        assert row["active_work"] > 50.0  # the actuators drive the walk
        assert row["passive_work"] < -50.0  # Table 2.3's dampers take most of it back
        assert abs(row["contact_and_error"]) < 0.1 * row["active_work"]


def test_tools_rebuild_the_subject_a_walk_used(shared_data):
    """``subject_of_walk``: the diagnostic tools rebuild a saved walk's subject with the
    HAT folded as its summary records; a summary without ``trunk`` (older walks) is the
    model's fold, and no trial is the embedded default subject."""
    from pygait.data import Trial
    from pygait.model import default_subject
    from pygait.studies.walk import subject_of_walk
    from pygait.subject.from_trial import subject_from_trial

    trial = shared_data / "gait10dof18musc-subject01"
    folded = subject_from_trial(Trial.load(trial), trunk="trial").hat.com
    default = subject_from_trial(Trial.load(trial)).hat.com
    assert np.linalg.norm(folded - default) > 0.05  # the premise: the folds differ
    np.testing.assert_allclose(subject_of_walk({"trunk": "trial"}, trial).hat.com, folded)
    np.testing.assert_allclose(subject_of_walk({"trunk": "model"}, trial).hat.com, default)
    np.testing.assert_allclose(subject_of_walk({}, trial).hat.com, default)
    assert subject_of_walk({"trunk": None}, None).name == default_subject().name


def test_model_mismatch_tool(default_walk):
    """``tools/model_mismatch.py`` on a real walk: one row per phase with every sample, and
    one-step COM-velocity errors of the size docs/mpc.md reports (a few mm/s per sample in
    the first step's phases, not tenths: the state maps and models are the walker's)."""
    _, out = default_walk
    module = _tool("model_mismatch")
    rows = module.mismatch(out / "w.npz")
    result = WalkResult.load(out / "w.npz")
    assert [r["kind"] for r in rows] == [p["kind"] for p in result.phases]
    assert rows[0]["samples"] > 40
    for row in rows:
        assert np.all(np.isfinite(row["rms"]))
        assert abs(row["mean"][0]) < 0.03 and row["rms"][0] < 0.05
        # a double support also compares the leading foot's force, sample by sample
        assert ("forces" in row) == (row["kind"] == "dsp")
        if row["kind"] == "dsp":
            assert row["forces"].shape == (row["samples"], 5)
            assert np.all(np.isfinite(row["forces"])) and np.all(row["forces"][:, 4] >= 0)


def test_ssp_rollout_tool(default_walk):
    """``tools/ssp_rollout.py``: the model starts from the plant's state and steps to the
    phase's end; the held HAT follows the plant's COM velocity more closely than the
    dissertation's point mass (subject01: 0.02 against 0.18 m/s 24 samples ahead)."""
    import importlib.util

    _, out = default_walk
    spec = importlib.util.spec_from_file_location(
        "ssp_rollout", Path(__file__).resolve().parents[1] / "tools" / "ssp_rollout.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    result = WalkResult.load(out / "w.npz")
    samples = int(np.sum(result.phase_index == 0))
    errors = {}
    for hat in ("point", "held"):
        rows = module.rollout(out / "w.npz", start=20, ssp_hat=hat)
        assert len(rows) == samples - 20 and rows[0]["model"] == rows[0]["plant"]
        errors[hat] = abs(rows[24]["model"][0] - rows[24]["plant"][0])
    assert errors["held"] < 0.5 * errors["point"], errors
    with pytest.raises(SystemExit, match="not a single support"):
        module.rollout(out / "w.npz", phase=1)


def test_progress_reaches_100_percent_only_at_the_end():
    """Phases may outlast their plan (the free double-support end): the progress callback
    stays below 100 % until the walk is over, never goes backwards, and ends at 100 %."""
    from pygait.studies.walk import WalkSpec, run_walk

    fractions = []
    result = run_walk(WalkSpec("p", steps=1), progress=lambda f, msg: fractions.append(f))
    assert result.summary["steps"][0]["dsp_duration"]["achieved"] > 0
    assert fractions[-1] == 1.0
    assert max(fractions[:-1]) < 1.0
    assert np.all(np.diff(fractions) >= 0)


def test_reference_sensitivity_scales_every_step_and_reports_rows():
    """``tools/reference_sensitivity.py``'s pieces: the plan scaled per step, and a summary
    as a Markdown row (a step without a COM velocity shows '-')."""
    from pygait.control.plan import GaitPlan

    plan = GaitPlan(step_length=(0.6, 0.7), com_velocity=(1.2, 1.3), ssp_duration=(0.45,),
                    dsp_duration=(0.17,))
    scaled = plan.scaled(step_length=0.98, com_velocity=1.02)
    assert scaled.step_length == pytest.approx((0.588, 0.686))
    assert scaled.com_velocity == pytest.approx((1.224, 1.326))
    assert scaled.ssp_duration == plan.ssp_duration and plan.step_length == (0.6, 0.7)
    module = _tool("reference_sensitivity")
    summary = {"status": "infeasible", "steps": [
        {"step_length": {"error_pct": 0.91}, "com_velocity": {"error_pct": -1.59}},
        {"step_length": {"error_pct": -2.0}}]}
    assert module.row("x", summary) == "| x | +0.91 / -1.59 | -2.00 / - | infeasible |"
    other = {"status": "ok", "steps": [
        {"step_length": {"error_pct": 0.31}, "com_velocity": {"error_pct": -0.59}}]}
    lines = module.spread([summary, other], 2)
    assert lines[0] == ("step 1 (n = 2): step_length +0.61 +- 0.42, "
                        "com_velocity -1.09 +- 0.71")
    assert lines[1] == "step 2 (n = 1): step_length -2.00 +- 0.00, com_velocity -"
    # the PD loops and (with a trial) the RMSE, where the summaries have them
    assert module.tracking_and_rmse([summary, other], 2) == []
    tracked = [{**other, "pd_tracking": [{"step": 1, "hat_max_error_deg": h,
                                          "stance_knee_max_error_deg": 2.0 * h}],
                "rmse_deg": {"swing_ankle": {"full": 3.0 * h}}} for h in (1.0, 2.0)]
    assert module.tracking_and_rmse(tracked, 1) == [
        "PD step 1: hat 1.50 +- 0.71 (max 2.00), stance_knee 3.00 +- 1.41 (max 4.00)",
        "full-step RMSE, deg: swing_ankle 4.50 +- 2.12"]
    # the walks' labels follow the perturbations
    assert [module.label(*f) for f in module.perturbations(6, 1e-4)] == [
        "as planned", "COM velocity x 0.9999", "COM velocity x 1.0001",
        "step length x 0.9999", "step length x 1.0001", "COM velocity x 0.9998"]


def test_damping_scan_writes_the_set_and_pads_rows(tmp_path):
    """``tools/damping_scan.py``: the parameter file is Table 2.3 with only the ankle and knee
    damping replaced (it loads as ``--params``), and a walk that ended early gets '-' cells."""
    from pygait.plant.parameters import load_parameter_sets, table_2_3

    module = _tool("damping_scan")
    path = module.parameter_file(tmp_path, 11.0, 20.0)
    params, _ = load_parameter_sets(str(path))
    base = table_2_3("ssp")
    assert params.joints["ankle"].damping == 11.0 and params.joints["knee"].damping == 20.0
    assert params.joints["ankle"].stiffness == base.joints["ankle"].stiffness
    assert params.joints["hip"] == base.joints["hip"] and params.heel == base.heel
    summary = {"status": "fell", "rmse_deg": {}, "pd_tracking": [
        {"stance_knee_max_error_deg": 2.4}],
        "steps": [{"step_length": {"error_pct": 0.5}, "com_velocity": {"error_pct": -1.0}}]}
    assert module.scan_row("11 / 20 | default", summary, 2) == \
        "| 11 / 20 | default | +0.50 / -1.00 | - | fell | 2.4 | - |"
    assert module.floats("10, 27.5") == [10.0, 27.5]


def test_free_ssp_end_meets_the_step_length():
    """``ssp_end="free"``: the single-support MPC also solves for a later and an earlier
    plan end (more NLPs than samples) and the step length lands within 0.5 % of its
    reference (measured +0.13 %; the planned end overshoots by 2.1 %, docs/mpc.md)."""
    from pygait.sim.walker import WalkSettings
    from pygait.studies.walk import WalkSpec, run_walk

    summary = run_walk(WalkSpec("free-ssp", steps=1),
                       WalkSettings(ssp_end="free")).summary
    step = summary["steps"][0]
    assert step["touched_down"]
    assert abs(step["step_length"]["error_pct"]) <= 0.5
    assert summary["mpc"]["nlp_solves"] > summary["mpc"]["solves"]


def test_reference_sensitivity_takes_walk_settings():
    """``--set FIELD=VALUE``: any WalkSettings field, converted to its default's type; an
    unknown field is refused."""
    module = _tool("reference_sensitivity")
    assert module.settings_from(["ssp_end=free", "max_iter=5", "dsp_end_tolerance=0.01"]) == \
        {"ssp_end": "free", "max_iter": 5, "dsp_end_tolerance": 0.01}
    # a boolean field reads its words, not Python's truthiness of a non-empty string
    assert module.settings_from(["moment_continuity=false"]) == {"moment_continuity": False}
    assert module.settings_from(["moment_continuity=on"]) == {"moment_continuity": True}
    with pytest.raises(SystemExit, match="boolean"):
        module.settings_from(["moment_continuity=maybe"])
    with pytest.raises(SystemExit, match="bogus"):
        module.settings_from(["bogus=1"])
    with pytest.raises(SystemExit, match="FIELD=VALUE"):
        module.settings_from(["ssp_end"])
    # an optional number takes 'none'; a value of the wrong type is a message, not a traceback
    assert module.settings_from(["dsp_velocity_ceiling=none", "dsp_velocity_ceiling=0.01"]) \
        == {"dsp_velocity_ceiling": 0.01}
    for pair, message in (("dsp_velocity_ceiling=fast", "a number or 'none'"),
                          ("max_iter=many", "of type int"),
                          ("dsp_max_moments=250,x,60,120", "comma-separated float")):
        with pytest.raises(SystemExit, match=message):
            module.settings_from([pair])


def test_controller_options_map_to_walk_settings():
    """``--dsp-lead-knee-max none`` lifts the bound; the other controller options (the same
    on walk, study and sweep) arrive as the WalkSettings fields they name; options not
    given stay the defaults."""
    import argparse
    import math

    from pygait.cli.walk import controller_arguments, controller_options
    from pygait.core.errors import InputError
    from pygait.sim.walker import WalkSettings

    parser = argparse.ArgumentParser()
    controller_arguments(parser)
    assert controller_options(parser.parse_args([])) == {}
    options = controller_options(parser.parse_args(
        ["--dsp-lead-knee-max", "none", "--ssp-landing", "end",
         "--ssp-touchdown-tolerance", "3", "--dsp-max-moments", "200,120,120,120",
         "--dsp-predictor", "euler", "--stance-knee", "constant",
         "--moment-continuity", "off", "--ssp-max-moments", "200,150,150,80"]))
    assert options == {"dsp_lead_knee_max_deg": math.inf, "ssp_landing": "end",
                       "ssp_touchdown_tolerance": 0.003,
                       "ssp_max_moments": (200.0, 150.0, 150.0, 80.0),
                       "dsp_max_moments": (200.0, 120.0, 120.0, 120.0),
                       "dsp_predictor": "euler", "stance_knee": "constant",
                       "moment_continuity": False}
    assert controller_options(parser.parse_args(
        ["--stance-knee", "pattern", "--moment-continuity", "on", "--ssp-hat", "held",
         "--dsp-end-trigger", "sample", "--dsp-toe-off", "on"])) == {
        "stance_knee": "pattern", "moment_continuity": True, "ssp_hat": "held",
        "dsp_end_trigger": "sample", "dsp_toe_off": True}
    assert controller_options(parser.parse_args(
        ["--max-iter", "12", "--dsp-end", "planned", "--ssp-end", "free",
         "--stance-knee-rate", "on"])) == {
        "max_iter": 12, "dsp_end": "planned", "ssp_end": "free", "stance_knee_rate": True}
    assert controller_options(parser.parse_args(["--stance-knee-rate", "off"])) == {
        "stance_knee_rate": False}
    with pytest.raises(InputError, match="--max-iter must be >= 1"):
        controller_options(parser.parse_args(["--max-iter", "0"]))
    assert controller_options(parser.parse_args(
        ["--ssp-com-velocity-weight", "0.3", "--ssp-heel-cop", "on",
         "--dsp-trailing-min-load", "0.1"])) == {
        "ssp_com_velocity_weight": 0.3, "ssp_heel_cop": True, "dsp_trailing_min_load": 0.1}
    assert controller_options(parser.parse_args(["--dsp-trailing-min-load", "none"])) == {
        "dsp_trailing_min_load": -math.inf}
    assert controller_options(parser.parse_args(["--dsp-lead-path-load", "0.2"])) == {
        "dsp_lead_path_load": 0.2}
    assert controller_options(parser.parse_args(["--dsp-trailing-ankle-weight", "0.05"])) == {
        "dsp_trailing_ankle_weight": 0.05}
    assert controller_options(parser.parse_args(["--dsp-velocity-ceiling", "0.002"])) == {
        "dsp_velocity_ceiling": 0.002}
    assert controller_options(parser.parse_args(["--dsp-velocity-ceiling", "none"])) == {
        "dsp_velocity_ceiling": None}
    for argv, message in ((["--dsp-velocity-ceiling", "-0.1"], "fraction >= 0"),
                          (["--dsp-velocity-ceiling", "inf"], "fraction >= 0"),
                          (["--dsp-velocity-ceiling", "fast"], "fraction >= 0"),
                          (["--ssp-com-velocity-weight", "-1"], "must be >= 0"),
                          (["--ssp-com-velocity-weight", "nan"], "must be >= 0"),
                          (["--dsp-trailing-min-load", "1.5"], "fraction 0-1"),
                          (["--dsp-trailing-min-load", "some"], "fraction 0-1"),
                          (["--dsp-lead-path-load", "1"], "fraction 0-1"),
                          (["--dsp-lead-path-load", "nan"], "fraction 0-1"),
                          (["--dsp-trailing-ankle-weight", "-0.1"], "weight >= 0"),
                          (["--dsp-trailing-ankle-weight", "inf"], "weight >= 0")):
        with pytest.raises(InputError, match=message):
            controller_options(parser.parse_args(argv))
    settings = WalkSettings(**options)
    assert settings.lead_knee_bound_deg is None
    # the CLI spells the choices out (its --help does not import the controller); they are
    # the controller's own
    from pygait.cli.walk import _CHOSEN_AS_GIVEN
    from pygait.control.ssp_mpc import LANDINGS
    from pygait.internal.dsp_contact import CONTACT_METHODS, TRAILING_FEET
    from pygait.sim.walker import DSP_END_TRIGGERS, SSP_HATS, STANCE_KNEE_REFERENCES

    choices = {a.dest: set(a.choices) for a in parser._actions if a.choices}
    assert {name: choices[name] for name in _CHOSEN_AS_GIVEN} == {
        "dsp_end": {"free", "planned"}, "ssp_end": {"free", "planned"},
        "ssp_landing": set(LANDINGS), "dsp_predictor": set(CONTACT_METHODS),
        "stance_knee": set(STANCE_KNEE_REFERENCES), "ssp_hat": set(SSP_HATS),
        "dsp_end_trigger": set(DSP_END_TRIGGERS), "dsp_trailing_foot": set(TRAILING_FEET)}
    assert controller_options(parser.parse_args(["--dsp-trailing-foot", "contact"])) == {
        "dsp_trailing_foot": "contact"}
    assert controller_options(parser.parse_args(["--dsp-lead-knee-max", "30"])) == {
        "dsp_lead_knee_max_deg": 30.0}


def test_rmse_weights_each_sample_by_its_duration(shared_data):
    """The kinematic RMSE is over time: a sample lasting a fifth of the others (a double
    support ended by the velocity trigger) counts a fifth as much."""
    from pygait.analysis.compare import compare_with_trial
    from pygait.core.coordinates import COORDINATES
    from pygait.data import Trial
    from pygait.internal.common import MPC_SAMPLE

    trial = Trial.load(shared_data / "gait10dof18musc-subject01")
    phases = trial.phases()
    ssp = next(p for p in phases if p.kind == "ssp")
    dsp = phases[phases.index(ssp) + 1]
    # a walk that is the trial itself, but for one joint offset by a known error: 1 deg in
    # the single support, and in the double support 2 deg, then 10 deg in its last sample,
    # which lasts a fifth of a sample
    n_ssp, n_dsp = 40, 20
    t_ssp = np.arange(n_ssp) * MPC_SAMPLE
    t_dsp = t_ssp[-1] + MPC_SAMPLE + np.arange(n_dsp) * MPC_SAMPLE
    end = t_dsp[-1] + 0.2 * MPC_SAMPLE
    time = np.concatenate([t_ssp, t_dsp, [end]])
    ssp_end = t_dsp[0]
    span = {"ssp": (0.0, ssp_end), "dsp": (ssp_end, end)}
    measured = {"ssp": ssp, "dsp": dsp}
    kind = ["ssp"] * n_ssp + ["dsp"] * (n_dsp + 1)
    trial_time = [measured[k].start + (t - span[k][0]) / (span[k][1] - span[k][0])
                  * measured[k].duration for t, k in zip(time, kind, strict=True)]
    q = np.array([trial.state_at(min(x, trial.time[-1]))[0] for x in trial_time])
    joint = COORDINATES.index(f"hip_flexion_{ssp.stance_side[0]}")
    offset = np.r_[np.full(n_ssp, 1.0), np.full(n_dsp - 1, 2.0), [10.0], [0.0]]
    q[:, joint] += np.radians(offset)
    rows = len(time)
    result = WalkResult(
        time=time, q=q, v=np.zeros_like(q), tau=np.zeros((rows, 6)),
        tau_passive=np.zeros((rows, 6)), grf=np.zeros((rows, 4, 2)),
        points=np.zeros((rows, 4, 3)),
        phase_index=np.r_[np.zeros(n_ssp), np.ones(n_dsp + 1)].astype(np.int64),
        solve_ms=np.zeros(rows - 1), solve_ok=np.ones(rows - 1, bool), urdf="",
        phases=[{"kind": "ssp", "step": 0, "start": 0.0, "end": ssp_end,
                 "stance_side": ssp.stance_side, "swing_side": dsp.leading_side},
                {"kind": "dsp", "step": 0, "start": ssp_end, "end": end,
                 "leading_side": dsp.leading_side, "trailing_side": ssp.stance_side}])
    rmse = compare_with_trial(result, trial)["rmse_deg"]["stance_hip"]
    assert rmse["ssp"] == pytest.approx(1.0, abs=1e-9)
    dsp_rms = np.sqrt((19 * 2.0 ** 2 + 0.2 * 10.0 ** 2) / 19.2)
    assert rmse["dsp"] == pytest.approx(dsp_rms, abs=1e-9)
    full = np.sqrt((40 * 1.0 + 19 * 4.0 + 0.2 * 100.0) / 59.2)
    assert rmse["full"] == pytest.approx(full, abs=1e-9)


def test_double_support_ends_at_the_plants_toe_off(default_walk):
    """``dsp_toe_off``: the double support ends at the first sample start at which the
    plant's trailing foot carries no load, and says so. Here step 2's double support is run
    from the walk's initial state, whose step-2 trailing foot is the swing foot: in the air
    at the start, it comes down under the plan, and the phase ends when it unloads again
    (measured: after 15 samples of the 20 planned). The default walk (the option off)
    reports its velocity trigger."""
    from pygait.control.phases import DoubleSupport, WalkRun, foot_points
    from pygait.internal.common import MPC_SAMPLE
    from pygait.plant.integrator import Simulator
    from pygait.sim.walker import Walker, WalkSettings
    from pygait.studies.walk import prepare

    _, out = default_walk
    default = json.loads((out / "w.json").read_text())["steps"][0]["dsp_duration"]
    assert default["ended_by"] == "velocity"

    setup = prepare()
    walker = Walker(setup.subject, setup.params, WalkSettings(dsp_toe_off=True))
    sim = Simulator(walker.plant, tolerance=walker.settings.tolerance)
    walk = WalkRun(walker, sim, sim.initial_state(setup.q0, setup.v0), setup.plan, None, 1.0)
    walk.step_reports.append({})  # the single support's part, not run here
    points = foot_points(setup.plan.step(1)["stance_side"])
    assert walk.vertical_load(points) == 0.0
    DoubleSupport(walker, 1).run(walk)
    assert walk.step_reports[-1]["dsp_duration"]["ended_by"] == "toe_off"
    assert walk.vertical_load(points) <= 0.0  # the end state
    loads = np.array([grf[points, 1].sum() for grf in walk.rec["grf"]])
    assert loads[0] == 0.0 and np.all(loads[1:] > 0.0)  # every sample after the first
    phase = walk.phases[-1]
    samples = (phase["end"] - phase["start"]) / MPC_SAMPLE
    assert samples == pytest.approx(len(loads))
    assert samples < setup.plan.step(1)["dsp_duration"] / MPC_SAMPLE
