"""End-point MPCs on their own internal models (fast: no plant)."""

import numpy as np
import pytest

from pygait.control.dsp_mpc import DSPController
from pygait.control.dsp_mpc import DSPController as _DSPController
from pygait.control.mpc import MomentLimits
from pygait.control.ssp_mpc import SSPController
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.dsp import DSPModel
from pygait.internal.ssp import SSPModel
from pygait.internal.state_maps import plant_to_ssp
from pygait.model import HumanModel, default_subject

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def start_state():
    """The embedded default gait at its single-support start (no data needed)."""
    from pygait.plant.parameters import table_2_3
    from pygait.sim.initial_state import initial_state_on_ground
    from pygait.sim.plans import default_plan

    human = HumanModel(default_subject())
    plan, coordinates, rates = default_plan(human.total_mass)
    q, v = initial_state_on_ground(human, coordinates, rates, table_2_3(), plan.first_stance)
    return human, plan, q, v


def test_ssp_mpc_closes_the_loop_on_its_model(start_state):
    """Re-solving every sample on the internal model itself reaches the step length and
    keeps every applied moment finite and within its bounds."""
    human, plan, q, v = start_state
    stance = plan.first_stance
    model = SSPModel(human.subject, stance_side=stance, hip_reaction=1.0)
    ctrl = SSPController(model)
    x = plant_to_ssp(human, q, v, stance).x
    step = model.predictor()
    n = int(round(plan.ssp_duration[0] / MPC_SAMPLE))
    reference = 0.62
    u_prev = np.zeros(4)
    for k in range(n):
        p = ctrl.solve(x, n - k, reference, u_prev, context=ctrl.heights(x),
                       prior=plan.prior("ssp", k, n - k))
        u = p.moments[0]
        assert np.all(np.isfinite(u))
        assert np.all(np.abs(u) <= [lim.max_moment + 1e-9 for lim in ctrl.limits])
        assert np.all(np.abs(u - u_prev) <= [lim.max_rate * MPC_SAMPLE + 1e-6
                                             for lim in ctrl.limits])
        u_prev = u
        x = np.asarray(step(x, u, MPC_SAMPLE)).ravel()
    step_length, heel, *_ = (np.asarray(o).ravel() for o in model.outputs(x))
    assert abs(step_length[0] - reference) / reference < 0.005
    assert abs(heel[0]) < 0.01
    assert ctrl.stats.solves == n
    assert ctrl.stats.failures <= 2


def test_ssp_com_velocity_term_pulls_the_plan_to_its_target(start_state):
    """``com_velocity_weight``: two more residual rows and two more NLP parameters (the
    target); a plan with the term ends closer to a COM-velocity target than one without;
    a solve without a target, and a negative weight, are refused. ``heel_cop`` adds the heel
    side of the centre-of-pressure bound to the pivoting model."""
    human, plan, q, v = start_state
    stance = plan.first_stance
    model = SSPModel(human.subject, stance_side=stance, hip_reaction=1.0, hat_pitch=0.134,
                     stance_foot="pivot")
    x = plant_to_ssp(human, q, v, stance, model).x
    n = int(round(plan.ssp_duration[0] / MPC_SAMPLE))
    plain, pulled = SSPController(model), SSPController(model, com_velocity_weight=1.0)
    assert (plain.n_param, pulled.n_param) == (1, 3)
    assert plain.graph_key() != pulled.graph_key()
    target = (1.2, -0.1)
    context = {**pulled.heights(x), "com_velocity_target": target}
    ends = {}
    for name, ctrl in (("plain", plain), ("pulled", pulled)):
        sol = ctrl.solve(x, n, 0.62, np.zeros(4), context=context,
                         prior=plan.prior("ssp", 0, n))
        assert np.all(np.isfinite(sol.moments))
        ends[name] = sol.predicted["com_velocity"]
    assert abs(ends["pulled"] - target[0]) < abs(ends["plain"] - target[0])
    with pytest.raises(ValueError, match="com_velocity_target"):
        pulled.solve(x, n, 0.62, np.zeros(4), context=pulled.heights(x))
    with pytest.raises(ValueError, match="com_velocity_weight"):
        SSPController(model, com_velocity_weight=-1.0)
    heel = SSPController(model, heel_cop=True)
    assert heel.graph_key() != plain.graph_key()
    kinds = [kind for kind, _ in heel._solver_for(n)["kinds"]]
    assert "cop_heel" in kinds and "cop_heel" not in [k for k, _ in
                                                      plain._solver_for(n)["kinds"]]


def test_dsp_trailing_toe_bound_adds_its_rows(start_state):
    """``trailing_min_load``: one row per predicted sample ("trail_load"); none without."""
    human, _plan, _q, _v = start_state
    from pygait.internal.dsp_contact import DSPContactModel

    model = DSPContactModel(human.subject, leading_side="right")
    free, bound = DSPController(model), DSPController(model, trailing_min_load=0.0)
    assert bound.graph_key() != free.graph_key()
    rows = dict(bound._solver_for(10)["kinds"])
    assert rows["trail_load"] == rows["push"]  # one per predicted sample
    assert "trail_load" not in dict(free._solver_for(10)["kinds"])
    assert DSPController(model, trailing_min_load=float("-inf")).trailing_min_load is None


def test_dsp_weight_acceptance_along_the_phase_adds_its_rows(start_state):
    """``lead_path_load``: on the free-foot model one row per predicted sample but the
    first, whose force the current state fixes; on a pinned one every sample; none
    without."""
    human, _plan, _q, _v = start_state
    from pygait.internal.dsp_contact import DSPContactModel

    model = DSPContactModel(human.subject, leading_side="right")
    free, bound = DSPController(model), DSPController(model, lead_path_load=0.2)
    assert bound.graph_key() != free.graph_key()
    rows = dict(bound._solver_for(10)["kinds"])
    assert rows["lead_path_load"] == rows["push"] - 1
    assert "lead_path_load" not in dict(free._solver_for(10)["kinds"])
    pinned = DSPController(DSPModel(human.subject, leading_side="right"), lead_path_load=0.2)
    rows = dict(pinned._solver_for(10)["kinds"])
    assert rows["lead_path_load"] == rows["push"]  # a pin's force depends on the moments


def test_dsp_mpc_reaches_velocity_on_its_model(start_state):
    """From a consistent double-support state with both knees flexed (the chain is regular
    there; with both knees straight it is singular, see docs/mpc.md), the DSP MPC re-solved
    every sample on its own model reaches a COM velocity reference."""
    human, plan, q, v = start_state
    model = DSPModel(human.subject, leading_side="right")
    ctrl = DSPController(model)
    s = np.array([0.25, 0.25, 0.5, 0.2])  # trailing ankle, trailing knee, hip, leading knee
    p = np.asarray(model.constraint(s)[0]).ravel()  # leading ankle where the chain puts it
    J = np.asarray(model.constraint(s)[1])
    ds = np.array([1.0, 0.5, -1.0, 0.5])
    ds = ds - np.linalg.pinv(J) @ (J @ ds)  # J ds = 0: the feet stay put
    x = np.concatenate([s, ds])
    step = model.predictor()
    n = 20
    v0 = float(np.asarray(model.outputs(x, p)[1]).ravel()[0])
    reference = v0 + 0.1
    u_prev = np.zeros(4)
    for k in range(n):
        sol = ctrl.solve(x, n - k, reference, u_prev, extra=p)
        assert np.all(np.isfinite(sol.moments))
        u_prev = sol.moments[0]
        x = np.asarray(step(x, u_prev, MPC_SAMPLE, p)[0]).ravel()
    vcom = float(np.asarray(model.outputs(x, p)[1]).ravel()[0])
    assert abs(vcom - reference) < 0.01 * abs(reference) + 1e-3
    assert ctrl.stats.solves == n


def _pinned_dsp_start():
    """A consistent pinned-heel double-support state with both knees flexed (the chain is
    regular there): ``(model, x0, p, step, v0)``."""
    model = DSPModel(default_subject(), leading_side="right")
    s = np.array([0.25, 0.25, 0.5, 0.2])
    p = np.asarray(model.constraint(s)[0]).ravel()
    J = np.asarray(model.constraint(s)[1])
    ds = np.array([1.0, 0.5, -1.0, 0.5])
    x0 = np.concatenate([s, ds - np.linalg.pinv(J) @ (J @ ds)])
    v0 = float(np.asarray(model.outputs(x0, p)[1]).ravel()[0])
    return model, x0, p, model.predictor(), v0


def test_dsp_leading_knee_bound_holds_on_its_model():
    """``lead_knee_max``: on its own model the DSP MPC reaches the same COM velocity with the
    leading knee held at or below the bound at every sample, where without it the knee
    folds (0.67 rad from 0.2)."""
    model, x0, p, step, v0 = _pinned_dsp_start()

    def walk(bound):
        ctrl = DSPController(model, lead_knee_max=bound)
        x, u, knees = x0.copy(), np.zeros(4), []
        for k in range(20):
            u = ctrl.solve(x, 20 - k, v0 + 0.1, u, extra=p).moments[0]
            x = np.asarray(step(x, u, MPC_SAMPLE, p)[0]).ravel()
            knees.append(x[3])  # DSPModel's leading knee
        vcom = float(np.asarray(model.outputs(x, p)[1]).ravel()[0])
        return max(knees), vcom, ctrl

    free_knee, free_v, free = walk(None)
    held_knee, held_v, held = walk(0.3)
    assert free_knee > 0.5  # the premise: unbounded, the MPC folds the leading knee
    assert held_knee <= 0.3 + 1e-6
    assert abs(held_v - (v0 + 0.1)) < 1e-3 and abs(free_v - (v0 + 0.1)) < 1e-3
    kinds = [k for k, _ in held._solver_for(20)["kinds"]]
    assert "lead_knee_max" in kinds
    assert "lead_knee_max" not in [k for k, _ in free._solver_for(20)["kinds"]]
    assert held.graph_key() != free.graph_key()  # no NLP sharing across the two


def test_dsp_weight_acceptance_holds_on_its_model():
    """``lead_path_load``: on its own (pinned-heel) model the DSP MPC reaches the same COM
    velocity with the leading foot carrying at least a tenth of the body weight at every
    sample, where without the bound it starts at 2-5 %."""
    model, x0, p, step, v0 = _pinned_dsp_start()
    weight = model.total_mass * 9.81

    def walk(floor):
        ctrl = DSPController(model, lead_path_load=floor)
        x, u, loads = x0.copy(), np.zeros(4), []
        for k in range(20):
            u = ctrl.solve(x, 20 - k, v0 + 0.1, u, extra=p).moments[0]
            x_next, lam = step(x, u, MPC_SAMPLE, p)
            x = np.asarray(x_next).ravel()
            loads.append(float(np.asarray(lam).ravel()[1]) / weight)
        vcom = float(np.asarray(model.outputs(x, p)[1]).ravel()[0])
        return np.array(loads), vcom

    free_loads, free_v = walk(0.0)
    held_loads, held_v = walk(0.1)
    assert free_loads[:3].max() < 0.05  # the premise: unbounded, the leading foot is light
    assert held_loads.min() >= 0.1 - 1e-3
    assert abs(held_v - (v0 + 0.1)) < 1e-3 and abs(free_v - (v0 + 0.1)) < 1e-3


def test_dsp_trailing_ankle_term_on_its_model():
    """``trailing_ankle_weight``: a second end-point row pulls the trailing ankle's final
    angle to the target given in the context (the NLP's last parameter), while the COM
    velocity still reaches its reference; without a target the solve is refused."""
    model, x0, p, step, v0 = _pinned_dsp_start()

    def walk(weight, target=0.0):
        ctrl = DSPController(model, trailing_ankle_weight=weight)
        x, u = x0.copy(), np.zeros(4)
        for k in range(20):
            u = ctrl.solve(x, 20 - k, v0 + 0.1, u, extra=p,
                           context={"trailing_ankle_target": target}).moments[0]
            x = np.asarray(step(x, u, MPC_SAMPLE, p)[0]).ravel()
        ankle = float(ctrl._trail_ankle(x[:model.nq]))
        vcom = float(np.asarray(model.outputs(x, p)[1]).ravel()[0])
        return ankle, vcom, ctrl

    free_ankle, free_v, free = walk(0.0)
    target = free_ankle + 0.1  # rad: 5.7 deg from where the free plan ends it
    held_ankle, held_v, held = walk(1.0, target)
    assert abs(held_ankle - target) < 0.3 * abs(free_ankle - target)
    assert abs(held_v - (v0 + 0.1)) < 2e-3 and abs(free_v - (v0 + 0.1)) < 1e-3
    assert (free.n_param, held.n_param) == (model.n_param, model.n_param + 1)
    assert held.graph_key() != free.graph_key()
    with pytest.raises(ValueError, match="trailing_ankle_target"):
        held.solve(x0, 20, v0, np.zeros(4), extra=p)
    with pytest.raises(ValueError, match="trailing_ankle_weight"):
        DSPController(model, trailing_ankle_weight=-1.0)


def test_bounds_hold_for_an_unreachable_reference(start_state):
    human, plan, q, v = start_state
    model = SSPModel(human.subject, stance_side=plan.first_stance)
    ctrl = SSPController(model)
    x = plant_to_ssp(human, q, v, plan.first_stance).x
    sol = ctrl.solve(x, 50, 3.0, np.zeros(4), context=ctrl.heights(x))
    assert np.all(np.isfinite(sol.moments))
    assert np.all(np.abs(sol.moments) <= [lim.max_moment for lim in ctrl.limits])
    assert sol.predicted["step_length"] < 1.5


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
            assert walker._params(kind, stance) == expected
            assert walker._plant_for(kind, stance).params == expected
    # the stance knee's damping differs by role in the SSP column (Table 2.3: 50 vs 4.8)
    ssp_left = walker._plant_for("ssp", "left").params
    assert ssp_left.joint("knee", "l").damping != ssp_left.joint("knee", "r").damping
    assert walker._plant_for("ssp", "left") is walker._plant_for("ssp", "left")  # cached
    record = walker._params_record()["per_phase_role"]
    assert set(record) == {"ssp_left", "ssp_right", "dsp_left", "dsp_right"}
    # the SSP model of a left stance is built from the same set
    model = walker.ssp_controller("left").model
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
    left, right = walker.ssp_controller("left"), walker.ssp_controller("right")
    assert left.model.same_dynamics(right.model) and right._solvers is left._solvers
    step_l, step_r = left.model.predictor(), right.model.predictor()
    for _ in range(5):
        x = rng.normal(0, 0.3, 2 * left.model.nq)
        u = rng.normal(0, 50, 4)
        assert np.array_equal(np.array(step_l(x, u, MPC_SAMPLE)),
                              np.array(step_r(x, u, MPC_SAMPLE)))
    lead_r, lead_l = walker.dsp_controller("right"), walker.dsp_controller("left")
    assert lead_r.model.same_dynamics(lead_l.model) and lead_l._solvers is lead_r._solvers
    assert left.stats is not right.stats  # warm starts and statistics stay per side

    # a second walker of the same subject and parameters (the next walk of a study)
    again = Walker(default_subject())
    assert again.ssp_controller("right")._solvers is left._solvers
    assert again.dsp_controller("left")._solvers is lead_r._solvers

    params = table_2_3().with_joint("ankle", "r", stiffness=540.0)
    amputee = Walker(default_subject(), params, prosthesis_side="right")
    a_left, a_right = amputee.ssp_controller("left"), amputee.ssp_controller("right")
    assert not a_left.model.same_dynamics(a_right.model)
    assert a_right._solvers is not a_left._solvers
    d_right, d_left = amputee.dsp_controller("right"), amputee.dsp_controller("left")
    assert d_left._solvers is not d_right._solvers
    # another subject: nothing shared either
    from pygait.subject.anthropometry import Subject

    tall = Walker(Subject.winter(80.0, 1.95, name="tall"))
    assert tall.ssp_controller("left")._solvers is not left._solvers


def test_held_hat_controllers_hold_the_plans_pitch():
    """``ssp_hat="held"``: the SSP model holds the HAT at the pitch the walk passes (the
    plan's HAT reference), one controller per pitch, its graphs shared with the other side
    but not with the point-mass model; ``"point"`` ignores the pitch; "held" without one is
    refused."""
    from pygait.sim.walker import Walker, WalkSettings

    held = Walker(default_subject(), settings=WalkSettings(ssp_hat="held"))
    left, right = held.ssp_controller("left", 0.134), held.ssp_controller("right", 0.134)
    assert left.model.hat_pitch == 0.134 and right._solvers is left._solvers
    assert held.ssp_controller("left", 0.134) is left
    assert held.ssp_controller("left", 0.0).model.hat_pitch == 0.0
    with pytest.raises(ValueError, match="hat_reference"):
        held.ssp_controller("left")
    point = Walker(default_subject()).ssp_controller("left", 0.134)
    assert point.model.hat_pitch is None and point._solvers is not left._solvers
    assert not point.model.same_dynamics(left.model)


def test_sqp_stopping_test_never_converges_on_an_infinite_start():
    """An overflowing start (infinite merit) gains infinitely from any finite step: the gain
    test must not read that as convergence (it used to: inf - x <= tol * inf)."""
    from pygait.control.mpc import converged

    c = np.ones(4)
    big_step = np.full(4, 0.5)
    assert not converged(np.inf, 10.0, 0.0, big_step, c, 1e-6, 1e-4)
    assert converged(np.inf, 10.0, 0.0, np.full(4, 1e-9), c, 1e-6, 1e-4)  # a tiny step
    assert converged(10.0, 10.0 - 1e-7, 0.0, big_step, c, 1e-6, 1e-4)  # a tiny gain
    assert not converged(10.0, 5.0, 0.0, big_step, c, 1e-6, 1e-4)
    assert not converged(10.0, 10.0, 1.0, np.zeros(4), c, 1e-6, 1e-4)  # infeasible


def test_walker_refuses_bad_end_point_options():
    from pygait.sim.walker import Walker, WalkSettings

    for field, value, message in (("ssp_com_velocity_weight", -0.1, "ssp_com_velocity_weight"),
                                  ("ssp_com_velocity_weight", float("nan"),
                                   "ssp_com_velocity_weight"),
                                  ("dsp_trailing_min_load", 1.0, "dsp_trailing_min_load"),
                                  ("dsp_trailing_min_load", float("nan"),
                                   "dsp_trailing_min_load"),
                                  ("dsp_lead_path_load", -0.1, "dsp_lead_path_load"),
                                  ("dsp_lead_path_load", float("nan"), "dsp_lead_path_load"),
                                  ("dsp_trailing_ankle_weight", -0.1,
                                   "dsp_trailing_ankle_weight"),
                                  ("dsp_trailing_ankle_weight", float("inf"),
                                   "dsp_trailing_ankle_weight"),
                                  ("dsp_velocity_ceiling", -0.01, "dsp_velocity_ceiling"),
                                  ("dsp_velocity_ceiling", float("nan"),
                                   "dsp_velocity_ceiling")):
        with pytest.raises(ValueError, match=message):
            Walker(default_subject(), settings=WalkSettings(**{field: value}))
    # the defaults, reported: no term, no bound
    reported = WalkSettings().to_dict()
    assert (reported["ssp_com_velocity_weight"], reported["ssp_heel_cop"],
            reported["dsp_trailing_min_load"], reported["dsp_lead_path_load"],
            reported["dsp_trailing_ankle_weight"], reported["dsp_velocity_ceiling"]) == (
        0.0, False, None, 0.0, 0.0, None)


def test_walker_refuses_a_free_leading_foot_with_a_flat_trailing_foot():
    from pygait.model import default_subject
    from pygait.sim.walker import Walker, WalkSettings

    with pytest.raises(ValueError, match="dsp_trailing_foot='toe'"):
        Walker(default_subject(), settings=WalkSettings(dsp_trailing_foot="flat"))
    # the pinned heel needs the toe pivot too (DSPModel's rule); a pinned flat foot does not
    Walker(default_subject(), settings=WalkSettings(dsp_trailing_foot="flat",
                                                    dsp_leading_foot="flat"))
    # a free trailing toe is on the plant's contact, as the free leading foot is
    with pytest.raises(ValueError, match="needs dsp_leading_foot='contact'"):
        Walker(default_subject(), settings=WalkSettings(dsp_trailing_foot="contact",
                                                        dsp_leading_foot="heel"))
    with pytest.raises(ValueError, match="dsp_trailing_foot must be"):
        Walker(default_subject(), settings=WalkSettings(dsp_trailing_foot="heel"))
    walker = Walker(default_subject(), settings=WalkSettings(dsp_trailing_foot="contact"))
    model = walker.dsp_controller("right").model
    assert (model.trailing_foot, model.nq, model.n_param) == ("contact", 8, 9)


def test_free_end_keeps_the_end_whose_prediction_is_closest(start_state):
    """``solve_end_time`` (the walker's free double-support end): each candidate end is
    solved from the same warm start, the closest predicted COM velocity wins, and within the
    tolerance the current end (the first candidate) is kept."""
    human, plan, q, v = start_state
    model = DSPModel(human.subject, leading_side="right")
    s = np.array([0.25, 0.25, 0.5, 0.2])
    p = np.asarray(model.constraint(s)[0]).ravel()
    J = np.asarray(model.constraint(s)[1])
    ds = np.array([1.0, 0.5, -1.0, 0.5])
    x = np.concatenate([s, ds - np.linalg.pinv(J) @ (J @ ds)])
    v0 = float(np.asarray(model.outputs(x, p)[1]).ravel()[0])
    reference = v0 + 0.5  # out of reach in 6 samples: more time gets closer
    candidates = [6, 7, 5]
    # bounds under which the premise holds on this state (the defaults' trailing leg is
    # strong enough to get as close in 6 samples as in 7)
    limits = tuple(MomentLimits(m, 3000.0) for m in (200.0, 120.0, 120.0, 120.0))

    def DSPController(model):  # noqa: N802 - the class, with this test's bounds
        return _DSPController(model, limits=limits)

    def alone(samples):
        ctrl = DSPController(model)
        return ctrl.solve(x, samples, reference, np.zeros(4), extra=p)

    misses = {n: abs(alone(n).predicted["com_velocity"] - reference) for n in candidates}
    assert misses[7] < misses[6] < misses[5]  # the premise: a longer phase gets closer

    ctrl = DSPController(model)
    kept, samples, ms = ctrl.solve_end_time(x, candidates, reference, np.zeros(4),
                                            "com_velocity", 1e-4, extra=p)
    assert samples == 7
    assert abs(kept.predicted["com_velocity"] - reference) == pytest.approx(misses[7])
    assert ms >= kept.solve_ms and ctrl.stats.solves == 3
    np.testing.assert_array_equal(ctrl._previous, kept.coefficients)  # the next warm start

    _, samples, _ = DSPController(model).solve_end_time(
        x, candidates, reference, np.zeros(4), "com_velocity", 1.0, extra=p)
    assert samples == 6  # nothing is better by 1 m/s: the current end stays

    # a reachable reference: the current end's plan meets it, so nothing else is solved
    ctrl = DSPController(model)
    kept, samples, _ = ctrl.solve_end_time(x, candidates, v0 + 0.05, np.zeros(4),
                                           "com_velocity", 1e-3, extra=p)
    assert kept.ok and abs(kept.predicted["com_velocity"] - v0 - 0.05) < 1e-3
    assert samples == 6 and ctrl.stats.solves == 1


def test_ssp_bounds_move_to_the_plants_ground(start_state):
    """With the plant's ground ``d`` above the model's (the stance foot sunk into the
    penalty ground), the heel touches down within ``[d, d + tolerance]`` and the mid-swing
    clearance is measured from ``d``; without it the bounds are the model's ground's."""
    human, plan, q, v = start_state
    model = SSPModel(human.subject, stance_side=plan.first_stance)
    ctrl = SSPController(model)
    x = plant_to_ssp(human, q, v, plan.first_stance).x
    flat, raised = ctrl.heights(x), ctrl.heights(x, 0.004)
    assert flat["ground"] == 0.0 and raised["ground"] == 0.004
    assert raised["heel_height"] == flat["heel_height"]
    n = 30
    assert ctrl._bounds("touchdown", 1, n, raised)[0] == pytest.approx(0.004)
    assert ctrl._bounds("touchdown_max", 1, n, raised)[0] == pytest.approx(
        -0.004 - ctrl.touchdown_tolerance)
    heel_flat, heel_raised = (ctrl._bounds("heel", n, n, c) for c in (flat, raised))
    mid = ctrl.relaxed_samples
    assert heel_raised[mid] == pytest.approx(0.004 + ctrl.clearance)
    assert heel_flat[mid] == pytest.approx(ctrl.clearance)
    np.testing.assert_allclose(heel_raised[n - ctrl.approach_samples:], 0.004)

    # closed on the model over a whole phase, the heel lands on the ground it was given
    step = model.predictor()
    n = int(round(plan.ssp_duration[0] / MPC_SAMPLE))

    def landing_height(ground):
        c, xk, u = SSPController(model), x.copy(), np.zeros(4)
        for k in range(n):
            u = c.solve(xk, n - k, 0.62, u, context=c.heights(xk, ground),
                        prior=plan.prior("ssp", k, n - k)).moments[0]
            xk = np.asarray(step(xk, u, MPC_SAMPLE)).ravel()
        return float(np.asarray(model.outputs(xk)[1]).ravel()[0])

    assert -1e-4 <= landing_height(0.0) <= ctrl.touchdown_tolerance + 1e-4
    assert 0.004 - 1e-4 <= landing_height(0.004) <= 0.004 + ctrl.touchdown_tolerance + 1e-4


def test_ssp_landing_on_the_ground_extrapolates_the_heel(start_state):
    """``landing="ground"``: the predicted step length is the heel's position at the plan's
    end moved on along its final velocity to the plant's ground, ``x + h v_x / sqrt(v_z^2 +
    0.1^2)``; ``landing="end"`` is the heel's position (Eq. 5.5's ``f_sl``). Checked on the
    same plan against the model rolled out by hand."""
    from pygait.control.ssp_mpc import LANDING_SPEED_FLOOR

    human, plan, q, v = start_state
    model = SSPModel(human.subject, stance_side=plan.first_stance, hip_reaction=1.0)
    at_end, on_ground = SSPController(model), SSPController(model, landing="ground")
    with pytest.raises(ValueError, match="landing"):
        SSPController(model, landing="toe")
    x0 = plant_to_ssp(human, q, v, plan.first_stance, model).x
    samples, ground = 20, 0.004
    entry = at_end._solver_for(samples)
    horizon = entry["horizon"]
    c = at_end.fit(plan.prior("ssp", 0, horizon))
    dts = np.where(np.arange(horizon) < samples, MPC_SAMPLE, 0.0)
    p = np.concatenate([x0, [ground], [0.6], dts])
    moments = (entry["B"] @ c).reshape(4, horizon).T
    step, x = model.predictor(), x0.copy()
    for k in range(samples):
        x = np.asarray(step(x, moments[k], MPC_SAMPLE)).ravel()
    sl, heel, *_ = (float(np.asarray(o).ravel()[0]) for o in model.outputs(x))
    vx, vz = np.asarray(at_end._heel_velocity(x)).ravel()[:2]
    predicted = {}
    for ctrl in (at_end, on_ground):
        e = ctrl._solver_for(samples)
        values = [float(np.asarray(o).ravel()[0]) for o in e["predicted"](c, p)]
        predicted[ctrl.landing] = dict(zip(e["names"], values, strict=True))
    assert predicted["end"]["step_length"] == pytest.approx(sl, abs=1e-9)
    extrapolated = sl + (heel - ground) * vx / np.hypot(vz, LANDING_SPEED_FLOOR)
    assert predicted["ground"]["step_length"] == pytest.approx(extrapolated, abs=1e-9)
    assert abs(predicted["ground"]["step_length"] - sl) > 1e-4  # the test can tell them apart


def test_walker_refuses_unknown_ssp_settings():
    from pygait.sim.walker import Walker, WalkSettings

    with pytest.raises(ValueError, match="ssp_end"):
        Walker(default_subject(), settings=WalkSettings(ssp_end="late"))
    with pytest.raises(ValueError, match="ssp_ground"):
        Walker(default_subject(), settings=WalkSettings(ssp_ground="floor"))
    for bad in (0.0, -10.0, float("nan")):
        with pytest.raises(ValueError, match="dsp_lead_knee_max_deg"):
            Walker(default_subject(), settings=WalkSettings(dsp_lead_knee_max_deg=bad))
    with pytest.raises(ValueError, match="ssp_landing"):
        Walker(default_subject(), settings=WalkSettings(ssp_landing="toe"))
    for bad in (0.0, float("nan")):
        with pytest.raises(ValueError, match="ssp_touchdown_tolerance"):
            Walker(default_subject(), settings=WalkSettings(ssp_touchdown_tolerance=bad))
    for bad in ((250.0, 200.0, 120.0), (250.0, 200.0, 120.0, float("inf")),
                (250.0, 0.0, 120.0, 120.0)):
        with pytest.raises(ValueError, match="dsp_max_moments"):
            Walker(default_subject(), settings=WalkSettings(dsp_max_moments=bad))
        with pytest.raises(ValueError, match="ssp_max_moments"):
            Walker(default_subject(), settings=WalkSettings(ssp_max_moments=bad))
    with pytest.raises(ValueError, match="dsp_predictor must be one of"):
        Walker(default_subject(), settings=WalkSettings(dsp_predictor="rk4"))
    with pytest.raises(ValueError, match="stance_knee must be one of"):
        Walker(default_subject(), settings=WalkSettings(stance_knee="straight"))
    with pytest.raises(ValueError, match="ssp_hat must be one of"):
        Walker(default_subject(), settings=WalkSettings(ssp_hat="rigid"))
    with pytest.raises(ValueError, match="dsp_end_trigger must be one of"):
        Walker(default_subject(), settings=WalkSettings(dsp_end_trigger="force"))
    with pytest.raises(ValueError, match="free leading foot"):
        Walker(default_subject(), settings=WalkSettings(dsp_predictor="euler",
                                                        dsp_leading_foot="heel"))


def test_end_limits_bound_the_last_moment_and_stay_reachable(start_state):
    """``end_limits`` bounds each joint's moment at the horizon's last sample (and no other),
    and never asks for more than the rate bound can undo from the previous moment."""
    human, plan, q, v = start_state
    model = SSPModel(human.subject, stance_side=plan.first_stance)
    ctrl = SSPController(model)
    x = plant_to_ssp(human, q, v, plan.first_stance).x
    free = ctrl.solve(x, 20, 0.62, np.zeros(4), context=ctrl.heights(x))
    last = np.abs(free.moments[-1])
    assert last.max() > 5.0  # the unbounded plan ends with a moment to cut
    bound = np.where(last > 5.0, 0.5 * last, np.inf)
    ctrl.reset()
    ctrl.end_limits = bound
    held = ctrl.solve(x, 20, 0.62, np.zeros(4), context=ctrl.heights(x))
    assert np.all(np.abs(held.moments[-1]) <= bound + 1e-6)
    assert np.all(np.abs(held.moments) <= [lim.max_moment + 1e-9 for lim in ctrl.limits])
    # from a previous moment the rate bound cannot bring to zero in 3 samples, the end
    # bound gives way to what is reachable
    ctrl.reset()
    ctrl.end_limits = np.zeros(4)
    rate = np.array([lim.max_rate * MPC_SAMPLE for lim in ctrl.limits])
    u_prev = np.array([150.0, 0.0, 0.0, 0.0])
    plan3 = ctrl.solve(x, 3, 0.62, u_prev, context=ctrl.heights(x))
    assert np.all(np.isfinite(plan3.moments))
    assert plan3.moments[-1, 0] == pytest.approx(150.0 - 3 * rate[0], abs=1e-3)


def test_walker_end_limits_are_the_next_phases_bounds():
    """A phase's last-sample bounds are the next phase's bounds of the same plant joint plus
    one sample of its rate bound; a joint the next phase's PD loop drives is unbounded; a
    prosthetic ankle is 0 in either role."""
    from pygait.control.dsp_mpc import DEFAULT_DSP_LIMITS
    from pygait.control.ssp_mpc import DEFAULT_SSP_LIMITS
    from pygait.sim.walker import Walker

    walker = Walker(default_subject())
    # the double support with the right leg leading ends in the right leg's single support
    dsp = walker.dsp_controller("right")
    assert dsp.model.plant_joints == ("ankle_angle_l", "knee_angle_l", "knee_angle_r",
                                      "ankle_angle_r")
    out = walker._end_limits(dsp, walker.ssp_controller("right"))
    swing_ankle, swing_knee, stance_ankle = (DEFAULT_SSP_LIMITS[3], DEFAULT_SSP_LIMITS[2],
                                             DEFAULT_SSP_LIMITS[0])
    assert out[0] == pytest.approx(swing_ankle.max_moment + swing_ankle.max_rate * MPC_SAMPLE)
    assert out[1] == pytest.approx(swing_knee.max_moment + swing_knee.max_rate * MPC_SAMPLE)
    assert np.isinf(out[2])  # the next stance knee is the PD loop's
    assert out[3] == pytest.approx(stance_ankle.max_moment +
                                   stance_ankle.max_rate * MPC_SAMPLE)
    # the left single support ends in the double support with the left leg trailing
    ssp = walker.ssp_controller("left")
    assert ssp.model.plant_joints == ("ankle_angle_l", "hip_flexion_r", "knee_angle_r",
                                      "ankle_angle_r")
    out = walker._end_limits(ssp, dsp)
    lead_knee = DEFAULT_DSP_LIMITS[2]
    assert out[0] == pytest.approx(DEFAULT_DSP_LIMITS[0].max_moment +
                                   DEFAULT_DSP_LIMITS[0].max_rate * MPC_SAMPLE)
    assert np.isinf(out[1])  # both hips hold the HAT in the double support
    assert out[2] == pytest.approx(lead_knee.max_moment + lead_knee.max_rate * MPC_SAMPLE)
    amputee = Walker(default_subject(), prosthesis_side="left")
    amputee_dsp = amputee.dsp_controller("right")
    assert amputee._end_limits(amputee_dsp, amputee.ssp_controller("right"))[0] == 0.0
    assert amputee._end_limits(amputee.ssp_controller("left"), amputee_dsp)[0] == 0.0


def test_stance_knee_pattern_stretches_over_the_planned_phase():
    """The habitual stance-knee reference: interpolated over the phase fraction, clamped
    outside it; the constant reference without a pattern or when not asked for."""
    import math

    from pygait.control.plan import GaitPlan
    from pygait.sim.plans import default_plan

    plan = GaitPlan(step_length=(0.6,), com_velocity=(1.2,), ssp_duration=(0.45,),
                    dsp_duration=(0.17,), knee_reference=0.1, knee_pattern=(0.3, 0.1, -0.05))
    assert plan.knee_target(0.0) == pytest.approx(0.3)
    assert plan.knee_target(0.25) == pytest.approx(0.2)
    assert plan.knee_target(0.75) == pytest.approx(0.025)
    assert plan.knee_target(1.4) == pytest.approx(-0.05)
    assert plan.knee_target(np.array([0.25, 0.75])) == pytest.approx([0.2, 0.025])
    from dataclasses import replace
    # without a pattern (the walker drops it for stance_knee="constant"): the constant
    assert replace(plan, knee_pattern=()).knee_target(0.25) == 0.1
    assert replace(plan, knee_pattern=()).knee_target(0.5) == 0.1
    # the embedded gait carries subject01's: from the bent knee of weight acceptance to
    # nearly straight at heel rise
    embedded, coordinates, _ = default_plan()
    pattern = np.degrees(embedded.knee_pattern)
    assert len(pattern) > 10
    assert pattern[0] == pytest.approx(math.degrees(coordinates[
        f"knee_angle_{embedded.first_stance[0]}"]), abs=0.5)
    assert pattern.max() > 10.0 and pattern[-1] < 2.0


def test_walker_moment_bounds_come_from_the_settings():
    """``ssp_max_moments`` and ``dsp_max_moments`` set the controllers' moment bounds (the
    rate bounds stay the defaults); a prosthetic ankle is still 0."""
    from pygait.control.dsp_mpc import DEFAULT_DSP_LIMITS
    from pygait.control.ssp_mpc import DEFAULT_SSP_LIMITS
    from pygait.sim.walker import Walker, WalkSettings

    settings = WalkSettings(ssp_max_moments=(210.0, 160.0, 190.0, 90.0),
                            dsp_max_moments=(240.0, 180.0, 130.0, 110.0))
    walker = Walker(default_subject(), settings=settings)
    ssp, dsp = walker.ssp_controller("left"), walker.dsp_controller("right")
    assert [lim.max_moment for lim in ssp.limits] == [210.0, 160.0, 190.0, 90.0]
    assert [lim.max_moment for lim in dsp.limits] == [240.0, 180.0, 130.0, 110.0]
    assert [lim.max_rate for lim in ssp.limits] == [lim.max_rate for lim in DEFAULT_SSP_LIMITS]
    assert [lim.max_rate for lim in dsp.limits] == [lim.max_rate for lim in DEFAULT_DSP_LIMITS]
    amputee = Walker(default_subject(), settings=settings, prosthesis_side="left")
    assert amputee.ssp_controller("left").limits[0].max_moment == 0.0
    assert WalkSettings().to_dict()["ssp_max_moments"] == [
        lim.max_moment for lim in DEFAULT_SSP_LIMITS]


def test_dsp_velocity_ceiling_holds_on_its_model():
    """``velocity_ceiling``: on its own model the DSP MPC reaches the same COM velocity
    without passing it on the way (one row per predicted sample), where without the
    bound the plan overshoots by ~1.5 % of the reference and brakes back."""
    model, x0, p, step, v0 = _pinned_dsp_start()
    reference = v0 + 0.1

    def walk(ceiling):
        ctrl = DSPController(model, velocity_ceiling=ceiling)
        x, u, speeds = x0.copy(), np.zeros(4), []
        for k in range(20):
            u = ctrl.solve(x, 20 - k, reference, u, extra=p).moments[0]
            x = np.asarray(step(x, u, MPC_SAMPLE, p)[0]).ravel()
            speeds.append(float(np.asarray(model.outputs(x, p)[1]).ravel()[0]))
        return np.array(speeds), ctrl

    free, free_ctrl = walk(None)
    held, held_ctrl = walk(0.002)
    assert free.max() > reference + 5e-4  # the premise: unbounded, the plan overshoots
    assert held.max() <= reference + 0.002 * abs(reference) + 1e-6
    assert abs(held[-1] - reference) < 1e-3 and abs(free[-1] - reference) < 1e-3
    rows = dict(held_ctrl._solver_for(20)["kinds"])
    assert rows["velocity_ceiling"] == rows["push"]
    assert "velocity_ceiling" not in dict(free_ctrl._solver_for(20)["kinds"])
    assert held_ctrl.graph_key() != free_ctrl.graph_key()
    with pytest.raises(ValueError, match="velocity_ceiling"):
        DSPController(model, velocity_ceiling=-0.1)
