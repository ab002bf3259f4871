"""End-point MPC over a shrinking horizon with Laguerre-parameterised moments (Ch. 3, 5).

Every phase controller (:class:`~pygait.control.ssp_mpc.SSPController`,
:class:`~pygait.control.dsp_mpc.DSPController`) is an :class:`EndPointMPC`: one interface,
:meth:`EndPointMPC.solve` from a measured internal-model state and the samples left in the
phase, returning a :class:`Plan`, over the phase's own prediction model, end-point terms and
path constraints (:mod:`pygait.control.terms`).

The NLP (single shooting, Eqs. 5.1-5.6): the decision variables are ``M_j`` Laguerre
coefficients per controlled joint; the moment of joint ``j`` at sample ``k`` of the
remaining horizon is ``u_j(k) = L_j(k)^T c_j`` (Eq. 5.11), so the moment bounds (Eq. 5.3)
and moment-rate bounds (Eq. 5.4, the first against the moment applied in the previous
sample) are *linear* in ``c``. The internal model's discrete predictor is rolled over the
horizon (``mapaccum``). The horizon shrinks to the phase end (Eqs. 5.1-5.2); rather than one
NLP per horizon length, an NLP is built for a few *bucket* lengths and a shorter horizon is
padded with zero-length samples (``dt = 0``: the predictors are then the identity).

The solver (:class:`~pygait.control.sqp.GaussNewtonSQP`) is warm started from the previous
sample's plan shifted by one sample (exact in the Laguerre basis,
:meth:`~pygait.control.laguerre.Laguerre.shift`).

Regularisation (:attr:`EndPointMPC.effort_weight`): a small term
``w / N sum_k sum_j ((u_j(k) - u0_j(k)) / u_scale_j)^2`` makes the otherwise flat optimum
unique (24 variables, one end-point target). ``u0`` is a nominal moment pattern over the
remaining horizon: zero (plain effort) or a pattern of the phase (the gait plan's
:attr:`~pygait.control.plan.GaitPlan.nominal`). Its weight is chosen so that a 20 N m
deviation costs less than a 1 mm step-length error (Sec. 3.3.2: the end point stays
primary).

Failure handling: a non-finite plan is replaced by zero moments, and every applied moment is
clipped to its bounds: the plant never sees NaN or an unbounded moment.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import casadi as cs
import numpy as np

from pygait.control.buffered import Buffered
from pygait.control.compiled import compiled as compiled_function
from pygait.control.laguerre import Laguerre
from pygait.control.speculative import available_cpus, helper_entry, helper_pool
from pygait.control.sqp import GaussNewtonSQP
from pygait.control.terms import EndPointTerm, Horizon, PathConstraint

__all__ = ["EndPointMPC", "Plan", "MomentLimits", "SolveStats"]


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
    violation : float
        How far the plan is from meeting its (soft) path constraints: the sum over the
        constraint blocks of their largest row violation.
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
    violation: float = 0.0


@dataclass
class SolveStats:
    """Counts over all solves of a controller, and where their wall time went (s): building
    its NLPs, and within the solves, evaluating the model (residuals, constraints,
    Jacobians) and solving the QPs."""

    solves: int = 0
    failures: int = 0
    solve_ms: list = field(default_factory=list)
    ok: list = field(default_factory=list)
    build_s: float = 0.0
    solve_s: float = 0.0
    evaluation_s: float = 0.0
    qp_s: float = 0.0

    def add(self, plan: Plan, evaluation_s: float = 0.0, qp_s: float = 0.0,
            wall_s: float | None = None) -> None:
        """Count ``plan``'s solve. ``wall_s``: the part of the walk's wall time it took,
        when that is less than its own (a solve on the helper thread, waited for only
        while it outlasted the main thread's); its evaluation and QP times are scaled to
        it, so that the times split the walk's wall time."""
        own = plan.solve_ms / 1e3
        share = 1.0 if wall_s is None or own <= 0.0 else min(1.0, wall_s / own)
        self.solves += 1
        self.failures += int(not plan.ok)
        self.solve_ms.append(plan.solve_ms)
        self.ok.append(plan.ok)
        self.solve_s += share * own
        self.evaluation_s += share * evaluation_s
        self.qp_s += share * qp_s

    def times(self) -> dict[str, float]:
        """The wall times so far (s): ``build``, ``solve`` and, within it, ``evaluation``
        and ``qp``."""
        return {"build": self.build_s, "solve": self.solve_s,
                "evaluation": self.evaluation_s, "qp": self.qp_s}


BUCKETS = (8, 16, 32, 64, 128)


def _nlp_functions(flat: cs.Function, n_c: int, n_p: int, compiled: bool
                   ) -> tuple[cs.Function, cs.Function, cs.Function]:
    """The NLP's functions of ``(c, p)``: residual, constraints and their Jacobians; their
    values; the predictions.

    Over a compiled predictor the graph stays MX, so that every sample calls the compiled
    code and its Jacobian; the residuals and constraints are differentiated together (two
    Jacobians would propagate the coefficients' directions through the roll twice).
    Interpreted, the rolled MX graph is expanded to SX once and differentiated in SX:
    expanding an MX graph that already holds its Jacobians costs several times more.
    """
    if compiled:
        c, p = cs.MX.sym("c", n_c), cs.MX.sym("p", n_p)
        r, g, *pred = flat(c, p)
        jacobian = cs.jacobian(cs.vertcat(r, g), c)
        jac_r, jac_g = jacobian[:r.numel(), :], jacobian[r.numel():, :]
    else:
        c, p = cs.SX.sym("c", n_c), cs.SX.sym("p", n_p)
        r, g, *pred = flat.expand()(c, p)
        jac_r, jac_g = cs.jacobian(r, c), cs.jacobian(g, c)
    return (cs.Function("terms", [c, p], [r, g, jac_r, jac_g]),
            cs.Function("values", [c, p], [r, g]),
            cs.Function("predicted", [c, p], pred))


def _differentiable(function: cs.Function, inputs: int) -> cs.Function:
    """``function`` (as SX) with only its first ``inputs`` inputs differentiable.

    The NLP differentiates only with respect to the coefficients, through the state and the
    moments; the other inputs of the functions it rolls (the sample length, the model's
    parameters) are its parameters. Declared so, their columns are left out of the compiled
    Jacobians (a quarter of the double support's predictor Jacobian); the other columns are
    the same expressions.
    """
    sx = function if function.is_a("SXFunction") else function.expand()
    args = [cs.SX.sym(sx.name_in(i), sx.sparsity_in(i)) for i in range(sx.n_in())]
    return cs.Function(sx.name(), args, sx.call(args), sx.name_in(), sx.name_out(),
                       {"is_diff_in": [i < inputs for i in range(sx.n_in())]})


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
    terms, constraints
        The problem: end-point terms and path constraints (:mod:`pygait.control.terms`).
    max_iter
        SQP iteration limit per solve (:class:`~pygait.control.sqp.GaussNewtonSQP`).
    compiled
        Evaluate the predictor as compiled C (:func:`~pygait.control.compiled.compiled`);
        without a C compiler the interpreted path is used.
    """

    n_state = 8
    n_param = 0  # model parameters (SSP: the ground; DSP: the ground and the anchors)
    #: Solve a free end's second candidate on a helper thread (where two CPUs are free).
    concurrent_candidates: bool = available_cpus() >= 2

    def __init__(self, joints: tuple[str, ...], bases: tuple[Laguerre, ...],
                 limits: tuple[MomentLimits, ...], sample: float, effort_weight: float,
                 moment_scale: np.ndarray, terms: tuple[EndPointTerm, ...],
                 constraints: tuple[PathConstraint, ...], max_iter: int = 8,
                 compiled: bool = False) -> None:
        if not (len(joints) == len(bases) == len(limits)):
            raise ValueError("one basis and one limit per controlled joint")
        if not terms:
            raise ValueError("an end-point MPC needs at least one end-point term")
        self.terms = tuple(terms)
        self.constraints = tuple(constraints)
        self.joints = tuple(joints)
        self.bases = tuple(bases)
        self.limits = tuple(limits)
        self.sample = float(sample)
        self.effort_weight = float(effort_weight)
        # a joint without an actuator (a passive prosthesis) has a zero bound: keep the
        # scale positive so its (zero) moment does not make the effort term 0/0
        self.moment_scale = np.maximum(np.asarray(moment_scale, dtype=float), 1.0)
        self.solver = GaussNewtonSQP(max_iter=int(max_iter))
        self.compiled = bool(compiled)
        self._step: tuple[cs.Function, bool] | None = None
        self._compiled_helpers: dict[int, cs.Function] = {}
        self.n_u = len(joints)
        self.n_c = sum(b.order for b in bases)
        self._solvers: dict[int, dict] = {}
        self._previous: np.ndarray | None = None
        self.stats = SolveStats()
        #: joints without an actuator (zero moment bound) and their coefficients
        self._unactuated = np.array([lim.max_moment == 0.0 for lim in self.limits])
        self._fixed = np.repeat(self._unactuated, [b.order for b in self.bases])

    # --------------------------------------------------------------- to override
    def _quantities(self, h: Horizon) -> None:
        """Fill ``h.quantities`` with what the phase's terms and constraints share."""

    def _outputs(self, h: Horizon) -> dict:
        """Predicted outputs reported besides the end-point terms' values."""
        return {}

    def _step_function(self) -> cs.Function:
        """The predictor ``(x, u, dt, params) -> x_next`` (``params`` may be empty)."""
        raise NotImplementedError

    def _graph_options(self) -> tuple:
        """The phase's own options that enter its NLP graphs, besides its terms and
        constraints."""
        return ()

    def graph_key(self) -> tuple:
        """What, besides the internal model, the built NLPs depend on: two controllers with
        equal keys and the same model dynamics can share them."""
        return (type(self).__name__, tuple((b.a, b.order) for b in self.bases), self.sample,
                self.n_state, self.n_param, self.terms, self.constraints,
                self.compiled, self._graph_options())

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
        step, fast = self._predictor()
        roll = step.mapaccum("roll", horizon, [0], [0])
        args = [x0, U, dts] + ([cs.repmat(extra, 1, horizon)] if self.n_param else [])
        rolled = roll(*args)
        X, aux = (rolled[0], rolled[1:]) if isinstance(rolled, (list, tuple)) else (rolled, [])
        h = Horizon(X, U, x0, extra, reference, horizon, list(aux), {"dt": dts})
        self._quantities(h)
        residual = cs.vertcat(*[term.residual(h) for term in self.terms])
        path = [(constraint.expression(h), constraint) for constraint in self.constraints]
        predicted = {term.name: term.value(h) for term in self.terms} | self._outputs(h)
        g = cs.vertcat(*[expr for expr, _ in path])
        blocks = [(constraint, expr.numel()) for expr, constraint in path]
        p = cs.vertcat(x0, extra, reference, dts.T)
        flat = cs.Function("flat", [c, p], [residual, g, *predicted.values()])
        terms, values, out = _nlp_functions(flat, self.n_c, p.numel(), compiled=fast)
        n_lin = 2 * self.n_u * horizon
        n_x = self.n_c + len(blocks)  # the coefficients and a slack per constraint block
        # DAQP, a dense active-set solver: as fast as qpOASES here, and silent
        qp = cs.conic(f"{type(self).__name__}_qp_{horizon}", "daqp", {
            "h": cs.Sparsity.dense(n_x, n_x), "a": cs.Sparsity.dense(g.numel() + n_lin, n_x)},
            {"error_on_fail": False})
        # linear rows: moments B c and moment increments D B c (first against u_prev)
        D = np.eye(horizon) - np.eye(horizon, k=-1)
        R = np.kron(np.eye(self.n_u), D) @ B
        return {"terms": Buffered(terms), "values": Buffered(values),
                "qp": Buffered(qp, outputs=("x",)), "blocks": blocks, "B": B, "R": R,
                "predicted": out, "names": list(predicted), "horizon": horizon,
                "n_g": g.numel()}

    def _sample_functions(self) -> tuple[cs.Function, ...]:
        """The functions of the state that the phase's terms evaluate at every sample
        (compiled with the predictor: :meth:`_use`)."""
        return ()

    def _predictor(self) -> tuple[cs.Function, bool]:
        """The predictor the NLPs roll, and whether it is compiled (compiled once per
        controller, for all its horizon buckets, with :meth:`_sample_functions`)."""
        if self._step is None:
            step = self._step_function()
            helpers = self._sample_functions()
            # differentiated through the state and the moments only (the predictor's
            # first two inputs, a sample function's first)
            fast = compiled_function(_differentiable(step, 2),
                                     *(_differentiable(f, 1) for f in helpers)) \
                if self.compiled else None
            if fast is None:
                self._step = (step, False)
            else:
                self._step = (fast[0], True)
                self._compiled_helpers = {id(f): g for f, g in zip(helpers, fast[1:],
                                                                    strict=True)}
        return self._step

    def _use(self, function: cs.Function) -> cs.Function:
        """``function``, or its compiled code when the predictor is compiled."""
        return self._compiled_helpers.get(id(function), function)

    @property
    def solvers(self) -> dict[int, dict]:
        """The NLPs built so far, by horizon bucket."""
        return self._solvers

    def use_solvers(self, solvers: dict[int, dict]) -> None:
        """Build into and solve with ``solvers``: another controller's NLPs whose graphs
        are the same (:func:`~pygait.control.graphs.share_graphs`)."""
        self._solvers = solvers

    def _solver_for(self, samples: int) -> dict:
        bucket = next((b for b in BUCKETS if b >= samples), None)
        if bucket is None:
            raise ValueError(f"horizon of {samples} samples is longer than {BUCKETS[-1]}")
        if bucket not in self._solvers:
            start = time.perf_counter()
            self._solvers[bucket] = self._build(bucket)
            self.stats.build_s += time.perf_counter() - start
        return self._solvers[bucket]

    # --------------------------------------------------------------- warm start
    def reset(self) -> None:
        """Forget the warm start (a new phase)."""
        self._previous = None

    def _shifted(self, previous: np.ndarray) -> np.ndarray:
        out, col = [], 0
        for basis in self.bases:
            out.append(basis.shift(previous[col:col + basis.order]))
            col += basis.order
        return np.concatenate(out)

    def solve(self, x0: np.ndarray, samples: int, reference: float, u_prev: np.ndarray,
              params: np.ndarray | None = None, context: dict | None = None,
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
        params
            The model's parameters (:attr:`n_param` values).
        context
            Measured data the path constraints' bounds depend on.
        prior
            ``(samples, n_u)`` nominal moments over the remaining horizon that the
            regularisation pulls towards (default zero: plain effort).
        """
        samples = max(int(samples), 1)
        plan, evaluation_s, qp_s = self._solve_from(
            self._previous, self._solver_for(samples), x0, samples, reference, u_prev,
            params, context, prior)
        self._previous = plan.coefficients
        self.stats.add(plan, evaluation_s, qp_s)
        return plan

    def _solve_from(self, previous: np.ndarray | None, entry: dict, x0: np.ndarray,
                    samples: int, reference: float, u_prev: np.ndarray,
                    params: np.ndarray | None, context: dict | None,
                    prior: np.ndarray | None, stop: threading.Event | None = None
                    ) -> tuple[Plan, float, float]:
        """:meth:`solve` with the NLP ``entry`` from the warm start ``previous`` (shifted
        by a sample), changing nothing on the controller (the helper thread calls it);
        returns the plan and its model-evaluation and QP wall times (s)."""
        samples = max(int(samples), 1)
        horizon = entry["horizon"]
        dts = np.where(np.arange(horizon) < samples, self.sample, 0.0)
        active = (np.arange(horizon) < samples).astype(float)
        extra = np.zeros(self.n_param) if params is None else np.asarray(params, float)
        limit_u = np.array([lim.max_moment for lim in self.limits])
        u_prev = np.clip(np.nan_to_num(np.asarray(u_prev, dtype=float)), -limit_u, limit_u)
        p = np.concatenate([x0, [*extra], [reference], dts])
        lo_g = np.concatenate([constraint.lower(size, samples, context or {})
                               for constraint, size in entry["blocks"]])
        B, R = entry["B"], entry["R"]
        hi_u = np.repeat(limit_u, horizon)
        rate = np.array([lim.max_rate * self.sample for lim in self.limits])
        du = np.repeat(rate, horizon)
        rate_offset = np.zeros(self.n_u * horizon)
        rate_offset[::horizon] = u_prev  # first increment is against the applied moment
        # effort residual E c (active samples only), see the module docstring
        weight = np.sqrt(self.effort_weight / samples)
        E = weight * (np.repeat(1.0 / self.moment_scale, horizon) *
                      np.tile(active, self.n_u))[:, None] * B
        c_prior = np.zeros(self.n_c) if prior is None else self.fit(prior)
        c_prior[self._fixed] = 0.0
        guess = self._shifted(previous) if previous is not None else c_prior
        guess[self._fixed] = 0.0
        start = time.perf_counter()
        result = self.solver.solve(
            entry, guess, p, lo_g, B, R, E, hi_u, du, rate_offset, c_prior, self._fixed,
            self._unbounded_rows(entry["n_g"], B.shape[0], R.shape[0]), stop=stop)
        c, ok, iterations, status = result.c, result.ok, result.iterations, result.status
        elapsed = 1e3 * (time.perf_counter() - start)
        if not np.all(np.isfinite(c)):
            c, ok, status = np.zeros(self.n_c), False, "non-finite plan"
        moments = (B @ c).reshape(self.n_u, horizon).T[:samples]
        moments = np.clip(moments, -limit_u, limit_u)  # the plant only sees bounded moments
        predicted = dict(zip(entry["names"],
                             (np.asarray(v).ravel() for v in entry["predicted"].call([c, p])),
                             strict=True))
        plan = Plan(c, moments, {k: (float(v[0]) if v.size == 1 else v)
                                 for k, v in predicted.items()},
                    ok, elapsed, iterations, status, result.violation)
        return plan, result.evaluation_s, result.qp_s

    def solve_end_time(self, x0: np.ndarray, candidates: list[int], reference: float,
                       u_prev: np.ndarray, output: str, tolerance: float,
                       params: np.ndarray | None = None, context: dict | None = None,
                       prior=None) -> tuple[Plan, int, float]:
        """A free phase end, by enumeration: solve with each remaining-sample count in
        ``candidates`` and keep the plan whose predicted end-point ``output`` is closest to
        ``reference``.

        The first candidate (the current end) is kept unless a converged plan for another
        end is closer by more than ``tolerance``; a plan that did not converge only wins
        when no candidate converged. Every candidate starts from the same warm start. When
        the current end's converged plan is within ``tolerance`` of the reference, the other
        candidates are not needed: none could win. With :attr:`concurrent_candidates`, the
        second candidate is solved on a helper thread while the first is
        (:mod:`pygait.control.speculative`); the plan kept, the solves counted and their
        results are those of the candidates in turn, bit for bit.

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

        def inputs(k: int) -> tuple[dict, np.ndarray | None]:
            # the NLP (built if need be) and the prior, on the calling thread
            return self._solver_for(candidates[k]), None if prior is None else prior(
                candidates[k])

        def candidate(k: int, entry: dict, nominal: np.ndarray | None,
                      stop: threading.Event | None = None):
            return self._solve_from(previous, entry, x0, candidates[k], reference, u_prev,
                                    params, context, nominal, stop)

        start, built = time.perf_counter(), self.stats.build_s
        speculative = stop = None
        if self.concurrent_candidates and len(candidates) > 1:
            stop = threading.Event()
            entry, nominal = inputs(1)
            speculative = helper_pool().submit(candidate, 1, helper_entry(entry), nominal,
                                               stop)
        # (plan, evaluation s, QP s, wall s or None) of each candidate solved
        try:
            solved = [(*candidate(0, *inputs(0)), None)]
            first = solved[0][0]
            if not (first.ok and abs(first.predicted[output] - reference) <= tolerance):
                # the others are needed: the main thread solves the third (and later) while
                # the helper finishes the second
                later = [(*candidate(k, *inputs(k)), None)
                         for k in range(1 if speculative is None else 2, len(candidates))]
                if speculative is not None:
                    waited = time.perf_counter()
                    result = speculative.result()
                    later.insert(0, (*result, time.perf_counter() - waited))
                solved += later
        finally:
            if stop is not None:
                stop.set()  # a speculative solve not needed ends at its next evaluation
        best = None
        for (plan, evaluation_s, qp_s, wall_s), samples in zip(solved, candidates,
                                                                 strict=False):
            self.stats.add(plan, evaluation_s, qp_s, wall_s=wall_s)
            miss = abs(plan.predicted[output] - reference)
            if best is None:
                best = (plan, samples, miss)
                continue
            closer = miss < best[2] - tolerance
            # a converged plan beats one that did not converge; otherwise the closer wins
            if (plan.ok and not best[0].ok) or (closer and (plan.ok or not best[0].ok)):
                best = (plan, samples, miss)
        # the solves' wall time, without building NLPs (counted as build time)
        total_ms = 1e3 * (time.perf_counter() - start - (self.stats.build_s - built))
        plan, samples, _ = best
        self._previous = plan.coefficients.copy()
        return plan, samples, total_ms

    def _fixed_rows(self, rows: int) -> np.ndarray:
        """Joint-major moment/rate rows that belong to unactuated joints."""
        horizon = rows // self.n_u
        return np.repeat(self._unactuated, horizon)

    def _unbounded_rows(self, n_g: int, n_moment: int, n_rate: int) -> np.ndarray:
        """The QP rows left unbounded: an unactuated joint (zero bound) is fixed through its
        coefficients' bounds, and its moment and rate rows would be redundant equalities
        (degenerate QPs)."""
        return np.concatenate([np.zeros(n_g, bool), self._fixed_rows(n_moment),
                               self._fixed_rows(n_rate)])

    def fit(self, moments: np.ndarray) -> np.ndarray:
        """Coefficients whose moments best fit ``moments`` ``(samples, n_u)``."""
        moments = np.asarray(moments, dtype=float)
        return np.concatenate([basis.fit(moments[:, j]) for j, basis in enumerate(self.bases)])
