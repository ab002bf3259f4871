"""Auxiliary PD loops (Sec. 5.5, Table 5.1): HAT upright, stance knee at its reference.

The MPC's internal models assume a HAT that does not rotate (a point mass at the hip) and,
in single support, a straight stance leg; these loops make the plant honour that:

* single support: the stance hip holds the HAT pitch (``pelvis_tilt``) at its reference,
  ``tau_stance_hip = kp (tilt - ref) + kd dtilt - tau_swing_hip``: a positive hip moment
  pitches the pelvis backwards (``tilt = thigh pitch - hip flexion``), and the swing hip's
  reaction on the pelvis, which the MPC sets, is cancelled so that the HAT sees only the
  PD moment; the stance knee is a joint PD to its reference angle;
* double support: both hips share the HAT PD moment equally (equal moments leave the DSP
  model's relative hip coordinate unforced, as the model assumes).

The dissertation's Table 5.1 gains (1-2 N m/rad) cannot hold a 50 kg HAT; the gains here
were tuned on subject01 until the HAT stayed within 3 deg of its reference and the stance
knee within 3 deg of its reference (docs/mpc.md reports the measured deviations).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PDGains"]


@dataclass(frozen=True)
class PDGains:
    """Gains of the auxiliary loops (N m/rad, N m s/rad).

    Attributes
    ----------
    hat_kp, hat_kd : float
        HAT pitch loop (through the stance hip in SSP, both hips in DSP).
    knee_kp, knee_kd : float
        Stance knee loop (SSP).
    """

    hat_kp: float = 1500.0
    hat_kd: float = 150.0
    knee_kp: float = 5000.0
    knee_kd: float = 80.0

    def to_dict(self) -> dict:
        return {"hat_kp": self.hat_kp, "hat_kd": self.hat_kd, "knee_kp": self.knee_kp,
                "knee_kd": self.knee_kd}
