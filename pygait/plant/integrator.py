"""Time integration of the plant: fixed-step RK4 with exact contact events.

Why this integrator
-------------------
The penalty contact is stiff (vertical damping up to 1.7e4 N s/m on a foot of about 1 kg,
eigenvalues near -1e4 1/s) and *non-smooth*: at touch-down the vertical force jumps from 0 to
``Bz |dz|``. A fixed-step classical Runge-Kutta (RK4) at ``h = 1e-4 s`` is inside its stability
region for these eigenvalues (|h lambda| < 2.78) and fourth-order accurate between
events; the only non-smoothness that would spoil the order is the touch-down jump, which is
*located* (cubic Hermite interpolation of each point's height over the step, from the
heights and vertical velocities at both ends) and stepped to exactly, so the anchor ``x0``
is the touch-down position to round-off. Lift-off needs no location: with no adhesion the
vertical force reaches zero continuously. Coulomb sliding moves the anchor after each step
without changing the force (see :func:`pygait.plant.contact.slide_anchors`).
Implicit methods would allow longer steps but each step would need a mass-matrix
factorisation and contact Jacobian derivatives from Python; at ~30 us per ABA evaluation the
explicit scheme simulates one second of walking in about one second (``tools/bench_plant.py``).

The dynamics evaluation at the end of a step is reused as the first stage of the next one
(four evaluations per step), and it provides the end-of-step heights and velocities that the
event test needs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pygait.plant.dynamics import Evaluation, Plant

__all__ = ["PlantState", "Trajectory", "Simulator", "TorqueInput"]

_ROS2_GAMMA = 1.0 + 1.0 / np.sqrt(2.0)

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
    """Samples of a simulation (Pinocchio order for q, v; ACTUATED_JOINTS order for tau)."""

    t: list = field(default_factory=list)
    q: list = field(default_factory=list)
    v: list = field(default_factory=list)
    tau: list = field(default_factory=list)
    tau_passive: list = field(default_factory=list)
    grf: list = field(default_factory=list)  # per sample 4 x 2 (fx, fz) per contact point
    points: list = field(default_factory=list)  # per sample 4 x 3 contact point positions

    def append(self, t: float, q, v, tau, ev: Evaluation) -> None:
        self.t.append(t)
        self.q.append(np.array(q))
        self.v.append(np.array(v))
        self.tau.append(np.array(tau))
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
        RK4 step, s (default 1e-4 s; the dissertation's Simulink model used 1e-5 s).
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
        ev = plant.evaluate(state.q, state.v, torque_fn(state.t, state.q, state.v),
                            state.anchors)
        next_record = state.t + record_every
        h = min(self._h, self.step)
        while t_end - state.t > 1e-12:
            h = min(h, t_end - state.t)
            q0, v0, t0 = state.q, state.v, state.t
            new_q, new_v, ev_end, err = self._ros2(q0, v0, t0, h, ev, torque_fn, state.anchors)
            if err > 1.0 and h > self.min_step:
                # reject: shrink (ROS2's embedded estimate is O(h^2))
                h = max(self.min_step, h * max(0.2, 0.9 / np.sqrt(err)))
                self.rejected += 1
                continue
            touching = (state.anchors != state.anchors) & (ev_end.points[:, 2] < 0.0)
            if touching.any() and plant.params.contact:
                theta = self._event_fraction(ev, ev_end, h, touching)
                h_event = theta * h
                if h_event > 1e-12:
                    new_q, new_v, ev_end, _ = self._ros2(q0, v0, t0, h_event, ev, torque_fn,
                                                         state.anchors)
                else:
                    h_event = 0.0
                    new_q, new_v, ev_end = q0, v0, ev
                # anchor every point that has reached the ground by the event time
                points = ev_end.points
                hit = (state.anchors != state.anchors) & (points[:, 2] <= 1e-9)
                anchors = state.anchors.copy()
                anchors[hit] = points[hit, 0]
                state = PlantState(t0 + h_event, new_q, new_v, anchors)
                ev = plant.evaluate(new_q, new_v, torque_fn(state.t, new_q, new_v), anchors)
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
                # grow the step after an accepted one
                h = min(self.step, h * min(2.0, 0.9 / np.sqrt(max(err, 1e-10))))
            self._h = h
            self.steps += 1
            if not (np.all(np.isfinite(state.q)) and np.all(np.isfinite(state.v))):
                raise FloatingPointError(f"plant state became non-finite at t={state.t:.6f} s")
            if record is not None and record_every and state.t >= next_record - 1e-12:
                record.append(state.t, state.q, state.v,
                              torque_fn(state.t, state.q, state.v), ev)
                next_record += record_every
        if record is not None and (not record.t or record.t[-1] < state.t - 1e-12):
            record.append(state.t, state.q, state.v, torque_fn(state.t, state.q, state.v), ev)
        return state

    def _ros2(self, q, v, t, h, ev1: Evaluation, torque_fn, anchors):
        """One ROS2 step (Verwer et al. 1999) of q' = v, v' = a, with its error norm."""
        plant = self.plant
        K, D = plant.stiff_terms(ev1, q, v, anchors)
        gains = getattr(torque_fn, "feedback_gains", None)
        if gains is not None:
            # joint feedback (PD) is as stiff as the passive elements: make it implicit too
            idx = plant.actuated
            K[idx, idx] += gains[0]
            D[idx, idx] += gains[1]
        M = plant.mass_matrix(q)
        gh = _ROS2_GAMMA * h
        # W = I - gamma h [[0, I], [-M^-1 K, -M^-1 D]], eliminated to a 9 x 9 system:
        # (M + gh D + gh^2 K) kv = M rv - gh K rq,  kq = rq + gh kv
        W_inv = np.linalg.inv(M + gh * D + (gh * gh) * K)
        k1v = W_inv @ (M @ ev1.a - gh * (K @ v))
        k1q = v + gh * k1v
        q2 = q + h * k1q
        v2 = v + h * k1v
        a2 = plant.evaluate(q2, v2, torque_fn(t + h, q2, v2), anchors).a
        rq = v2 - 2.0 * k1q
        rv = a2 - 2.0 * k1v
        k2v = W_inv @ (M @ rv - gh * (K @ rq))
        k2q = rq + gh * k2v
        new_q = q + h * (1.5 * k1q + 0.5 * k2q)
        new_v = v + h * (1.5 * k1v + 0.5 * k2v)
        ev_end = plant.evaluate(new_q, new_v, torque_fn(t + h, new_q, new_v), anchors)
        # embedded first-order solution y + h k1; the difference is filtered through W^-1
        # (Shampine's device for stiff problems: it removes the stiff components, which the
        # raw estimate overstates by orders of magnitude), then a scaled max norm
        eq = 0.5 * h * (k1q + k2q)
        ev = 0.5 * h * (k1v + k2v)
        ev = W_inv @ (M @ ev - gh * (K @ eq))
        eq = eq + gh * ev
        err_q = np.abs(eq) / (self.atol_q + self.rtol * np.abs(new_q))
        err_v = np.abs(ev) / (self.atol_v + self.rtol * np.abs(new_v))
        err = float(max(err_q.max(), err_v.max()))
        return new_q, new_v, ev_end, err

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
