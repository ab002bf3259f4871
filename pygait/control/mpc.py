"""End-point MPC over a shrinking horizon with Laguerre-parameterised moments (Ch. 3, 5).

Every phase controller (:class:`~pygait.control.ssp_mpc.SSPController`,
:class:`~pygait.control.dsp_mpc.DSPController`) is an :class:`EndPointMPC`: the same small
interface -- :meth:`EndPointMPC.solve` from a measured internal-model state and the number
of samples left in the phase, returning a :class:`Plan` -- with the phase's own prediction
model, objective and path constraints supplied by :meth:`EndPointMPC._phase_terms`.

The NLP (single shooting, Eqs. 5.1-5.6)
---------------------------------------
Decision variables: ``M_j`` Laguerre coefficients per controlled joint; the moment of joint
``j`` at sample ``k`` of the remaining horizon is ``u_j(k) = L_j(k)^T c_j`` (Eq. 5.11), so the
moment bounds (Eq. 5.3) and moment-rate bounds (Eq. 5.4, the first one against the moment
applied in the previous sample) are *linear* constraints on ``c``. The internal model's
discrete predictor is rolled over the horizon (``mapaccum``), the phase objective is
evaluated at the final state. The horizon shrinks to the phase end (Eqs. 5.1-5.2); to avoid
building one NLP per horizon length, an NLP is built for a few *bucket* lengths and a
shorter horizon is padded with zero-length samples (``dt = 0``: the predictors are then the
identity), so the final state is the phase-end state.

Solver: the objectives are least squares, so a Gauss-Newton SQP (:meth:`EndPointMPC._sqp`)
fits them better than a general NLP solver: each iteration costs one evaluation of the
residuals, path constraints and their Jacobians (forward AD through the rolled predictor,
``expand``-ed to SX: ~2-5 ms for 32-64 samples) and one dense QP (DAQP, 25 variables).
Warm started from the previous sample's plan shifted by one sample (exact in the Laguerre
basis, :meth:`~pygait.control.laguerre.Laguerre.shift`), it needs one to three iterations per
sample. IPOPT with a limited-memory Hessian was tried first: ~15 ms per iteration and 30-60
iterations per solve (about 0.5-1 s per sample), and it failed from a zero guess.

Regularisation (reported in :attr:`EndPointMPC.effort_weight`): a small term
``w / N sum_k sum_j ((u_j(k) - u0_j(k)) / u_scale_j)^2`` makes the otherwise flat optimum
unique (24 variables, one end-point target). ``u0`` is a *nominal* moment pattern over the
remaining horizon -- zero (plain effort) or the habitual pattern of the phase (the walker
passes the measured active moments of the trial's phase, or the embedded default pattern:
docs/mpc.md) -- so that among the many moment histories that reach the end point the MPC
picks the one closest to habit. Its weight is chosen so that a 20 N m deviation costs less
than a 1 mm step-length error (Sec. 3.3.2: the end-point objective stays primary).

Failure handling: a solve that ends infeasible, or at its iteration limit while infeasible,
is counted as a failure; its iterate is still the best available plan (it satisfies the
linear moment and rate bounds exactly, being a QP solution). A non-finite plan is replaced
by zero moments. Every applied moment is clipped to the bounds: the plant never sees NaN
or an unbounded moment.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as cs
import numpy as np

from pygait.control.laguerre import Laguerre

__all__ = ["EndPointMPC", "Plan", "MomentLimits", "SolveStats", "converged"]


@dataclass(frozen=True)
class MomentLimits:
    """Actuator limits of one controlled joint (Eqs. 5.3-5.4).

    Attributes
    ----------
    max_moment : float
        ``|u| <= max_moment`` (N m).
    max_rate : float
        ``|du/dt| <= max_rate`` (N m/s); per sample ``max_rate * dt``.
    """

    max_moment: float
    max_rate: float


@dataclass
class Plan:
    """One MPC solution: the moments over the remaining horizon.

    Attributes
    ----------
    coefficients : numpy.ndarray
        Laguerre coefficients, joint-major.
    moments : numpy.ndarray
        ``(horizon, n_joints)`` planned moments (N m); row 0 is applied now.
    predicted : dict
        Phase outputs predicted at the phase end (e.g. ``step_length``).
    ok : bool
        Whether the solver converged.
    solve_ms : float
        Wall time of the solve (ms).
    iterations : int
        Solver iterations.
    """

    coefficients: np.ndarray
    moments: np.ndarray
    predicted: dict = field(default_factory=dict)
    ok: bool = True
    solve_ms: float = 0.0
    iterations: int = 0
    status: str = ""


@dataclass
class SolveStats:
    """Counts over all solves of a controller."""

    solves: int = 0
    failures: int = 0
    solve_ms: list = field(default_factory=list)
    ok: list = field(default_factory=list)

    def add(self, plan: Plan) -> None:
        self.solves += 1
        self.failures += int(not plan.ok)
        self.solve_ms.append(plan.solve_ms)
        self.ok.append(plan.ok)


BUCKETS = (8, 16, 32, 64, 128)


def _expanded_functions(flat: cs.Function, n_c: int, n_p: int
                        ) -> tuple[cs.Function, cs.Function, cs.Function]:
    """SX functions (residual, constraints and their Jacobians; values; predictions).

    The rolled MX graph is expanded to SX once and differentiated in SX: expanding an MX
    graph that already holds its Jacobians costs several times more. (Caching the result on
    disk was tried: the serialised SX Jacobians of one walk take 1.6 GB and load slower
    than they build. Not expanding at all, MX Jacobians through the rolled SX steps, builds
    each NLP in 0.06-0.4 s instead of 0.5-10 s but evaluates 1.2-2.1 times slower: a cold
    one-step walk 38.5 s instead of 50.3, the MPC's median sample 250 ms instead of 154;
    the twenty-first session, not kept.)
    """
    expanded = flat.expand()
    c, p = cs.SX.sym("c", n_c), cs.SX.sym("p", n_p)
    r, g, *pred = expanded(c, p)
    return (cs.Function("terms", [c, p], [r, g, cs.jacobian(r, c), cs.jacobian(g, c)]),
            cs.Function("values", [c, p], [r, g]),
            cs.Function("predicted", [c, p], pred))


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


class EndPointMPC:
    """Base of the phase controllers (see the module docstring).

    Parameters
    ----------
    joints
        Names of the controlled moments (for reports).
    bases
        One :class:`Laguerre` basis per controlled joint.
    limits
        One :class:`MomentLimits` per controlled joint.
    sample
        MPC sample time (s).
    effort_weight
        Weight ``w`` of the effort regularisation.
    moment_scale
        ``u_scale`` per joint (N m) of the effort term.
    max_iter
        SQP iteration limit per solve; a solve that reaches it keeps its last (improved)
        iterate and counts as a failure unless it is feasible.
    qp_solver
        CasADi ``conic`` plugin for the QP subproblems (``daqp``, a dense active-set solver, by
        default: as fast as qpOASES here and silent).
    constraint_penalty
        ``rho``: weight of the elastic variable and of the violation in the merit.
    step_tolerance, feasibility_tolerance
        Convergence: feasible (summed path-constraint violation <= the tolerance, m) and
        a relative merit decrease or relative step below ``step_tolerance``.
    """

    n_state = 8
    n_param = 0  # extra model parameters (DSP: leading-ankle position)

    def __init__(self, joints: tuple[str, ...], bases: tuple[Laguerre, ...],
                 limits: tuple[MomentLimits, ...], sample: float, effort_weight: float,
                 moment_scale: np.ndarray, max_iter: int = 8, qp_solver: str = "daqp",
                 constraint_penalty: float = 1e4, step_tolerance: float = 1e-3,
                 feasibility_tolerance: float = 1e-4) -> None:
        if not (len(joints) == len(bases) == len(limits)):
            raise ValueError("one basis and one limit per controlled joint")
        self.joints = tuple(joints)
        self.bases = tuple(bases)
        self.limits = tuple(limits)
        self.sample = float(sample)
        self.effort_weight = float(effort_weight)
        # a joint without an actuator (a passive prosthesis) has a zero bound: keep the
        # scale positive so its (zero) moment does not make the effort term 0/0
        self.moment_scale = np.maximum(np.asarray(moment_scale, dtype=float), 1.0)
        self.max_iter = int(max_iter)
        self.qp_solver = qp_solver
        self.constraint_penalty = float(constraint_penalty)
        self.step_tolerance = float(step_tolerance)
        self.feasibility_tolerance = float(feasibility_tolerance)
        self.n_u = len(joints)
        self.n_c = sum(b.order for b in bases)
        self._solvers: dict[int, dict] = {}
        self._previous: np.ndarray | None = None
        self.stats = SolveStats()
        #: optional per-joint moment bound at the horizon's last sample (N m; ``None``:
        #: none), so that the phase ends within the next phase's bounds
        self.end_limits: np.ndarray | None = None
        #: joints without an actuator (zero moment bound) and their coefficients
        self._unactuated = np.array([lim.max_moment == 0.0 for lim in self.limits])
        self._fixed = np.repeat(self._unactuated, [b.order for b in self.bases])

    # --------------------------------------------------------------- to override
    def _phase_terms(self, X: cs.MX, U: cs.MX, x0: cs.MX, extra: cs.MX, reference: cs.MX,
                     horizon: int, aux: list) -> tuple[cs.MX, list[tuple[cs.MX, str]], dict]:
        """Objective residual (vector), path constraints ``(expr, kind)``, predicted outputs.

        ``X`` ``(8, horizon)``: states after each sample (padded samples repeat the final
        state); ``aux``: the predictor's further outputs per sample (DSP: multipliers);
        ``kind`` names the bound set filled in by :meth:`_bounds`.
        """
        raise NotImplementedError

    def _step_function(self) -> cs.Function:
        """The predictor ``(x, u, dt, extra) -> x_next`` (``extra`` may be empty)."""
        raise NotImplementedError

    def _bounds(self, kind: str, size: int, active: int, context: dict) -> np.ndarray:
        """Numeric lower bounds of a path-constraint block (every path row is ``g >= lo``)."""
        raise NotImplementedError

    def _graph_options(self) -> tuple:
        """The phase's own options that enter its NLP graphs (not only their bounds)."""
        return ()

    def graph_key(self) -> tuple:
        """What, besides the internal model, the built NLPs depend on: two controllers with
        equal keys and the same model dynamics can share them."""
        return (type(self).__name__, tuple((b.a, b.order) for b in self.bases), self.sample,
                self.n_state, self.n_param, self._graph_options())

    # --------------------------------------------------------------- the NLP
    def _basis_matrix(self, horizon: int) -> np.ndarray:
        """``(n_u * horizon, n_c)``: ``vec(U^T) = B c`` (joint-major)."""
        B = np.zeros((self.n_u * horizon, self.n_c))
        col = 0
        for j, basis in enumerate(self.bases):
            B[j * horizon:(j + 1) * horizon, col:col + basis.order] = basis.basis(horizon)
            col += basis.order
        return B

    def _build(self, horizon: int) -> dict:
        c = cs.MX.sym("c", self.n_c)
        x0 = cs.MX.sym("x0", self.n_state)
        extra = cs.MX.sym("extra", self.n_param)
        reference = cs.MX.sym("reference")
        dts = cs.MX.sym("dt", 1, horizon)
        B = self._basis_matrix(horizon)
        U = cs.reshape(cs.DM(B) @ c, horizon, self.n_u).T  # (n_u, horizon)
        step = self._step_function()
        roll = step.mapaccum("roll", horizon, [0], [0])
        args = [x0, U, dts] + ([cs.repmat(extra, 1, horizon)] if self.n_param else [])
        rolled = roll(*args)
        X, aux = (rolled[0], rolled[1:]) if isinstance(rolled, (list, tuple)) else (rolled, [])
        # the per-sample lengths of the graph being built (padded samples are 0 long), for
        # phase terms that integrate over a sample
        self.sample_lengths = dts
        residual, path, predicted = self._phase_terms(X, U, x0, extra, reference, horizon,
                                                      aux)
        g = cs.vertcat(*[expr for expr, _ in path])
        kinds = [(kind, expr.numel()) for expr, kind in path]
        p = cs.vertcat(x0, extra, reference, dts.T)
        flat = cs.Function("flat", [c, p], [residual, g, *predicted.values()])
        terms, values, out = _expanded_functions(flat, self.n_c, p.numel())
        n_lin = 2 * self.n_u * horizon
        qp = cs.conic(f"{type(self).__name__}_qp_{horizon}", self.qp_solver, {
            "h": cs.Sparsity.dense(self.n_c + 1, self.n_c + 1),
            "a": cs.Sparsity.dense(g.numel() + n_lin, self.n_c + 1)},
            self._qp_options())
        # linear rows: moments B c and moment increments D B c (first against u_prev)
        D = np.eye(horizon) - np.eye(horizon, k=-1)
        R = np.kron(np.eye(self.n_u), D) @ B
        return {"terms": terms, "values": values, "qp": qp, "kinds": kinds, "B": B, "R": R,
                "predicted": out, "names": list(predicted), "horizon": horizon,
                "n_g": g.numel()}

    def _qp_options(self) -> dict:
        if self.qp_solver == "qpoases":
            return {"printLevel": "none", "error_on_fail": False, "sparse": False}
        return {"error_on_fail": False}

    def _solver_for(self, samples: int) -> dict:
        bucket = next((b for b in BUCKETS if b >= samples), None)
        if bucket is None:
            raise ValueError(f"horizon of {samples} samples is longer than {BUCKETS[-1]}")
        if bucket not in self._solvers:
            self._solvers[bucket] = self._build(bucket)
        return self._solvers[bucket]

    # --------------------------------------------------------------- warm start
    def reset(self) -> None:
        """Forget the warm start (a new phase)."""
        self._previous = None

    def warm_start(self, coefficients: np.ndarray) -> None:
        """Set the initial guess of the next solve."""
        self._previous = np.asarray(coefficients, dtype=float).copy()

    def _shifted(self) -> np.ndarray:
        out, col = [], 0
        for basis in self.bases:
            out.append(basis.shift(self._previous[col:col + basis.order]))
            col += basis.order
        return np.concatenate(out)

    def solve(self, x0: np.ndarray, samples: int, reference: float, u_prev: np.ndarray,
              extra: np.ndarray | None = None, context: dict | None = None,
              prior: np.ndarray | None = None) -> Plan:
        """Solve the phase NLP from the measured state ``x0`` with ``samples`` left.

        Parameters
        ----------
        x0
            Internal-model state (from :mod:`pygait.internal.state_maps`).
        samples
            Samples left to the phase end (>= 1).
        reference
            The phase's end-point reference (step length, m, or COM velocity, m/s).
        u_prev
            The moments applied during the previous sample (N m), for the rate bound.
        extra
            Model parameters (DSP: leading-ankle position).
        context
            Phase-specific data for the path-constraint bounds.
        prior
            ``(samples, n_u)`` nominal moments over the remaining horizon that the
            regularisation pulls towards (default zero: plain effort).
        """
        samples = max(int(samples), 1)
        entry = self._solver_for(samples)
        horizon = entry["horizon"]
        dts = np.where(np.arange(horizon) < samples, self.sample, 0.0)
        active = (np.arange(horizon) < samples).astype(float)
        extra = np.zeros(self.n_param) if extra is None else np.asarray(extra, float)
        limit_u = np.array([lim.max_moment for lim in self.limits])
        u_prev = np.clip(np.nan_to_num(np.asarray(u_prev, dtype=float)), -limit_u, limit_u)
        p = np.concatenate([x0, [*extra], [reference], dts])
        lo_g = np.concatenate([self._bounds(kind, size, samples, context or {})
                               for kind, size in entry["kinds"]])
        B, R = entry["B"], entry["R"]
        hi_u = np.repeat(limit_u, horizon)
        rate = np.array([lim.max_rate * self.sample for lim in self.limits])
        du = np.repeat(rate, horizon)
        if self.end_limits is not None:
            # never tighter than the rate bound lets the moment fall to from u_prev
            reachable = np.abs(u_prev) - samples * rate
            last = np.arange(self.n_u) * horizon + samples - 1
            hi_u[last] = np.minimum(hi_u[last], np.maximum(self.end_limits, reachable))
        rate_offset = np.zeros(self.n_u * horizon)
        rate_offset[::horizon] = u_prev  # first increment is against the applied moment
        # effort residual E c (active samples only), see the module docstring
        weight = np.sqrt(self.effort_weight / samples)
        E = weight * (np.repeat(1.0 / self.moment_scale, horizon) *
                      np.tile(active, self.n_u))[:, None] * B
        c_prior = np.zeros(self.n_c) if prior is None else self.fit(prior)
        c_prior[self._fixed] = 0.0
        guess = self._shifted() if self._previous is not None else c_prior
        guess[self._fixed] = 0.0
        start = time.perf_counter()
        c, ok, iterations, status = self._sqp(entry, guess, p, lo_g, B, R, E, hi_u,
                                              du, rate_offset, c_prior)
        elapsed = 1e3 * (time.perf_counter() - start)
        if not np.all(np.isfinite(c)):
            c, ok, status = np.zeros(self.n_c), False, "non-finite plan"
        moments = (B @ c).reshape(self.n_u, horizon).T[:samples]
        moments = np.clip(moments, -limit_u, limit_u)  # the plant only sees bounded moments
        predicted = dict(zip(entry["names"],
                             (np.asarray(v).ravel() for v in entry["predicted"](c, p)),
                             strict=True))
        plan = Plan(c, moments, {k: (float(v[0]) if v.size == 1 else v)
                                 for k, v in predicted.items()},
                    ok, elapsed, iterations, status)
        self._previous = c
        self.stats.add(plan)
        return plan

    def solve_end_time(self, x0: np.ndarray, candidates: list[int], reference: float,
                       u_prev: np.ndarray, output: str, tolerance: float,
                       extra: np.ndarray | None = None, context: dict | None = None,
                       prior=None) -> tuple[Plan, int, float]:
        """A free phase end, by enumeration: solve with each remaining-sample count in
        ``candidates`` and keep the plan whose predicted end-point ``output`` is closest to
        ``reference``.

        The first candidate (the current end) is kept unless a converged plan for another
        end is closer by more than ``tolerance``; a plan that did not converge only wins
        when no candidate converged. Every candidate starts from the same warm start. When
        the current end's converged plan is within ``tolerance`` of the reference, the other
        candidates are not solved: none could win.

        Parameters
        ----------
        candidates
            Samples left to the phase end, the current end first.
        output
            The predicted output the objective drives to ``reference`` (e.g.
            ``"com_velocity"``).
        prior
            ``prior(samples)``: the nominal moments for that many samples left, or ``None``.

        Returns
        -------
        plan, samples, solve_ms
            The kept plan, its samples left, and the wall time of all candidates' solves.
        """
        previous = None if self._previous is None else self._previous.copy()
        best, total_ms = None, 0.0
        for samples in candidates:
            self._previous = None if previous is None else previous.copy()
            plan = self.solve(x0, samples, reference, u_prev, extra=extra, context=context,
                              prior=None if prior is None else prior(samples))
            total_ms += plan.solve_ms
            miss = abs(plan.predicted[output] - reference)
            if best is None:
                best = (plan, samples, miss)
                if plan.ok and miss <= tolerance:
                    break  # no other end can be closer by more than the tolerance
                continue
            closer = miss < best[2] - tolerance
            # a converged plan beats one that did not converge; otherwise the closer wins
            if (plan.ok and not best[0].ok) or (closer and (plan.ok or not best[0].ok)):
                best = (plan, samples, miss)
        plan, samples, _ = best
        self._previous = plan.coefficients.copy()
        return plan, samples, total_ms

    def _fixed_rows(self, rows: int) -> np.ndarray:
        """Joint-major moment/rate rows that belong to unactuated joints."""
        horizon = rows // self.n_u
        return np.repeat(self._unactuated, horizon)

    def fit(self, moments: np.ndarray) -> np.ndarray:
        """Coefficients whose moments best fit ``moments`` ``(samples, n_u)``."""
        moments = np.asarray(moments, dtype=float)
        return np.concatenate([basis.fit(moments[:, j]) for j, basis in enumerate(self.bases)])

    def _merit(self, entry, c, p, lo_g, E, c_prior) -> tuple[float, float]:
        r, g = (np.asarray(v).ravel() for v in entry["values"](c, p))
        # a trial step far outside the model's range can overflow; it is then rejected by
        # the line search (a non-finite merit), not reported as a warning
        with np.errstate(over="ignore", invalid="ignore"):
            violation = float(np.sum(np.maximum(0.0, lo_g - g)))
            e = E @ (c - c_prior)
            cost = 0.5 * float(r @ r + e @ e)
        if not (np.isfinite(cost) and np.isfinite(violation)):
            return np.inf, np.inf
        return cost, violation

    def _sqp(self, entry, c, p, lo_g, B, R, E, hi_u, du, rate_offset, c_prior):
        """Gauss-Newton SQP with an elastic variable and a backtracking line search.

        QP in ``(dc, t)``: ``min 1/2 |r + Jr dc|^2 + 1/2 |E (c + dc - c_prior)|^2 +
        rho (t + t^2)``
        subject to the linearised path constraints relaxed by ``t >= 0`` and the exact
        linear moment and rate rows. The elastic ``t`` keeps every QP feasible when the
        linearisation is not (far from a solution, or a reference out of reach); the
        merit ``cost + rho * violation`` decides the step length.
        """
        n = self.n_c
        rho = self.constraint_penalty
        qp = entry["qp"]
        n_g = entry["n_g"]
        status, ok, iterations = "max_iter", False, 0
        # a guess outside the linear bounds (e.g. after a reference change) is pulled in
        cost, viol = self._merit(entry, c, p, lo_g, E, c_prior)
        # what does not change between iterations: the linear rows, the effort Hessian and
        # which rows/coefficients belong to unactuated joints
        A = np.zeros((n_g + B.shape[0] + R.shape[0], n + 1))
        A[:n_g, n] = 1.0  # every path row is g >= lo; t relaxes it
        A[n_g:n_g + B.shape[0], :n] = B
        A[n_g + B.shape[0]:, :n] = R
        EtE, tiny = E.T @ E, 1e-9 * np.eye(n)
        # an unactuated joint (zero bound) is fixed through its coefficients' bounds; its
        # moment and rate rows would be redundant equalities (degenerate QPs), so they are
        # left unbounded
        fixed = self._fixed
        unbounded_rows = np.concatenate([np.zeros(n_g, bool), self._fixed_rows(B.shape[0]),
                                         self._fixed_rows(R.shape[0])])
        for iterations in range(1, self.max_iter + 1):
            r, g, Jr, Jg = (np.asarray(v) for v in entry["terms"](c, p))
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
                t_cost, t_viol = self._merit(entry, trial, p, lo_g, E, c_prior)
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
