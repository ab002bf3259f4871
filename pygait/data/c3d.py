"""C3D files (read with ``ezc3d``, the ``[opensim]`` extra): markers and force plates in
OpenSim's axes, and the force plates as one ground reaction per foot.

Choices worth knowing:

* **Axes.** C3D's laboratory frame has z up (the convention of Vicon, Qualisys and the C3D
  standard); its horizontal axes are turned so that the subject walks along OpenSim's +x
  (:func:`heading`: the axis the markers move along, pointing the way the pelvis faces).
  OpenSim's axes are then x forward, y up, z right. A static trial is best read with its
  walking trial's direction (``forward``), the laboratory being the same.
* **Units.** Positions are converted from the file's ``POINT:UNITS`` (``mm`` or ``m``) to
  metres, forces stay in newtons.
* **Feet.** Each force plate's loaded intervals (vertical force above 20 N, the plate's
  noise below it is dropped) are given to the foot whose heel marker lies nearest the
  plate's centre of pressure over the interval; a
  foot's ground reaction is the sum of the forces given to it, at their vertical-force
  weighted centre of pressure, its free moment the sum of their vertical free moments. A
  plate whose vertical force is negative while loaded reports the force on the plate: it is
  negated, so the force is the ground's on the foot.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from pygait.core.errors import DataError, InputError
from pygait.data.marker_names import ASIS, HEEL, SACRUM, TOE, landmark
from pygait.data.opensim_io import Table
from pygait.data.trc import Markers

__all__ = ["C3DTrial", "read_c3d", "heading", "feet_grf", "GRF_PREFIXES", "TORQUE_PREFIXES",
           "LOAD_THRESHOLD"]

#: Column prefixes of the per-foot ground reactions (OpenSim's example files').
GRF_PREFIXES = {"right": "ground_force_", "left": "1_ground_force_"}
#: Free-torque column prefixes.
TORQUE_PREFIXES = {"right": "ground_torque_", "left": "1_ground_torque_"}
#: A plate is loaded above this vertical force (N).
LOAD_THRESHOLD = 20.0
_SCALE = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


@dataclass
class C3DTrial:
    """What a C3D file holds, in OpenSim's axes.

    Attributes
    ----------
    markers : Markers
        Marker trajectories (m).
    plates : list of dict
        Per force plate: ``time`` ``(k,)``, ``force`` ``(k, 3)`` (N, on the foot),
        ``cop`` ``(k, 3)`` (m), ``free_moment`` ``(k,)`` (N m about the vertical).
    rotation : numpy.ndarray
        ``3 x 3``: OpenSim vector = ``rotation @`` laboratory vector.
    source : str
        The file.
    """

    markers: Markers
    plates: list[dict]
    rotation: np.ndarray
    source: str


def _unit(params: dict, group: str, src: str) -> float:
    try:
        unit = str(params[group]["UNITS"]["value"][0]).strip().lower()
    except (KeyError, IndexError):
        return 1e-3  # C3D's usual millimetres
    if unit not in _SCALE:
        raise DataError(f"{src}: unknown {group}:UNITS {unit!r} (mm, cm or m)")
    return _SCALE[unit]


def heading(markers: Markers) -> np.ndarray:
    """The horizontal forward direction (laboratory x, y; unit) of a trial's markers, z up.

    The axis is the one the markers move along: the principal direction of their horizontal
    velocities (second moments, so that a walk over ground and the legs' to and fro on a
    treadmill both give the walking axis), for a trial whose markers move at all (0.05 m/s
    RMS); in a static trial, the perpendicular of the anterior iliac spines' line. Its sense
    is the pelvis' (from the sacrum or the posterior spines to the anterior spines'
    midpoint), else the feet's (heels to toes), else the net displacement of the markers.

    Raises
    ------
    DataError
        None of them gives a direction.
    """
    names = markers.names

    def mean_of(found: list[str | None]) -> np.ndarray | None:
        found = [f for f in found if f is not None]
        if not found:
            return None
        return np.nanmean(np.stack([markers.marker(f) for f in found]), axis=0)

    front = mean_of([landmark(names, ASIS[s]) for s in ("R", "L")])
    back = mean_of([landmark(names, (c,)) for c in SACRUM])
    if front is None or back is None:
        front = mean_of([landmark(names, TOE[s]) for s in ("R", "L")])
        back = mean_of([landmark(names, HEEL[s]) for s in ("R", "L")])
    sense = None
    if front is not None and back is not None:
        sense = np.nanmean(front - back, axis=0)[:2]
    centroid = np.nanmean(markers.xyz, axis=1)[:, :2]
    ok = np.all(np.isfinite(centroid), axis=1)
    if sense is None and ok.sum() > 1:
        sense = centroid[ok][-1] - centroid[ok][0]
    axis = None
    if markers.time.size > 2:
        v = np.diff(markers.xyz[:, :, :2], axis=0) / np.diff(markers.time)[:, None, None]
        v = v.reshape(-1, 2)
        v = v[np.all(np.isfinite(v), axis=1)]
        if v.size and np.sqrt(np.mean(np.sum(v ** 2, axis=1))) > 0.05:
            axis = np.linalg.eigh(v.T @ v)[1][:, -1]
    if axis is None:
        r = mean_of([landmark(names, ASIS["R"])])
        left = mean_of([landmark(names, ASIS["L"])])
        if r is not None and left is not None:
            across = np.nanmean(r - left, axis=0)[:2]
            axis = np.array([-across[1], across[0]])  # z x (right): forward
        else:
            axis = sense
    if axis is None or sense is None or not np.all(np.isfinite(axis)):
        raise DataError(f"{markers.source}: cannot tell the walking direction (no pelvis or "
                        "foot markers, and the markers do not move)")
    axis = axis / max(float(np.linalg.norm(axis)), 1e-12)
    if float(axis @ sense) < 0:
        axis = -axis
    if float(np.linalg.norm(axis)) < 0.5:
        raise DataError(f"{markers.source}: cannot tell the walking direction")
    return axis


def _rotation(forward_xy: np.ndarray) -> np.ndarray:
    """Laboratory (z up) -> OpenSim (x forward, y up, z right)."""
    fx = np.array([forward_xy[0], forward_xy[1], 0.0])
    up = np.array([0.0, 0.0, 1.0])
    right = np.cross(fx, up)
    return np.vstack([fx, up, right])


def read_c3d(path: str | os.PathLike[str], forward: np.ndarray | None = None) -> C3DTrial:
    """Read a C3D file's markers and force plates, in OpenSim's axes.

    Parameters
    ----------
    path : path-like
        The ``.c3d`` file.
    forward : numpy.ndarray, optional
        The laboratory's horizontal forward direction (x, y); default :func:`heading` of
        the file's own markers (pass a walking trial's to read its static trial alike).

    Raises
    ------
    InputError
        ``ezc3d`` is not installed.
    DataError
        A file ezc3d cannot read, or one without markers.
    """
    try:
        import ezc3d
    except ImportError:
        raise InputError("reading C3D files needs ezc3d: pip install -e \".[opensim]\"") from None
    src = str(path)
    if not os.path.isfile(src):
        raise DataError(f"{src}: file not found")
    try:
        c3d = ezc3d.c3d(src, extract_forceplat_data=True)
    except Exception as exc:  # ezc3d raises RuntimeError/ValueError/IOError on bad files
        raise DataError(f"{src}: cannot read C3D ({' '.join(str(exc).split())})") from None
    params = c3d["parameters"]
    labels = [str(s).strip() for s in params["POINT"]["LABELS"]["value"]]
    points = np.asarray(c3d["data"]["points"], dtype=float)[:3]  # (3, m, n)
    if points.shape[1] == 0 or not labels:
        raise DataError(f"{src}: no markers")
    rate = float(c3d["header"]["points"]["frame_rate"])
    first = int(c3d["header"]["points"]["first_frame"])
    n = points.shape[2]
    time = (first + np.arange(n)) / rate
    lab = np.transpose(points, (2, 1, 0)) * _unit(params, "POINT", src)  # (n, m, 3)
    lab[np.all(lab == 0.0, axis=2)] = np.nan  # C3D's unseen markers are zeros
    lab_markers = Markers(labels[:lab.shape[1]], time, lab, src)
    R = _rotation(heading(lab_markers) if forward is None else np.asarray(forward, float))
    markers = Markers(lab_markers.names, time, lab @ R.T, src)
    plates = []
    analog_rate = float(c3d["header"]["analogs"]["frame_rate"] or 0.0)
    for p in c3d["data"].get("platform", []) or []:
        scale = _SCALE.get(str(p.get("unit_position", "mm")).strip().lower(), 1e-3)
        moment_scale = 1e-3 if str(p.get("unit_moment", "Nmm")).strip().lower() == "nmm" else 1.0
        force = np.asarray(p["force"], dtype=float).T
        cop = np.asarray(p["center_of_pressure"], dtype=float).T * scale
        tz = np.asarray(p["Tz"], dtype=float).T * moment_scale
        k = force.shape[0]
        t = time[0] + np.arange(k) / (analog_rate or rate * k / max(n, 1))
        plates.append({"time": t, "force": force @ R.T, "cop": cop @ R.T,
                       "free_moment": tz @ R.T[:, 1]})
    return C3DTrial(markers, plates, R, src)


def _intervals(mask: np.ndarray) -> list[np.ndarray]:
    edges = np.flatnonzero(np.diff(mask.astype(np.int8))) + 1
    return [run for run in np.split(np.arange(mask.size), edges) if run.size and mask[run[0]]]


def feet_grf(plates: list[dict], markers: Markers, source: str = "") -> Table:
    """One ground reaction per foot from force plates (see the module docstring).

    Parameters
    ----------
    plates : list of dict
        :attr:`C3DTrial.plates` (OpenSim's axes, y up).
    markers : Markers
        The same trial's markers (OpenSim's axes): the heels say which foot is on a plate.
    source : str
        For messages.

    Returns
    -------
    Table
        Columns ``time`` and :data:`GRF_PREFIXES` + ``vx|vy|vz|px|py|pz`` and
        :data:`TORQUE_PREFIXES` + ``x|y|z`` per foot, on the plates' time base.

    Raises
    ------
    DataError
        No force plates, plates on different time bases, or no heel markers.
    """
    if not plates:
        raise DataError(f"{source}: no force plates (give the ground reactions with --grf)")
    t = plates[0]["time"]
    if any(p["time"].shape != t.shape for p in plates):
        raise DataError(f"{source}: the force plates have different numbers of samples")
    heels = {}
    for side, letter in (("right", "R"), ("left", "L")):
        name = landmark(markers.names, HEEL[letter])
        if name is None:
            raise DataError(f"{source}: no {side} heel marker ({' or '.join(HEEL[letter])}) to "
                            "tell which foot is on a force plate")
        xyz = markers.marker(name)
        ok = np.all(np.isfinite(xyz), axis=1)
        heels[side] = np.column_stack([np.interp(t, markers.time[ok], xyz[ok, j])
                                       for j in range(3)])
    n = t.size
    force = {s: np.zeros((n, 3)) for s in heels}
    weighted = {s: np.zeros((n, 3)) for s in heels}
    moment = {s: np.zeros(n) for s in heels}
    for p in plates:
        f = p["force"].copy()
        loaded = np.abs(f[:, 1]) > LOAD_THRESHOLD
        if loaded.any() and np.median(f[loaded, 1]) < 0:
            f = -f  # the force on the plate: the ground's on the foot is its opposite
        for run in _intervals(f[:, 1] > LOAD_THRESHOLD):
            cop = p["cop"][run]
            dist = {s: float(np.nanmean(np.linalg.norm((cop - heels[s][run])[:, [0, 2]],
                                                       axis=1))) for s in heels}
            side = min(dist, key=dist.get)
            force[side][run] += f[run]
            weighted[side][run] += f[run, 1:2] * cop
            moment[side][run] += p["free_moment"][run]
    columns, data = ["time"], [t]
    for side in ("right", "left"):
        fy = force[side][:, 1]
        cop = np.where((fy > 1e-9)[:, None], weighted[side] / np.where(fy > 1e-9, fy, 1.0)[:, None],
                       0.0)
        pre = GRF_PREFIXES[side]
        columns += [pre + s for s in ("vx", "vy", "vz", "px", "py", "pz")]
        data += [force[side][:, 0], fy, force[side][:, 2], cop[:, 0], cop[:, 1], cop[:, 2]]
    for side in ("right", "left"):
        pre = TORQUE_PREFIXES[side]
        columns += [pre + a for a in ("x", "y", "z")]
        data += [np.zeros(n), moment[side], np.zeros(n)]
    return Table(name="ground reactions from force plates", columns=columns,
                 data=np.column_stack(data), header={"inDegrees": "yes"},
                 comments=[f"Per-foot ground reactions of {source} (pygait)"])
