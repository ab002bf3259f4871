"""A walking trial: manifest, measured kinematics, moments, ground reactions, gait events.

A trial is a folder with a ``trial.toml`` manifest (format: ``shared/DESIGN.md``, "Trial
manifest"). :meth:`Trial.load` reads the manifest and the OpenSim files it names and exposes
them in pygait's conventions: coordinates in :data:`~pygait.core.coordinates.COORDINATES`
order, clinical signs, radians and metres, world frame x forward / y left / z up, and a
treadmill trial moved into the belt's frame (over-ground walking).

What labs have is accepted as it is:

* The three files need not cover the same time: they are read on their common range (force
  plates usually record longer than the kinematics), and the gait events are those inside it.
* A trial that looks like treadmill walking (the pelvis not progressing while the centre of
  pressure under a loaded foot moves backward, :meth:`Trial.progression`) and whose manifest
  has no ``treadmill_speed`` is refused (:class:`~pygait.core.errors.DataError` naming the
  field) rather than walked with references of the wrong frame.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.signal import butter, filtfilt

from pygait.core.coordinates import COORDINATES, ColumnMap, resolve_mapping
from pygait.core.errors import DataError
from pygait.core.gravity import GRAVITY
from pygait.core.sides import SIDES, Side, other_side
from pygait.data.opensim_io import Table, read_table

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["FootGRF", "GaitEvent", "Phase", "Trial", "looks_like_treadmill"]

_REQUIRED_KEYS = ("name", "mass", "height", "kinematics", "moments", "grf", "grf_columns")
_GRF_SUFFIXES = ("vx", "vy", "vz", "px", "py", "pz")

#: Below this forward pelvis speed (m/s, the kinematics file's net ``pelvis_tx`` progression
#: over its time) the pelvis is taken as not progressing (walking is 0.5-2 m/s).
TREADMILL_PELVIS_SPEED = 0.25
#: Below this (m/s, negative: backward) the median centre-of-pressure speed under the loaded
#: feet says the stance feet move backward: over ground the centre of pressure rolls forward
#: from heel to toe (+0.2 to +0.5 m/s); on subject01's treadmill it moves at -0.8 m/s.
TREADMILL_COP_SPEED = -0.25
#: A foot is loaded, for :meth:`Trial.progression`, above this fraction of the body weight.
LOADED_FRACTION = 0.2


@dataclass(frozen=True)
class FootGRF:
    """Ground reaction on one foot, in pygait's world frame (x forward, y left, z up).

    Attributes
    ----------
    time : numpy.ndarray
        ``(n,)`` GRF time base (s), the GRF file's own (600 Hz for subject01).
    force : numpy.ndarray
        ``(n, 3)`` force (N) exerted by the ground on the foot.
    cop : numpy.ndarray
        ``(n, 3)`` centre of pressure (m); x includes the treadmill shift.
    """

    time: np.ndarray
    force: np.ndarray
    cop: np.ndarray


@dataclass(frozen=True, order=True)
class GaitEvent:
    """A heel strike (``kind="on"``) or toe off (``kind="off"``) of one foot."""

    time: float
    side: Side
    kind: Literal["on", "off"]


@dataclass(frozen=True)
class Phase:
    """A complete gait phase between two detected events.

    Attributes
    ----------
    kind : {"ssp", "dsp"}
        Single support (one foot in contact) or double support (both).
    start, end : float
        Phase boundaries (s), both detected events.
    stance_side, swing_side : {"right", "left"} or None
        SSP only: the contacting foot and the other one.
    leading_side, trailing_side : {"right", "left"} or None
        DSP only: the foot that struck most recently, and the one about to push off.
    """

    kind: Literal["ssp", "dsp"]
    start: float
    end: float
    stance_side: Side | None = None
    swing_side: Side | None = None
    leading_side: Side | None = None
    trailing_side: Side | None = None

    @property
    def duration(self) -> float:
        """``end - start`` (s)."""
        return self.end - self.start


def _span(t: np.ndarray) -> str:
    return f"{t[0]:g}-{t[-1]:g} s"


def looks_like_treadmill(pelvis_speed: float, cop_speed: float) -> bool:
    """Whether :meth:`Trial.progression`'s speeds say treadmill walking: the pelvis not
    progressing (below :data:`TREADMILL_PELVIS_SPEED`) while the centre of pressure under
    the loaded feet moves backward (below :data:`TREADMILL_COP_SPEED`)."""
    return bool(abs(pelvis_speed) < TREADMILL_PELVIS_SPEED and cop_speed < TREADMILL_COP_SPEED)


def _crossings(t: np.ndarray, f: np.ndarray, threshold: float) -> list[tuple[float, str]]:
    """Threshold crossings of ``f`` as ``(time, "on"|"off")``.

    The time is that of the first sample in the new state (the instant the change is first
    seen), so events lie on the GRF sample grid; this is the convention of the trial READMEs.
    """
    above = f > threshold
    idx = np.flatnonzero(above[1:] != above[:-1]) + 1
    return [(float(t[i]), "on" if above[i] else "off") for i in idx]


@dataclass
class Trial:
    """A measured walking trial in pygait's conventions.

    Build it with :meth:`Trial.load`; the constructor takes already-read tables.

    Attributes
    ----------
    name : str
        Trial name.
    mass, height : float
        Subject mass (kg) and height (m).
    kinematics_table, moments_table, grf_table : Table
        The raw OpenSim tables (file columns, units and signs, whole time ranges).
    grf_columns : dict
        GRF column prefix per side (``prefix + vx|vy|vz|px|py|pz``).
    coordinate_map : list of ColumnMap
        Resolved ``[coordinates]`` mapping, in :data:`COORDINATES` order.
    treadmill_speed : float
        Belt speed (m/s); 0 for over-ground walking.
    model : pathlib.Path or None
        Scaled OpenSim model, if the manifest names one.
    event_threshold : float
        Vertical GRF threshold (N) for contact detection.
    cutoff_hz : float or None
        Low-pass cut-off for :meth:`state_at` (``None``: no filtering).
    source : str
        Manifest path, for messages.
    time : numpy.ndarray
        ``(n,)`` the kinematics times inside the files' common time range (s).
    coordinates, moments : numpy.ndarray
        ``(n, 9)`` coordinates (rad, m) and inverse-dynamics generalized forces (N m, N) at
        :attr:`time`, :data:`COORDINATES` order, pygait signs.
    grf : dict
        :class:`FootGRF` per side, on the GRF file's time base inside :attr:`time`'s range.
    """

    name: str
    mass: float
    height: float
    kinematics_table: Table
    moments_table: Table
    grf_table: Table
    grf_columns: dict[str, str]
    coordinate_map: list[ColumnMap]
    treadmill_speed: float = 0.0
    model: Path | None = None
    event_threshold: float = 20.0
    cutoff_hz: float | None = 6.0
    source: str = ""
    time: np.ndarray = field(init=False, repr=False)
    coordinates: np.ndarray = field(init=False, repr=False)
    moments: np.ndarray = field(init=False, repr=False)
    grf: dict[str, FootGRF] = field(init=False, repr=False)

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str],
        *,
        event_threshold: float = 20.0,
        cutoff_hz: float | None = 6.0,
    ) -> Trial:
        """Load a trial from its folder or its ``trial.toml``.

        Parameters
        ----------
        path : path-like
            A folder containing ``trial.toml``, or the manifest file itself.
        event_threshold : float, default 20.0
            Vertical GRF threshold (N) for heel strike / toe off detection.
        cutoff_hz : float or None, default 6.0
            Low-pass cut-off used by :meth:`state_at` (as the trial's ID setup).

        Returns
        -------
        Trial

        Raises
        ------
        DataError
            Missing or unparsable manifest, missing keys, missing files or columns, NaN data,
            non-positive mass or height.
        """
        p = Path(path)
        manifest = p / "trial.toml" if p.is_dir() else p
        src = str(manifest)
        try:
            with open(manifest, "rb") as fh:
                doc = tomllib.load(fh)
        except FileNotFoundError:
            raise DataError(f"{src}: trial manifest not found") from None
        except tomllib.TOMLDecodeError as exc:
            msg = str(exc).splitlines()[0] if str(exc) else "syntax error"
            raise DataError(f"{src}: cannot parse manifest ({msg})") from None
        except OSError as exc:
            raise DataError(f"{src}: cannot read manifest ({exc.strerror or exc})") from None

        missing = [k for k in _REQUIRED_KEYS if k not in doc]
        if missing:
            raise DataError(f"{src}: missing required key(s) {', '.join(missing)}")

        def number(key: str, default: float | None = None) -> float:
            v = doc.get(key, default)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise DataError(f"{src}: {key} must be a number, got {v!r}")
            return float(v)

        mass, height = number("mass"), number("height")
        if not mass > 0:
            raise DataError(f"{src}: mass must be positive, got {mass:g}")
        if not height > 0:
            raise DataError(f"{src}: height must be positive, got {height:g}")
        speed = number("treadmill_speed", 0.0)
        if not isinstance(doc["name"], str) or not doc["name"].strip():
            raise DataError(f"{src}: name must be a non-empty string")

        base = manifest.parent

        def file(key: str) -> Path:
            v = doc[key]
            if not isinstance(v, str) or not v:
                raise DataError(f"{src}: {key} must be a file path, got {v!r}")
            f = base / v
            if not f.is_file():
                raise DataError(f"{src}: {key} file not found: {f}")
            return f

        gc = doc["grf_columns"]
        if not isinstance(gc, Mapping):
            raise DataError(f"{src}: grf_columns must be a table with 'right' and 'left'")
        for side in SIDES:
            if not isinstance(gc.get(side), str):
                raise DataError(f"{src}: grf_columns.{side} (column prefix) missing")
        coords = doc.get("coordinates", {})
        if not isinstance(coords, Mapping):
            raise DataError(f"{src}: [coordinates] must be a table")

        model = file("model") if "model" in doc else None
        trial = cls(
            name=doc["name"],
            mass=mass,
            height=height,
            kinematics_table=read_table(file("kinematics")),
            moments_table=read_table(file("moments")),
            grf_table=read_table(file("grf")),
            grf_columns={s: gc[s] for s in SIDES},
            coordinate_map=resolve_mapping(coords, src),
            treadmill_speed=speed,
            model=model,
            event_threshold=float(event_threshold),
            cutoff_hz=cutoff_hz,
            source=src,
        )
        if "treadmill_speed" not in doc:
            pelvis, cop = trial.progression()
            if looks_like_treadmill(pelvis, cop):
                raise DataError(
                    f"{src}: looks like treadmill walking (the pelvis progresses at "
                    f"{pelvis:+.2f} m/s while the centre of pressure under the loaded foot "
                    f"moves at {cop:+.2f} m/s) but the manifest has no treadmill_speed: set "
                    "treadmill_speed = <belt speed, m/s> (0 for over-ground walking)"
                )
        return trial

    def __post_init__(self) -> None:
        kin, mom, grf = self.kinematics_table, self.moments_table, self.grf_table
        for table in (kin, mom, grf):
            if table.time.size < 2 or np.any(np.diff(table.time) <= 0):
                raise DataError(f"{table.source}: time must be strictly increasing")
        # The common time range of the three files. The ID time base differs from the IK's
        # by round-off (first time -5e-7 for subject01), so the moments may fall short of it
        # by half a kinematics sample (they are interpolated onto it).
        tk, tm, tg = kin.time, mom.time, grf.time
        half = 0.5 * float(np.median(np.diff(tk)))
        lo = max(tk[0], tg[0], tm[0] - half)
        hi = min(tk[-1], tg[-1], tm[-1] + half)
        keep = (tk >= lo - 1e-9) & (tk <= hi + 1e-9)
        if np.count_nonzero(keep) < 2:
            raise DataError(
                f"{self.source or kin.source}: the files have no common time range "
                f"(kinematics {_span(tk)}, moments {_span(tm)}, grf {_span(tg)})"
            )
        t = tk[keep].copy()
        self.time = t

        # Coordinates: mapped columns, signs, degrees -> radians (rotations only).
        deg = np.pi / 180.0 if kin.in_degrees else 1.0
        q = np.empty((t.size, len(COORDINATES)))
        for j, cm in enumerate(self.coordinate_map):
            scale = cm.sign * (1.0 if cm.is_translation else deg)
            q[:, j] = scale * kin.column(cm.column)[keep]
        # Treadmill trial -> belt frame (a Galilean change of frame: forces unchanged).
        q[:, COORDINATES.index("pelvis_tx")] += self.treadmill_speed * t
        self.coordinates = q

        # Generalized forces on the kinematics time base.
        tau = np.empty_like(q)
        for j, cm in enumerate(self.coordinate_map):
            tau[:, j] = cm.sign * np.interp(t, tm, mom.column(cm.moment_column))
        self.moments = tau

        # GRF on the common range: OpenSim frame (x forward, y up, z right) -> pygait (x
        # forward, y left, z up).
        in_range = (tg >= t[0] - 1e-9) & (tg <= t[-1] + 1e-9)
        tg = tg[in_range].copy()
        feet = {}
        for side in SIDES:
            c = self._grf_columns(side)
            c = {s: v[in_range] for s, v in c.items()}
            force = np.column_stack([c["vx"], -c["vz"], c["vy"]])
            cop = np.column_stack([c["px"] + self.treadmill_speed * tg, -c["pz"], c["py"]])
            feet[side] = FootGRF(time=tg, force=force, cop=cop)
        self.grf = feet

        self._spline = self._make_spline()
        self._events: list[GaitEvent] | None = None

    def _grf_columns(self, side: str) -> dict[str, np.ndarray]:
        grf, pre = self.grf_table, self.grf_columns[side]
        missing = [pre + s for s in _GRF_SUFFIXES if not grf.has_column(pre + s)]
        if missing:
            raise DataError(
                f"{grf.source or grf.name}: missing column {missing[0]!r} (grf_columns.{side} "
                f"= {pre!r} needs {pre}vx|vy|vz|px|py|pz); columns found: "
                f"{', '.join(grf.columns)}"
            )
        return {s: grf.column(pre + s) for s in _GRF_SUFFIXES}

    def progression(self) -> tuple[float, float]:
        """How the pelvis and the loaded feet move in the files' own (lab) frame.

        Returns
        -------
        pelvis_speed : float
            Net forward speed of ``pelvis_tx`` over the trial (m/s), before any treadmill
            shift: about 1.1-1.4 over ground, about 0 on a treadmill.
        cop_speed : float
            Median, over every contact of either foot that lasts at least 0.1 s while the
            foot carries more than :data:`LOADED_FRACTION` of the body weight, of the slope
            of a straight line fitted to the centre of pressure's x (m/s), before any
            treadmill shift: positive over ground (it rolls from heel to toe), negative on a
            treadmill (the stance foot moves backward with the belt). NaN without such a
            contact.
        """
        j = COORDINATES.index("pelvis_tx")
        pelvis = self.coordinates[:, j] - self.treadmill_speed * self.time
        pelvis_speed = float((pelvis[-1] - pelvis[0]) / (self.time[-1] - self.time[0]))
        slopes = []
        for side in SIDES:
            g = self.grf[side]
            loaded = g.force[:, 2] > LOADED_FRACTION * self.mass * GRAVITY
            edges = np.flatnonzero(np.diff(loaded.astype(np.int8))) + 1
            for run in np.split(np.arange(g.time.size), edges):
                if run.size < 3 or not loaded[run[0]]:
                    continue
                tr = g.time[run]
                if tr[-1] - tr[0] < 0.1:
                    continue
                x = g.cop[run, 0] - self.treadmill_speed * tr
                slopes.append(float(np.polyfit(tr - tr[0], x, 1)[0]))
        cop_speed = float(np.median(slopes)) if slopes else float("nan")
        return pelvis_speed, cop_speed

    # ------------------------------------------------------------------ states
    def _make_spline(self) -> CubicSpline:
        # Choice: zero-phase 4th-order Butterworth low-pass (filtfilt) at the ID setup's 6 Hz,
        # then an interpolating cubic spline of the filtered signal, so positions, velocities
        # and accelerations are mutually consistent and available at any time, and match what
        # OpenSim fed to inverse dynamics. (A smoothing spline needs a noise level we don't know.)
        q = self.coordinates
        if self.cutoff_hz is not None:
            fs = 1.0 / float(np.median(np.diff(self.time)))
            wn = self.cutoff_hz / (0.5 * fs)
            if not 0 < wn < 1:
                raise DataError(
                    f"{self.kinematics_table.source}: cut-off {self.cutoff_hz:g} Hz must be "
                    f"below the Nyquist frequency {0.5 * fs:g} Hz"
                )
            b, a = butter(4, wn)
            if q.shape[0] <= 3 * max(len(a), len(b)):
                raise DataError(
                    f"{self.kinematics_table.source}: too few samples ({q.shape[0]}) to filter"
                )
            q = filtfilt(b, a, q, axis=0)
        return CubicSpline(self.time, q, axis=0)

    def _check_time(self, t: float | np.ndarray) -> np.ndarray:
        ta = np.asarray(t, dtype=float)
        eps = 1e-9
        if np.any(ta < self.time[0] - eps) or np.any(ta > self.time[-1] + eps):
            raise DataError(
                f"{self.name}: time {t} outside the trial ({self.time[0]:g}-{self.time[-1]:g} s)"
            )
        return np.clip(ta, self.time[0], self.time[-1])

    def state_at(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured generalized positions and velocities at time ``t``.

        Low-pass filtered (zero-phase Butterworth, 4th order, :attr:`cutoff_hz`) then
        cubic-spline interpolated; velocities are the spline's derivative.

        Parameters
        ----------
        t : float or array_like
            Time(s) within the trial (s).

        Returns
        -------
        q, v : numpy.ndarray
            ``(9,)`` each for a scalar ``t`` (``(n, 9)`` for ``n`` times), pygait order, signs
            and units (rad, m; rad/s, m/s).
        """
        ta = self._check_time(t)
        return self._spline(ta), self._spline(ta, 1)

    def acceleration_at(self, t: float | np.ndarray) -> np.ndarray:
        """Measured generalized accelerations at ``t`` (second derivative, see :meth:`state_at`)."""
        return self._spline(self._check_time(t), 2)

    def moments_at(self, t: float | np.ndarray) -> np.ndarray:
        """Inverse-dynamics generalized forces at ``t`` (linear interpolation), pygait signs."""
        ta = self._check_time(t)
        return np.stack([np.interp(ta, self.time, c) for c in self.moments.T], axis=-1)

    # ------------------------------------------------------------------ events and phases
    def detect_events(self, threshold: float | None = None) -> list[GaitEvent]:
        """Heel strikes and toe offs from the vertical GRF.

        Parameters
        ----------
        threshold : float, optional
            Contact threshold on the vertical force (N); default :attr:`event_threshold`.

        Returns
        -------
        list of GaitEvent
            Sorted by time. A foot is in contact while its vertical force exceeds the
            threshold; an event's time is the first GRF sample in the new state. A contact
            state at the trial's start or end is not an event.
        """
        thr = self.event_threshold if threshold is None else float(threshold)
        events = []
        for side in SIDES:
            g = self.grf[side]
            for tt, kind in _crossings(g.time, g.force[:, 2], thr):
                events.append(GaitEvent(tt, side, kind))
        return sorted(events)

    @property
    def events(self) -> list[GaitEvent]:
        """Gait events at the default threshold (cached), sorted by time."""
        if self._events is None:
            self._events = self.detect_events()
        return list(self._events)

    def in_contact(self, side: str, t: float, threshold: float | None = None) -> bool:
        """Whether ``side``'s foot is in contact (vertical GRF above threshold) at ``t``."""
        thr = self.event_threshold if threshold is None else float(threshold)
        g = self.grf[side]
        return bool(np.interp(t, g.time, g.force[:, 2]) > thr)

    def phases(self, threshold: float | None = None) -> list[Phase]:
        """Complete single and double support phases, in time order.

        Each phase lies between two consecutive detected events; intervals that touch the
        trial's start or end, and flight intervals (no contact), are left out.

        Parameters
        ----------
        threshold : float, optional
            Contact threshold (N); default :attr:`event_threshold`.

        Returns
        -------
        list of Phase
        """
        thr = self.event_threshold if threshold is None else float(threshold)
        events = self.events if threshold is None else self.detect_events(thr)
        contact = {s: bool(self.grf[s].force[0, 2] > thr) for s in SIDES}
        out = []
        for e0, e1 in zip(events, events[1:], strict=False):
            contact[e0.side] = e0.kind == "on"
            if e1.time <= e0.time:
                continue
            n = int(contact["right"]) + int(contact["left"])
            if n == 2:
                # Both down: entered by a heel strike, so e0's side is the leading foot.
                lead = e0.side if e0.kind == "on" else other_side(e0.side)
                out.append(Phase("dsp", e0.time, e1.time, leading_side=lead,
                                 trailing_side=other_side(lead)))
            elif n == 1:
                stance = "right" if contact["right"] else "left"
                out.append(Phase("ssp", e0.time, e1.time, stance_side=stance,
                                 swing_side=other_side(stance)))
        return out

    def first_ssp_dsp(self, threshold: float | None = None) -> tuple[Phase, Phase]:
        """The first complete single support and the double support that follows it.

        Returns
        -------
        ssp, dsp : Phase
            ``dsp.start == ssp.end``; ``dsp.trailing_side == ssp.stance_side``.

        Raises
        ------
        DataError
            If the trial has no such pair.
        """
        ph = self.phases(threshold)
        for a, b in zip(ph, ph[1:], strict=False):
            if a.kind == "ssp" and b.kind == "dsp" and b.start == a.end:
                return a, b
        raise DataError(
            f"no complete single support phase followed by a double support in {self.name}"
        )
