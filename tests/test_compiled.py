"""Compiled predictors (pygait.control.compiled): C code of a predictor and its Jacobian,
cached on disk, equal to the interpreted NLP at every sample of a walk."""

import dataclasses
import os
import shutil

import casadi as cs
import numpy as np
import pytest

import pygait.control.compiled as compiled_module
import pygait.control.mpc as mpc_module
from pygait.control.compiled import cache_directory, compiled
from pygait.control.graphs import clear_shared_graphs
from pygait.control.settings import WalkSettings
from pygait.sim.walker import Walker
from pygait.studies.walk import prepare

#: without a C compiler these tests skip, except on CI (``CI=true``), which has gcc: there a
#: missing compiler fails them rather than hiding the compiled path
needs_compiler = pytest.mark.skipif(
    compiled_module.compiler() is None and os.environ.get("CI", "").lower() != "true",
    reason="no C compiler")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PYGAIT_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(compiled_module, "_warned", type(compiled_module._warned)())
    return tmp_path / "cache"


def _pendulum() -> cs.Function:
    x, u, dt = cs.SX.sym("x", 2), cs.SX.sym("u"), cs.SX.sym("dt")
    return cs.Function("pendulum_step", [x, u, dt],
                       [x + dt * cs.vertcat(x[1], -9.81 * cs.sin(x[0]) + u)])


def test_cache_directory_is_pygait_cache_or_the_user_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("PYGAIT_CACHE", str(tmp_path))
    assert cache_directory() == tmp_path
    monkeypatch.delenv("PYGAIT_CACHE")
    assert cache_directory().name == "pygait"


@needs_compiler
def test_compiled_function_and_jacobian_equal_the_interpreted_ones(cache):
    f = _pendulum()
    (fast,) = compiled(f)
    assert fast.is_a("External")
    args = [np.array([0.3, -1.2]), 0.7, 0.01]
    np.testing.assert_allclose(fast(*args).full(), f(*args).full(), rtol=0, atol=1e-15)
    x = cs.MX.sym("x", 2)
    slow_j = cs.Function("j", [x], [cs.jacobian(f(x, 0.7, 0.01), x)])
    fast_j = cs.Function("j", [x], [cs.jacobian(fast(x, 0.7, 0.01), x)])
    np.testing.assert_allclose(fast_j(args[0]).full(), slow_j(args[0]).full(), rtol=0,
                               atol=1e-15)
    assert len(list(cache.glob("pendulum_step-*.so"))) == 1


@needs_compiler
def test_inputs_the_nlp_does_not_differentiate_have_no_compiled_jacobian(cache):
    f = _pendulum()
    (fast,) = compiled(mpc_module._differentiable(f, 2))  # x and u; not dt
    jacobian = fast.jacobian()
    columns = dict(zip(jacobian.name_out(), (jacobian.nnz_out(i)
                                             for i in range(jacobian.n_out())), strict=True))
    assert columns["jac_o0_i2"] == 0 and columns["jac_o0_i0"] > 0 and columns["jac_o0_i1"] > 0
    x, u = cs.MX.sym("x", 2), cs.MX.sym("u")
    args = (np.array([0.3, -1.2]), 0.7)
    for wrt in (x, u):
        slow_j = cs.Function("j", [x, u], [cs.jacobian(f(x, u, 0.01), wrt)])
        fast_j = cs.Function("j", [x, u], [cs.jacobian(fast(x, u, 0.01), wrt)])
        assert np.array_equal(fast_j(*args).full(), slow_j(*args).full())


@needs_compiler
def test_functions_compiled_together_share_one_library(cache):
    x = cs.SX.sym("x", 2)
    energy = cs.Function("pendulum_energy", [x], [0.5 * x[1] ** 2 - 9.81 * cs.cos(x[0])])
    step, fast_energy = compiled(_pendulum(), energy)
    assert fast_energy(np.array([0.1, 0.2])).full() == pytest.approx(
        energy(np.array([0.1, 0.2])).full(), abs=1e-15)
    assert len(list(cache.glob("*.so"))) == 1
    with pytest.raises(ValueError, match="distinct names"):
        compiled(energy, energy)


@needs_compiler
def test_a_cached_predictor_is_not_compiled_again(cache, monkeypatch):
    compiled(_pendulum())

    def no_build(*args):
        raise AssertionError("compiled again")

    monkeypatch.setattr(compiled_module, "_build", no_build)
    assert compiled(_pendulum()) is not None


@needs_compiler
def test_another_model_is_another_library(cache):
    compiled(_pendulum())
    x, u, dt = cs.SX.sym("x", 2), cs.SX.sym("u"), cs.SX.sym("dt")
    compiled(cs.Function("pendulum_step", [x, u, dt],
                         [x + dt * cs.vertcat(x[1], -1.62 * cs.sin(x[0]) + u)]))
    assert len(list(cache.glob("pendulum_step-*.so"))) == 2


def test_without_a_compiler_the_caller_is_told_once_in_one_line(cache, monkeypatch, capsys):
    monkeypatch.setattr(compiled_module, "compiler", lambda: None)
    assert compiled(_pendulum()) is None
    assert compiled(_pendulum()) is None
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and "no C compiler" in lines[0]


def test_a_failing_compiler_falls_back_with_one_line(cache, monkeypatch, capsys):
    monkeypatch.setattr(compiled_module, "compiler", lambda: shutil.which("false"))
    assert compiled(_pendulum()) is None
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and "compiling pendulum_step failed" in lines[0]
    assert not list(cache.glob("*.so"))  # nothing partial is left to be loaded later


@needs_compiler
def test_a_library_that_does_not_load_is_removed_with_one_line(cache, capsys):
    compiled(_pendulum())
    (library,) = cache.glob("pendulum_step-*.so")
    library.write_bytes(b"not a shared library")
    assert compiled(_pendulum()) is None
    assert not library.exists()
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and "loading" in lines[0]


def _settings(compiled_: bool) -> WalkSettings:
    s = WalkSettings()
    return dataclasses.replace(s, simulation=dataclasses.replace(s.simulation,
                                                             compiled=compiled_))


@pytest.mark.slow
@needs_compiler
def test_compiled_nlp_equals_the_interpreted_one_at_every_sample_of_a_walk(cache,
                                                                           monkeypatch):
    """The NLP's residuals, constraints and Jacobians at every MPC sample of a one-step
    walk (single and double support), compiled against interpreted, within 1e-9."""
    setup = prepare(None)
    samples = []
    solve = mpc_module.EndPointMPC._solve_from

    def recording(self, previous, entry, x0, n, reference, u_prev, params, *args, **kwargs):
        out = solve(self, previous, entry, x0, n, reference, u_prev, params, *args, **kwargs)
        extra = np.zeros(self.n_param) if params is None else np.asarray(params, float)
        samples.append((type(self).__name__, n, x0.copy(), extra, reference,
                        out[0].coefficients.copy()))
        return out

    monkeypatch.setattr(mpc_module.EndPointMPC, "_solve_from", recording)
    clear_shared_graphs()
    walk = Walker(setup.subject, setup.params, settings=_settings(False)).walk(
        setup.q0, setup.v0, setup.plan, steps=1)
    assert walk.status == "ok"
    controllers = {}
    for compiled_ in (False, True):
        clear_shared_graphs()
        walker = Walker(setup.subject, setup.params, settings=_settings(compiled_))
        controllers[compiled_] = {
            "SSPController": walker.single_support(setup.plan.first_stance).mpc,
            "DSPController": walker.double_support(setup.plan.step(0).swing_side).mpc}
    kinds = {kind for kind, *_ in samples}
    assert kinds == {"SSPController", "DSPController"}
    worst = 0.0
    for kind, n, x0, extra, reference, c in samples:
        slow, fast = (controllers[k][kind] for k in (False, True))
        entry_slow, entry_fast = slow._solver_for(n), fast._solver_for(n)
        horizon = entry_slow["horizon"]
        p = np.concatenate([x0, extra, [reference],
                            np.where(np.arange(horizon) < n, slow.sample, 0.0)])
        for a, b in zip(entry_fast["terms"](c, p), entry_slow["terms"](c, p), strict=True):
            a, b = np.asarray(a), np.asarray(b)
            assert np.all(np.isfinite(a)) and np.all(np.isfinite(b))
            worst = max(worst, float(np.max(np.abs(a - b), initial=0.0)))
    assert fast._predictor()[1], "the compiled walker used the interpreted path"
    assert worst <= 1e-9, worst
