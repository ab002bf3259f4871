"""Speculative candidate solves (pygait.control.speculative): a free end's second candidate
solved on a helper thread leaves the walk unchanged, bit for bit."""

import os

import numpy as np
import pytest

import pygait.control.mpc as mpc_module
from pygait.control.buffered import Buffered
from pygait.control.graphs import clear_shared_graphs
from pygait.control.speculative import helper_entry, helper_pool
from pygait.sim.result import ARRAY_FIELDS
from pygait.sim.walker import Walker
from pygait.studies.walk import prepare

#: the walk's recorded arrays (all but the solve times)
ARRAYS = tuple(name for name in ARRAY_FIELDS if name != "solve_ms")


def test_the_helper_entry_has_buffers_of_its_own_and_is_made_once():
    import casadi as cs

    x = cs.SX.sym("x", 2)
    f = cs.Function("f", [x], [2 * x], ["c"], ["x"])  # a QP's solution is named x
    entry = {"terms": Buffered(f), "values": Buffered(f), "qp": Buffered(f),
             "horizon": 8}
    helper = helper_entry(entry)
    assert helper is helper_entry(entry)
    assert helper["horizon"] == 8
    for name in ("terms", "values", "qp"):
        assert helper[name] is not entry[name]
        assert helper[name].function is entry[name].function
    assert np.array_equal(helper["terms"](np.array([1.0, 2.0]))[0].ravel(), [2.0, 4.0])


@pytest.mark.skipif(not hasattr(os, "fork"), reason="no fork on this platform")
def test_a_forked_child_gets_a_helper_thread_of_its_own():
    assert helper_pool().submit(lambda: 1).result(timeout=10) == 1  # the parent's thread
    pid = os.fork()
    if pid == 0:  # the child: the parent's helper thread does not exist here
        try:
            ok = helper_pool().submit(lambda: 2).result(timeout=10) == 2
        except BaseException:  # noqa: BLE001 - any failure is the child's exit status
            ok = False
        os._exit(0 if ok else 1)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0


def _walk(concurrent: bool, monkeypatch) -> tuple[dict, dict, list]:
    monkeypatch.setattr(mpc_module.EndPointMPC, "concurrent_candidates", concurrent)
    clear_shared_graphs()
    setup = prepare(None)
    walker = Walker(setup.subject, setup.params)
    result = walker.walk(setup.q0, setup.v0, setup.plan, steps=1)
    summary = {k: v for k, v in result.summary.items()
               if k not in ("wall_time_s", "real_time_factor", "time_split_s")}
    summary["mpc"] = {k: v for k, v in summary["mpc"].items()
                      if not k.endswith("solve_ms")}
    arrays = {k: getattr(result, k) for k in ARRAYS}
    phases = (walker.single_support(setup.plan.first_stance),
              walker.double_support(setup.plan.step(0).swing_side))
    helpers = [bucket for phase in phases
               for bucket, entry in phase.mpc.solvers.items() if "helper" in entry]
    return summary, arrays, helpers


@pytest.mark.slow
def test_a_walk_with_speculative_candidates_is_the_walk_without(monkeypatch):
    alone, alone_arrays, none = _walk(False, monkeypatch)
    helped, helped_arrays, used = _walk(True, monkeypatch)
    assert not none and used, "the helper thread was not used"
    assert helped == alone
    for key, value in alone_arrays.items():
        assert np.array_equal(helped_arrays[key], value, equal_nan=True), key
