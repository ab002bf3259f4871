"""Physics checks of the plant (issue 2): energy, standing equilibrium, step convergence,
contact events, against Pinocchio."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pygait.model import ACTUATED_JOINTS, HumanModel
from pygait.plant.contact import contact_forces, point_force
from pygait.plant.dynamics import Plant
from pygait.plant.feedback import JointPD
from pygait.plant.integrator import Simulator, Trajectory
from pygait.plant.parameters import PlantParameters, table_2_3
from pygait.plant.passive import passive_joint_torque


@pytest.fixture(scope="module")
def human():
    return HumanModel.from_subject()


def _bent_pose(human, height=1.5):
    q = human.standing_configuration(height)
    q[human.actuated] = [0.4, 0.6, 0.1, -0.3, 0.2, -0.1]
    q[human.index("pelvis_tilt")] = 0.1
    return q


def test_free_flight_energy_conserved(human):
    params = table_2_3().passive_off()
    sim = Simulator(Plant(human, params), tolerance=1e-8)
    q = _bent_pose(human, 3.0)
    v = np.array([0.5, 2.0, 1.0, -2.0, 3.0, 1.0, 2.0, -1.0, 0.5])
    state = sim.initial_state(q, human.from_coordinates(v))
    e0 = sim.plant.total_energy(state.q, state.v)
    state = sim.advance(state, 1.0, np.zeros(6))
    e1 = sim.plant.total_energy(state.q, state.v)
    assert abs(e1 - e0) / abs(e0) < 1e-6
    assert state.q[human.index("pelvis_ty")] < q[human.index("pelvis_ty")]  # it did fall


def test_dynamics_match_pinocchio_equations(human):
    """M a + h = tau + J^T F at a random contact state: our evaluation vs Pinocchio's RNEA."""
    plant = Plant(human, table_2_3())
    rng = np.random.default_rng(1)
    q = human.standing_configuration(-0.003)
    q[human.actuated] = rng.uniform(-0.1, 0.1, 6)
    v = rng.uniform(-0.2, 0.2, 9)
    tau = rng.uniform(-20, 20, 6)
    anchors = plant.initial_anchors(q) + 0.001
    ev = plant.evaluate(q, v, tau, anchors)
    gen = np.zeros(9)
    assert np.array_equal(ev.tau_active, plant.active_torque(tau, v))
    assert not np.allclose(ev.tau_active, tau)  # the joints move: the generators lose some
    gen[human.actuated] = ev.tau_active + ev.tau_passive
    data = human.model.createData()
    for i, frame in enumerate(human.contact_frames):
        J = pin.computeFrameJacobian(human.model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)
        gen += J[0] * ev.fx[i] + J[2] * ev.fz[i]
    residual = pin.rnea(human.model, data, q, v, ev.a) - gen
    assert np.max(np.abs(residual)) < 1e-8
    assert ev.fz.sum() > 0  # the state really is in contact


def test_passive_law_is_continuous_and_stiffens():
    lower, upper = np.array([-0.5]), np.array([0.5])
    args = (np.array([10.0]), np.array([1.0]), np.zeros(1), lower, upper, 2.0, 0.5,
            np.radians(5))
    inside = passive_joint_torque(np.array([0.5 - 1e-9]), np.zeros(1), *args)
    outside = passive_joint_torque(np.array([0.5 + 1e-9]), np.zeros(1), *args)
    assert abs(inside - outside) < 1e-6
    far = passive_joint_torque(np.array([0.5 + np.radians(20)]), np.zeros(1), *args)
    assert far < -5.0 - 2.0 * (np.exp(4) - 1) + 1e-9  # spring plus exponential limit term


def test_contact_law_no_adhesion_and_friction():
    kz = np.full(1, 1e5)
    bz = np.full(1, 1e3)
    kx = np.full(1, 1e5)
    bx = np.full(1, 10.0)
    mu = np.full(1, 0.5)
    # pulled out of the ground fast: no pulling force
    fx, fz = contact_forces(np.zeros(1), np.array([-0.001]), np.zeros(1), np.array([1.0]),
                            np.zeros(1), kz, bz, kx, bx, mu)
    assert fz[0] == 0.0 and fx[0] == 0.0
    # pushed 1 mm, dragged 1 cm from its anchor: friction-limited
    fx, fz = contact_forces(np.array([0.01]), np.array([-0.001]), np.zeros(1), np.zeros(1),
                            np.zeros(1), kz, bz, kx, bx, mu)
    assert fz[0] == pytest.approx(100.0) and fx[0] == pytest.approx(-50.0)
    # not anchored: no force at all
    fx, fz = contact_forces(np.zeros(1), np.array([-0.001]), np.zeros(1), np.zeros(1),
                            np.full(1, np.nan), kz, bz, kx, bx, mu)
    assert fz[0] == 0.0 and fx[0] == 0.0


def test_point_force_is_the_vectorised_law():
    """The plant's point-by-point hot path and the vectorised law agree everywhere: pushed or
    not, sticking or sliding either way."""
    rng = np.random.default_rng(3)
    n = 2000
    x, dx = rng.uniform(-0.02, 0.02, n), rng.uniform(-1.0, 1.0, n)
    z, dz = rng.uniform(-0.01, 0.002, n), rng.uniform(-0.5, 0.5, n)
    anchors = rng.uniform(-0.02, 0.02, n)
    kz, bz = rng.uniform(1e3, 2e5, n), rng.uniform(0.0, 2e4, n)
    kx, bx = rng.uniform(1e3, 2e5, n), rng.uniform(0.0, 2e4, n)
    mu = rng.uniform(0.1, 1.0, n)
    fx, fz = contact_forces(x, z, dx, dz, anchors, kz, bz, kx, bx, mu)
    scalar = np.array([point_force(*args) for args in
                       zip(x, z, dx, dz, anchors, kz, bz, kx, bx, mu, strict=True)])
    assert np.array_equal(scalar[:, 0], fx) and np.array_equal(scalar[:, 1], fz)
    assert (fz == 0).any() and (np.abs(fx) == mu * fz).any() and (np.abs(fx) < mu * fz).any()


def _contact_states(human, plant):
    """(q, v, tau, anchors) in contact: one point sticking, one sliding, one lifting."""
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = human.standing_configuration(-0.003)
        q[human.actuated] = rng.uniform(-0.1, 0.1, 6)
        v = rng.uniform(-0.2, 0.2, 9)
        anchors = plant.initial_anchors(q) + rng.uniform(-0.001, 0.001, 4)
        anchors[1] += 0.05  # dragged far from its anchor: slides
        yield q, v, rng.uniform(-20, 20, 6), anchors


def test_acceleration_is_evaluate(human):
    plant = Plant(human, table_2_3())
    for q, v, tau, anchors in _contact_states(human, plant):
        ev = plant.evaluate(q, v, tau, anchors)
        assert np.array_equal(plant.acceleration(q, v, tau, anchors), ev.a)


def test_stiff_damping_is_the_velocity_jacobian(human):
    """D is exactly -d(applied generalised force)/dv for the contact and joint dampers, the
    friction coupling of a sliding point included (K then differs from -d/dq only by the
    non-stiff geometric and convective terms)."""
    plant = Plant(human, table_2_3())

    def applied(q, v, tau, anchors):
        ev = plant.evaluate(q, v, tau, anchors)
        gen = np.zeros(9)
        gen[human.actuated] = tau + ev.tau_passive
        return gen + ev.Jxz.T @ np.stack([ev.fx, ev.fz], axis=1).ravel()

    slid = 0
    for q, v, tau, anchors in _contact_states(human, plant):
        ev = plant.evaluate(q, v, tau, anchors)
        pushed = ev.fz > 0
        slid += int(np.sum(pushed & (np.abs(ev.fx) >= 0.8 * ev.fz)))
        _, D = plant.stiff_terms(ev, q, v, anchors)
        fd = np.zeros((9, 9))
        for i in range(9):
            e = np.zeros(9)
            e[i] = 1e-7
            fd[:, i] = (applied(q, v + e, tau, anchors) - applied(q, v - e, tau, anchors)) / 2e-7
        assert np.max(np.abs(D + fd)) < 1e-5 * np.max(np.abs(D))
    assert slid > 0  # the coupling was exercised


def test_standing_settles_at_body_weight(human):
    plant = Plant(human, table_2_3())
    sim = Simulator(plant)
    pd = JointPD(human.actuated, kp=1500.0, kd=100.0)
    state = sim.initial_state(human.standing_configuration(0.0), np.zeros(9))
    record = Trajectory()
    state = sim.advance(state, 3.0, pd, record, record_every=0.01)
    grf = record.arrays()["grf"]
    weight = human.total_mass * 9.81
    assert abs(grf[-1][:, 1].sum() - weight) / weight < 0.005
    # feet at rest: contact points neither sliding nor sinking
    ev = plant.evaluate(state.q, state.v, pd(state.t, state.q, state.v), state.anchors)
    assert np.max(np.abs(ev.point_velocities)) < 1e-3
    assert np.all(~np.isnan(state.anchors))
    # the forces alone (no dynamics, not counted) are evaluate's
    count = plant.evaluations
    fx, fz = plant.contact_forces(state.q, state.v, state.anchors)
    assert np.array_equal(fx, ev.fx) and np.array_equal(fz, ev.fz)
    assert plant.evaluations == count


def _drop_and_tumble(human, tolerance):
    """0.5 s of contact-rich motion: the walker, joints bent and held by a PD, drops 2 cm
    while moving forward at 0.5 m/s, so heels and toes touch down, slide, stick and rock."""
    params = table_2_3()
    sim = Simulator(Plant(human, params), tolerance=tolerance)
    q = human.standing_configuration(0.02)
    q[human.actuated] = [0.3, 0.2, 0.05, -0.2, 0.1, -0.05]
    v = np.zeros(9)
    v[human.index("pelvis_tx")] = 0.5
    pd = JointPD(human.actuated, kp=1500.0, kd=100.0)
    state = sim.initial_state(q, v)
    state = sim.advance(state, 0.5, pd)
    return state, sim


def test_tightening_tolerance_converges(human):
    coarse, sim_coarse = _drop_and_tumble(human, 1e-6)  # the default tolerance
    fine, _ = _drop_and_tumble(human, 1e-7)
    assert sim_coarse.events >= 1  # the motion really has touch-downs
    assert np.any(~np.isnan(coarse.anchors))
    assert np.max(np.abs(coarse.q - fine.q)) < 1e-4


def _first_anchors(human, tolerance):
    sim = Simulator(Plant(human, table_2_3()), tolerance=tolerance)
    q = human.standing_configuration(0.01)
    q[human.index("pelvis_tilt")] = -0.05  # toes first
    v = np.zeros(9)
    v[human.index("pelvis_tx")] = 0.7  # moving forward while falling
    state = sim.initial_state(q, v)
    while np.all(np.isnan(state.anchors)):
        state = sim.advance(state, 1e-3, np.zeros(6))
    return state.anchors


def test_touchdown_anchor_is_exact(human):
    """The anchor is the touch-down position: the same to 2e-6 m at a 100x finer tolerance,
    though the point moves 0.7 mm per millisecond horizontally
    (a fixed-step scheme without event location would be off by up to h * 0.7 m/s)."""
    coarse = _first_anchors(human, 1e-6)
    fine = _first_anchors(human, 1e-8)
    hit = ~np.isnan(coarse)
    assert hit.any() and np.array_equal(hit, ~np.isnan(fine))
    assert np.max(np.abs(coarse[hit] - fine[hit])) < 2e-6


def test_landing_anchor_converges_with_identified_contact(shared_data):
    """subject01's right toe lands at 4 m/s under the contact identified with fixed joints
    (Bx/Kx = 1.6 s, ``subject01_fixed_params.json``), so it lands sliding and stops within a
    millisecond; its anchor is where it stopped. The anchor
    must converge with the tolerance (moved only at the end of the first step after the
    touch-down, it was 17 mm apart between these two tolerances)."""
    from pygait.data import Trial
    from pygait.plant.feedback import RecordedMoments
    from pygait.subject.from_trial import subject_from_trial

    trial = Trial.load(shared_data / "gait10dof18musc-subject01")
    human = HumanModel(subject_from_trial(trial))
    ssp, _ = trial.first_ssp_dsp()
    q, v = (human.from_coordinates(x) for x in trial.state_at(ssp.start))
    q[human.index("pelvis_ty")] -= human.contact_positions(q)[:, 2].min()
    params = PlantParameters.load(Path(__file__).resolve().parents[1] / "pygait" / "resources" /
                                  "subject01_fixed_params.json")
    torque = RecordedMoments(trial.time, trial.moments[:, 3:])
    ends = []
    for tolerance in (1e-6, 1e-8):
        sim = Simulator(Plant(human, params), tolerance=tolerance)
        ends.append(sim.advance(sim.initial_state(q, v, ssp.start), 0.1, torque))
        assert sim.events >= 2  # the right toe has landed
    coarse, fine = ends
    assert np.array_equal(np.isnan(coarse.anchors), np.isnan(fine.anchors))
    assert np.nanmax(np.abs(coarse.anchors - fine.anchors)) < 1e-4
    assert np.max(np.abs(coarse.q - fine.q)) < 1e-5


def test_parameters_round_trip(tmp_path):
    params = table_2_3().with_joint("ankle", "l", stiffness=300.0)
    path = tmp_path / "p.json"
    params.save(path)
    assert PlantParameters.load(path) == params
    assert params.joint("ankle", "l").stiffness == 300.0
    assert params.joint("ankle", "r").stiffness != 300.0


def test_load_dependent_impedance_blends_by_foot_load(human):
    """Unloaded values with the feet in the air, loaded ones at full load, linear between;
    a set whose unloaded values equal the loaded ones is the load-independent plant."""
    from pygait.plant.parameters import table_2_3_load_dependent

    params = table_2_3_load_dependent()
    plant = Plant(human, params)
    loaded = params.with_loads(("right", "left"))
    free = params.with_loads(())
    K_loaded, B_loaded, _ = loaded.joint_arrays(ACTUATED_JOINTS)
    K_free, B_free, _ = free.joint_arrays(ACTUATED_JOINTS)
    assert not np.allclose(K_loaded, K_free)
    K, B = plant.joint_impedance(None)
    assert np.allclose(K, K_free) and np.allclose(B, B_free)
    full = params.full_load * human.total_mass * 9.81
    # right foot carries full load on its heel, the left half of it on its toe
    K, B = plant.joint_impedance([full, 0.0, 0.0, 0.5 * full])
    right = np.array([name.endswith("_r") for name in ACTUATED_JOINTS])
    assert np.allclose(K[right], K_loaded[right]) and np.allclose(B[right], B_loaded[right])
    assert np.allclose(K[~right], 0.5 * (K_free + K_loaded)[~right])
    K, _ = plant.joint_impedance([3.0 * full, 0.0, 0.0, 0.0])  # capped at full load
    assert np.allclose(K[right], K_loaded[right])

    same = PlantParameters(joints=params.joints, heel=params.heel, toe=params.toe,
                           unloaded=dict(params.joints))
    reference = Plant(human, loaded)
    blended = Plant(human, same)
    for q, v, tau, anchors in _contact_states(human, reference):
        assert np.allclose(blended.acceleration(q, v, tau, anchors),
                           reference.acceleration(q, v, tau, anchors), rtol=1e-12, atol=1e-9)
        ev = blended.evaluate(q, v, tau, anchors)
        assert np.array_equal(blended.acceleration(q, v, tau, anchors), ev.a)


def test_load_dependent_parameters_round_trip_and_validate(tmp_path):
    from pygait.core.errors import ParameterError
    from pygait.plant.parameters import table_2_3_load_dependent

    params = table_2_3_load_dependent().with_joint("ankle", "l", stiffness=300.0)
    path = tmp_path / "p.json"
    params.save(path)
    back = PlantParameters.load(path)
    assert back == params and back.load_dependent
    # a prosthesis (side override) is a device: the same at any load
    assert params.unloaded_joint("ankle", "l").stiffness == 300.0
    assert params.unloaded_joint("ankle", "r") == params.unloaded["ankle"]
    swing_right = params.with_loads(("left",))
    assert not swing_right.load_dependent
    assert swing_right.joint("knee", "r") == params.unloaded["knee"]
    assert swing_right.joint("knee", "l") == params.joints["knee"]
    with pytest.raises(ParameterError, match="hip, knee and ankle"):
        PlantParameters(joints=params.joints, heel=params.heel, toe=params.toe,
                        unloaded={"knee": params.joints["knee"]})
    with pytest.raises(ParameterError, match="full load"):
        PlantParameters(joints=params.joints, heel=params.heel, toe=params.toe,
                        unloaded=params.unloaded, full_load=0.0)


def test_ankle11_set_changes_only_the_ankle_damping():
    """``--params table2.3-ankle11``: Table 2.3's SSP column with the closed-loop scan's
    ankle damping (11 N m s/rad), everything else equal."""
    from pygait.plant.parameters import load_parameter_sets, table_2_3

    light, source = load_parameter_sets("table2.3-ankle11")
    base = table_2_3()
    assert "closed-loop" in source
    assert light.joints["ankle"].damping == 11.0
    assert light.joints["ankle"].stiffness == base.joints["ankle"].stiffness
    for joint in ("hip", "knee"):
        assert light.joints[joint] == base.joints[joint]
    assert light.heel == base.heel and light.toe == base.toe
