"""Internal MPC models (issue 4): symbolic dynamics vs Pinocchio, DSP multipliers vs
Pinocchio's constraint dynamics, loop closure, energy conservation, state maps."""

from __future__ import annotations

import casadi as cs
import numpy as np
import pinocchio as pin
import pytest

from pygait.internal import (
    DSP_JOINTS,
    SSP_JOINTS,
    AdamBackend,
    DSPModel,
    SSPModel,
    SymbolicBackend,
    dsp_to_plant,
    plant_to_dsp,
    plant_to_ssp,
    ssp_to_plant,
)
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.urdf_models import (
    DSP_FREE_JOINTS,
    DSP_TOE_HEEL_JOINTS,
    DSP_TOE_JOINTS,
    SSP_PIVOT_JOINTS,
)
from pygait.model import HumanModel, default_subject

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


@pytest.fixture(scope="module", params=["flat", "toe", "toe+heel"])
def dsp(subject, request):
    """The double-support chain: flat pinned feet; trailing toe pivot; and trailing toe pivot
    with the leading foot turning about its heel."""
    trailing = "flat" if request.param == "flat" else "toe"
    leading = "heel" if request.param.endswith("heel") else "flat"
    return DSPModel(subject, leading_side="right", trailing_foot=trailing,
                    leading_foot=leading)


def _pin_model(urdf: str, joints: tuple[str, ...]) -> pin.Model:
    model = pin.buildModelFromXML(urdf)
    # the symbolic q is in `joints` order; the comparison goes through names
    assert [model.names[i] for i in range(1, model.njoints)] == list(joints)
    return model


@pytest.mark.parametrize("which", ["ssp", "ssp_folded", "ssp_pivot", "dsp", "dsp_toe",
                                   "dsp_toe_heel", "dsp_free"])
def test_symbolic_equals_pinocchio(which, subject):
    """M, h, frame positions/velocities/Jacobians and COM equal Pinocchio's to 1e-9."""
    if which == "dsp":
        model = DSPModel(subject)
        joints, frames = DSP_JOINTS, ["hip_point", "lead_ankle", "lead_shank"]
    elif which == "ssp_pivot":
        model = SSPModel(subject, stance_foot="pivot")
        joints = SSP_PIVOT_JOINTS
        frames = ["hip_point", "swing_heel", "swing_toe", "stance_heel"]
    elif which == "dsp_toe_heel":
        model = DSPModel(subject, trailing_foot="toe", leading_foot="heel")
        joints, frames = DSP_TOE_HEEL_JOINTS, ["hip_point", "lead_heel", "lead_toe"]
    elif which == "dsp_free":  # adam's floating base as two sliders, Pinocchio's prismatic
        from pygait.internal.dsp_contact import DSPContactModel

        model = DSPContactModel(subject, trailing_foot="contact")
        joints = DSP_FREE_JOINTS
        frames = ["hip_point", "lead_heel", "lead_toe", "trail_heel", "trail_foot"]
    elif which == "dsp_toe":
        model = DSPModel(subject, trailing_foot="toe")
        joints, frames = DSP_TOE_JOINTS, ["hip_point", "lead_ankle", "trail_ankle_point"]
    else:
        model = SSPModel(subject, stance_foot="folded" if which == "ssp_folded" else "ground")
        joints, frames = SSP_JOINTS, ["hip_point", "swing_heel", "swing_toe", "swing_foot"]
    backend = model.backend
    assert isinstance(backend, SymbolicBackend)
    pm = _pin_model(model.urdf, joints)
    pd = pm.createData()
    rng = np.random.default_rng(4)
    n = len(joints)
    Q = rng.uniform(-np.pi, np.pi, (N_STATES, n))
    V = rng.uniform(-5, 5, (N_STATES, n))
    Mf = backend.mass_matrix().map(N_STATES)
    hf = backend.bias().map(N_STATES)
    M_all = np.array(Mf(Q.T)).reshape(n, N_STATES, n)
    h_all = np.array(hf(Q.T, V.T))
    com_all = np.array(backend.com_position().map(N_STATES)(Q.T))
    frame_fns = {f: (backend.frame_position(f).map(N_STATES),
                     backend.frame_velocity(f).map(N_STATES),
                     backend.frame_jacobian(f).map(N_STATES)) for f in frames}
    frame_vals = {f: (np.array(p(Q.T)), np.array(v(Q.T, V.T)),
                      np.array(J(Q.T)).reshape(6, N_STATES, n))
                  for f, (p, v, J) in frame_fns.items()}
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


def test_ssp_tree_mass_and_hat(subject, ssp):
    """The SSP tree carries every segment but the stance foot; the HAT is at the hip."""
    s = subject
    assert ssp.backend.total_mass == pytest.approx(s.mass - s.foot.mass, rel=1e-12)
    assert ssp.total_mass == pytest.approx(s.mass, rel=1e-12)
    folded = SSPModel(s, stance_foot="folded")
    assert folded.backend.total_mass == pytest.approx(s.mass, rel=1e-12)
    hip = np.array(ssp.point("hip_point")(np.zeros(8))).ravel()
    leg = -(s.knee_offset + s.ankle_offset)
    assert hip == pytest.approx(leg[[0, 2]], abs=1e-12)



def _plant_holding_the_hat(human, subject, params, pitch, x, u, stance="left"):
    """The plant's joint accelerations with its stance foot fixed, its stance knee locked and
    its HAT held at ``pitch`` by the stance hip (the knee's and the hip's moments are
    unknowns of one linear system with the accelerations and the foot's reaction), the SSP
    state ``x`` (ground foot) and the moments ``u`` at the four modelled joints."""
    from pygait.model import ACTUATED_JOINTS
    from pygait.plant.dynamics import Plant

    st, sw = ("l", "r") if stance == "left" else ("r", "l")
    a, hip, knee, ankle, da, dhip, dknee, dankle = x
    from pygait.core.coordinates import COORDINATES

    zero = dict.fromkeys(COORDINATES, 0.0)
    q = human.from_coordinates({**zero, "pelvis_ty": 0.9, "pelvis_tilt": pitch,
                                f"ankle_angle_{st}": a,
                                f"hip_flexion_{st}": -a - pitch, f"hip_flexion_{sw}": hip - pitch,
                                f"knee_angle_{sw}": knee, f"ankle_angle_{sw}": ankle})
    v = human.from_coordinates({**zero, f"ankle_angle_{st}": da, f"hip_flexion_{st}": -da,
                                f"hip_flexion_{sw}": dhip, f"knee_angle_{sw}": dknee,
                                f"ankle_angle_{sw}": dankle})
    model, data = human.model, human.model.createData()
    foot = model.getFrameId(f"foot_{st}")
    frame = pin.LOCAL_WORLD_ALIGNED
    pin.computeJointJacobians(model, data, q)
    J = pin.getFrameJacobian(model, data, foot, frame)[[0, 2, 4]]
    i_x, i_z = human.index("pelvis_tx"), human.index("pelvis_ty")
    v[[i_x, i_z]] -= (J @ v)[:2]  # the HAT does not turn: the base carries the foot to rest
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    acc = pin.getFrameClassicalAcceleration(model, data, foot, frame)
    drift = np.r_[acc.linear[[0, 2]], acc.angular[1]]
    plant = Plant(human, params)
    M = plant.mass_matrix(q)
    h = pin.rnea(model, data, q, v, np.zeros(model.nv))
    tau = dict.fromkeys(ACTUATED_JOINTS, 0.0)
    tau.update({f"ankle_angle_{st}": u[0], f"hip_flexion_{sw}": u[1],
                f"knee_angle_{sw}": u[2], f"ankle_angle_{sw}": u[3]})
    gen = np.zeros(model.nv)
    gen[human.actuated] = np.array([tau[j] for j in ACTUATED_JOINTS]) + \
        plant.passive_torque(q, v)
    n = model.nv
    held = [human.index(f"hip_flexion_{st}"), human.index(f"knee_angle_{st}")]
    A = np.zeros((n + 5, n + 5))
    A[:n, :n] = M
    A[:n, n:n + 2] = -np.eye(n)[:, held]
    A[:n, n + 2:] = -J.T
    A[n:n + 3, :n] = J
    A[n + 3, human.index("pelvis_tilt")] = 1.0
    A[n + 4, held[1]] = 1.0
    rhs = np.r_[gen - h, -drift, 0.0, 0.0]
    acc = np.linalg.solve(A, rhs)[:n]
    return np.array([acc[human.index(f"ankle_angle_{st}")],
                     acc[human.index(f"hip_flexion_{sw}")],
                     acc[human.index(f"knee_angle_{sw}")],
                     acc[human.index(f"ankle_angle_{sw}")]])


@pytest.mark.parametrize("pitch", [0.0, 0.134])
def test_ssp_held_hat_equals_pinocchio(human, subject, pitch):
    """With ``hat_pitch`` the SSP model is the plant whose HAT the stance hip holds at that
    pitch (its COM 32 cm above the hip here): the four joint accelerations equal the
    constrained Pinocchio plant's, passive moments included (at the plant's hip angle). The
    dissertation's point mass at the hip misses them by whole rad/s^2: the moment that holds
    the HAT reacts on the stance leg."""
    from pygait.plant.parameters import walking_default

    params = walking_default()
    x = np.array([0.15, 0.35, 0.6, -0.1, 1.1, 2.0, -3.0, 1.5])
    u = np.array([-40.0, 30.0, -20.0, 5.0])
    plant = _plant_holding_the_hat(human, subject, params, pitch, x, u)
    held = SSPModel(subject, params, stance_side="left", hip_reaction=1.0, hat_pitch=pitch)
    model = np.array(held.dynamics(x, u)).ravel()[4:]
    assert model == pytest.approx(plant, rel=1e-7, abs=1e-7)
    point = SSPModel(subject, params, stance_side="left", hip_reaction=1.0)
    miss = np.array(point.dynamics(x, u)).ravel()[4:] - plant
    assert np.abs(miss).max() > 0.4
    # the semi-implicit predictor takes the swing-hip damper's reaction implicitly: refined,
    # it converges to the same dynamics as RK4
    fine = {method: np.array(held.predictor(substeps=400, method=method)(x, u, MPC_SAMPLE))
            .ravel() for method in ("semi-implicit", "rk4")}
    assert fine["semi-implicit"] == pytest.approx(fine["rk4"], abs=2e-3)


def _random_dsp_state(dsp: DSPModel, rng: np.random.Generator):
    """A consistent DSP configuration: random pose, p from its own leading ankle, J v = 0."""
    q = np.array([rng.uniform(-0.3, 0.3), rng.uniform(0.0, 0.6), rng.uniform(0.2, 0.8),
                  rng.uniform(0.0, 0.6)])
    if dsp.trailing_foot == "toe":  # heel rise of the trailing foot first
        q = np.r_[rng.uniform(0.0, 0.4), q]
    if dsp.leading_foot == "heel":  # the leading ankle last
        q = np.r_[q, rng.uniform(-0.3, 0.3)]
    p, J = dsp.constraint(q)
    p, J = np.array(p).ravel(), np.array(J)
    null = np.linalg.svd(J)[2][2:].T
    v = null @ rng.normal(0, 1.0, dsp.nq - 2)
    return q, v, p


def _pin_closed_chain(dsp: DSPModel, p: np.ndarray):
    pm = pin.buildModelFromXML(dsp.urdf)
    frame = pm.frames[pm.getFrameId(dsp.closure_frame)]
    # the leading ankle (a point on the leading shank) pinned to the world point p
    cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, pm, frame.parentJoint,
                                  frame.placement, 0,
                                  pin.SE3(np.eye(3), np.array([p[0], 0.0, p[1]])),
                                  pin.LOCAL_WORLD_ALIGNED)
    models = pin.StdVec_RigidConstraintModel()
    models.append(cm)
    datas = pin.StdVec_RigidConstraintData()
    datas.append(cm.createData())
    return pm, models, datas


def test_dsp_multipliers_equal_pinocchio_constraint_dynamics(dsp):
    """lambda and accelerations equal pin.constraintDynamics on the same chain to 1e-6."""
    rng = np.random.default_rng(7)
    model = dsp.with_passive(dsp.passive.off())  # generalised forces are then S u exactly
    worst_lam = worst_a = 0.0
    for _ in range(20):
        q, v, p = _random_dsp_state(dsp, rng)
        u = rng.normal(0, 30, 4)
        xdot, lam = model.dynamics(np.r_[q, v], u, p)
        pm, models, datas = _pin_closed_chain(dsp, p)
        pd = pm.createData()
        pin.initConstraintDynamics(pm, pd, models, datas)
        prox = pin.ProximalSettings(1e-14, 1e-12, 200)
        a = pin.constraintDynamics(pm, pd, q, v, dsp.S @ u, models, datas, prox)
        lam_pin = pd.lambda_c[[0, 2]]  # world-aligned (x, y, z); y is idle in the plane
        worst_lam = max(worst_lam, np.abs(lam_pin - np.array(lam).ravel()).max())
        worst_a = max(worst_a, np.abs(a - np.array(xdot).ravel()[dsp.nq:]).max())
    assert worst_lam < 1e-6, worst_lam
    assert worst_a < 1e-6, worst_a


def test_dsp_leading_ankle_row_is_constant(dsp):
    """c (leading ankle angle = c q) is the angular row of the Jacobian at every q."""
    rng = np.random.default_rng(3)
    if dsp.leading_foot == "heel":  # the leading ankle is a coordinate of its own
        assert dsp.c == pytest.approx(np.eye(dsp.nq)[-1])
        return
    expected = [1.0, -1.0, -1.0, 1.0] if dsp.nq == 4 else [1.0, 1.0, -1.0, -1.0, 1.0]
    assert dsp.c == pytest.approx(expected)
    for _ in range(5):
        J = np.array(dsp.backend.frame_jacobian("lead_ankle")(rng.uniform(-1, 1, dsp.nq)))
        assert J[4] == pytest.approx(dsp.c, abs=1e-14)


@pytest.mark.parametrize("method,substeps", [("semi-implicit", 1), ("rk4", 8)])
def test_dsp_constraint_drift_passive(dsp, method, substeps):
    """Loop-closure error stays < 1e-6 m over 0.3 s of passive motion at the MPC sample."""
    rng = np.random.default_rng(11)
    F = dsp.predictor(substeps=substeps, method=method)
    q, v, p = _random_dsp_state(dsp, rng)
    x = np.r_[q, v]
    worst = 0.0
    for _ in range(36):  # 0.3 s
        x = np.array(F(x, np.zeros(4), dsp.sample, p)[0]).ravel()
        phi = np.array(dsp.outputs(x, p)[2]).ravel()
        worst = max(worst, np.abs(phi).max())
    assert worst < 1e-6, worst


def _energy(model, x) -> float:
    kin, pot = model.energy(x)
    return float(kin) + float(pot)


def test_dsp_energy_conserved_without_damping(dsp):
    """Springs on, dampers and limits off, u = 0: |dE|/E < 1e-6 over 0.3 s (RK4, 1 ms)."""
    model = dsp.with_passive(dsp.passive.without_damping())
    rng = np.random.default_rng(5)
    q, v, p = _random_dsp_state(dsp, rng)
    F = model.predictor(substeps=1, method="rk4")
    x = np.r_[q, v]
    E0 = _energy(model, x)
    worst = 0.0
    for _ in range(300):
        x = np.array(F(x, np.zeros(4), 1e-3, p)[0]).ravel()
        worst = max(worst, abs(_energy(model, x) - E0) / abs(E0))
    assert worst < 1e-6, worst


def test_ssp_energy_conserved_without_damping(ssp):
    """Springs on, dampers and limits off, u = 0: |dE|/E < 1e-6 over 0.4 s (RK4, 1 ms)."""
    model = ssp.with_passive(ssp.passive.without_damping())
    F = model.predictor(substeps=1, method="rk4")
    x = np.array([0.05, 0.3, 0.4, 0.0, -1.0, 1.5, 2.0, 0.5])
    E0 = _energy(model, x)
    worst = 0.0
    for _ in range(400):
        x = np.array(F(x, np.zeros(4), 1e-3)).ravel()
        worst = max(worst, abs(_energy(model, x) - E0) / abs(E0))
    assert worst < 1e-6, worst


def test_ssp_outputs(ssp, subject):
    """Standing pose: step length 0 (heels level), heel on the ground, COM over the foot."""
    step, heel, toe, com, vcom = ssp.outputs(np.zeros(8))
    assert float(step) == pytest.approx(0.0, abs=1e-12)
    heel_z, toe_z = subject.heel[2], subject.toe[2]
    assert float(heel) == pytest.approx(0.5 * (heel_z - toe_z), abs=1e-12)
    assert float(toe) == pytest.approx(0.5 * (toe_z - heel_z), abs=1e-12)
    assert np.array(vcom).ravel() == pytest.approx([0.0, 0.0])
    # swinging the stance leg forward moves the COM forward at the rate of its Jacobian
    x = np.zeros(8)
    x[4] = 1.0
    assert float(ssp.outputs(x)[4][0]) > 0.5


@pytest.mark.parametrize("stance", ["left", "right"])
def test_ssp_state_map_round_trip(human, stance):
    rng = np.random.default_rng(2)
    for _ in range(10):
        x = np.r_[rng.uniform(-0.3, 0.3), rng.uniform(-0.5, 0.7), rng.uniform(0, 1),
                  rng.uniform(-0.3, 0.3), rng.normal(0, 1, 4)]
        anchor = rng.normal(0, 1, 3)
        q, v = ssp_to_plant(human, x, stance, anchor)
        back = plant_to_ssp(human, q, v, stance)
        assert back.x == pytest.approx(x, abs=1e-12)
        assert back.anchor[[0, 2]] == pytest.approx(anchor[[0, 2]], abs=1e-12)


def test_ssp_map_matches_plant_kinematics(human, subject):
    """Mapped into the SSP model, a plant pose with HAT upright and the stance knee straight
    has the swing heel where the plant has it (relative to the stance ankle)."""
    ssp = SSPModel(subject, stance_side="right")
    q = human.from_coordinates({"pelvis_tx": 0.2, "pelvis_ty": 0.9, "pelvis_tilt": 0.0,
                                "hip_flexion_r": -0.2, "knee_angle_r": 0.0,
                                "ankle_angle_r": 0.1, "hip_flexion_l": 0.4,
                                "knee_angle_l": 0.3, "ankle_angle_l": -0.1})
    v = np.zeros(9)
    st = plant_to_ssp(human, q, v, "right")
    heel = human.frame_position(q, "heel_l") - st.anchor
    p = np.array(ssp.point("swing_heel")(st.x)).ravel()
    assert p == pytest.approx(heel[[0, 2]], abs=1e-12)


@pytest.mark.parametrize("leading", ["right", "left"])
def test_dsp_state_map(human, subject, leading):
    """Plant -> DSP closes the loop exactly; DSP -> plant -> DSP is the identity; the
    projected velocity satisfies J v = 0."""
    dsp = DSPModel(subject, leading_side=leading)
    q = human.from_coordinates([0.5, 0.92, 0.1, -0.2, 0.15, 0.05, 0.3, 0.1, -0.1])
    v = human.from_coordinates([1.1, 0.0, 0.2, 0.6, 0.3, -0.2, -0.8, 0.4, 0.5])
    if leading == "left":
        q = human.from_coordinates(human.to_coordinates(q)[[0, 1, 2, 6, 7, 8, 3, 4, 5]])
        v = human.from_coordinates(human.to_coordinates(v)[[0, 1, 2, 6, 7, 8, 3, 4, 5]])
    for velocity in ("com", "energy"):
        st = plant_to_dsp(human, q, v, leading, model=dsp, velocity=velocity)
        com, vcom, phi, dphi = dsp.outputs(st.x, st.p)
        assert np.abs(np.array(phi)).max() < 1e-12
        assert np.abs(np.array(dphi)).max() < 1e-12
    # the default rate map keeps the plant's whole-body COM velocity
    st = plant_to_dsp(human, q, v, leading, model=dsp, velocity="com")
    assert np.array(dsp.outputs(st.x, st.p)[1]).ravel() == pytest.approx(
        human.com(q, v)[1][[0, 2]], abs=1e-12)
    q2, v2 = dsp_to_plant(human, st.x, leading, st.anchor)
    back = plant_to_dsp(human, q2, v2, leading)
    assert back.x == pytest.approx(st.x, abs=1e-12)
    assert back.p == pytest.approx(st.p, abs=1e-12)


def test_predictors_map_and_jacobian(ssp, dsp):
    """The predictors are SX functions that map over a horizon and differentiate."""
    F = ssp.predictor()
    assert isinstance(F, cs.Function) and F.is_a("SXFunction")
    N = 5
    X = np.tile(np.array([0.05, 0.3, 0.4, 0.0, -1.0, 1.5, 2.0, 0.5])[:, None], (1, N))
    out = np.array(F.map(N)(X, np.zeros((4, N)), ssp.sample))
    assert out.shape == (8, N) and np.all(np.isfinite(out))
    G = dsp.predictor()
    nx = 2 * dsp.nq
    x, u, dt, p = (cs.SX.sym(n, k) for n, k in (("x", nx), ("u", 4), ("dt", 1), ("p", 2)))
    dx = cs.jacobian(G(x, u, dt, p)[0], cs.vertcat(x, u))
    jac = cs.Function("step_jacobian", [x, u, dt, p], [dx])
    q0 = np.r_[[0.1] * (dsp.nq - 4), 0.2, 0.1, 0.5, 0.2]
    J = np.array(jac(np.r_[q0, np.zeros(dsp.nq)], np.zeros(4), dsp.sample, [0.4, 0.0]))
    assert J.shape == (nx, nx + 4) and np.all(np.isfinite(J))


def test_backend_protocol_is_small():
    """AdamBackend satisfies the Protocol a pinocchio.casadi backend would implement."""
    from pygait.internal.urdf_models import dsp_urdf

    backend = AdamBackend(dsp_urdf(default_subject()), DSP_JOINTS)
    assert isinstance(backend, SymbolicBackend)
    assert backend.nq == 4 and backend.joint_names == DSP_JOINTS


@pytest.mark.parametrize("leading", ["right", "left"])
@pytest.mark.parametrize("leading_foot", ["flat", "heel"])
def test_dsp_toe_state_map_closes_the_loop(human, subject, leading, leading_foot):
    """With the toe pivot, plant -> DSP puts the chain's origin at the trailing toe and
    closes the loop exactly (at the leading ankle, or heel); the heel rise is the trailing
    foot's pitch, and with the heel model the leading toe is where the plant has it."""
    dsp = DSPModel(subject, leading_side=leading, trailing_foot="toe",
                   leading_foot=leading_foot)
    trailing = "left" if leading == "right" else "right"
    q = human.from_coordinates([0.5, 0.92, 0.1, -0.2, 0.15, 0.05, 0.3, 0.1, -0.1])
    v = human.from_coordinates([1.1, 0.0, 0.2, 0.6, 0.3, -0.2, -0.8, 0.4, 0.5])
    for velocity in ("com", "energy"):
        st = plant_to_dsp(human, q, v, leading, model=dsp, velocity=velocity)
        _, _, phi, dphi = dsp.outputs(st.x, st.p)
        assert np.abs(np.array(phi)).max() < 1e-12
        assert np.abs(np.array(dphi)).max() < 1e-10
        assert st.anchor == pytest.approx(human.frame_position(q, f"toe_{trailing[0]}"))
    # the ankle point of the chain is the plant's trailing ankle
    n = dsp.nq
    ankle = np.array(dsp.backend.frame_position("trail_ankle_point")(st.x[:n])).ravel()
    plant_ankle = human.frame_position(q, f"foot_{trailing[0]}") - st.anchor
    assert ankle[[0, 2]] == pytest.approx(plant_ankle[[0, 2]], abs=1e-12)
    if leading_foot == "heel":
        toe = np.array(dsp.backend.frame_position("lead_toe")(st.x[:n])).ravel()
        plant_toe = human.frame_position(q, f"toe_{leading[0]}") - st.anchor
        assert toe[[0, 2]] == pytest.approx(plant_toe[[0, 2]], abs=1e-12)


@pytest.mark.parametrize("stance", ["left", "right"])
def test_ssp_pivot_state_map_is_exact(human, subject, stance):
    """Plant -> pivot SSP: origin at the stance toe; the model's swing heel and toe and its
    stance heel are where the plant has them; the swing-hip moment reaches the stance leg."""
    model = SSPModel(subject, stance_side=stance, stance_foot="pivot", hip_reaction=1.0)
    q = human.from_coordinates([0.5, 0.92, 0.0, -0.3, 0.0, 0.05, 0.2, 0.0, 0.15])
    v = human.from_coordinates([1.1, 0.0, 0.0, 0.6, 0.0, -0.2, -0.8, 0.0, 0.5])
    if stance == "right":
        q = human.from_coordinates(human.to_coordinates(q)[[0, 1, 2, 6, 7, 8, 3, 4, 5]])
        v = human.from_coordinates(human.to_coordinates(v)[[0, 1, 2, 6, 7, 8, 3, 4, 5]])
    st = plant_to_ssp(human, q, v, stance, model)
    sw, s_ = ("r", "l") if stance == "left" else ("l", "r")
    assert st.anchor == pytest.approx(human.frame_position(q, f"toe_{s_}"))
    for frame, point in (("swing_heel", f"heel_{sw}"), ("swing_toe", f"toe_{sw}"),
                         ("stance_heel", f"heel_{s_}")):
        p_model = np.array(model.point(frame)(st.x)).ravel()
        p_plant = (human.frame_position(q, point) - st.anchor)[[0, 2]]
        assert p_model == pytest.approx(p_plant, abs=1e-12), frame
    assert model.B[:2, 1] == pytest.approx([1.0, 1.0])


@pytest.mark.parametrize("stance_foot", ["ground", "pivot"])
def test_ssp_com_velocity_map(human, subject, stance_foot):
    """``velocity="com"``: the model's horizontal COM velocity is the plant's, the swing-leg
    (and heel-rise) rates are the measured ones, the coordinates are unchanged."""
    model = SSPModel(subject, stance_side="left", stance_foot=stance_foot)
    # a bent stance knee and a pitching HAT: the geometric map's COM velocity is off
    q = human.from_coordinates([0.5, 0.9, 0.1, -0.2, 0.25, 0.05, 0.3, 0.4, -0.1])
    v = human.from_coordinates([1.1, -0.1, 0.4, 0.6, -1.5, -0.2, -0.8, 2.0, 0.5])
    geometric = plant_to_ssp(human, q, v, "left", model)
    matched = plant_to_ssp(human, q, v, "left", model, velocity="com")
    n = model.nq
    measured = human.com(q, v)[1][0]
    vx_geometric = float(np.array(model.outputs(geometric.x)[4])[0, 0])
    vx_matched = float(np.array(model.outputs(matched.x)[4])[0, 0])
    assert abs(vx_geometric - measured) > 0.01  # the case the map exists for
    assert vx_matched == pytest.approx(measured, abs=1e-9)
    ankle = n - 4
    same = [i for i in range(2 * n) if i != n + ankle]
    assert matched.x[same] == pytest.approx(geometric.x[same], abs=1e-15)
    with pytest.raises(ValueError, match="velocity"):
        plant_to_ssp(human, q, v, "left", model, velocity="fast")
    with pytest.raises(ValueError, match="needs the SSP model"):
        plant_to_ssp(human, q, v, "left", velocity="com")


def test_ssp_pivot_loaded_heel_one_sample():
    """A heel pressed into the ground (the plant's heel pad compresses ~15 mrad of foot
    pitch under load) is taken implicitly: one 1/120 s semi-implicit sample of the COM
    velocity agrees with a fine RK4 reference to 3 cm/s (2.1 measured). Taken explicitly,
    the stiff pad kicked the predicted COM up by 0.095 m/s more than RK4 in this state,
    which a walk visits (sample 9 of subject01's first single support)."""
    from pygait.plant.parameters import table_2_3

    model = SSPModel(default_subject(), table_2_3("ssp"), stance_side="left",
                     stance_foot="pivot", hip_reaction=1.0)
    x = np.array([-0.017, -0.078, 0.091, 1.004, -0.058, -0.053, 1.234, 2.963, 2.567, 1.013])
    u = np.array([22.2, -8.5, 64.0, 80.0])
    coarse = np.array(model.predictor()(x, u, MPC_SAMPLE)).ravel()
    fine = np.array(model.predictor(substeps=200, method="rk4")(x, u, MPC_SAMPLE)).ravel()
    v_coarse = np.array(model.outputs(coarse)[4]).ravel()
    v_fine = np.array(model.outputs(fine)[4]).ravel()
    assert v_coarse == pytest.approx(v_fine, abs=0.03)


# ---------------------------------------------------------------- DSP, free leading foot
@pytest.fixture(scope="module", params=["toe", "contact"])
def dsp_contact(subject, request):
    """The free leading foot, with the trailing toe pinned and free."""
    from pygait.internal.dsp_contact import DSPContactModel

    return DSPContactModel(subject, leading_side="right", trailing_foot=request.param)


def test_dsp_contact_force_law_is_the_plants():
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


@pytest.mark.parametrize("trailing_foot", ["toe", "contact"])
@pytest.mark.parametrize("leading", ["right", "left"])
def test_dsp_contact_state_map_and_parameters(human, subject, leading, trailing_foot):
    """Plant -> contact DSP model: the leading heel and toe are where the plant has them,
    their heights are above the plant's ground, the anchors are the plant's, and the
    model's COM velocity is the measured one. A free trailing toe starts at the origin
    with the plant toe's velocity, and its foot's points are the plant's too."""
    from pygait.internal.dsp_contact import DSPContactModel, contact_parameters
    from pygait.model import CONTACT_POINTS

    model = DSPContactModel(subject, leading_side=leading, trailing_foot=trailing_foot)
    trailing = "left" if leading == "right" else "right"
    q = human.from_coordinates([0.5, 0.92, 0.1, -0.2, 0.15, 0.05, 0.3, 0.1, -0.1])
    v = human.from_coordinates([1.1, 0.0, 0.2, 0.6, 0.3, -0.2, -0.8, 0.4, 0.5])
    anchors = np.full(4, np.nan)
    heel = CONTACT_POINTS.index(f"heel_{leading[0]}")
    anchors[heel] = human.frame_position(q, f"heel_{leading[0]}")[0] + 0.004
    toe_tr = CONTACT_POINTS.index(f"toe_{trailing[0]}")
    anchors[toe_tr] = human.frame_position(q, f"toe_{trailing[0]}")[0] - 0.003
    p = contact_parameters(human, q, anchors, leading, trailing_foot)
    st = plant_to_dsp(human, q, v, leading, model=model, velocity="com")
    n = model.nq
    origin = human.frame_position(q, f"toe_{trailing[0]}")
    assert p[0] == pytest.approx(-origin[2])
    points = [("lead_heel", f"heel_{leading[0]}"), ("lead_toe", f"toe_{leading[0]}")]
    if trailing_foot == "contact":
        points += [("trail_heel", f"heel_{trailing[0]}"), ("trail_foot", f"toe_{trailing[0]}")]
        assert len(p) == 9
        heel_x = human.frame_position(q, f"heel_{trailing[0]}")[0] - origin[0]
        assert p[5:] == pytest.approx([heel_x, 0.0, -0.003, 1.0])
        assert st.x[:2] == pytest.approx([0.0, 0.0], abs=1e-15)
        toe_v = human.contact_velocities(q, v)[toe_tr, [0, 2]]
        assert st.x[n:n + 2] == pytest.approx(toe_v, abs=1e-12)  # measured, not corrected
    else:
        assert len(p) == 5
    for frame, point in points:
        got = np.array(model.backend.frame_position(frame)(st.x[:n])).ravel()[[0, 2]]
        plant = human.frame_position(q, point)
        assert got[0] == pytest.approx(plant[0] - origin[0], abs=1e-12)
        assert got[1] - p[0] == pytest.approx(plant[2], abs=1e-12)  # height above ground
    assert p[1:3] == pytest.approx([anchors[heel] - origin[0], 1.0])
    toe_x = human.frame_position(q, f"toe_{leading[0]}")[0] - origin[0]
    assert p[3:5] == pytest.approx([toe_x, 0.0])  # not anchored: its own position
    vcom = np.array(model.outputs(st.x, p)[1]).ravel()
    assert vcom == pytest.approx(human.com(q, v)[1][[0, 2]], abs=1e-9)


def _heel_strike(human, dsp_contact):
    """A double-support state of the plant (trailing toe and leading heel loaded), with
    the plant, its simulator, held moments ``u`` (model order) and ``tau`` (plant order),
    the mapped model state ``st`` and the model parameters ``p``."""
    from pygait.internal.dsp_contact import contact_parameters
    from pygait.model import CONTACT_POINTS
    from pygait.plant.dynamics import Plant
    from pygait.plant.integrator import Simulator
    from pygait.plant.parameters import table_2_3

    params = table_2_3("dsp")
    plant = Plant(human, params)
    # a heel-strike posture: left leg trailing on its toe, right heel just on the ground
    from scipy.optimize import brentq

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
    from pygait.model import ACTUATED_JOINTS

    for name, value in zip(dsp_contact.plant_joints, u, strict=True):
        tau[ACTUATED_JOINTS.index(name)] = value
    st = plant_to_dsp(human, state.q, state.v, "right", model=dsp_contact, velocity="com")
    p = contact_parameters(human, state.q, state.anchors, "right", dsp_contact.trailing_foot)
    return plant, sim, state, u, tau, st, p


def test_dsp_contact_one_sample_against_the_plant(human, subject, dsp_contact):
    """From a double-support state of the plant (trailing toe and leading heel loaded), one
    1/120 s sample of the model with the plant's passive law and the same held moments
    (no PD loops) predicts the plant's COM velocity and leading-foot force."""
    from pygait.model import CONTACT_POINTS

    plant, sim, state, u, tau, st, p = _heel_strike(human, dsp_contact)
    x_next, force = dsp_contact.predictor()(st.x, u, MPC_SAMPLE, p)
    after = sim.advance(state, MPC_SAMPLE, lambda t, q_, v_: tau)
    model_v = np.array(dsp_contact.outputs(x_next, p)[1]).ravel()
    plant_v = human.com(after.q, after.v)[1][[0, 2]]
    ev = plant.evaluate(state.q, state.v, tau, state.anchors)
    lead = [CONTACT_POINTS.index("heel_r"), CONTACT_POINTS.index("toe_r")]
    assert np.array(force).ravel() == pytest.approx(
        [ev.fx[lead].sum(), ev.fz[lead].sum()], rel=1e-6, abs=1e-6)
    # the toe model pins the trailing toe, the plant's toe sits on a penalty contact
    # (measured: 6.1e-4 and 5.4e-4 m/s, under a 2.9 kN heel force; 1.4e-3 and 1.2e-3
    # with the first-order Euler step); with the toe free on the same contact, 1.2e-4 and
    # 3.0e-4
    assert model_v == pytest.approx(plant_v, abs=3e-3)


def test_dsp_contact_extrapolated_predictor_is_second_order(human, dsp_contact):
    """With the leading foot in the air (smooth dynamics) the default, extrapolated step
    converges at second order towards the model's fine solution and the Euler step at
    first order. At heel strike (contact forces switching within the sample) one
    extrapolated sample is closer to the plant than one Euler sample."""
    _plant, sim, state, u, tau, st, p = _heel_strike(human, dsp_contact)

    def com_velocity(method, substeps, params, calls=1):
        # ``calls`` predictor calls of MPC_SAMPLE / calls each: the reference solution
        # (hundreds of substeps in one graph would take long to build)
        step, x = dsp_contact.predictor(substeps=substeps, method=method), st.x
        for _ in range(calls):
            x = step(x, u, MPC_SAMPLE / calls, params)[0]
        return np.array(dsp_contact.outputs(x, params)[1]).ravel()

    airborne = p.copy()
    airborne[0] -= 0.5  # the ground half a metre down: the leading foot is free
    airborne[2::2] = 0.0  # and not anchored (a free trailing toe falls too)
    fine = com_velocity("extrapolated", 1, airborne, calls=256)
    for method, order in (("euler", 2.0), ("extrapolated", 4.0)):
        coarse, finer = (np.linalg.norm(com_velocity(method, n, airborne) - fine)
                         for n in (2, 4))
        # measured: 1.98 and 3.89
        assert coarse / finer == pytest.approx(order, rel=0.1)
    after = sim.advance(state, MPC_SAMPLE, lambda t, q_, v_: tau)
    plant_v = human.com(after.q, after.v)[1][[0, 2]]
    euler, extrapolated = (np.linalg.norm(com_velocity(m, 1, p) - plant_v)
                           for m in ("euler", "extrapolated"))
    # measured: 8.1e-4 against 1.9e-3 m/s with the toe pinned; 3.2e-4 against 5.2e-4 with
    # the toe free (the plant's toe is on a penalty contact too)
    assert extrapolated < {"toe": 0.6, "contact": 0.7}[dsp_contact.trailing_foot] * euler
    with pytest.raises(ValueError, match="method"):
        dsp_contact.predictor(method="rk4")


def test_dsp_contact_load_dependent_legs_follow_the_foot_force(subject):
    """With a load-dependent set, the leading knee's passive law is the unloaded one with
    the leading foot off the ground and the loaded one under half the body weight, as in
    the plant (``PlantParameters.full_load``); the trailing leg carries the rest."""
    from pygait.internal.dsp_contact import DSPContactModel, G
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


def test_dsp_free_trailing_toe_follows_the_plants_push_off(human, subject):
    """From the heel-strike state, with a push-off's held moments (trailing ankle -250 N m)
    and no PD loops, six samples (50 ms) of the model open loop: with the trailing toe free
    on the plant's contact the trailing ankle stays with the plant's, with it pinned it
    falls behind (the plant's toe sinks and slides on its penalty contact). Measured: 0.08
    against 1.34 deg."""
    from pygait.internal.dsp_contact import DSPContactModel
    from pygait.model import ACTUATED_JOINTS

    u = np.array([-250.0, 30.0, 20.0, 10.0])
    error = {}
    for trailing_foot in ("toe", "contact"):
        model = DSPContactModel(subject, leading_side="right", trailing_foot=trailing_foot)
        _plant, sim, state, _u, _tau, st, p = _heel_strike(human, model)
        tau = np.zeros(6)
        for name, value in zip(model.plant_joints, u, strict=True):
            tau[ACTUATED_JOINTS.index(name)] = value
        step, x = model.predictor(), st.x
        for _ in range(6):
            x = np.array(step(x, u, MPC_SAMPLE, p)[0]).ravel()
            state = sim.advance(state, MPC_SAMPLE, lambda t, q_, v_, tau=tau: tau)
        plant = plant_to_dsp(human, state.q, state.v, "right", model=model, velocity="raw").x
        ankle = model.toe_index + 1  # the trailing ankle
        error[trailing_foot] = abs(np.degrees(x[ankle] - plant[ankle]))
    assert error["contact"] < 0.2
    assert error["contact"] < 0.25 * error["toe"]
