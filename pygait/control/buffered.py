"""CasADi functions evaluated through preallocated buffers.

Calling a CasADi function on NumPy arrays converts every dense argument to a ``DM`` and
every result back: for the SQP's QP (a 389 x 32 constraint matrix) the conversion costs
three times the solve, for an NLP's Jacobians a quarter of their evaluation. A
:class:`Buffered` function copies its arguments into arrays it hands CasADi once
(``Function.buffer``) and evaluates in place; the values are the same bits.
"""

from __future__ import annotations

import casadi as cs
import numpy as np

__all__ = ["Buffered"]


class Buffered:
    """A CasADi function with dense inputs, evaluated in preallocated arrays.

    Parameters
    ----------
    function
        The function; its inputs must be dense (a sparse output is returned dense).
    outputs
        The names of the outputs to evaluate (default: all).

    Notes
    -----
    An input that a call does not give is zero. One instance serves one thread at a time.
    """

    def __init__(self, function: cs.Function, outputs: tuple[str, ...] | None = None) -> None:
        self.function = function
        self._buffer, self._evaluate = function.buffer()
        self._inputs = []
        for i in range(function.n_in()):
            if not function.sparsity_in(i).is_dense():
                raise ValueError(f"{function.name()}: input {function.name_in(i)} is sparse")
            self._inputs.append(np.zeros(function.nnz_in(i)))
            self._buffer.set_arg(i, memoryview(self._inputs[-1]))
        self._names = tuple(outputs) if outputs is not None else tuple(function.name_out())
        self._outputs = []
        for name in self._names:
            index = function.index_out(name)
            sparsity = function.sparsity_out(index)
            array = np.zeros(function.nnz_out(index))
            self._buffer.set_res(index, memoryview(array))
            # a sparse output's nonzeros land at these column-major positions
            rows, cols = sparsity.get_triplet()
            where = None if sparsity.is_dense() else \
                np.asarray(rows, dtype=int) + sparsity.size1() * np.asarray(cols, dtype=int)
            self._outputs.append((array, sparsity.shape, where))

    def _set(self, index: int, value) -> None:
        target = self._inputs[index]
        value = np.asarray(value, dtype=float)
        target[:] = value.ravel(order="F") if value.ndim > 1 else value

    def __call__(self, *args, **kwargs) -> list[np.ndarray] | dict[str, np.ndarray]:
        """Evaluate on ``args`` (positional, in order) or ``kwargs`` (by input name).

        Returns
        -------
        list or dict of numpy.ndarray
            Copies of the outputs, shaped as the function's: a list for positional
            arguments, a dict by output name for keyword arguments.
        """
        given = set()
        for i, value in enumerate(args):
            self._set(i, value)
            given.add(i)
        for name, value in kwargs.items():
            index = self.function.index_in(name)
            self._set(index, value)
            given.add(index)
        for i, array in enumerate(self._inputs):
            if i not in given:
                array[:] = 0.0
        self._evaluate()
        results = [self._dense(*output) for output in self._outputs]
        if kwargs:
            return dict(zip(self._names, results, strict=True))
        return results

    @staticmethod
    def _dense(array: np.ndarray, shape: tuple[int, int], where: np.ndarray | None
               ) -> np.ndarray:
        if where is None:
            return array.reshape(shape, order="F").copy()
        dense = np.zeros(shape[0] * shape[1])
        dense[where] = array
        return dense.reshape(shape, order="F")

    def stats(self) -> dict:
        """The wrapped function's statistics of its last evaluation."""
        return self.function.stats()
