"""Starting a walk from quiet standing (``pygait walk --start standing``)."""

from __future__ import annotations

import json
import math

import jsonschema
import numpy as np
import pytest
from conftest import contract_schema

from pygait.cli import main
from pygait.control.pendulum import (
    START_VELOCITY_FRACTION,
    LeanController,
    StandingBalance,
    ankle_moments,
    cop_range,
)
from pygait.control.plan import INITIATION_COM_VELOCITY, INITIATION_STEP_LENGTH, GaitPlan
from pygait.core.errors import InputError
from pygait.core.gravity import GRAVITY
from pygait.internal.common import MPC_SAMPLE
from pygait.model import HumanModel, default_subject, foot_points
from pygait.plant.dynamics import Plant
from pygait.plant.parameters import walking_default
from pygait.sim.initial_state import standing_state
from pygait.sim.plans import controller_inputs, default_plan
from pygait.sim.result import WalkResult
from pygait.sim.walker import Walker
from pygait.subject.anthropometry import Subject

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.mark.parametrize("subject", [default_subject(), Subject.winter(48.0, 1.52, name="small")],
                         ids=["default", "small"])
def test_standing_is_balanced_on_two_flat_feet(subject):
    """Feet flat, the COM above their middle, at rest, the springs carrying the weight."""
    human, params = HumanModel(subject), walking_default()
    q, v = standing_state(human, params, hat_tilt=math.radians(-3.0))
    assert not v.any()
    assert q[human.index("pelvis_tilt")] == pytest.approx(math.radians(-3.0))
    points = human.contact_positions(q)
    assert np.ptp(points[:, 2]) < 1e-9  # all four points at one height: flat, side by side
    heel, toe = foot_points("right")
    com = human.com(q)[0]
    assert com[0] == pytest.approx(0.5 * (points[heel, 0] + points[toe, 0]), abs=1e-9)
    plant = Plant(human, params)
    evaluated = plant.evaluate(q, v, np.zeros(6), plant.initial_anchors(q))
    assert evaluated.fz.sum() == pytest.approx(human.total_mass * GRAVITY, rel=1e-6)


def _pendulum_walk(lean: LeanController, x: float, v: float, duration: float,
                   substeps: int = 50) -> tuple[float, list[float]]:
    """The pendulum under the controller re-solved every MPC sample (zero-order hold)."""
    w2, t, used = lean.omega ** 2, 0.0, []
    dt = MPC_SAMPLE / substeps
    while t < duration - 1e-12:
        p = lean.centre_of_pressure(x, v, duration - t)
        used.append(p)
        for _ in range(substeps):
            v += w2 * (x - p) * dt
            x += v * dt
        t += MPC_SAMPLE
    return v, used


def test_the_lean_reaches_its_velocity_at_its_planned_end_on_its_own_model():
    lean = LeanController(1.0, 0.4, (-0.15, 0.05))
    planned = lean.planned_duration(-0.05, 0.0)
    assert 0.2 < planned < 1.0
    v, used = _pendulum_walk(lean, -0.05, 0.0, planned)
    assert v == pytest.approx(0.4, rel=0.01)
    assert all(-0.15 <= p <= 0.05 for p in used)
    # from a state pushed forward it needs less of the back of the feet
    v_pushed, used_pushed = _pendulum_walk(lean, -0.05, 0.1, planned)
    assert v_pushed == pytest.approx(0.4, rel=0.01)
    assert used_pushed[0] > used[0]


def test_a_start_is_not_faster_than_its_feet_allow():
    """At the velocity :meth:`front_velocity` gives, the planned lean has brought the COM
    above the front bound."""
    lean = LeanController(1.0, 5.0, (-0.15, 0.05))
    w, x0 = lean.omega, -0.05
    p = 0.5 * (x0 - 0.15)
    v_front = lean.front_velocity(x0, 0.0)
    t = math.acosh((0.05 - p) / (x0 - p)) / w  # when the pendulum reaches the front bound
    assert v_front == pytest.approx((x0 - p) * w * math.sinh(w * t))


def test_the_standing_balance_brings_the_pendulum_to_rest_above_the_feet():
    balance = StandingBalance(1.0, (-0.1, 0.1))
    w2, dt = GRAVITY / 1.0, MPC_SAMPLE / 50
    x, v, used = 0.03, -0.3, []
    for _ in range(360):  # 3 s
        p = balance.centre_of_pressure(x, v)
        used.append(p)
        for _ in range(50):
            v += w2 * (x - p) * dt
            x += v * dt
    assert abs(x) < 1e-3 and abs(v) < 1e-3
    assert min(used) == -0.1  # it needed the back of the feet, and no more
    assert all(-0.1 <= p <= 0.1 for p in used)


def test_ankle_moments_place_the_centre_of_pressure_within_their_bounds():
    ankles = np.zeros(2)
    both = ankle_moments(700.0, ankles, -0.05, np.array([100.0, 100.0]))
    assert both == pytest.approx([17.5, 17.5])
    # a prosthetic ankle has none: the other carries the moment
    assert ankle_moments(700.0, ankles, -0.05, np.array([0.0, 100.0])) == pytest.approx([0, 35])
    assert ankle_moments(700.0, ankles, -0.5, np.array([0.0, 100.0])) == pytest.approx([0, 100])
    assert cop_range(np.array([-0.1, 0.2]), np.array([0.1, 0.4])) == pytest.approx(
        (0.07, 0.23))


def test_the_feet_loads_weigh_the_bounds_and_the_moments():
    """Feet half a step apart, the rear one carrying three quarters of the weight: the
    bounds and the ankles' lever follow the loads, and so does each ankle's share."""
    heels, toes, ankles = np.array([0.0, 0.4]), np.array([0.2, 0.6]), np.array([0.05, 0.45])
    loads = np.array([525.0, 175.0])
    assert cop_range(heels, toes, loads) == pytest.approx((0.1 + 0.02, 0.3 - 0.02))
    assert cop_range(heels, toes, np.zeros(2)) == cop_range(heels, toes)  # nothing carried
    moments = ankle_moments(700.0, ankles, 0.1, np.array([100.0, 100.0]), loads)
    # the load-weighted ankle is at 0.15: 700 N x 0.05 m, three quarters on the rear ankle
    assert moments == pytest.approx([26.25, 8.75])
    # the COM comes to rest where asked, not at the middle of the bounds
    balance = StandingBalance(1.0, (0.12, 0.28), rest=0.3)
    assert balance.centre_of_pressure(0.2, 0.0) == pytest.approx(0.12)
    assert StandingBalance(1.0, (0.12, 0.28)).centre_of_pressure(0.2, 0.0) == \
        pytest.approx(0.2)


def test_the_centre_of_pressure_stays_on_the_feet():
    lean = LeanController(1.0, 2.0, (-0.15, 0.05))
    assert lean.centre_of_pressure(-0.05, 0.0, 0.1) == -0.15  # too far to go: the back bound
    assert lean.centre_of_pressure(-0.05, 3.0, 0.5) == 0.05  # too fast: the front bound
    assert lean.centre_of_pressure(-0.05, 0.0, 0.0) == -0.15
    with pytest.raises(ValueError, match="behind"):
        lean.planned_duration(-0.2, 0.0)


def test_a_walk_from_standing_ramps_its_first_steps_references():
    plan = GaitPlan(step_length=(0.7,), com_velocity=(1.2, 1.3), ssp_duration=(0.45,),
                    dsp_duration=(0.17,))
    ramped = plan.ramped(6, start=True)
    lengths = [ramped.step(k).step_length for k in range(4)]
    velocities = [ramped.step(k).com_velocity for k in range(4)]
    assert lengths == pytest.approx([0.7 * INITIATION_STEP_LENGTH[0],
                                     0.7 * INITIATION_STEP_LENGTH[1], 0.7, 0.7])
    assert velocities == pytest.approx([1.2 * INITIATION_COM_VELOCITY[0],
                                        1.3 * INITIATION_COM_VELOCITY[1], 1.3, 1.3])
    assert ramped.step(5).ssp_duration == plan.step(5).ssp_duration


def test_a_walk_to_standing_slows_down_in_the_mirror_image():
    plan = GaitPlan(step_length=(1.0,), com_velocity=(1.0,), ssp_duration=(0.45,),
                    dsp_duration=(0.17,))
    down = plan.ramped(6, stop=True)
    assert [down.step(k).step_length for k in range(6)] == pytest.approx(
        [1, 1, 1, 1, INITIATION_STEP_LENGTH[1], INITIATION_STEP_LENGTH[0]])
    # the last step's double support is the stop's own
    assert [down.step(k).com_velocity for k in range(5)] == pytest.approx(
        [1, 1, 1, INITIATION_COM_VELOCITY[1], INITIATION_COM_VELOCITY[0]])
    # a short walk from and to standing takes the slower of the two ramps
    both = plan.ramped(3, start=True, stop=True)
    assert [both.step(k).step_length for k in range(3)] == pytest.approx(
        [INITIATION_STEP_LENGTH[0], INITIATION_STEP_LENGTH[1], INITIATION_STEP_LENGTH[0]])
    assert [both.step(k).com_velocity for k in range(2)] == pytest.approx(
        [INITIATION_COM_VELOCITY[0], INITIATION_COM_VELOCITY[0]])
    assert plan.ramped(3) == plan.with_references((1.0,) * 4, (1.0,) * 4)


def test_a_walk_from_standing_starts_at_rest():
    walker = Walker(default_subject())
    plan = GaitPlan(step_length=(0.7,), com_velocity=(1.2,), ssp_duration=(0.45,),
                    dsp_duration=(0.17,))
    q, v = walker.standing_state(plan)
    with pytest.raises(InputError, match="at rest"):
        walker.walk(q, v + 0.1, plan, steps=1, from_standing=True)


def test_a_start_from_standing_is_not_given_the_plans_initial_state():
    assert "initial_state" in controller_inputs("effort")
    assert "initial_state" not in controller_inputs("effort", from_standing=True)


def test_the_first_step_starts_from_quiet_standing(tmp_path):
    """The embedded walker leans on flat feet to its start velocity, then walks a step."""
    out, npz = tmp_path / "w.json", tmp_path / "w.npz"
    assert main(["walk", "--start", "standing", "--steps", "1", "--quiet", "--json", str(out),
                 "--out", str(npz)]) == 0
    payload = json.loads(out.read_text())
    jsonschema.validate(payload, contract_schema("walk"))
    start = payload["start"]
    assert start["kind"] == "standing" and start["reached"]
    assert start["com_velocity"] == pytest.approx(start["com_velocity_target"], rel=0.05)
    assert start["com_velocity_target"] <= START_VELOCITY_FRACTION * default_plan(
        default_subject())[0].step(0).com_velocity + 1e-12
    assert "initial_state" not in payload["controller_inputs"]
    (step,) = payload["steps"]
    nominal = default_plan(default_subject())[0].step(0)
    assert step["step_length"]["reference"] == pytest.approx(
        INITIATION_STEP_LENGTH[0] * nominal.step_length)
    assert step["com_velocity"]["reference"] == pytest.approx(
        INITIATION_COM_VELOCITY[0] * nominal.com_velocity)

    result = WalkResult.load(npz)
    assert result.phases[0]["kind"] == "start" and result.phases[1]["kind"] == "ssp"
    leaning = result.phase_index == 0
    assert np.isfinite(result.anchors[leaning]).all()  # heels and toes down throughout
    assert np.abs(result.v[0]).max() == 0.0


def test_pushes_are_not_timed_for_a_start_from_standing(tmp_path, capsys):
    assert main(["study", "robustness", "--start", "standing", "--bisect", "--out",
                 str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--start standing" in err[0]


def test_a_walker_pushed_over_while_leaning_says_so(tmp_path):
    out = tmp_path / "w.json"
    assert main(["walk", "--start", "standing", "--steps", "1", "--quiet", "--push",
                 "0.1:-700:0:0.3", "--json", str(out)]) == 3
    payload = json.loads(out.read_text())
    jsonschema.validate(payload, contract_schema("walk"))
    assert payload["status"] == "fell" and payload["steps"] == []
    assert payload["start"] == {"kind": "standing", "reached": False}
    assert payload["pushes"][0]["phase"] == "start"
