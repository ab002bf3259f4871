"""The result of a walk: what ``pygait walk --out`` writes and every later tool reads.

Modelled on OpenSim Moco's solution object: one object that holds the whole simulated
trajectory with its context, saves to one file and loads back *exactly* (the arrays are
stored in binary, the metadata as JSON inside the same ``.npz``); :mod:`pygait.viz` plots and
animates it and :mod:`pygait.sim.export` writes it for OpenSim.

Arrays (``n`` samples at the MPC rate, 120 Hz, plus the final state):

* ``time`` ``(n,)`` s;
* ``q``, ``v`` ``(n, 9)``: plant coordinates and rates in :data:`~pygait.data.COORDINATES`
  order (m, rad; clinical signs), *not* Pinocchio order;
* ``tau`` ``(n, 6)``: the active joint moments the joints produce at ``time``
  (:data:`~pygait.model.ACTUATED_JOINTS` order, N m); ``tau_command`` ``(n, 6)``: the
  moments commanded for the sample that starts there (what the MPCs and PD loops compute
  and bound; ``tau`` is ``tau_command`` times the joints' torque-velocity factor,
  :mod:`pygait.plant.actuators`);
* ``tau_passive`` ``(n, 6)``: the passive joint moments at ``time``;
* ``grf`` ``(n, 4, 2)``: horizontal and vertical force (N) at each contact point
  (:data:`~pygait.model.CONTACT_POINTS` order), ``points`` ``(n, 4, 3)`` their positions;
* ``anchors`` ``(n, 4)``: the plant's contact anchors at ``time`` (world x where each point
  touched down, m; NaN while a point is not in contact, the one field where NaN is a value);
* ``phase_index`` ``(n,)``: index into :attr:`WalkResult.phases` of the phase each sample
  belongs to;
* ``solve_ms`` ``(m,)``: wall time of every MPC solve (ms); ``solve_ok`` ``(m,)`` bool;
  ``predicted_end`` ``(m,)``: the end-point output each solve's kept plan predicted for
  its phase's end (step length in m in a single support, COM velocity in m/s in a double
  support; NaN where a plan had none, and in result files that lack it). Set
  beside the step's reference it shows where in a phase the plans lost their target
  (docs/mpc.md, "The double support's predictor is second order").

Metadata: ``urdf`` (the plant URDF the walk used, so the model can be rebuilt without
the subject's data), ``subject`` (its summary), ``params`` (plant passive parameters),
``phases`` (list of dicts: ``kind``, ``start``, ``end``, ``step``, roles),
``references`` (per step), ``summary`` (the ``pygait walk --json`` object), ``status``,
``message``, ``settings``.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pygait.core.coordinates import COORDINATES
from pygait.core.errors import ResultError

__all__ = ["WalkResult", "ARRAY_FIELDS", "step_windows"]

#: The array fields, in file order.
ARRAY_FIELDS = ("time", "q", "v", "tau", "tau_command", "tau_passive", "grf", "points", "anchors",
                "phase_index", "solve_ms", "solve_ok", "predicted_end")
#: Array fields in which NaN is a value (a point not in contact, a plan without a
#: prediction), not a failure.
_NAN_MEANS_NONE = ("anchors", "predicted_end")
#: Array fields older files may lack (``None``: see :meth:`WalkResult.__post_init__`).
_OPTIONAL = (*_NAN_MEANS_NONE, "tau_command")

_FORMAT = "pygait-walk-result"
_VERSION = 4  # 2: anchors; 3: predicted_end; 4: tau_command




@dataclass
class WalkResult:
    """A simulated walk (see the module docstring for the fields)."""

    time: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    tau_passive: np.ndarray
    grf: np.ndarray
    points: np.ndarray
    phase_index: np.ndarray
    solve_ms: np.ndarray
    solve_ok: np.ndarray
    urdf: str
    anchors: np.ndarray | None = None  # None: not recorded (NaN)
    predicted_end: np.ndarray | None = None  # None: not recorded (NaN)
    tau_command: np.ndarray | None = None  # None: not recorded (the produced moments)
    phases: list[dict[str, Any]] = field(default_factory=list)
    references: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, Any] = field(default_factory=dict)
    subject: dict[str, Any] = field(default_factory=dict)
    params: dict[str, Any] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    status: str = "ok"
    message: str = ""

    def __post_init__(self) -> None:
        if self.anchors is None:
            self.anchors = np.full((len(self.time), 4), np.nan)
        if self.predicted_end is None:
            self.predicted_end = np.full(len(self.solve_ms), np.nan)
        if self.tau_command is None:
            self.tau_command = np.array(self.tau, copy=True)

    # ------------------------------------------------------------------ access
    @property
    def coordinates(self) -> tuple[str, ...]:
        """Names of the columns of :attr:`q` and :attr:`v`."""
        return COORDINATES

    def coordinate(self, name: str) -> np.ndarray:
        """One coordinate's time series (m or rad)."""
        try:
            return self.q[:, COORDINATES.index(name)]
        except ValueError:
            raise KeyError(f"unknown coordinate {name!r}; expected one of "
                           f"{', '.join(COORDINATES)}") from None

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> Path:
        """Write the result to ``path`` (``.npz``), atomically (no partial file on failure)."""
        path = Path(path)
        meta = {"format": _FORMAT, "version": _VERSION, "urdf": self.urdf,
                "phases": self.phases, "references": self.references,
                "summary": self.summary, "subject": self.subject, "params": self.params,
                "settings": self.settings, "status": self.status, "message": self.message}
        arrays = {name: np.asarray(getattr(self, name)) for name in ARRAY_FIELDS}
        for name, value in arrays.items():
            if value.dtype.kind != "f":
                continue
            bad = ~np.isfinite(value)
            if name in _NAN_MEANS_NONE:
                bad &= ~np.isnan(value)  # NaN is a value there; an infinity is not
            if bad.any():
                raise ResultError(f"refusing to save a result with non-finite {name!r}")
        buffer = io.BytesIO()
        np.savez_compressed(buffer, meta=np.frombuffer(
            json.dumps(meta, allow_nan=False).encode(), dtype=np.uint8), **arrays)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(buffer.getvalue())
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a result is an ordinary file
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | Path) -> WalkResult:
        """Read a result written by :meth:`save` (raises :class:`ResultError`)."""
        path = Path(path)
        if not path.is_file():
            raise ResultError(f"result file not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as npz:
                meta = json.loads(bytes(npz["meta"]).decode())
                # version 1 did not record the anchors, versions 1-2 the predictions,
                # versions 1-3 the commands
                arrays = {name: npz[name] for name in ARRAY_FIELDS
                          if name in npz.files or name not in _OPTIONAL}
        except (OSError, ValueError, KeyError, json.JSONDecodeError) as exc:
            raise ResultError(f"not a pygait walk result: {path} ({exc})") from None
        if meta.get("format") != _FORMAT:
            raise ResultError(f"not a pygait walk result: {path}")
        return cls(**arrays, urdf=meta["urdf"], phases=meta["phases"],
                   references=meta["references"], summary=meta["summary"],
                   subject=meta["subject"], params=meta["params"],
                   settings=meta["settings"], status=meta["status"],
                   message=meta["message"])


def step_windows(result) -> list[tuple[float, float, float, str, str]]:
    """Complete steps: ``(start, dsp_start, end, stance_side, swing_side)``.

    A complete step is an SSP followed directly by the DSP of the same step.
    """
    out = []
    phases = result.phases
    for a, b in zip(phases, phases[1:], strict=False):
        if (a.get("kind") == "ssp" and b.get("kind") == "dsp" and a.get("step") == b.get("step")
                and abs(a["end"] - b["start"]) < 1e-6):
            out.append((float(a["start"]), float(b["start"]), float(b["end"]),
                        a["stance_side"], a["swing_side"]))
    return out
