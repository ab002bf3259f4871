"""Walking at other speeds by changing only the references (dissertation Sec. 7.1).

**Step length - speed relation.**
Step length grows linearly with walking speed (R. Tanawongsuwan and A. F. Bobick, *Modeling
the effects of walking speed on appearance-based gait recognition*, Proc. IEEE CVPR 2004,
pp. 783-790; the dissertation's reference [53]). The dissertation does not print the
coefficients it took from that paper, only the references they gave for its subject
(Table 7.1, with Tables 7.2-7.3 for the fourth digit):

======================  ================  ===============
walking                 COM velocity m/s  step length m
======================  ================  ===============
slow                    1.2000            0.6664
self-selected (SSWS)    1.3854            0.7345
fast                    1.6000            0.8134
======================  ================  ===============

The least-squares line through these three points (residuals below 3e-5 m) is::

    L = 0.2254 m + 0.3675 s * v

which, written relative to the self-selected point ``(v_ss, L_ss) = (1.3854, 0.7345)``, is::

    L / L_ss = ALPHA + BETA * v / v_ss,    ALPHA = 0.3068, BETA = 0.6932 (ALPHA + BETA = 1)

We use the relative form for every subject: it passes through the subject's own
self-selected point and reproduces the dissertation's references exactly for its subject.
The speed presets are the dissertation's speeds as fractions of its SSWS:
``slow = 1.2 / 1.3854 = 0.8662 v_ss``, ``fast = 1.6 / 1.3854 = 1.1549 v_ss``.

The self-selected references of a subject come from its gait plan
(:func:`pygait.sim.plans.plan_from_trial` or :func:`~pygait.sim.plans.default_plan`):
the mean of the plan's per-step step lengths and COM velocities (:func:`self_selected`).

**Literature trends (Sec. 7.1.2).**
:func:`speed_trends` turns the dissertation's qualitative checks into numbers on the mean
normalised step (complete SSP + DSP) of each speed's walk: RMS differences of the hip and
ankle angle curves between speeds (nearly speed-independent), the swing knee's peak
flexion per speed (increasing with speed), and the peak knee and hip moments per speed
(increasing with speed).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["CITATION", "DISSERTATION_POINTS", "SLOPE", "INTERCEPT", "ALPHA", "BETA",
           "PRESET_RATIOS", "PRESETS", "SpeedReference", "self_selected", "step_length_at",
           "preset", "speed_reference", "parse_speeds", "mean_step", "speed_trends",
           "ANGLE_RMS_TOLERANCE_DEG"]

#: Source of the linear step length - speed relation.
CITATION = ("R. Tanawongsuwan and A. F. Bobick, Modeling the effects of walking speed on "
            "appearance-based gait recognition, Proc. IEEE CVPR 2004, pp. 783-790 "
            "(as used in J. Sun 2015, Sec. 7.1.1, Table 7.1)")

#: ``(COM velocity m/s, step length m)`` of the dissertation's slow, SSWS and fast walks.
DISSERTATION_POINTS: tuple[tuple[float, float], ...] = ((1.2, 0.6664), (1.3854, 0.7345),
                                                          (1.6, 0.8134))
_V_SS, _L_SS = DISSERTATION_POINTS[1]

#: Slope (s) and intercept (m) of ``L = INTERCEPT + SLOPE * v`` (least squares, 3 points).
SLOPE = 0.36750
INTERCEPT = 0.22538
#: The relation relative to the self-selected point: ``L / L_ss = ALPHA + BETA v / v_ss``.
BETA = SLOPE * _V_SS / _L_SS
ALPHA = 1.0 - BETA

#: Speed presets as fractions of the self-selected COM velocity.
PRESET_RATIOS: dict[str, float] = {"slow": 1.2 / _V_SS, "ssws": 1.0, "fast": 1.6 / _V_SS}
#: Preset names, slowest first.
PRESETS = ("slow", "ssws", "fast")

#: Hip and ankle curves count as "nearly speed-independent" below this RMS difference.
ANGLE_RMS_TOLERANCE_DEG = 5.0


@dataclass(frozen=True)
class SpeedReference:
    """The MPC references of one walking speed.

    Attributes
    ----------
    name : str
        ``"slow"``, ``"ssws"``, ``"fast"`` or a free label (e.g. ``"1.4"``).
    com_velocity : float
        Reference COM velocity at the end of every double support (m/s).
    step_length : float
        Reference step length at the end of every single support (m).
    """

    name: str
    com_velocity: float
    step_length: float

    def __post_init__(self) -> None:
        for what, value in (("COM velocity", self.com_velocity),
                            ("step length", self.step_length)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{self.name}: {what} must be a positive number, got {value}")

    def to_dict(self) -> dict[str, Any]:
        """``{"name", "com_velocity", "step_length"}``."""
        return {"name": self.name, "com_velocity": self.com_velocity,
                "step_length": self.step_length}


def self_selected(plan) -> SpeedReference:
    """The subject's self-selected references: the mean of a gait plan's per-step values.

    Parameters
    ----------
    plan : pygait.sim.walker.GaitPlan
        From :func:`~pygait.sim.plans.plan_from_trial` (a trial's measured steps) or
        :func:`~pygait.sim.plans.default_plan`.

    Returns
    -------
    SpeedReference
        Named ``"ssws"``.
    """
    return SpeedReference("ssws", float(np.mean(plan.com_velocity)),
                          float(np.mean(plan.step_length)))


def step_length_at(com_velocity: float, ssws: SpeedReference) -> float:
    """Step length (m) at ``com_velocity`` (m/s) by the relative linear relation.

    ``L = L_ss (ALPHA + BETA v / v_ss)`` (module docstring).
    """
    return ssws.step_length * (ALPHA + BETA * float(com_velocity) / ssws.com_velocity)


def preset(name: str, ssws: SpeedReference) -> SpeedReference:
    """The references of a preset (``slow``, ``ssws``, ``fast``) for a subject.

    Raises
    ------
    ValueError
        Unknown preset.
    """
    if name not in PRESET_RATIOS:
        raise ValueError(f"unknown speed preset {name!r}; choose from {', '.join(PRESETS)}")
    v = ssws.com_velocity * PRESET_RATIOS[name]
    return SpeedReference(name, v, step_length_at(v, ssws))


def speed_reference(spec: str, ssws: SpeedReference) -> SpeedReference:
    """References from a speed specification.

    Parameters
    ----------
    spec : str
        A preset name (``slow``, ``ssws``, ``fast``); a COM velocity in m/s (``"1.4"``),
        the step length following the relation; or free references
        ``"VELOCITY:STEP_LENGTH"`` (``"1.4:0.75"``, m/s and m).
    ssws : SpeedReference
        The subject's self-selected references.

    Raises
    ------
    ValueError
        An unknown name or a non-positive / non-numeric value.
    """
    spec = spec.strip()
    if spec in PRESET_RATIOS:
        return preset(spec, ssws)
    parts = spec.split(":")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ValueError(f"speed {spec!r} is neither a preset ({', '.join(PRESETS)}), a "
                         "velocity in m/s nor VELOCITY:STEP_LENGTH") from None
    if len(values) == 1:
        v = values[0]
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"speed {spec!r} must be a positive velocity (m/s)")
        return SpeedReference(spec, v, step_length_at(v, ssws))
    if len(values) == 2:
        return SpeedReference(spec, values[0], values[1])
    raise ValueError(f"speed {spec!r}: expected VELOCITY or VELOCITY:STEP_LENGTH")


def parse_speeds(text: str, ssws: SpeedReference) -> list[SpeedReference]:
    """A comma-separated list of :func:`speed_reference` specifications (no duplicates)."""
    specs = [s.strip() for s in text.split(",") if s.strip()]
    if not specs:
        raise ValueError("no speeds given")
    if len(set(specs)) != len(specs):
        raise ValueError(f"duplicate speeds in {text!r}")
    return [speed_reference(s, ssws) for s in specs]


# ---------------------------------------------------------------------- trends
_COORD = {"hip": "hip_flexion", "knee": "knee_angle", "ankle": "ankle_angle"}


def mean_step(result, n: int = 101) -> dict[str, Any] | None:
    """A walk's mean complete step by role, on 0-100 % of the step.

    Parameters
    ----------
    result : WalkResult
        The walk.
    n : int
        Samples on the normalised step.

    Returns
    -------
    dict or None
        ``{"angles_deg": {role: {joint: (n,)}}, "moments_nm": {...}, "ssp_pct": float,
        "steps": int}`` with roles ``stance``/``swing`` (the step's SSP stance leg is its
        DSP trailing leg) and joints ``hip``/``knee``/``ankle``; moments are net (active +
        passive), clinical signs (flexion/dorsiflexion positive). ``None`` without a complete
        step.
    """
    from pygait.core.coordinates import COORDINATES
    from pygait.sim.result import step_windows

    steps = step_windows(result)
    if not steps:
        return None
    t = np.asarray(result.time, float)
    pct = np.linspace(0.0, 1.0, n)
    q = np.degrees(np.asarray(result.q, float))
    tau = np.asarray(result.tau, float) + np.asarray(result.tau_passive, float)
    acc: dict[str, dict[str, dict[str, list]]] = {
        kind: {role: {j: [] for j in _COORD} for role in ("stance", "swing")}
        for kind in ("angles_deg", "moments_nm")}
    split = []
    for t0, tm, t1, stance, swing in steps:
        tt = t0 + pct * (t1 - t0)
        split.append(100.0 * (tm - t0) / (t1 - t0))
        for role, side in (("stance", stance), ("swing", swing)):
            for joint, coord in _COORD.items():
                j = COORDINATES.index(f"{coord}_{side[0]}")
                acc["angles_deg"][role][joint].append(np.interp(tt, t, q[:, j]))
                acc["moments_nm"][role][joint].append(np.interp(tt, t, tau[:, j - 3]))
    out: dict[str, Any] = {kind: {role: {j: np.mean(v, axis=0) for j, v in per.items()}
                                  for role, per in by_role.items()}
                           for kind, by_role in acc.items()}
    out["ssp_pct"] = float(np.mean(split))
    out["steps"] = len(steps)
    return out


def _increasing(values: Sequence[float]) -> bool:
    return all(b > a for a, b in zip(values, values[1:], strict=False))


def speed_trends(results: Mapping[str, Any], order: Sequence[str] | None = None,
                 angle_tolerance_deg: float = ANGLE_RMS_TOLERANCE_DEG) -> dict[str, Any]:
    """The literature trends of Sec. 7.1.2 as numbers, with whether each holds.

    Parameters
    ----------
    results : mapping of str to WalkResult
        One walk per speed label.
    order : sequence of str, optional
        The labels from slowest to fastest (default: the mapping's order).
    angle_tolerance_deg : float
        Largest RMS difference (deg) of hip and ankle curves between any two speeds for them
        to count as "nearly speed-independent".

    Returns
    -------
    dict
        ``hip_ankle_angle_rms_deg``: per pair of speeds and per role joint (stance/swing hip
        and ankle) the RMS difference of the mean-step angle curves, with ``max`` and
        ``holds`` (max below the tolerance); ``swing_knee_peak_flexion_deg``: per speed, with
        ``holds`` (strictly increasing with speed); ``peak_moments_nm``: per joint (knee,
        hip) the largest absolute net moment of either role per speed with ``holds``
        (strictly increasing), and a ``detail`` per role and direction (flexion = largest
        positive, extension = largest negative moment, as magnitudes) each with its own
        ``holds``; ``speeds``: the labels used (those with a complete step), ``skipped``:
        labels without one. ``holds`` is ``None`` where fewer than two speeds are usable.
    """
    labels = list(order) if order is not None else list(results)
    steps = {k: mean_step(results[k]) for k in labels}
    usable = [k for k in labels if steps[k] is not None]
    skipped = [k for k in labels if steps[k] is None]
    enough = len(usable) >= 2

    def hold(flag: bool) -> bool | None:
        return bool(flag) if enough else None

    # 1. hip and ankle angle curves nearly speed-independent
    pairs = {}
    worst = 0.0
    for i, a in enumerate(usable):
        for b in usable[i + 1:]:
            row = {}
            for role in ("stance", "swing"):
                for joint in ("hip", "ankle"):
                    d = steps[a]["angles_deg"][role][joint] - steps[b]["angles_deg"][role][joint]
                    rms = float(np.sqrt(np.mean(d ** 2)))
                    row[f"{role}_{joint}"] = rms
                    worst = max(worst, rms)
            pairs[f"{a}-{b}"] = row
    angle = {"pairs": pairs, "max": worst if pairs else None,
             "tolerance_deg": angle_tolerance_deg, "holds": hold(worst < angle_tolerance_deg),
             "trend": "hip and ankle angle curves nearly speed-independent"}
    # 2. swing knee peak flexion increasing with speed
    knee = {k: float(np.max(steps[k]["angles_deg"]["swing"]["knee"])) for k in usable}
    knee_check = {"per_speed": knee, "holds": hold(_increasing([knee[k] for k in usable])),
                  "trend": "swing knee peak flexion increases with speed"}
    # 3. peak knee and hip moments increasing with speed
    moments: dict[str, Any] = {}
    for joint in ("knee", "hip"):
        overall = {k: float(max(np.max(np.abs(steps[k]["moments_nm"][role][joint]))
                                for role in ("stance", "swing"))) for k in usable}
        detail = {}
        for role in ("stance", "swing"):
            for direction, sign in (("flexion", 1.0), ("extension", -1.0)):
                per = {k: float(max(0.0, np.max(sign * steps[k]["moments_nm"][role][joint])))
                       for k in usable}
                detail[f"{role}_{direction}"] = {
                    "per_speed": per, "holds": hold(_increasing([per[k] for k in usable]))}
        moments[joint] = {"per_speed": overall,
                          "holds": hold(_increasing([overall[k] for k in usable])),
                          "detail": detail}
    moments_check = {**moments, "trend": "peak knee and hip moments increase with speed",
                     "holds": (None if not enough else
                               bool(moments["knee"]["holds"] and moments["hip"]["holds"]))}
    return {"speeds": usable, "skipped": skipped, "hip_ankle_angle_rms_deg": angle,
            "swing_knee_peak_flexion_deg": knee_check, "peak_moments_nm": moments_check}
