"""Studies (issue 6): speed presets, prosthesis default, study and sweep commands."""

from __future__ import annotations

import csv
import json
import math
import time

import numpy as np
import pytest

from pygait.cli import main
from pygait.core.errors import InputError
from pygait.plant.prosthesis import (
    DEFAULT_SPRING_STIFFNESS,
    SPRING_REFERENCE_SUBJECT,
    default_spring_stiffness,
    parse_prosthesis,
)
from pygait.studies import prosthesis as pros
from pygait.studies import speeds

STATUSES = {"ok", "fell", "infeasible", "error"}


# ---------------------------------------------------------------------- speeds
def test_relation_reproduces_the_dissertation_references():
    ss = speeds.SpeedReference("ssws", 1.3854, 0.7345)
    slow, mid, fast = (speeds.preset(n, ss) for n in speeds.PRESETS)
    assert (slow.com_velocity, mid.com_velocity, fast.com_velocity) == pytest.approx(
        (1.2, 1.3854, 1.6), abs=1e-12)
    # Table 7.1 (Tables 7.2-7.3 for the fourth digit)
    assert slow.step_length == pytest.approx(0.6664, abs=1e-4)
    assert mid.step_length == pytest.approx(0.7345, abs=1e-12)
    assert fast.step_length == pytest.approx(0.8134, abs=1e-4)


def test_relation_constants_are_the_least_squares_line():
    v, length = np.array(speeds.DISSERTATION_POINTS).T
    slope, intercept = np.polyfit(v, length, 1)
    assert speeds.SLOPE == pytest.approx(slope, abs=1e-4)
    assert speeds.INTERCEPT == pytest.approx(intercept, abs=1e-4)
    assert speeds.ALPHA + speeds.BETA == pytest.approx(1.0)
    assert speeds.BETA == pytest.approx(0.6932, abs=1e-4)
    assert speeds.PRESET_RATIOS["fast"] == pytest.approx(1.6 / 1.3854)


def test_presets_scale_with_the_subject_and_free_references():
    ss = speeds.SpeedReference("ssws", 1.2, 0.65)
    assert speeds.step_length_at(1.2, ss) == pytest.approx(0.65)
    fast = speeds.preset("fast", ss)
    assert fast.com_velocity == pytest.approx(1.2 * 1.6 / 1.3854)
    # the relative relation: L/L_ss - 1 = BETA (v/v_ss - 1)
    assert fast.step_length / 0.65 - 1 == pytest.approx(speeds.BETA * (1.6 / 1.3854 - 1))
    free = speeds.speed_reference("1.4:0.75", ss)
    assert (free.com_velocity, free.step_length) == (1.4, 0.75)
    by_speed = speeds.speed_reference("1.5", ss)
    assert by_speed.step_length == pytest.approx(0.65 * (speeds.ALPHA + speeds.BETA * 1.5 / 1.2))
    assert [r.name for r in speeds.parse_speeds("slow, ssws,fast", ss)] == list(speeds.PRESETS)
    for bad in ("walk", "-1", "1:2:3", "0:0.5", "nan"):
        with pytest.raises(ValueError):
            speeds.speed_reference(bad, ss)
    with pytest.raises(ValueError):
        speeds.parse_speeds("slow,slow", ss)


def test_self_selected_is_the_mean_of_the_plan():
    from pygait.sim.plans import default_plan

    plan = default_plan()[0]
    ss = speeds.self_selected(plan)
    assert ss.com_velocity == pytest.approx(float(np.mean(plan.com_velocity)))
    assert ss.step_length == pytest.approx(float(np.mean(plan.step_length)))


def _fake_result(scale: float):
    """A two-phase walk whose knee flexion and moments grow with ``scale``."""
    from pygait.core.coordinates import COORDINATES
    from pygait.sim.result import WalkResult

    n = 61
    t = np.linspace(0.0, 0.6, n)
    q = np.zeros((n, 9))
    s = np.sin(np.pi * t / 0.6)
    hips = [COORDINATES.index(c) for c in ("hip_flexion_r", "hip_flexion_l")]
    knees = [COORDINATES.index(c) for c in ("knee_angle_r", "knee_angle_l")]
    q[:, hips] = 0.3 * s[:, None]  # the same at every speed
    q[:, knees] = scale * 1.0 * s[:, None]
    tau = np.zeros((n, 6))
    tau[:, [j - 3 for j in hips + knees]] = scale * 50.0 * np.sin(2 * np.pi * t / 0.6)[:, None]
    phase = (t >= 0.45).astype(np.int64)
    phases = [{"kind": "ssp", "step": 0, "start": 0.0, "end": 0.45, "stance_side": "left",
               "swing_side": "right"},
              {"kind": "dsp", "step": 0, "start": 0.45, "end": 0.6, "leading_side": "right",
               "trailing_side": "left"}]
    return WalkResult(time=t, q=q, v=np.zeros_like(q), tau=tau, tau_passive=np.zeros_like(tau),
                      grf=np.zeros((n, 4, 2)), points=np.zeros((n, 4, 3)), phase_index=phase,
                      solve_ms=np.zeros(0), solve_ok=np.zeros(0, bool), urdf="", phases=phases)


def test_speed_trends_on_synthetic_walks():
    results = {"slow": _fake_result(0.8), "ssws": _fake_result(1.0), "fast": _fake_result(1.2)}
    tr = speeds.speed_trends(results)
    assert tr["speeds"] == ["slow", "ssws", "fast"] and tr["skipped"] == []
    angle = tr["hip_ankle_angle_rms_deg"]
    assert angle["holds"] is True and angle["max"] == pytest.approx(0.0, abs=1e-9)
    knee = tr["swing_knee_peak_flexion_deg"]
    assert knee["holds"] is True
    assert knee["per_speed"]["fast"] == pytest.approx(math.degrees(1.2), rel=1e-3)
    moments = tr["peak_moments_nm"]
    assert moments["holds"] is True and moments["knee"]["per_speed"]["ssws"] == pytest.approx(
        50.0, rel=1e-3)
    # reversed order: nothing increases, the angles are still speed-independent
    rev = speeds.speed_trends(results, order=["fast", "ssws", "slow"])
    assert rev["swing_knee_peak_flexion_deg"]["holds"] is False
    assert rev["peak_moments_nm"]["holds"] is False
    assert rev["hip_ankle_angle_rms_deg"]["holds"] is True
    one = speeds.speed_trends({"ssws": _fake_result(1.0)})
    assert one["swing_knee_peak_flexion_deg"]["holds"] is None


# ---------------------------------------------------------------------- prosthesis
@pytest.mark.parametrize("spec, expected", [
    ("none", None),
    ("passive", ("passive", "right", 0.0)),
    ("passive:left", ("passive", "left", 0.0)),
    ("spring", ("spring", "right", None)),
    ("spring:", ("spring", "right", None)),
    ("spring:300", ("spring", "right", 300.0)),
    ("spring:300:left", ("spring", "left", 300.0)),
    ("spring::left", ("spring", "left", None)),
    ("spring:0", ("spring", "right", 0.0)),
])
def test_parse_prosthesis(spec, expected):
    assert parse_prosthesis(spec) == expected


@pytest.mark.parametrize("spec", ["spring:abc", "spring:-5", "spring:inf", "spring:1:up",
                                  "spring:1:left:x", "passive:middle", "none:left", "wood"])
def test_parse_prosthesis_rejects(spec):
    with pytest.raises(InputError):
        parse_prosthesis(spec)


def test_default_spring_scales_with_mass_times_height():
    from pygait.studies.walk import prepare

    assert default_spring_stiffness(*SPRING_REFERENCE_SUBJECT) == DEFAULT_SPRING_STIFFNESS
    assert default_spring_stiffness(60.0, 1.6) == pytest.approx(
        DEFAULT_SPRING_STIFFNESS * 60.0 * 1.6 / (72.6 * 1.8034), rel=1e-12)
    # a walk's default spring is its subject's, an explicit one is kept
    small = prepare(None, prosthesis="spring::left", mass=50.0, height=1.55)
    assert small.prosthesis == ("spring", "left", default_spring_stiffness(50.0, 1.55))
    assert small.params.joint("ankle", "l").stiffness == pytest.approx(
        default_spring_stiffness(50.0, 1.55))
    assert prepare(None, prosthesis="spring:300", mass=50.0, height=1.55).prosthesis == (
        "spring", "right", 300.0)
    assert prepare(None, prosthesis="spring").prosthesis == (
        "spring", "right", DEFAULT_SPRING_STIFFNESS)


def test_default_spring_and_its_source(shared_data):
    from pygait.data import Trial

    assert DEFAULT_SPRING_STIFFNESS == 540.0
    assert pros.VARIANTS["spring"] == "spring::right"
    trial = Trial.load(shared_data / "gait10dof18musc-subject01")
    right = pros.ankle_quasi_stiffness(trial, "right")
    left = pros.ankle_quasi_stiffness(trial, "left")
    assert right == pytest.approx([618.1], abs=1.0)
    assert left == pytest.approx([461.0], abs=1.0)
    assert np.mean(right + left) == pytest.approx(DEFAULT_SPRING_STIFFNESS, abs=1.0)


def test_prosthesis_checks_logic():
    def row(variant, role, err):
        return {"variant": variant, "prosthesis_role": role,
                "com_velocity": {"reference": 1.0, "achieved": 1 + err / 100,
                                 "error_pct": err}}

    rows = [row("none", "stance", -1.0), row("none", "swing", -2.0),
            row("passive", "stance", -42.6), row("passive", "swing", 1.2),
            row("spring", "stance", -23.4), row("spring", "swing", -3.4)]
    c = pros.prosthesis_checks(rows)
    assert c["passive_stance_short"]["holds"] and c["spring_stance_short"]["holds"]
    assert c["spring_reduces_shortfall"]["holds"]
    assert c["intact_barely_affected"]["holds"]
    assert c["intact_barely_affected"]["change_pct_points"]["passive"] == pytest.approx(3.2)
    c = pros.prosthesis_checks(rows[:3])
    assert c["spring_reduces_shortfall"]["holds"] is None


# ---------------------------------------------------------------------- runner
def test_run_point_never_raises(tmp_path):
    from pygait.studies.sweep import run_point
    from pygait.studies.walk import WalkSpec

    row = run_point(WalkSpec(key="bad", trial=str(tmp_path / "missing")).to_dict())
    assert row["status"] == "error" and row["key"] == "bad" and row["message"]
    row = run_point({"key": "x", "no_such_field": 1})
    assert row["status"] == "error" and "invalid specification" in row["message"]
    row = run_point(WalkSpec(key="p", prosthesis="wood"))
    assert row["status"] == "error" and "prosthesis" in row["message"]


def test_a_walk_in_a_dask_worker_uses_no_helper_thread(tmp_path, monkeypatch):
    from pygait.control.mpc import EndPointMPC
    from pygait.studies import sweep
    from pygait.studies.walk import WalkSpec

    monkeypatch.setattr(EndPointMPC, "concurrent_candidates", True)
    sweep.run_point(WalkSpec(key="here", trial=str(tmp_path / "missing")))
    assert EndPointMPC.concurrent_candidates  # outside a worker: untouched
    monkeypatch.setattr(sweep, "_in_dask_worker", lambda: True)
    row = sweep.run_point(WalkSpec(key="worker", trial=str(tmp_path / "missing")))
    assert row["status"] == "error" and not EndPointMPC.concurrent_candidates


@pytest.mark.parametrize("argv", [
    ["--prosthesis-stiffness", "abc", "--speed", "ssws"],
    ["--prosthesis-stiffness", "-1", "--speed", "ssws"],
    ["--prosthesis-stiffness", "0,0", "--speed", "ssws"],
    ["--prosthesis-stiffness", "0", "--speed", "warp"],
    ["--prosthesis-stiffness", "0", "--speed", "ssws", "--workers", "0"],
    ["--prosthesis-stiffness", "0", "--speed", "ssws", "--trial", "/nonexistent/trial"],
    ["--prosthesis-stiffness", "0", "--speed", "ssws", "--max-iter", "0"],
    ["--prosthesis-stiffness", "0", "--speed", "ssws", "--config", "/nonexistent.toml"],
])
def test_sweep_bad_input_exits_2(argv, tmp_path, capsys):
    assert main(["sweep", *argv, "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    assert not (tmp_path / "o" / "runs").exists()


def test_sweep_on_local_cluster_and_resume(tmp_path, capfd):
    out = tmp_path / "sweep"
    # a setting at its default value: the full settings reach every row, and walk the same
    from pygait.control.settings import WalkSettings

    argv = ["sweep", "--prosthesis-stiffness", "0,540", "--speed", "slow,ssws", "--steps", "1",
            "--workers", "2", "--out", str(out), "--max-iter", "8"]
    code = main(argv)
    summary = json.loads((out / "sweep.json").read_text())
    rows = summary["rows"]
    assert len(rows) == 4
    assert all(r["settings"] == WalkSettings().to_dict() for r in rows)
    assert summary["grid"]["settings"] == WalkSettings().to_dict()
    assert {(r["stiffness_nm_per_rad"], r["speed"]) for r in rows} == {
        (0.0, "slow"), (0.0, "ssws"), (540.0, "slow"), (540.0, "ssws")}
    assert all(r["status"] in STATUSES for r in rows)
    assert code == (0 if all(r["status"] == "ok" for r in rows) else 3)
    for r in rows:
        assert r["references"]["com_velocity"] > 0 and r["wall_time_s"] >= 0
        if r["status"] != "error":
            assert len(r["steps"]) == 1 and "achieved" in r["steps"][0]["step_length"]
    slow = [r for r in rows if r["speed"] == "slow"][0]
    ssws = [r for r in rows if r["speed"] == "ssws"][0]
    assert slow["references"]["com_velocity"] < ssws["references"]["com_velocity"]
    with (out / "sweep.csv").open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == 4 and {t["status"] for t in table} <= STATUSES
    assert "step1_com_velocity_error_pct" in table[0]
    assert sorted(p.name for p in (out / "runs").glob("*.json")) == [
        "k0_slow.json", "k0_ssws.json", "k540_slow.json", "k540_ssws.json"]
    assert (out / "sweep_shortfall.png").stat().st_size > 1000
    printed = capfd.readouterr()
    assert "qpOASES" not in printed.out + printed.err
    assert "[####" not in printed.out + printed.err and "\r" not in printed.err
    # the same command again: every run is read back, nothing is walked
    t0 = time.perf_counter()
    assert main(argv + ["--quiet"]) == code
    assert time.perf_counter() - t0 < 15.0
    again = json.loads((out / "sweep.json").read_text())
    assert len(again["skipped"]) == 4 and again["ran"] == [] and again["workers"] == 0
    assert again["rows"] == rows
    # a row from other code or settings (another fingerprint) is walked again
    stale = out / "runs" / "k540_ssws.json"
    row = json.loads(stale.read_text())
    stale.write_text(json.dumps({**row, "fingerprint": "0" * 16}))
    main(argv + ["--quiet"])
    third = json.loads((out / "sweep.json").read_text())
    assert third["ran"] == ["k540_ssws"] and len(third["skipped"]) == 3
    assert json.loads(stale.read_text())["fingerprint"] == row["fingerprint"]


def test_run_fingerprint_follows_what_the_result_depends_on():
    from pygait.studies.sweep import run_fingerprint
    from pygait.studies.walk import WalkSpec

    base = WalkSpec("a", params="table2.3", steps=2, prosthesis="passive")
    assert run_fingerprint(base) == run_fingerprint(WalkSpec("b", params="table2.3", steps=2,
                                                             prosthesis="passive",
                                                             meta={"speed": "x"}))
    for other in (WalkSpec("a", params="subject01", steps=2, prosthesis="passive"),
                  WalkSpec("a", params="table2.3", steps=1, prosthesis="passive"),
                  WalkSpec("a", params="table2.3", steps=2, prosthesis="none"),
                  WalkSpec("a", params="table2.3", steps=2, prosthesis="passive",
                           com_velocity=1.1),
                  WalkSpec("a", params="table2.3", steps=2, prosthesis="passive",
                           settings={"dsp": {"lead_knee_max_deg": 30.0}}),
                  WalkSpec("a", params="table2.3", steps=2, prosthesis="passive",
                           trunk="trial")):
        assert run_fingerprint(other) != run_fingerprint(base)
    # a setting given at its default value walks the same: the same fingerprint
    assert run_fingerprint(WalkSpec("a", params="table2.3", steps=2, prosthesis="passive",
                                    settings={"solver": {"max_iter": 8}})) == run_fingerprint(base)


def test_walk_settings_from_plain_values():
    """A specification's settings survive JSON (tuples come back as lists) and a name that
    is not a setting is refused; run_point records a bad one as an error row."""
    import json

    from pygait.control.settings import WalkSettings
    from pygait.core.errors import InputError
    from pygait.studies.sweep import run_point
    from pygait.studies.walk import WalkSpec, walk_settings

    spec = WalkSpec("a", settings={"ssp": {"max_moments": (200.0, 150.0, 200.0, 80.0)},
                                   "dsp": {"lead_knee_max_deg": 30.0}})
    back = WalkSpec.from_dict(json.loads(json.dumps(spec.to_dict())))
    settings = walk_settings(back.settings)
    assert settings.ssp.max_moments == (200.0, 150.0, 200.0, 80.0)
    assert settings.dsp.lead_knee_max_deg == 30.0 and settings.pd == WalkSettings().pd
    assert walk_settings() == WalkSettings()
    with pytest.raises(InputError, match="no_such"):
        walk_settings({"no_such": 1})
    row = run_point(WalkSpec("bad", settings={"no_such": 1}))
    assert row["status"] == "error" and "no_such" in row["message"]
    assert row["settings"] == {"no_such": 1}


# ---------------------------------------------------------------------- study
def test_study_bad_input_exits_2(tmp_path, capsys):
    assert main(["study", "speeds", "--trial", str(tmp_path / "none"), "--out",
                 str(tmp_path / "o")]) == 2
    assert main(["study", "speeds", "--steps", "0", "--out", str(tmp_path / "o")]) == 2
    assert main(["study", "speeds", "--repeats", "0", "--out", str(tmp_path / "o")]) == 2
    assert main(["study", "speeds", "--max-iter", "-1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "--repeats must be >= 1" in err and "solver.max_iter" in err
    assert "Traceback" not in err


@pytest.mark.slow
def test_study_speeds_default_walker(tmp_path, capfd):
    out = tmp_path / "speeds"
    code = main(["study", "speeds", "--steps", "1", "--quiet", "--repeats", "2",
                 "--out", str(out)])
    payload = json.loads((out / "table.json").read_text())
    runs = payload["runs"]
    assert [r["label"] for r in runs] == ["slow", "ssws", "fast"]
    assert all(r["status"] in STATUSES for r in runs)
    # --repeats 2: one repeat per speed, its COM-velocity reference nudged by 0.01 %
    rep = payload["repeats"]
    assert [r["label"] for r in rep["runs"]] == ["slow~1", "ssws~1", "fast~1"]
    for base, again in zip(runs, rep["runs"], strict=True):
        assert again["references"]["com_velocity"] == \
            pytest.approx(base["references"]["com_velocity"] * (1 - 1e-4))
        assert again["references"]["step_length"] == base["references"]["step_length"]
        sp = rep["spread"][base["label"]]
        assert sp["walks"] == 2
        assert sp["ok"] == sum(r["status"] == "ok" for r in (base, again))
        if base["steps"] and again["steps"]:
            errors = [r["steps"][0]["step_length"]["error_pct"] for r in (base, again)]
            assert sp["steps"][0]["step_length"]["mean"] == pytest.approx(np.mean(errors))
    assert (out / "runs" / "slow~1.json").is_file()
    assert not (out / "runs" / "slow~1.npz").exists()
    everything = runs + rep["runs"]
    assert payload["failed"] == [r["label"] for r in (runs[0], rep["runs"][0], runs[1],
                                                      rep["runs"][1], runs[2], rep["runs"][2])
                                 if r["status"] != "ok"]
    assert code == (0 if all(r["status"] == "ok" for r in everything) else 3)
    ss = payload["self_selected"]
    for r in runs:
        ref = speeds.preset(r["label"], speeds.SpeedReference("ssws", ss["com_velocity"],
                                                              ss["step_length"]))
        assert r["references"]["com_velocity"] == pytest.approx(ref.com_velocity)
        assert r["references"]["step_length"] == pytest.approx(ref.step_length)
        if r["steps"]:
            assert r["steps"][0]["step_length"]["reference"] == pytest.approx(ref.step_length)
    tr = payload["trends"]
    for key in ("hip_ankle_angle_rms_deg", "swing_knee_peak_flexion_deg", "peak_moments_nm"):
        assert "holds" in tr[key]
    md = (out / "table.md").read_text()
    assert "Tables 7.2-7.3" in md and "Sec. 7.1.2" in md
    assert "## Spread over 2 walks per variant" in md
    for name in payload["figures"]:
        assert (out / name).stat().st_size > 1000
    assert (out / "runs" / "ssws.npz").is_file()
    assert "[####" not in capfd.readouterr().err


def test_repeats_nudge_one_reference_at_a_time():
    """``--repeats``: the first walk is the spec itself, then the COM velocity down and up,
    the step length down and up, then twice as far; keys and meta name the original."""
    from pygait.studies.spread import perturbations, repeated
    from pygait.studies.walk import WalkSpec

    assert perturbations(1) == [(1.0, 1.0)]
    factors = perturbations(7, 0.01)
    assert factors == [(1.0, 1.0), (1.0, 0.99), (1.0, 1.01), (0.99, 1.0), (1.01, 1.0),
                       (1.0, 0.98), (1.0, 1.02)]
    with pytest.raises(ValueError, match="at least one"):
        perturbations(0)
    spec = WalkSpec("ssws", step_length=0.6, com_velocity=1.2, meta={"speed": "ssws"})
    copies = repeated(spec, 4, 0.01)
    assert copies[0] is spec
    assert [c.key for c in copies] == ["ssws", "ssws~1", "ssws~2", "ssws~3"]
    assert copies[1].com_velocity == pytest.approx(1.188) and copies[1].step_length == 0.6
    assert copies[3].step_length == pytest.approx(0.594)
    assert copies[2].meta == {"speed": "ssws", "repeat_of": "ssws",
                              "step_length_factor": 1.0, "com_velocity_factor": 1.01}
    with pytest.raises(ValueError, match="constant"):
        repeated(WalkSpec("plan"), 2)


def test_spread_summarises_errors_per_step():
    """Mean, sample SD, min and max per step over the walks that reached it; a walk that
    ended early counts in ``walks`` and ``ok`` but not in later steps."""
    from pygait.studies.spread import spread

    def walk(status, *errors):
        return {"status": status, "steps": [
            {"step_length": {"error_pct": sl}, **({"com_velocity": {"error_pct": v}}
                                                  if v is not None else {})}
            for sl, v in errors]}

    out = spread([walk("ok", (1.0, -1.0), (0.2, 0.4)), walk("ok", (3.0, -2.0), (0.4, None)),
                  walk("fell", (2.0, -3.0))])
    assert out["walks"] == 3 and out["ok"] == 2
    first, second = out["steps"]
    assert first["n"] == 3 and second["n"] == 2
    assert first["step_length"] == pytest.approx({"mean": 2.0, "sd": 1.0, "min": 1.0,
                                                  "max": 3.0})
    assert first["com_velocity"]["mean"] == pytest.approx(-2.0)
    assert second["com_velocity"] == {"mean": 0.4, "sd": 0.0, "min": 0.4, "max": 0.4}
    assert spread([walk("error")]) == {"walks": 1, "ok": 0, "steps": []}


def test_spread_summarises_pd_tracking_and_rmse_where_walks_have_them():
    """Walks compared with a trial: the PD loops' errors per step and the full-step RMSE per
    joint role, over the walks that have them (a step without a knee figure is left out)."""
    from pygait.studies.spread import spread

    def walk(knees, ankle_rmse):
        return {"status": "ok",
                "steps": [{"step_length": {"error_pct": 0.0}} for _ in knees],
                "pd_tracking": [{"step": k + 1, "hat_max_error_deg": 1.0 + k,
                                 "stance_knee_max_error_deg": knee}
                                for k, knee in enumerate(knees)],
                "rmse_deg": {"stance_ankle": {"full": ankle_rmse, "ssp": 0.0, "dsp": 0.0}}}

    out = spread([walk((1.0, 5.0), 4.0), walk((3.0, None), 6.0)])
    first, second = out["steps"]
    assert first["stance_knee_max_error_deg"] == {"mean": 2.0, "sd": pytest.approx(2 ** 0.5),
                                                  "min": 1.0, "max": 3.0}
    assert second["stance_knee_max_error_deg"]["mean"] == 5.0
    assert second["hat_max_error_deg"]["mean"] == 2.0
    assert out["rmse_deg"]["stance_ankle"]["mean"] == pytest.approx(5.0)
    assert out["rmse_deg"]["stance_ankle"]["sd"] == pytest.approx(2 ** 0.5)


def test_prosthesis_study_variants_and_rows_per_side():
    variants = pros.study_variants()
    assert variants == {"none": ("none", "none", None),
                        "passive-right": ("passive", "passive:right", "right"),
                        "spring-right": ("spring", "spring::right", "right"),
                        "passive-left": ("passive", "passive:left", "left"),
                        "spring-left": ("spring", "spring::left", "left")}
    with pytest.raises(ValueError, match="side"):
        pros.study_variants(("middle",))
    summary = {"steps": [{"side": "left", "com_velocity": {"error_pct": -40.0}},
                         {"side": "right", "com_velocity": {"error_pct": -9.0}}]}
    rows = pros.prosthesis_rows("passive-left", summary, "left", kind="passive")
    assert [(r["variant"], r["run"], r["step"], r["prosthesis_role"]) for r in rows] == [
        ("passive", "passive-left", 1, "stance"), ("passive", "passive-left", 2, "swing")]


def test_prosthesis_checks_use_the_earliest_step_and_its_baseline():
    def row(variant, side, step, stance, err):
        return {"variant": variant, "prosthesis_side": side, "step": step,
                "stance_side": stance,
                "prosthesis_role": "stance" if stance == side else "swing",
                "com_velocity": {"error_pct": err}}

    rows = [row("none", "right", 1, "left", -9.0), row("none", "right", 2, "right", -7.0),
            row("none", "left", 1, "left", -9.0), row("none", "left", 2, "right", -7.0),
            # right prostheses: swing in step 1, stance in step 2
            row("passive", "right", 1, "left", -46.0), row("passive", "right", 2, "right", -80),
            row("spring", "right", 1, "left", -33.0),
            # left prostheses: stance in step 1
            row("passive", "left", 1, "left", -39.0), row("spring", "left", 1, "left", -45.0)]
    c = pros.prosthesis_checks(rows)
    ps = c["passive_stance_short"]
    assert (ps["error_pct"], ps["without_prosthesis_pct"], ps["step"]) == (-39.0, -9.0, 1)
    assert ps["holds"] and c["spring_stance_short"]["holds"]
    assert c["spring_reduces_shortfall"]["holds"] is False  # -45 is further than -39
    ch = c["intact_barely_affected"]
    assert ch["change_pct_points"] == {"passive": -37.0, "spring": -24.0}
    assert ch["steps"] == {"passive": 1, "spring": 1} and ch["holds"] is False


@pytest.mark.slow
def test_study_prosthesis_default_walker_one_side(tmp_path):
    out = tmp_path / "amputee"
    code = main(["study", "prosthesis", "--side", "left", "--steps", "1", "--quiet",
                 "--out", str(out)])
    payload = json.loads((out / "table.json").read_text())
    runs = payload["runs"]
    assert [r["label"] for r in runs] == ["none", "passive-left", "spring-left"]
    assert [r["prosthesis"] for r in runs] == ["none", "passive:left", "spring::left"]
    assert code == (0 if all(r["status"] == "ok" for r in runs) else 3)
    assert payload["prosthesis_sides"] == ["left"]
    first_stance = runs[0]["steps"][0]["side"]
    role = "stance" if first_stance == "left" else "swing"
    for kind in ("none", "passive", "spring"):
        rows = [r for r in payload["tables"] if r["variant"] == kind]
        assert rows and rows[0]["step"] == 1 and rows[0]["prosthesis_role"] == role
    check = payload["checks"]["passive_stance_short" if role == "stance" else
                              "intact_barely_affected"]
    assert check["holds"] in (True, False)  # both values present, so it was decided
    md = (out / "table.md").read_text()
    assert "Prosthetic side left:" in md and "Expectations of Sec. 7.2" in md


def test_sweep_places_walks_of_a_graph_group_together():
    from pygait.studies.sweep import assign_workers, graph_group, sweep_specs
    from pygait.studies.walk import self_selected_references

    refs = speeds.parse_speeds("slow,ssws", self_selected_references(None))
    specs = sweep_specs([0.0, 540.0], refs)  # 2 groups (stiffness) x 2 speeds
    assert len({graph_group(s) for s in specs}) == 2
    place = assign_workers(specs, ["a", "b"])
    assert place["k0_slow"] == place["k0_ssws"] != place["k540_slow"] == place["k540_ssws"]
    # one group on two workers: split it, each worker builds once
    place = assign_workers(specs[:2], ["a", "b"])
    assert sorted(w for ws in place.values() for w in ws) == ["a", "b"]
    # more groups than workers: whole groups, balanced
    grid = sweep_specs([None, 0.0, 270.0, 540.0], refs)
    place = assign_workers(grid, ["a", "b"])
    for g in {graph_group(s) for s in grid}:
        assert len({place[s.key][0] for s in grid if graph_group(s) == g}) == 1
    assert sorted(sum(1 for ws in place.values() if ws == [w]) for w in "ab") == [4, 4]
    # one worker takes everything; no workers, no preference
    assert set(map(tuple, assign_workers(grid, ["a"]).values())) == {("a",)}
    assert assign_workers(grid, []) == {}


def test_sweep_local_cluster_keeps_walks_where_they_were_placed():
    """The sweep's own LocalCluster runs without work stealing: a loose placement
    (``allow_other_workers``) does not stop a thief, which would build a group's NLPs a
    second time; without the stealing extension a walk waits for its preferred worker."""
    from pygait.studies.sweep import dask_client

    client, cluster = dask_client(None, 1)
    try:
        assert "stealing" not in cluster.scheduler.extensions
    finally:
        client.close()
        cluster.close()


def test_sweep_on_an_existing_scheduler_records_failed_runs(tmp_path):
    import logging

    from distributed import LocalCluster

    from pygait.studies.sweep import run_sweep, write_sweep
    from pygait.studies.walk import WalkSpec

    specs = [WalkSpec(key=f"bad{k}", trial=str(tmp_path / "missing"), steps=1)
             for k in range(2)]
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        outcome = run_sweep(specs, tmp_path, scheduler=cluster.scheduler_address)
    assert outcome["scheduler"] == cluster.scheduler_address and outcome["workers"] == 1
    assert [r["status"] for r in outcome["rows"]] == ["error", "error"]
    assert all(r["message"] for r in outcome["rows"])
    write_sweep(outcome, tmp_path)
    assert len((tmp_path / "sweep.csv").read_text().splitlines()) == 3
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["bad0.json", "bad1.json"]


def test_prosthesis_parameters_are_the_same_for_walk_study_and_sweep():
    """One assembly (``analysis.walk.prepare``): the prosthetic ankle gets the spring and
    keeps the subject's ankle damping, with one set or with per-phase sets."""
    from pygait.studies.walk import prepare

    # the sets as carried over to the walker, without a prosthesis
    intact = prepare(None, "table2.3")
    damping = intact.params.joint("ankle", "r").damping
    setup = prepare(None, "table2.3", "spring:300:right")
    ankle = setup.params.joint("ankle", "r")
    assert ankle.stiffness == 300.0 and ankle.damping == damping > 0
    assert setup.params.joint("ankle", "l") == intact.params.joint("ankle", "l")
    assert setup.phase_params is None
    intact_phases = prepare(None, "table2.3-phases")
    phases = prepare(None, "table2.3-phases", "passive:left")
    for phase, stance in (("ssp", "left"), ("dsp", "right")):
        got = phases.phase_params(phase, stance).joint("ankle", "l")
        want = intact_phases.phase_params(phase, stance).joint("ankle", "l")
        assert got.stiffness == 0.0 and got.damping == want.damping > 0


def test_study_context_records_the_trunk_posture(shared_data):
    """A study's table records how its walks' HAT was folded (``--trunk``), as each walk's
    JSON does: with a trial ``model`` or ``trial``, without one nothing."""
    from pygait.cli.study import _variants
    from pygait.plant.parameters import WALKING_DEFAULT

    trial = shared_data / "gait10dof18musc-subject01"
    for trunk in ("model", "trial"):
        specs, context, _trial = _variants("speeds", trial, WALKING_DEFAULT, 2, trunk=trunk)
        assert context["trunk"] == trunk
        assert {spec.trunk for spec in specs} == {trunk}
    assert _variants("speeds", None, WALKING_DEFAULT, 2)[1]["trunk"] is None
