"""End-point MPCs on their own internal models (fast: no plant), and the walker's assembly
of them."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from pygait.control.dsp_mpc import DSP_MAX_RATES, DSPController
from pygait.control.laguerre import Laguerre
from pygait.control.mpc import MomentLimits
from pygait.control.scale import BodyScale
from pygait.control.settings import DoubleSupportSettings, SingleSupportSettings
from pygait.control.ssp_mpc import SSP_MAX_RATES, SSPController
from pygait.control.terms import (
    StepLengthAtLanding,
    SwingFootClearance,
    TouchdownBand,
    TouchdownHeight,
)
from pygait.core.coordinates import COORDINATES
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.dsp_contact import DSPContactModel, contact_parameters
from pygait.internal.ssp import SSPModel
from pygait.internal.state_maps import plant_to_dsp, plant_to_ssp
from pygait.model import HumanModel, default_subject
from pygait.plant.parameters import table_2_3

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

SCALE = BodyScale.of(default_subject())
SSP_LIMITS = tuple(MomentLimits(SCALE.torque(m), SCALE.torque_rate(r)) for m, r in zip(
    SingleSupportSettings().max_moments, SSP_MAX_RATES, strict=True))
DSP_LIMITS = tuple(MomentLimits(SCALE.torque(m), SCALE.torque_rate(r)) for m, r in zip(
    DoubleSupportSettings().max_moments, DSP_MAX_RATES, strict=True))


def ssp_controller(model, band=0.003):
    return SSPController(model, Laguerre(0.9, 6), SSP_LIMITS, 1e-3, band)


def dsp_controller(model, knee_max_deg=35.0):
    return DSPController(model, Laguerre(0.7, 6), DSP_LIMITS, 1e-3, knee_max_deg, 0.5)


@pytest.fixture(scope="module")
def start_state():
    """The embedded default gait at its single-support start (no data needed)."""
    from pygait.plant.parameters import table_2_3
    from pygait.sim.initial_state import initial_state_on_ground
    from pygait.sim.plans import default_plan

    human = HumanModel(default_subject())
    plan, coordinates, rates = default_plan(human.subject)
    q, v = initial_state_on_ground(human, coordinates, rates, table_2_3(), plan.first_stance)
    return human, plan, q, v


@pytest.fixture(scope="module")
def ssp(start_state):
    human, plan, q, v = start_state
    model = SSPModel(human.subject, stance_side=plan.first_stance)
    return model, plant_to_ssp(human, q, v, plan.first_stance, model).x


@pytest.fixture(scope="module")
def dsp_start():
    """A double support of the default walker, right leg leading: both feet on the ground
    (the leading heel and the trailing foot 3 mm deep), walking at 1.1 m/s; ``(model, x,
    params)``. The model's moments act in full (ideal generators): these tests pin the
    MPC's algorithm. With the torque-velocity factor the +0.1 m/s push of
    ``test_dsp_mpc_reaches_velocity_on_its_model`` ends 2.5 mm/s short from this state, a
    limit of the generators (docs/mpc.md, "What limits it"), not of the algorithm."""
    human = HumanModel(default_subject())

    def pose(hip):
        c = {"hip_flexion_r": hip, "hip_flexion_l": -0.2, "knee_angle_r": 0.05,
             "ankle_angle_l": 0.2}
        return human.from_coordinates({k: c.get(k, 0.0) for k in COORDINATES})

    def heel_above_toe(hip):
        points = human.contact_positions(pose(hip))
        return points[0, 2] - points[3, 2]  # leading (right) heel, trailing (left) toe

    q = pose(brentq(heel_above_toe, 0.15, 0.4))
    q[human.index("pelvis_ty")] -= human.contact_positions(q)[3, 2] + 0.003
    v = human.from_coordinates({k: 1.1 if k == "pelvis_tx" else 0.0 for k in COORDINATES})
    points = human.contact_positions(q)
    anchors = np.where(points[:, 2] <= 0.0, points[:, 0], np.nan)
    ideal = dataclasses.replace(table_2_3("dsp"), torque_velocity=False)
    model = DSPContactModel(human.subject, ideal, leading_side="right")
    x = plant_to_dsp(human, q, v, "right", model).x
    return model, x, contact_parameters(human, q, anchors, "right")


def _com_velocity(model, x, params):
    return float(np.asarray(model.outputs(x, params)[1]).ravel()[0])


def test_ssp_mpc_closes_the_loop_on_its_model(start_state, ssp):
    """Re-solving every sample on the internal model itself reaches the step length and
    keeps every applied moment finite and within its bounds."""
    _human, plan, _q, _v = start_state
    model, x = ssp
    ctrl = ssp_controller(model)
    step = model.predictor()
    n = int(round(plan.ssp_duration[0] / MPC_SAMPLE))
    reference = 0.62
    u_prev = np.zeros(4)
    for k in range(n):
        p = ctrl.solve_sample(x, n - k, reference, u_prev, ctrl.context(x),
                              prior=plan.prior("ssp", k, n - k))
        u = p.moments[0]
        assert np.all(np.isfinite(u))
        assert np.all(np.abs(u) <= [lim.max_moment + 1e-9 for lim in ctrl.limits])
        assert np.all(np.abs(u - u_prev) <= [lim.max_rate * MPC_SAMPLE + 1e-6
                                             for lim in ctrl.limits])
        u_prev = u
        x = np.asarray(step(x, u, MPC_SAMPLE)).ravel()
    step_length, heel, *_ = (float(np.asarray(o).ravel()[0]) for o in model.outputs(x))
    vx, vz = np.asarray(ctrl._heel_velocity(x)).ravel()[:2]
    landing = step_length + heel * vx / np.hypot(vz, StepLengthAtLanding().speed_floor)
    assert abs(landing - reference) / reference < 0.005  # where the heel meets the ground
    assert 0.0 <= heel <= 0.010 + 1e-3  # in the touch-down band
    assert ctrl.stats.solves == n


def test_solve_statistics_say_where_the_time_went(ssp):
    """A controller's statistics split its wall time: building its NLPs, and within its
    solves the model evaluations and the QPs; a controller on another's built NLPs builds
    nothing."""
    model, x = ssp
    ctrl = ssp_controller(model)
    for samples in (12, 11):
        ctrl.solve_sample(x, samples, 0.62, np.zeros(4), ctrl.context(x))
    times = ctrl.stats.times()
    assert times["build"] > 0.0
    assert times["solve"] == pytest.approx(sum(ctrl.stats.solve_ms) / 1e3)
    assert 0.0 < times["evaluation"] and 0.0 < times["qp"]
    assert times["evaluation"] + times["qp"] <= times["solve"]
    again = ssp_controller(model)
    again.use_solvers(ctrl.solvers)
    again.solve_sample(x, 12, 0.62, np.zeros(4), again.context(x))
    assert again.stats.times()["build"] == 0.0 and again.stats.times()["solve"] > 0.0


def test_bounds_hold_for_an_unreachable_reference(ssp):
    model, x = ssp
    ctrl = ssp_controller(model)
    sol = ctrl.solve_sample(x, 50, 3.0, np.zeros(4), ctrl.context(x))
    assert np.all(np.isfinite(sol.moments))
    assert np.all(np.abs(sol.moments) <= [lim.max_moment for lim in ctrl.limits])
    # the soft constraints give way, and the plan says by how much
    assert sol.violation > 1e-3 and sol.predicted["step_length"] < 3.0


@pytest.mark.parametrize("change", [0.1, -0.1])
def test_dsp_mpc_reaches_velocity_on_its_model(dsp_start, change):
    """Re-solved every sample on its own model, the DSP MPC speeds the COM up or slows it
    down to its reference at the phase end."""
    model, x, params = dsp_start
    ctrl = dsp_controller(model)
    step = model.predictor()
    v0 = _com_velocity(model, x, params)
    reference, u, n = v0 + change, np.zeros(4), 20
    for k in range(n):
        u = ctrl.solve(x, n - k, reference, u, params=params).moments[0]
        assert np.all(np.isfinite(u))
        x = np.asarray(step(x, u, MPC_SAMPLE, params)[0]).ravel()
    assert abs(_com_velocity(model, x, params) - reference) < 1e-3
    assert ctrl.stats.solves == n


def test_dsp_leading_knee_bound_holds_on_its_model(dsp_start):
    """The leading knee (the next stance knee) stays at or below its bound at every sample
    while the COM velocity is reached; a loose bound lets the MPC fold it (55 deg)."""
    model, x0, params = dsp_start
    step = model.predictor()
    reference = _com_velocity(model, x0, params) + 0.1

    def walk(bound_deg):
        ctrl = dsp_controller(model, knee_max_deg=bound_deg)
        x, u, knees = x0.copy(), np.zeros(4), []
        for k in range(20):
            u = ctrl.solve(x, 20 - k, reference, u, params=params).moments[0]
            x = np.asarray(step(x, u, MPC_SAMPLE, params)[0]).ravel()
            knees.append(float(ctrl._lead_knee(x[:model.nq])))
        return math.degrees(max(knees)), _com_velocity(model, x, params), ctrl

    loose, loose_v, loose_ctrl = walk(90.0)
    held, held_v, held_ctrl = walk(5.0)
    assert loose > 20.0  # the premise: unbounded, the MPC folds the leading knee
    assert held <= 5.0 + 1e-6
    assert abs(held_v - reference) < 1e-3 and abs(loose_v - reference) < 1e-3
    assert held_ctrl.graph_key() != loose_ctrl.graph_key()  # the bound is in the graph


def test_free_end_keeps_the_end_whose_prediction_is_closest(dsp_start):
    """``solve_end_time`` (the free double-support end): each candidate end is solved from
    the same warm start, the closest predicted COM velocity wins, and within the tolerance
    the current end (the first candidate) is kept."""
    model, x, params = dsp_start
    v0 = _com_velocity(model, x, params)
    reference = v0 + 0.2  # out of reach in 6 samples: more time gets closer
    candidates = [6, 7, 5]

    def alone(samples):
        return dsp_controller(model).solve(x, samples, reference, np.zeros(4), params=params)

    misses = {n: abs(alone(n).predicted["com_velocity"] - reference) for n in candidates}
    assert misses[7] < misses[6] < misses[5]  # the premise: a longer phase gets closer

    ctrl = dsp_controller(model)
    kept, samples, ms = ctrl.solve_end_time(x, candidates, reference, np.zeros(4),
                                            "com_velocity", 1e-4, params=params)
    assert samples == 7
    assert abs(kept.predicted["com_velocity"] - reference) == pytest.approx(misses[7])
    assert ms >= kept.solve_ms and ctrl.stats.solves == 3
    np.testing.assert_array_equal(ctrl._previous, kept.coefficients)  # the next warm start

    _, samples, _ = dsp_controller(model).solve_end_time(
        x, candidates, reference, np.zeros(4), "com_velocity", 1.0, params=params)
    assert samples == 6  # nothing is better by 1 m/s: the current end stays

    # a reachable reference: the current end's plan meets it, so nothing else is solved
    ctrl = dsp_controller(model)
    kept, samples, _ = ctrl.solve_end_time(x, candidates, v0 + 0.03, np.zeros(4),
                                           "com_velocity", 1e-3, params=params)
    assert kept.ok and abs(kept.predicted["com_velocity"] - v0 - 0.03) < 1e-3
    assert samples == 6 and ctrl.stats.solves == 1


def test_ssp_bounds_move_to_the_plants_ground(start_state, ssp):
    """With the plant's ground ``d`` above the model's (the stance foot sunk into the
    penalty ground), the heel touches down within ``[d, d + band]`` and the mid-swing
    clearance is measured from ``d``; closed on the model, the heel lands on the ground it
    was given."""
    _human, plan, _q, _v = start_state
    model, x = ssp
    ctrl = ssp_controller(model)
    flat, raised = ctrl.context(x), ctrl.context(x, 0.004)
    assert flat["ground"] == 0.0 and raised["ground"] == 0.004
    assert raised["heel_height"] == flat["heel_height"]
    n = 30
    band, heel = TouchdownBand(0.010), SwingFootClearance("heel")
    assert TouchdownHeight().lower(1, n, raised)[0] == pytest.approx(0.004)
    assert band.lower(1, n, raised)[0] == pytest.approx(-0.004 - 0.010)
    heel_flat, heel_raised = (heel.lower(n, n, c) for c in (flat, raised))
    mid = heel.relaxed_samples
    assert heel_raised[mid] == pytest.approx(0.004 + heel.clearance)
    assert heel_flat[mid] == pytest.approx(heel.clearance)
    np.testing.assert_allclose(heel_raised[n - heel.approach_samples:], 0.004)
    assert heel_raised[0] == pytest.approx(min(0.004, raised["heel_height"]) - 1e-3)

    step = model.predictor()
    n = int(round(plan.ssp_duration[0] / MPC_SAMPLE))

    def landing_height(ground):
        c, xk, u = ssp_controller(model), x.copy(), np.zeros(4)
        for k in range(n):
            u = c.solve_sample(xk, n - k, 0.62, u, c.context(xk, ground),
                               prior=plan.prior("ssp", k, n - k)).moments[0]
            xk = np.asarray(step(xk, u, MPC_SAMPLE)).ravel()
        return float(np.asarray(model.outputs(xk)[1]).ravel()[0])

    assert -2e-3 <= landing_height(0.0) <= 0.010 + 1e-3
    assert 0.004 - 2e-3 <= landing_height(0.004) <= 0.004 + 0.010 + 1e-3


def test_ssp_step_length_extrapolates_the_heel_to_the_ground(start_state, ssp):
    """The predicted step length is the heel's position at the plan's end moved on along its
    final velocity to the plant's ground, ``x + h v_x / sqrt(v_z^2 + 0.1^2)``; checked on
    one plan against the model rolled out by hand."""
    from pygait.sim.plans import default_plan

    plan = default_plan(prior="measured")[0]  # a plausible set of moments to roll out
    model, x0 = ssp
    ctrl = ssp_controller(model)
    samples, ground = 20, 0.004
    entry = ctrl._solver_for(samples)
    horizon = entry["horizon"]
    c = ctrl.fit(plan.prior("ssp", 0, horizon))
    dts = np.where(np.arange(horizon) < samples, MPC_SAMPLE, 0.0)
    p = np.concatenate([x0, [ground], [0.6], dts])
    moments = (entry["B"] @ c).reshape(4, horizon).T
    step, x = model.predictor(), x0.copy()
    for k in range(samples):
        x = np.asarray(step(x, moments[k], MPC_SAMPLE)).ravel()
    sl, heel, *_ = (float(np.asarray(o).ravel()[0]) for o in model.outputs(x))
    vx, vz = np.asarray(ctrl._heel_velocity(x)).ravel()[:2]
    values = [float(np.asarray(o).ravel()[0]) for o in entry["predicted"](c, p)]
    predicted = dict(zip(entry["names"], values, strict=True))
    floor = StepLengthAtLanding().speed_floor
    assert predicted["step_length"] == pytest.approx(
        sl + (heel - ground) * vx / np.hypot(vz, floor), abs=1e-9)
    assert abs(predicted["step_length"] - sl) > 1e-4  # the test can tell them apart
    assert predicted["heel_height"] == pytest.approx(heel, abs=1e-12)


def test_walker_switches_parameter_sets_per_phase_and_role():
    """``--params table2.3-phases``: the walker's plant and internal models take Table 2.3's
    column of the phase and the role of each leg, and the result records all four sets."""
    from pygait.plant.parameters import table_2_3_roles
    from pygait.sim.walker import Walker

    walker = Walker(default_subject(), table_2_3_roles("ssp", "left"),
                    phase_params=table_2_3_roles)
    for kind in ("ssp", "dsp"):
        for stance in ("left", "right"):
            expected = table_2_3_roles(kind, stance)
            assert walker._plant_for(kind, stance).params == expected
    ssp_left = walker.single_support("left").plant.params
    assert ssp_left == table_2_3_roles("ssp", "left")
    assert walker.double_support("right").plant.params == table_2_3_roles("dsp", "left")
    # the stance knee's damping differs by role in the SSP column (Table 2.3: 50 vs 4.8)
    assert ssp_left.joint("knee", "l").damping != ssp_left.joint("knee", "r").damping
    record = walker._params_record()["per_phase_role"]
    assert set(record) == {"ssp_left", "ssp_right", "dsp_left", "dsp_right"}
    # the SSP model of a left stance is built from the same set
    model = walker.single_support("left").model
    assert model.passive.damping == pytest.approx(
        [ssp_left.joint(j, s).damping for j, s in (("ankle", "l"), ("hip", "r"),
                                                    ("knee", "r"), ("ankle", "r"))])


def test_walker_shares_graphs_between_symmetric_sides():
    """The left and right models of a symmetric walker are the same functions (checked at
    random points), so the second side, and the next walker of the same subject and
    parameters, reuse the first side's NLPs; a prosthesis on one side, or another subject,
    makes the models differ, and then nothing is shared."""
    from pygait.plant.parameters import table_2_3
    from pygait.sim.walker import Walker

    rng = np.random.default_rng(3)
    walker = Walker(default_subject())
    left, right = walker.single_support("left").mpc, walker.single_support("right").mpc
    assert left.model.same_dynamics(right.model) and right.solvers is left.solvers
    step_l, step_r = left.model.predictor(), right.model.predictor()
    for _ in range(5):
        x = rng.normal(0, 0.3, 2 * left.model.nq)
        u = rng.normal(0, 50, 4)
        assert np.array_equal(np.array(step_l(x, u, MPC_SAMPLE)),
                              np.array(step_r(x, u, MPC_SAMPLE)))
    lead_r, lead_l = walker.double_support("right").mpc, walker.double_support("left").mpc
    assert lead_r.model.same_dynamics(lead_l.model) and lead_l.solvers is lead_r.solvers
    assert left.stats is not right.stats  # warm starts and statistics stay per side

    again = Walker(default_subject())  # the next walk of a study
    assert again.single_support("right").mpc.solvers is left.solvers
    assert again.double_support("left").mpc.solvers is lead_r.solvers

    params = table_2_3().with_joint("ankle", "r", stiffness=540.0)
    amputee = Walker(default_subject(), params, prosthesis_side="right")
    a_left, a_right = (amputee.single_support(s).mpc for s in ("left", "right"))
    assert not a_left.model.same_dynamics(a_right.model)
    assert a_right.solvers is not a_left.solvers
    d_right, d_left = (amputee.double_support(s).mpc for s in ("right", "left"))
    assert d_left.solvers is not d_right.solvers
    from pygait.subject.anthropometry import Subject

    tall = Walker(Subject.winter(80.0, 1.95, name="tall"))
    assert tall.single_support("left").mpc.solvers is not left.solvers


def test_walker_moment_bounds_come_from_the_settings():
    """The settings' moment bounds, in the subject's m g L, are the controllers' in N m (the
    rate bounds are the controllers' own, in m g L per sqrt(L / g)); they scale with the
    subject; a prosthetic ankle's is zero in every role."""
    from pygait.control.settings import WalkSettings
    from pygait.sim.walker import Walker
    from pygait.subject.anthropometry import Subject

    settings = WalkSettings.from_dict({"ssp": {"max_moments": [0.3, 0.2, 0.25, 0.1]},
                                       "dsp": {"max_moments": [0.4, 0.3, 0.2, 0.15]}})
    walker = Walker(default_subject(), settings=settings)
    ssp, dsp = walker.single_support("left").mpc, walker.double_support("right").mpc
    unit = walker.scale.moment
    assert unit == pytest.approx(72.6 * 9.81 * default_subject().leg_length)
    assert [lim.max_moment for lim in ssp.limits] == pytest.approx(
        [0.3 * unit, 0.2 * unit, 0.25 * unit, 0.1 * unit])
    assert [lim.max_moment for lim in dsp.limits] == pytest.approx(
        [0.4 * unit, 0.3 * unit, 0.2 * unit, 0.15 * unit])
    assert [lim.max_rate for lim in ssp.limits] == pytest.approx(
        [r * unit / walker.scale.time for r in SSP_MAX_RATES])
    heavy = Walker(Subject.winter(108.9, 1.8034), settings=settings)  # 1.5 x the mass
    assert heavy.single_support("left").mpc.limits[0].max_moment == pytest.approx(
        1.5 * ssp.limits[0].max_moment)
    amputee = Walker(default_subject(), settings=settings, prosthesis_side="left")
    assert amputee.single_support("left").mpc.limits[0].max_moment == 0.0  # stance ankle
    assert amputee.double_support("right").mpc.limits[0].max_moment == 0.0  # trailing
    assert amputee.double_support("left").mpc.limits[3].max_moment == 0.0  # leading


def test_sqp_stopping_test_never_converges_on_an_infinite_start():
    """An overflowing start (infinite merit) gains infinitely from any finite step: the gain
    test must not read that as convergence (inf - x <= tol * inf)."""
    from pygait.control.sqp import converged

    c = np.ones(4)
    big_step = np.full(4, 0.5)
    assert not converged(np.inf, 10.0, big_step, c, 1e-4)
    assert converged(np.inf, 10.0, np.full(4, 1e-9), c, 1e-4)  # a tiny step
    assert converged(10.0, 10.0 - 1e-7, big_step, c, 1e-4)  # a tiny gain
    assert not converged(10.0, 5.0, big_step, c, 1e-4)


def test_stance_knee_pattern_stretches_over_the_planned_phase():
    """The stance-knee reference: interpolated over the phase fraction, clamped outside it;
    the constant reference without a pattern."""
    from dataclasses import replace

    from pygait.control.plan import GaitPlan
    from pygait.sim.plans import default_plan

    plan = GaitPlan(step_length=(0.6,), com_velocity=(1.2,), ssp_duration=(0.45,),
                    dsp_duration=(0.17,), knee_reference=0.1, knee_pattern=(0.3, 0.1, -0.05))
    assert plan.knee_target(0.0) == pytest.approx(0.3)
    assert plan.knee_target(0.25) == pytest.approx(0.2)
    assert plan.knee_target(0.75) == pytest.approx(0.025)
    assert plan.knee_target(1.4) == pytest.approx(-0.05)
    assert plan.knee_target(np.array([0.25, 0.75])) == pytest.approx([0.2, 0.025])
    assert replace(plan, knee_pattern=()).knee_target(0.25) == 0.1
    assert default_plan()[0].knee_pattern == ()  # the predictive default: a constant
    embedded, coordinates, _ = default_plan(prior="measured")
    pattern = np.degrees(embedded.knee_pattern)
    assert len(pattern) > 10
    assert pattern[0] == pytest.approx(math.degrees(coordinates[
        f"knee_angle_{embedded.first_stance[0]}"]), abs=0.5)
    assert pattern.max() > 10.0 and pattern[-1] < 2.0


def test_plan_references_per_step_and_their_checks():
    """References given per step: the last repeats; every value must be finite and > 0."""
    from pygait.control.plan import GaitPlan
    from pygait.core.errors import InputError

    plan = GaitPlan(step_length=(0.6,), com_velocity=(1.2,), ssp_duration=(0.45,),
                    dsp_duration=(0.17,), first_stance="right")
    varied = plan.with_references(step_length=[0.6, 0.65, 0.7], com_velocity=1.3)
    assert [varied.step(k).step_length for k in range(4)] == [0.6, 0.65, 0.7, 0.7]
    assert {varied.step(k).com_velocity for k in range(4)} == {1.3}
    assert [varied.step(k).stance_side for k in range(3)] == ["right", "left", "right"]
    assert varied.duration(2) == pytest.approx(2 * (0.45 + 0.17))
    for bad in (0.0, -1.0, float("nan"), [0.6, float("inf")], []):
        with pytest.raises(InputError, match="step_length"):
            plan.with_references(step_length=bad)


def test_a_constraint_that_cannot_be_met_relaxes_only_its_own_rows(dsp_start):
    """Soft constraints: a leading-knee bound below the knee's measured angle cannot hold in
    the first samples; the solve still converges to its best compromise, that block is the
    one violated, and the other blocks hold."""
    model, x, params = dsp_start
    ctrl = dsp_controller(model, knee_max_deg=0.5)  # the knee starts at 2.9 deg
    v0 = _com_velocity(model, x, params)
    plan = ctrl.solve(x, 16, v0 + 0.05, np.zeros(4), params=params)
    assert plan.ok and plan.violation > 0.01  # rad: the knee is above its bound
    entry = ctrl._solver_for(16)
    dts = np.where(np.arange(entry["horizon"]) < 16, MPC_SAMPLE, 0.0)
    p = np.concatenate([x, params, [v0 + 0.05], dts])
    _r, g = (np.asarray(v).ravel() for v in entry["values"](plan.coefficients, p))
    start, violated = 0, {}
    for constraint, size in entry["blocks"]:
        lo = constraint.lower(size, 16, {})
        violated[constraint.name] = float(np.max(np.maximum(0.0, lo - g[start:start + size])))
        start += size
    assert violated["leading_knee_bound"] > 0.01
    assert sum(violated.values()) == pytest.approx(plan.violation)
    others = {k: v for k, v in violated.items() if k != "leading_knee_bound"}
    assert max(others.values()) < 1e-3, others


def _one_coefficient_nlp() -> dict:
    """min (c - 1)^2 with one moment row |c| <= 10 and no path constraints."""
    import casadi as cs

    from pygait.control.buffered import Buffered

    c, p = cs.SX.sym("c"), cs.SX.sym("p", 0)
    r = cs.vertcat(c - 1.0)
    g = cs.SX(0, 1)
    terms = cs.Function("terms", [c, p], [r, g, cs.jacobian(r, c), cs.jacobian(g, c)])
    values = cs.Function("values", [c, p], [r, g])
    qp = cs.conic("qp", "daqp", {"h": cs.Sparsity.dense(1, 1), "a": cs.Sparsity.dense(2, 1)},
                  {"error_on_fail": False})
    return {"terms": Buffered(terms), "values": Buffered(values),
            "qp": Buffered(qp, outputs=("x",)), "n_g": 0, "blocks": []}


@pytest.mark.parametrize("stopped", [False, True])
def test_a_stopped_sqp_returns_cancelled_before_its_first_iteration(stopped):
    import threading

    from pygait.control.sqp import GaussNewtonSQP

    stop = threading.Event()
    if stopped:
        stop.set()
    one = np.ones((1, 1))
    result = GaussNewtonSQP().solve(
        _one_coefficient_nlp(), np.zeros(1), np.zeros(0), np.zeros(0), one, one,
        np.zeros((1, 1)), np.full(1, 10.0), np.full(1, 100.0), np.zeros(1), np.zeros(1),
        np.zeros(1, bool), np.zeros(2, bool), stop=stop)
    if stopped:
        assert (result.status, result.iterations, result.c[0]) == ("cancelled", 0, 0.0)
    else:
        assert result.ok and result.c[0] == pytest.approx(1.0, abs=1e-6)
