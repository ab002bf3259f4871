"""Simulated vs measured joint angles of an open-loop run, per joint and phase (Appendix A)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pygait.analysis.openloop import OpenLoopResult
from pygait.core.coordinates import COORDINATES
from pygait.core.sides import JOINTS, LETTER
from pygait.model import FOOT_POINTS

__all__ = ["plot_openloop"]



def plot_openloop(results: OpenLoopResult | list[OpenLoopResult], path: str | Path,
                  title: str = "", trial=None) -> Path:
    """Write a PNG: one panel per phase, role and joint (Appendix A), and the vertical GRF.

    Parameters
    ----------
    results
        One open-loop run (both phases) or one run per phase (per-phase parameter sets).
    path
        Output PNG.
    title
        Figure title.
    trial
        The measured :class:`~pygait.data.Trial`, to draw its vertical GRF too.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    import matplotlib

    matplotlib.use("Agg")  # files only, no display
    import matplotlib.pyplot as plt

    runs = results if isinstance(results, list) else [results]
    phases = [(name, run) for run in runs for name in run.roles]
    rows = [(name, role, run) for name, run in phases for role in ("stance", "swing")]
    fig, axes = plt.subplots(len(rows) + 1, 3, figsize=(12, 2.3 * (len(rows) + 1)),
                             squeeze=False)
    for r, (name, role, run) in enumerate(rows):
        side = run.roles[name][role]
        m = run.phase_of[name]
        for c, joint in enumerate(("ankle", "knee", "hip")):
            ax = axes[r, c]
            j = COORDINATES.index(f"{JOINTS[joint]}_{LETTER[side]}")
            ax.plot(run.t[m], np.degrees(run.measured[m, j]), "k--", label="measured")
            ax.plot(run.t[m], np.degrees(run.simulated[m, j]), "C0-", label="simulated")
            rmse = run.rmse_deg[f"{role}_{joint}"][name]
            ax.set_title(f"{name.upper()} {role} {joint} ({side}): RMSE {rmse:.2f} deg",
                         fontsize=9)
            ax.set_ylabel("deg")
            if r == 0 and c == 0:
                ax.legend(fontsize=8)
    for c, side in enumerate(("right", "left")):
        ax = axes[-1, c]
        lo, hi = np.inf, -np.inf
        for run in runs:
            tr = run.trajectory
            if not tr:
                continue
            a, b = FOOT_POINTS[side]
            ax.plot(tr["t"], tr["grf"][:, a, 1] + tr["grf"][:, b, 1], "C0-")
            lo, hi = min(lo, tr["t"][0]), max(hi, tr["t"][-1])
        if trial is not None and np.isfinite(lo):
            g = trial.grf[side]
            m = (g.time >= lo) & (g.time <= hi)
            ax.plot(g.time[m], g.force[m, 2], "k--")
        ax.set_title(f"vertical GRF {side}: measured (dashed), simulated", fontsize=9)
        ax.set_ylabel("N")
        ax.set_xlabel("time (s)")
    axes[-1, 2].axis("off")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
