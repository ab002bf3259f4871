"""Issue 4 measurements of the internal MPC models: fidelity on subject01 and cost.

Usage::

    /work/venv/bin/python tools/internal_model_report.py [--trial DIR] [--repeat N]

Prints, for the first complete single support and the double support that follows it:
the internal model's predicted end-point quantity (step length / COM velocity) driven by
the measured moments from the measured initial state, next to the data's; and the median
evaluation time (microseconds) of one predictor step and of its Jacobian with respect to
(x, u), called from Python one at a time and amortised inside ``map(1000)``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import casadi as cs
import numpy as np

from pygait.data import Trial
from pygait.internal import DSPModel, SSPModel
from pygait.internal.fidelity import dsp_fidelity, ssp_fidelity
from pygait.model import HumanModel
from pygait.subject.osim_model import subject_from_osim

DEFAULT_TRIAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / \
    "gait10dof18musc-subject01"


def _median_us(fn, repeat: int) -> float:
    fn()  # warm up
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e6 * statistics.median(times)


def _cost(name: str, F: cs.Function, args: list, repeat: int) -> None:
    nx = 8
    syms = [cs.SX.sym(f"a{i}", *F.size_in(i)) for i in range(F.n_in())]
    out = F(*syms)
    out = out[0] if isinstance(out, (list, tuple)) else out
    jac = cs.Function(f"{name}_jac", syms, [cs.jacobian(out, cs.vertcat(syms[0], syms[1]))])
    jac = jac.expand()
    n = 1000
    mapped = F.map(n)
    mapped_jac = jac.map(n)
    margs = [np.tile(np.asarray(a, float).reshape(-1, 1), (1, n)) for a in args]
    single = _median_us(lambda: F(*args), repeat)
    single_j = _median_us(lambda: jac(*args), repeat)
    amort = _median_us(lambda: mapped(*margs), max(5, repeat // 100)) / n
    amort_j = _median_us(lambda: mapped_jac(*margs), max(5, repeat // 100)) / n
    print(f"  {name}: step {single:7.1f} us/call ({amort:6.2f} us in map({n})), "
          f"Jacobian d x_next/d(x,u) ({nx}x{nx + 4}) {single_j:7.1f} us/call "
          f"({amort_j:6.2f} us in map({n}))")


def _checks(subject) -> None:
    """Energy drift, loop closure, multipliers vs Pinocchio (the tests' scenarios)."""
    import pinocchio as pin

    sm = SSPModel(subject)
    m = sm.with_passive(sm.passive.without_damping())
    F = m.predictor(1, "rk4")
    x = np.array([0.05, 0.3, 0.4, 0.0, -1.0, 1.5, 2.0, 0.5])
    E0 = sum(float(e) for e in m.energy(x))
    drift = 0.0
    for _ in range(400):
        x = np.array(F(x, np.zeros(4), 1e-3)).ravel()
        drift = max(drift, abs(sum(float(e) for e in m.energy(x)) - E0) / abs(E0))
    print(f"  SSP energy drift, springs on, no damping, RK4 1 ms, 0.4 s: {drift:.2e} relative")
    dm = DSPModel(subject)
    rng = np.random.default_rng(5)
    q = np.array([0.1, 0.3, 0.5, 0.3])
    p, J = (np.array(a) for a in dm.constraint(q))
    p = p.ravel()
    v = np.linalg.svd(J)[2][2:].T @ rng.normal(0, 1.0, 2)
    m = dm.with_passive(dm.passive.without_damping())
    F = m.predictor(1, "rk4")
    x = np.r_[q, v]
    E0 = sum(float(e) for e in m.energy(x))
    drift = 0.0
    for _ in range(300):
        x = np.array(F(x, np.zeros(4), 1e-3, p)[0]).ravel()
        drift = max(drift, abs(sum(float(e) for e in m.energy(x)) - E0) / abs(E0))
    print(f"  DSP energy drift, springs on, no damping, RK4 1 ms, 0.3 s: {drift:.2e} relative")
    for method, sub in (("semi-implicit", 1), ("rk4", 8)):
        F = dm.predictor(sub, method)
        x = np.r_[q, v]
        worst = 0.0
        for _ in range(36):
            x = np.array(F(x, np.zeros(4), dm.sample, p)[0]).ravel()
            worst = max(worst, float(np.abs(np.array(dm.outputs(x, p)[2])).max()))
        print(f"  DSP loop closure, passive, 0.3 s at 1/120 s, {method} x{sub}: "
              f"max |phi| {worst:.2e} m")
    off = dm.with_passive(dm.passive.off())
    pm = pin.buildModelFromXML(dm.urdf)
    frame = pm.frames[pm.getFrameId("lead_ankle")]
    worst = 0.0
    for _ in range(20):
        qq = np.array([rng.uniform(-0.3, 0.3), rng.uniform(0, 0.6), rng.uniform(0.2, 0.8),
                       rng.uniform(0, 0.6)])
        pp, JJ = (np.array(a) for a in dm.constraint(qq))
        pp = pp.ravel()
        vv = np.linalg.svd(JJ)[2][2:].T @ rng.normal(0, 1.0, 2)
        u = rng.normal(0, 30, 4)
        cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, pm, frame.parentJoint,
                                      frame.placement, 0,
                                      pin.SE3(np.eye(3), np.array([pp[0], 0, pp[1]])),
                                      pin.LOCAL_WORLD_ALIGNED)
        models = pin.StdVec_RigidConstraintModel()
        models.append(cm)
        datas = pin.StdVec_RigidConstraintData()
        datas.append(cm.createData())
        pd = pm.createData()
        pin.initConstraintDynamics(pm, pd, models, datas)
        pin.constraintDynamics(pm, pd, qq, vv, dm.S @ u, models, datas,
                               pin.ProximalSettings(1e-14, 1e-12, 200))
        lam = np.array(off.dynamics(np.r_[qq, vv], u, pp)[1]).ravel()
        worst = max(worst, float(np.abs(pd.lambda_c[[0, 2]] - lam).max()))
    print(f"  DSP multipliers vs pin.constraintDynamics, 20 random consistent states: "
          f"max error {worst:.2e} N")


def _plant_endpoints(trial, human, ssp, dsp) -> None:
    """The plant's step length at the swing heel's touch-down and COM velocity at DSP end."""
    from pygait.analysis.openloop import simulate_openloop
    from pygait.plant.parameters import table_2_3

    result = simulate_openloop(trial, human, table_2_3(), ssp, dsp, "both")
    traj = result.trajectory
    t = np.asarray(traj["t"])
    q = np.asarray(traj["q"])
    v = np.asarray(traj["v"])
    points = np.asarray(traj["points"])
    grf = np.asarray(traj["grf"])
    sw, st = ssp.swing_side[0], ssp.stance_side[0]
    names = ("heel_r", "toe_r", "heel_l", "toe_l")
    heel_sw, heel_st, toe_sw = names.index(f"heel_{sw}"), names.index(f"heel_{st}"), \
        names.index(f"toe_{sw}")
    loaded = (grf[:, heel_sw, 1] > 0) | (grf[:, toe_sw, 1] > 0)
    after = np.nonzero(loaded & (t > ssp.start + 0.5 * ssp.duration))[0]
    if after.size:
        k = after[0]
        length = points[k, heel_sw, 0] - points[k, heel_st, 0]
        print(f"  step length at the swing foot's touch-down (t = {t[k]:.4f} s, data "
              f"{ssp.end:.4f} s): {length:.4f} m")
    else:
        print("  the swing foot did not touch down in the window")
    k = int(np.argmin(np.abs(t - dsp.end)))
    vcom = human.com(q[k], v[k])[1][0]
    print(f"  COM velocity at the DSP end (t = {t[k]:.4f} s): {vcom:+.4f} m/s"
          + (f"; run stopped early: {result.failed}" if result.failed else ""))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trial", type=Path, default=DEFAULT_TRIAL)
    ap.add_argument("--repeat", type=int, default=2000)
    args = ap.parse_args()

    trial = Trial.load(args.trial)
    subject = subject_from_osim(trial.model, height=trial.height)
    human = HumanModel(subject)
    ssp, dsp = trial.first_ssp_dsp()
    print(f"trial {trial.name}: SSP {ssp.start:.4f}-{ssp.end:.4f} s (stance {ssp.stance_side}),"
          f" DSP {dsp.start:.4f}-{dsp.end:.4f} s (leading {dsp.leading_side})")

    print("\nSSP step length (m), from the measured state at SSP start, measured moments:")
    print("  data heel-to-heel at heel strike: ", end="")
    base = ssp_fidelity(trial, human, ssp)
    print(f"{base.data:.4f}; same definition as the model, measured end state mapped into "
          f"it: {base.data_in_model:.4f}")
    for label, kw in [("semi-implicit, 1 step/sample (MPC default)", {}),
                      ("RK4, 40 substeps/sample", {"method": "rk4", "substeps": 40}),
                      ("semi-implicit, passive moments added", {"passive": True}),
                      ("semi-implicit, zero moments", {"inputs": "zero"})]:
        f = ssp_fidelity(trial, human, ssp, **kw)
        print(f"  {label:44s} predicted {f.predicted:.4f}  error {f.error:+.4f} m "
              f"({f.error_pct:+.1f}%)")

    print("\nDSP COM velocity x (m/s), from the measured state at DSP start:")
    base = dsp_fidelity(trial, human, dsp)
    print(f"  data at start {base.initial_data:.4f}, at end {base.data:.4f}")
    for velocity in ("com", "energy", "raw"):
        for inputs in ("measured", "zero"):
            f = dsp_fidelity(trial, human, dsp, velocity=velocity, inputs=inputs)
            print(f"  rate map {velocity:6s} moments {inputs:8s}: model at start "
                  f"{f.initial_in_model:+.4f}, predicted at end {f.predicted:+.4f}, "
                  f"error {f.error:+.4f} m/s")
    f = dsp_fidelity(trial, human, dsp, method="rk4", substeps=40)
    print(f"  rate map com    moments measured, RK4 x40: predicted {f.predicted:+.4f}")
    toe = DSPModel(subject, leading_side=dsp.leading_side, trailing_foot="toe")
    for velocity in ("com", "energy", "raw"):
        f = dsp_fidelity(trial, human, dsp, model=toe, velocity=velocity)
        print(f"  trailing foot pivoting on its toe, rate map {velocity:6s}: model at start "
              f"{f.initial_in_model:+.4f}, predicted at end {f.predicted:+.4f}, "
              f"error {f.error:+.4f} m/s")

    print("\nPlant (open loop, measured moments, Table 2.3 passive parameters, one run "
          "through SSP and DSP):")
    _plant_endpoints(trial, human, ssp, dsp)

    print("\nChecks:")
    _checks(subject)

    print("\nCost (median over calls, this machine):")
    sm = SSPModel(subject, stance_side=ssp.stance_side)
    dm = DSPModel(subject, leading_side=dsp.leading_side)
    x_s = np.array([0.05, 0.3, 0.4, 0.0, -1.0, 1.5, 2.0, 0.5])
    x_d = np.r_[0.1, 0.1, 0.6, 0.1, np.zeros(4)]
    p = np.array(dm.constraint(x_d[:4])[0]).ravel()
    for method, sub in (("semi-implicit", 1), ("rk4", 1), ("rk4", 4)):
        print(f" {method}, {sub} step(s)/sample:")
        _cost("ssp_step", sm.predictor(sub, method), [x_s, np.zeros(4), sm.sample],
              args.repeat)
        _cost("dsp_step", dm.predictor(sub, method), [x_d, np.zeros(4), dm.sample, p],
              args.repeat)


if __name__ == "__main__":
    main()
