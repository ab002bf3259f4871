"""Time integration of the plant: adaptive Rosenbrock-W method with located touch-downs.

Why this integrator
-------------------
The penalty contact and the passive joints are stiff (Table 2.3 puts 1.7e4 N s/m of vertical
damping on each heel and toe point: eigenvalues near -2e4 1/s, and PD loops add more), so an
explicit method would be held to steps near 1e-4 s by stability alone. The method is RA34PW2
(Rang & Angermann 2005): a four-stage, third-order, L-stable Rosenbrock-W method with an
embedded second-order solution. It is linearly implicit: every stage solves with
``W = M + gamma h D + (gamma h)^2 K`` (the second-order system eliminated to 9 x 9), where
``K`` and ``D`` hold only the stiff terms (:meth:`Plant.stiff_terms
<pygait.plant.dynamics.Plant.stiff_terms>`: the pushed contact points' springs/dampers, with
the friction force ``mu Fz`` of a sliding point, which follows the vertical damper; the joint
springs/dampers with their range-of-motion stiffening; a torque input's declared
``feedback_gains``). A W-method keeps its order for *any* such matrix, so this cheap,
approximate Jacobian (no gravity, Coriolis or geometric terms, no time derivative of the
torque input) changes error constants, not the order. One ``W`` is inverted per step; a step
evaluates the dynamics at three stages and at its end (reused as the next step's first stage).

The step size follows the embedded error estimate, filtered through ``W^-1`` (Shampine's
device: it damps the stiff components, which the raw difference of the two solutions
overstates), in a mixed max norm (``tolerance`` absolute for q, ``100 tolerance`` for v,
``tolerance`` relative). The error is O(h^3), so the step scales with ``err^(-1/3)``; it at
most doubles per step and never exceeds ``step``.

Against ROS2 (two stages, second order, first-order embedded solution): on open-loop
walking with Table 2.3 contact, ROS2's O(h^2) estimate held the step near 3e-5 s through
smooth stance phases, and that error was real (it matched a fine reference step by step); the
force switch was crossed inside a step only a handful of times per second. The third-order
pair, with the friction coupling in ``D``, takes about 20x fewer steps there and is more
accurate at the same tolerance (measurements: ``docs/plant.md``).

Touch-down is *located*: when a free point ends a step below ground, the crossing is found by
bisection on the cubic Hermite interpolant of its height (heights and vertical velocities at
both ends) and the step is redone to exactly that time, so the anchor ``x0`` is the
touch-down position to integration accuracy (or, for a point that lands sliding, the
friction-limited anchor there, as the sliding law puts it at once in continuous time).
Lift-off needs no location: with no adhesion the vertical force reaches zero continuously, and
a point is released at the end of the step in which it is above ground and no longer pushed.
Coulomb sliding moves the anchor after each step without changing the force
(:func:`pygait.plant.contact.slide_anchors`). Kinks that are not located (a pushed point's
force reaching zero, stick/slip, the recorded moments' sample times) are crossed inside a
step; the error estimate sees their effect on q and v, but not that a point which stops
sliding inside a step keeps sliding to the step's end with its anchor held (an anchor error
of order h^2; it changed nothing measurable in the cases tried, see ``docs/plant.md``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pygait.plant.dynamics import Evaluation, Plant

__all__ = ["PlantState", "Trajectory", "Simulator", "TorqueInput"]



def _rosenbrock_coefficients(A, G, b, b_embedded):
    """Coefficients of a Rosenbrock method in the transformed variables ``u_i`` (Hairer &
    Wanner, Solving ODEs II, IV.7): ``(I / (gamma h) - J) u_i = f(t + alpha_i h, Y_i) +
    sum_j c_ij u_j / h`` with ``Y_i = y + sum_j a_ij u_j``, ``y1 = y + sum_i m_i u_i`` and the
    embedded solution's difference ``sum_i e_i u_i``."""
    A, G = np.asarray(A, float), np.asarray(G, float)
    G_inv = np.linalg.inv(G)
    a = np.tril(A @ G_inv, -1)
    c = -np.tril(G_inv, -1)
    m = np.asarray(b, float) @ G_inv
    e = m - np.asarray(b_embedded, float) @ G_inv
    return (float(G[0, 0]), a.tolist(), c.tolist(), m.tolist(), e.tolist(),
            A.sum(axis=1).tolist())


# RA34PW2 (Rang & Angermann 2005, BIT 45): A, Gamma, b, embedded b
_GAMMA, _A, _C, _M, _E, _ALPHA = _rosenbrock_coefficients(
    [[0.0, 0.0, 0.0, 0.0],
     [8.7173304301691801e-01, 0.0, 0.0, 0.0],
     [8.4457060015369423e-01, -1.1299064236484185e-01, 0.0, 0.0],
     [0.0, 0.0, 1.0, 0.0]],
    [[4.3586652150845900e-01, 0.0, 0.0, 0.0],
     [-8.7173304301691801e-01, 4.3586652150845900e-01, 0.0, 0.0],
     [-9.0338057013044082e-01, 5.4180672388095326e-02, 4.3586652150845900e-01, 0.0],
     [2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01,
      4.3586652150845900e-01]],
    [2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00,
     4.3586652150845900e-01],
    [3.7810903145819369e-01, -9.6042292212423178e-02, 5.0000000000000000e-01,
     2.1793326075422950e-01])
_STAGES = len(_M)
_A_ROWS = [np.array(row[:i]) for i, row in enumerate(_A)]
_C_ROWS = [np.array(row[:i]) for i, row in enumerate(_C)]
_M_ROW = np.array(_M)
_E_ROW = np.array(_E)
_ERROR_EXPONENT = 1.0 / 3.0  # the embedded solution is second order: error ~ h^3
_MAX_GROWTH = 2.0

TorqueInput = Callable[[float, np.ndarray, np.ndarray], np.ndarray] | np.ndarray


@dataclass
class PlantState:
    """Continuous state (t, q, v) and the discrete contact anchors of the plant."""

    t: float
    q: np.ndarray
    v: np.ndarray
    anchors: np.ndarray

    def copy(self) -> PlantState:
        return PlantState(self.t, self.q.copy(), self.v.copy(), self.anchors.copy())


@dataclass
class Trajectory:
    """Samples of a simulation (Pinocchio order for q, v; ACTUATED_JOINTS order for tau).

    ``tau`` holds the moments the joints produce, ``tau_passive`` the passive ones.
    """

    t: list = field(default_factory=list)
    q: list = field(default_factory=list)
    v: list = field(default_factory=list)
    tau: list = field(default_factory=list)
    tau_passive: list = field(default_factory=list)
    grf: list = field(default_factory=list)  # per sample 4 x 2 (fx, fz) per contact point
    points: list = field(default_factory=list)  # per sample 4 x 3 contact point positions

    def append(self, t: float, q, v, ev: Evaluation) -> None:
        self.t.append(t)
        self.q.append(np.array(q))
        self.v.append(np.array(v))
        self.tau.append(ev.tau_active.copy())
        self.tau_passive.append(ev.tau_passive.copy())
        self.grf.append(np.stack([ev.fx, ev.fz], axis=1))
        self.points.append(ev.points.copy())

    def arrays(self) -> dict[str, np.ndarray]:
        """The samples as numpy arrays."""
        return {k: np.asarray(getattr(self, k)) for k in
                ("t", "q", "v", "tau", "tau_passive", "grf", "points")}


class Simulator:
    """Integrates a :class:`Plant` forward in time.

    Parameters
    ----------
    plant
        The dynamics.
    step
        Largest step, s (default 1/1200 s). Touch-downs are detected at step ends, so this
        also bounds how long a point can be below ground unnoticed.
    tolerance
        Error tolerance per step: absolute for q (m, rad) and ``100 tolerance`` for v (m/s,
        rad/s), plus ``tolerance`` relative.
    min_step
        Smallest step, s; a step this short is accepted whatever its error estimate.
    """

    def __init__(self, plant: Plant, step: float = 1.0 / 1200.0, tolerance: float = 1e-6,
                 min_step: float = 1e-7) -> None:
        if not (step > 0 and np.isfinite(step)):
            raise ValueError(f"integration step must be positive, got {step}")
        if not (tolerance > 0 and np.isfinite(tolerance)):
            raise ValueError(f"integration tolerance must be positive, got {tolerance}")
        self.plant = plant
        self.step = float(step)
        self.min_step = float(min_step)
        self.rtol = float(tolerance)
        self.atol_q = float(tolerance)  # m, rad
        self.atol_v = float(tolerance) * 100.0  # m/s, rad/s
        self._h = self.step
        self.steps = 0
        self.rejected = 0
        self.events = 0

    def initial_state(self, q: np.ndarray, v: np.ndarray, t: float = 0.0) -> PlantState:
        """A state at (q, v) with anchors for the points that start below ground."""
        q = np.asarray(q, dtype=float).copy()
        v = np.asarray(v, dtype=float).copy()
        if q.shape != (9,) or v.shape != (9,) or not (np.all(np.isfinite(q)) and
                                                        np.all(np.isfinite(v))):
            raise ValueError("initial state must be two finite vectors of 9 values")
        return PlantState(float(t), q, v, self.plant.initial_anchors(q))

    def advance(self, state: PlantState, duration: float, torque: TorqueInput,
                record: Trajectory | None = None, record_every: float = 0.0) -> PlantState:
        """Integrate ``state`` forward by ``duration`` seconds under ``torque``.

        ``torque`` is either a constant array of six joint moments (held over the interval,
        as an MPC's zero-order hold) or a function ``torque(t, q, v)``. A function may carry
        ``feedback_gains = (kp, kd)`` (six each, N m/rad and N m s/rad, ACTUATED_JOINTS
        order): the stiffness and damping of its dependence on the joint angles and rates,
        which the implicit stage then includes (stiff PD loops stay stable).
        When ``record`` is given, a sample is appended at the first step end after every
        ``record_every`` seconds, and at the end. Returns the new state (the input is not
        modified).
        """
        state = state.copy()
        if isinstance(torque, np.ndarray) or not callable(torque):
            held = np.asarray(torque, dtype=float)
            if held.shape != (6,) or not np.all(np.isfinite(held)):
                raise ValueError(f"joint moments must be 6 finite values, got {held}")

            def torque_fn(t, q, v, _held=held):
                return _held
        else:
            torque_fn = torque
        t_end = state.t + duration
        plant = self.plant
        nv = plant.model.nv
        scale = np.concatenate((np.full(nv, self.atol_q), np.full(nv, self.atol_v)))
        ev = plant.evaluate(state.q, state.v, torque_fn(state.t, state.q, state.v),
                            state.anchors)
        next_record = state.t + record_every
        h_try = min(self._h, self.step)
        while t_end - state.t > 1e-12:
            h = min(h_try, t_end - state.t)
            q0, v0, t0 = state.q, state.v, state.t
            new_q, new_v, ev_end, err = self._rosenbrock(q0, v0, t0, h, ev, torque_fn,
                                                         state.anchors, scale)
            if err > 1.0 and h > self.min_step:
                # reject and shrink
                h_try = max(self.min_step, h * max(0.2, 0.9 * err ** -_ERROR_EXPONENT))
                self.rejected += 1
                continue
            touching = (state.anchors != state.anchors) & (ev_end.points[:, 2] < 0.0)
            if touching.any() and plant.params.contact:
                theta = self._event_fraction(ev, ev_end, h, touching)
                h_event = theta * h
                if h_event > 1e-12:
                    new_q, new_v, ev_end, _ = self._rosenbrock(q0, v0, t0, h_event, ev,
                                                               torque_fn, state.anchors, scale)
                else:
                    h_event = 0.0
                    new_q, new_v, ev_end = q0, v0, ev
                # anchor every point that has reached the ground by the event time
                points = ev_end.points
                hit = (state.anchors != state.anchors) & (points[:, 2] <= 1e-9)
                anchors = state.anchors.copy()
                anchors[hit] = points[hit, 0]
                ev = plant.evaluate(new_q, new_v, torque_fn(t0 + h_event, new_q, new_v), anchors)
                # a point that lands sliding has its anchor moved at once, as the sliding law
                # does in continuous time; moved only at the end of the next step, it lands
                # where the friction limit puts it then, which after a fast landing can be far
                # from where the point stopped sliding (2 cm with the identified toe contact,
                # Bx/Kx = 1.6 s, and only O(h) closer as the steps shrink)
                slid = plant.slide(ev, anchors)
                if slid is not anchors:
                    anchors = slid
                    ev = plant.evaluate(new_q, new_v, torque_fn(t0 + h_event, new_q, new_v),
                                        anchors)
                state = PlantState(t0 + h_event, new_q, new_v, anchors)
                self.events += 1
            else:
                anchors = state.anchors
                released = plant.released(ev_end, anchors)
                if released.any():
                    anchors = anchors.copy()
                    anchors[released] = np.nan
                anchors = plant.slide(ev_end, anchors)
                state = PlantState(t0 + h, new_q, new_v, anchors)
                ev = ev_end
                # grow the step after an accepted one (a step cut short to end the interval
                # keeps the proposal it was cut from)
                grown = h * min(_MAX_GROWTH, 0.9 * max(err, 1e-12) ** -_ERROR_EXPONENT)
                h_try = min(self.step, max(grown, h_try) if h < h_try else grown)
            self._h = h_try
            self.steps += 1
            if not (np.all(np.isfinite(state.q)) and np.all(np.isfinite(state.v))):
                raise FloatingPointError(f"plant state became non-finite at t={state.t:.6f} s")
            if record is not None and record_every and state.t >= next_record - 1e-12:
                record.append(state.t, state.q, state.v, ev)
                next_record += record_every
        if record is not None and (not record.t or record.t[-1] < state.t - 1e-12):
            record.append(state.t, state.q, state.v, ev)
        return state

    def _rosenbrock(self, q, v, t, h, ev1: Evaluation, torque_fn, anchors, scale):
        """One RA34PW2 step of q' = v, v' = a from (q, v) at t; returns the new q and v, the
        evaluation there and the scaled max norm of the filtered error estimate."""
        plant = self.plant
        K, D = plant.stiff_terms(ev1, q, v, anchors)
        gains = getattr(torque_fn, "feedback_gains", None)
        if gains is not None:
            # joint feedback (PD) is as stiff as the passive elements: make it implicit too
            idx = plant.actuated
            K[idx, idx] += gains[0]
            D[idx, idx] += gains[1]
        M = plant.mass_matrix(q)
        gh = _GAMMA * h
        # (I / (gamma h) - J) u = r with J = [[0, I], [-M^-1 K, -M^-1 D]], eliminated:
        # (M + gh D + gh^2 K) u_v = gh (M r_v - gh K r_q),  u_q = gh (r_q + u_v)
        W_inv = np.linalg.inv(M + gh * D + (gh * gh) * K)
        B = np.concatenate((-(gh * gh) * (W_inv @ K), gh * (W_inv @ M)), axis=1)  # u_v = B r
        nv = len(q)
        y = np.concatenate((q, v))
        U = np.empty((_STAGES, 2 * nv))
        r = np.concatenate((v, ev1.a))
        for i in range(_STAGES):
            if i:
                Y = y + _A_ROWS[i] @ U[:i]
                Yq, Yv = Y[:nv], Y[nv:]
                acc = plant.acceleration(Yq, Yv, torque_fn(t + _ALPHA[i] * h, Yq, Yv), anchors)
                r = np.concatenate((Yv, acc))
                r += (_C_ROWS[i] / h) @ U[:i]
            u = U[i]
            u_v = B @ r
            u[nv:] = u_v
            np.multiply(r[:nv] + u_v, gh, out=u[:nv])
        y1 = y + _M_ROW @ U
        err = _E_ROW @ U
        # filter the estimate through W^-1 (the same elimination as a stage)
        e_v = (B @ err) / gh
        err[:nv] += gh * e_v
        err[nv:] = e_v
        new_q, new_v = y1[:nv], y1[nv:]
        ev_end = plant.evaluate(new_q, new_v, torque_fn(t + h, new_q, new_v), anchors)
        err_norm = float(np.max(np.abs(err) / (scale + self.rtol * np.abs(y1))))
        return new_q, new_v, ev_end, err_norm

    @staticmethod
    def _event_fraction(ev0: Evaluation, ev1: Evaluation, h: float,
                        touching: np.ndarray) -> float:
        """Earliest fraction of the step at which a touching point reaches z = 0."""
        best = 1.0
        for i in np.flatnonzero(touching):
            z0, z1 = ev0.points[i, 2], ev1.points[i, 2]
            d0, d1 = ev0.point_velocities[i, 2] * h, ev1.point_velocities[i, 2] * h
            if z0 <= 0.0:
                return 0.0
            # cubic Hermite z(s), s in [0, 1]; bracketed root (z0 > 0 > z1) by bisection
            lo, hi = 0.0, 1.0
            for _ in range(50):
                s = 0.5 * (lo + hi)
                h00 = 2 * s**3 - 3 * s**2 + 1
                h10 = s**3 - 2 * s**2 + s
                h01 = -2 * s**3 + 3 * s**2
                h11 = s**3 - s**2
                z = h00 * z0 + h10 * d0 + h01 * z1 + h11 * d1
                if z > 0.0:
                    lo = s
                else:
                    hi = s
            best = min(best, hi)
        return best
