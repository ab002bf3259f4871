"""A walk's initial plant state: measured at a trial's first single support, an embedded
gait's posture placed on the ground, or quiet standing (:func:`standing_state`).

Both put the plant's ground where the contact model carries the body: :func:`floor_offset`
shifts a measured pose so that its loaded feet's springs carry the measured vertical force.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import fsolve

from pygait.core.coordinates import COORDINATES
from pygait.core.errors import DataError, SubjectError
from pygait.core.gravity import GRAVITY
from pygait.core.sides import LETTER, other_side
from pygait.data.trial import Trial
from pygait.model import FOOT_POINTS, HumanModel, foot_points
from pygait.plant.parameters import PlantParameters

__all__ = ["floor_offset", "initial_state_from_trial", "initial_state_on_ground",
           "standing_state", "SWING_CLEARANCE"]

#: How far the swing foot of an initial posture clears the stance foot (m).
SWING_CLEARANCE = 0.005


def floor_offset(human: HumanModel, trial: Trial, q: np.ndarray, t: float,
                 params: PlantParameters) -> float:
    """Shift of ``pelvis_ty`` (m) that puts the measured floor at the plant's ``z = 0``.

    Parameters
    ----------
    human
        The plant model.
    trial
        The trial (its vertical GRF says which feet are in contact and how loaded).
    q
        Measured configuration at ``t``, Pinocchio order.
    t
        Time (s).
    params
        Plant parameters (the vertical contact stiffness sets the static penetration).

    Returns
    -------
    float
        ``d`` such that the contact springs of the loaded feet, with the pelvis lowered by
        ``-d``, carry the measured vertical force at ``t`` (damping ignored: static).
    """
    z = human.contact_positions(q)[:, 2]
    kz = params.contact_arrays()["kz"]
    loaded = []
    load = 0.0
    for side in ("right", "left"):
        g = trial.grf[side]
        fz = float(np.interp(t, g.time, g.force[:, 2]))
        if fz > trial.event_threshold:
            loaded.extend(FOOT_POINTS[side])
            load += fz
    if not loaded:
        raise DataError(f"{trial.name}: no foot is in contact at t = {t:g} s")
    return _static_offset(z[loaded], kz[loaded], load)


def initial_state_from_trial(trial: Trial, human: HumanModel, params: PlantParameters
                             ) -> tuple[np.ndarray, np.ndarray, float]:
    """Measured plant state (Pinocchio order) at the first single support's start.

    The pelvis height is shifted so that the contact model carries the measured load
    (:func:`pygait.sim.initial_state.floor_offset`). Returns ``(q, v, t_start)``.
    """
    ssp = next(p for p in trial.phases() if p.kind == "ssp")
    q, v = (human.from_coordinates(x) for x in trial.state_at(ssp.start))
    q[human.index("pelvis_ty")] += floor_offset(human, trial, q, ssp.start, params)
    return q, v, ssp.start


def _static_offset(z: np.ndarray, kz: np.ndarray, load: float) -> float:
    """The shift ``d`` of the points' heights at which their contact springs carry ``load``
    statically: ``sum_i kz_i max(0, -(z_i + d)) = load`` (bisection; the sum is piecewise
    linear and decreasing in ``d``)."""
    def carried(d: float) -> float:
        return float(np.sum(kz * np.maximum(0.0, -(z + d))))

    hi = -float(z.min())  # just touching: no force
    lo = hi - load / float(kz.min()) - 1e-3  # surely deep enough
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if carried(mid) > load:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def initial_state_on_ground(human: HumanModel, coordinates: dict, rates: dict,
                            params: PlantParameters, stance: str) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """A plant state with the given angles and rates, standing on its ``stance`` foot: the
    pelvis at the height at which the contact springs carry the body's weight statically
    (so the walk starts without a drop or a jump).

    A posture recorded on another body can put the swing foot's toe as low as the stance
    foot (a shorter or longer foot); its ankle is then dorsiflexed, in steps of 0.5 deg, until
    the toe clears the stance foot's lowest point by :data:`SWING_CLEARANCE`.
    """
    q = human.from_coordinates({name: coordinates.get(name, 0.0) for name in COORDINATES})
    v = human.from_coordinates({name: rates.get(name, 0.0) for name in COORDINATES})
    stance_points, swing_points = foot_points(stance), foot_points(other_side(stance))
    ankle = human.index(f"ankle_angle_{LETTER[other_side(stance)]}")
    for _ in range(60):
        z = human.contact_positions(q)[:, 2]
        if z[swing_points].min() >= z[stance_points].min() + SWING_CLEARANCE:
            break
        q[ankle] += np.radians(0.5)
    z = human.contact_positions(q)[:, 2]
    kz = params.contact_arrays()["kz"]
    q[human.index("pelvis_ty")] += _static_offset(z, kz, human.total_mass * GRAVITY)
    return q, v


def standing_state(human: HumanModel, params: PlantParameters, hat_tilt: float
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Quiet standing (Pinocchio order ``(q, v)``, ``v = 0``): both feet flat side by side,
    knees straight, the HAT at ``hat_tilt`` (``pelvis_tilt``, rad), the legs inclined so
    that the whole-body COM is above the middle of the feet (heel to toe point), and the
    pelvis at the height at which the contact springs carry the body's weight statically.

    Raises
    ------
    SubjectError
        No such posture within the joints' reach (a foot or a body that cannot balance).
    """
    q = human.standing_configuration()
    q[human.index("pelvis_tilt")] = hat_tilt
    hips = [human.index(f"hip_flexion_{s}") for s in ("r", "l")]
    ankles = [human.index(f"ankle_angle_{s}") for s in ("r", "l")]
    heel, toe = FOOT_POINTS["right"]

    def posed(angles: np.ndarray) -> np.ndarray:
        out = q.copy()
        out[hips], out[ankles] = angles[0], angles[1]
        return out

    def residual(angles: np.ndarray) -> list[float]:
        pose = posed(angles)
        points = human.contact_positions(pose)
        com = human.com(pose)[0]
        return [points[toe, 2] - points[heel, 2],
                com[0] - 0.5 * (points[toe, 0] + points[heel, 0])]

    angles, _, found, _ = fsolve(residual, np.zeros(2), xtol=1e-12, full_output=True)
    if found != 1 or np.max(np.abs(residual(angles))) > 1e-6 or \
            np.max(np.abs(angles)) > np.radians(30.0):
        raise SubjectError(f"{human.subject.name}: no standing posture with both feet flat "
                           f"and the COM above them")
    q = posed(angles)
    z = human.contact_positions(q)[:, 2]
    kz = params.contact_arrays()["kz"]
    q[human.index("pelvis_ty")] += _static_offset(z, kz, human.total_mass * GRAVITY)
    return q, np.zeros_like(q)
