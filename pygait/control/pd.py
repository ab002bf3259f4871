"""The PD loops (Sec. 5.5, Table 5.1) and the plant's torque input over one MPC sample.

The MPC's internal models assume a HAT that does not rotate and, in single support, a
stance leg held as the model predicts it; these loops make the plant honour that:

* :class:`HatLoop`: the HAT pitch (``pelvis_tilt``) at its reference. In single support the
  stance hip carries it, ``tau = kp (tilt - ref) + kd dtilt - tau_swing_hip``: a positive hip
  moment pitches the pelvis backwards (``tilt = thigh pitch - hip flexion``), and the swing
  hip's reaction on the pelvis, which the MPC sets, is cancelled so that the HAT sees only
  the PD moment. In double support both hips share the PD moment equally (equal moments
  leave the DSP model's relative hip coordinate unforced, as the model assumes).
* :class:`StanceKneeLoop`: in single support the stance knee at its reference, a joint PD
  whose gains enter the plant integrator's implicit stage
  (:meth:`~pygait.plant.integrator.Simulator.advance`).

The dissertation's Table 5.1 gains (1-2 N m/rad) cannot hold a 50 kg HAT; docs/mpc.md gives
the gains used and the deviations they leave.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pygait.core.sides import LETTER, other_side
from pygait.model import ACTUATED_JOINTS, HumanModel

__all__ = ["HatLoop", "StanceKneeLoop", "SingleSupportTorque", "DoubleSupportTorque",
           "BalanceTorque", "LOOP_LIMIT"]

#: Bound of the moments the PD loops put on the hips and the stance knee, in units of the
#: subject's ``m g L`` (:class:`~pygait.control.scale.BodyScale`).
LOOP_LIMIT = 0.367


def _clip(value: float, limit: float) -> float:
    return min(limit, max(-limit, value))


@dataclass(frozen=True)
class HatLoop:
    """The HAT pitch loop: ``kp (tilt - reference) + kd dtilt`` (N m, on the pelvis through
    the hips; gains N m/rad, N m s/rad; reference rad)."""

    kp: float
    kd: float
    reference: float

    def moment(self, tilt: float, rate: float) -> float:
        return self.kp * (tilt - self.reference) + self.kd * rate


@dataclass(frozen=True)
class StanceKneeLoop:
    """The stance-knee loop: ``kp (target - q) - kd dq`` (N m; gains N m/rad, N m s/rad)."""

    kp: float
    kd: float

    def moment(self, target: float, angle: float, rate: float) -> float:
        return self.kp * (target - angle) - self.kd * rate


class SingleSupportTorque:
    """The plant's moments during one single-support sample: the MPC's moments held, the
    HAT loop on the stance hip and the knee loop on the stance knee live.

    Parameters
    ----------
    human
        The plant model (coordinate indices).
    stance
        The stance side.
    mpc
        The six actuated moments the MPC applies (ACTUATED_JOINTS order; zero where the
        loops act).
    hat, knee
        The loops.
    knee_target
        The stance knee's reference over the sample (rad).
    limit
        The loops' moment bound (N m).
    """

    def __init__(self, human: HumanModel, stance: str, mpc: np.ndarray, hat: HatLoop,
                 knee: StanceKneeLoop, knee_target: float, limit: float) -> None:
        st, sw = LETTER[stance], LETTER[other_side(stance)]
        self.base = mpc
        self.hat = hat
        self.knee = knee
        self.knee_target = knee_target
        self.limit = limit
        self.i_tilt = human.index("pelvis_tilt")
        self.i_knee = human.index(f"knee_angle_{st}")
        self.a_st_hip = ACTUATED_JOINTS.index(f"hip_flexion_{st}")
        self.a_sw_hip = ACTUATED_JOINTS.index(f"hip_flexion_{sw}")
        self.a_knee = ACTUATED_JOINTS.index(f"knee_angle_{st}")
        kp, kd = np.zeros(6), np.zeros(6)
        kp[self.a_knee], kd[self.a_knee] = knee.kp, knee.kd
        #: the knee loop's gains, for the integrator's implicit stage
        self.feedback_gains = (kp, kd)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        tau = self.base.copy()
        hat = self.hat.moment(q[self.i_tilt], v[self.i_tilt])
        tau[self.a_st_hip] = _clip(hat - tau[self.a_sw_hip], self.limit)
        i = self.i_knee
        tau[self.a_knee] = _clip(self.knee.moment(self.knee_target, q[i], v[i]), self.limit)
        return tau


class DoubleSupportTorque:
    """The plant's moments during one double-support sample: the MPC's moments held, the
    HAT loop shared by both hips live."""

    def __init__(self, human: HumanModel, mpc: np.ndarray, hat: HatLoop, limit: float) -> None:
        self.base = mpc
        self.hat = hat
        self.limit = limit
        self.i_tilt = human.index("pelvis_tilt")
        self.hips = [ACTUATED_JOINTS.index(f"hip_flexion_{s}") for s in ("r", "l")]
        #: no joint feedback: the HAT loop acts on the pelvis, not a joint angle
        self.feedback_gains = (np.zeros(6), np.zeros(6))

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        tau = self.base.copy()
        half = _clip(0.5 * self.hat.moment(q[self.i_tilt], v[self.i_tilt]), self.limit)
        tau[self.hips] = half
        return tau


class BalanceTorque(DoubleSupportTorque):
    """The plant's moments during one sample on two flat feet (the start's lean and the
    stop's standing, :class:`~pygait.control.phases.Start`,
    :class:`~pygait.control.phases.Stop`): a double support's moments (the given ones held,
    the HAT loop shared by both hips) with both knees held at their targets by a joint PD.

    Parameters
    ----------
    human
        The plant model (coordinate indices).
    base
        The six actuated moments (ACTUATED_JOINTS order): the ankles' are applied, the
        others replaced by the loops'.
    hat
        The HAT loop.
    knee_targets
        The right and left knee angles held (rad).
    kp, kd
        The knee PD's gains (N m/rad, N m s/rad).
    limit
        The loops' moment bound (N m).
    """

    def __init__(self, human: HumanModel, base: np.ndarray, hat: HatLoop,
                 knee_targets: np.ndarray, kp: float, kd: float, limit: float) -> None:
        super().__init__(human, base, hat, limit)
        self.knee_targets = np.asarray(knee_targets, dtype=float)
        self.kp, self.kd = kp, kd
        self.i_knees = [human.index(f"knee_angle_{s}") for s in ("r", "l")]
        self.a_knees = [ACTUATED_JOINTS.index(f"knee_angle_{s}") for s in ("r", "l")]
        gains_p, gains_d = np.zeros(6), np.zeros(6)
        gains_p[self.a_knees], gains_d[self.a_knees] = kp, kd
        #: the knee PD's gains, for the integrator's implicit stage
        self.feedback_gains = (gains_p, gains_d)

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        tau = super().__call__(t, q, v)
        knees = self.kp * (self.knee_targets - q[self.i_knees]) - self.kd * v[self.i_knees]
        tau[self.a_knees] = np.clip(knees, -self.limit, self.limit)
        return tau
