"""Every setting of a walk, in one place: typed, nested, checked when made.

:class:`WalkSettings` holds the controller's settings per part of Fig. 5.1 (single support,
double support, PD loops, solver) and the simulation's own. Each dataclass checks its values
in ``__post_init__``, so an invalid setting is an :class:`~pygait.core.errors.InputError`
wherever it comes from (Python, ``pygait walk --config``, a study's specification).
:meth:`WalkSettings.from_dict` reads the nested plain form that :meth:`WalkSettings.to_dict`
writes (a walk JSON's ``settings``), and :func:`load_settings` reads it from a TOML file or a
walk JSON.

The defaults and why they are what they are: docs/mpc.md; alternatives that were measured
and not kept: docs/decisions.md.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from pygait.control.laguerre import Laguerre
from pygait.core.errors import InputError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["SingleSupportSettings", "DoubleSupportSettings", "PDSettings", "SolverSettings",
           "SimulationSettings", "WalkSettings", "load_settings"]


def _number(owner: str, name: str, value, low: float = -math.inf, high: float = math.inf,
            low_open: bool = False) -> float:
    """``value`` as a float within ``[low, high]`` (``(low, high]`` with ``low_open``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{owner}.{name} must be a number, got {value!r}")
    value = float(value)
    below = value <= low if low_open else value < low
    if not math.isfinite(value) or below or value > high:
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}]"
        raise InputError(f"{owner}.{name} must be a finite number in {interval}, got {value!r}")
    return value


def _moments(owner: str, name: str, value, count: int = 4) -> tuple[float, ...]:
    """``count`` finite moments > 0 (units of m g L)."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != count:
        raise InputError(f"{owner}.{name} must be {count} moments (m g L), got {value!r}")
    return tuple(_number(owner, name, v, 0.0, low_open=True) for v in value)


def _basis(owner: str, value) -> Laguerre:
    if isinstance(value, Laguerre):
        return value
    if isinstance(value, dict) and set(value) == {"a", "order"}:
        order = value["order"]
        if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= 12:
            raise InputError(f"{owner}.basis.order must be an integer 1-12, got {order!r}")
        a = _number(owner, "basis.a", value["a"], 0.0, 0.999)
        return Laguerre(a, order)
    raise InputError(f"{owner}.basis must be {{a, order}}, got {value!r}")


@dataclass(frozen=True)
class SingleSupportSettings:
    """The single support's end-point MPC (Eq. 5.5).

    Attributes
    ----------
    basis : Laguerre
        The Laguerre basis of every controlled moment (pole ``a``, ``order`` functions).
    max_moments : tuple of float
        Moment bounds in units of the subject's ``m g L``
        (:class:`~pygait.control.scale.BodyScale`): stance ankle, swing hip, swing knee,
        swing ankle.
    touchdown_band : float
        At the plan's end the swing heel is between the ground and this far above it (m).
    """

    basis: Laguerre = field(default_factory=lambda: Laguerre(0.9, 6))
    max_moments: tuple[float, float, float, float] = (0.294, 0.220, 0.220, 0.118)
    touchdown_band: float = 0.003

    def __post_init__(self) -> None:
        owner = "ssp"
        object.__setattr__(self, "basis", _basis(owner, self.basis))
        object.__setattr__(self, "max_moments", _moments(owner, "max_moments",
                                                         self.max_moments))
        object.__setattr__(self, "touchdown_band", _number(
            owner, "touchdown_band", self.touchdown_band, 0.0, 0.1, low_open=True))


@dataclass(frozen=True)
class DoubleSupportSettings:
    """The double support's end-point MPC (Eq. 5.6) and when the phase ends.

    Attributes
    ----------
    basis : Laguerre
        The Laguerre basis of every controlled moment.
    max_moments : tuple of float
        Moment bounds in units of ``m g L``: trailing ankle, trailing knee, leading knee,
        leading ankle.
    lead_knee_max_deg : float
        The leading knee's flexion stays below this at every predicted sample (deg): it is
        the next single support's stance knee.
    min_lead_load : float
        Weight acceptance: at the phase end the leading foot carries at least this fraction
        of the body weight.
    end_range : tuple of float
        The MPC chooses the phase's end within these multiples of its planned duration.
    """

    basis: Laguerre = field(default_factory=lambda: Laguerre(0.7, 6))
    max_moments: tuple[float, float, float, float] = (0.367, 0.294, 0.176, 0.176)
    lead_knee_max_deg: float = 35.0
    min_lead_load: float = 0.5
    end_range: tuple[float, float] = (0.75, 1.5)

    def __post_init__(self) -> None:
        owner = "dsp"
        object.__setattr__(self, "basis", _basis(owner, self.basis))
        object.__setattr__(self, "max_moments", _moments(owner, "max_moments",
                                                         self.max_moments))
        object.__setattr__(self, "lead_knee_max_deg", _number(
            owner, "lead_knee_max_deg", self.lead_knee_max_deg, 0.0, 180.0, low_open=True))
        object.__setattr__(self, "min_lead_load", _number(
            owner, "min_lead_load", self.min_lead_load, 0.0, 1.0))
        end = self.end_range
        if isinstance(end, (str, bytes)) or not hasattr(end, "__len__") or len(end) != 2:
            raise InputError(f"dsp.end_range must be two multiples (low, high), got {end!r}")
        lo = _number(owner, "end_range", end[0], 0.0, 1.0, low_open=True)
        hi = _number(owner, "end_range", end[1], 1.0, 4.0)
        object.__setattr__(self, "end_range", (lo, hi))


@dataclass(frozen=True)
class PDSettings:
    """The PD loops (Sec. 5.5): the HAT upright (stance hip; both hips in double support)
    and the stance knee at its reference in single support.

    Attributes
    ----------
    hat_kp, hat_kd : float
        HAT pitch loop gains, per rad and per rad/s, in units of ``m g L`` and ``m g L
        sqrt(L / g)`` (:class:`~pygait.control.scale.BodyScale`).
    knee_kp, knee_kd : float
        Stance-knee loop gains, in the same units.
    knee_ramp : float
        Time constant (s) with which the stance-knee reference moves from the knee angle at
        the single support's start to its target.
    """

    hat_kp: float = 2.20
    hat_kd: float = 0.706
    knee_kp: float = 7.35
    knee_kd: float = 0.376
    knee_ramp: float = 0.05

    def __post_init__(self) -> None:
        for name in ("hat_kp", "hat_kd", "knee_kp", "knee_kd"):
            object.__setattr__(self, name, _number("pd", name, getattr(self, name), 0.0))
        object.__setattr__(self, "knee_ramp", _number("pd", "knee_ramp", self.knee_ramp, 0.0,
                                                      1.0, low_open=True))


@dataclass(frozen=True)
class SolverSettings:
    """The MPCs' NLP and its Gauss-Newton SQP.

    Attributes
    ----------
    max_iter : int
        SQP iterations per solve.
    effort_weight : float
        Weight of the regularisation that makes each NLP's optimum unique.
    """

    max_iter: int = 8
    effort_weight: float = 1e-3

    def __post_init__(self) -> None:
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, int) \
                or not 1 <= self.max_iter <= 1000:
            raise InputError(f"solver.max_iter must be an integer 1-1000, got "
                             f"{self.max_iter!r}")
        object.__setattr__(self, "effort_weight", _number(
            "solver", "effort_weight", self.effort_weight, 0.0))


@dataclass(frozen=True)
class SimulationSettings:
    """The closed loop around the plant: when a walk has failed, the plant's accuracy, and
    how the walk is computed.

    Attributes
    ----------
    overrun : float
        A single support may last this multiple of its planned duration; without a
        touch-down by then the walk is ``"infeasible"``.
    fall_height : float
        The walk has fallen when the pelvis drops below this fraction of its standing
        height.
    tolerance : float
        The plant integrator's error tolerance.
    reference_tolerance_pct : float
        A completed walk that misses a reference by more than this (%) is ``"infeasible"``.
    record_every : int
        The walk's result keeps every this-many-th MPC sample (and the last): 1 keeps them
        all; a long walk bounds its memory with more. The step reports, the MPC statistics
        and the per-sample solve records are complete either way.
    compiled : bool
        Evaluate the MPCs' prediction models as compiled C code, built with the system's C
        compiler and cached in ``$PYGAIT_CACHE`` (:mod:`pygait.control.compiled`); with
        ``False``, or where no compiler is found, they are interpreted (slower; the plans
        agree to the solver's tolerance).
    """

    overrun: float = 1.3
    fall_height: float = 0.7
    tolerance: float = 1e-6
    reference_tolerance_pct: float = 5.0
    record_every: int = 1
    compiled: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "overrun", _number("simulation", "overrun", self.overrun,
                                                    1.0, 5.0))
        object.__setattr__(self, "fall_height", _number(
            "simulation", "fall_height", self.fall_height, 0.0, 1.0, low_open=True))
        object.__setattr__(self, "tolerance", _number(
            "simulation", "tolerance", self.tolerance, 0.0, 1e-2, low_open=True))
        object.__setattr__(self, "reference_tolerance_pct", _number(
            "simulation", "reference_tolerance_pct", self.reference_tolerance_pct, 0.0,
            low_open=True))
        every = self.record_every
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise InputError(f"simulation.record_every must be an integer >= 1, got "
                             f"{every!r}")
        if not isinstance(self.compiled, bool):
            raise InputError(f"simulation.compiled must be true or false, got "
                             f"{self.compiled!r}")


_PARTS = {"ssp": SingleSupportSettings, "dsp": DoubleSupportSettings, "pd": PDSettings,
          "solver": SolverSettings, "simulation": SimulationSettings}


@dataclass(frozen=True)
class WalkSettings:
    """All settings of a walk (defaults: docs/mpc.md).

    Attributes
    ----------
    ssp : SingleSupportSettings
    dsp : DoubleSupportSettings
    pd : PDSettings
    solver : SolverSettings
    simulation : SimulationSettings
    """

    ssp: SingleSupportSettings = field(default_factory=SingleSupportSettings)
    dsp: DoubleSupportSettings = field(default_factory=DoubleSupportSettings)
    pd: PDSettings = field(default_factory=PDSettings)
    solver: SolverSettings = field(default_factory=SolverSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)

    def __post_init__(self) -> None:
        for name, kind in _PARTS.items():
            if not isinstance(getattr(self, name), kind):
                raise InputError(f"settings.{name} must be a {kind.__name__}")

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The nested plain form (:meth:`from_dict` reads it back)."""
        out = {}
        for name in _PARTS:
            part = getattr(self, name)
            values = {}
            for f in fields(part):
                value = getattr(part, f.name)
                if isinstance(value, Laguerre):
                    value = {"a": value.a, "order": value.order}
                elif isinstance(value, tuple):
                    value = list(value)
                values[f.name] = value
            out[name] = values
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None, base: WalkSettings | None = None
                  ) -> WalkSettings:
        """Settings from their nested plain form; what ``data`` leaves out is ``base``'s
        (default: the defaults).

        Raises
        ------
        InputError
            An unknown part or setting, or an invalid value (the message names it).
        """
        base = base or cls()
        if data is None:
            return base
        if not isinstance(data, dict):
            raise InputError(f"settings must be a table of parts, got {type(data).__name__}")
        unknown = sorted(set(data) - set(_PARTS))
        if unknown:
            raise InputError(f"unknown settings part(s) {', '.join(unknown)}; expected "
                             f"{', '.join(_PARTS)}")
        parts = {}
        for name, kind in _PARTS.items():
            given = data.get(name, {})
            if not isinstance(given, dict):
                raise InputError(f"settings.{name} must be a table, got {given!r}")
            known = {f.name for f in fields(kind)}
            bad = sorted(set(given) - known)
            if bad:
                raise InputError(f"unknown setting(s) {', '.join(f'{name}.{b}' for b in bad)};"
                                 f" {name} has {', '.join(sorted(known))}")
            current = getattr(base, name)
            values = {f.name: getattr(current, f.name) for f in fields(kind)}
            values.update({k: tuple(v) if isinstance(v, list) else v
                           for k, v in given.items()})
            parts[name] = kind(**values)
        return cls(**parts)


def load_settings(path: str | Path, base: WalkSettings | None = None) -> WalkSettings:
    """Settings from a TOML file (tables ``[ssp]``, ``[dsp]``, ``[pd]``, ``[solver]``,
    ``[simulation]``) or from a walk JSON (its ``settings``), over ``base``.

    Raises
    ------
    InputError
        A missing or unreadable file, or invalid settings in it.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"settings file not found: {path}")
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(path.read_text())
            # a walk JSON (its settings; a hand-written one may give only its walk)
            if isinstance(data, dict) and ("settings" in data or "walk" in data):
                data = data.get("settings", {})
        else:
            data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{path}: not a settings file ({' '.join(str(exc).split())})"
                         ) from None
    try:
        return WalkSettings.from_dict(data, base)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
