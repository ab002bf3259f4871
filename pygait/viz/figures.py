"""Figures of a walk (matplotlib, Agg; files only): the dissertation's Ch. 6 comparisons.

:func:`plot_result` writes, for one :class:`~pygait.sim.result.WalkResult`:

``angles``
    The six joint angles by *role* (rows: stance leg, swing leg; columns: hip, knee, ankle;
    degrees, clinical signs), as Figs. 6.1-6.6. A step is a single support and the double
    support after it; its stance leg is the SSP stance leg, which is the trailing
    (pushing-off) leg of the DSP, so the curves switch sides at every heel strike.
``moments``
    The joint moments in the same layout (Figs. 6.7-6.12): the simulated net moment
    (active + passive, comparable with inverse dynamics) and, when the passive part is not
    zero, the active moment alone.
``grf``
    Vertical and horizontal ground reaction force summed per foot (heel + toe).
``stick``
    A stick-figure strip of the first complete step (and of the measured step).

With a trial the measured curves are drawn too (dashed black), aligned in time at the first
single support (:func:`pygait.viz.replay.time_offset`). Double supports are shaded grey.
:func:`plot_variants` overlays several results' angles and moments over one normalised step
(the mean of their complete steps), for studies.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot, no global backend
state) and written atomically.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pygait.core.coordinates import COORDINATES
from pygait.core.sides import JOINTS as COORDINATE_PREFIX
from pygait.core.sides import LETTER, ROLES
from pygait.model import FOOT_POINTS
from pygait.sim.result import step_windows

__all__ = ["plot_result", "plot_variants", "FORMATS", "role_series", "step_windows"]

#: Output formats accepted.
FORMATS = ("png", "svg", "pdf")

#: The joints of the figures' columns, proximal first.
JOINTS = ("hip", "knee", "ankle")
_DPI = 110
_STICK_SPACING = 0.8  # m between the poses of the stick-figure strip


# ---------------------------------------------------------------------- data helpers
def _roles_of_phase(phase: dict) -> tuple[str, str] | None:
    """(stance side, swing side) of the step a phase belongs to."""
    if phase.get("kind") == "ssp":
        return phase.get("stance_side"), phase.get("swing_side")
    if phase.get("kind") == "dsp":
        return phase.get("trailing_side"), phase.get("leading_side")
    return None


def _sample_sides(result) -> tuple[np.ndarray, np.ndarray]:
    """Per sample: the stance and swing side ('' outside every phase)."""
    n = len(result.time)
    stance = np.full(n, "", dtype=object)
    swing = np.full(n, "", dtype=object)
    if not result.phases:
        return stance, swing
    t = np.asarray(result.time)
    idx = np.asarray(result.phase_index)
    for k, phase in enumerate(result.phases):
        roles = _roles_of_phase(phase)
        if roles is None or None in roles:
            continue
        m = (idx == k) & (t >= phase["start"] - 1e-9) & (t <= phase["end"] + 1e-9)
        stance[m], swing[m] = roles
    return stance, swing


def role_series(result, values: np.ndarray, offset: int = 0
                ) -> tuple[np.ndarray, dict[str, dict[str, np.ndarray]]]:
    """Joint values by role, ready to plot: ``time, {role: {joint: array}}``.

    Parameters
    ----------
    result : WalkResult
        Supplies the phases (roles) of each sample.
    values : numpy.ndarray
        ``(n, k)`` columns in :data:`COORDINATES` order starting at coordinate ``offset``
        (``q``: offset 0; ``tau``: offset 3).
    offset : int
        Index in :data:`COORDINATES` of ``values``' first column.

    Returns
    -------
    time : numpy.ndarray
        The result's time with a NaN inserted wherever the roles change side.
    series : dict
        ``{role: {joint: array}}`` on that time axis: NaN outside every phase and at the
        inserted samples, so plotted lines break at heel strikes instead of jumping between
        legs.
    """
    stance, swing = _sample_sides(result)
    change = np.flatnonzero(stance[1:] != stance[:-1]) + 1
    out: dict[str, dict[str, np.ndarray]] = {}
    for role, sides in (("stance", stance), ("swing", swing)):
        out[role] = {}
        for joint in JOINTS:
            y = np.full(len(sides), np.nan)
            for side, suffix in LETTER.items():
                m = sides == side
                y[m] = values[m, COORDINATES.index(f"{COORDINATE_PREFIX[joint]}_{suffix}") - offset]
            out[role][joint] = np.insert(y, change, np.nan)
    return np.insert(np.asarray(result.time, float), change, np.nan), out


def _experiment(result, trial):
    """(replay of the trial, alignment ``(dt, dx)``) or (None, (0, 0))."""
    if trial is None:
        return None, (0.0, 0.0)
    from pygait.viz.replay import align_to_trial, result_from_trial

    return result_from_trial(trial), align_to_trial(result, trial)


def _shade(ax, result, shift: float = 0.0) -> None:
    for phase in result.phases:
        if phase.get("kind") == "dsp":
            ax.axvspan(phase["start"] - shift, phase["end"] - shift, color="0.88", lw=0,
                       zorder=0)


def _check_formats(formats: Sequence[str]) -> tuple[str, ...]:
    if isinstance(formats, str):
        formats = [f for f in formats.split(",") if f.strip()]
    fmts = tuple(f.strip().lower().lstrip(".") for f in formats)
    bad = [f for f in fmts if f not in FORMATS]
    if bad or not fmts:
        raise ValueError(f"unsupported figure format(s) {', '.join(bad) or '(none)'}; "
                         f"choose from {', '.join(FORMATS)}")
    return fmts


def _save(fig, out_dir: Path, stem: str, formats: tuple[str, ...]) -> list[Path]:
    """Write ``fig`` as ``out_dir/stem.<fmt>`` for each format, each atomically."""
    umask = os.umask(0)
    os.umask(umask)
    written = []
    for fmt in formats:
        path = out_dir / f"{stem}.{fmt}"
        fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
        try:
            fig.savefig(tmp, format=fmt, dpi=_DPI)
            os.chmod(tmp, 0o666 & ~umask)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        written.append(path)
    return written


def _new_figure(rows: int, cols: int, size: tuple[float, float]):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def _title(result, what: str) -> str:
    name = ""
    if isinstance(result.subject, dict):
        name = result.subject.get("name", "")
    name = name or result.summary.get("subject", "") or result.summary.get("trial", "")
    status = f"status {result.status}" if result.status != "ok" else ""
    tail = ", ".join(x for x in (name, status) if x)
    return f"{what}: {tail}" if tail else what


# ---------------------------------------------------------------------- figures
def _role_figure(result, exp, dt: float, kind: str):
    """Angles (kind 'angles') or moments ('moments') by role and joint."""
    fig, axes = _new_figure(2, 3, (12, 6.2))
    t = np.asarray(result.time, float)
    extra = ref = None
    if kind == "angles":
        tt, sim = role_series(result, np.degrees(result.q), 0)
        if exp is not None:
            te, ref = role_series(exp, np.degrees(exp.q), 0)
        unit = "deg"
    else:
        tt, sim = role_series(result, np.asarray(result.tau) + np.asarray(result.tau_passive), 3)
        if np.any(np.asarray(result.tau_passive) != 0):
            _, extra = role_series(result, np.asarray(result.tau), 3)
        if exp is not None:
            te, ref = role_series(exp, np.asarray(exp.tau), 3)
        unit = "N m"
    for r, role in enumerate(ROLES):
        for c, joint in enumerate(JOINTS):
            ax = axes[r, c]
            _shade(ax, result)
            label = "simulated" if kind == "angles" else "simulated (active + passive)"
            ax.plot(tt, sim[role][joint], "C0-", lw=1.6, label=label)
            if extra is not None:
                ax.plot(tt, extra[role][joint], "C0:", lw=1.0, label="simulated active")
            if ref is not None:
                ax.plot(te - dt, ref[role][joint], "k--", lw=1.2, label="measured")
            ax.set_xlim(t[0], t[-1])
            ax.set_title(f"{role} {joint}", fontsize=10)
            ax.set_ylabel(unit)
            ax.grid(True, lw=0.3, alpha=0.6)
            if r == 1:
                ax.set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=8, loc="best")
    what = "joint angles" if kind == "angles" else "joint moments"
    fig.suptitle(_title(result, f"{what} by role (grey: double support)"), fontsize=11)
    return fig


def _grf_figure(result, trial, dt: float):
    fig, axes = _new_figure(2, 2, (11, 5.8))
    t = np.asarray(result.time, float)
    grf = np.asarray(result.grf, float)
    for c, side in enumerate(("right", "left")):
        heel, toe = FOOT_POINTS[side]
        total = grf[:, heel, :] + grf[:, toe, :]
        for r, (comp, name) in enumerate(((1, "vertical"), (0, "horizontal"))):
            ax = axes[r, c]
            _shade(ax, result)
            ax.plot(t, total[:, comp], "C0-", lw=1.5, label="simulated (heel + toe)")
            if trial is not None:
                g = trial.grf[side]
                m = (g.time >= t[0] + dt) & (g.time <= t[-1] + dt)
                ax.plot(g.time[m] - dt, g.force[m, 2 if comp == 1 else 0], "k--", lw=1.0,
                        label="measured")
            ax.set_xlim(t[0], t[-1])
            ax.set_title(f"{name} GRF, {side} foot", fontsize=10)
            ax.set_ylabel("N")
            ax.grid(True, lw=0.3, alpha=0.6)
            if r == 1:
                ax.set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(_title(result, "ground reaction forces (grey: double support)"), fontsize=11)
    return fig


def _skeleton(urdf: str):
    """A function q (COORDINATES order) -> dict of 2-D (x, z) polylines of the walker."""
    import pinocchio as pin

    from pygait.viz.animation import pinocchio_permutation

    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    visual = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL)
    vdata = pin.GeometryData(visual)
    perm = pinocchio_permutation(model)
    head = next((i for i, g in enumerate(visual.geometryObjects)
                 if g.name.startswith("hat") and type(g.geometry).__name__ == "Sphere"), None)
    jid = {name: model.getJointId(name) for name in COORDINATES}
    fid = {name: model.getFrameId(name) for name in ("heel_r", "toe_r", "heel_l", "toe_l")}

    def lines(q_coord: np.ndarray) -> dict[str, np.ndarray]:
        q = np.empty(model.nq)
        q[perm] = q_coord
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        out = {}
        hips = []
        for side, s in LETTER.items():
            pts = [data.oMi[jid[f"{COORDINATE_PREFIX[j]}_{s}"]].translation for j in JOINTS]
            heel, toe = (data.oMf[fid[f"{p}_{s}"]].translation for p in ("heel", "toe"))
            out[side] = np.array([*pts, heel, toe, pts[2]])[:, [0, 2]]
            hips.append(pts[0])
        hip = 0.5 * (hips[0] + hips[1])
        if head is not None:
            pin.updateGeometryPlacements(model, data, visual, vdata)
            top = vdata.oMg[head].translation
        else:  # pragma: no cover - pygait URDFs have a head sphere
            top = hip + data.oMi[jid["pelvis_tilt"]].rotation @ np.array([0, 0, 0.8])
        out["hat"] = np.array([hip, top])[:, [0, 2]]
        return out

    return lines


def _stick_figure(result, replay, align: tuple[float, float]):
    steps = step_windows(result)
    if steps:
        t0, _, t1, stance, _ = steps[0]
        what = f"first complete step ({stance} stance)"
    else:
        t0, t1 = float(result.time[0]), float(result.time[-1])
        what = "whole walk (no complete step)"
    n = 9
    times = np.linspace(t0, t1, n)
    q_sim = np.column_stack([np.interp(times, result.time, c) for c in np.asarray(result.q).T])
    rows = [("simulated", _skeleton(result.urdf), q_sim)]
    dt, dx = align
    if replay is not None:
        tt = times + dt
        q_tr = np.column_stack([np.interp(tt, replay.time, c) for c in replay.q.T])
        q_tr[:, 0] += dx
        rows.append(("measured", _skeleton(replay.urdf), q_tr))
    fig, axes = _new_figure(len(rows), 1, (12, 2.9 * len(rows)))
    colors = {"right": "C3", "left": "C0", "hat": "0.35"}
    for r, (name, skeleton, qs) in enumerate(rows):
        ax = axes[r, 0]
        for k, q in enumerate(qs):
            # film strip: pose k in slot k (pelvis at k * spacing), in its own true shape
            shift = k * _STICK_SPACING - q[0]
            for part, line in skeleton(q).items():
                ax.plot(line[:, 0] + shift, line[:, 1], "-", color=colors[part],
                        lw=2.2 if part == "hat" else 1.6, solid_capstyle="round")
            ax.text(k * _STICK_SPACING, -0.12, f"{times[k]:.2f} s", ha="center", va="top",
                    fontsize=8)
        ax.axhline(0.0, color="0.4", lw=1)
        ax.set_aspect("equal")
        ax.set_xlim(-0.7, (n - 1) * _STICK_SPACING + 0.7)
        ax.set_ylim(-0.25, 1.95)
        ax.set_xticks([])
        ax.set_ylabel("z (m)")
        ax.set_title(f"{name}" + (f" (trial time = time + {dt:.2f} s)" if name == "measured"
                                  else "") + "; red right leg, blue left leg", fontsize=10)
    fig.suptitle(_title(result, f"stick figures, {what}, {n} poses, each in its own slot"),
                 fontsize=11)
    return fig


def plot_result(result, out_dir: str | Path, trial=None,
                formats: Sequence[str] = ("png",)) -> list[Path]:
    """Write the figures of one walk (see the module docstring).

    Parameters
    ----------
    result : WalkResult
        The walk.
    out_dir : path-like
        Output folder (created if missing).
    trial : pygait.data.Trial, optional
        Measured trial for the experimental curves, aligned at the first single support.
    formats : sequence of str
        Any of :data:`FORMATS`; one file per figure and format.

    Returns
    -------
    list of pathlib.Path
        ``angles``, ``moments``, ``grf``, ``stick`` in each format, in that order.

    Raises
    ------
    ValueError
        Unknown format, or a result without samples.
    """
    fmts = _check_formats(formats)
    if len(result.time) < 2:
        raise ValueError("a result needs at least two samples to plot")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    exp, align = _experiment(result, trial)
    dt = align[0]
    written: list[Path] = []
    builders = (("angles", lambda: _role_figure(result, exp, dt, "angles")),
                ("moments", lambda: _role_figure(result, exp, dt, "moments")),
                ("grf", lambda: _grf_figure(result, trial, dt)),
                ("stick", lambda: _stick_figure(result, exp, align)))
    for stem, build in builders:
        written += _save(build(), out, stem, fmts)
    return written


# ---------------------------------------------------------------------- variants
def _mean_step(result, values: np.ndarray, offset: int, n: int = 101):
    """Mean over complete steps of values by role, on 0-100 % of the step."""
    steps = step_windows(result)
    if not steps:
        return None, None
    pct = np.linspace(0.0, 100.0, n)
    acc = {role: {joint: [] for joint in JOINTS} for role in ROLES}
    split = []
    t = np.asarray(result.time, float)
    for t0, tm, t1, stance, swing in steps:
        tt = t0 + pct / 100.0 * (t1 - t0)
        split.append(100.0 * (tm - t0) / (t1 - t0))
        for role, side in (("stance", stance), ("swing", swing)):
            for joint in JOINTS:
                j = COORDINATES.index(f"{COORDINATE_PREFIX[joint]}_{LETTER[side]}") - offset
                acc[role][joint].append(np.interp(tt, t, values[:, j]))
    mean = {role: {j: np.mean(v, axis=0) for j, v in per.items()} for role, per in acc.items()}
    return mean, float(np.mean(split))


def plot_variants(results: Sequence, labels: Sequence[str], out_dir: str | Path, *,
                  trial=None, formats: Sequence[str] = ("png",), prefix: str = "variants"
                  ) -> list[Path]:
    """Overlay several walks' joint angles and moments over one normalised step.

    Each result contributes the mean, over its complete steps (SSP + DSP), of each joint by
    role, resampled on 0-100 % of the step; a dotted vertical line in its colour marks its
    mean SSP/DSP boundary. With a trial, its mean step is drawn dashed black.

    Parameters
    ----------
    results : sequence of WalkResult
        The walks (e.g. the speeds or prosthesis variants of a study).
    labels : sequence of str
        One legend label per result.
    out_dir : path-like
        Output folder (created if missing).
    trial : pygait.data.Trial, optional
        Measured reference.
    formats : sequence of str
        Any of :data:`FORMATS`.
    prefix : str
        File name prefix: ``<prefix>_angles.<fmt>``, ``<prefix>_moments.<fmt>``.

    Returns
    -------
    list of pathlib.Path
        The files written.

    Raises
    ------
    ValueError
        Labels and results differ in number, no results, a result without a complete step,
        or an unknown format.
    """
    fmts = _check_formats(formats)
    if len(results) != len(labels):
        raise ValueError(f"{len(results)} results but {len(labels)} labels")
    if not results:
        raise ValueError("no results to compare")
    ref = None
    if trial is not None:
        from pygait.viz.replay import result_from_trial

        ref = result_from_trial(trial)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for kind, unit in (("angles", "deg"), ("moments", "N m")):
        fig, axes = _new_figure(2, 3, (12, 6.2))

        def values(res, kind=kind):
            if kind == "angles":
                return np.degrees(res.q), 0
            return np.asarray(res.tau) + np.asarray(res.tau_passive), 3

        curves = []
        for res, label in zip(results, labels, strict=True):
            v, off = values(res)
            mean, split = _mean_step(res, v, off)
            if mean is None:
                raise ValueError(f"result {label!r} has no complete step (SSP + DSP)")
            curves.append((label, mean, split))
        pct = np.linspace(0.0, 100.0, 101)
        ref_mean = None
        if ref is not None:
            v, off = values(ref)
            ref_mean, ref_split = _mean_step(ref, v, off)
        for r, role in enumerate(ROLES):
            for c, joint in enumerate(JOINTS):
                ax = axes[r, c]
                for k, (label, mean, split) in enumerate(curves):
                    ax.plot(pct, mean[role][joint], "-", color=f"C{k}", lw=1.5, label=label)
                    ax.axvline(split, color=f"C{k}", ls=":", lw=0.8)
                if ref_mean is not None:
                    ax.plot(pct, ref_mean[role][joint], "k--", lw=1.2, label="measured")
                    ax.axvline(ref_split, color="k", ls=":", lw=0.8)
                ax.set_title(f"{role} {joint}", fontsize=10)
                ax.set_ylabel(unit)
                ax.grid(True, lw=0.3, alpha=0.6)
                if r == 1:
                    ax.set_xlabel("% of step (SSP then DSP)")
        axes[0, 0].legend(fontsize=8)
        what = "joint angles" if kind == "angles" else "joint moments (active + passive)"
        fig.suptitle(f"{what} by role, mean step (dotted: SSP/DSP boundary)", fontsize=11)
        written += _save(fig, out, f"{prefix}_{kind}", fmts)
    return written
