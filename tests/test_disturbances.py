"""Pushes: applied to the plant only, over exactly their interval, and reported with the
walk's response."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from conftest import contract_schema

from pygait.cli import main
from pygait.core.errors import InputError
from pygait.model import HumanModel, default_subject
from pygait.plant.disturbances import Push, parse_push
from pygait.plant.dynamics import Plant
from pygait.plant.integrator import Simulator
from pygait.plant.parameters import walking_default
from pygait.sim.recovery import push_responses
from pygait.sim.result import ARRAY_FIELDS

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def test_a_push_changes_the_momentum_by_its_impulse():
    """In the air (no contact), a force F held for dt on any body changes the whole body's
    linear momentum by F dt, besides gravity's m g dt."""
    human = HumanModel(default_subject())
    plant = Plant(human, dataclasses.replace(walking_default(), contact=False))
    sim = Simulator(plant)
    q = pin.neutral(human.model)
    q[human.index("pelvis_ty")] = 2.0
    state = sim.initial_state(q, np.zeros(human.model.nv))
    mass, g = human.total_mass, float(np.linalg.norm(human.model.gravity.linear))

    def momentum(s):
        return mass * np.asarray(human.com(s.q, s.v)[1])[[0, 2]]

    for frame, force in (("pelvis_tilt", (120.0, 0.0)), ("thigh_l", (-40.0, 75.0))):
        plant.set_external_forces([(frame, *force)])
        after = sim.advance(state, 0.1, np.zeros(6))
        change = momentum(after) - momentum(state)
        np.testing.assert_allclose(change, 0.1 * np.array(force) - [0.0, 0.1 * mass * g],
                                   rtol=0, atol=1e-6)
        state = after
    with pytest.raises(ValueError, match="no frame 'elbow'"):
        plant.set_external_forces([("elbow", 1.0, 0.0)])


@pytest.mark.parametrize("text, message", [
    ("0.3", "T:FX"), ("a:1", "as numbers"), ("0.3:1:2:0", "duration must be > 0"),
    ("-0.1:100", "time must be >= 0"), ("0.3:inf", "finite numbers"),
    ("1:2:3:4:5", "T:FX")])
def test_malformed_pushes_are_input_errors(text, message):
    with pytest.raises(InputError, match=message):
        parse_push(text)


def test_a_push_reads_its_defaults_and_names_its_body():
    push = parse_push("0.3:150")
    assert push == Push(0.3, 150.0, 0.0, 0.1, "pelvis")
    assert push.end == pytest.approx(0.4) and push.frame == "pelvis_tilt"
    assert Push.from_dict(push.to_dict()) == push
    assert push.to_dict() == {"time_s": 0.3, "force_x_n": 150.0, "force_z_n": 0.0,
                              "duration_s": 0.1, "body": "pelvis"}
    with pytest.raises(InputError, match="needs 'force_x_n'"):
        Push.from_dict({"time_s": 0.3})
    with pytest.raises(InputError, match="body must be one of pelvis"):
        Push(0.3, 150.0, body="head")


@pytest.mark.parametrize("value, message", [
    ("0.3", "--push takes T:FX"), ("=-0.2:100", "time must be >= 0"),
    ("5:100", "starts after the walk's planned")])
def test_bad_pushes_exit_2_with_one_line(value, message, capsys):
    flag = "--push" + value if value.startswith("=") else None
    args = ["walk", "--steps", "1", "--quiet"] + ([flag] if flag else ["--push", value])
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_recovery_counts_the_steps_until_the_references_hold():
    phases = [{"kind": kind, "step": k, "start": 0.5 * k + (0.35 if kind == "dsp" else 0.0),
               "end": 0.5 * k + (0.5 if kind == "dsp" else 0.35)}
              for k in range(4) for kind in ("ssp", "dsp")]

    def step(sl, cv):
        return {"step_length": {"error_pct": sl}, "com_velocity": {"error_pct": cv}}

    steps = [step(0.1, -6.0), step(3.0, 1.0), step(0.5, 0.2), step(0.1, 0.1)]
    in_dsp = Push(0.4, 100.0)  # in step 1's double support: only its COM velocity counts
    in_ssp = Push(0.6, 100.0)  # in step 2's single support: its step length misses
    late = Push(1.2, 100.0)  # in step 3, which holds
    records = push_responses([in_dsp, in_ssp, late], 0.0, phases, steps, "ok")
    assert [r["step"] for r in records] == [1, 2, 3]
    assert [r["recovered_after_steps"] for r in records] == [2, 1, 0]
    assert records[0]["force_x_n"] == 100.0 and records[0]["body"] == "pelvis"
    fell = push_responses([late], 0.0, phases, steps, "fell")
    assert fell[0]["recovered_after_steps"] is None
    # a walk that missed a reference by more than its tolerance still recovers
    infeasible = push_responses([in_dsp], 0.0, phases, steps, "infeasible")
    assert infeasible[0]["recovered_after_steps"] == 2
    unfinished = [*phases[:-1], {k: v for k, v in phases[-1].items() if k != "end"}]
    assert push_responses([late], 0.0, unfinished, steps, "infeasible")[0][
        "recovered_after_steps"] is None


def test_the_controller_meets_a_push_only_through_the_plant():
    """A pushed walk is the unpushed one, bit for bit, until the push starts, and differs
    after it; the walker's next walk without a push is the unpushed one again (a push
    held at a walk's end does not stay on the plant)."""
    from pygait.sim.walker import Walker
    from pygait.studies.walk import prepare

    setup = prepare(None)
    walker = Walker(setup.subject, setup.params)
    plain = walker.walk(setup.q0, setup.v0, setup.plan, steps=1)
    push = Push(0.2, 120.0, duration=1.0)  # held past the walk's end
    pushed = walker.walk(setup.q0, setup.v0, setup.plan, steps=1, pushes=[push])
    before = (plain.time - plain.time[0]) < push.time - 1e-9
    n = int(before.sum())
    for field in ARRAY_FIELDS:
        if field in ("solve_ms", "solve_ok", "predicted_end"):
            continue  # per MPC sample, not per record
        assert np.array_equal(getattr(plain, field)[:n], getattr(pushed, field)[:n],
                              equal_nan=True), field
    after = min(len(plain.q), len(pushed.q), n + 30)  # the pushed step may land sooner
    assert np.max(np.abs(plain.q[n:after] - pushed.q[n:after])) > 1e-4
    (record,) = pushed.summary["pushes"]
    assert {**record, "step": 1} == {**push.to_dict(), "step": 1, "phase": "ssp",
                                     "recovered_after_steps": record["recovered_after_steps"]}
    assert "pushes" not in plain.summary
    again = walker.walk(setup.q0, setup.v0, setup.plan, steps=1)
    assert np.array_equal(again.q, plain.q) and np.array_equal(again.tau, plain.tau)


def test_the_walk_json_lists_each_push_with_its_response(tmp_path):
    import json

    import jsonschema

    code = main(["walk", "--steps", "1", "--quiet", "--push", "0.2:100",
                 "--push", "0.5:-80:20:0.05", "--json", str(tmp_path / "w.json")])
    payload = json.loads((tmp_path / "w.json").read_text())
    jsonschema.validate(payload, contract_schema("walk"))
    assert (code == 0) == (payload["status"] == "ok")
    first, second = payload["pushes"]
    assert first == {"time_s": 0.2, "force_x_n": 100.0, "force_z_n": 0.0, "duration_s": 0.1,
                     "body": "pelvis", "step": 1, "phase": "ssp",
                     "recovered_after_steps": first["recovered_after_steps"]}
    assert (second["force_z_n"], second["duration_s"]) == (20.0, 0.05)
    for record in payload["pushes"]:
        assert record["recovered_after_steps"] in (None, 0)  # a one-step walk
