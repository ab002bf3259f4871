"""The pieces an end-point MPC problem is made of: end-point terms and path constraints.

A phase's NLP (:class:`~pygait.control.mpc.EndPointMPC`) is a least-squares objective, the
rows of its end-point terms, and path constraints ``g >= lower``, one block per
constraint. Each is a small object with the same interface, built on the symbols of one
predicted horizon (:class:`Horizon`): a phase's problem is its list of them, so a new
objective or constraint is a new object, not a branch in the solver (as Crocoddyl composes
costs and OpenSim Moco composes goals).

* an **end-point term** (:class:`EndPointTerm`) has a ``value`` at the phase end, predicted
  by the NLP and reported; its residual is ``(value - reference) / scale``;
* a **path constraint** (:class:`PathConstraint`) has an ``expression`` (a column, one row
  per predicted sample or one at the end) and the numeric ``lower`` bounds of that block,
  which may depend on the measured state (``context``) and on the samples left.

The quantities several pieces share (the swing heel's path, the multipliers) are computed
once per horizon by the phase's controller (``Horizon.quantities``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as cs
import numpy as np

__all__ = ["Horizon", "EndPointTerm", "PathConstraint", "StepLengthAtLanding",
           "ComVelocityAtEnd", "SwingFootClearance", "TouchdownHeight", "TouchdownBand",
           "TouchdownSpeed", "StanceHeelRise", "SwingKneeRange", "SwingKneeAtTouchdown",
           "LeadingFootPushes",
           "TrailingHeelRise", "LeadingToeClear", "LeadingFootFlat", "LeadingKneeBound",
           "WeightAcceptance"]


@dataclass
class Horizon:
    """The symbols of one predicted horizon that the pieces of a problem are built on.

    Attributes
    ----------
    X : casadi.MX
        ``(n_state, samples)``: the model state after each sample (padded samples repeat
        the final state).
    U : casadi.MX
        ``(n_u, samples)``: the controlled moments of each sample.
    x0 : casadi.MX
        The measured state.
    params : casadi.MX
        The model's parameters (SSP: the plant's ground; DSP: ground and anchors).
    reference : casadi.MX
        The phase's end-point reference.
    samples : int
        The horizon's length.
    aux : list of casadi.MX
        The predictor's further outputs per sample (DSP: the leading foot's force).
    quantities : dict
        What the phase's controller computed once for the pieces to share.
    """

    X: cs.MX
    U: cs.MX
    x0: cs.MX
    params: cs.MX
    reference: cs.MX
    samples: int
    aux: list
    quantities: dict = field(default_factory=dict)

    def __getitem__(self, name: str):
        return self.quantities[name]


class EndPointTerm:
    """A least-squares end-point row: ``(value - reference) / scale``.

    ``name`` is the predicted output the NLP reports for it.
    """

    name = ""
    scale = 1.0

    def value(self, h: Horizon) -> cs.MX:
        """The predicted value at the phase end."""
        raise NotImplementedError

    def residual(self, h: Horizon) -> cs.MX:
        return (self.value(h) - h.reference) / self.scale


class PathConstraint:
    """A block of rows ``expression >= lower``."""

    name = ""

    def expression(self, h: Horizon) -> cs.MX:
        """The block's rows (a column)."""
        raise NotImplementedError

    def lower(self, size: int, active: int, context: dict) -> np.ndarray:
        """Numeric lower bounds of the block's ``size`` rows with ``active`` samples left
        (default: zero)."""
        return np.zeros(size)


# --------------------------------------------------------------------- single support
@dataclass(frozen=True)
class StepLengthAtLanding(EndPointTerm):
    """The step length where the swing heel meets the plant's ground (m, per cm).

    A heel that ends its plan ``h`` above the ground still travels ``h v_x / |v_z|`` before
    it lands; ``speed_floor`` (m/s) keeps a hovering heel (``v_z ~ 0``) from an infinite
    step. Eq. 5.5's ``f_sl`` is the step length at the plan's end, which lands long.
    """

    name = "step_length"
    scale = 0.01
    speed_floor: float = 0.1

    def value(self, h: Horizon) -> cs.MX:
        if "landing" not in h.quantities:
            h.quantities["landing"] = h["step_length_end"] + (
                h["heel_end"] - h.params[0]) * h["heel_vx"] / cs.sqrt(
                h["heel_vz"] ** 2 + self.speed_floor ** 2)
        return h["landing"]


@dataclass(frozen=True)
class SwingFootClearance(PathConstraint):
    """The swing heel or toe above the plant's ground at every predicted sample, by
    ``clearance`` (m) in mid swing.

    For the first ``relaxed_samples`` the bound is the measured height (the toe has just
    left the ground and may be a few mm below it); over the last ``approach_samples`` before
    touch-down it is the ground itself. The clearance is a margin for what the ground
    estimate misses (the stance heel rises through the phase).
    """

    point: str = "heel"
    clearance: float = 0.01
    relaxed_samples: int = 4
    approach_samples: int = 8

    @property
    def name(self) -> str:
        return f"swing_{self.point}"

    def expression(self, h: Horizon) -> cs.MX:
        return h[f"{self.point}_path"].T

    def lower(self, size: int, active: int, context: dict) -> np.ndarray:
        ground = context.get("ground", 0.0)
        start = context.get(f"{self.point}_height", 0.0)
        lo = np.full(size, ground)
        lo[self.relaxed_samples:max(active - self.approach_samples, 0)] = \
            ground + self.clearance
        lo[:self.relaxed_samples] = min(ground, start) - 1e-3
        return lo


@dataclass(frozen=True)
class TouchdownHeight(PathConstraint):
    """At the phase end the swing heel is on or above the plant's ground."""

    name = "touchdown"

    def expression(self, h: Horizon) -> cs.MX:
        return h["heel_end"]

    def lower(self, size, active, context):
        return np.full(1, context.get("ground", 0.0))


@dataclass(frozen=True)
class TouchdownBand(PathConstraint):
    """At the phase end the swing heel is at most ``band`` (m) above the plant's ground."""

    name = "touchdown_band"
    band: float

    def expression(self, h: Horizon) -> cs.MX:
        return -h["heel_end"]

    def lower(self, size, active, context):
        return np.full(1, -context.get("ground", 0.0) - self.band)


@dataclass(frozen=True)
class TouchdownSpeed(PathConstraint):
    """A soft landing: at touch-down the swing heel moves down at most ``vz_max`` and forward
    at most ``vx_max`` (m/s). The plant's heel pad is heavily damped (Table 2.3): a heel
    that arrives fast stops dead and takes the body's momentum with it."""

    name = "touchdown_speed"
    vx_max: float = 0.8
    vz_max: float = 0.3

    def expression(self, h: Horizon) -> cs.MX:
        return cs.vertcat(h["heel_vz"] + self.vz_max, self.vx_max - h["heel_vx"])


@dataclass(frozen=True)
class StanceHeelRise(PathConstraint):
    """The stance foot rolls over its toe but its heel stays out of the ground: the heel
    point's height through the stance toe at least ``min_height`` (m; the heel pad gives
    under the body, :attr:`~pygait.internal.ssp.SSPModel.heel_support_depth`)."""

    name = "stance_heel_rise"
    min_height: float

    def expression(self, h: Horizon) -> cs.MX:
        return h["stance_heel_path"].T

    def lower(self, size, active, context):
        return np.full(size, self.min_height)


@dataclass(frozen=True)
class SwingKneeRange(PathConstraint):
    """The swing knee does not hyperextend (its angle above ``min_angle``, rad)."""

    name = "swing_knee_range"
    min_angle: float = 0.0

    def expression(self, h: Horizon) -> cs.MX:
        return h["swing_knee_path"].T - self.min_angle


@dataclass(frozen=True)
class SwingKneeAtTouchdown(PathConstraint):
    """At touch-down the swing knee, the next stance knee, is flexed at most ``margin``
    (rad) more than the stance knee's posture reference (``context["knee_reference"]``,
    rad): the next single support's knee loop takes over a knee near its reference, and
    the double support between them starts with the leading leg extended to carry the
    body. Without it an effort-minimising swing lands on a knee bent by 35-40 deg, which
    the leading knee's moment bound cannot straighten under load."""

    name = "swing_knee_at_touchdown"
    margin: float = 0.17453292519943295

    def expression(self, h: Horizon) -> cs.MX:
        return -h["swing_knee_path"][-1]

    def lower(self, size, active, context):
        return np.full(1, -(context.get("knee_reference", 0.0) + self.margin))


# --------------------------------------------------------------------- double support
@dataclass(frozen=True)
class ComVelocityAtEnd(EndPointTerm):
    """The horizontal COM velocity at the phase end (m/s, per cm/s), Eq. 5.6."""

    name = "com_velocity"
    scale = 0.01

    def value(self, h: Horizon) -> cs.MX:
        return h["com_velocity_end"]


@dataclass(frozen=True)
class LeadingFootPushes(PathConstraint):
    """The ground only pushes on the leading foot (its vertical force >= 0 at every
    predicted sample, per 100 N)."""

    name = "leading_foot_pushes"

    def expression(self, h: Horizon) -> cs.MX:
        return h["lead_force"][1, :].T / 100.0


@dataclass(frozen=True)
class TrailingHeelRise(PathConstraint):
    """The trailing foot pivots about its toe and its heel stays out of the ground (rad)."""

    name = "trailing_heel_rise"
    min_angle: float = -0.02

    def expression(self, h: Horizon) -> cs.MX:
        return h.X[0, :].T

    def lower(self, size, active, context):
        return np.full(size, self.min_angle)


@dataclass(frozen=True)
class LeadingToeClear(PathConstraint):
    """The leading toe does not sink more than ``depth`` (m) into the plant's ground."""

    name = "leading_toe_clear"
    depth: float = 0.005

    def expression(self, h: Horizon) -> cs.MX:
        return h["lead_toe_path"].T

    def lower(self, size, active, context):
        return np.full(size, -self.depth)


@dataclass(frozen=True)
class LeadingFootFlat(PathConstraint):
    """At the phase end the leading toe is down (at most ``height`` m above the ground), so
    that the next single support starts on a flat stance foot."""

    name = "leading_foot_flat"
    height: float = 0.01

    def expression(self, h: Horizon) -> cs.MX:
        return self.height - h["lead_toe_path"][-1]


@dataclass(frozen=True)
class LeadingKneeBound(PathConstraint):
    """The leading knee's flexion stays below ``max_angle`` (rad) at every predicted sample:
    it is the next single support's stance knee, and the MPC would otherwise fold it."""

    name = "leading_knee_bound"
    max_angle: float = 0.6108652381980153

    def expression(self, h: Horizon) -> cs.MX:
        return self.max_angle - h["lead_knee_path"].T


@dataclass(frozen=True)
class WeightAcceptance(PathConstraint):
    """At the phase end (the last sample's start) the leading foot carries at least
    ``fraction`` of the body weight ``weight`` (N)."""

    name = "weight_acceptance"
    fraction: float = 0.5
    weight: float = 1.0

    def expression(self, h: Horizon) -> cs.MX:
        return h["lead_force"][1, -1] / self.weight - self.fraction


@dataclass(frozen=True)
class TrailingToePushes(PathConstraint):
    """The ground only pushes on the trailing toe: its vertical impulse over each predicted
    sample, from the COM's vertical momentum balance, ``m dv_z + (m g - F_lead,z) dt >= 0``
    (per 100 N over one MPC sample). The model pins the trailing toe, which could pull on
    the ground; a walking double support loads it anyway, a stop's braking would not.
    """

    name = "trailing_toe_pushes"

    def expression(self, h: Horizon) -> cs.MX:
        return h["trail_impulse_z"].T
