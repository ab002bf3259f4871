"""State maps between the plant's 9-DOF state and the internal models' states.

The MPC is re-initialised from the measured plant state every sample, so these maps are
the MPC's view of the plant. Plant vectors ``q``, ``v`` are in Pinocchio order and always
read through :class:`~pygait.model.HumanModel` names; "stance/swing" and
"leading/trailing" are roles given per call, not sides.

Plant -> SSP (:func:`plant_to_ssp`)
    ``heel_rise`` = the stance foot's pitch (exact), origin at the stance toe point.
    ``stance_ankle`` = the rotation of the stance ankle -> hip line from its standing
    direction, minus the heel rise: the straight model leg is laid along the measured
    ankle-hip line, which puts the HAT point mass on the measured hip (a bent stance knee
    shortens the real line; the model's is the straight-leg length). ``swing_hip =
    pelvis_tilt + hip_flexion_swing`` (the swing thigh's absolute pitch, exact),
    ``swing_knee``, ``swing_ankle`` as measured. Rates: the heel rise's and the swing leg's
    as measured; the stance-ankle rate is the one that gives the model the measured
    horizontal COM velocity (the ankle-hip line moves with the plant's compliant stance
    knee and pitching HAT, so its own rate would make the model's COM velocity jitter
    around the plant's).
SSP -> plant (:func:`ssp_to_plant`)
    The plant pose the model stands for: HAT upright (``pelvis_tilt = 0``), stance knee
    straight, stance foot and leg as in the model, swing leg as in the model, pelvis placed
    so that the stance toe is at ``anchor`` and at rest. Plant -> SSP of that state returns
    the SSP state.
Plant -> DSP (:func:`plant_to_dsp`)
    The six coordinates from the measured angles (``trail_toe = -(trailing shank pitch) -
    trailing ankle angle``, ``hip = hip_lead - hip_trail``, the rest as measured), origin at
    the trailing toe point. Rates: the measured ones, corrected by the smallest change in
    the kinetic-energy metric that gives the model the measured whole-body COM velocity
    (x, z), the quantity the DSP MPC controls.
DSP -> plant (:func:`dsp_to_plant`)
    HAT upright, both legs as in the model, pelvis placed so that the trailing toe is at
    ``anchor`` and at rest. Plant -> DSP of that state returns the DSP state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pygait.core.sides import LETTER, other_side
from pygait.internal.dsp_contact import DSPContactModel
from pygait.internal.ssp import SSPModel
from pygait.internal.urdf_models import sagittal
from pygait.model import HumanModel

__all__ = ["InternalState", "plant_to_ssp", "ssp_to_plant", "plant_to_dsp", "dsp_to_plant"]


@dataclass(frozen=True)
class InternalState:
    """An internal model's state and where its origin is in the plant's world.

    Attributes
    ----------
    x : numpy.ndarray
        ``[coordinates; rates]`` of the internal model.
    anchor : numpy.ndarray
        ``(3,)`` world position of the model's origin (the stance / trailing toe point).
    """

    x: np.ndarray
    anchor: np.ndarray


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


def plant_to_ssp(human: HumanModel, q: np.ndarray, v: np.ndarray, stance: str,
                 model: SSPModel) -> InternalState:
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
        The SSP model (its COM Jacobian sets the stance-ankle rate).

    Returns
    -------
    InternalState
        ``x = (heel_rise, stance_ankle, swing_hip, swing_knee, swing_ankle)`` and their rates,
        and the stance toe point's world position as ``anchor``.
    """
    st, sw = LETTER[stance], LETTER[other_side(stance)]
    states = _frame_state(human, q, v, [f"foot_{st}", f"thigh_{st}", f"toe_{st}"])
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
    # foot rotation about +y (heel up) = -(shank pitch) - ankle angle; the leg line's
    # rotation is heel_rise + stance_ankle
    shank = q[i("pelvis_tilt")] + q[i(f"hip_flexion_{st}")] - q[i(f"knee_angle_{st}")]
    dshank = v[i("pelvis_tilt")] + v[i(f"hip_flexion_{st}")] - v[i(f"knee_angle_{st}")]
    heel = -shank - q[i(f"ankle_angle_{st}")]
    dheel = -dshank - v[i(f"ankle_angle_{st}")]
    x = np.array([heel, -_wrap(pitch) - heel, *swing, dheel, -dpitch - dheel, *dswing])
    return InternalState(_match_com(human, q, v, model, x), states[2][0])


def _match_com(human: HumanModel, q: np.ndarray, v: np.ndarray, model: SSPModel,
               x: np.ndarray) -> np.ndarray:
    """``x`` with the stance-ankle rate that gives the measured horizontal COM velocity."""
    n = model.nq
    ankle = 1  # the stance-ankle coordinate, after the heel rise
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

    def angles(c: np.ndarray) -> dict[str, float]:
        heel, ankle, hip, knee, swing_ankle = c
        # HAT upright, knee straight: the stance hip flexion is the shank's pitch, and the
        # foot's rotation (heel up) is -(shank pitch) - ankle
        return {f"ankle_angle_{st}": ankle, f"hip_flexion_{st}": -heel - ankle,
                f"knee_angle_{st}": 0.0, f"hip_flexion_{sw}": hip, f"knee_angle_{sw}": knee,
                f"ankle_angle_{sw}": swing_ankle}

    anchor = np.zeros(3) if anchor is None else np.asarray(anchor, float)
    return _place(human, angles(x[:5]), angles(x[5:]), f"toe_{st}", anchor)


def plant_to_dsp(human: HumanModel, q: np.ndarray, v: np.ndarray, leading: str,
                 model: DSPContactModel) -> InternalState:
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
        The DSP model (its mass matrix and COM Jacobian correct the rates).

    Returns
    -------
    InternalState
        ``x`` in :data:`~pygait.internal.urdf_models.DSP_JOINTS` order (+ rates) and the
        trailing toe point's world position as ``anchor``.
    """
    ld, tr = LETTER[leading], LETTER[other_side(leading)]
    i = human.index

    def get(vec: np.ndarray, name: str) -> float:
        return float(vec[i(name)])

    def coords(vec: np.ndarray) -> np.ndarray:
        shank = get(vec, "pelvis_tilt") + get(vec, f"hip_flexion_{tr}") - \
            get(vec, f"knee_angle_{tr}")
        rest = [get(vec, f"knee_angle_{tr}"),
                get(vec, f"hip_flexion_{ld}") - get(vec, f"hip_flexion_{tr}"),
                get(vec, f"knee_angle_{ld}"), get(vec, f"ankle_angle_{ld}")]
        # heel rise of the trailing foot = flat-foot ankle angle - actual ankle angle
        ankle = get(vec, f"ankle_angle_{tr}")
        return np.array([-shank - ankle, ankle, *rest])

    [(origin, _)] = _frame_state(human, q, v, [f"toe_{tr}"])
    s, ds = coords(q), coords(v)
    # J_com ds' = measured COM velocity, with more rates than equations: the rates closest
    # to the measured ones in the M-metric
    M = np.array(model.mass_matrix(s))
    vcom = human.com(q, v)[1][[0, 2]]
    A = np.array(model.com_jacobian(s))
    Minv_At = np.linalg.solve(M, A.T)
    ds += Minv_At @ np.linalg.lstsq(A @ Minv_At, vcom - A @ ds, rcond=None)[0]
    return InternalState(np.concatenate([s, ds]), origin)


def dsp_to_plant(human: HumanModel, x: np.ndarray, leading: str = "right",
                 anchor: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Plant state (Pinocchio order) that a DSP state stands for (see module docstring)."""
    ld, tr = LETTER[leading], LETTER[other_side(leading)]
    x = np.asarray(x, float)

    def angles(c: np.ndarray) -> dict[str, float]:
        toe, ankle_tr, knee_tr, hip, knee_ld, ankle_ld = c
        hip_tr = -toe - ankle_tr + knee_tr  # trailing thigh pitch = shank pitch + knee
        return {f"ankle_angle_{tr}": ankle_tr, f"knee_angle_{tr}": knee_tr,
                f"hip_flexion_{tr}": hip_tr, f"hip_flexion_{ld}": hip_tr + hip,
                f"knee_angle_{ld}": knee_ld, f"ankle_angle_{ld}": ankle_ld}

    anchor = np.zeros(3) if anchor is None else np.asarray(anchor, float)
    return _place(human, angles(x[:6]), angles(x[6:]), f"toe_{tr}", anchor)
