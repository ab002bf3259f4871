"""The transtibial-amputee study (dissertation Sec. 7.2): the walks without a prosthesis and
with a passive or spring prosthetic ankle on each side, their rows and the study's checks.

The prosthesis itself (its passive law and the zero active-moment bound) is
:mod:`pygait.plant.prosthesis`; :func:`ankle_quasi_stiffness` measures the default spring
stiffness on a trial.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["DEFAULT_SIDE", "VARIANTS", "ankle_quasi_stiffness", "prosthesis_spec",
           "prosthesis_rows", "prosthesis_checks", "INTACT_TOLERANCE_PCT", "study_variants",
           "SIDES"]

#: The prosthetic side of the studies.
DEFAULT_SIDE = "right"
#: The variants on :data:`DEFAULT_SIDE`: label -> ``--prosthesis`` value (``pygait study
#: prosthesis`` walks them per side, :func:`study_variants`).
VARIANTS: dict[str, str] = {"none": "none", "passive": f"passive:{DEFAULT_SIDE}",
                            "spring": f"spring::{DEFAULT_SIDE}"}
#: Prosthetic sides of ``pygait study prosthesis --side``.
SIDES = ("right", "left")


def study_variants(sides: tuple[str, ...] = SIDES) -> dict[str, tuple[str, str, str | None]]:
    """The walks of ``pygait study prosthesis``: label -> ``(kind, --prosthesis value,
    side)``; one walk without a prosthesis and a passive and a spring walk per side
    (labels ``passive-right``, ``spring-left``, ...)."""
    out: dict[str, tuple[str, str, str | None]] = {"none": ("none", "none", None)}
    for side in sides:
        if side not in SIDES:
            raise ValueError(f"side must be one of {SIDES}, got {side!r}")
        for kind in ("passive", "spring"):
            out[f"{kind}-{side}"] = (kind, prosthesis_spec(kind, side), side)
    return out


#: "The intact side is barely affected": its COM velocity error moves less than this
#: (percentage points) from the walk without a prosthesis.
INTACT_TOLERANCE_PCT = 5.0


def ankle_quasi_stiffness(trial, side: str) -> list[float]:
    """Controlled-dorsiflexion quasi-stiffness (N m/rad) of each measured stance of ``side``.

    For each stance (heel strike to toe off of that foot, from the vertical GRF), the
    dorsiflexion phase runs from the smallest ankle angle in the stance's first third (the
    end of the plantarflexion after heel strike) to the largest ankle angle (peak
    dorsiflexion); the quasi-stiffness is minus the slope of the least-squares line of the
    inverse-dynamics ankle moment against the ankle angle over it, sampled at 120 Hz.

    Parameters
    ----------
    trial : pygait.data.Trial
        A measured trial.
    side : str
        ``"right"`` or ``"left"``.

    Returns
    -------
    list of float
        One value per complete stance, in time order.
    """
    from pygait.core.coordinates import COORDINATES

    j = COORDINATES.index(f"ankle_angle_{side[0]}")
    events = trial.events
    ons = [e.time for e in events if e.side == side and e.kind == "on"]
    offs = [e.time for e in events if e.side == side and e.kind == "off"]
    out = []
    for t0 in ons:
        t1 = min((t for t in offs if t > t0), default=None)
        if t1 is None:
            continue
        t = np.arange(t0, t1, 1.0 / 120.0)
        angle = trial.state_at(t)[0][:, j]
        moment = trial.moments_at(t)[:, j]
        i0 = int(np.argmin(angle[:max(1, len(angle) // 3)]))
        i1 = int(np.argmax(angle))
        if i1 - i0 < 3:
            continue
        slope = np.polyfit(angle[i0:i1 + 1], moment[i0:i1 + 1], 1)[0]
        out.append(float(-slope))
    return out


def prosthesis_spec(kind: str, side: str = DEFAULT_SIDE, stiffness: float | None = None) -> str:
    """The ``--prosthesis`` value of a variant (``none``, ``passive``, ``spring``)."""
    if kind == "none":
        return "none"
    if kind == "passive":
        return f"passive:{side}"
    if kind == "spring":
        return f"spring:{'' if stiffness is None else f'{stiffness:g}'}:{side}"
    raise ValueError(f"unknown prosthesis kind {kind!r}")


def prosthesis_rows(label: str, summary: dict[str, Any], side: str = DEFAULT_SIDE,
                    kind: str | None = None) -> list[dict[str, Any]]:
    """Per-step rows of Tables 7.4-7.7 from one walk's summary.

    Each step is labelled by the role of the prosthetic limb (on ``side``): ``"stance"``
    when the prosthetic side is the step's single-support stance leg (the trailing,
    pushing-off leg of its double support; Tables 7.4 and 7.6), ``"swing"`` otherwise (the
    intact limb pushes off; Tables 7.5 and 7.7). For the walk without a prosthesis the role
    is that of ``side``. ``kind`` (``none``, ``passive``, ``spring``) defaults to ``label``.
    """
    rows = []
    for k, step in enumerate(summary.get("steps", []), 1):
        row = {"variant": kind or label, "run": label, "prosthesis_side": side, "step": k,
               "stance_side": step["side"],
               "prosthesis_role": "stance" if step["side"] == side else "swing"}
        for key in ("step_length", "com_velocity"):
            if key in step:
                row[key] = dict(step[key])
        rows.append(row)
    return rows


def prosthesis_checks(rows: list[dict[str, Any]],
                      intact_tolerance_pct: float = INTACT_TOLERANCE_PCT) -> dict[str, Any]:
    """The expectations of Sec. 7.2 as numbers, each with whether it holds.

    ``passive_stance_short`` / ``spring_stance_short``: with the prosthesis in stance, the
    COM velocity falls short of the reference (error < 0) *and* further than without a
    prosthesis on the same step (the dissertation: -42.6 % passive, -23.4 % spring);
    ``spring_reduces_shortfall``: the spring's stance error is closer to zero than the
    passive one's; ``intact_barely_affected``: with the prosthesis in swing, each variant's
    COM velocity error is within ``intact_tolerance_pct`` percentage points of the walk
    without a prosthesis on the same step. Of a variant's steps in a role the earliest is
    used (a later step inherits the earlier steps' errors), so with prostheses on both sides
    each role comes from a first step. ``holds`` is ``None`` when a value is missing.
    """
    def error(variant: str, role: str) -> tuple[float | None, float | None, int | None]:
        """(variant's error, no-prosthesis error on the same step, step) of a role."""
        found = sorted((r for r in rows if r["variant"] == variant
                        and r["prosthesis_role"] == role and "com_velocity" in r),
                       key=lambda r: r.get("step", 0))
        if not found:
            return None, None, None
        row = found[0]
        base = next((float(b["com_velocity"]["error_pct"]) for b in rows
                     if b["variant"] == "none" and "com_velocity" in b
                     and b.get("step") == row.get("step")
                     and b.get("stance_side") == row.get("stance_side")
                     and b.get("prosthesis_side") == row.get("prosthesis_side")
                     and b["prosthesis_role"] == role), None)
        return float(row["com_velocity"]["error_pct"]), base, row.get("step")

    out: dict[str, Any] = {}
    for kind in ("passive", "spring"):
        e, base, step = error(kind, "stance")
        holds = None if e is None or base is None else bool(e < 0 and e < base)
        out[f"{kind}_stance_short"] = {"error_pct": e, "without_prosthesis_pct": base,
                                       "step": step, "holds": holds}
    ep, es = error("passive", "stance")[0], error("spring", "stance")[0]
    out["spring_reduces_shortfall"] = {
        "passive_pct": ep, "spring_pct": es,
        "holds": None if ep is None or es is None else bool(abs(es) < abs(ep))}
    deltas, steps = {}, {}
    for kind in ("passive", "spring"):
        e, base, steps[kind] = error(kind, "swing")
        deltas[kind] = None if e is None or base is None else e - base
    known = [d for d in deltas.values() if d is not None]
    out["intact_barely_affected"] = {
        "change_pct_points": deltas, "steps": steps,
        "tolerance_pct_points": intact_tolerance_pct,
        "holds": (None if len(known) < len(deltas) else
                  bool(all(abs(d) <= intact_tolerance_pct for d in known)))}
    return out
