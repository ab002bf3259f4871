"""A walk for OpenSim: coordinates (``.mot``), joint moments (``.sto``) and ground reactions
(``.mot`` with an ``ExternalLoads`` XML), in an OpenSim model's names, units and signs.

What ``pygait export`` writes, so that OpenSim's ``TimeSeriesTable`` and ``Storage`` load the
files and the GUI plays the motion on the subject's model:

* **Coordinates**: pygait's nine (:data:`~pygait.core.coordinates.COORDINATES`) under the
  model's coordinate names, rotations in degrees (``inDegrees=yes``), ``pelvis_tx`` and
  ``pelvis_ty`` in metres (``pelvis_ty`` is the pelvis origin's height in both frames).
  Signs are clinical in pygait (knee flexion positive); the model's knee sign is read from
  its ``knee_angle_r|l`` range (:func:`~pygait.subject.osim_model.knee_flexion_sign`).
  Without a model: gait10dof18musc's names, knee flexion negative as in OpenSim's gait
  models. A model's other coordinates (pelvis list and rotation, subtalar, lumbar, ...) are
  not written; OpenSim keeps them at their defaults.
* **Moments**: the net joint moments of the walk (active + passive: what an inverse
  dynamics of the motion returns), OpenSim's inverse-dynamics names (``<coordinate>_moment``,
  ``<translation>_force``), in N m and N, signed as their coordinates. The pelvis' three are
  zero: the plant's base is not actuated.
* **Ground reactions**: per foot the sum of its heel and toe forces, at the centre of
  pressure on the ground (the point about which the two forces have no sagittal moment;
  the foot's heel-toe midpoint where it carries under 1 N), in OpenSim's axes (x forward,
  y up, z right: pygait's ``(x, y, z) -> (x, z, -y)``); columns as OpenSim's example GRF
  files (``ground_force_v*``, ``ground_force_p*``, ``ground_torque_*`` on the right foot, the
  same with ``1_`` on the left; the free torque is zero in a sagittal model), with an
  ``ExternalLoads`` XML beside it applying them to ``calcn_r`` and ``calcn_l`` (or the
  model's foot bodies).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pygait.core.coordinates import COORDINATES, TRANSLATIONS
from pygait.core.errors import DataError, InputError
from pygait.core.files import atomic_path
from pygait.core.sides import LETTER, SIDES
from pygait.data.external_loads import external_loads_xml
from pygait.data.opensim_io import Table, write_table
from pygait.model import ACTUATED_JOINTS, FOOT_POINTS
from pygait.sim.result import WalkResult

__all__ = ["OpenSimNames", "opensim_names", "coordinates_table", "moments_table",
           "grf_table", "export_walk", "GRF_PREFIXES", "TORQUE_PREFIXES"]

#: Column prefixes of the exported ground reactions, per foot (OpenSim's example files').
GRF_PREFIXES = {"right": "ground_force_", "left": "1_ground_force_"}
#: Torque column prefixes, per foot.
TORQUE_PREFIXES = {"right": "ground_torque_", "left": "1_ground_torque_"}
#: A foot carrying less than this (N) has its centre of pressure at its heel-toe midpoint.
COP_MIN_LOAD = 1.0


@dataclass(frozen=True)
class OpenSimNames:
    """How pygait's coordinates are named and signed in an OpenSim model.

    Attributes
    ----------
    columns : dict
        pygait coordinate -> the model's coordinate name.
    signs : dict
        pygait coordinate -> ``+1.0`` or ``-1.0``: OpenSim value = sign * pygait value.
    feet : dict
        Side -> the body the ground reaction is applied to.
    source : str
        Where the names come from (the model, or the default).
    reasons : list of str
        One line per choice that was read from the model (the knee signs).
    """

    columns: dict[str, str]
    signs: dict[str, float]
    feet: dict[str, str]
    source: str
    reasons: list[str] = field(default_factory=list)


def opensim_names(model: str | os.PathLike[str] | None = None) -> OpenSimNames:
    """The names and signs of an OpenSim model, or gait10dof18musc's without one.

    Parameters
    ----------
    model : path-like, optional
        The ``.osim`` model the motion is for.

    Returns
    -------
    OpenSimNames

    Raises
    ------
    DataError
        The model lacks one of pygait's coordinates (the message lists them), its knee
        range does not say the sign of flexion, or it has no foot body.
    SubjectError
        The model does not read (:func:`~pygait.subject.osim_model.read_osim`).
    """
    columns = {c: c for c in COORDINATES}
    signs = {c: 1.0 for c in COORDINATES}
    if model is None:
        for side in SIDES:
            signs[f"knee_angle_{LETTER[side]}"] = -1.0
        return OpenSimNames(columns, signs, {s: f"calcn_{LETTER[s]}" for s in SIDES},
                            "gait10dof18musc (knee flexion negative)",
                            ["knee flexion negative: OpenSim's gait models (no --model)"])
    from pygait.subject.osim_model import knee_flexion_sign, read_osim

    osim = read_osim(model)
    missing = [c for c in COORDINATES if c not in osim.coordinates]
    if missing:
        raise DataError(f"{model}: the model has no coordinate {', '.join(missing)} (its "
                        f"coordinates: {', '.join(osim.coordinates) or 'none'})")
    reasons = []
    for side in SIDES:
        sign, reason = knee_flexion_sign(osim, LETTER[side])
        if sign is None:
            raise DataError(f"{model}: cannot tell the sign of knee flexion ({reason})")
        signs[f"knee_angle_{LETTER[side]}"] = sign
        reasons.append(reason)
    feet = {}
    for side in SIDES:
        body = next((b for b in (f"calcn_{LETTER[side]}", f"foot_{LETTER[side]}",
                                 f"talus_{LETTER[side]}") if b in osim.bodies), None)
        if body is None:
            raise DataError(f"{model}: no foot body (calcn_{LETTER[side]}, "
                            f"foot_{LETTER[side]} or talus_{LETTER[side]}) for the "
                            "ground reaction")
        feet[side] = body
    return OpenSimNames(columns, signs, feet, f"model {osim.name} ({model})", reasons)


def coordinates_table(result: WalkResult, names: OpenSimNames) -> Table:
    """The walk's coordinates as an OpenSim motion (degrees, the model's names and signs)."""
    data = [np.asarray(result.time, dtype=float)]
    for j, c in enumerate(COORDINATES):
        value = names.signs[c] * np.asarray(result.q[:, j], dtype=float)
        data.append(value if c in TRANSLATIONS else np.degrees(value))
    return Table(name="pygait_walk", columns=["time", *(names.columns[c] for c in COORDINATES)],
                 data=np.column_stack(data), header={"inDegrees": "yes"},
                 comments=[f"Coordinates of a pygait walk for {names.source}",
                           "Units are S.I. units (second, meters, Newtons, ...)",
                           "Angles are in degrees."])


def moments_table(result: WalkResult, names: OpenSimNames) -> Table:
    """The walk's net joint moments with OpenSim inverse-dynamics names (N m, N)."""
    net = np.asarray(result.tau, dtype=float) + np.asarray(result.tau_passive, dtype=float)
    columns, data = ["time"], [np.asarray(result.time, dtype=float)]
    for c in COORDINATES:
        name = names.columns[c] + ("_force" if c in TRANSLATIONS else "_moment")
        columns.append(name)
        if c in ACTUATED_JOINTS:
            data.append(names.signs[c] * net[:, ACTUATED_JOINTS.index(c)])
        else:
            data.append(np.zeros(len(result.time)))
    return Table(name="Inverse Dynamics Generalized Forces", columns=columns,
                 data=np.column_stack(data), header={"inDegrees": "no"},
                 comments=["Net joint moments (active + passive) of a pygait walk"])


def grf_table(result: WalkResult) -> Table:
    """The walk's ground reactions per foot, in OpenSim's axes (see the module docstring)."""
    grf = np.asarray(result.grf, dtype=float)
    points = np.asarray(result.points, dtype=float)
    n = grf.shape[0]
    columns, data = ["time"], [np.asarray(result.time, dtype=float)]
    torques = []
    for side in SIDES:
        idx = list(FOOT_POINTS[side])
        fx, fz = grf[:, idx, 0], grf[:, idx, 1]
        x, y, z = points[:, idx, 0], points[:, idx, 1], points[:, idx, 2]
        Fx, Fz = fx.sum(axis=1), fz.sum(axis=1)
        loaded = Fz > COP_MIN_LOAD
        safe = np.where(loaded, Fz, 1.0)
        # no sagittal moment about (xc, 0): sum(z fx - (x - xc) fz) = 0
        xc = np.where(loaded, (x * fz - z * fx).sum(axis=1) / safe, x.mean(axis=1))
        weights = np.where(loaded[:, None], np.abs(fz), 1.0)
        yc = (y * weights).sum(axis=1) / weights.sum(axis=1)
        pre = GRF_PREFIXES[side]
        columns += [pre + s for s in ("vx", "vy", "vz", "px", "py", "pz")]
        data += [Fx, Fz, np.zeros(n), xc, np.zeros(n), -yc]
        torques.append(TORQUE_PREFIXES[side])
    for pre in torques:
        columns += [pre + a for a in ("x", "y", "z")]
        data += [np.zeros(n)] * 3
    return Table(name="pygait_walk_grf", columns=columns, data=np.column_stack(data),
                 header={"inDegrees": "yes"},
                 comments=["Ground reactions of a pygait walk (OpenSim axes: x forward, y up, "
                           "z right)"])


def _write(table: Table, path: Path) -> None:
    with atomic_path(path) as tmp:
        write_table(table, tmp)


def export_walk(result: WalkResult, *, mot: str | os.PathLike | None = None,
                moments: str | os.PathLike | None = None,
                grf: str | os.PathLike | None = None,
                model: str | os.PathLike | None = None,
                names: OpenSimNames | None = None) -> dict[str, Path]:
    """Write a walk's files for OpenSim (each atomically; nothing written on a bad input).

    Parameters
    ----------
    result : WalkResult
        The walk.
    mot : path-like, optional
        Coordinates (``.mot``).
    moments : path-like, optional
        Joint moments (``.sto``).
    grf : path-like, optional
        Ground reactions (``.mot``); its ``ExternalLoads`` XML is written beside it, the same
        name ending in ``.xml``.
    model : path-like, optional
        The OpenSim model whose names and signs to use (:func:`opensim_names`).
    names : OpenSimNames, optional
        Names and signs already read (instead of ``model``).

    Returns
    -------
    dict
        ``{"mot"|"moments"|"grf"|"external_loads": path}`` of the files written.

    Raises
    ------
    InputError
        No output asked for, a ``grf`` path ending in ``.xml``, the same path twice, or a
        missing output folder.
    DataError, SubjectError
        As :func:`opensim_names`.
    """
    outputs = {k: Path(v) for k, v in (("mot", mot), ("moments", moments), ("grf", grf))
               if v is not None}
    if not outputs:
        raise InputError("nothing to export: give --mot, --moments and/or --grf")
    if "grf" in outputs:
        if outputs["grf"].suffix.lower() == ".xml":
            raise InputError(f"--grf {outputs['grf']}: the GRF file is a .mot (its "
                             "ExternalLoads XML is written beside it)")
        outputs["external_loads"] = outputs["grf"].with_suffix(".xml")
    paths = [p.resolve() for p in outputs.values()]
    if len(set(paths)) != len(paths):
        raise InputError("the export's files must have different paths")
    for path in outputs.values():
        if not path.parent.is_dir():
            raise InputError(f"output folder does not exist: {path.parent}")
    if names is None:
        names = opensim_names(model)
    tables: dict[str, Table] = {}
    if "mot" in outputs:
        tables["mot"] = coordinates_table(result, names)
    if "moments" in outputs:
        tables["moments"] = moments_table(result, names)
    if "grf" in outputs:
        tables["grf"] = grf_table(result)
        xml = external_loads_xml(outputs["grf"].name, GRF_PREFIXES, names.feet,
                                 TORQUE_PREFIXES, name=outputs["grf"].stem)
    for key, table in tables.items():
        if not np.all(np.isfinite(table.data)):
            raise DataError(f"the walk's {key} have non-finite values: nothing exported")
    for key, table in tables.items():
        _write(table, outputs[key])
    if "grf" in outputs:
        with atomic_path(outputs["external_loads"]) as tmp:
            tmp.write_text(xml, encoding="utf-8")
    return dict(outputs)
