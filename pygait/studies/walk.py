"""One walk from plain values: the assembly ``pygait walk``, the studies and the sweeps share.

A :class:`WalkSpec` says everything a walk needs (trial folder or the default walker,
passive parameters, references, prosthesis, number of steps) in plain values, so it can be
sent to another process. :func:`prepare` turns its subject, parameters and prosthesis into
a :class:`WalkSetup` (the subject, the parameter set with the prosthesis applied, the gait
plan and the initial state); :func:`run_walk` walks it (``pygait walk`` is :func:`run_walk`
of the command line's specification). :mod:`pygait.studies.sweep` runs many of them.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from pygait.plant.parameters import WALKING_DEFAULT

__all__ = ["WalkSpec", "WalkSetup", "prepare", "recorded_walk", "self_selected_references",
           "run_walk", "walk_settings", "STARTS"]

#: Where a walk may begin: at a single support's start in mid-gait (the plan's initial
#: state) or from quiet standing.
STARTS = ("mid-gait", "standing")


@dataclass(frozen=True)
class WalkSpec:
    """One walk, in plain values.

    Attributes
    ----------
    key : str
        Name of the run (file name of its row: letters, digits, ``._-``).
    trial : str or None
        Trial folder (or ``trial.toml``); ``None``: the embedded default walker.
    params : str
        Passive parameters, as ``pygait walk --params``.
    steps : int
        Number of steps.
    step_length, com_velocity : float, list of float or None
        References, one for every step or one per step (the last repeats; ``None``: the
        plan's own).
    prosthesis : str
        As ``pygait walk --prosthesis``.
    trunk : str
        Where a trial's scaled model folds the HAT, as ``pygait walk --trunk``
        (:func:`~pygait.subject.from_trial.subject_from_trial`).
    prior : str
        What the MPCs' regularisation pulls towards (:data:`~pygait.sim.plans.PRIORS`):
        ``"effort"`` (predictive: zero moments) or ``"measured"`` (the trial's moments).
    osim : str or None
        Without a trial: a scaled OpenSim model whose folded subject walks the embedded gait.
    mass, height : float or None
        Without a trial or model: Winter's tables at this mass (kg) and height (m).
    pushes : list of dict
        Forces on the plant's bodies, each in the plain form of
        :meth:`Push.to_dict <pygait.plant.disturbances.Push.to_dict>` (as ``pygait walk
        --push``).
    plant_mismatch : dict or None
        The plant's segments and passive parameters scaled (the plain form of
        :meth:`PlantMismatch.to_dict <pygait.plant.mismatch.PlantMismatch.to_dict>`, as
        ``pygait walk --plant-mismatch``).
    state_noise : dict or None
        Errors on what the controller measures (the plain form of
        :meth:`StateNoise.to_dict <pygait.control.state_noise.StateNoise.to_dict>`, as
        ``pygait walk --state-noise``).
    start : str
        Where the walk begins (:data:`STARTS`, ``pygait walk --start``): ``"mid-gait"``,
        the plan's initial state at a single support's start, or ``"standing"``, quiet
        standing, with a start phase before the first step.
    stop : bool
        End in quiet standing (``pygait walk --stop``).
    meta : dict
        Labels copied into the row (e.g. ``speed``, ``stiffness_nm_per_rad``).
    settings : dict
        Settings that differ from the defaults, in the nested plain form of
        :meth:`~pygait.control.settings.WalkSettings.to_dict` (:func:`walk_settings`).
    """

    key: str
    trial: str | None = None
    params: str = WALKING_DEFAULT
    steps: int = 2
    step_length: float | list[float] | None = None
    com_velocity: float | list[float] | None = None
    prosthesis: str = "none"
    trunk: str = "model"
    prior: str = "effort"
    osim: str | None = None
    mass: float | None = None
    height: float | None = None
    pushes: list[dict] = field(default_factory=list)
    plant_mismatch: dict | None = None
    state_noise: dict | None = None
    start: str = "mid-gait"
    stop: bool = False
    meta: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain ``dict`` (:meth:`from_dict` reads it back)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> WalkSpec:
        """Inverse of :meth:`to_dict`."""
        return cls(**data)

    def inputs(self) -> dict[str, Any]:
        """What the walk is asked to do, in plain values: every field but ``key``, ``meta``
        and ``settings`` (a walk JSON's ``walk`` object; its settings are the JSON's
        ``settings``)."""
        data = self.to_dict()
        for name in _NOT_INPUTS:
            data.pop(name)
        return data

    @classmethod
    def from_inputs(cls, data: Any, key: str = "walk") -> WalkSpec:
        """Inverse of :meth:`inputs`; what ``data`` leaves out keeps its default.

        Raises
        ------
        InputError
            ``data`` is not a mapping of :meth:`inputs`' names.
        """
        from pygait.core.errors import InputError

        if not isinstance(data, dict):
            raise InputError(f"a walk's inputs must be an object, got {type(data).__name__}")
        unknown = sorted(set(map(str, data)) - set(_INPUT_KINDS))
        if unknown:
            raise InputError(f"unknown walk input(s): {', '.join(unknown)}")
        for name, value in data.items():
            if not _INPUT_KINDS[name](value):
                raise InputError(f"walk input {name!r}: invalid value {value!r}")
        return cls(key=key, **data)


_NOT_INPUTS = ("key", "meta", "settings")


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _references(value) -> bool:
    values = value if isinstance(value, list) else [value]
    return value is None or (bool(values) and all(_number(v) and v > 0 for v in values))


# what each of WalkSpec.inputs() may hold in a walk JSON (their values are checked where
# they are used: the subject's, the parameters', the pushes' and the noise's own errors)
_INPUT_KINDS = {
    "trial": lambda v: v is None or isinstance(v, str),
    "params": lambda v: isinstance(v, str),
    "steps": lambda v: isinstance(v, int) and not isinstance(v, bool),
    "step_length": _references,
    "com_velocity": _references,
    "prosthesis": lambda v: isinstance(v, str),
    "trunk": lambda v: isinstance(v, str),
    "prior": lambda v: isinstance(v, str),
    "osim": lambda v: v is None or isinstance(v, str),
    "mass": lambda v: v is None or _number(v),
    "height": lambda v: v is None or _number(v),
    "pushes": lambda v: isinstance(v, list) and all(isinstance(p, dict) for p in v),
    "plant_mismatch": lambda v: v is None or isinstance(v, dict),
    "state_noise": lambda v: v is None or isinstance(v, dict),
    "start": lambda v: isinstance(v, str),
    "stop": lambda v: isinstance(v, bool),
}


def recorded_walk(path: str | os.PathLike) -> WalkSpec | None:
    """The walk a walk JSON records (its ``walk`` object, :meth:`WalkSpec.inputs`), or
    ``None`` for a file that records none (a settings TOML).

    Raises
    ------
    InputError
        A missing or unreadable file, or a ``walk`` object that is not a walk's inputs.
    """
    import json
    from pathlib import Path

    from pygait.core.errors import InputError

    path = Path(path)
    if path.suffix.lower() != ".json":
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{path}: not a walk JSON ({' '.join(str(exc).split())})") from None
    if not isinstance(data, dict) or "walk" not in data:
        return None
    try:
        return WalkSpec.from_inputs(data["walk"])
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def walk_settings(overrides: dict[str, Any] | None = None):
    """:class:`~pygait.control.settings.WalkSettings` from the nested plain values a
    :class:`WalkSpec` carries (:meth:`~pygait.control.settings.WalkSettings.from_dict`; what
    they leave out is the default).

    Raises
    ------
    InputError
        An unknown setting or an invalid value.
    """
    from pygait.control.settings import WalkSettings

    return WalkSettings.from_dict(overrides or {})


@dataclass
class WalkSetup:
    """A walker ready to walk: subject, parameters, gait plan and initial state."""

    subject: Any
    params: Any
    params_source: str
    plan: Any
    q0: np.ndarray
    v0: np.ndarray
    trial: Any = None
    prosthesis: tuple[str, str, float] | None = None  # kind, side, stiffness (resolved)
    phase_params: Any = None  # (phase, stance_side) -> params, for table2.3-phases


def prepare(trial: str | os.PathLike | None = None, params: str = WALKING_DEFAULT,
            prosthesis: str = "none", trunk: str = "model", prior: str = "effort",
            osim: str | os.PathLike | None = None, mass: float | None = None,
            height: float | None = None) -> WalkSetup:
    """Subject, parameters (with the prosthesis), plan and initial state, as ``pygait walk``.

    The subject is a trial's (its scaled model folded with its trunk as ``trunk`` says, or
    Winter's tables at its mass and height), or without a trial a scaled OpenSim model's
    (``osim``), Winter's tables at ``mass`` and ``height``, or the embedded default walker;
    without a trial it walks the embedded gait scaled to its leg length
    (:func:`~pygait.sim.plans.default_plan`). A packaged parameter set is carried over from
    the subject it was identified on to the walker (:meth:`PlantParameters.scaled
    <pygait.plant.parameters.PlantParameters.scaled>`).

    Raises
    ------
    InputError, DataError, ParameterError, SubjectError
        Bad parameters, prosthesis, trunk, prior, subject or trial (``pygait`` exit code 2).
    """
    from pygait.core.errors import InputError
    from pygait.model import HumanModel
    from pygait.plant.parameters import load_parameter_sets, parameter_reference
    from pygait.plant.prosthesis import (
        default_spring_stiffness,
        parse_prosthesis,
        prosthetic_parameters,
    )
    from pygait.sim.plans import PRIORS
    from pygait.subject.from_trial import TRUNK_POSTURES

    if trunk not in TRUNK_POSTURES:
        raise InputError(f"--trunk must be one of {', '.join(TRUNK_POSTURES)}, got {trunk!r}")
    if trunk == "trial" and trial is None:
        raise InputError("--trunk trial needs --trial (the embedded walker has no trunk joint)")
    if prior not in PRIORS:
        raise InputError(f"--prior must be one of {', '.join(PRIORS)}, got {prior!r}")
    if trial is not None and (osim is not None or mass is not None or height is not None):
        raise InputError("--trial brings its own subject: it cannot be combined with --osim, "
                         "--mass or --height")
    if osim is not None and mass is not None:
        raise InputError("--osim brings its own mass: it cannot be combined with --mass")
    if osim is None and (mass is None) != (height is None):
        raise InputError("give both --mass and --height (or --osim, or --trial)")
    if prior == "measured" and trial is None and (osim is not None or mass is not None):
        raise InputError("--prior measured needs a trial's moments or the embedded walker's")
    subject, trial_obj = _subject(trial, trunk, osim, mass, height)
    human = HumanModel(subject)
    parsed = parse_prosthesis(prosthesis)
    phase_params = None
    if params == "table2.3-phases":
        from pygait.plant.parameters import table_2_3_roles

        phase_params = table_2_3_roles
        sets, source = table_2_3_roles("ssp", "left"), "Table 2.3 per phase and role"
    else:
        sets, source = load_parameter_sets(params)
    if not hasattr(sets, "joints"):
        raise InputError("--params holds per-phase sets; walking needs one set for the "
                         "whole cycle")
    reference = parameter_reference(params)
    if reference is not None:
        ratios = (subject.mass / reference[0], subject.leg_length / reference[1])
        sets = sets.scaled(*ratios)
        if phase_params is not None:
            base = phase_params

            def phase_params(kind, stance, _base=base, _ratios=ratios):
                return _base(kind, stance).scaled(*_ratios)
        source += f", carried over from {reference[0]:g} kg and {reference[1]:.3f} m leg"
    if parsed is not None:
        kind, side, stiffness = parsed
        if stiffness is None:
            stiffness = default_spring_stiffness(subject.mass, subject.height)
            parsed = (kind, side, stiffness)
        sets = prosthetic_parameters(sets, side, stiffness)
        if phase_params is not None:
            phase_params = prosthetic_parameters(phase_params, side, stiffness)
    if trial_obj is not None:
        from pygait.sim.initial_state import initial_state_from_trial
        from pygait.sim.plans import plan_from_trial

        plan = plan_from_trial(trial_obj, human, sets, prior=prior)
        q0, v0, _ = initial_state_from_trial(trial_obj, human, sets)
    else:
        from pygait.sim.initial_state import initial_state_on_ground
        from pygait.sim.plans import default_plan

        plan, coordinates, rates = default_plan(subject, prior=prior)
        q0, v0 = initial_state_on_ground(human, coordinates, rates, sets, plan.first_stance)
    return WalkSetup(subject, sets, source, plan, q0, v0, trial_obj, parsed, phase_params)


def _subject(trial, trunk, osim, mass, height):
    """``(subject, trial object or None)`` of :func:`prepare`'s arguments."""
    if trial is not None:
        from pygait.data import Trial
        from pygait.subject.from_trial import subject_from_trial

        trial_obj = Trial.load(trial)
        return subject_from_trial(trial_obj, trunk=trunk), trial_obj
    if osim is not None:
        from pygait.subject.osim_model import subject_from_osim

        return subject_from_osim(osim, height=height), None
    if mass is not None:
        from pygait.subject.anthropometry import Subject

        return Subject.winter(mass, height), None
    from pygait.model import default_subject

    return default_subject(), None


def self_selected_references(trial: str | os.PathLike | None = None, trunk: str = "model"):
    """The subject's self-selected references (:func:`pygait.studies.speeds.self_selected`)
    from a trial's plan (its subject's HAT folded as ``trunk`` says, :func:`prepare`), or
    from the default plan without one."""
    from pygait.studies.speeds import self_selected

    return self_selected(prepare(trial, trunk=trunk).plan)


def run_walk(spec: WalkSpec, settings=None,
             progress: Callable[[float, str], None] | None = None,
             viewer: Callable[[str], Callable] | None = None):
    """Walk one specification (as ``pygait walk``); returns the :class:`WalkResult`.

    Parameters
    ----------
    spec : WalkSpec
        The walk.
    settings : pygait.control.settings.WalkSettings, optional
        The walk's settings (default: :func:`walk_settings` of ``spec.settings``).
    progress : callable, optional
        ``progress(fraction, message)`` as :meth:`pygait.sim.walker.Walker.walk`.
    viewer : callable, optional
        ``viewer(urdf)`` with the plant's URDF returns the walk's ``watch``
        (:meth:`pygait.sim.walker.Walker.walk`; ``pygait walk --live`` passes
        :class:`~pygait.viz.live.LiveView`).

    Returns
    -------
    WalkResult
        Its summary is the ``pygait walk --json`` object (with ``params_source``,
        ``prosthesis``, ``subject``, the spec's :meth:`~WalkSpec.inputs` as ``walk`` and,
        with a trial, the RMSE tables and ``trial``).
    """
    from pygait.control.state_noise import StateNoise
    from pygait.core.errors import InputError
    from pygait.plant.disturbances import Push
    from pygait.plant.mismatch import PlantMismatch
    from pygait.sim.plans import controller_inputs
    from pygait.sim.walker import Walker

    if spec.steps < 1:
        raise InputError(f"steps must be >= 1, got {spec.steps}")
    if spec.start not in STARTS:
        raise InputError(f"--start must be one of {', '.join(STARTS)}, got {spec.start!r}")
    standing = spec.start == "standing"
    pushes = [Push.from_dict(push) for push in spec.pushes]
    mismatch = (None if spec.plant_mismatch is None
                else PlantMismatch.from_dict(spec.plant_mismatch))
    noise = None if spec.state_noise is None else StateNoise.from_dict(spec.state_noise)
    if settings is None:
        settings = walk_settings(spec.settings)
    setup = prepare(spec.trial, spec.params, spec.prosthesis, spec.trunk, spec.prior,
                    spec.osim, spec.mass, spec.height)
    plan = setup.plan.with_references(spec.step_length, spec.com_velocity)
    walker = Walker(setup.subject, setup.params, settings,
                    prosthesis_side=setup.prosthesis[1] if setup.prosthesis else None,
                    phase_params=setup.phase_params, plant_mismatch=mismatch)
    q0, v0 = walker.standing_state(plan) if standing else (setup.q0, setup.v0)
    result = walker.walk(q0, v0, plan, steps=spec.steps, progress=progress,
                         pushes=pushes, state_noise=noise, stop=spec.stop,
                         watch=None if viewer is None else viewer(walker.plant_human.urdf),
                         from_standing=standing)
    summary = dict(result.summary)
    summary["params_source"] = setup.params_source
    summary["prosthesis"] = spec.prosthesis
    summary["prosthesis_stiffness_nm_per_rad"] = (setup.prosthesis[2] if setup.prosthesis
                                                  else None)
    summary["subject"] = setup.subject.name
    summary["trunk"] = spec.trunk if setup.trial is not None else None
    summary["prior"] = spec.prior
    summary["walk"] = spec.inputs()
    summary["controller_inputs"] = controller_inputs(spec.prior, standing)
    summary["start"] = {"kind": spec.start, **(summary.get("start") or {})}
    summary["references"] = reference_summary(summary["steps"])
    # a walk from standing has no counterpart in a trial that walks from mid-gait
    if setup.trial is not None and not standing:
        from pygait.analysis.compare import compare_with_trial

        summary.update(compare_with_trial(result, setup.trial))
    if setup.trial is not None:
        summary["trial"] = setup.trial.name
    result.summary = summary
    return result


def reference_summary(steps: list[dict]) -> dict:
    """The walk JSON's ``references``: the largest reference error (%) and how many of the
    step-length and COM-velocity errors are within 0.5 % (``[k, n]``)."""
    errors = [abs(step[key]["error_pct"]) for step in steps
              for key in ("step_length", "com_velocity") if key in step]
    return {"max_abs_error_pct": max(errors, default=0.0),
            "within_0_5_pct": [sum(e <= 0.5 for e in errors), len(errors)]}
