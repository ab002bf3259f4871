"""The joints' moment generators: Hill's torque-velocity factor in the plant and the MPCs'
internal models."""

from __future__ import annotations

import dataclasses

import casadi as cs
import numpy as np
import pytest

from pygait.internal import DSPContactModel, SSPModel
from pygait.model import ACTUATED_JOINTS, HumanModel, default_subject
from pygait.plant.actuators import TORQUE_VELOCITY, TorqueVelocity, curvature, fv_numeric
from pygait.plant.dynamics import Plant
from pygait.plant.parameters import table_2_3


def test_factor_is_hills_curve():
    assert fv_numeric(0.0, 0.25, 1.3) == pytest.approx(1.0)
    assert fv_numeric(1.0, 0.25, 1.3) == pytest.approx(0.0)
    assert fv_numeric(2.0, 0.25, 1.3) == pytest.approx(0.0)  # beyond the maximum: nothing
    # Hill's hyperbola, curvature 0.25: a third of the maximum velocity keeps 2/7
    assert fv_numeric(1 / 3, 0.25, 1.3) == pytest.approx((2 / 3) / (1 + 4 / 3))
    assert fv_numeric(-10.0, 0.25, 1.2) == pytest.approx(1.2, abs=0.01)  # plateau
    x = np.linspace(-1.0, 1.0, 2001)
    f = fv_numeric(x, 0.25, 1.3)
    assert np.all(np.diff(f) <= 1e-12)  # falls monotonically with shortening velocity
    assert np.max(np.abs(np.diff(f))) < 0.01  # continuous (no jump at rest)


@pytest.mark.parametrize("joint", ["hip", "knee", "ankle"])
def test_curves_pass_through_millards_points(joint):
    for _w_max, half, eccentric in TORQUE_VELOCITY[joint]:
        k = curvature(half)
        assert fv_numeric(0.5, k, eccentric) == pytest.approx(half)
        assert fv_numeric(-20.0, k, eccentric) == pytest.approx(eccentric, abs=0.01)


def test_direction_decides_shortening():
    tv = TorqueVelocity(("knee_angle_r", "ankle_angle_r"))
    w = 5.0  # both joints flexing (knee flexion, ankle dorsiflexion)
    flexing = tv.apply(np.array([10.0, 10.0]), np.array([w, w]))  # flexion moments shorten
    extending = tv.apply(np.array([-10.0, -10.0]), np.array([w, w]))  # extension lengthens
    assert np.all(flexing < 10.0) and np.all(extending < -10.0)
    (knee_w, knee_h, knee_e), (ankle_w, ankle_h, ankle_e) = (TORQUE_VELOCITY["knee"][0],
                                                             TORQUE_VELOCITY["ankle"][0])
    assert flexing == pytest.approx(10.0 * np.array([
        fv_numeric(w / knee_w, curvature(knee_h), knee_e),
        fv_numeric(w / ankle_w, curvature(ankle_h), ankle_e)]))
    # a plantarflexion moment on a foot plantarflexing at its maximum velocity: nothing
    w_pf = TORQUE_VELOCITY["ankle"][1][0]
    assert tv.apply(np.array([0.0, -50.0]), np.array([0.0, -w_pf]))[1] == pytest.approx(0.0)


def test_apply_is_the_vectorised_law_to_the_last_bit():
    tv = TorqueVelocity(ACTUATED_JOINTS)
    rng = np.random.default_rng(7)
    for _ in range(2000):
        tau = rng.normal(0.0, 60.0, 6) * rng.choice([0.0, 1.0], 6)
        # at rest, near it, typical and beyond the maximum shortening velocity
        rate = rng.normal(0.0, 8.0, 6) * rng.choice([0.0, 1e-4, 1.0, 4.0], 6)
        assert np.array_equal(tv.apply(tau, rate), tau * tv.factors(tau, rate))


def test_symbolic_matches_numeric():
    joints = ACTUATED_JOINTS
    tv = TorqueVelocity(joints)
    u, w = cs.SX.sym("u", 6), cs.SX.sym("w", 6)
    f = cs.Function("f", [u, w], [tv.symbolic(u, w)])
    rng = np.random.default_rng(3)
    for _ in range(20):
        tau, rate = rng.uniform(-80, 80, 6), rng.uniform(-20, 20, 6)
        assert np.array(f(tau, rate)).ravel() == pytest.approx(tv.apply(tau, rate), abs=1e-12)


def test_plant_applies_the_generators_and_can_do_without():
    human = HumanModel(default_subject())
    q = human.standing_configuration(0.05)
    v = np.zeros(9)
    v[human.actuated] = 4.0
    tau = np.full(6, 30.0)
    plant = Plant(human, table_2_3())
    ideal = Plant(human, dataclasses.replace(table_2_3(), torque_velocity=False))
    anchors = plant.initial_anchors(q)
    produced = plant.evaluate(q, v, tau, anchors).tau_active
    assert np.all(produced < tau) and np.all(produced > 0)
    assert ideal.evaluate(q, v, tau, anchors).tau_active == pytest.approx(tau)
    at_rest = plant.evaluate(q, np.zeros(9), tau, anchors).tau_active
    assert at_rest == pytest.approx(tau)
    assert not table_2_3().passive_off().torque_velocity


def test_internal_models_carry_the_plants_generators():
    """A model with the generators under ``u`` is the ideal model under the moments the
    plant's generators produce for ``u`` at the rates conjugate to the inputs (``B^T ds``
    in the single support, the joint rates in the double support)."""
    subject = default_subject()
    rng = np.random.default_rng(5)
    for make, select in ((lambda p: SSPModel(subject, p, stance_side="left"), "B"),
                         (lambda p: DSPContactModel(subject, p, leading_side="right"), "S")):
        real = make(table_2_3("dsp"))
        n = real.nq
        ideal = make(dataclasses.replace(table_2_3("dsp"), torque_velocity=False))
        assert real.actuators is not None and ideal.actuators is None
        assert not real.same_dynamics(ideal)
        x = np.r_[rng.uniform(-0.2, 0.2, n), rng.uniform(-4.0, 4.0, n)]
        u = rng.uniform(-40.0, 40.0, 4)
        produced = TorqueVelocity(real.plant_joints).apply(u, getattr(real, select).T @ x[n:])
        assert not np.allclose(produced, u)
        extra = (np.zeros(real.n_param),) if select == "S" else ()
        got = np.array(real.dynamics(x, u, *extra)[0]).ravel()
        want = np.array(ideal.dynamics(x, produced, *extra)[0]).ravel()
        assert got == pytest.approx(want, rel=1e-9, abs=1e-9)
