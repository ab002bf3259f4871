"""The predictive default: what the controller is told, and nothing else; subjects it was
never tuned on."""

from __future__ import annotations

import json
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest

from pygait.cli import main
from pygait.sim.result import ARRAY_FIELDS, WalkResult

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

TRIAL = "gait10dof18musc-subject01"
RAJAGOPAL = Path(__file__).resolve().parents[2] / "shared" / "models" / "Rajagopal2016.osim"


def _copy_trial(source: Path, target: Path, moments_factor: float) -> Path:
    """The trial folder copied, its inverse-dynamics moments multiplied by
    ``moments_factor`` (0: zeros)."""
    from pygait.data import read_table, write_table

    shutil.copytree(source, target)
    path = target / "subject01_walk_ID.sto"
    table = read_table(path)
    table.data[:, 1:] *= moments_factor
    write_table(table, path)
    return target


#: From here on the trial's kinematics are never read by a one-step walk (its initial state
#: is at the first single support's start, 0.165 s; its references end with the first
#: double support, 0.788 s; the HAT reference is the pelvis tilt's mean, left unchanged).
LATE = 1.9


def _late_kinematics(source: Path, target: Path) -> Path:
    """The trial folder copied, its hip, knee and ankle angles 10 deg larger from
    :data:`LATE` s on."""
    from pygait.data import read_table, write_table

    shutil.copytree(source, target)
    path = target / "subject01_walk_IK.mot"
    table = read_table(path)
    late = table.data[:, 0] >= LATE
    for k, name in enumerate(table.columns):
        if name.startswith(("hip_flexion", "knee_angle", "ankle_angle")):
            table.data[late, k] += 10.0  # degrees
    write_table(table, path)
    return target


@pytest.fixture(scope="module")
def walks(shared_data, tmp_path_factory):
    """One-step predictive walks of subject01 from the trial as it is, with its moments
    zeroed and with them tripled."""
    out = tmp_path_factory.mktemp("blind")
    trials = {"as measured": shared_data / TRIAL,
              "zero moments": _copy_trial(shared_data / TRIAL, out / "zero", 0.0),
              "moments x 3": _copy_trial(shared_data / TRIAL, out / "triple", 3.0)}
    results = {}
    for name, trial in trials.items():
        key = name.replace(" ", "_")
        main(["walk", "--trial", str(trial), "--steps", "1", "--quiet",
              "--out", str(out / f"{key}.npz"), "--json", str(out / f"{key}.json")])
        results[name] = (WalkResult.load(out / f"{key}.npz"),
                         json.loads((out / f"{key}.json").read_text()))
    return results


def test_the_measured_moments_never_reach_the_controller(walks):
    """The predictive walk is bit-identical when the trial's moments are zeroed or tripled:
    they only feed the reported moment RMSE."""
    reference, summary = walks["as measured"]
    for name in ("zero moments", "moments x 3"):
        other, other_summary = walks[name]
        for field in ARRAY_FIELDS:
            if field != "solve_ms":
                assert np.array_equal(getattr(reference, field), getattr(other, field),
                                      equal_nan=True), (name, field)
        assert other_summary["steps"] == summary["steps"]
        assert other_summary["rmse_deg"] == summary["rmse_deg"]
        assert other_summary["moment_rmse_nm"] != summary["moment_rmse_nm"]


def test_the_measured_kinematics_reach_the_controller_only_as_state_and_references(
        walks, shared_data, tmp_path):
    """Kinematics changed where a one-step walk reads neither its initial state nor its
    references leave everything the walker is built from as it was, and the walker is built
    from nothing else.

    What is read moves a little: the trial's 6 Hz zero-phase low-pass and its cubic spline
    have global support, so a change 1.1 s after the last value read still moves it
    (measured: the COM-velocity reference by 7e-8 m/s, the initial joint rates by 8e-11
    rad/s); a change that steered the walk would move it by the order of the 10 deg added.
    The closed walk itself is not compared across the two trials: the MPC's discrete
    choices (iteration limits, the free end's candidates) amplify a 7e-8 m/s difference to
    1e-6-1e-2 rad, depending on the machine."""
    from pygait.sim.walker import Walker
    from pygait.studies.walk import prepare, walk_settings

    measured = prepare(str(shared_data / TRIAL))
    late = prepare(str(_late_kinematics(shared_data / TRIAL, tmp_path / "late")))
    assert late.params == measured.params
    assert pickle.dumps(late.subject) == pickle.dumps(measured.subject)
    first, other = measured.plan.step(0), late.plan.step(0)
    assert (other.stance_side, other.ssp_duration, other.dsp_duration) == (
        first.stance_side, first.ssp_duration, first.dsp_duration)
    assert other.step_length == pytest.approx(first.step_length, rel=1e-6)
    assert other.com_velocity == pytest.approx(first.com_velocity, rel=1e-6)
    assert (late.plan.hat_reference, late.plan.knee_reference, late.plan.knee_pattern) == (
        measured.plan.hat_reference, measured.plan.knee_reference, measured.plan.knee_pattern)
    np.testing.assert_allclose(late.q0, measured.q0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(late.v0, measured.v0, rtol=0, atol=1e-8)
    # the walker of the changed trial, given the first trial's plan and state, walks the
    # first trial's walk bit for bit: nothing else of the trial reaches it
    walker = Walker(late.subject, late.params, walk_settings(None))
    other_walk = walker.walk(measured.q0, measured.v0, measured.plan, steps=1)
    reference, _ = walks["as measured"]
    for field in ARRAY_FIELDS:
        if field != "solve_ms":
            assert np.array_equal(getattr(reference, field), getattr(other_walk, field),
                                  equal_nan=True), field


def test_the_walk_json_says_what_the_controller_was_given(walks):
    _, summary = walks["as measured"]
    assert summary["prior"] == "effort"
    assert summary["controller_inputs"] == ["subject", "passive_parameters", "initial_state",
                                            "step_length", "com_velocity", "phase_durations",
                                            "posture_references"]
    assert summary["plan"]["knee_pattern"] == []
    errors = [abs(s[k]["error_pct"]) for s in summary["steps"]
              for k in ("step_length", "com_velocity")]
    assert summary["references"] == {"max_abs_error_pct": pytest.approx(max(errors)),
                                     "within_0_5_pct": [sum(e <= 0.5 for e in errors), 2]}
    assert set(summary["rmse_step_deg"]) <= set(summary["rmse_deg"])
    for key in ("iteration_limit", "constraints_violated"):
        assert 0 <= summary["mpc"][key] <= summary["mpc"]["solves"]


def test_the_measured_prior_is_told_the_trials_moments(shared_data):
    from pygait.sim.plans import controller_inputs
    from pygait.studies.walk import prepare

    effort = prepare(str(shared_data / TRIAL))
    measured = prepare(str(shared_data / TRIAL), prior="measured")
    assert effort.plan.nominal == {} and effort.plan.knee_pattern == ()
    assert set(measured.plan.nominal) == {"ssp", "dsp"} and len(measured.plan.knee_pattern) > 10
    assert controller_inputs("measured")[-2:] == ["measured_moments", "measured_stance_knee"]
    # everything else the controller is told is the same
    assert measured.plan.step(0) == effort.plan.step(0)
    assert measured.plan.hat_reference == effort.plan.hat_reference
    np.testing.assert_array_equal(measured.q0, effort.q0)


def test_whole_step_rmse_counts_a_phase_that_lasts_too_long(shared_data):
    """Heel strike to heel strike on one time axis: the trial replayed as a walk has no
    error; the same replay with its double support stretched by 20 % has an error the
    per-phase RMSE does not see."""
    from pygait.analysis.compare import compare_with_trial, whole_step_rmse
    from pygait.data import Trial
    from pygait.viz.replay import result_from_trial

    trial = Trial.load(shared_data / TRIAL)
    replay = result_from_trial(trial)
    exact = whole_step_rmse(replay, trial)
    assert exact["step_times"] and max(exact["rmse_step_deg"].values()) < 0.5
    for times in exact["step_times"]:
        assert times["walk_s"] == pytest.approx(times["data_s"], abs=0.01)
    # stretch the walk's clock in every double support by 20 %
    stretched = result_from_trial(trial)
    time, shift = stretched.time.copy(), 0.0
    for i, phase in enumerate(stretched.phases):
        start = phase["start"] + shift
        if phase["kind"] == "dsp":
            shift += 0.2 * (phase["end"] - phase["start"])
        phase["start"], phase["end"] = start, phase["end"] + shift
        mask = stretched.phase_index == i
        time[mask] = start + (stretched.time[mask] - stretched.time[mask][0]) * (
            1.2 if phase["kind"] == "dsp" else 1.0)
    stretched.time = time
    late = whole_step_rmse(stretched, trial)
    assert max(late["rmse_step_deg"].values()) > 2.0
    # the per-phase RMSE, each phase normalised on its own, sees a fraction of it
    after = compare_with_trial(stretched, trial)["rmse_deg"]
    assert max(row["full"] for row in after.values()) < 0.5 * max(
        late["rmse_step_deg"].values())


def test_passive_parameters_carry_over_by_dynamic_similarity():
    """Joint stiffness scales with m L, damping with m L^1.5, contact stiffness with m / L
    and damping with m / sqrt(L); a set carried to a subject and back is the same."""
    from pygait.plant.parameters import table_2_3

    base = table_2_3()
    big = base.scaled(2.0, 1.21)
    assert big.joints["knee"].stiffness == pytest.approx(base.joints["knee"].stiffness * 2.42)
    assert big.joints["knee"].damping == pytest.approx(base.joints["knee"].damping * 2 * 1.331)
    assert big.heel.vertical_stiffness == pytest.approx(base.heel.vertical_stiffness * 2 / 1.21)
    assert big.toe.vertical_damping == pytest.approx(base.toe.vertical_damping * 2 / 1.1)
    assert big.heel.friction == base.heel.friction
    back = big.scaled(0.5, 1 / 1.21)
    assert back.joints["ankle"].damping == pytest.approx(base.joints["ankle"].damping)


def test_the_embedded_gait_scales_with_the_leg_by_froude():
    """A walker with twice the leg length: step length x 2, speed x sqrt 2, phases and
    angular rates x 1 / sqrt 2, joint angles the same."""
    from dataclasses import replace

    from pygait.model import default_subject
    from pygait.sim.plans import default_plan

    subject = default_subject()
    plan, angles, rates = default_plan(subject)
    longer = replace(subject, knee_offset=2 * subject.knee_offset,
                     ankle_offset=2 * subject.ankle_offset, heel=2 * subject.heel,
                     toe=2 * subject.toe)
    assert longer.leg_length == pytest.approx(2 * subject.leg_length)
    plan2, angles2, rates2 = default_plan(longer)
    step, step2 = plan.step(0), plan2.step(0)
    assert step2.step_length == pytest.approx(2 * step.step_length)
    assert step2.com_velocity == pytest.approx(np.sqrt(2) * step.com_velocity)
    assert step2.ssp_duration == pytest.approx(step.ssp_duration / np.sqrt(2))
    assert angles2 == angles
    assert rates2["knee_angle_r"] == pytest.approx(rates["knee_angle_r"] / np.sqrt(2))
    assert rates2["pelvis_tx"] == pytest.approx(rates["pelvis_tx"] * np.sqrt(2))


@pytest.mark.parametrize("source", ["rajagopal", "winter", "default"])
def test_a_subject_without_a_trial_stands_on_the_ground(source):
    """The initial state of a walker without a trial (a model of another family, Winter's
    tables, the embedded walker): its contact springs carry the body weight statically
    (within 5 %), on its stance foot, the swing foot clear."""
    from pygait.model import HumanModel, foot_points
    from pygait.plant.dynamics import Plant
    from pygait.studies.walk import prepare

    if source == "rajagopal" and not RAJAGOPAL.is_file():
        pytest.skip(f"no {RAJAGOPAL}")
    kwargs = {"rajagopal": {"osim": RAJAGOPAL}, "winter": {"mass": 95.0, "height": 1.62},
              "default": {}}[source]
    setup = prepare(**kwargs)
    human = HumanModel(setup.subject)
    plant = Plant(human, setup.params)
    _, fz = plant.contact_forces(setup.q0, 0 * setup.v0, plant.initial_anchors(setup.q0))
    weight = setup.subject.mass * 9.81
    assert fz.sum() == pytest.approx(weight, rel=0.05)
    swing = foot_points("right" if setup.plan.first_stance == "left" else "left")
    assert fz[swing].sum() == 0.0


def test_bad_subject_arguments_exit_2(capsys):
    for argv in (["--mass", "70"], ["--osim", "/nonexistent.osim"],
                 ["--mass", "-5", "--height", "1.7"],
                 ["--osim", str(RAJAGOPAL), "--mass", "70", "--height", "1.7"],
                 ["--mass", "70", "--height", "1.7", "--prior", "measured"]):
        assert main(["walk", "--quiet", *argv]) == 2, argv
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 5 and not any("Traceback" in line for line in lines)


def test_population_specs_span_the_grid():
    from pygait.studies.population import BMIS, HEIGHTS, population_specs, population_summary

    specs = population_specs(steps=3)
    assert len(specs) == len(HEIGHTS) * len(BMIS) == 12
    for spec in specs:
        assert spec.mass == pytest.approx(spec.meta["bmi"] * spec.height ** 2, abs=1e-3)
        assert spec.trial is None and spec.steps == 3
    rows = [{"status": "ok", "steps": [{"step_length": {"error_pct": 0.2},
                                        "com_velocity": {"error_pct": -0.7}}]},
            {"status": "fell", "steps": []}]
    assert population_summary(rows) == {"ok": [1, 2], "within_0_5_pct": [1, 2],
                                        "max_abs_error_pct": 0.7}
