"""Identification of the plant's passive parameters (Sec. 2.2, Eq. 2.6, Tables 2.1-2.2).

Problem
    Minimise Eq. 2.6, ``sum_j w_j sum_k (theta_jk - theta_rjk)^2``, over the six joint angles
    of one continuous open-loop run (:func:`pygait.analysis.openloop.simulate_openloop`,
    ``phase="both"``) through a single support and the double support that follows, with ONE
    parameter set for both phases; or (``phase="each"``) over the two phases each simulated
    from its own measured start, still with one set (the protocol of the dissertation's
    Table 2.4). Weights: ``w = 2`` for the stance leg's joints and ``w = 1`` for the swing
    leg's (the dissertation weights the stance side higher without giving numbers). Samples
    are the 120 Hz evaluation grid of the open-loop run.

Design variables (20, or 14 with a load-independent impedance)
    Joint spring and damper of hip, knee, ankle (one value per joint for both legs, as
    :class:`~pygait.plant.parameters.PlantParameters`), and vertical/horizontal spring and
    damper of the heel and, separately, of the toe (Sec. 2.3 suggests a softer forefoot).
    With a load-dependent impedance (``unloaded``, the default of ``pygait identify``) the
    joint values are those of a loaded leg, and six more variables give the spring and
    damper of an unloaded leg; the plant blends them by the foot's vertical force, so one
    set serves stance and swing (Table 2.3's two roles) without switching.

Bounds (Table 2.2)
    Ankle, knee: 0-3 N m/deg and 0-3 N m/(deg/s); hip 0-5 and 0-5; GRF springs 0-130000 N/m,
    dampers 0-50000 N s/m. One bound is raised, for a stated reason: a vertical contact
    spring must carry half the body weight within 1 cm of sinking (35.6 kN/m for subject01).
    Without it the optimiser made the heel a pure damper (77 N/m, 50 000 N s/m), which fits
    0.6 s of open loop but sinks without end under a standing or walking load.

Scaling
    The values span five decades (Table 2.3: hip damper 5e-6 to ankle damper 2.2), so the
    optimiser works on ``x = log10(p / p_max)`` in ``[-4, 0]``: every variable is O(1) and a
    step means a relative change. The lower bound is therefore ``1e-4 p_max`` instead of 0
    (3e-4 N m/deg for a joint spring: nothing, physically; contact stiffness must be positive
    anyway).

Optimiser
    :func:`scipy.optimize.least_squares` (trust-region reflective, box bounds) on the residual
    vector ``sqrt(w_j) (theta_jk - theta_rjk)``: Eq. 2.6 is a sum of squares, so Gauss-Newton
    steps use its structure (14 variables need ~15 simulations per iteration for the
    forward-difference Jacobian, which can run on several processes), where Nelder-Mead or
    Powell would need hundreds of simulations to make the same progress. The difference step
    is 0.02 decades (5 %), large enough to see through the small non-smoothness the contact
    events put into the residuals.

Robustness
    A run that falls, blows up or exceeds its step budget yields finite residuals: the state is
    frozen where it stopped (so errors keep growing with the measurement) plus a penalty of
    1 rad per unsimulated sample and joint. Every simulation is counted; the best point seen is
    returned even if the budget stops the optimiser mid-iteration.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from pygait.analysis.openloop import OpenLoopResult, role_joint_indices, simulate_openloop
from pygait.core.gravity import GRAVITY
from pygait.data import Phase, Trial
from pygait.model import HumanModel
from pygait.plant.parameters import (
    DEG,
    ContactParameters,
    JointParameters,
    PlantParameters,
    table_2_3_load_dependent,
)

__all__ = ["VARIABLES", "UNLOADED_VARIABLES", "MAX_STATIC_SINK", "lower_bounds", "WEIGHTS",
           "IdentificationResult", "Identification", "identify", "to_vector", "from_vector",
           "variables", "load_dependent_start", "identify_staged"]

#: Eq. 2.6 weights per joint role.
WEIGHTS = {"stance": 2.0, "swing": 1.0}
#: Design variables: (name, upper bound in SI units). Table 2.2, converted from degrees.
VARIABLES: tuple[tuple[str, float], ...] = (
    ("hip.stiffness", 5.0 / DEG), ("hip.damping", 5.0 / DEG),
    ("knee.stiffness", 3.0 / DEG), ("knee.damping", 3.0 / DEG),
    ("ankle.stiffness", 3.0 / DEG), ("ankle.damping", 3.0 / DEG),
    ("heel.vertical_stiffness", 130000.0), ("heel.vertical_damping", 50000.0),
    ("heel.horizontal_stiffness", 130000.0), ("heel.horizontal_damping", 50000.0),
    ("toe.vertical_stiffness", 130000.0), ("toe.vertical_damping", 50000.0),
    ("toe.horizontal_stiffness", 130000.0), ("toe.horizontal_damping", 50000.0),
)
#: With a load-dependent impedance (the default of ``pygait identify``), six more: the
#: joints' spring and damper when the leg carries no load (same bounds).
UNLOADED_VARIABLES: tuple[tuple[str, float], ...] = tuple(
    (f"unloaded.{name}", upper) for name, upper in VARIABLES[:6])
X_LOWER = -4.0  # decades below the upper bound (see "Scaling")
DIFF_STEP = 0.02  # decades
FAIL_PENALTY = 1.0  # rad per unsimulated sample and joint


def variables(load_dependent: bool) -> tuple[tuple[str, float], ...]:
    """The design variables: :data:`VARIABLES`, plus :data:`UNLOADED_VARIABLES` for a
    load-dependent impedance."""
    return VARIABLES + UNLOADED_VARIABLES if load_dependent else VARIABLES


#: Deepest static sinking (m) of one contact point carrying half the body weight: the lower
#: bound of the vertical contact springs (see "Bounds").
MAX_STATIC_SINK = 0.01


def lower_bounds(load_dependent: bool, body_weight: float) -> np.ndarray:
    """Scaled lower bounds: :data:`X_LOWER`, except the vertical contact springs, which must
    carry half of ``body_weight`` (N) within :data:`MAX_STATIC_SINK`."""
    names = variables(load_dependent)
    lower = np.full(len(names), X_LOWER)
    kz_min = 0.5 * body_weight / MAX_STATIC_SINK
    for i, (name, upper) in enumerate(names):
        if name.endswith(".vertical_stiffness"):
            lower[i] = max(X_LOWER, min(0.0, math.log10(kz_min / upper)))
    return lower


def _upper(load_dependent: bool) -> np.ndarray:
    return np.array([u for _, u in variables(load_dependent)])


def _value(params: PlantParameters, name: str) -> float:
    parts = name.split(".")
    if parts[0] == "unloaded":
        return getattr(params.unloaded[parts[1]], parts[2])
    group, attr = parts
    obj = getattr(params, group) if group in ("heel", "toe") else params.joints[group]
    return getattr(obj, attr)


def to_vector(params: PlantParameters) -> np.ndarray:
    """Scaled design vector ``log10(p / p_max)`` of ``params`` (clipped into the bounds); 20
    entries for a load-dependent set, 14 otherwise."""
    names = variables(params.load_dependent)
    upper = _upper(params.load_dependent)
    p = np.maximum(np.array([_value(params, n) for n, _ in names], dtype=float),
                   upper * 10.0**X_LOWER)
    return np.clip(np.log10(p / upper), X_LOWER, 0.0)


def from_vector(x: np.ndarray, base: PlantParameters) -> PlantParameters:
    """Plant parameters from a scaled design vector (14 entries: load-independent joints; 20:
    load-dependent); other fields (equilibria, limits, friction, full load) from ``base``."""
    x = np.asarray(x, dtype=float)
    load_dependent = x.size == len(VARIABLES) + len(UNLOADED_VARIABLES)
    if not load_dependent and x.size != len(VARIABLES):
        raise ValueError(f"a design vector has {len(VARIABLES)} or "
                         f"{len(VARIABLES) + len(UNLOADED_VARIABLES)} entries, got {x.size}")
    p = _upper(load_dependent) * 10.0 ** np.clip(x, X_LOWER, 0.0)
    values = {name: float(v) for (name, _), v in zip(variables(load_dependent), p,
                                                       strict=True)}

    def joints_from(prefix: str) -> dict:
        return {j: JointParameters(stiffness=values[f"{prefix}{j}.stiffness"],
                                   damping=values[f"{prefix}{j}.damping"],
                                   equilibrium=base.joints[j].equilibrium)
                for j in ("hip", "knee", "ankle")}

    def contact(point: str, old: ContactParameters) -> ContactParameters:
        return ContactParameters(
            vertical_stiffness=values[f"{point}.vertical_stiffness"],
            vertical_damping=values[f"{point}.vertical_damping"],
            horizontal_stiffness=values[f"{point}.horizontal_stiffness"],
            horizontal_damping=values[f"{point}.horizontal_damping"],
            friction=old.friction)

    return replace(base, joints=joints_from(""),
                   unloaded=joints_from("unloaded.") if load_dependent else {},
                   heel=contact("heel", base.heel), toe=contact("toe", base.toe))


def load_dependent_start(params: PlantParameters) -> PlantParameters:
    """``params`` made load-dependent for identification: a load-independent set keeps its
    joint values as the loaded ones and takes Table 2.3's single-support *swing* values as
    the unloaded ones (the dissertation's swing leg); a load-dependent set is unchanged."""
    if params.load_dependent:
        return params
    swing = table_2_3_load_dependent("ssp").unloaded
    unloaded = {j: replace(swing[j], equilibrium=params.joints[j].equilibrium)
                for j in ("hip", "knee", "ankle")}
    return replace(params, unloaded=unloaded)


def table_units(params: PlantParameters) -> dict:
    """The identified values in the dissertation's units (N m/deg, N m/(deg/s), N/m, N s/m)."""
    out = {}
    for j in ("ankle", "knee", "hip"):
        jp = params.joints[j]
        out[j] = {"spring_nm_per_deg": jp.stiffness * DEG,
                  "damper_nm_per_deg_s": jp.damping * DEG}
    for j, jp in params.unloaded.items():
        out[f"unloaded_{j}"] = {"spring_nm_per_deg": jp.stiffness * DEG,
                                "damper_nm_per_deg_s": jp.damping * DEG}
    for point in ("heel", "toe"):
        c = getattr(params, point)
        out[point] = {"vertical_spring_n_per_m": c.vertical_stiffness,
                      "vertical_damper_n_s_per_m": c.vertical_damping,
                      "horizontal_spring_n_per_m": c.horizontal_stiffness,
                      "horizontal_damper_n_s_per_m": c.horizontal_damping}
    return out


class _BudgetSpentError(Exception):
    """The simulation budget is spent."""


class Identification:
    """Eq. 2.6 as a residual vector over the scaled design variables.

    Parameters
    ----------
    trial, human
        The trial and its subject's plant model.
    ssp, dsp
        The phases simulated (one continuous run).
    base
        Parameters not identified (joint equilibria, limits, friction) come from here.
    weights
        Eq. 2.6 weights per role (default :data:`WEIGHTS`).
    max_sims
        Simulation budget (``None``: unlimited).
    progress
        ``progress(message)`` called after each simulation batch (default: stderr).
    phase
        ``"both"`` (one continuous run, the default), ``"each"`` (each phase from its own
        measured start, one set for both: the protocol of the dissertation's Table 2.4) or
        ``"ssp"``/``"dsp"`` alone (the per-phase fallback).
    free
        Mask of the design variables identified (default: all); the Jacobian has a column
        for each of them, the others keep their values.
    """

    def __init__(self, trial: Trial, human: HumanModel, ssp: Phase, dsp: Phase,
                 base: PlantParameters, weights: dict | None = None,
                 max_sims: int | None = None,
                 progress: Callable[[str], None] | None = None,
                 phase: str = "both", free: np.ndarray | None = None) -> None:
        self.trial, self.human, self.ssp, self.dsp, self.base = trial, human, ssp, dsp, base
        self.phase = phase
        self.weights = dict(WEIGHTS if weights is None else weights)
        self.max_sims = max_sims
        self.progress = progress or (lambda msg: print(msg, file=sys.stderr, flush=True))
        self.sims = 0
        self.best_x: np.ndarray | None = None
        self.best_cost = math.inf
        self.history: list[float] = []
        self.free = free
        self.started = time.perf_counter()
        # which COORDINATES columns enter, with which weight, on which samples
        self._terms = []
        if phase not in ("both", "each", "ssp", "dsp"):
            raise ValueError(f"phase must be 'both', 'each', 'ssp' or 'dsp', got {phase!r}")
        for name, ph in (("ssp", ssp), ("dsp", dsp)):
            if phase not in ("both", "each", name):
                continue
            for key, j in role_joint_indices(ph, name).items():
                self._terms.append((name, j, self.weights[key.split("_")[0]]))

    # ------------------------------------------------------------------ one simulation
    def simulate(self, x: np.ndarray, record: bool = False) -> list[OpenLoopResult]:
        """Run the open loop at design vector ``x``: one run, or for ``phase="each"`` one
        run per phase, each from its own measured start."""
        params = from_vector(x, self.base)
        phases = ("ssp", "dsp") if self.phase == "each" else (self.phase,)
        return [simulate_openloop(self.trial, self.human, params, self.ssp, self.dsp, ph,
                                  record=record) for ph in phases]

    def residuals_of(self, results: OpenLoopResult | list[OpenLoopResult]) -> np.ndarray:
        """``sqrt(w_j) (theta_sim - theta_meas)`` (rad) over the phases, plus fall penalties."""
        if isinstance(results, OpenLoopResult):
            results = [results]
        parts = []
        for name, j, w in self._terms:
            result = next(r for r in results if name in r.phase_of)
            m = result.phase_of[name]
            parts.append(math.sqrt(w) * (result.simulated[m, j] - result.measured[m, j]))
        r = np.concatenate(parts)
        penalties = []
        for result in results:
            # share of the grid never simulated; the frozen state already gives large errors,
            # this makes falling earlier strictly worse
            done = _simulated_fraction(result) if result.failed else 1.0
            penalties.append(FAIL_PENALTY * math.sqrt(r.size) * (1.0 - done))
        r = np.append(r, penalties)
        return np.nan_to_num(r, nan=10.0, posinf=10.0, neginf=-10.0)

    def _count(self, n: int) -> None:
        if self.max_sims is not None and self.sims + n > self.max_sims:
            raise _BudgetSpentError
        self.sims += n

    def _note(self, x: np.ndarray, r: np.ndarray) -> float:
        cost = float(r @ r)
        if cost < self.best_cost:
            self.best_cost, self.best_x = cost, np.array(x, dtype=float)
        return cost

    def residuals(self, x: np.ndarray) -> np.ndarray:
        """Residual vector at ``x`` (one counted simulation)."""
        self._count(1)
        r = self.residuals_of(self.simulate(x))
        cost = self._note(x, r)
        self.history.append(cost)
        self.progress(f"identify: sim {self.sims:4d}  cost {cost:.5g}  best {self.best_cost:.5g}"
                      f"  ({time.perf_counter() - self.started:.0f} s)")
        return r

    def jacobian(self, x: np.ndarray, pool: ProcessPoolExecutor | None = None) -> np.ndarray:
        """Forward-difference Jacobian with respect to the free variables (one counted
        simulation each; see ``free``), inward at the bounds."""
        r0 = self.fun(x)
        steps = np.where(x + DIFF_STEP <= 0.0, DIFF_STEP, -DIFF_STEP)
        columns = np.arange(x.size) if self.free is None else np.flatnonzero(self.free)
        points = [x + steps[i] * np.eye(x.size)[i] for i in columns]
        self._count(len(points))
        if pool is None:
            rs = [self.residuals_of(self.simulate(p)) for p in points]
        else:
            rs = list(pool.map(_worker_residuals, points))
        for p, r in zip(points, rs, strict=True):
            self._note(p, r)
        # built column-major (the layout the packaged sets were identified with: the same
        # digits, since BLAS sums in layout order)
        J = np.array([(r - r0) / steps[i] for i, r in zip(columns, rs, strict=True)]).T
        self.progress(f"identify: jacobian at sim {self.sims:4d}  best {self.best_cost:.5g}"
                      f"  ({time.perf_counter() - self.started:.0f} s)")
        return J

    def fun(self, x: np.ndarray) -> np.ndarray:
        """Residuals, remembered (and reused) for a repeated point and its Jacobian."""
        if getattr(self, "_last_x", None) is not None and np.array_equal(self._last_x, x):
            return self._last_r
        r = self.residuals(x)
        self._last_x, self._last_r = np.array(x, dtype=float), r
        return r


def _simulated_fraction(result: OpenLoopResult) -> float:
    t = result.t
    return float((result.simulated_until - t[0]) / (t[-1] - t[0]))


# worker processes (fork) inherit the problem instead of pickling trial and model per call
_WORKER_PROBLEM: Identification | None = None


def _worker_residuals(x: np.ndarray) -> np.ndarray:
    assert _WORKER_PROBLEM is not None
    return _WORKER_PROBLEM.residuals_of(_WORKER_PROBLEM.simulate(x))


@dataclass
class IdentificationResult:
    """Outcome of :func:`identify`.

    Attributes
    ----------
    params
        Identified parameters (best point seen).
    start_params
        Starting parameters.
    cost_start, cost
        Eq. 2.6 (rad^2, weighted) at the start and at the result.
    simulations
        Plant simulations used.
    wall_time_s
        Wall time.
    message
        Optimiser's termination message.
    history
        Cost of every counted residual evaluation (not the Jacobian columns).
    """

    params: PlantParameters
    start_params: PlantParameters
    cost_start: float
    cost: float
    simulations: int
    wall_time_s: float
    message: str
    history: list


def identify(trial: Trial, human: HumanModel, ssp: Phase, dsp: Phase,
             start: PlantParameters, *, max_sims: int | None = 400, workers: int = 1,
             weights: dict | None = None,
             progress: Callable[[str], None] | None = None,
             phase: str = "both", fix_contact: bool = False) -> IdentificationResult:
    """Identify the passive parameters by least squares on Eq. 2.6 (see the module notes).

    Parameters
    ----------
    trial, human, ssp, dsp
        The measurement and the window (one continuous SSP + DSP run).
    start
        Starting point (e.g. :func:`~pygait.plant.parameters.table_2_3`).
    max_sims
        Budget of plant simulations (``None``: until the optimiser converges).
    workers
        Processes for the Jacobian's simulations (1: in this process).
    weights
        Eq. 2.6 weights per role.
    progress
        Progress callback (default: one line per simulation batch on stderr).
    phase
        ``"both"``: one set for one continuous SSP + DSP run; ``"each"``: one set, each
        phase from its own measured start (Table 2.4's protocol; one simulation counts both
        runs); ``"ssp"``/``"dsp"``: that phase alone (per-phase fallback).
    fix_contact
        Keep the heel and toe contact parameters of ``start`` and identify the joints only.

    Returns
    -------
    IdentificationResult
    """
    global _WORKER_PROBLEM
    wall = time.perf_counter()
    lower = lower_bounds(start.load_dependent, human.total_mass * GRAVITY)
    x_start = np.maximum(to_vector(start), lower)
    names = [name for name, _ in variables(start.load_dependent)]
    free = np.array([not (fix_contact and name.split(".")[0] in ("heel", "toe"))
                     for name in names])
    problem = Identification(trial, human, ssp, dsp, start, weights, max_sims, progress,
                             phase, free)

    def full(z: np.ndarray) -> np.ndarray:
        x = x_start.copy()
        x[free] = z
        return x

    x0 = x_start[free]
    pool = None
    if workers > 1:
        import multiprocessing as mp

        _WORKER_PROBLEM = problem
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork"))
    message = ""
    try:
        r0 = problem.fun(full(x0))
        cost_start = float(r0 @ r0)
        sol = least_squares(lambda z: problem.fun(full(z)), x0,
                            jac=lambda z: problem.jacobian(full(z), pool),
                            bounds=(lower[free], np.zeros(x0.size)),
                            method="trf", x_scale=1.0, xtol=1e-4, ftol=1e-4, gtol=1e-6,
                            max_nfev=10_000)
        message = sol.message
    except _BudgetSpentError:
        message = f"simulation budget of {max_sims} reached"
    finally:
        if pool is not None:
            pool.shutdown()
            _WORKER_PROBLEM = None
    best = problem.best_x if problem.best_x is not None else x_start
    return IdentificationResult(params=from_vector(best, start), start_params=start,
                                cost_start=cost_start, cost=problem.best_cost,
                                simulations=problem.sims,
                                wall_time_s=time.perf_counter() - wall, message=message,
                                history=problem.history)


__all__ += ["table_units"]


def identify_staged(trial: Trial, human: HumanModel, ssp: Phase, dsp: Phase,
                    start: PlantParameters, *, max_sims: int | None = 400, workers: int = 1,
                    weights: dict | None = None,
                    progress: Callable[[str], None] | None = None,
                    phase: str = "both") -> IdentificationResult:
    """:func:`identify` in two stages: the joints with the start's contact held, then every
    variable from there, within one simulation budget.

    From Table 2.3, identifying all 20 variables at once stopped in a local minimum after 90
    simulations (Eq. 2.6 cost 69.8 -> 29.4, swing knee 22.8 deg); the joints alone reach
    4.7 (docs/openloop.md). The second stage keeps the better of the two.
    """
    first = identify(trial, human, ssp, dsp, start, max_sims=max_sims, workers=workers,
                     weights=weights, progress=progress, phase=phase, fix_contact=True)
    remaining = None if max_sims is None else max_sims - first.simulations
    if remaining is not None and remaining < 2:
        return replace(first, message=f"joints: {first.message}; all: budget spent")
    second = identify(trial, human, ssp, dsp, first.params, max_sims=remaining,
                      workers=workers, weights=weights, progress=progress, phase=phase)
    best = second if second.cost < first.cost else first
    return IdentificationResult(params=best.params, start_params=start,
                                cost_start=first.cost_start, cost=best.cost,
                                simulations=first.simulations + second.simulations,
                                wall_time_s=first.wall_time_s + second.wall_time_s,
                                message=f"joints: {first.message}; all: {second.message}",
                                history=first.history + second.history)
