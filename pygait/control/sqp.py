"""The MPC's NLP solver: a Gauss-Newton SQP with an elastic variable and a backtracking
line search (:class:`GaussNewtonSQP`).

The end-point objectives are least squares, so Gauss-Newton fits them better than a general
NLP solver: each iteration costs one evaluation of the residuals, the path constraints and
their Jacobians, and one dense QP (DAQP). A solve that ends infeasible, or at its iteration
limit while infeasible, is not ``ok``; its iterate is still the best plan available (a QP
solution satisfies the linear moment and rate rows exactly).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as cs
import numpy as np

__all__ = ["GaussNewtonSQP", "converged"]


def converged(merit_before: float, merit_after: float, violation: float, step: np.ndarray,
              c: np.ndarray, feasibility_tolerance: float, step_tolerance: float) -> bool:
    """The SQP's stopping test after an accepted step: feasible, and either the merit gained
    little or the step was small. From a non-finite merit (an overflowing start) any finite
    step is an infinite gain, never convergence by the gain test."""
    if violation > feasibility_tolerance:
        return False
    small_gain = (math.isfinite(merit_before) and merit_before - merit_after
                  <= step_tolerance * merit_before + 1e-12)
    small_step = float(np.max(np.abs(step))) <= step_tolerance * (1 + float(np.max(np.abs(c))))
    return small_gain or small_step


@dataclass(frozen=True)
class GaussNewtonSQP:
    """The SQP's options.

    Attributes
    ----------
    max_iter : int
        Iterations per solve; a solve that reaches it keeps its last (improved) iterate.
    constraint_penalty : float
        ``rho``: the weight of the elastic variable and of the violation in the merit.
    step_tolerance, feasibility_tolerance : float
        Convergence: feasible (summed path-constraint violation <= the tolerance) and a
        relative merit decrease or relative step below ``step_tolerance``.
    """

    max_iter: int = 8
    constraint_penalty: float = 1e4
    step_tolerance: float = 1e-3
    feasibility_tolerance: float = 1e-4

    def merit(self, values: cs.Function, c, p, lo_g, E, c_prior) -> tuple[float, float]:
        """``(cost, summed violation)`` of the coefficients ``c``."""
        r, g = (np.asarray(v).ravel() for v in values(c, p))
        # a trial step far outside the model's range can overflow; it is then rejected by
        # the line search (a non-finite merit), not reported as a warning
        with np.errstate(over="ignore", invalid="ignore"):
            violation = float(np.sum(np.maximum(0.0, lo_g - g)))
            e = E @ (c - c_prior)
            cost = 0.5 * float(r @ r + e @ e)
        if not (np.isfinite(cost) and np.isfinite(violation)):
            return np.inf, np.inf
        return cost, violation

    def solve(self, nlp: dict, c, p, lo_g, B, R, E, hi_u, du, rate_offset, c_prior,
              fixed: np.ndarray, unbounded_rows: np.ndarray):
        """Gauss-Newton SQP with an elastic variable and a backtracking line search.

        QP in ``(dc, t)``: ``min 1/2 |r + Jr dc|^2 + 1/2 |E (c + dc - c_prior)|^2 +
        rho (t + t^2)``
        subject to the linearised path constraints relaxed by ``t >= 0`` and the exact
        linear moment and rate rows. The elastic ``t`` keeps every QP feasible when the
        linearisation is not (far from a solution, or a reference out of reach); the
        merit ``cost + rho * violation`` decides the step length.

        Parameters
        ----------
        nlp
            The built NLP: ``terms`` (residual, constraints and their Jacobians),
            ``values`` (residual and constraints), ``qp`` (the QP solver) and ``n_g``.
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

        Returns
        -------
        c, ok, iterations, status
        """
        n = len(c)
        rho = self.constraint_penalty
        qp = nlp["qp"]
        n_g = nlp["n_g"]
        status, ok, iterations = "max_iter", False, 0
        # a guess outside the linear bounds (e.g. after a reference change) is pulled in
        cost, viol = self.merit(nlp["values"], c, p, lo_g, E, c_prior)
        # what does not change between iterations: the linear rows, the effort Hessian and
        # which rows/coefficients belong to unactuated joints
        A = np.zeros((n_g + B.shape[0] + R.shape[0], n + 1))
        A[:n_g, n] = 1.0  # every path row is g >= lo; t relaxes it
        A[n_g:n_g + B.shape[0], :n] = B
        A[n_g + B.shape[0]:, :n] = R
        EtE, tiny = E.T @ E, 1e-9 * np.eye(n)
        for iterations in range(1, self.max_iter + 1):
            r, g, Jr, Jg = (np.asarray(v) for v in nlp["terms"](c, p))
            r, g = r.ravel(), g.ravel()
            if not (np.all(np.isfinite(Jr)) and np.all(np.isfinite(Jg))
                    and np.all(np.isfinite(g))):
                return c, False, iterations, "non-finite model evaluation"
            H = np.zeros((n + 1, n + 1))
            H[:n, :n] = Jr.T @ Jr + EtE + tiny
            H[n, n] = 2 * rho
            grad = np.concatenate([Jr.T @ r + E.T @ (E @ (c - c_prior)), [rho]])
            A[:n_g, :n] = Jg
            Bc, Rc = B @ c, R @ c - rate_offset
            lba = np.concatenate([lo_g - g, -hi_u - Bc, -du - Rc])
            uba = np.concatenate([np.full(n_g, np.inf), hi_u - Bc, du - Rc])
            lbx = np.concatenate([np.full(n, -np.inf), [0.0]])
            ubx = np.full(n + 1, np.inf)
            lbx[:n][fixed] = ubx[:n][fixed] = -c[fixed]
            lba[unbounded_rows], uba[unbounded_rows] = -np.inf, np.inf
            sol = qp(h=H, g=grad, a=A, lba=lba, uba=uba, lbx=lbx, ubx=ubx)
            step = np.asarray(sol["x"]).ravel()[:n]
            if not np.all(np.isfinite(step)):
                return c, False, iterations, "QP failed"
            # backtracking on the merit function
            merit0 = cost + rho * viol
            alpha, accepted = 1.0, False
            for _ in range(6):
                trial = c + alpha * step
                t_cost, t_viol = self.merit(nlp["values"], trial, p, lo_g, E, c_prior)
                if np.isfinite(t_cost) and t_cost + rho * t_viol <= merit0 - 1e-4 * alpha * \
                        max(0.0, -grad[:n] @ step):
                    accepted = True
                    break
                alpha *= 0.5
            if not accepted:
                status = "line search failed"
                ok = viol <= self.feasibility_tolerance
                break
            c, cost, viol = trial, t_cost, t_viol
            if converged(merit0, cost + rho * viol, viol, alpha * step, c,
                         self.feasibility_tolerance, self.step_tolerance):
                status = "converged"
                ok = viol <= self.feasibility_tolerance
                break
        else:
            ok = viol <= self.feasibility_tolerance
        if not ok and status == "converged":
            status = "infeasible"
        return c, ok, iterations, status
