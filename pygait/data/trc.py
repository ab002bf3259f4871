"""Marker trajectories: OpenSim's ``.trc`` files.

Format (tab-separated, as OpenSim's ``TRCFileAdapter`` reads and writes it)::

    PathFileType  4  (X/Y/Z)  walk.trc
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame ...
    60  60  100  12  m  60  1 ...
    Frame#  Time  R.ASIS  <tab>  <tab>  L.ASIS ...
            X1  Y1  Z1  X2  Y2  Z2 ...
    1  0.000  x  y  z  x  y  z ...

Coordinates are in the file's ``Units`` (``m`` or ``mm``), in OpenSim's axes (y up) when the
file is for OpenSim. A missing marker sample is an empty field (NaN here).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pygait.core.errors import DataError
from pygait.core.files import atomic_path

__all__ = ["Markers", "read_trc", "write_trc"]


@dataclass
class Markers:
    """Marker trajectories.

    Attributes
    ----------
    names : list of str
        Marker names.
    time : numpy.ndarray
        ``(n,)`` s.
    xyz : numpy.ndarray
        ``(n, m, 3)`` positions in metres (NaN: not seen).
    source : str
        Where they were read from, for messages.
    """

    names: list[str]
    time: np.ndarray
    xyz: np.ndarray
    source: str = ""

    @property
    def rate(self) -> float:
        """Samples per second (from the median time step)."""
        return 1.0 / float(np.median(np.diff(self.time))) if self.time.size > 1 else 0.0

    def marker(self, name: str) -> np.ndarray:
        """``(n, 3)`` trajectory of one marker (:class:`DataError` names a missing one)."""
        try:
            return self.xyz[:, self.names.index(name)]
        except ValueError:
            raise DataError(f"{self.source or 'markers'}: no marker {name!r}") from None

    def renamed(self, mapping: dict[str, str]) -> Markers:
        """A copy with markers renamed (``old -> new``; others keep their names)."""
        return Markers([mapping.get(n, n) for n in self.names], self.time.copy(),
                       self.xyz.copy(), self.source)


def write_trc(markers: Markers, path: str | os.PathLike[str]) -> Path:
    """Write ``markers`` as a ``.trc`` file (metres), atomically.

    Raises
    ------
    DataError
        Shapes that do not agree, or a non-increasing time.
    """
    path = Path(path)
    xyz = np.asarray(markers.xyz, dtype=float)
    t = np.asarray(markers.time, dtype=float)
    n, m = t.size, len(markers.names)
    if xyz.shape != (n, m, 3):
        raise DataError(f"{path}: marker array {xyz.shape} does not match {n} frames and {m} "
                        "markers")
    if n > 1 and np.any(np.diff(t) <= 0):
        raise DataError(f"{path}: marker time must be strictly increasing")
    rate = markers.rate if n > 1 else 1.0
    rate_text = f"{rate:.6g}"
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
             "OrigDataStartFrame\tOrigNumFrames",
             f"{rate_text}\t{rate_text}\t{n}\t{m}\tm\t{rate_text}\t1\t{n}",
             "Frame#\tTime\t" + "\t".join(f"{name}\t\t" for name in markers.names).rstrip("\t"),
             "\t\t" + "\t".join(f"X{k}\tY{k}\tZ{k}" for k in range(1, m + 1)), ""]

    def fmt(v: float) -> str:
        return "" if math.isnan(v) else repr(float(v))

    for i in range(n):
        values = "\t".join(fmt(v) for v in xyz[i].ravel())
        lines.append(f"{i + 1}\t{float(t[i])!r}\t{values}")
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def read_trc(path: str | os.PathLike[str]) -> Markers:
    """Read a ``.trc`` file (positions converted to metres).

    Raises
    ------
    DataError
        Missing file, a header that is not a TRC header, unknown units, or rows that do not
        match the markers.
    """
    src = str(path)
    try:
        lines = Path(path).read_text(encoding="utf-8", errors="replace").splitlines()
    except FileNotFoundError:
        raise DataError(f"{src}: file not found") from None
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise DataError(f"{src}: not a TRC file (no PathFileType header)")
    keys = lines[1].split("\t")
    values = lines[2].split("\t")
    header = dict(zip([k.strip() for k in keys], [v.strip() for v in values], strict=False))
    units = header.get("Units", "m").lower()
    scale = {"m": 1.0, "mm": 1e-3, "cm": 1e-2}.get(units)
    if scale is None:
        raise DataError(f"{src}: unknown Units {header.get('Units')!r} (m, cm or mm)")
    names = [c.strip() for c in lines[3].split("\t")[2:] if c.strip()]
    rows = []
    for lineno, raw in enumerate(lines[5:], start=6):
        if not raw.strip():
            continue
        fields = raw.rstrip("\r\n").split("\t")
        cells = fields[2:2 + 3 * len(names)]
        cells += [""] * (3 * len(names) - len(cells))
        try:
            time = float(fields[1])
            row = [float(c) if c.strip() else math.nan for c in cells]
        except (ValueError, IndexError):
            raise DataError(f"{src}: line {lineno} is not a row of numbers") from None
        rows.append((time, row))
    if not rows:
        raise DataError(f"{src}: no marker frames")
    t = np.array([r[0] for r in rows])
    xyz = np.array([r[1] for r in rows]).reshape(len(rows), len(names), 3) * scale
    return Markers(names, t, xyz, src)
