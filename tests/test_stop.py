"""Ending a walk in quiet standing (``pygait walk --stop``)."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import jsonschema
import pytest
from conftest import contract_schema

from pygait.cli import main
from pygait.control.phases import STANDING_SPEED, Stop
from pygait.control.reports import ReferenceCheck
from pygait.studies.sweep import walk_completed

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def test_a_stop_brakes_without_the_velocity_trigger():
    with pytest.raises(ValueError, match="without velocity trigger"):
        Stop(SimpleNamespace(velocity_trigger=True), None, None, (0.0, 0.0))


def test_a_stops_velocity_error_is_a_share_of_the_walking_velocity():
    check = ReferenceCheck(0.0, 0.0124, at="stop", scale=1.24)
    assert check.error_pct == pytest.approx(1.0)
    assert check.to_dict() == {"reference": 0.0, "achieved": 0.0124,
                               "error_pct": pytest.approx(1.0), "at": "stop", "scale": 1.24}
    assert math.isnan(ReferenceCheck(0.0, 0.1).error_pct)


def _step(at):
    return {"touched_down": True, "com_velocity": {"at": at}}


def test_a_stopped_walk_is_complete_only_at_rest():
    steps = [_step("double_support_end"), _step("stop")]
    assert walk_completed({"status": "ok", "steps": steps, "stop": {"at_rest": True}}, 2)
    assert not walk_completed({"status": "infeasible", "steps": steps,
                               "stop": {"at_rest": False}}, 2)


def test_the_last_step_ends_in_quiet_standing(tmp_path):
    """The embedded walker's one step and stop: at rest, both feet down, the walk JSON as
    the contract says."""
    out = tmp_path / "w.json"
    assert main(["walk", "--steps", "1", "--stop", "--quiet", "--json", str(out)]) == 0
    payload = json.loads(out.read_text())
    jsonschema.validate(payload, contract_schema("walk"))
    stop = payload["stop"]
    assert stop["at_rest"] and stop["both_feet_down"]
    assert abs(stop["com_velocity"]) < STANDING_SPEED
    (step,) = payload["steps"]
    assert step["com_velocity"]["at"] == "stop"
    assert step["com_velocity"]["reference"] == 0.0
    assert step["dsp_duration"]["ended_by"] == "stop"
    assert stop["braking_s"] > 0 and stop["standing_s"] > 0


def test_only_the_stops_braking_keeps_the_trailing_toe_loaded():
    """The walking double support's NLP is unchanged; the stop's has the trailing toe's
    constraint and so NLPs of its own."""
    from pygait.control.terms import TrailingToePushes
    from pygait.model import default_subject
    from pygait.sim.walker import Walker

    walker = Walker(default_subject())
    walking = walker.double_support("left").mpc
    braking = walker.stop("left").mpc
    assert not any(isinstance(c, TrailingToePushes) for c in walking.constraints)
    assert isinstance(braking.constraints[-1], TrailingToePushes)
    assert walking.graph_key() != braking.graph_key()
    assert not walker.stop("left").braking.velocity_trigger
