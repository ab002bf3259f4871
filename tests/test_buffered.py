"""Buffered CasADi evaluation (pygait.control.buffered): the same values as a plain call."""

import casadi as cs
import numpy as np
import pytest

from pygait.control.buffered import Buffered


def test_buffered_values_equal_a_plain_call_bit_for_bit():
    x, y = cs.SX.sym("x", 3), cs.SX.sym("y", 2, 2)
    f = cs.Function("f", [x, y], [cs.sin(x) * y[0, 1], y @ x[:2], cs.jacobian(cs.sin(x), x)])
    buffered = Buffered(f)
    rng = np.random.default_rng(0)
    for _ in range(3):
        a, b = rng.normal(size=3), rng.normal(size=(2, 2))
        for got, expected in zip(buffered(a, b), f(a, b), strict=True):
            assert np.array_equal(got, np.asarray(expected))  # the sparse Jacobian, dense


def test_keyword_calls_give_the_named_outputs_and_unset_inputs_are_zero():
    x, y = cs.SX.sym("x"), cs.SX.sym("y")
    f = cs.Function("f", [x, y], [x + y, x * y], ["x", "y"], ["sum", "product"])
    buffered = Buffered(f, outputs=("sum",))
    assert buffered(x=2.0, y=3.0) == {"sum": np.array([[5.0]])}
    assert buffered(x=2.0)["sum"][0, 0] == 2.0  # y is zero, not the previous call's 3


def test_results_are_copies():
    x = cs.SX.sym("x", 2)
    buffered = Buffered(cs.Function("f", [x], [2 * x]))
    first = buffered(np.array([1.0, 2.0]))[0]
    buffered(np.array([5.0, 6.0]))
    assert first.ravel().tolist() == [2.0, 4.0]


def test_a_sparse_input_is_refused():
    x = cs.SX.sym("x", cs.Sparsity.diag(2))
    with pytest.raises(ValueError, match="sparse"):
        Buffered(cs.Function("f", [x], [x]))
