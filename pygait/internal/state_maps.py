"""State maps between the plant's 9-DOF state and the internal models' states.

The MPC is re-initialised from the measured plant state every sample, so these maps are
the MPC's view of the plant. Plant vectors ``q``, ``v`` are in Pinocchio order and always
read through :class:`~pygait.model.HumanModel` names; "stance/swing" and
"leading/trailing" are roles given per call, not sides.

Plant -> SSP (:func:`plant_to_ssp`)
    ``stance_ankle = -(pitch of the stance ankle -> hip line, relative to its standing
    direction)``: the straight model leg is laid along the measured ankle-hip line, which
    puts the HAT point mass on the measured hip direction (a bent stance knee shortens the
    real line; the model's is the straight-leg length). ``swing_hip = pelvis_tilt +
    hip_flexion_swing`` (the swing thigh's absolute pitch, exact), ``swing_knee``,
    ``swing_ankle`` as measured. Rates by differentiating the same expressions
    (``velocity="geometric"``), or, with ``velocity="com"`` (the walker's choice), the same
    but for the stance-ankle rate, chosen so that the model's horizontal COM velocity is
    the measured one.
SSP -> plant (:func:`ssp_to_plant`)
    The plant pose the model stands for: HAT upright (``pelvis_tilt = 0``), stance knee
    straight, stance foot flat (``ankle = stance_ankle``, ``hip = -stance_ankle``), swing leg
    as in the model, pelvis placed so that the stance ankle is at ``anchor``. Plant -> SSP
    of that state returns the SSP state exactly.
Plant -> DSP (:func:`plant_to_dsp`)
    The four coordinates from the measured angles (``trail_ankle = -(trailing shank pitch)``,
    ``hip = hip_lead - hip_trail``), ``p`` = measured leading-ankle position relative to the
    trailing ankle (so the loop closes exactly: the plant has the same segment geometry).
    The measured velocity generally moves the ankles (at the heel-strike event the leading
    ankle still moves forward at ~0.8 m/s in subject01; the trailing foot rolls over its
    toes), so it cannot satisfy the model's ``J v = 0``. ``velocity="com"`` (default)
    chooses the chain velocity that satisfies ``J v = 0`` *and* has the measured
    whole-body COM velocity (x, z) -- the quantity the DSP MPC controls; ``"energy"``
    projects in the kinetic-energy metric (the velocity a perfectly plastic impact at the
    ankle would leave: it loses most of the forward momentum at heel strike); ``"raw"``
    keeps the measured coordinate rates. A contact model's free trailing toe
    (``trailing_foot="contact"``) adds two leading slider coordinates, zero at the plant's
    toe and with its measured velocity, which the ``"com"`` correction leaves alone.
DSP -> plant (:func:`dsp_to_plant`)
    HAT upright, both feet flat, pelvis placed so that the trailing ankle is at ``anchor``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pygait.core.sides import LETTER, other_side
from pygait.internal.dsp import DSPModel
from pygait.internal.urdf_models import sagittal
from pygait.model import HumanModel

__all__ = ["InternalState", "plant_to_ssp", "ssp_to_plant", "plant_to_dsp", "dsp_to_plant"]


@dataclass(frozen=True)
class InternalState:
    """An internal model's state and where its origin is in the plant's world.

    Attributes
    ----------
    x : numpy.ndarray
        ``(8,)`` ``[coordinates; rates]`` of the internal model.
    anchor : numpy.ndarray
        ``(3,)`` world position of the model's origin (the stance / trailing ankle).
    p : numpy.ndarray or None
        DSP only: leading-ankle position (x, z) relative to the trailing ankle.
    """

    x: np.ndarray
    anchor: np.ndarray
    p: np.ndarray | None = None


def _frame_state(human: HumanModel, q: np.ndarray, v: np.ndarray, frames: list[str]
                 ) -> list[tuple[np.ndarray, np.ndarray]]:
    model, data = human.model, human.model.createData()
    pin.forwardKinematics(model, data, q, v)
    pin.updateFramePlacements(model, data)
    out = []
    for name in frames:
        fid = model.getFrameId(name)
        out.append((data.oMf[fid].translation.copy(),
                    pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear.copy()))
    return out


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def plant_to_ssp(human: HumanModel, q: np.ndarray, v: np.ndarray,
                 stance: str = "left", model=None, velocity: str = "geometric"
                 ) -> InternalState:
    """SSP state of a plant state with ``stance`` (``"right"``/``"left"``) as stance leg.

    Parameters
    ----------
    human
        The plant model.
    q, v
        Plant state, Pinocchio order.
    stance
        The stance side.
    model
        The SSP model; needed for ``stance_foot="pivot"`` models (five coordinates,
        origin at the stance toe) and for ``velocity="com"``.
    velocity
        ``"geometric"``: every rate by differentiating the coordinate map. ``"com"``: the
        swing-leg (and heel-rise) rates as measured, the stance-ankle rate chosen so that
        the model's horizontal COM velocity is the measured one. The plant's stance knee
        flexes and its HAT pitches, so the geometric rate of the ankle-hip line moves with
        them, sample by sample, and the model's COM velocity jitters by several cm/s
        around the plant's (docs/mpc.md).

    Returns
    -------
    InternalState
        ``x`` in :data:`~pygait.internal.ssp.SSP_COORDINATES` order (+ rates; a pivot
        model's ``heel_rise`` first) and the model origin's world position as ``anchor``
        (the stance ankle, or the stance toe point for a pivot model).
    """
    st, sw = LETTER[stance], LETTER[other_side(stance)]
    pivot = model is not None and getattr(model, "stance_foot", "") == "pivot"
    frames = [f"foot_{st}", f"thigh_{st}"] + ([f"toe_{st}"] if pivot else [])
    states = _frame_state(human, q, v, frames)
    (ankle, dankle), (hip, dhip) = states[0], states[1]
    s = human.subject
    r = -(sagittal(s.knee_offset) + sagittal(s.ankle_offset))  # standing ankle -> hip
    d, dd = hip - ankle, dhip - dankle
    pitch = math.atan2(d[2], d[0]) - math.atan2(r[2], r[0])
    dpitch = (d[0] * dd[2] - d[2] * dd[0]) / (d[0] ** 2 + d[2] ** 2)
    i = human.index
    swing = [q[i("pelvis_tilt")] + q[i(f"hip_flexion_{sw}")], q[i(f"knee_angle_{sw}")],
             q[i(f"ankle_angle_{sw}")]]
    dswing = [v[i("pelvis_tilt")] + v[i(f"hip_flexion_{sw}")], v[i(f"knee_angle_{sw}")],
              v[i(f"ankle_angle_{sw}")]]
    if velocity not in ("geometric", "com"):
        raise ValueError(f"velocity must be 'geometric' or 'com', got {velocity!r}")
    if velocity == "com" and model is None:
        raise ValueError("velocity='com' needs the SSP model")
    if not pivot:
        x = np.array([-_wrap(pitch), *swing, -dpitch, *dswing])
        return InternalState(_match_com(human, q, v, model, x) if velocity == "com" else x,
                             ankle)
    # foot rotation about +y (heel up) = -(shank pitch) - ankle angle; the leg line's
    # rotation is heel_rise + stance_ankle
    shank = q[i("pelvis_tilt")] + q[i(f"hip_flexion_{st}")] - q[i(f"knee_angle_{st}")]
    dshank = v[i("pelvis_tilt")] + v[i(f"hip_flexion_{st}")] - v[i(f"knee_angle_{st}")]
    heel = -shank - q[i(f"ankle_angle_{st}")]
    dheel = -dshank - v[i(f"ankle_angle_{st}")]
    x = np.array([heel, -_wrap(pitch) - heel, *swing, dheel, -dpitch - dheel, *dswing])
    return InternalState(_match_com(human, q, v, model, x) if velocity == "com" else x,
                         states[2][0])


def _match_com(human: HumanModel, q: np.ndarray, v: np.ndarray, model, x: np.ndarray
               ) -> np.ndarray:
    """``x`` with the stance-ankle rate that gives the measured horizontal COM velocity."""
    n = model.nq
    ankle = n - 4  # the stance-ankle coordinate (after a pivot model's heel rise)
    jac = np.array(model.com_jacobian(x[:n]))
    measured = float(human.com(q, v)[1][0])
    out = x.copy()
    out[n + ankle] += (measured - float(jac[0] @ x[n:])) / jac[0, ankle]
    return out


def _place(human: HumanModel, angles: dict[str, float], rates: dict[str, float],
           frame: str, anchor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Plant (q, v) with the given joint angles/rates, HAT upright, ``frame`` at ``anchor``
    and at rest (the pelvis translation absorbs the frame's position and velocity)."""
    zeros = dict.fromkeys(("pelvis_tx", "pelvis_ty", "pelvis_tilt"), 0.0)
    q = human.from_coordinates({**zeros, **angles})
    v = human.from_coordinates({**zeros, **rates})
    [(p, dp)] = _frame_state(human, q, v, [frame])
    # with the tilt fixed, the base translation moves every frame rigidly
    q[human.index("pelvis_tx")] = anchor[0] - p[0]
    q[human.index("pelvis_ty")] = anchor[2] - p[2]
    v[human.index("pelvis_tx")] = -dp[0]
    v[human.index("pelvis_ty")] = -dp[2]
    return q, v


def ssp_to_plant(human: HumanModel, x: np.ndarray, stance: str = "left",
                 anchor: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Plant state (Pinocchio order) that an SSP state stands for (see module docstring)."""
    st, sw = LETTER[stance], LETTER[other_side(stance)]
    x = np.asarray(x, float)
    a, hip, knee, ankle = x[:4]
    da, dhip, dknee, dankle = x[4:]
    angles = {f"ankle_angle_{st}": a, f"hip_flexion_{st}": -a, f"knee_angle_{st}": 0.0,
              f"hip_flexion_{sw}": hip, f"knee_angle_{sw}": knee, f"ankle_angle_{sw}": ankle}
    rates = {f"ankle_angle_{st}": da, f"hip_flexion_{st}": -da, f"knee_angle_{st}": 0.0,
             f"hip_flexion_{sw}": dhip, f"knee_angle_{sw}": dknee,
             f"ankle_angle_{sw}": dankle}
    anchor = np.zeros(3) if anchor is None else np.asarray(anchor, float)
    return _place(human, angles, rates, f"foot_{st}", anchor)


def plant_to_dsp(human: HumanModel, q: np.ndarray, v: np.ndarray, leading: str = "right",
                 model: DSPModel | None = None, velocity: str = "com") -> InternalState:
    """DSP state of a plant state with ``leading`` as the leading leg.

    Parameters
    ----------
    human
        The plant model.
    q, v
        Plant state, Pinocchio order.
    leading
        The leading side.
    model
        The DSP model, needed for ``velocity="com"`` or ``"energy"`` (without it the rates
        are the measured ones).
    velocity
        ``"com"``, ``"energy"`` or ``"raw"``: how the rates are made consistent with the
        loop (module docstring).

    Returns
    -------
    InternalState
        ``x`` in :data:`~pygait.internal.dsp.DSP_COORDINATES` order (+ rates), the trailing
        ankle's world position as ``anchor`` and the leading ankle's relative position ``p``.
    """
    ld, tr = LETTER[leading], LETTER[other_side(leading)]
    i = human.index
    trailing_foot = "flat" if model is None else model.trailing_foot
    leading_foot = "flat" if model is None else model.leading_foot
    toe_model = trailing_foot in ("toe", "contact")
    free_toe = trailing_foot == "contact"  # the toe's sliders lead the coordinates
    heel_model = leading_foot in ("heel", "contact")  # the leading ankle is a coordinate
    free_foot = leading_foot == "contact"  # no loop to close

    def get(vec: np.ndarray, name: str) -> float:
        return float(vec[i(name)])

    def coords(vec: np.ndarray) -> np.ndarray:
        shank = get(vec, "pelvis_tilt") + get(vec, f"hip_flexion_{tr}") - \
            get(vec, f"knee_angle_{tr}")
        rest = [get(vec, f"knee_angle_{tr}"),
                get(vec, f"hip_flexion_{ld}") - get(vec, f"hip_flexion_{tr}"),
                get(vec, f"knee_angle_{ld}")]
        if heel_model:  # the leading ankle is a coordinate of its own
            rest.append(get(vec, f"ankle_angle_{ld}"))
        if toe_model:
            # heel rise of the trailing foot = flat-foot ankle angle - actual ankle angle
            ankle = get(vec, f"ankle_angle_{tr}")
            return np.array([-shank - ankle, ankle, *rest])
        return np.array([-shank, *rest])

    origin = f"toe_{tr}" if toe_model else f"foot_{tr}"
    closure = f"heel_{ld}" if heel_model else f"foot_{ld}"
    (a_tr, da_tr), (a_ld, _) = _frame_state(human, q, v, [origin, closure])
    s, ds = coords(q), coords(v)
    if free_toe:  # the model's origin is the toe's position now; its velocity is measured
        s, ds = np.r_[0.0, 0.0, s], np.r_[da_tr[[0, 2]], ds]
    p = (a_ld - a_tr)[[0, 2]]
    if velocity not in ("com", "energy", "raw"):
        raise ValueError(f"velocity must be 'com', 'energy' or 'raw', got {velocity!r}")
    if model is not None and velocity != "raw":
        J = np.zeros((0, len(s))) if free_foot else np.array(model.constraint(s)[1])
        M = np.array(model.mass_matrix(s))
        if velocity == "energy" and J.shape[0]:
            # minimise (ds' - ds)^T M (ds' - ds) subject to J ds' = 0
            Minv_Jt = np.linalg.solve(M, J.T)
            ds = ds - Minv_Jt @ np.linalg.solve(J @ Minv_Jt, J @ ds)
        elif velocity == "com":
            # J ds' = 0 and J_com ds' = measured COM velocity; with more rates than
            # equations (toe pivot), the one closest to the measured rates (M-metric)
            vcom = human.com(q, v)[1][[0, 2]]
            A = np.vstack([J, np.array(model.com_jacobian(s))])
            b = np.r_[np.zeros(J.shape[0]), vcom]
            if A.shape[1] == A.shape[0]:
                ds = np.linalg.lstsq(A, b, rcond=None)[0]
            else:
                # a free toe keeps its measured velocity: the joints' rates take the
                # correction (the sliders, moving every mass, would take most of it, and a
                # sliding toe would meet the contact's stiff horizontal spring)
                k = slice(2, None) if free_toe else slice(None)
                A_k, M_k = A[:, k], M[k, k]
                Minv_At = np.linalg.solve(M_k, A_k.T)
                ds[k] += Minv_At @ np.linalg.lstsq(A_k @ Minv_At, b - A @ ds, rcond=None)[0]
    return InternalState(np.concatenate([s, ds]), a_tr, p)


def dsp_to_plant(human: HumanModel, x: np.ndarray, leading: str = "right",
                 anchor: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Plant state (Pinocchio order) that a DSP state stands for: HAT upright, feet flat."""
    ld, tr = LETTER[leading], LETTER[other_side(leading)]
    x = np.asarray(x, float)

    def angles(c: np.ndarray) -> dict[str, float]:
        hip_tr = -c[0] + c[1]  # trailing thigh pitch = shank pitch + knee
        hip_ld = hip_tr + c[2]
        shank_ld = hip_ld - c[3]
        return {f"ankle_angle_{tr}": c[0], f"knee_angle_{tr}": c[1],
                f"hip_flexion_{tr}": hip_tr, f"hip_flexion_{ld}": hip_ld,
                f"knee_angle_{ld}": c[3], f"ankle_angle_{ld}": -shank_ld}

    anchor = np.zeros(3) if anchor is None else np.asarray(anchor, float)
    return _place(human, angles(x[:4]), angles(x[4:]), f"foot_{tr}", anchor)
