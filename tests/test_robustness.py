"""``pygait study robustness``: survival over seeds and pushes, the largest push survived."""

from __future__ import annotations

import json

import pytest

from pygait.cli import main
from pygait.studies import robustness as rb
from pygait.studies.sweep import walk_completed
from pygait.studies.walk import WalkSpec, prepare

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _step(touched=True, at="double_support_end"):
    step = {"side": "left", "step_length": {"error_pct": 0.0}, "touched_down": touched}
    if at is not None:
        step["com_velocity"] = {"error_pct": 0.0, "at": at}
    return step


def test_a_walk_survives_when_it_completes_every_step():
    assert walk_completed({"status": "infeasible", "steps": [_step(), _step()]}, 2)
    assert not walk_completed({"status": "fell", "steps": [_step(), _step(at="fall")]}, 2)
    assert not walk_completed({"status": "infeasible", "steps": [_step()]}, 2)
    assert not walk_completed({"status": "infeasible",
                               "steps": [_step(), _step(False, "single_support_end")]}, 2)


def test_pushes_land_mid_phase_of_the_pushed_step_in_both_directions():
    plan = prepare(None).plan
    first = plan.step(0)
    second = plan.step(1)
    t_ssp = rb.push_time(plan, "ssp")
    assert t_ssp == pytest.approx(first.ssp_duration + first.dsp_duration
                                  + 0.5 * second.ssp_duration)
    assert rb.push_time(plan, "dsp") == pytest.approx(t_ssp + 0.5 * second.ssp_duration
                                                      + 0.5 * second.dsp_duration)
    specs = rb.push_specs(WalkSpec(key="b", steps=1), [0.2], 700.0, plan)
    assert [s.meta["case"] for s in specs] == ["forward-ssp", "backward-ssp", "forward-dsp",
                                              "backward-dsp"]
    assert [s.pushes[0]["force_x_n"] for s in specs] == [140.0, -140.0, 140.0, -140.0]
    assert all(s.steps == rb.PUSH_STEP + rb.STEPS_AFTER for s in specs)
    assert len({s.key for s in specs}) == 4


def test_seed_specs_name_one_walk_per_seed():
    specs = rb.seed_specs(WalkSpec(key="b", steps=10), [1, 2], mismatch=0.05, noise_deg=0.5)
    assert [s.key for s in specs] == ["mismatch0.05-noise0.5-s1", "mismatch0.05-noise0.5-s2"]
    assert specs[1].plant_mismatch == {"fraction": 0.05, "seed": 2}
    assert specs[1].state_noise == {"deg": 0.5, "seed": 2}
    rows = [{"key": s.key, "group": s.meta["group"], "status": st, "completed": c}
            for s, st, c in zip(specs, ("ok", "fell"), (True, False), strict=True)]
    (table,) = rb.survival_table(rows)
    assert table["walks"] == 2 and table["survived"] == 1 and table["survival_rate"] == 0.5
    assert table["statuses"] == {"ok": 1, "fell": 1} and table["failed"] == [specs[1].key]


def test_the_bisection_brackets_each_case_to_its_tolerance():
    """Against walkers that survive pushes up to a known fraction per case."""
    plan = prepare(None).plan
    limits = {"forward-ssp": 0.33, "backward-ssp": 0.07, "forward-dsp": 3.0,
              "backward-dsp": 0.0}
    rounds = []

    def run(specs):
        rounds.append(len(specs))
        return [{"key": s.key, "status": "ok",
                 "completed": s.meta["fraction_of_weight"] <= limits[s.meta["case"]]}
                for s in specs]

    found = rb.bisect_pushes(WalkSpec(key="b"), 700.0, plan, run)
    for name, limit in limits.items():
        r = found[name]
        if limit >= 2.0:
            assert r["survived"] == 2.0 and r["failed"] is None
            continue
        assert r["survived"] <= limit < r["failed"]
        assert r["failed"] - r["survived"] <= rb.BISECT_TOLERANCE
        assert r["survived_n"] == pytest.approx(700.0 * r["survived"])
    assert rounds[0] == 4 and max(rounds) == 4  # the cases run side by side


@pytest.mark.parametrize("extra, message", [
    ([], "needs --plant-mismatch, --state-noise"),
    (["--push-fractions", "0.2,x"], "--push-fractions takes"),
    (["--state-noise", "-1"], "standard deviation must be"),
    (["--plant-mismatch", "1.5"], "in \\[0, 1\\)"),
    (["--state-noise", "0.5", "--seeds", "0"], "--seeds must be >= 1")])
def test_bad_robustness_input_exits_2_with_one_line(tmp_path, capsys, extra, message):
    import re

    assert main(["study", "robustness", "--out", str(tmp_path / "r"), "--quiet",
                 *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert re.search(message, err) and len(err.splitlines()) == 1


def test_a_noise_study_writes_its_survival_table(tmp_path):
    out = tmp_path / "r"
    assert main(["study", "robustness", "--steps", "1", "--state-noise", "0.5", "--seeds",
                 "1", "--workers", "1", "--out", str(out), "--quiet"]) == 0
    payload = json.loads((out / "table.json").read_text())
    (row,) = payload["rows"]
    assert row["key"] == "noise0.5-s1" and row["completed"] in (True, False)
    (group,) = payload["survival"]
    assert group["group"] == "noise0.5" and group["walks"] == 1
    assert group["survived"] == int(row["completed"])
    walk = json.loads((out / "runs" / "noise0.5-s1.json").read_text())
    assert walk["status"] == row["status"]
    assert "| noise0.5 | 1 |" in (out / "table.md").read_text()
    # a study's walk repeats on its own from its row: the same walk
    assert walk["walk"]["state_noise"] == {"deg": 0.5, "seed": 1}
    again = tmp_path / "again.json"
    code = main(["walk", "--quiet", "--config", str(out / "runs" / "noise0.5-s1.json"),
                 "--json", str(again)])
    repeated = json.loads(again.read_text())
    assert code == (0 if row["status"] == "ok" else 3)
    def figures(steps):
        return [[step[q][k] for q in ("step_length", "com_velocity")
                 for k in ("reference", "achieved", "error_pct")] for step in steps]

    assert figures(repeated["steps"]) == figures(row["steps"])


def test_a_walk_that_raises_fails_the_study(tmp_path, monkeypatch, capsys):
    """A walk that raised (status ``error``: a defect, not a fall) makes the study exit 3,
    its tables still written and naming it in ``raised``."""
    from pygait.studies import sweep
    from pygait.studies.sweep import error_row

    class Client:
        def scheduler_info(self):
            return {"workers": {"w": {}}}

        def close(self):
            pass

    def run_sweep(specs, out, on_row=None, client=None):
        rows = [error_row(spec, "ValueError: broken") if k == 1 else
                {**error_row(spec, ""), "status": "fell", "completed": False}
                for k, spec in enumerate(specs)]
        for row in rows:
            on_row(row, False)
        return {"rows": rows}

    monkeypatch.setattr(sweep, "dask_client", lambda scheduler, workers: (Client(), None))
    monkeypatch.setattr(sweep, "run_sweep", run_sweep)
    out = tmp_path / "r"
    assert main(["study", "robustness", "--state-noise", "0.5", "--seeds", "2", "--out",
                 str(out), "--quiet"]) == 3
    payload = json.loads((out / "table.json").read_text())
    assert payload["raised"] == ["noise0.5-s2"]
    assert payload["survival"][0]["statuses"] == {"fell": 1, "error": 1}
    err = capsys.readouterr().err.strip()
    assert "1 walk(s) raised an error" in err and "noise0.5-s2" in err
