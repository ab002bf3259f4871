"""A trial manifest (``trial.toml``) written from the OpenSim files of a folder.

:func:`init_trial` is ``pygait trial init``: it finds a folder's scaled model (``.osim``),
inverse kinematics, inverse dynamics and ground reactions (``.mot`` / ``.sto``, told apart by
their columns) and its ``ExternalLoads`` XML, guesses what the manifest needs, checks that
the trial loads, and writes the manifest. Each guess comes with the reason for it:

* ``grf_columns``: from the ``ExternalLoads`` XML (the body each force is applied to,
  :func:`~pygait.data.external_loads.foot_prefixes`); without one, from the GRF file's two
  column prefixes, the right foot being the one whose loaded centre of pressure lies
  further right (OpenSim's +z).
* ``[coordinates]``: the knee's sign from the model's ``knee_angle_r`` range
  (:func:`~pygait.subject.osim_model.knee_flexion_sign`: gait2354, gait2392 and
  gait10dof18musc measure flexion negative, so ``knee_angle_r = "-knee_angle_r"``;
  Rajagopal positive); without a model or a telling range, from the kinematics (a walking
  knee spends most of its time flexed: the sign of the column's median).
* ``mass``: the sum of the model's body masses; ``height``: a top-of-head marker's height
  above the soles, or the leg length over Winter's hip-height fraction
  (:func:`~pygait.subject.osim_model.standing_height`). Both can be given instead.
* ``treadmill_speed``: only ever given; a trial that looks like treadmill walking
  (:meth:`~pygait.data.trial.Trial.progression`) without it is refused, naming the option.

Paths in the manifest are relative to the manifest's folder when the files lie inside it,
absolute otherwise, so a manifest can be written outside a read-only data folder.
"""

from __future__ import annotations

import json
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pygait.core.coordinates import resolve_mapping
from pygait.core.errors import DataError, InputError, SubjectError
from pygait.core.files import write_text_atomic
from pygait.core.sides import SIDES
from pygait.data.external_loads import foot_prefixes, read_external_loads
from pygait.data.opensim_io import Table, read_table
from pygait.data.trial import Trial, looks_like_treadmill
from pygait.subject.osim_model import (
    OsimModel,
    knee_flexion_sign,
    read_osim,
    standing_height,
)

__all__ = ["Guess", "TrialInit", "init_trial", "manifest_text", "classify_table",
           "grf_prefixes", "feet_from_cop", "writable", "MANIFEST"]

MANIFEST = "trial.toml"
#: Columns that make a table a kinematics file (inverse kinematics of a gait model).
_KINEMATIC_COLUMNS = ("pelvis_tx", "pelvis_ty", "pelvis_tilt", "hip_flexion_r", "ankle_angle_r")


@dataclass(frozen=True)
class Guess:
    """One value of the manifest and why it is what it is.

    Attributes
    ----------
    key : str
        The manifest key (``grf_columns.right``, ``coordinates.knee_angle_r``, ...).
    value : object
        Its value.
    reason : str
        One line: where it came from.
    """

    key: str
    value: object
    reason: str

    def __str__(self) -> str:
        value = json.dumps(self.value) if isinstance(self.value, str) else f"{self.value:g}"
        return f"{self.key} = {value}: {self.reason}"


@dataclass
class TrialInit:
    """What :func:`init_trial` wrote.

    Attributes
    ----------
    manifest : pathlib.Path
        The manifest written.
    guesses : list of Guess
        Every value with its reason, in manifest order.
    trial : pygait.data.Trial
        The trial as the manifest loads it.
    """

    manifest: Path
    guesses: list[Guess] = field(default_factory=list)
    trial: Trial | None = None


def classify_table(table: Table) -> str | None:
    """What an OpenSim table holds, from its columns.

    Returns
    -------
    str or None
        ``"moments"`` (inverse dynamics: ``*_moment`` columns), ``"grf"`` (a prefix with
        ``vx``, ``vy``, ``vz``, ``px``, ``py``, ``pz`` columns), ``"kinematics"`` (a gait
        model's coordinates: ``pelvis_tx``, ``pelvis_ty``, ``pelvis_tilt``, ``hip_flexion_r``,
        ``ankle_angle_r``), or ``None``.
    """
    cols = set(table.columns)
    if sum(c.endswith("_moment") for c in cols) >= 3:
        return "moments"
    if grf_prefixes(table):
        return "grf"
    if all(c in cols for c in _KINEMATIC_COLUMNS):
        return "kinematics"
    return None


def grf_prefixes(table: Table) -> list[str]:
    """Column prefixes of a GRF table that have all of ``vx|vy|vz|px|py|pz``, in column order."""
    cols = set(table.columns)
    out = []
    for c in table.columns:
        if c.endswith("vx"):
            pre = c[:-2]
            if all(pre + s in cols for s in ("vy", "vz", "px", "py", "pz")) and pre not in out:
                out.append(pre)
    return out


def writable(folder: Path) -> bool:
    """Whether ``folder`` may be written in: the process may, and the folder has a write bit
    (a folder without one is read-only data, even to root, who may write anyway)."""
    try:
        mode = folder.stat().st_mode
    except OSError:
        return False
    return os.access(folder, os.W_OK) and bool(stat.S_IMODE(mode) & 0o222)


def _resolve(path: str | os.PathLike[str] | None, folder: Path, option: str) -> Path | None:
    """A given file: as given (relative to the working directory), else inside ``folder``."""
    if path is None:
        return None
    p = Path(path)
    for candidate in (p, folder / p):
        if candidate.is_file():
            return candidate.resolve()
    raise InputError(f"{option}: file not found: {p} (nor in {folder})")


def _one(candidates: list[Path], what: str, option: str, folder: Path) -> Path | None:
    if len(candidates) == 1:
        return candidates[0]
    if not candidates:
        return None
    names = ", ".join(c.name for c in candidates)
    raise InputError(f"{folder}: several {what} ({names}): choose one with {option}")


def _in_manifest(path: Path, base: Path) -> str:
    """``path`` relative to ``base`` if it lies inside it, else absolute."""
    path, base = path.resolve(), base.resolve()
    try:
        return path.relative_to(base).as_posix()
    except ValueError:
        return str(path)


def manifest_text(values: dict, reasons: dict[str, str] | None = None) -> str:
    """A ``trial.toml`` with ``values`` (top-level scalars, then the ``grf_columns`` and
    ``coordinates`` tables) and each key's reason as a comment above it."""
    reasons = reasons or {}

    def scalar(v) -> str:
        if isinstance(v, str):
            return json.dumps(v)  # a TOML basic string (ASCII, JSON's escapes)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
            raise ValueError(f"not a manifest value: {v!r}")
        return repr(float(v))

    lines = ["# Gait trial manifest (pygait trial init; format: the trial manifest of pygait's",
             "# design reference). Each value's comment says where it came from."]
    tables = {k: v for k, v in values.items() if isinstance(v, dict)}
    for key, value in values.items():
        if key in tables:
            continue
        if key in reasons:
            lines.append(f"# {reasons[key]}")
        lines.append(f"{key} = {scalar(value)}")
    for table, entries in tables.items():
        if not entries:
            continue
        lines += ["", f"[{table}]"]
        for key, value in entries.items():
            full = f"{table}.{key}"
            if full in reasons:
                lines.append(f"# {reasons[full]}")
            lines.append(f"{key} = {scalar(value)}")
    return "\n".join(lines) + "\n"


def _knee_guess(model: OsimModel | None, kinematics: Table, side: str) -> tuple[float, str]:
    """The sign of ``knee_angle_<side>``'s flexion and why."""
    column = f"knee_angle_{side}"
    if model is not None:
        sign, reason = knee_flexion_sign(model, side)
        if sign is not None:
            return sign, f"the model's {reason}"
    else:
        reason = "no model"
    if not kinematics.has_column(column):
        return 1.0, f"{reason}; no {column} column either: taken as flexion positive"
    median = float(np.median(kinematics.column(column)))
    sign = -1.0 if median < 0 else 1.0
    return sign, (f"{reason}; {column}'s median over the trial is {median:+.1f}"
                  f"{' deg' if kinematics.in_degrees else ''} (a walking knee is mostly "
                  f"flexed): flexion {'negative' if sign < 0 else 'positive'}")


def feet_from_cop(table: Table, prefixes: list[str], name: str) -> tuple[dict, str]:
    """Right and left of two GRF column prefixes, and why: the right foot's loaded centre of
    pressure (above half its peak vertical force) lies further right (OpenSim's +z).

    Returns
    -------
    prefixes : dict
        ``{"right": prefix, "left": prefix}``.
    reason : str
        One line.
    """
    lateral = {}
    for pre in prefixes:
        fz, pz = table.column(pre + "vy"), table.column(pre + "pz")
        loaded = fz > 0.5 * max(float(fz.max()), 1e-9)
        lateral[pre] = float(np.median(pz[loaded]))
    right, left = sorted(prefixes, key=lambda p: -lateral[p])  # OpenSim z points right
    return ({"right": right, "left": left},
            f"no ExternalLoads XML: {name}'s loaded centre of pressure of {right} lies "
            f"{lateral[right] - lateral[left]:.3f} m right of {left}'s")


def init_trial(folder: str | os.PathLike[str], *, model: str | os.PathLike | None = None,
               kinematics: str | os.PathLike | None = None,
               moments: str | os.PathLike | None = None, grf: str | os.PathLike | None = None,
               external_loads: str | os.PathLike | None = None,
               treadmill_speed: float | None = None, mass: float | None = None,
               height: float | None = None, name: str | None = None,
               out: str | os.PathLike | None = None, force: bool = False,
               origins: dict[str, str] | None = None) -> TrialInit:
    """Write a trial manifest for the OpenSim files in ``folder``.

    Parameters
    ----------
    folder : path-like
        Folder with the trial's files.
    model, kinematics, moments, grf, external_loads : path-like, optional
        The scaled model, inverse kinematics, inverse dynamics, GRF and ``ExternalLoads``
        XML, where the folder has several candidates or they lie elsewhere (a relative path
        is looked up from the working directory, then in ``folder``). Otherwise each is
        the folder's only file of its kind (the model optional, the XML optional).
    treadmill_speed : float, optional
        Belt speed (m/s) of a treadmill trial; 0 states over-ground walking.
    mass, height : float, optional
        kg and m, instead of the model's.
    name : str, optional
        Trial name; default the folder's name.
    out : path-like, optional
        The manifest to write (a folder: its ``trial.toml``); default ``folder/trial.toml``.
    force : bool
        Replace an existing manifest.
    origins : dict, optional
        ``"model"|"kinematics"|"moments"|"grf"|"mass"|"height"`` -> where a given value
        came from, for its reason (default: the option that gave it).

    Returns
    -------
    TrialInit

    Raises
    ------
    InputError
        No folder, a missing or ambiguous file, an existing manifest without ``force``, a
        bad number, no mass or height without a model, or a trial that looks like treadmill
        walking without ``treadmill_speed``.
    DataError, SubjectError
        Files that do not load as a trial (the message names the file and the problem).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"trial folder not found: {folder}")
    target = Path(out) if out is not None else folder / MANIFEST
    if target.is_dir():
        target = target / MANIFEST
    if not target.parent.is_dir():
        raise InputError(f"--out: output folder does not exist: {target.parent}")
    if target.exists() and not force:
        raise InputError(f"{target} exists: pass --force to replace it")
    if not writable(target.parent):
        raise InputError(f"cannot write in {target.parent} (read-only): give the manifest's "
                         "path with --out")
    if treadmill_speed is not None and not (np.isfinite(treadmill_speed)
                                            and treadmill_speed >= 0):
        raise InputError(f"--treadmill-speed must be a speed >= 0 m/s, got {treadmill_speed:g}")
    for value, option in ((mass, "--mass"), (height, "--height")):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise InputError(f"{option} must be positive, got {value:g}")

    guesses: dict[str, Guess] = {}
    origins = dict(origins or {})

    def guess(key: str, value, reason: str) -> None:
        guesses[key] = Guess(key, value, reason)

    # ---- files
    files = sorted(p for p in folder.iterdir() if p.is_file())
    given = {"model": _resolve(model, folder, "--model"),
             "kinematics": _resolve(kinematics, folder, "--ik"),
             "moments": _resolve(moments, folder, "--id"),
             "grf": _resolve(grf, folder, "--grf"),
             "xml": _resolve(external_loads, folder, "--external-loads")}
    tables: dict[Path, Table] = {}
    kinds: dict[str, list[Path]] = {"kinematics": [], "moments": [], "grf": []}
    for p in files:
        if p.suffix.lower() in (".mot", ".sto"):
            try:
                table = read_table(p)
            except DataError:
                continue  # not a table pygait reads: not a candidate
            kind = classify_table(table)
            if kind is not None:
                tables[p.resolve()] = table
                kinds[kind].append(p.resolve())
    xmls = []
    for p in files:
        if p.suffix.lower() == ".xml":
            try:
                read_external_loads(p)
            except DataError:
                continue
            xmls.append(p.resolve())

    chosen: dict[str, Path] = {}
    options = {"kinematics": "--ik", "moments": "--id", "grf": "--grf"}
    labels = {"kinematics": "inverse-kinematics file", "moments": "inverse-dynamics file",
              "grf": "ground-reaction file"}
    columns_of = {"kinematics": "a gait model's coordinate columns",
                  "moments": "*_moment columns",
                  "grf": "prefix + vx|vy|vz|px|py|pz columns"}
    xml = given["xml"] or _one(xmls, "ExternalLoads files", "--external-loads", folder)
    xml_datafile = read_external_loads(xml)[1] if xml is not None else ""
    for kind in ("kinematics", "moments", "grf"):
        if given[kind] is not None:
            chosen[kind] = given[kind]
            guess(kind, "", origins.get(kind, f"given ({options[kind]})"))
            continue
        candidates = kinds[kind]
        if kind == "grf" and len(candidates) > 1 and xml_datafile:
            named = [c for c in candidates if c.name == Path(xml_datafile).name]
            if len(named) == 1:
                chosen[kind] = named[0]
                guess(kind, "", f"the datafile of {xml.name}")
                continue
        found = _one(candidates, labels[kind] + "s", options[kind], folder)
        if found is None:
            raise InputError(f"{folder}: no {labels[kind]} (.mot/.sto with "
                             f"{columns_of[kind]}): give one with {options[kind]}")
        chosen[kind] = found
        guess(kind, "", f"the folder's only {labels[kind]} ({columns_of[kind]})")
    if given["model"] is not None:
        model_path = given["model"]
        model_reason = origins.get("model", "given (--model)")
    else:
        osims = [p.resolve() for p in files if p.suffix.lower() == ".osim"]
        model_path = _one(osims, "OpenSim models", "--model", folder)
        model_reason = "the folder's only .osim file"
    read = {k: tables.get(v) or read_table(v) for k, v in chosen.items()}

    # ---- subject
    osim = read_osim(model_path) if model_path is not None else None
    if mass is None:
        if osim is None:
            raise InputError(f"{folder}: no model (.osim) to take the mass from: give --mass")
        mass = float(sum(b.mass for b in osim.bodies.values()))
        mass_reason = f"the sum of the model's {len(osim.bodies)} body masses"
    else:
        mass_reason = origins.get("mass", "given (--mass)")
    if height is None:
        if model_path is None:
            raise InputError(f"{folder}: no model (.osim) to take the height from: give "
                             "--height")
        try:
            height, height_reason = standing_height(osim)
        except SubjectError as exc:
            raise InputError(f"cannot derive the height from the model ({exc}): give "
                             "--height") from None
    else:
        height_reason = origins.get("height", "given (--height)")

    # ---- feet
    grf_table = read["grf"]
    prefixes = grf_prefixes(grf_table)
    if xml is not None:
        feet = foot_prefixes(xml)
        columns = {}
        for side in SIDES:
            pre = feet[side].prefix
            if pre not in prefixes:
                raise DataError(f"{xml}: the {side} foot's columns {pre}vx... are not in "
                                f"{chosen['grf'].name} (prefixes found: "
                                f"{', '.join(prefixes) or 'none'})")
            columns[side] = pre
            guess(f"grf_columns.{side}", pre, f"{xml.name} applies {feet[side].force_identifier}"
                                              f"/{feet[side].point_identifier} to "
                                              f"{feet[side].body}")
    else:
        if len(prefixes) != 2:
            raise InputError(f"{chosen['grf']}: {len(prefixes)} force prefixes "
                             f"({', '.join(prefixes) or 'none'}) and no ExternalLoads XML to "
                             "say which acts on which foot: give --external-loads")
        columns, reason = feet_from_cop(grf_table, prefixes, chosen["grf"].name)
        for side in SIDES:
            guess(f"grf_columns.{side}", columns[side], reason)

    # ---- coordinates
    coordinates = {}
    for side in ("r", "l"):
        sign, knee_reason = _knee_guess(osim, read["kinematics"], side)
        column = f"{'-' if sign < 0 else ''}knee_angle_{side}"
        if sign < 0:
            coordinates[f"knee_angle_{side}"] = column
        guess(f"coordinates.knee_angle_{side}", column, knee_reason)

    # ---- check that it loads, then the treadmill
    trial_name = name or folder.resolve().name
    trial = Trial(name=trial_name, mass=mass, height=height,
                  kinematics_table=read["kinematics"], moments_table=read["moments"],
                  grf_table=grf_table, grf_columns=columns,
                  coordinate_map=resolve_mapping(coordinates, str(target)),
                  treadmill_speed=float(treadmill_speed or 0.0), source=str(target))
    pelvis, cop = trial.progression()
    if treadmill_speed is None:
        if looks_like_treadmill(pelvis, cop):
            raise InputError(
                f"{folder}: looks like treadmill walking (the pelvis progresses at "
                f"{pelvis:+.2f} m/s while the centre of pressure under the loaded foot moves "
                f"at {cop:+.2f} m/s): give the belt speed with --treadmill-speed M/S (0 for "
                "over-ground walking)")
        treadmill_reason = None
    else:
        treadmill_reason = (f"given (--treadmill-speed; in the files the pelvis progresses at "
                            f"{pelvis:+.2f} m/s, the loaded centre of pressure at {cop:+.2f} "
                            "m/s)")
    spans = {k: f"{t.time[0]:g}-{t.time[-1]:g} s" for k, t in read.items()}
    span_note = (f"read on {trial.time[0]:g}-{trial.time[-1]:g} s, the files' common range "
                 f"(kinematics {spans['kinematics']}, moments {spans['moments']}, grf "
                 f"{spans['grf']})")

    # ---- the manifest
    base = target.parent
    values: dict = {"name": trial_name, "mass": float(f"{mass:.6g}"),
                    "height": float(f"{height:.4f}")}
    guess("name", trial_name, "given (--name)" if name else "the folder's name")
    guess("mass", values["mass"], mass_reason)
    guess("height", values["height"], height_reason)
    if model_path is not None:
        values["model"] = _in_manifest(model_path, base)
        guess("model", values["model"], model_reason)
    for kind in ("kinematics", "moments", "grf"):
        values[kind] = _in_manifest(chosen[kind], base)
        reason = guesses[kind].reason + ("; " + span_note if kind == "kinematics" else "")
        guess(kind, values[kind], reason)
    if treadmill_speed is not None:
        values["treadmill_speed"] = float(treadmill_speed)
        guess("treadmill_speed", values["treadmill_speed"], treadmill_reason)
    values["grf_columns"] = columns
    values["coordinates"] = coordinates
    order = ["name", "mass", "height", "model", "kinematics", "moments", "grf",
             "treadmill_speed", "grf_columns.right", "grf_columns.left",
             "coordinates.knee_angle_r", "coordinates.knee_angle_l"]
    ordered = [guesses[k] for k in order if k in guesses]
    write_text_atomic(target, manifest_text(values, {g.key: g.reason for g in ordered}))
    loaded = Trial.load(target)
    return TrialInit(manifest=target, guesses=ordered, trial=loaded)

