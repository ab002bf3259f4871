"""The MPC's NLP solver: a Gauss-Newton SQP on an exact-penalty problem
(:class:`GaussNewtonSQP`).

The end-point objectives are least squares, so Gauss-Newton fits them better than a general
NLP solver: each iteration costs one evaluation of the residuals, the path constraints and
their Jacobians, and one dense QP (DAQP).

Every path constraint is soft. Each block (one :class:`~pygait.control.terms.PathConstraint`)
has its own slack ``s_b >= 0`` that relaxes its rows, ``g_i + s_b >= lo_i``, and costs
``rho (s_b + s_b^2)`` in the QP; the merit is ``cost + rho sum_b max_i (lo_i - g_i)^+``, an
exact penalty: when the constraints can be met, its minimum meets them; when they cannot (a
touch-down band out of reach, a state that starts outside a bound), the solve still returns
its best compromise, and a block that cannot be met relaxes only its own rows. The moment and
rate bounds stay hard (they are linear: every QP meets them exactly).

A solve is ``ok`` when it converged; ``violation`` says how far its plan is from meeting the
path constraints.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import casadi as cs
import numpy as np

__all__ = ["GaussNewtonSQP", "SQPResult", "converged"]


def converged(merit_before: float, merit_after: float, step: np.ndarray, c: np.ndarray,
              step_tolerance: float) -> bool:
    """The SQP's stopping test after an accepted step: the merit gained little or the step
    was small. From a non-finite merit (an overflowing start) any finite step is an infinite
    gain, never convergence by the gain test."""
    small_gain = (math.isfinite(merit_before) and merit_before - merit_after
                  <= step_tolerance * merit_before + 1e-12)
    small_step = float(np.max(np.abs(step))) <= step_tolerance * (1 + float(np.max(np.abs(c))))
    return small_gain or small_step


@dataclass(frozen=True)
class SQPResult:
    """One solve: the coefficients, whether it converged, its iterations, its status
    (``"converged"``, ``"max_iter"``, ``"line search failed"``, ...), its plan's summed
    path-constraint violation (the blocks' largest row violations), and the wall time its
    model evaluations (residuals, constraints, Jacobians) and its QPs took (s)."""

    c: np.ndarray
    ok: bool
    iterations: int
    status: str
    violation: float
    evaluation_s: float = 0.0
    qp_s: float = 0.0


def _block_violation(lo: np.ndarray, g: np.ndarray, starts: np.ndarray) -> float:
    """``sum_b max_i (lo_i - g_i)^+`` over the blocks that start at ``starts``."""
    excess = np.maximum(0.0, lo - g)
    if excess.size == 0:
        return 0.0
    return float(np.sum(np.maximum.reduceat(excess, starts)))


@dataclass(frozen=True)
class GaussNewtonSQP:
    """The SQP's options.

    Attributes
    ----------
    max_iter : int
        Iterations per solve; a solve that reaches it keeps its last (improved) iterate.
    constraint_penalty : float
        ``rho``: the weight of the slacks and of the violation in the merit.
    step_tolerance : float
        Convergence: a relative merit decrease or relative step below it.
    backtracks : int
        Halvings of the step the line search tries.
    """

    max_iter: int = 8
    constraint_penalty: float = 1e4
    step_tolerance: float = 1e-3
    backtracks: int = 10

    def merit(self, values: cs.Function, c, p, lo_g, E, c_prior, starts
              ) -> tuple[float, float]:
        """``(cost, block violation)`` of the coefficients ``c``."""
        r, g = (np.asarray(v).ravel() for v in values(c, p))
        # a trial step far outside the model's range can overflow; it is then rejected by
        # the line search (a non-finite merit), not reported as a warning
        with np.errstate(over="ignore", invalid="ignore"):
            violation = _block_violation(lo_g, g, starts)
            e = E @ (c - c_prior)
            cost = 0.5 * float(r @ r + e @ e)
        if not (np.isfinite(cost) and np.isfinite(violation)):
            return np.inf, np.inf
        return cost, violation

    def solve(self, nlp: dict, c, p, lo_g, B, R, E, hi_u, du, rate_offset, c_prior,
              fixed: np.ndarray, unbounded_rows: np.ndarray,
              stop: threading.Event | None = None) -> SQPResult:
        """Gauss-Newton SQP with a slack per constraint block and a backtracking line search.

        QP in ``(dc, s)``: ``min 1/2 |r + Jr dc|^2 + 1/2 |E (c + dc - c_prior)|^2 +
        rho sum_b (s_b + s_b^2)`` subject to the linearised path constraints, each block
        relaxed by its ``s_b >= 0``, and the exact linear moment and rate rows.

        Parameters
        ----------
        nlp
            The built NLP: ``terms`` (residual, constraints and their Jacobians),
            ``values`` (residual and constraints), ``qp`` (the QP solver), ``n_g`` and
            ``blocks`` (the constraint blocks and their sizes).
        c, p
            The first guess and the NLP's parameters.
        lo_g
            Lower bounds of the path rows.
        B, R, hi_u, du, rate_offset
            The moment rows ``B c`` (bounds ``+-hi_u``) and the moment-increment rows
            ``R c - rate_offset`` (bounds ``+-du``).
        E, c_prior
            The regularisation ``E (c - c_prior)``.
        fixed, unbounded_rows
            Coefficients held at zero (unactuated joints) and linear rows left unbounded.
        stop
            Once set, the solve returns at its next model evaluation with status
            ``"cancelled"`` (a speculative solve whose plan is no longer needed).
        """
        n = len(c)
        rho = self.constraint_penalty
        qp = nlp["qp"]
        n_g = nlp["n_g"]
        sizes = [size for _, size in nlp["blocks"]]
        n_s = len(sizes)
        starts = np.cumsum([0] + sizes[:-1]).astype(int)
        status, ok, iterations = "max_iter", False, 0
        clock = time.perf_counter
        tic = clock()
        cost, viol = self.merit(nlp["values"], c, p, lo_g, E, c_prior, starts)
        evaluation_s, qp_s = clock() - tic, 0.0
        # what does not change between iterations: the linear rows, the slacks' columns,
        # the effort Hessian and which rows/coefficients belong to unactuated joints
        A = np.zeros((n_g + B.shape[0] + R.shape[0], n + n_s))
        A[:n_g, n:] = np.repeat(np.eye(n_s), sizes, axis=0)  # block b's rows: + s_b
        A[n_g:n_g + B.shape[0], :n] = B
        A[n_g + B.shape[0]:, :n] = R
        EtE, tiny = E.T @ E, 1e-9 * np.eye(n)
        H = np.zeros((n + n_s, n + n_s))
        H[n:, n:] = 2 * rho * np.eye(n_s)
        lbx = np.concatenate([np.full(n, -np.inf), np.zeros(n_s)])
        ubx = np.full(n + n_s, np.inf)
        halted = stop.is_set if stop is not None else (lambda: False)

        def cancelled(done: int) -> SQPResult:
            return SQPResult(c, False, done, "cancelled", viol, evaluation_s, qp_s)

        for iterations in range(1, self.max_iter + 1):
            if halted():
                return cancelled(iterations - 1)
            tic = clock()
            r, g, Jr, Jg = (np.asarray(v) for v in nlp["terms"](c, p))
            evaluation_s += clock() - tic
            r, g = r.ravel(), g.ravel()
            # a prediction that diverges over the horizon overflows the Gauss-Newton terms
            with np.errstate(over="ignore", invalid="ignore"):
                H[:n, :n] = Jr.T @ Jr + EtE + tiny
                grad = np.concatenate([Jr.T @ r + E.T @ (E @ (c - c_prior)),
                                       np.full(n_s, rho)])
            if not (np.all(np.isfinite(H)) and np.all(np.isfinite(grad))
                    and np.all(np.isfinite(Jg)) and np.all(np.isfinite(g))):
                return SQPResult(c, False, iterations, "non-finite model evaluation", viol,
                                 evaluation_s, qp_s)
            A[:n_g, :n] = Jg
            Bc, Rc = B @ c, R @ c - rate_offset
            lba = np.concatenate([lo_g - g, -hi_u - Bc, -du - Rc])
            uba = np.concatenate([np.full(n_g, np.inf), hi_u - Bc, du - Rc])
            lbx[:n][fixed] = ubx[:n][fixed] = -c[fixed]
            lba[unbounded_rows], uba[unbounded_rows] = -np.inf, np.inf
            tic = clock()
            sol = qp(h=H, g=grad, a=A, lba=lba, uba=uba, lbx=lbx, ubx=ubx)
            qp_s += clock() - tic
            x_qp = np.asarray(sol["x"]).ravel()
            step, slack = x_qp[:n], x_qp[n:]
            if not np.all(np.isfinite(x_qp)):
                return SQPResult(c, False, iterations, "QP failed", viol, evaluation_s, qp_s)
            # the merit's decrease the linearisation predicts: the cost's first order and the
            # violation the slacks leave
            merit0 = cost + rho * viol
            predicted = max(0.0, -grad[:n] @ step + rho * (viol - float(np.sum(slack))))
            alpha, accepted = 1.0, False
            for _ in range(self.backtracks):
                if halted():
                    return cancelled(iterations)
                trial = c + alpha * step
                tic = clock()
                t_cost, t_viol = self.merit(nlp["values"], trial, p, lo_g, E, c_prior,
                                            starts)
                evaluation_s += clock() - tic
                if np.isfinite(t_cost) and \
                        t_cost + rho * t_viol <= merit0 - 1e-4 * alpha * predicted:
                    accepted = True
                    break
                alpha *= 0.5
            if not accepted:
                # no descent along the QP's step: stationary if the step promised next to
                # nothing (the iterate is converged), else a failed line search
                stationary = predicted <= self.step_tolerance * merit0
                status, ok = ("converged", True) if stationary else ("line search failed",
                                                                     False)
                break
            c, cost, viol = trial, t_cost, t_viol
            if converged(merit0, cost + rho * viol, alpha * step, c, self.step_tolerance):
                status, ok = "converged", True
                break
        return SQPResult(c, ok, iterations, status, viol, evaluation_s, qp_s)
