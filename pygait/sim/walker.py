"""The gait phase machine (Fig. 5.1): SSP -> DSP -> SSP of the other leg -> ...

:class:`Walker` closes the loop around the plant: every MPC sample (1/120 s) it measures the
plant state, maps it to the active phase's internal model (:mod:`pygait.internal.state_maps`),
re-solves that phase's end-point MPC (:mod:`pygait.control.ssp_mpc`,
:mod:`pygait.control.dsp_mpc`), applies the first sample of the plan together with the PD
loops (:mod:`pygait.control.pd`) for one sample, and watches for the phase's end:

* single support ends when a swing-foot point touches the ground in the plant (a touch-down
  event of the plant's integrator) in the second half of the planned phase, or fails
  ("infeasible") if no touch-down happens within ``overrun`` x the planned duration;
  the achieved step length is the heel-to-heel distance at that moment (DESIGN.md). The
  SSP MPC's plan ends at the planned duration (``WalkSettings.ssp_end = "planned"``) or
  where it chooses (``"free"``), and its heel lands on the plant's ground
  (``ssp_ground = "plant"``);
* double support ends when its MPC chooses (``WalkSettings.dsp_end = "free"``, within
  ``dsp_end_range`` x the planned duration) or after its planned duration (``"planned"``);
  the achieved COM velocity is the plant's horizontal whole-body COM velocity at its end.

Roles swap after each double support (the leading leg becomes the stance leg). A fall (the
pelvis below ``fall_height`` x its standing height, a knee or hip on the ground, or a
non-finite plant state) ends the walk with status ``"fell"``.

Each phase's sample loop is an object of :mod:`pygait.control.phases`
(:class:`~pygait.control.phases.SingleSupport`, :class:`~pygait.control.phases.DoubleSupport`,
each ``run(walk)`` on the :class:`~pygait.control.phases.WalkRun` the phases hand on);
:meth:`Walker.walk` strings them together and turns the run into a
:class:`~pygait.sim.result.WalkResult`.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from pygait.control.dsp_mpc import DEFAULT_DSP_LIMITS, DSPController
from pygait.control.laguerre import Laguerre
from pygait.control.mpc import EndPointMPC, MomentLimits
from pygait.control.pd import PDGains
from pygait.control.phases import (
    DoubleSupport,
    Fell,
    SingleSupport,
    WalkRun,
    _check,
)
from pygait.control.plan import GaitPlan
from pygait.control.ssp_mpc import DEFAULT_SSP_LIMITS, LANDINGS, SSPController
from pygait.core.sides import LETTER, other_side
from pygait.internal.common import MPC_SAMPLE
from pygait.internal.dsp import DSPModel
from pygait.internal.dsp_contact import CONTACT_METHODS, DSPContactModel
from pygait.internal.ssp import SSPModel
from pygait.model import HumanModel
from pygait.plant.dynamics import Plant
from pygait.plant.integrator import Simulator
from pygait.plant.parameters import PlantParameters, walking_default
from pygait.sim.result import WalkResult
from pygait.subject.anthropometry import Subject
from pygait.urdf import plant_urdf

__all__ = ["WalkSettings", "Walker", "clear_shared_graphs"]


#: Stance-knee references of :attr:`WalkSettings.stance_knee`.
STANCE_KNEE_REFERENCES = ("constant", "pattern")
#: :attr:`WalkSettings.ssp_hat` choices
SSP_HATS = ("point", "held")
#: :attr:`WalkSettings.dsp_end_trigger` choices
DSP_END_TRIGGERS = ("sample", "velocity")


@dataclass(frozen=True)
class WalkSettings:
    """Controller and simulation settings (defaults documented in docs/mpc.md).

    Attributes
    ----------
    gains : PDGains
        Auxiliary PD loops.
    ssp_basis, dsp_basis : Laguerre
        Laguerre bases of the SSP and DSP controllers.
    effort_weight : float
        Effort regularisation of both MPCs (reported).
    max_iter : int
        SQP iterations per MPC solve.
    overrun : float
        Single support may last this multiple of its planned duration before the walk is
        declared infeasible.
    fall_height : float
        Fall when the pelvis drops below this fraction of its standing height.
    tolerance : float
        Plant integrator tolerance.
    dsp_trailing_foot : str
        The DSP internal model's trailing foot: ``"toe"`` (pivoting about its toe, pinned
        to the ground; default), ``"contact"`` (its toe free to slide and lift, heel and
        toe on the plant's penalty contact like the leading foot's, so the model sees the
        foot unload and spin at push-off; needs ``dsp_leading_foot="contact"``; see
        :class:`~pygait.internal.dsp_contact.DSPContactModel`) or ``"flat"`` (the
        dissertation's pinned flat foot, singular with both knees straight; see
        :class:`~pygait.internal.dsp.DSPModel`).
    dsp_leading_foot : str
        ``"contact"`` (default: the leading foot is free on the plant's penalty contact,
        from the plant's anchors, :class:`~pygait.internal.dsp_contact.DSPContactModel`;
        the trailing foot pivots about its toe), ``"heel"`` (the leading foot pinned at its
        heel and turning about it, its toe out of the ground and down by the phase end;
        needs ``dsp_trailing_foot="toe"``) or ``"flat"`` (the leading ankle pinned under a
        flat foot, the dissertation's).
    dsp_min_lead_load : float
        Weight acceptance: at the end of the double support the leading foot carries at
        least this fraction of the body weight (a DSP path constraint; 0: none). Default
        0.5, the load at which the plant's load-dependent joints are fully loaded
        (:attr:`~pygait.plant.parameters.PlantParameters.full_load`); the data's leading
        foot carries nearly all of it by then.
    dsp_end : str
        When the double support ends: ``"free"`` (default: the DSP MPC chooses its end
        as well as its moments. Every sample it solves for the current end and for one
        sample later and earlier, and it keeps the plan whose predicted COM velocity is
        closest to the reference, :meth:`~pygait.control.mpc.EndPointMPC.solve_end_time`)
        or ``"planned"`` (it lasts its planned duration, as in the dissertation).
    dsp_end_range : tuple of float
        With a free end, the double support lasts between these multiples of its planned
        duration.
    dsp_end_tolerance : float
        With a free end, another end is taken only if its predicted COM velocity is closer
        to the reference by more than this (m/s), so the end does not chatter.
    dsp_end_trigger : str
        The instant the double support ends: ``"sample"`` (at the end of the MPC sample its
        end falls on) or ``"velocity"`` (at the first tenth of its planned last sample at
        which the measured COM velocity has reached the reference, at that sample's start
        if it already has; still below it and rising at the planned end, one sample more,
        up to the end of ``dsp_end_range``). Default
        ``"velocity"`` since the fifteenth session: late in the push-off the COM gains
        about 1 % of its velocity per sample, so the sample grid alone is that coarse
        (docs/mpc.md, "The double support ends when the speed is reached").
    dsp_toe_off : bool
        End the double support at the plant's trailing toe-off at the latest (``False``,
        the default: the phase ends as ``dsp_end`` and ``dsp_end_trigger`` say, and it may
        go on after the plant's trailing foot has stopped carrying load). With ``True`` the
        phase also ends at the first sample at whose start the plant's trailing foot
        carries no vertical force: from there on the foot is a swing foot, and a double
        support's push-off moment would only spin it (docs/mpc.md, "The double support
        ends at toe-off").
    ssp_stance_foot : str
        The SSP internal model's stance foot: ``"pivot"`` (default: rolling about its toe
        with a one-sided heel contact, so the MPC can push off before heel strike,
        :class:`~pygait.internal.ssp.SSPModel`) or ``"ground"`` (flat and pinned, the
        dissertation's).
    ssp_ground : str
        Where the SSP MPC's swing heel lands and what it clears: ``"plant"`` (default: the
        plant's ground, which lies as high above the internal model's as the plant's stance
        foot has sunk into its penalty ground, 3-4 mm under body weight) or ``"model"`` (the
        model's ground through its stance foot). With ``"model"`` the plan's heel is still a
        few mm above the plant's ground when the plant's heel lands (docs/mpc.md).
    ssp_end : str
        Where the SSP MPC's plan ends (the phase itself ends at the plant's touch-down):
        ``"planned"`` (default: at the planned duration, or at the next sample once that is
        past) or ``"free"`` (every sample it also solves for one sample later and earlier
        and keeps the plan whose predicted step length is closest to the reference, as a
        free double-support end does; within half to ``overrun`` x the planned duration).
        ``"free"`` meets the step length more closely but the COM velocity less (docs/mpc.md),
        so it is not the default.
    ssp_end_tolerance : float
        With a free SSP end, another end is taken only if its predicted step length is
        closer to the reference by more than this (m).
    dsp_lead_knee_max_deg : float
        Upper bound of the DSP leading knee's flexion at every predicted sample (deg;
        default 35; ``inf``: none). The leading knee becomes the next stance knee; the DSP MPC
        otherwise folds it (43-60 deg of stance-knee error in later steps). Useful with a
        lighter ankle damping (``--params table2.3-ankle11``, 35 deg); with Table 2.3's it
        costs the push-off (docs/mpc.md, "The leading knee kept from folding").
    ssp_landing : str
        The SSP MPC's predicted step length: ``"end"`` (default: where the swing heel is at
        the plan's end, the dissertation's ``f_sl``) or ``"ground"`` (where the heel meets
        the plant's ground, extrapolated along its final velocity). With ``"end"`` the plan
        ends with the heel at the top of its touch-down band, and the plant's heel travels
        on for a sample or two before it lands: subject01's first step is 1.9 % long
        (docs/mpc.md, "Where the heel lands").
    ssp_touchdown_tolerance : float
        The touch-down band: at the plan's end the swing heel is at most this far above the
        plant's ground (m).
    ssp_max_moments : tuple of float
        The SSP MPC's moment bounds (N m): stance ankle, swing hip, swing knee, swing
        ankle (:data:`~pygait.control.ssp_mpc.DEFAULT_SSP_LIMITS`).
    dsp_max_moments : tuple of float
        The DSP MPC's moment bounds (N m), in
        :data:`~pygait.internal.dsp.DSP_INPUTS` order (trailing ankle, trailing knee,
        leading knee, leading ankle).
    dsp_predictor : str
        How the free-foot DSP model (``dsp_leading_foot="contact"``) steps over a sample
        (:data:`~pygait.internal.dsp_contact.CONTACT_METHODS`): ``"extrapolated"``
        (default: linearly implicit Euler extrapolated once, second order) or ``"euler"``
        (the first-order step, the default before the eleventh session: 0.027 m/s of COM
        velocity off the plant's in the last sample, subject01's second step +1.85 %;
        docs/mpc.md, "The double support's predictor is second order").
    dsp_velocity_map : str
        How the measured plant velocity becomes a loop-consistent DSP velocity
        (:func:`~pygait.internal.state_maps.plant_to_dsp`): ``"com"`` (default: the loop
        velocity with the measured COM velocity, the quantity the DSP MPC controls) or
        ``"energy"`` (the kinetic-energy projection, what a plastic impact at the anchored
        feet leaves; the model's COM velocity then differs from the plant's by up to
        0.1 m/s from sample to sample, docs/mpc.md).
    ssp_velocity_map : str
        How the measured velocity becomes the SSP model's
        (:func:`~pygait.internal.state_maps.plant_to_ssp`): ``"com"`` (default: the
        stance-ankle rate that gives the measured horizontal COM velocity) or
        ``"geometric"`` (the rate of the measured ankle-hip line, which moves with the
        plant's stance knee and HAT).
    knee_ramp : float
        Time constant (s) with which the stance-knee reference moves from the knee angle at
        the phase start to its target (a step change would jerk the knee straight at the
        start of every single support).
    stance_knee : str
        The stance-knee loop's target in single support: ``"pattern"`` (default since the
        twelfth session: the habitual stance-knee angle over the phase,
        :attr:`GaitPlan.knee_pattern`, stretched to the planned duration; subject01 goes
        from 17 deg at weight acceptance to -3 deg before heel rise) or ``"constant"``
        (:attr:`GaitPlan.knee_reference`, the mean of that pattern: the dissertation's
        "stance knee straight"). With ``"constant"`` the plant's knee stays bent in late
        stance and the stance ankle dorsiflexes 10 deg more than the data's to carry the
        body as far (docs/mpc.md, "The stance knee follows its habit").
    stance_knee_rate : bool
        The stance-knee loop tracks its reference's rate as well as its angle (``kp (ref -
        q) + kd (dref - dq)``, the reference moving through each sample); ``False``
        (default): ``kp (ref - q) - kd dq`` with the reference held over the sample, whose
        damping resists the reference's own motion (docs/mpc.md, "PD loops").
    moment_continuity : bool
        Bound every phase's moments at its last sample by the next phase's bounds of the
        same joints, plus one sample of their rate bound, so that the rate bound (Eq. 5.4)
        holds across the phase switch (default ``False``). Without it the double support
        ends with the trailing ankle at up to -230 N m, and the next single support's swing
        ankle starts from its 80 N m bound. With it the kinematics are closer to the data,
        and the COM velocity falls short (docs/mpc.md).
    ssp_hat : str
        The SSP model's HAT: ``"point"`` (default, the dissertation's: a point mass at the
        hip that takes no moment) or ``"held"`` (the plant's HAT body, its COM where the
        plan's HAT reference puts it, held there by the stance hip, whose holding moment
        reacts on the stance leg; :class:`~pygait.internal.ssp.SSPModel` ``hat_pitch``).
        ``"held"`` takes out the SSP model's forward-velocity bias (subject01's late single
        support: +8 to about -1 mm/s per sample), and its walks are not yet better for it
        (docs/mpc.md, "The single-support model's HAT").
    ssp_com_velocity_weight : float
        Weight of a second end-point term of the single support (0, the default: none, the
        dissertation's Eq. 5.5): the COM velocity at the plan's end against the plan's
        habitual one (:attr:`GaitPlan.ssp_end_velocity_ratio` times the step's COM velocity
        reference), per cm/s against the step length's per cm. With ``ssp_hat="held"`` and
        0.3 subject01's single supports end on the data's time and speed (docs/mpc.md, "The
        single support can end at the data's speed"); not yet a default.
    ssp_heel_cop : bool
        The pivoting SSP model's stance-ankle moment is also bounded by the heel side of
        the centre-of-pressure limits (``False``, the default: only the toe side, which is
        its pivot). It binds with a COM-velocity term, which otherwise rocks the stance foot
        back on its heel, and on the embedded default walker (one step: +0.14 / +0.58 %
        against +0.05 / +0.16 %); docs/mpc.md.
    dsp_trailing_min_load : float
        The DSP model's trailing toe must push with at least this fraction of the body
        weight at every predicted sample (``-inf``, the default: no bound; its pin can then
        pull, which the plant's toe cannot; docs/mpc.md, "Three changes tried and not
        kept").
    dsp_lead_path_load : float
        Weight acceptance along the double support: the DSP model's leading foot carries at
        least this fraction of the body weight at every predicted sample (on the free-foot
        model from the second; 0, the default: none, only the end's
        ``dsp_min_lead_load``). Without it the MPC lifts the leading foot off after heel
        strike, so that the leading leg does not brake (docs/mpc.md, "Weight acceptance
        along the double support").
    dsp_trailing_ankle_weight : float
        Weight of a second end-point term of the double support (0, the default: none, the
        dissertation's Eq. 5.6): the trailing ankle's angle at the phase end against the
        habit's (:attr:`GaitPlan.dsp_end_trailing_ankle`), per degree against the COM
        velocity's per cm/s. Without it the push-off plantarflexes the trailing ankle far
        beyond the data's, and the next swing starts from that foot (docs/mpc.md, "The
        push-off's ankle").
    dsp_velocity_ceiling : float or None
        The DSP model's COM velocity at every predicted sample at most ``1 +`` this times
        the reference (or the current velocity where that is higher; ``None``, the
        default: no bound, the dissertation's Eq. 5.6). The plan then approaches the
        reference from below rather than overshooting it and braking back (docs/mpc.md,
        "A ceiling on the double support's speed").
    reference_tolerance_pct : float
        A completed walk whose step length or COM velocity misses its reference by more
        than this (%) is reported ``"infeasible"`` (it could not meet the reference).
    """

    gains: PDGains = field(default_factory=PDGains)
    ssp_basis: Laguerre = field(default_factory=lambda: Laguerre(0.9, 6))
    dsp_basis: Laguerre = field(default_factory=lambda: Laguerre(0.7, 6))
    effort_weight: float = 1e-3
    max_iter: int = 8
    overrun: float = 1.3
    fall_height: float = 0.7
    tolerance: float = 1e-6
    reference_tolerance_pct: float = 5.0
    ssp_com_velocity_weight: float = 0.0
    ssp_heel_cop: bool = False
    dsp_trailing_min_load: float = -math.inf
    dsp_lead_path_load: float = 0.0
    dsp_trailing_ankle_weight: float = 0.0
    dsp_velocity_ceiling: float | None = None
    knee_ramp: float = 0.05
    dsp_trailing_foot: str = "toe"
    dsp_leading_foot: str = "contact"
    ssp_stance_foot: str = "pivot"
    dsp_velocity_map: str = "com"
    ssp_velocity_map: str = "com"
    dsp_min_lead_load: float = 0.5
    dsp_end: str = "free"
    dsp_end_range: tuple[float, float] = (0.75, 1.5)
    dsp_end_tolerance: float = 0.002
    dsp_end_trigger: str = "velocity"
    dsp_toe_off: bool = False
    ssp_ground: str = "plant"
    ssp_end: str = "planned"
    ssp_end_tolerance: float = 0.001
    dsp_lead_knee_max_deg: float = 35.0
    ssp_landing: str = "ground"
    ssp_touchdown_tolerance: float = 0.010
    ssp_max_moments: tuple[float, float, float, float] = tuple(
        lim.max_moment for lim in DEFAULT_SSP_LIMITS)
    dsp_max_moments: tuple[float, float, float, float] = tuple(
        lim.max_moment for lim in DEFAULT_DSP_LIMITS)
    dsp_predictor: str = "extrapolated"
    stance_knee: str = "pattern"
    stance_knee_rate: bool = False
    moment_continuity: bool = False
    ssp_hat: str = "point"

    @property
    def lead_knee_bound_deg(self) -> float | None:
        """:attr:`dsp_lead_knee_max_deg`, or ``None`` for no bound (``inf``)."""
        return None if math.isinf(self.dsp_lead_knee_max_deg) else self.dsp_lead_knee_max_deg

    def to_dict(self) -> dict:
        return {"gains": self.gains.to_dict(),
                "ssp_basis": {"a": self.ssp_basis.a, "order": self.ssp_basis.order},
                "dsp_basis": {"a": self.dsp_basis.a, "order": self.dsp_basis.order},
                "effort_weight": self.effort_weight, "max_iter": self.max_iter,
                "overrun": self.overrun, "fall_height": self.fall_height,
                "tolerance": self.tolerance,
                "reference_tolerance_pct": self.reference_tolerance_pct,
                "knee_ramp": self.knee_ramp, "dsp_trailing_foot": self.dsp_trailing_foot,
                "dsp_leading_foot": self.dsp_leading_foot,
                "dsp_min_lead_load": self.dsp_min_lead_load,
                "dsp_end": self.dsp_end, "dsp_end_range": list(self.dsp_end_range),
                "dsp_end_tolerance": self.dsp_end_tolerance,
                "dsp_end_trigger": self.dsp_end_trigger, "dsp_toe_off": self.dsp_toe_off,
                "dsp_lead_knee_max_deg": self.lead_knee_bound_deg,
                "ssp_landing": self.ssp_landing,
                "ssp_touchdown_tolerance": self.ssp_touchdown_tolerance,
                "ssp_max_moments": list(self.ssp_max_moments),
                "dsp_max_moments": list(self.dsp_max_moments),
                "dsp_predictor": self.dsp_predictor, "stance_knee": self.stance_knee,
                "stance_knee_rate": self.stance_knee_rate,
                "moment_continuity": self.moment_continuity, "ssp_hat": self.ssp_hat,
                "ssp_end": self.ssp_end, "ssp_end_tolerance": self.ssp_end_tolerance,
                "ssp_ground": self.ssp_ground,
                "dsp_velocity_map": self.dsp_velocity_map,
                "ssp_velocity_map": self.ssp_velocity_map,
                "ssp_stance_foot": self.ssp_stance_foot,
                "ssp_com_velocity_weight": self.ssp_com_velocity_weight,
                "ssp_heel_cop": self.ssp_heel_cop,
                "dsp_trailing_min_load": (None if math.isinf(self.dsp_trailing_min_load)
                                          else self.dsp_trailing_min_load),
                "dsp_lead_path_load": self.dsp_lead_path_load,
                "dsp_trailing_ankle_weight": self.dsp_trailing_ankle_weight,
                "dsp_velocity_ceiling": self.dsp_velocity_ceiling,
                "sample_s": MPC_SAMPLE}

    def controller_summary(self) -> dict:
        """The settings a walk's summary repeats in its ``mpc`` block, and a study's table
        in its payload (a part of :meth:`to_dict`)."""
        reported = self.to_dict()
        return {k: reported[k] for k in _MPC_SETTINGS_REPORTED}


#: The settings a walk's summary repeats in its ``mpc`` block
#: (:meth:`WalkSettings.controller_summary`; the whole set is in the result's ``settings``).
_MPC_SETTINGS_REPORTED = ("effort_weight", "max_iter", "dsp_end", "ssp_end", "ssp_ground",
                          "stance_knee", "moment_continuity", "ssp_hat",
                          "dsp_lead_knee_max_deg", "ssp_landing", "ssp_touchdown_tolerance",
                          "ssp_max_moments", "dsp_max_moments", "dsp_predictor",
                          "dsp_end_trigger", "ssp_com_velocity_weight", "ssp_heel_cop",
                          "dsp_trailing_min_load", "dsp_lead_path_load",
                          "dsp_trailing_ankle_weight", "dsp_trailing_foot", "dsp_toe_off",
                          "dsp_velocity_ceiling")


class Walker:
    """Closed-loop walking of the plant under the end-point MPCs and PD loops.

    Parameters
    ----------
    subject
        The walker (plant and internal models are built from it).
    params
        Plant passive parameters (default
        :func:`~pygait.plant.parameters.walking_default`, one set for the whole cycle); the
        internal models take the same joint springs.
    settings
        Controller settings.
    phase_params
        Optional ``phase_params(kind, stance_side) -> PlantParameters``: parameters that
        change with the phase (``"ssp"``/``"dsp"``) and the leg roles (``stance_side``: the
        stance leg, in double support the trailing one), as the dissertation's Table 2.3
        (:func:`~pygait.plant.parameters.table_2_3_roles`); the plant switches at every
        phase change and each phase's internal model uses that phase's set. ``params`` is
        then only the initial set.
    prosthesis_side
        A transtibial prosthesis on this side (``"right"``/``"left"``): its ankle has no
        active moment (the MPC's bound on it is zero in every role); its passive law is
        the one in ``params`` (a spring, or nothing).
    """

    def __init__(self, subject: Subject, params: PlantParameters | None = None,
                 settings: WalkSettings | None = None,
                 prosthesis_side: str | None = None,
                 phase_params: Callable[[str, str], PlantParameters] | None = None) -> None:
        self.subject = subject
        self.params = params or walking_default()
        self.settings = settings or WalkSettings()
        self.human = HumanModel(subject)
        self.plant = Plant(self.human, self.params)
        self.phase_params = phase_params
        self._plants: dict[tuple[str, str], Plant] = {}
        if prosthesis_side not in (None, "right", "left"):
            raise ValueError(f"prosthesis side must be right or left, got {prosthesis_side!r}")
        s = self.settings
        if s.dsp_trailing_foot not in ("toe", "flat", "contact"):
            raise ValueError(f"dsp_trailing_foot must be 'toe', 'flat' or 'contact', got "
                             f"{s.dsp_trailing_foot!r}")
        if s.dsp_leading_foot == "contact" and s.dsp_trailing_foot == "flat":
            raise ValueError("dsp_leading_foot='contact' pivots the trailing foot on its toe "
                             "or frees it: it needs dsp_trailing_foot='toe' or 'contact'")
        if s.dsp_trailing_foot == "contact" and s.dsp_leading_foot != "contact":
            raise ValueError("dsp_trailing_foot='contact' puts both feet on the plant's "
                             "contact: it needs dsp_leading_foot='contact'")
        if not (math.isfinite(s.ssp_com_velocity_weight) and s.ssp_com_velocity_weight >= 0):
            raise ValueError(f"ssp_com_velocity_weight must be >= 0, got "
                             f"{s.ssp_com_velocity_weight}")
        if not (s.dsp_trailing_min_load == -math.inf or 0.0 <= s.dsp_trailing_min_load < 1.0):
            raise ValueError(f"dsp_trailing_min_load must be a fraction 0-1 of the body "
                             f"weight (or -inf: none), got {s.dsp_trailing_min_load}")
        if not 0.0 <= s.dsp_lead_path_load < 1.0:  # also refuses NaN
            raise ValueError(f"dsp_lead_path_load must be a fraction 0-1 of the body weight, "
                             f"got {s.dsp_lead_path_load}")
        if not (math.isfinite(s.dsp_trailing_ankle_weight)
                and s.dsp_trailing_ankle_weight >= 0):
            raise ValueError(f"dsp_trailing_ankle_weight must be >= 0, got "
                             f"{s.dsp_trailing_ankle_weight}")
        if s.dsp_velocity_ceiling is not None and not (
                math.isfinite(s.dsp_velocity_ceiling) and s.dsp_velocity_ceiling >= 0):
            raise ValueError(f"dsp_velocity_ceiling must be >= 0 or None, got "
                             f"{s.dsp_velocity_ceiling}")
        if s.dsp_end not in ("free", "planned"):
            raise ValueError(f"dsp_end must be 'free' or 'planned', got {s.dsp_end!r}")
        if s.dsp_end_trigger not in DSP_END_TRIGGERS:
            raise ValueError(f"dsp_end_trigger must be one of {DSP_END_TRIGGERS}, got "
                             f"{s.dsp_end_trigger!r}")
        if s.ssp_end not in ("free", "planned"):
            raise ValueError(f"ssp_end must be 'free' or 'planned', got {s.ssp_end!r}")
        if s.ssp_ground not in ("plant", "model"):
            raise ValueError(f"ssp_ground must be 'plant' or 'model', got {s.ssp_ground!r}")
        if not s.dsp_lead_knee_max_deg > 0.0:  # also refuses NaN
            raise ValueError(f"dsp_lead_knee_max_deg must be > 0, got "
                             f"{s.dsp_lead_knee_max_deg!r}")
        if s.ssp_landing not in LANDINGS:
            raise ValueError(f"ssp_landing must be one of {LANDINGS}, got {s.ssp_landing!r}")
        if not s.ssp_touchdown_tolerance > 0.0:
            raise ValueError(f"ssp_touchdown_tolerance must be > 0 m, got "
                             f"{s.ssp_touchdown_tolerance!r}")
        for name, defaults in (("ssp_max_moments", DEFAULT_SSP_LIMITS),
                               ("dsp_max_moments", DEFAULT_DSP_LIMITS)):
            values = getattr(s, name)
            if len(values) != len(defaults) or not all(
                    math.isfinite(v) and v > 0.0 for v in values):
                raise ValueError(f"{name} must be {len(defaults)} finite moments > 0 N m, "
                                 f"got {values!r}")
        if s.dsp_predictor not in CONTACT_METHODS:
            raise ValueError(f"dsp_predictor must be one of {CONTACT_METHODS}, got "
                             f"{s.dsp_predictor!r}")
        if s.dsp_predictor != "extrapolated" and s.dsp_leading_foot != "contact":
            raise ValueError("dsp_predictor applies to the free leading foot "
                             "(dsp_leading_foot='contact')")
        if s.ssp_hat not in SSP_HATS:
            raise ValueError(f"ssp_hat must be one of {SSP_HATS}, got {s.ssp_hat!r}")
        if s.stance_knee not in STANCE_KNEE_REFERENCES:
            raise ValueError(f"stance_knee must be one of {STANCE_KNEE_REFERENCES}, got "
                             f"{s.stance_knee!r}")
        lo, hi = s.dsp_end_range
        if not 0.0 < lo <= 1.0 <= hi:
            raise ValueError(f"dsp_end_range must satisfy 0 < low <= 1 <= high, got "
                             f"{s.dsp_end_range!r}")
        self.prosthesis_side = prosthesis_side
        self._ssp: dict[tuple[str, float | None], SSPController] = {}
        self._dsp: dict[str, DSPController] = {}
        q_stand = self.human.standing_configuration()
        self.standing_pelvis_height = float(q_stand[self.human.index("pelvis_ty")])

    # ------------------------------------------------------------------ controllers
    def ssp_controller(self, stance: str, hat_pitch: float | None = None) -> SSPController:
        """The (cached) single-support MPC with ``stance`` as stance leg; with
        ``ssp_hat="held"`` its model holds the HAT at ``hat_pitch`` (rad, the plan's HAT
        reference; required then)."""
        if self.settings.ssp_hat == "held":
            if hat_pitch is None:
                raise ValueError("ssp_hat='held' needs the HAT's pitch (the plan's "
                                 "hat_reference)")
            hat_pitch = float(hat_pitch)
        else:
            hat_pitch = None
        key = (stance, hat_pitch)
        if key not in self._ssp:
            s = self.settings
            # hip_reaction: the plant's HAT loop passes the swing hip's reaction to the
            # stance leg through the stance hip (docs/mpc.md)
            model = SSPModel(self.subject, self._params("ssp", stance), stance_side=stance,
                             stance_foot=s.ssp_stance_foot, hip_reaction=1.0,
                             hat_pitch=hat_pitch)
            self._ssp[key] = SSPController(model, s.ssp_basis,
                                           self._limits(s.ssp_max_moments, DEFAULT_SSP_LIMITS,
                                                       model),
                                           effort_weight=s.effort_weight,
                                           max_iter=s.max_iter,
                                           touchdown_tolerance=s.ssp_touchdown_tolerance,
                                           landing=s.ssp_landing,
                                           com_velocity_weight=s.ssp_com_velocity_weight,
                                           heel_cop=s.ssp_heel_cop)
            _share_graphs(self._ssp[key])
        return self._ssp[key]

    def dsp_controller(self, leading: str) -> DSPController:
        """The (cached) double-support MPC with ``leading`` as leading leg."""
        if leading not in self._dsp:
            s = self.settings
            params = self._params("dsp", other_side(leading))
            if s.dsp_leading_foot == "contact":
                model = DSPContactModel(self.subject, params, leading_side=leading,
                                        trailing_foot=s.dsp_trailing_foot)
            else:
                model = DSPModel(self.subject, params, leading_side=leading,
                                 trailing_foot=s.dsp_trailing_foot,
                                 leading_foot=s.dsp_leading_foot)
            knee_max = (None if s.lead_knee_bound_deg is None
                        else math.radians(s.lead_knee_bound_deg))
            self._dsp[leading] = DSPController(model, s.dsp_basis,
                                               self._limits(s.dsp_max_moments, DEFAULT_DSP_LIMITS,
                                                           model),
                                               effort_weight=s.effort_weight,
                                               max_iter=s.max_iter,
                                               min_lead_load=s.dsp_min_lead_load,
                                               trailing_min_load=s.dsp_trailing_min_load,
                                               lead_path_load=s.dsp_lead_path_load,
                                               trailing_ankle_weight=(
                                                   s.dsp_trailing_ankle_weight),
                                               lead_knee_max=knee_max,
                                               velocity_ceiling=s.dsp_velocity_ceiling,
                                               predictor_method=(
                                                   s.dsp_predictor if model.leading_foot
                                                   == "contact" else None))
            _share_graphs(self._dsp[leading])
        return self._dsp[leading]

    def _limits(self, moments: tuple[float, ...], defaults: tuple[MomentLimits, ...],
                model) -> tuple[MomentLimits, ...]:
        """Moment limits of a controller: the settings' ``moments`` with the ``defaults``'
        rate bounds, and zero at the prosthetic ankle, whatever its role."""
        defaults = tuple(MomentLimits(float(v), lim.max_rate)
                         for v, lim in zip(moments, defaults, strict=True))
        if self.prosthesis_side is None:
            return defaults
        prosthetic = f"ankle_angle_{LETTER[self.prosthesis_side]}"
        return tuple(MomentLimits(0.0, 0.0) if joint == prosthetic else limit
                     for joint, limit in zip(model.plant_joints, defaults, strict=True))

    @staticmethod
    def _end_limits(ctrl: EndPointMPC, following: EndPointMPC) -> np.ndarray:
        """Moment bounds at the last sample of ``ctrl``'s phase (N m, per controlled
        joint): the ``following`` phase controller's bound of the same plant joint plus one
        sample of its rate bound, so that the rate bound (Eq. 5.4) holds across the phase
        switch; ``inf`` where the following phase's PD loop drives that joint."""
        bound = {joint: lim.max_moment + lim.max_rate * MPC_SAMPLE
                 for joint, lim in zip(following.model.plant_joints, following.limits,
                                       strict=True)}
        return np.array([bound.get(joint, np.inf) for joint in ctrl.model.plant_joints])

    # ------------------------------------------------------------------ the walk
    def walk(self, q0: np.ndarray, v0: np.ndarray, plan: GaitPlan, steps: int = 2,
             progress: Callable[[float, str], None] | None = None,
             initial_guess: dict | None = None) -> WalkResult:
        """Walk ``steps`` steps (SSP + DSP each) from the plant state ``(q0, v0)``.

        Parameters
        ----------
        q0, v0
            Plant state (Pinocchio order) at the start of the first single support.
        plan
            References, phase durations, PD references.
        steps
            Number of steps (>= 1; 2 = a stride).
        progress
            Called as ``progress(fraction, message)`` after every sample.
        initial_guess
            Optional first-solve coefficients per phase kind (``{"ssp": c, "dsp": c}``).

        Returns
        -------
        WalkResult
            With ``status`` ``"ok"``, ``"fell"`` or ``"infeasible"`` and the per-step
            reference checks in ``summary["steps"]``.
        """
        if steps < 1:
            raise ValueError("steps must be >= 1")
        wall0 = time.perf_counter()
        plant, s = self.plant, self.settings
        if s.stance_knee == "constant":  # the knee loop holds knee_reference
            plan = replace(plan, knee_pattern=())
        if s.ssp_com_velocity_weight and len(plan.ssp_end_velocity_ratio) != 2:
            raise ValueError("ssp_com_velocity_weight needs the plan's habitual COM velocity "
                             "at the end of a single support (ssp_end_velocity_ratio)")
        if s.dsp_trailing_ankle_weight and not plan.dsp_end_trailing_ankle:
            raise ValueError("dsp_trailing_ankle_weight needs the plan's habitual trailing-"
                             "ankle angle at the end of a double support "
                             "(dsp_end_trailing_ankle)")
        sim = Simulator(plant, tolerance=s.tolerance)
        planned = sum(plan.step(k)["ssp_duration"] + plan.step(k)["dsp_duration"]
                      for k in range(steps))
        walk = WalkRun(self, sim, sim.initial_state(q0, v0), plan, progress, planned,
                       initial_guess)
        status, message = "ok", ""
        try:
            for k in range(steps):
                if not SingleSupport(self, k).run(walk):
                    status = "infeasible"
                    message = (f"step {k + 1}: the swing foot did not touch down within "
                               f"{s.overrun:g} x the planned single support")
                    # no double support followed: the contract still reports a COM
                    # velocity, the one where the walk stopped, marked as such
                    walk.step_reports[-1]["touched_down"] = False
                    walk.step_reports[-1]["com_velocity"] = _check(
                        walk.reference["com_velocity"], walk.com_velocity(),
                        at="single_support_end")
                    break
                DoubleSupport(self, k).run(walk)
        except Fell as exc:
            status, message = "fell", str(exc)
            if walk.phases and "end" not in walk.phases[-1]:
                walk.end_phase()
            if walk.step_reports and "com_velocity" not in walk.step_reports[-1]:
                # it fell in a double support: the COM velocity where the walk stopped
                walk.step_reports[-1]["com_velocity"] = _check(
                    walk.reference["com_velocity"], walk.com_velocity(), at="fall")
        walk.report(done=True)
        # the final state, with the last moments held
        walk.record(walk.rec["tau"][-1] if walk.rec["tau"] else np.zeros(6))
        rec, state, phases, step_reports = walk.rec, walk.state, walk.phases, walk.step_reports
        if status == "ok":
            worst = max((abs(r[key]["error_pct"]) for r in step_reports
                         for key in ("step_length", "com_velocity") if key in r), default=0.0)
            if len(step_reports) < steps:
                status = "infeasible"
            elif worst > s.reference_tolerance_pct:
                status = "infeasible"
                message = (f"a reference was missed by {worst:.1f} % (more than "
                           f"{s.reference_tolerance_pct:g} %)")
        wall = time.perf_counter() - wall0
        reported = s.to_dict()
        ms = np.asarray(walk.solve_ms, dtype=float)
        summary = {
            "status": status, "message": message,
            "steps": step_reports,
            "wall_time_s": wall, "simulated_time_s": float(state.t - float(rec["time"][0])),
            "mpc": {"solves": len(walk.solve_ms), "nlp_solves": walk.nlp_solves,
                    "median_solve_ms": float(np.median(ms)) if ms.size else 0.0,
                    "max_solve_ms": float(ms.max()) if ms.size else 0.0,
                    "failures": int(len(walk.solve_ok) - sum(walk.solve_ok)),
                    **s.controller_summary()},
            "pd_gains": s.gains.to_dict(),
            "pd_tracking": _pd_tracking(rec, phases, plan, s.knee_ramp),
            "plant": {"steps": sim.steps, "rejected": sim.rejected, "events": sim.events},
        }
        arrays = {k: np.asarray(v) for k, v in rec.items()}
        arrays["phase_index"] = arrays["phase_index"].astype(np.int64)
        return WalkResult(**arrays, solve_ms=ms,
                          solve_ok=np.asarray(walk.solve_ok, dtype=bool),
                          predicted_end=np.asarray(walk.predicted_end, dtype=float),
                          urdf=plant_urdf(self.subject), phases=phases,
                          references=[plan.step(k) for k in range(steps)], summary=summary,
                          subject=self.subject.summary(), params=self._params_record(),
                          settings={**reported, "plan_source": plan.source,
                                    "hat_reference": plan.hat_reference,
                                    "knee_reference": plan.knee_reference,
                                    "knee_pattern": list(plan.knee_pattern)},
                          status=status, message=message)

    # ------------------------------------------------------------------ helpers
    def _params(self, kind: str, stance: str) -> PlantParameters:
        """The passive parameters in phase ``kind`` with ``stance`` as stance/trailing leg."""
        if self.phase_params is None:
            return self.params
        return self.phase_params(kind, stance)

    def _params_record(self) -> dict:
        if self.phase_params is None:
            return self.params.to_dict()
        return {"per_phase_role": {f"{kind}_{side}": self._params(kind, side).to_dict()
                                   for kind in ("ssp", "dsp") for side in ("left", "right")}}

    def _plant_for(self, kind: str, stance: str) -> Plant:
        if self.phase_params is None:
            return self.plant
        key = (kind, stance)
        if key not in self._plants:
            self._plants[key] = Plant(self.human, self._params(kind, stance))
        return self._plants[key]

    def _check_fall(self, state) -> None:
        human = self.human
        q = state.q
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(state.v))):
            raise Fell("plant state became non-finite")
        pelvis = q[human.index("pelvis_ty")]
        if pelvis < self.settings.fall_height * self.standing_pelvis_height:
            raise Fell(f"pelvis height {pelvis:.3f} m fell below "
                        f"{self.settings.fall_height:g} x standing")
        for frame in ("shank_r", "shank_l", "thigh_r", "thigh_l"):
            if human.frame_position(q, frame)[2] < 0.02:
                raise Fell(f"{frame.replace('shank', 'knee').replace('thigh', 'hip')} "
                            "touched the ground")


#: built NLPs of recent controllers, per thread (a shared CasADi graph is only ever used
#: by one thread): ``(graph key, model, solvers)``
_GRAPHS = threading.local()
_GRAPH_CACHE_SIZE = 8


def clear_shared_graphs() -> None:
    """Forget this thread's built NLPs: the next controllers build their own (a cold
    start, as ``tools/bench_walk.py`` times it)."""
    _GRAPHS.entries = []


def _share_graphs(controller) -> None:
    """Let ``controller`` use the built NLPs of an earlier one whose graphs are the same.

    Building a phase's NLPs (expanding the rolled predictor and its Jacobians) is about half
    of a one-step walk's wall time. The graphs depend only on the controller's class, its
    in-graph options and bases, and its internal model; a symmetric walker's left and right
    models, or the walks of a study with one subject and one parameter set, are the same
    functions, so later controllers reuse the first one's graphs. Moment limits, warm
    starts and statistics stay per controller: they enter at solve time, not in the graphs.
    """
    cache = getattr(_GRAPHS, "entries", None)
    if cache is None:
        cache = _GRAPHS.entries = []
    key = controller.graph_key()
    for other_key, model, solvers in cache:
        if other_key == key and controller.model.same_dynamics(model):
            controller._solvers = solvers
            return
    cache.append((key, controller.model, controller._solvers))
    del cache[:-_GRAPH_CACHE_SIZE]


#: The stance-knee loop is judged after this much of each single support (s): it starts
#: from the knee angle the double support left and ramps to its reference.
KNEE_SETTLE = 0.1


def _pd_tracking(rec: dict, phases: list[dict], plan: GaitPlan,
                 knee_ramp: float) -> list[dict]:
    """Per step, the largest PD-loop errors (deg): HAT pitch against its reference over the
    whole step, and the stance knee in the single support after its first
    :data:`KNEE_SETTLE` s (the issue's targets: 3 deg each).

    The knee is judged twice: against its target, the plan's knee pattern over the planned
    duration (``stance_knee_max_error_deg``), and against the reference the loop was given
    in each sample (``stance_knee_loop_error_deg``: the pattern stretched to the planned
    samples plus what is left of the ramp from the knee the double support left, time
    constant ``knee_ramp``). The difference is the ramp's own remainder."""
    from pygait.core.coordinates import COORDINATES

    time = np.asarray(rec["time"])
    q = np.asarray(rec["q"])
    index = np.asarray(rec["phase_index"])
    tilt = q[:, COORDINATES.index("pelvis_tilt")] if len(q) else q
    out: dict[int, dict] = {}
    for n, phase in enumerate(phases):
        mask = index == n
        if not mask.any():
            continue
        row = out.setdefault(phase["step"], {"step": phase["step"] + 1})
        hat = float(np.degrees(np.abs(tilt[mask] - plan.hat_reference).max()))
        row["hat_max_error_deg"] = max(row.get("hat_max_error_deg", 0.0), hat)
        if phase["kind"] == "ssp":
            knee = q[:, COORDINATES.index(f"knee_angle_{LETTER[phase['stance_side']]}")]
            late = mask & (time >= phase["start"] + KNEE_SETTLE)
            planned = plan.step(phase["step"])["ssp_duration"]
            target = plan.knee_target((time[late] - phase["start"]) / planned)
            row["stance_knee_max_error_deg"] = (
                float(np.degrees(np.abs(knee[late] - target).max()))
                if late.any() else None)
            # the loop's own reference, sample by sample, as SingleSupport gives it
            samples = np.nonzero(mask)[0]
            elapsed = time[samples] - phase["start"]
            n_planned = max(1, int(round(planned / MPC_SAMPLE)))
            offset = knee[samples[0]] - plan.knee_target(0.0)
            given = plan.knee_target(np.arange(len(samples)) / n_planned) + \
                offset * np.exp(-elapsed / knee_ramp)
            settled = elapsed >= KNEE_SETTLE
            row["stance_knee_loop_error_deg"] = (
                float(np.degrees(np.abs(knee[samples] - given)[settled].max()))
                if settled.any() else None)
    return [out[k] for k in sorted(out)]
