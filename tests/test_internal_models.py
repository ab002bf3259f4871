"""Internal MPC models: the symbolic trees equal Pinocchio's, the single-support model
equals the plant it stands for, energy is conserved without damping, the state maps are
exact and invertible, and the double-support model predicts the plant's sample."""

from __future__ import annotations

import dataclasses

import casadi as cs
import numpy as np
import pinocchio as pin
import pytest

from pygait.core.coordinates import COORDINATES
from pygait.internal import (
    DSP_JOINTS,
    SSP_JOINTS,
    AdamBackend,
    DSPContactModel,
    SSPModel,
    SymbolicBackend,
    contact_parameters,
    dsp_to_plant,
    dsp_urdf,
    plant_to_dsp,
    plant_to_ssp,
    ssp_to_plant,
)
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.dsp_contact import G
from pygait.model import ACTUATED_JOINTS, CONTACT_POINTS, HumanModel, default_subject
from pygait.plant.parameters import table_2_3

N_STATES = 100


@pytest.fixture(scope="module")
def subject():
    return default_subject()


@pytest.fixture(scope="module")
def human(subject):
    return HumanModel.from_subject(subject)


@pytest.fixture(scope="module")
def ssp(subject):
    return SSPModel(subject, stance_side="left")


@pytest.fixture(scope="module")
def dsp(subject):
    return DSPContactModel(subject, leading_side="right")


def _rk4(f, x, u, h):
    """One classical Runge-Kutta step of ``dx/dt = f(x, u)`` (the reference solutions)."""
    k1 = f(x, u)
    k2 = f(x + 0.5 * h * k1, u)
    k3 = f(x + 0.5 * h * k2, u)
    k4 = f(x + h * k3, u)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def _mirror(human, vec):
    """A plant vector with the legs swapped."""
    return human.from_coordinates(human.to_coordinates(vec)[[0, 1, 2, 6, 7, 8, 3, 4, 5]])


# ---------------------------------------------------------------- the trees
@pytest.mark.parametrize("which", ["ssp", "dsp"])
def test_symbolic_equals_pinocchio(which, subject, ssp, dsp):
    """M, h, frame positions/velocities/Jacobians and COM equal Pinocchio's to 1e-9."""
    if which == "ssp":
        model, joints = ssp, SSP_JOINTS
        frames = ["hip_point", "stance_heel", "swing_heel", "swing_toe", "swing_foot"]
    else:
        model, joints = dsp, DSP_JOINTS
        frames = ["hip_point", "trail_ankle_point", "trail_heel", "lead_ankle", "lead_heel",
                  "lead_toe"]
    backend = model.backend
    assert isinstance(backend, SymbolicBackend)
    pm = pin.buildModelFromXML(model.urdf)
    # the symbolic q is in `joints` order; the comparison goes through names
    assert [pm.names[i] for i in range(1, pm.njoints)] == list(joints)
    pd = pm.createData()
    rng = np.random.default_rng(4)
    n = len(joints)
    Q = rng.uniform(-np.pi, np.pi, (N_STATES, n))
    V = rng.uniform(-5, 5, (N_STATES, n))
    M_all = np.array(backend.mass_matrix().map(N_STATES)(Q.T)).reshape(n, N_STATES, n)
    h_all = np.array(backend.bias().map(N_STATES)(Q.T, V.T))
    com_all = np.array(backend.com_position().map(N_STATES)(Q.T))
    frame_vals = {f: (np.array(backend.frame_position(f).map(N_STATES)(Q.T)),
                      np.array(backend.frame_velocity(f).map(N_STATES)(Q.T, V.T)),
                      np.array(backend.frame_jacobian(f).map(N_STATES)(Q.T))
                      .reshape(6, N_STATES, n))
                  for f in frames}
    assert abs(backend.total_mass - sum(i.mass for i in pm.inertias)) < 1e-12
    worst = 0.0
    for k in range(N_STATES):
        q, v = Q[k], V[k]
        M = pin.crba(pm, pd, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.rnea(pm, pd, q, v, np.zeros(n))
        worst = max(worst, np.abs(M - M_all[:, k, :]).max(), np.abs(h - h_all[:, k]).max())
        pin.forwardKinematics(pm, pd, q, v)
        pin.updateFramePlacements(pm, pd)
        pin.computeJointJacobians(pm, pd, q)
        for f in frames:
            fid = pm.getFrameId(f)
            p_s, v_s, J_s = frame_vals[f]
            worst = max(
                worst,
                np.abs(pd.oMf[fid].translation - p_s[:, k]).max(),
                np.abs(pin.getFrameVelocity(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED).linear
                       - v_s[:, k]).max(),
                np.abs(pin.getFrameJacobian(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED)
                       - J_s[:, k, :]).max(),
            )
        worst = max(worst, np.abs(pin.centerOfMass(pm, pd, q) - com_all[:, k]).max())
    assert worst < 1e-9, worst


def test_trees_carry_the_whole_body(subject, ssp, dsp):
    """Both trees carry every segment; the SSP's HAT point is at the hip of the straight
    stance leg, over the stance ankle when the foot is flat."""
    s = subject
    assert ssp.backend.total_mass == pytest.approx(s.mass, rel=1e-12)
    assert dsp.backend.total_mass == pytest.approx(s.mass, rel=1e-12)
    hip = np.array(ssp.point("hip_point")(np.zeros(10))).ravel()
    leg = -(s.knee_offset + s.ankle_offset) - s.toe  # the hip seen from the stance toe
    assert hip == pytest.approx(leg[[0, 2]], abs=1e-12)


def test_backend_protocol_is_small(subject):
    """AdamBackend satisfies the Protocol a pinocchio.casadi backend would implement."""
    backend = AdamBackend(dsp_urdf(subject), DSP_JOINTS)
    assert isinstance(backend, SymbolicBackend)
    assert backend.nq == 6 and backend.joint_names == DSP_JOINTS


# ---------------------------------------------------------------- single support
def _plant_on_its_toe(human, x, u, stance="left"):
    """The plant's accelerations with its stance toe pinned, its stance knee locked and its
    HAT held upright by the stance hip (the knee's and the hip's moments are unknowns of one
    linear system with the accelerations and the toe's reaction), at the SSP state ``x``
    and with the moments ``u`` at the four modelled joints and no passive moments;
    returned as the SSP coordinates' accelerations."""
    st, sw = ("l", "r") if stance == "left" else ("r", "l")
    heel, a, hip, knee, ankle = x[:5]
    dheel, da, dhip, dknee, dankle = x[5:]
    zero = dict.fromkeys(COORDINATES, 0.0)
    q = human.from_coordinates({**zero, "pelvis_ty": 0.9, f"ankle_angle_{st}": a,
                                f"hip_flexion_{st}": -heel - a, f"hip_flexion_{sw}": hip,
                                f"knee_angle_{sw}": knee, f"ankle_angle_{sw}": ankle})
    v = human.from_coordinates({**zero, f"ankle_angle_{st}": da,
                                f"hip_flexion_{st}": -dheel - da, f"hip_flexion_{sw}": dhip,
                                f"knee_angle_{sw}": dknee, f"ankle_angle_{sw}": dankle})
    model, data = human.model, human.model.createData()
    toe = model.getFrameId(f"toe_{st}")
    frame = pin.LOCAL_WORLD_ALIGNED
    pin.computeJointJacobians(model, data, q)
    J = pin.getFrameJacobian(model, data, toe, frame)[[0, 2]]
    i_x, i_z = human.index("pelvis_tx"), human.index("pelvis_ty")
    v[[i_x, i_z]] -= J @ v  # the HAT does not turn: the base carries the toe to rest
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    drift = pin.getFrameClassicalAcceleration(model, data, toe, frame).linear[[0, 2]]
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pin.rnea(model, data, q, v, np.zeros(model.nv))
    tau = dict.fromkeys(ACTUATED_JOINTS, 0.0)
    tau.update({f"ankle_angle_{st}": u[0], f"hip_flexion_{sw}": u[1],
                f"knee_angle_{sw}": u[2], f"ankle_angle_{sw}": u[3]})
    gen = np.zeros(model.nv)
    gen[human.actuated] = [tau[j] for j in ACTUATED_JOINTS]
    n = model.nv
    held = [human.index(f"hip_flexion_{st}"), human.index(f"knee_angle_{st}")]
    A = np.zeros((n + 4, n + 4))
    A[:n, :n] = M
    A[:n, n:n + 2] = -np.eye(n)[:, held]
    A[:n, n + 2:] = -J.T
    A[n:n + 2, :n] = J
    A[n + 2, human.index("pelvis_tilt")] = 1.0
    A[n + 3, held[1]] = 1.0
    acc = np.linalg.solve(A, np.r_[gen - h, -drift, 0.0, 0.0])[:n]
    ankle_acc = acc[human.index(f"ankle_angle_{st}")]
    return np.array([-acc[held[0]] - ankle_acc, ankle_acc,
                     acc[human.index(f"hip_flexion_{sw}")],
                     acc[human.index(f"knee_angle_{sw}")],
                     acc[human.index(f"ankle_angle_{sw}")]])


def _without_passive(model: SSPModel) -> SSPModel:
    """``model`` with no passive moments and ideal moment generators (a fresh instance, its
    functions not built yet)."""
    law = model.passive
    zero = np.zeros_like(law.stiffness)
    ideal = dataclasses.replace(table_2_3("ssp"), torque_velocity=False)
    return SSPModel(model.subject, params=ideal, stance_side=model.stance_side,
                    passive=dataclasses.replace(law, stiffness=zero, damping=zero,
                                                limits=False))


@pytest.mark.parametrize("stance", ["left", "right"])
def test_ssp_equals_the_plant_with_its_hat_com_at_the_hip(subject, stance):
    """The SSP model is the plant whose HAT the stance hip holds upright, with its stance
    knee locked and its stance toe pinned, when the HAT's COM is at the hip (the model's
    point mass; the HAT does not turn, so its inertia does not enter): the five
    accelerations agree to 1e-9. The swing-hip moment's reaction on the stance leg is part
    of it: without it they miss by 2.6 rad/s^2. With the HAT's COM where the walker has it
    (4 cm behind, 32 cm above the hip) the point mass misses by 0.59 rad/s^2."""
    hip = subject.hip_offset
    hat = dataclasses.replace(subject.hat, com=np.array([hip[0], 0.0, hip[2]]))
    at_hip = dataclasses.replace(subject, hat=hat)
    # the heel 0.15 rad up: its contact is off
    x = np.array([0.15, 0.1, 0.35, 0.6, -0.1, 0.4, 1.1, 2.0, -3.0, 1.5])
    u = np.array([-40.0, 30.0, -20.0, 5.0])

    def acc(model):
        return np.array(model.dynamics(x, u)).ravel()[5:]

    plant = _plant_on_its_toe(HumanModel(at_hip), x, u, stance)
    model = _without_passive(SSPModel(at_hip, stance_side=stance))
    assert model.B[:2, 1] == pytest.approx([1.0, 1.0])
    assert acc(model) == pytest.approx(plant, abs=1e-9)
    no_reaction = _without_passive(model)
    no_reaction.B = model.B.copy()
    no_reaction.B[:2, 1] = 0.0
    assert np.abs(acc(no_reaction) - plant).max() > 1.0
    point_mass = _without_passive(SSPModel(subject, stance_side=stance))
    miss = acc(point_mass) - _plant_on_its_toe(HumanModel(subject), x, u, stance)
    assert np.abs(miss).max() > 0.3


def test_ssp_passive_moments_are_the_plants(human, subject):
    """The model's passive moments at its four joints equal the plant's, a load-dependent
    set with the stance leg loaded and the swing leg unloaded."""
    from pygait.plant.dynamics import Plant
    from pygait.plant.parameters import table_2_3_load_dependent

    params = table_2_3_load_dependent()
    model = SSPModel(subject, params, stance_side="left")
    plant = Plant(human, params)
    rng = np.random.default_rng(8)
    fz = [0.0, 0.0, 2000.0, 0.0]  # the left (stance) heel carries the body
    idx = [ACTUATED_JOINTS.index(j) for j in model.plant_joints]
    for _ in range(10):
        q = human.from_coordinates(np.r_[0.0, 0.9, rng.uniform(-1.5, 1.5, 7)])
        v = human.from_coordinates(rng.normal(0, 2, 9))
        angles = np.array([q[human.index(j)] for j in model.plant_joints])
        rates = np.array([v[human.index(j)] for j in model.plant_joints])
        ours = np.array(model.passive.torque(angles, rates)).ravel()
        assert ours == pytest.approx(plant.passive_torque(q, v, fz)[idx], rel=1e-10,
                                     abs=1e-9)


def test_ssp_energy_conserved_without_damping(subject, ssp):
    """Springs on, dampers, limits and the heel contact off, u = 0: |dE|/E < 1e-6 over
    0.3 s (RK4 of the model's equations of motion, 0.5 ms)."""
    no_ground = dataclasses.replace(table_2_3("ssp"), contact=False)
    model = SSPModel(subject, no_ground, stance_side="left",
                     passive=ssp.passive.without_damping())

    def f(x, u):
        return np.array(model.dynamics(x, u)).ravel()

    def energy(x):
        return sum(float(e) for e in model.energy(x))

    x = np.array([0.1, 0.05, 0.3, 0.4, 0.0, 0.5, -1.0, 1.5, 2.0, 0.5])
    E0 = energy(x)
    worst = 0.0
    for _ in range(600):
        x = _rk4(f, x, np.zeros(4), 5e-4)
        worst = max(worst, abs(energy(x) - E0) / abs(E0))
    assert abs(x[0]) > 1.0  # the chain swings far (the foot through the absent ground)
    assert worst < 1e-6, worst  # measured: 9.7e-8


def test_ssp_outputs(ssp, subject):
    """Standing pose: step length 0 (heels level), heel and toe on the ground; the stance
    ankle's rate moves the COM forward."""
    step, heel, toe, com, vcom = ssp.outputs(np.zeros(10))
    assert float(step) == pytest.approx(0.0, abs=1e-12)
    assert float(heel) == pytest.approx(subject.heel[2] - subject.toe[2], abs=1e-12)
    assert float(toe) == pytest.approx(0.0, abs=1e-12)
    assert np.array(vcom).ravel() == pytest.approx([0.0, 0.0])
    x = np.zeros(10)
    x[6] = 1.0
    assert float(ssp.outputs(x)[4][0]) > 0.5


@pytest.mark.parametrize("generators, refined", [(False, 0.01), (True, 0.015)])
def test_ssp_pivot_loaded_heel_one_sample(generators, refined):
    """A heel pressed into the ground (4.7 mm into the plant's heel pad) is taken
    implicitly: one 1/120 s sample of the COM velocity agrees with a fine RK4 reference to
    3 cm/s (0.36 measured; 5.6 with the pad explicit), in a state a walk visits (sample 9
    of subject01's first single support). Refined, the predictor converges at first order
    to the model's equations of motion (40 steps: 0.0065 with ideal moment generators,
    0.0100 with the torque-velocity factor, whose loss the step takes at v+ too)."""
    params = dataclasses.replace(table_2_3("ssp"), torque_velocity=generators)
    model = SSPModel(default_subject(), params, stance_side="left")
    x0 = np.array([-0.017, -0.078, 0.091, 1.004, -0.058, -0.053, 1.234, 2.963, 2.567, 1.013])
    u = np.array([22.2, -8.5, 64.0, 80.0])

    def f(x, u_):
        return np.array(model.dynamics(x, u_)).ravel()

    fine = x0.copy()
    for _ in range(200):
        fine = _rk4(f, fine, u, MPC_SAMPLE / 200)
    step = model.predictor()
    coarse = np.array(step(x0, u, MPC_SAMPLE)).ravel()
    v_coarse = np.array(model.outputs(coarse)[4]).ravel()
    v_fine = np.array(model.outputs(fine)[4]).ravel()
    assert v_coarse == pytest.approx(v_fine, abs=0.03)
    errors = []
    for n in (20, 40):
        x = x0.copy()
        for _ in range(n):
            x = np.array(step(x, u, MPC_SAMPLE / n)).ravel()
        errors.append(np.abs(x - fine).max())
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.1)  # measured: 1.98
    assert errors[1] < refined
    # substeps in one function are the same steps
    four = np.array(model.predictor(substeps=4)(x0, u, MPC_SAMPLE)).ravel()
    x = x0.copy()
    for _ in range(4):
        x = np.array(step(x, u, MPC_SAMPLE / 4)).ravel()
    assert four == pytest.approx(x, abs=1e-12)


@pytest.mark.parametrize("stance", ["left", "right"])
def test_ssp_state_map_round_trip(human, subject, stance):
    """SSP -> plant -> SSP is the identity, and the anchor is the stance toe."""
    model = SSPModel(subject, stance_side=stance)
    rng = np.random.default_rng(2)
    for _ in range(10):
        x = np.r_[rng.uniform(0, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.7),
                  rng.uniform(0, 1), rng.uniform(-0.3, 0.3), rng.normal(0, 1, 5)]
        anchor = rng.normal(0, 1, 3)
        q, v = ssp_to_plant(human, x, stance, anchor)
        toe = human.frame_position(q, f"toe_{stance[0]}")
        assert toe[[0, 2]] == pytest.approx(anchor[[0, 2]], abs=1e-12)
        back = plant_to_ssp(human, q, v, stance, model)
        assert back.x == pytest.approx(x, abs=1e-12)
        assert back.anchor[[0, 2]] == pytest.approx(anchor[[0, 2]], abs=1e-12)


@pytest.mark.parametrize("stance", ["left", "right"])
def test_ssp_state_map_is_exact(human, subject, stance):
    """Plant -> SSP of a pose with the HAT upright and the stance knee straight: origin at
    the stance toe; the model's swing heel and toe and its stance heel are where the plant
    has them."""
    model = SSPModel(subject, stance_side=stance)
    q = human.from_coordinates([0.5, 0.92, 0.0, -0.3, 0.0, 0.05, 0.2, 0.0, 0.15])
    v = human.from_coordinates([1.1, 0.0, 0.0, 0.6, 0.0, -0.2, -0.8, 0.0, 0.5])
    if stance == "right":
        q, v = _mirror(human, q), _mirror(human, v)
    st = plant_to_ssp(human, q, v, stance, model)
    sw, s_ = ("r", "l") if stance == "left" else ("l", "r")
    assert st.anchor == pytest.approx(human.frame_position(q, f"toe_{s_}"))
    for frame, point in (("swing_heel", f"heel_{sw}"), ("swing_toe", f"toe_{sw}"),
                         ("stance_heel", f"heel_{s_}")):
        p_model = np.array(model.point(frame)(st.x)).ravel()
        p_plant = (human.frame_position(q, point) - st.anchor)[[0, 2]]
        assert p_model == pytest.approx(p_plant, abs=1e-12), frame


def test_ssp_state_map_with_a_bent_knee(human, subject):
    """With a bent stance knee and a pitching HAT: the heel rise and the swing leg are the
    plant's angles and rates, the straight model leg lies along the plant's ankle-hip line,
    and the stance-ankle rate gives the model the plant's horizontal COM velocity."""
    model = SSPModel(subject, stance_side="left")
    q = human.from_coordinates([0.5, 0.9, 0.1, -0.2, 0.25, 0.05, 0.3, 0.4, -0.1])
    v = human.from_coordinates([1.1, -0.1, 0.4, 0.6, -1.5, -0.2, -0.8, 2.0, 0.5])
    st = plant_to_ssp(human, q, v, "left", model)
    c, r = human.named(q), human.named(v)

    def foot_pitch(a):
        return -(a["pelvis_tilt"] + a["hip_flexion_l"] - a["knee_angle_l"]) - a["ankle_angle_l"]

    def swing(a):
        return [a["pelvis_tilt"] + a["hip_flexion_r"], a["knee_angle_r"], a["ankle_angle_r"]]

    assert st.x[[0, 2, 3, 4]] == pytest.approx([foot_pitch(c), *swing(c)], abs=1e-15)
    assert st.x[[5, 7, 8, 9]] == pytest.approx([foot_pitch(r), *swing(r)], abs=1e-15)
    leg = np.array(model.point("hip_point")(st.x) - model.point("stance_leg")(st.x)).ravel()
    line = (human.frame_position(q, "thigh_l") - human.frame_position(q, "foot_l"))[[0, 2]]
    assert leg / np.linalg.norm(leg) == pytest.approx(line / np.linalg.norm(line), abs=1e-12)
    assert np.linalg.norm(line) < np.linalg.norm(leg) - 0.005  # the knee is bent
    vx = float(np.array(model.outputs(st.x)[4])[0, 0])
    assert vx == pytest.approx(human.com(q, v)[1][0], abs=1e-9)


# ---------------------------------------------------------------- double support
def test_dsp_energy_conserved_without_damping(subject, dsp):
    """The leading foot in the air, springs on, dampers and limits off, u = 0: the
    predictor's energy error over 0.3 s is its integration error, second order in the
    step (5.7e-5 at 1 ms, 1.4e-5 at 0.5 ms)."""
    model = DSPContactModel(subject, leading_side="right",
                            passive=dsp.passive.without_damping())
    com = model.backend.com_position()
    step = model.predictor()
    airborne = np.array([-0.5, 0.0, 0.0, 0.0, 0.0])  # the ground half a metre down

    def energy(x):
        q, v = x[:6], x[6:]
        angle = np.array(model.joint_angles(q, v)[0]).ravel()
        return (0.5 * v @ np.array(model.mass_matrix(q)) @ v
                + model.total_mass * G * float(np.array(com(q)).ravel()[2])
                + float(model.passive.energy(angle)))

    drift = []
    for h, n in ((1e-3, 300), (5e-4, 600)):
        x = np.r_[0.2, 0.1, 0.2, 0.5, 0.2, 0.0, 0.5, -1.0, 1.0, 2.0, 0.5, 0.3]
        E0 = energy(x)
        worst = 0.0
        for _ in range(n):
            x, force = (np.array(v).ravel() for v in step(x, np.zeros(4), h, airborne))
            worst = max(worst, abs(energy(x) - E0) / abs(E0))
        assert force == pytest.approx([0.0, 0.0], abs=1e-12)
        drift.append(worst)
    assert drift[0] < 1e-4, drift
    assert drift[0] / drift[1] == pytest.approx(4.0, rel=0.15)


@pytest.mark.parametrize("leading", ["right", "left"])
def test_dsp_state_map_round_trip(human, subject, leading):
    """DSP -> plant -> DSP is the identity, and the anchor is the trailing toe."""
    model = DSPContactModel(subject, leading_side=leading)
    trailing = "left" if leading == "right" else "right"
    rng = np.random.default_rng(6)
    for _ in range(10):
        x = np.r_[rng.uniform(0, 0.4), rng.uniform(-0.3, 0.3), rng.uniform(0, 0.6),
                  rng.uniform(0.2, 0.8), rng.uniform(0, 0.6), rng.uniform(-0.3, 0.3),
                  rng.normal(0, 1, 6)]
        anchor = rng.normal(0, 1, 3)
        q, v = dsp_to_plant(human, x, leading, anchor)
        toe = human.frame_position(q, f"toe_{trailing[0]}")
        assert toe[[0, 2]] == pytest.approx(anchor[[0, 2]], abs=1e-12)
        back = plant_to_dsp(human, q, v, leading, model)
        assert back.x == pytest.approx(x, abs=1e-12)
        assert back.anchor[[0, 2]] == pytest.approx(anchor[[0, 2]], abs=1e-12)


def test_predictors_map_and_jacobian(ssp, dsp):
    """The predictors are SX functions that map over a horizon and differentiate."""
    F = ssp.predictor()
    assert isinstance(F, cs.Function) and F.is_a("SXFunction")
    N = 5
    X = np.tile(np.array([0.05, 0.05, 0.3, 0.4, 0.0, 0.0, -1.0, 1.5, 2.0, 0.5])[:, None],
                (1, N))
    out = np.array(F.map(N)(X, np.zeros((4, N)), MPC_SAMPLE))
    assert out.shape == (10, N) and np.all(np.isfinite(out))
    G_ = dsp.predictor()
    assert G_.is_a("SXFunction")
    nx = 2 * dsp.nq
    x, u, dt, p = (cs.SX.sym(n, k) for n, k in (("x", nx), ("u", 4), ("dt", 1), ("p", 5)))
    dx = cs.jacobian(G_(x, u, dt, p)[0], cs.vertcat(x, u))
    jac = cs.Function("step_jacobian", [x, u, dt, p], [dx])
    q0 = np.array([0.1, 0.2, 0.1, 0.5, 0.2, 0.0])
    J = np.array(jac(np.r_[q0, np.zeros(6)], np.zeros(4), MPC_SAMPLE,
                     [0.0, 0.4, 1.0, 0.6, 0.0]))
    assert J.shape == (nx, nx + 4) and np.all(np.isfinite(J))
    assert np.abs(J).max() > 0


@pytest.mark.parametrize("leading", ["right", "left"])
def test_dsp_state_map_and_parameters(human, subject, leading):
    """Plant -> DSP: the model's origin is the plant's trailing toe, its trailing ankle and
    leading heel and toe are where the plant has them, their heights above the plant's
    ground; the four joint angles are the plant's, the anchors are the plant's, and the
    model's COM velocity is the measured one."""
    model = DSPContactModel(subject, leading_side=leading)
    trailing = "left" if leading == "right" else "right"
    ld, tr = leading[0], trailing[0]
    q = human.from_coordinates([0.5, 0.92, 0.1, -0.2, 0.15, 0.05, 0.3, 0.1, -0.1])
    v = human.from_coordinates([1.1, 0.0, 0.2, 0.6, 0.3, -0.2, -0.8, 0.4, 0.5])
    anchors = np.full(4, np.nan)
    heel = CONTACT_POINTS.index(f"heel_{ld}")
    anchors[heel] = human.frame_position(q, f"heel_{ld}")[0] + 0.004
    anchors[CONTACT_POINTS.index(f"toe_{tr}")] = human.frame_position(q, f"toe_{tr}")[0]
    p = contact_parameters(human, q, anchors, leading)
    st = plant_to_dsp(human, q, v, leading, model)
    n = model.nq
    origin = human.frame_position(q, f"toe_{tr}")
    assert st.anchor == pytest.approx(origin, abs=1e-15)
    assert len(p) == model.n_param and p[0] == pytest.approx(-origin[2])
    for frame, point in (("trail_ankle_point", f"foot_{tr}"), ("lead_heel", f"heel_{ld}"),
                         ("lead_toe", f"toe_{ld}")):
        got = np.array(model.backend.frame_position(frame)(st.x[:n])).ravel()[[0, 2]]
        plant = human.frame_position(q, point)
        assert got[0] == pytest.approx(plant[0] - origin[0], abs=1e-12), frame
        assert got[1] - p[0] == pytest.approx(plant[2], abs=1e-12), frame  # above ground
    angles = np.array(model.joint_angles(st.x[:n], st.x[n:])[0]).ravel()
    assert angles == pytest.approx([q[human.index(j)] for j in model.plant_joints],
                                   abs=1e-12)
    assert p[1:3] == pytest.approx([anchors[heel] - origin[0], 1.0])
    toe_x = human.frame_position(q, f"toe_{ld}")[0] - origin[0]
    assert p[3:5] == pytest.approx([toe_x, 0.0])  # not anchored: its own position
    vcom = np.array(model.outputs(st.x, p)[1]).ravel()
    assert vcom == pytest.approx(human.com(q, v)[1][[0, 2]], abs=1e-9)


def test_ssp_heel_contact_is_the_plants_penalty_law(subject):
    """The single support's stance heel feels the plant's vertical penalty force on its
    height through the stance toe, ``kz (-z) - bz dz`` (the 0.5 mm smoothing under 0.1 %
    4 mm and more deep), never pulling (a heel that rises faster than the pad gives back),
    as a moment on the heel rise through ``dz/dheel_rise``; above the ground it feels
    nothing. Its path bound is the depth of the pad under the body."""
    from scipy.optimize import brentq

    from pygait.plant.contact import point_force

    params = table_2_3("ssp")
    model = SSPModel(subject, params, stance_side="left")
    free = SSPModel(subject, dataclasses.replace(params, contact=False), stance_side="left")
    force, force_free = (cs.Function("tau", [m._sym["s"], m._sym["ds"], m._sym["u"]],
                                     [m._forces()]) for m in (model, free))
    heel = model.point("stance_heel")
    c = params.heel
    for depth, rate in ((4e-3, 0.0), (5e-3, -0.2), (8e-3, 0.3), (8e-3, -0.3), (-5e-3, -0.5)):
        s = np.array([0.0, -0.1, 0.2, 0.5, -0.1])
        ds = np.array([rate, 0.3, -1.0, 2.0, 0.5])

        def height(theta, s=s):
            return float(heel(np.r_[theta, s[1:], np.zeros(5)])[1])

        s[0] = brentq(lambda th, d=depth: height(th) + d, -0.2, 0.2)
        slope = (height(s[0] + 1e-7) - height(s[0] - 1e-7)) / 2e-7
        _fx, fz = point_force(0.0, -depth, 0.0, slope * rate, 0.0, c.vertical_stiffness,
                              c.vertical_damping, c.horizontal_stiffness,
                              c.horizontal_damping, c.friction)
        u = np.array([10.0, -5.0, 3.0, 1.0])
        tau = np.array(force(s, ds, u)).ravel() - np.array(force_free(s, ds, u)).ravel()
        fz = fz if depth > 0 else 0.0  # above the ground the plant's point is released
        # where the plant's force is clipped at zero the smooth clip leaves 0.11 N m
        assert tau == pytest.approx([fz * slope, 0, 0, 0, 0], rel=1e-3, abs=0.2)
    assert model.heel_support_depth == pytest.approx(
        model.total_mass * 9.80665 / c.vertical_stiffness, rel=1e-3)
    assert free.heel_support_depth == 0.0


def test_dsp_force_law_is_the_plants():
    """The model's point force equals :func:`pygait.plant.contact.point_force` (anchored
    points), and an unanchored point is pushed only below ground."""
    from pygait.internal.dsp_contact import _point_force
    from pygait.plant.contact import point_force

    rng = np.random.default_rng(3)
    values = (1.3e5, 1.66e4, 1.0e4, 1.7e3, 0.8)
    law = _point_force(*values)
    kz, bz, kx, bx, mu = values
    for _ in range(200):
        x, x0 = rng.normal(0, 0.02, 2)
        z = rng.normal(0, 0.004)
        dx, dz = rng.normal(0, 0.3, 2)
        fx, fz = point_force(x, z, dx, dz, x0, kz, bz, kx, bx, mu)
        assert np.array(law(x, z, dx, dz, x0, 1.0)).ravel() == pytest.approx([fx, fz],
                                                                              abs=1e-9)
        off = np.array(law(x, z, dx, dz, x0, 0.0)).ravel()
        assert off == pytest.approx([fx, fz] if z < 0 else [0.0, 0.0], abs=1e-9)


def _heel_strike(human, dsp):
    """A double-support state of the plant (trailing toe and leading heel loaded), with
    the plant, its simulator, held moments ``u`` (model order) and ``tau`` (plant order),
    the mapped model state ``st`` and the model parameters ``p``."""
    from scipy.optimize import brentq

    from pygait.plant.dynamics import Plant
    from pygait.plant.integrator import Simulator
    from pygait.plant.parameters import table_2_3

    # the plant's moment generators as the model's
    params = dataclasses.replace(table_2_3("dsp"), torque_velocity=dsp.actuators is not None)
    plant = Plant(human, params)
    # a heel-strike posture: left leg trailing on its toe, right heel just on the ground
    toe_l, heel_r = CONTACT_POINTS.index("toe_l"), CONTACT_POINTS.index("heel_r")
    coords = np.array([0.0, 0.0, 0.05, 0.3, 0.05, 0.05, -0.25, 0.1, 0.0])

    def gap(ankle):  # trailing toe height minus leading heel height
        coords[8] = ankle
        pts = human.contact_positions(human.from_coordinates(coords))
        return pts[toe_l, 2] - pts[heel_r, 2]

    brentq(gap, -0.6, 0.6)
    pts = human.contact_positions(human.from_coordinates(coords))
    coords[1] -= pts[heel_r, 2] + 0.002  # both points 2 mm into the ground
    q = human.from_coordinates(coords)
    # joint rates of a push-off; the pelvis velocity such that the trailing toe is at rest
    # (the model pins it)
    rates = np.array([0.0, 0.0, 0.1, -1.0, 0.5, 0.5, 0.8, 0.6, -1.5])

    def toe_velocity(r):
        return human.contact_velocities(q, human.from_coordinates(r))[toe_l, [0, 2]]

    base = toe_velocity(rates)
    cols = [toe_velocity(np.eye(9)[k]) for k in (0, 1)]
    rates[:2] = np.linalg.solve(np.column_stack(cols), -base)
    v = human.from_coordinates(rates)
    assert toe_velocity(rates) == pytest.approx([0.0, 0.0], abs=1e-12)
    sim = Simulator(plant, tolerance=1e-8)
    state = sim.initial_state(q, v)
    assert np.isfinite(state.anchors[[toe_l, heel_r]]).all()
    u = np.array([-80.0, 30.0, 20.0, 10.0])  # trailing ankle, knee, leading knee, ankle
    tau = np.zeros(6)
    for name, value in zip(dsp.plant_joints, u, strict=True):
        tau[ACTUATED_JOINTS.index(name)] = value
    st = plant_to_dsp(human, state.q, state.v, "right", dsp)
    p = contact_parameters(human, state.q, state.anchors, "right")
    return plant, sim, state, u, tau, st, p


def test_dsp_one_sample_against_the_plant(human, dsp):
    """From a heel-strike state of the plant (the trailing toe loaded, the leading heel
    2 mm into the ground and rising), one 1/120 s sample of the model with the plant's
    passive law and the same held moments (no PD loops) predicts the plant's COM velocity,
    and its leading-foot force at the start is the plant's. The model pins the trailing
    toe, the plant's toe sits on a penalty contact: measured 6.1e-4 and 5.4e-4 m/s (the
    first-order Euler step alone: 1.4e-3 and 1.2e-3). Both with ideal moment generators:
    with the torque-velocity factor the pinned toe's and the penalty contact's ankle rates
    part, and the vertical velocity differs by 1.0e-3 (test_actuators pins the factor in
    the models)."""
    ideal = DSPContactModel(dsp.subject, dataclasses.replace(table_2_3("dsp"),
                                                             torque_velocity=False),
                            leading_side=dsp.leading_side)
    plant, sim, state, u, tau, st, p = _heel_strike(human, ideal)
    dsp = ideal
    x_next, force = dsp.predictor()(st.x, u, MPC_SAMPLE, p)
    after = sim.advance(state, MPC_SAMPLE, lambda t, q_, v_: tau)
    model_v = np.array(dsp.outputs(x_next, p)[1]).ravel()
    plant_v = human.com(after.q, after.v)[1][[0, 2]]
    ev = plant.evaluate(state.q, state.v, tau, state.anchors)
    lead = [CONTACT_POINTS.index("heel_r"), CONTACT_POINTS.index("toe_r")]
    assert np.array(force).ravel() == pytest.approx(
        [ev.fx[lead].sum(), ev.fz[lead].sum()], rel=1e-6, abs=1e-6)
    assert model_v == pytest.approx(plant_v, abs=1e-3)


def test_dsp_predictor_is_second_order(human, dsp):
    """With the leading foot in the air and ideal moment generators (smooth dynamics) the
    extrapolated step converges at second order towards the model's fine solution (error
    ratio 3.89 under halving)."""
    _plant, _sim, _state, u, _tau, st, p = _heel_strike(human, dsp)
    smooth = DSPContactModel(dsp.subject, dataclasses.replace(table_2_3("dsp"),
                                                              torque_velocity=False),
                             leading_side=dsp.leading_side)

    def com_velocity(substeps, params, calls=1):
        # ``calls`` predictor calls of MPC_SAMPLE / calls each: the reference solution
        # (hundreds of substeps in one graph would take long to build)
        step, x = smooth.predictor(substeps=substeps), st.x
        for _ in range(calls):
            x = step(x, u, MPC_SAMPLE / calls, params)[0]
        return np.array(smooth.outputs(x, params)[1]).ravel()

    airborne = p.copy()
    airborne[0] -= 0.5  # the ground half a metre down: the leading foot is free
    airborne[2::2] = 0.0  # and not anchored
    fine = com_velocity(1, airborne, calls=256)
    coarse, finer = (np.linalg.norm(com_velocity(n, airborne) - fine) for n in (2, 4))
    assert coarse / finer == pytest.approx(4.0, rel=0.1)
    with pytest.raises(ValueError, match="substeps"):
        dsp.predictor(substeps=0)


def test_dsp_load_dependent_legs_follow_the_foot_force(subject):
    """With a load-dependent set, the leading knee's passive law is the unloaded one with
    the leading foot off the ground and the loaded one under half the body weight, as in
    the plant (``PlantParameters.full_load``); the trailing leg carries the rest."""
    from pygait.plant.parameters import table_2_3_load_dependent

    params = table_2_3_load_dependent()
    model = DSPContactModel(subject, params, leading_side="right")
    assert model.unloaded_passive is not None
    angle, rate = np.array([0.1, 0.3, 0.4, -0.1]), np.array([0.5, -1.0, 2.0, 0.3])
    weight = model.total_mass * G
    loaded = np.array(model.passive.torque(angle, rate, linear_damping=False)).ravel()
    unloaded = np.array(model.unloaded_passive.torque(angle, rate,
                                                       linear_damping=False)).ravel()
    assert abs(loaded[2] - unloaded[2]) > 1.0  # the case: stance and swing knee differ
    for fz, lead, trail in ((0.0, 0.0, 1.0), (0.25 * weight, 0.5, 1.0),
                            (0.5 * weight, 1.0, 1.0), (0.8 * weight, 1.0, 0.4)):
        tau, damping = (np.array(v).ravel() for v in model._passive_law(angle, rate, fz))
        share = np.array([trail, trail, lead, lead])
        assert tau == pytest.approx(unloaded + share * (loaded - unloaded), abs=1e-9)
        Bu, Bl = model.unloaded_passive.damping, model.passive.damping
        assert damping == pytest.approx(Bu + share * (Bl - Bu), abs=1e-9)
    # a load-independent set has no unloaded law
    assert DSPContactModel(subject, leading_side="right").unloaded_passive is None


def test_dsp_toe_reaction_is_pinocchios_constraint_multiplier(human, dsp):
    """The model pins the trailing toe. Its dynamics equal Pinocchio's constrained dynamics
    of the same tree on a root that slides in x and z, the root (the toe) held by a
    constraint, and the toe's reaction the model implies (``m a_COM - m g - F_lead``) is
    Pinocchio's multiplier of that constraint."""
    _plant, _sim, _state, u, _tau, st, p = _heel_strike(human, dsp)
    a, tau, lead = (np.array(v).ravel() for v in dsp.dynamics(st.x, u, p))
    nq = dsp.nq
    q, v = st.x[:nq], st.x[nq:]
    # the model's COM acceleration along its own motion (central difference)
    eps = 1e-6
    vcom = [np.array(dsp.outputs(np.concatenate([q + s * eps * v, v + s * eps * a]), p)[1])
            .ravel() for s in (1.0, -1.0)]
    a_com = (vcom[0] - vcom[1]) / (2 * eps)
    reaction = dsp.total_mass * (a_com - np.array([0.0, -G])) - lead

    root = pin.JointModelComposite(2)
    root.addJoint(pin.JointModelPX())
    root.addJoint(pin.JointModelPZ())
    model = pin.buildModelFromXML(dsp.urdf, root)
    model.gravity.linear = np.array([0.0, 0.0, -G])
    data = model.createData()
    names = dsp.backend.joint_names
    index = {name: model.joints[model.getJointId(name)].idx_q for name in names}
    qf, vf, tauf = np.zeros(model.nq), np.zeros(model.nv), np.zeros(model.nv)
    for k, name in enumerate(names):
        qf[index[name]], vf[index[name]], tauf[index[name]] = q[k], v[k], tau[k]
    tauf[:2] = lead  # the leading foot's force, on the root's translations
    J = np.zeros((2, model.nv))
    J[0, 0] = J[1, 1] = 1.0  # the root held: its x and z
    ddq = pin.forwardDynamics(model, data, qf, vf, tauf, J, np.zeros(2), 0.0)
    assert ddq[:2] == pytest.approx([0.0, 0.0], abs=1e-9)
    assert np.array([ddq[index[name]] for name in names]) == pytest.approx(a, rel=1e-8,
                                                                           abs=1e-8)
    assert np.abs(reaction).max() > 100.0  # the premise: the toe carries load
    assert np.array(data.lambda_c).ravel() == pytest.approx(reaction, rel=1e-5, abs=1e-3)
