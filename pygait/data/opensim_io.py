"""Reading and writing OpenSim ``.mot`` / ``.sto`` tables.

Format (version 1, as written by OpenSim's IK, ID and by lab exporters)::

    <name>                  free-text first line
    version=1               key=value header lines, in any order (inDegrees may be anywhere)
    nRows=151
    nColumns=11
    inDegrees=yes
    <free text>             other lines are kept as comments
    endheader
    time<TAB>col1<TAB>...   column names
    0.0<TAB>1.0<TAB>...     numeric rows

Trailing tabs (common in exported GRF files) and surrounding whitespace are tolerated.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pygait.core.errors import DataError

__all__ = ["Table", "read_table", "write_table"]

# Keys written first, in this order, by write_table (OpenSim's own order).
_LEADING_KEYS = ("version", "nRows", "nColumns", "inDegrees")


@dataclass
class Table:
    """An OpenSim storage table.

    Attributes
    ----------
    name : str
        Free-text first line of the file.
    columns : list of str
        Column names, ``columns[0]`` is normally ``"time"``.
    data : numpy.ndarray
        ``(n_rows, n_cols)`` values, time included as column 0.
    header : dict of str to str
        ``key=value`` header entries (``version``, ``nRows``, ``nColumns``, ``inDegrees`` ...).
    comments : list of str
        Free-text header lines that are not ``key=value``.
    source : str
        Where the table was read from (for error messages); empty if built in memory.
    """

    name: str
    columns: list[str]
    data: np.ndarray
    header: dict[str, str] = field(default_factory=dict)
    comments: list[str] = field(default_factory=list)
    source: str = ""

    @property
    def time(self) -> np.ndarray:
        """The first column (time, s)."""
        return self.data[:, 0]

    @property
    def in_degrees(self) -> bool:
        """Whether the header says angles are in degrees (``inDegrees=yes``)."""
        return self.header.get("inDegrees", "no").strip().lower() in ("yes", "true", "1")

    def has_column(self, name: str) -> bool:
        """Whether a column of that name exists."""
        return name in self.columns

    def column(self, name: str) -> np.ndarray:
        """Values of one column.

        Raises
        ------
        DataError
            If there is no such column (the message names the file and the column).
        """
        try:
            j = self.columns.index(name)
        except ValueError:
            raise DataError(
                f"{self.source or self.name}: missing column {name!r}"
            ) from None
        return self.data[:, j]


def _split(line: str) -> list[str]:
    # Tab-separated normally; some writers use spaces only. Trailing tabs are dropped.
    line = line.rstrip("\r\n").rstrip("\t ")
    if "\t" in line:
        return [s.strip() for s in line.split("\t")]
    return line.split()


def read_table(path: str | os.PathLike[str]) -> Table:
    """Read an OpenSim ``.mot`` / ``.sto`` file.

    Parameters
    ----------
    path : path-like
        File to read.

    Returns
    -------
    Table

    Raises
    ------
    DataError
        Missing or unreadable file, no ``endheader`` line, no column-name line, ragged rows,
        non-numeric or NaN values, or a row count that contradicts ``nRows``.
    """
    p = Path(path)
    src = str(p)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        raise DataError(f"{src}: file not found") from None
    except OSError as exc:
        raise DataError(f"{src}: cannot read file ({exc.strerror or exc})") from None
    lines = text.splitlines()

    end = next(
        (i for i, ln in enumerate(lines) if ln.strip().rstrip("\t ").lower() == "endheader"),
        None,
    )
    if end is None:
        raise DataError(f"{src}: no 'endheader' line")

    name = ""
    header: dict[str, str] = {}
    comments: list[str] = []
    for i, raw in enumerate(lines[:end]):
        ln = raw.strip().rstrip("\t ").strip()
        if not ln:
            continue
        if "=" in ln and " " not in ln.split("=", 1)[0]:
            key, value = ln.split("=", 1)
            header[key.strip()] = value.strip()
        elif i == 0:
            name = ln
        else:
            comments.append(ln)

    # Column-name line: first non-blank line after endheader.
    k = end + 1
    while k < len(lines) and not lines[k].strip():
        k += 1
    if k >= len(lines):
        raise DataError(f"{src}: no column-name line after 'endheader'")
    columns = _split(lines[k])
    ncol = len(columns)

    rows: list[list[float]] = []
    for lineno in range(k + 2, len(lines) + 1):  # 1-based file line numbers
        raw = lines[lineno - 1]
        if not raw.strip():
            continue
        fields = _split(raw)
        if len(fields) != ncol:
            raise DataError(
                f"{src}: line {lineno} has {len(fields)} values, expected {ncol} (ragged row)"
            )
        vals = []
        for j, s in enumerate(fields):
            try:
                v = float(s)
            except ValueError:
                raise DataError(
                    f"{src}: line {lineno}, column {columns[j]!r}: non-numeric value {s!r}"
                ) from None
            if math.isnan(v):
                raise DataError(f"{src}: line {lineno}, column {columns[j]!r}: NaN value")
            vals.append(v)
        rows.append(vals)

    data = np.array(rows, dtype=float).reshape(len(rows), ncol)
    if "nRows" in header:
        try:
            n_rows = int(header["nRows"])
        except ValueError:
            raise DataError(f"{src}: nRows={header['nRows']!r} is not an integer") from None
        if n_rows != data.shape[0]:
            raise DataError(f"{src}: header says nRows={n_rows} but found {data.shape[0]} rows")
    if data.shape[0] == 0:
        raise DataError(f"{src}: no data rows")
    return Table(name=name, columns=columns, data=data, header=header, comments=comments,
                 source=src)


def _fmt(v: float) -> str:
    # repr() is the shortest string that round-trips to the same double.
    return repr(float(v))


def write_table(table: Table, path: str | os.PathLike[str]) -> Path:
    """Write a :class:`Table` as an OpenSim ``.mot`` / ``.sto`` file.

    ``nRows`` and ``nColumns`` are set from the data; other header keys and comments are kept.
    Values are written with the shortest exact representation, so :func:`read_table` returns
    the same array bit for bit.

    Parameters
    ----------
    table : Table
        Table to write.
    path : path-like
        Destination file.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    DataError
        Shape/column mismatch or NaN values.
    """
    p = Path(path)
    data = np.asarray(table.data, dtype=float)
    if data.ndim != 2 or data.shape[1] != len(table.columns):
        raise DataError(
            f"{p}: data shape {data.shape} does not match {len(table.columns)} columns"
        )
    if np.isnan(data).any():
        r, c = np.argwhere(np.isnan(data))[0]
        raise DataError(f"{p}: NaN value at row {r}, column {table.columns[c]!r}")
    header = dict(table.header)
    header.setdefault("version", "1")
    header["nRows"] = str(data.shape[0])
    header["nColumns"] = str(data.shape[1])
    header.setdefault("inDegrees", "no")
    out = [table.name or p.stem]
    out += [f"{k}={header[k]}" for k in _LEADING_KEYS]
    out += [f"{k}={v}" for k, v in header.items() if k not in _LEADING_KEYS]
    out += list(table.comments)
    out += ["endheader", "\t".join(table.columns)]
    out += ["\t".join(_fmt(v) for v in row) for row in data]
    p.write_text("\n".join(out) + "\n", encoding="utf-8")
    return p
