"""``pygait walk``: the contract (JSON schema, exit codes, result file), on real runs."""

import json

import jsonschema
import numpy as np
import pytest
from conftest import contract_schema

from pygait.cli import main
from pygait.sim.result import ARRAY_FIELDS, WalkResult

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def default_walk(tmp_path_factory):
    out = tmp_path_factory.mktemp("walk")
    code = main(["walk", "--steps", "1", "--quiet", "--json", str(out / "w.json"),
                 "--out", str(out / "w.npz")])
    return code, out


@pytest.fixture(scope="module")
def subject01_walk(shared_data, tmp_path_factory):
    """subject01's first step: the predictive default meets both references in it
    (measured: +0.17 / +0.04 %, its double support ended by the velocity trigger)."""
    out = tmp_path_factory.mktemp("walk_s01")
    code = main(["walk", "--trial", str(shared_data / "gait10dof18musc-subject01"),
                 "--steps", "1", "--quiet", "--json", str(out / "w.json"),
                 "--out", str(out / "w.npz")])
    return code, out


def test_default_walk_follows_the_contract(default_walk):
    code, out = default_walk
    payload = json.loads((out / "w.json").read_text())
    jsonschema.validate(payload, contract_schema("walk"))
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
    # the full effective settings, which --config takes back
    from pygait.control.settings import WalkSettings

    assert WalkSettings.from_dict(payload["settings"]) == WalkSettings()


def test_the_walk_says_where_its_wall_time_went(default_walk):
    _, out = default_walk
    payload = json.loads((out / "w.json").read_text())
    split = payload["time_split_s"]
    assert list(split) == ["build", "model_evaluation", "qp", "sqp_other", "plant",
                           "estimator", "other"]
    assert all(value >= 0.0 for value in split.values())
    assert split["estimator"] == 0.0  # no state noise, no estimate
    assert split["model_evaluation"] > 0.0 and split["qp"] > 0.0 and split["plant"] > 0.0
    assert sum(split.values()) == pytest.approx(payload["wall_time_s"], rel=1e-9)
    assert payload["real_time_factor"] == pytest.approx(
        payload["simulated_time_s"] / payload["wall_time_s"])


def test_pd_tracking_is_reported_and_recomputes_from_the_result(default_walk):
    """``pd_tracking``: per step the largest HAT error and the stance knee's after 0.1 s,
    the same as recomputed from the saved trajectory."""
    _, out = default_walk
    payload = json.loads((out / "w.json").read_text())
    result = WalkResult.load(out / "w.npz")
    (row,) = payload["pd_tracking"]
    ref = result.summary["plan"]
    tilt = result.coordinate("pelvis_tilt")
    in_step = np.isin(result.phase_index, [i for i, p in enumerate(result.phases)
                                           if p["step"] == 0])
    assert row["step"] == 1
    assert row["hat_max_error_deg"] == pytest.approx(
        np.degrees(np.abs(tilt[in_step] - ref["hat_reference"]).max()), rel=1e-9)
    ssp = result.phases[0]
    knee = result.coordinate(f"knee_angle_{ssp['stance_side'][0]}")
    late = (result.phase_index == 0) & (result.time >= ssp["start"] + 0.1)
    # the predictive default holds a constant stance-knee reference (a pattern, stretched
    # over the planned phase, only with the measured prior)
    assert ref["knee_pattern"] == []
    fraction = (result.time[late] - ssp["start"]) / result.references[0]["ssp_duration"]
    pattern = np.full(2, ref["knee_reference"])
    target = np.interp(np.clip(fraction, 0, 1), np.linspace(0, 1, len(pattern)), pattern)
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
    given = np.interp(fraction, np.linspace(0, 1, len(pattern)), pattern)
    ramp = result.settings["pd"]["knee_ramp"]
    given = given + (knee[samples[0]] - pattern[0]) * np.exp(-elapsed / ramp)
    settled = elapsed >= 0.1
    assert row["stance_knee_loop_error_deg"] == pytest.approx(
        np.degrees(np.abs(knee[samples] - given)[settled].max()), rel=1e-9)


def test_double_support_ends_when_the_com_velocity_is_reached(subject01_walk):
    """The velocity trigger (the default): subject01's double support ends inside a
    sample, on one of its tenths, with the plant's COM velocity just past the reference
    (measured: after 21.6 samples, +0.04 %); the velocity reported is the final state's."""
    from pygait.internal.common import MPC_SAMPLE
    from pygait.model import HumanModel, default_subject

    code, out = subject01_walk
    assert code == 0
    payload = json.loads((out / "w.json").read_text())
    result = WalkResult.load(out / "w.npz")
    assert payload["steps"][0]["dsp_duration"]["ended_by"] == "velocity"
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


def test_a_double_support_past_its_reference_and_speeding_up_ends():
    """The overshoot guard: from its second sample on, a walking double support whose
    measured COM velocity is more than OVERSHOOT above its reference and still rising ends
    at once; one past it but slowing down (after a heel strike) goes on."""
    from types import SimpleNamespace

    from pygait.control.phases import OVERSHOOT, DoubleSupport

    def phase(velocity_trigger=True):
        dsp = object.__new__(DoubleSupport)
        dsp.velocity_trigger = velocity_trigger
        dsp.step = SimpleNamespace(com_velocity=1.0)
        dsp.j, dsp.n_end, dsp.ended_by, dsp.guarded = 1, 20, "planned", True
        return dsp

    class Run:
        def __init__(self, velocity):
            self.velocity = velocity

        def com_velocity(self):
            return self.velocity

        @property
        def human(self):  # the sample would go on from here: no plant in this test
            raise AssertionError("the phase did not end")

    fast = 1.0 + 1.5 * OVERSHOOT
    dsp = phase()
    dsp.last_velocity = fast - 0.01
    assert dsp.sample(Run(fast)) and dsp.ended_by == "overshoot"
    slowing = phase()
    slowing.last_velocity = fast + 0.01
    with pytest.raises(AssertionError, match="did not end"):
        slowing.sample(Run(fast))
    braking = phase(velocity_trigger=False)  # a stop's braking has no trigger of either kind
    braking.last_velocity = fast - 0.01
    with pytest.raises(AssertionError, match="did not end"):
        braking.sample(Run(fast))
    slowing_down = phase()  # a planned slow-down brakes instead
    slowing_down.guarded = False
    slowing_down.last_velocity = fast - 0.01
    with pytest.raises(AssertionError, match="did not end"):
        slowing_down.sample(Run(fast))


def test_the_overshoot_guard_is_off_in_a_planned_slow_down():
    """A step whose COM-velocity reference is more than OVERSHOOT below the previous
    step's slows down by plan (the ramp before a stop, a speed change): its single support
    hands over more speed than the reference by design, and its double support has no
    overshoot guard. Small step-to-step changes (a trial's steps) keep it."""
    from pygait.control.phases import OVERSHOOT, overshoot_guarded
    from pygait.control.plan import GaitPlan

    plan = GaitPlan(step_length=0.7, com_velocity=1.2, ssp_duration=0.45, dsp_duration=0.17)
    stopping = plan.ramped(6, stop=True)
    assert [overshoot_guarded(stopping, stopping.step(k)) for k in range(6)] == \
        [True, True, True, False, False, True]
    near = 1.2 / (1.0 + OVERSHOOT)
    trial_like = plan.with_references(com_velocity=(1.2, near + 1e-6, 1.2, near - 1e-6))
    assert [overshoot_guarded(trial_like, trial_like.step(k)) for k in range(4)] == \
        [True, True, True, False]


def _by_hand():
    """The embedded walker's start, to run phases by hand on: (setup, walker, run)."""
    from pygait.control.run import WalkRun
    from pygait.plant.integrator import Simulator
    from pygait.sim.walker import Walker
    from pygait.studies.walk import prepare

    setup = prepare()
    walker = Walker(setup.subject, setup.params)
    sim = Simulator(walker.plant, tolerance=walker.settings.simulation.tolerance)
    return setup, walker, WalkRun(walker.human, sim, sim.initial_state(setup.q0, setup.v0),
                                  walker.fall_detector, None, 1.0)


def test_a_single_support_plans_its_landing_by_its_planned_duration():
    """A step too long to reach in time does not wait for its length: every end the single
    support's MPC weighs lies by the planned duration (or the next sample, once the plant
    lags past it), the bound is met, and the swing foot lands."""
    from dataclasses import replace

    setup, walker, run = _by_hand()
    step = setup.plan.step(0)
    step = replace(step, step_length=1.5 * step.step_length)
    single = walker.single_support(step.stance_side)
    weighed = []
    solve = single.mpc.solve_end_time

    def recorded(x0, candidates, *args, **kwargs):
        weighed.append([single.j + c for c in candidates])
        return solve(x0, candidates, *args, **kwargs)

    single.mpc.solve_end_time = recorded
    single.begin(run, setup.plan, step)
    while not single.sample(run):
        pass
    assert single.end(run).ok  # the swing foot touched down
    latest = [max(single.n_planned, j + 1) for j in range(len(weighed))]
    assert all(max(ends) <= last for ends, last in zip(weighed, latest, strict=True))
    assert any(single.n_planned in ends for ends in weighed)
    assert run.step_reports[0].step_length.achieved < step.step_length


def test_phases_run_by_hand_hand_the_walk_on(default_walk):
    """The phase objects compose: a single support and a double support run by hand on one
    WalkRun (``begin``, ``sample`` until it is over, ``end``) hand the plant state on as
    the phase machine does (the same step as ``pygait walk --steps 1``, to the last digit),
    and each leaves its phase record and its part of the step report."""
    _, out = default_walk
    expected = json.loads((out / "w.json").read_text())["steps"][0]
    setup, walker, run = _by_hand()
    step = setup.plan.step(0)
    single = walker.single_support(step.stance_side)
    single.begin(run, setup.plan, step)
    while not single.sample(run):
        pass
    assert single.end(run).ok  # the swing foot touched down
    ssp = run.phases[0]
    assert (ssp["kind"], ssp["stance_side"]) == ("ssp", setup.plan.first_stance)
    assert run.state.t == ssp["end"] > ssp["start"] == 0.0
    report = run.step_reports[0]
    assert report.to_dict()["step_length"] == expected["step_length"]
    assert report.com_velocity is None  # the double support's part
    samples = len(run.rec["time"])
    assert samples == len(run.solve_ms) and set(run.rec["phase_index"]) == {0}

    double = walker.double_support(step.swing_side)
    with pytest.raises(ValueError, match="lands on the"):  # a phase has its leg roles
        walker.double_support(step.stance_side).begin(run, setup.plan, step)
    double.begin(run, setup.plan, step)
    while not double.sample(run):
        pass
    assert double.end(run).ok
    dsp = run.phases[1]
    assert dsp["kind"] == "dsp" and dsp["start"] == ssp["end"] < dsp["end"] == run.state.t
    assert dsp["trailing_side"] == ssp["stance_side"]
    assert report.to_dict() == expected
    assert set(run.rec["phase_index"][samples:]) == {1}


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


def test_result_records_each_plans_prediction(subject01_walk, tmp_path):
    """Every MPC sample records its kept plan's predicted end-point output: the step length
    in a single support, the COM velocity in a double support, each near its reference
    where the plans reach it (subject01's first step). A result written before the field
    existed loads with NaN."""
    _, out = subject01_walk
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
    jsonschema.validate(payload, contract_schema("walk"))
    assert payload["status"] in ("infeasible", "fell")
    if "did not touch down" in payload["message"]:
        # no double support: the COM velocity reported is where the walk stopped, marked
        step = payload["steps"][-1]
        assert step["touched_down"] is False
        assert step["com_velocity"]["at"] == "single_support_end"
    assert "Traceback" not in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["--steps", "0"], ["--prosthesis", "spring:abc"],
                                  ["--prosthesis", "wood"], ["--params", "/nonexistent.json"],
                                  ["--json", "/nonexistent/dir/x.json"],
                                  ["--max-iter", "0"], ["--config", "/nonexistent.toml"],
                                  ["--trunk", "trial"]])
def test_bad_input_exits_2(argv, capsys):
    assert main(["walk", "--quiet", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]


@pytest.mark.parametrize("argv", [["--step-length", "-1"], ["--step-length", "nan"],
                                  ["--com-velocity", "1.2,x"], ["--trunk", "upright"]])
def test_malformed_arguments_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:  # argparse's own check, one line
        main(["walk", "--quiet", *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and argv[0] in err[0]


def test_a_bad_settings_file_exits_2_naming_the_setting(tmp_path, capsys):
    config = tmp_path / "bad.toml"
    config.write_text("[dsp]\nlead_knee_max_deg = -3\n")
    assert main(["walk", "--quiet", "--config", str(config)]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "dsp.lead_knee_max_deg" in line and "bad.toml" in line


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


def test_a_walk_repeats_from_its_json(tmp_path):
    """``--config walk.json`` repeats the walk that wrote it, its inputs and its settings: the
    same walk again, every array equal (the solver's wall times aside)."""
    code = main(["walk", "--steps", "1", "--step-length", "0.66", "--com-velocity", "1.2",
                 "--push", "0.2:40", "--quiet", "--json", str(tmp_path / "w.json"),
                 "--out", str(tmp_path / "w.npz")])
    payload = json.loads((tmp_path / "w.json").read_text())
    assert payload["walk"]["steps"] == 1 and payload["walk"]["step_length"] == 0.66
    assert payload["walk"]["pushes"] == [{"time_s": 0.2, "force_x_n": 40.0, "force_z_n": 0.0,
                                          "duration_s": 0.1, "body": "pelvis"}]
    again = tmp_path / "again.npz"
    assert main(["walk", "--quiet", "--config", str(tmp_path / "w.json"), "--json",
                 str(tmp_path / "again.json"), "--out", str(again)]) == code
    first, second = WalkResult.load(tmp_path / "w.npz"), WalkResult.load(again)
    for name in ARRAY_FIELDS:
        if name != "solve_ms":
            assert np.array_equal(getattr(first, name), getattr(second, name),
                                  equal_nan=True), name
    assert second.settings == first.settings
    repeated = json.loads((tmp_path / "again.json").read_text())
    assert repeated["walk"] == payload["walk"] and repeated["steps"] == payload["steps"]


def _walk_args(**given):
    """``pygait walk``'s parsed flags that :func:`walk_spec_of` reads, none given but
    ``given``."""
    names = ("trial", "osim", "mass", "height", "params", "steps", "prosthesis", "trunk",
             "prior", "start", "stop", "step_length", "com_velocity", "plant_mismatch",
             "state_noise", "config")
    return {name: None for name in names} | {"push": []} | given


def test_a_repeated_walk_takes_the_flags_given_over_its_own(tmp_path):
    """Flags given replace the recorded walk's values; the subject's flags replace its
    subject together, ``--push`` its pushes; unset flags keep what it recorded."""
    import argparse

    from pygait.cli.walk import walk_spec_of
    from pygait.studies.walk import WalkSpec

    recorded = WalkSpec(key="x", trial="trials/s01", steps=6, step_length=[0.6, 0.7],
                        prosthesis="passive", start="standing", stop=True,
                        pushes=[{"time_s": 1.0, "force_x_n": 50.0}],
                        state_noise={"deg": 0.5, "seed": 3})
    path = tmp_path / "w.json"
    path.write_text(json.dumps({"walk": recorded.inputs()}))
    spec = walk_spec_of(argparse.Namespace(**_walk_args(config=path)))
    assert spec.inputs() == recorded.inputs()
    spec = walk_spec_of(argparse.Namespace(**_walk_args(
        config=path, steps=2, mass=70.0, height=1.7, com_velocity=(1.1, 1.3),
        push=["0.4:-60"], plant_mismatch="0.05:7")))
    assert (spec.trial, spec.mass, spec.height, spec.steps) == (None, 70.0, 1.7, 2)
    assert spec.com_velocity == [1.1, 1.3] and spec.step_length == [0.6, 0.7]
    assert [p["force_x_n"] for p in spec.pushes] == [-60.0]
    assert spec.plant_mismatch == {"fraction": 0.05, "seed": 7}
    assert spec.state_noise == {"deg": 0.5, "seed": 3}
    assert (spec.prosthesis, spec.start, spec.stop) == ("passive", "standing", True)
    # without a walk JSON: WalkSpec's defaults
    assert walk_spec_of(argparse.Namespace(**_walk_args())).inputs() == WalkSpec("w").inputs()


@pytest.mark.parametrize("inputs, message", [
    ({"steps": "x"}, "walk input 'steps': invalid value 'x'"),
    ({"stepz": 1}, "unknown walk input(s): stepz"),
    ({"step_length": [0.6, -1]}, "walk input 'step_length'"),
    ([1, 2], "a walk's inputs must be an object")])
def test_a_bad_recorded_walk_is_bad_input(tmp_path, capsys, inputs, message):
    path = tmp_path / "w.json"
    path.write_text(json.dumps({"walk": inputs}))
    assert main(["walk", "--quiet", "--config", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_walk_help_stays_short(capsys, monkeypatch):
    """A user reads ``pygait walk --help`` whole: it stays under 70 lines (at 80 columns)."""
    monkeypatch.setenv("COLUMNS", "80")
    with pytest.raises(SystemExit) as exit_info:
        main(["walk", "--help"])
    assert exit_info.value.code == 0
    lines = capsys.readouterr().out.splitlines()
    assert 20 < len(lines) < 70


def test_a_decimated_record_keeps_every_nth_sample_and_the_last():
    """``simulation.record_every``: the record keeps samples 0, n, 2n, ... and the walk's
    end, while the moments the next phase starts from are the last commanded ones."""
    from pygait.control.run import WalkRun
    from pygait.model import HumanModel, default_subject
    from pygait.plant.dynamics import Plant
    from pygait.plant.integrator import Simulator
    from pygait.plant.parameters import walking_default

    human = HumanModel(default_subject())
    sim = Simulator(Plant(human, walking_default()))
    state = sim.initial_state(human.standing_configuration(), np.zeros(9))
    run = WalkRun(human, sim, state, lambda s: None, None, 1.0, record_every=3)
    for k in range(7):
        run.state = type(state)(float(k), state.q, state.v, state.anchors)
        run.record(np.full(6, float(k)))
    run.record(run.last_tau(), last=True)
    assert run.rec["time"] == [0.0, 3.0, 6.0, 6.0]
    assert run.samples == 7
    np.testing.assert_array_equal(run.last_moments(("hip_flexion_r",)), [6.0])


def test_record_every_is_checked_and_a_decimated_result_is_refused_by_diagnose(tmp_path,
                                                                              capsys):
    from pygait.control.settings import WalkSettings
    from pygait.core.errors import InputError

    with pytest.raises(InputError, match="record_every must be an integer >= 1"):
        WalkSettings.from_dict({"simulation": {"record_every": 0}})
    config = tmp_path / "s.toml"
    config.write_text("[simulation]\nrecord_every = 4\n")
    out = tmp_path / "w.npz"
    main(["walk", "--steps", "1", "--quiet", "--config", str(config), "--out", str(out)])
    result = WalkResult.load(out)
    assert result.settings["simulation"]["record_every"] == 4
    solves = len(result.solve_ms)
    assert len(result.time) == (solves + 3) // 4 + 1  # samples 0, 4, ... and the end
    assert main(["diagnose", "energy", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "record_every = 1" in err[0]
