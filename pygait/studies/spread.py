"""One walk is one sample: repeat a walk with its references nudged, and summarise the spread.

The closed loop amplifies tiny differences. References changed by 0.01 % (0.07 mm of step
length) move subject01's step-1 COM-velocity error over 1.3 points and step 4's over 8.8
(docs/mpc.md, "One walk is one sample: the noise floor"). A difference between two variants
of a study means something only against that spread, so ``pygait study --repeats N`` walks
every variant ``N`` times, the first as specified and the others with the references scaled
by :func:`perturbations`, and reports :func:`spread`.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from pygait.studies.walk import WalkSpec

__all__ = ["REPEAT_SCALE", "perturbations", "repeated", "spread"]

#: The PD loops' per-step errors a walk's ``pd_tracking`` reports (deg).
PD_ERRORS = ("hat_max_error_deg", "stance_knee_max_error_deg", "stance_knee_loop_error_deg")

#: Relative size of the reference nudges of the repeats (0.01 %): far below anything a
#: reference means physically, so that the spread is the walk's own.
REPEAT_SCALE = 1e-4


def perturbations(n: int, scale: float = REPEAT_SCALE) -> list[tuple[float, float]]:
    """``n`` pairs ``(step-length factor, COM-velocity factor)``: first ``(1, 1)``, then the
    COM velocity down and up and the step length down and up by ``scale``, then the same by
    ``2 scale``, and so on (one reference at a time).

    Examples
    --------
    >>> perturbations(3, 0.01)
    [(1.0, 1.0), (1.0, 0.99), (1.0, 1.01)]
    """
    if n < 1:
        raise ValueError(f"need at least one walk, got {n}")
    out = [(1.0, 1.0)]
    for k in range(1, n):
        m = scale * math.ceil(k / 4)
        out.append([(1.0, 1.0 - m), (1.0, 1.0 + m), (1.0 - m, 1.0), (1.0 + m, 1.0)][(k - 1) % 4])
    return out


def repeated(spec: WalkSpec, n: int, scale: float = REPEAT_SCALE) -> list[WalkSpec]:
    """``spec`` and its ``n - 1`` repeats (keys ``KEY~1``, ``KEY~2``, ...; ``meta`` gains
    ``repeat_of`` and the two factors). The spec needs constant references (a study's)."""
    if spec.step_length is None or spec.com_velocity is None:
        raise ValueError(f"{spec.key}: repeats need constant step-length and COM-velocity "
                         "references")
    out = [spec]
    for k, (f_sl, f_v) in enumerate(perturbations(n, scale)[1:], 1):
        out.append(replace(spec, key=f"{spec.key}~{k}",
                           step_length=spec.step_length * f_sl,
                           com_velocity=spec.com_velocity * f_v,
                           meta={**spec.meta, "repeat_of": spec.key,
                                 "step_length_factor": f_sl, "com_velocity_factor": f_v}))
    return out


def _stats(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    a = np.asarray(values, dtype=float)
    return {"mean": float(a.mean()), "sd": float(a.std(ddof=1)) if a.size > 1 else 0.0,
            "min": float(a.min()), "max": float(a.max())}


def spread(summaries: list[dict[str, Any]]) -> dict[str, Any]:
    """The spread of the repeats of one walk.

    Parameters
    ----------
    summaries
        ``pygait walk --json`` summaries (or study rows: ``status`` and ``steps`` with
        ``step_length`` / ``com_velocity`` ``error_pct``).

    Returns
    -------
    dict
        ``walks``, ``ok`` (how many have status "ok"), and per step ``step`` (1-based),
        ``n`` (walks that reached it) and for ``step_length`` and ``com_velocity`` the
        ``mean``, sample ``sd``, ``min`` and ``max`` of the errors in % (``None`` where no
        walk has it). Where the summaries carry them (walks compared with a trial, walks
        with PD loops): per step the same statistics of the PD loops' largest errors
        (``hat_max_error_deg``, ``stance_knee_max_error_deg``, from ``pd_tracking``), and
        ``rmse_deg``: per joint role, those of the full-step kinematic RMSE against the
        trial (deg).
    """
    steps = max((len(s["steps"]) for s in summaries), default=0)
    per_step = []
    for k in range(steps):
        reached = [s["steps"][k] for s in summaries if len(s["steps"]) > k]
        entry: dict[str, Any] = {"step": k + 1, "n": len(reached)}
        for name in ("step_length", "com_velocity"):
            entry[name] = _stats([st[name]["error_pct"] for st in reached if name in st])
        tracked = [row for s in summaries for row in s.get("pd_tracking") or ()
                   if row.get("step") == k + 1]
        for name in PD_ERRORS:
            values = [row[name] for row in tracked if row.get(name) is not None]
            if values:
                entry[name] = _stats(values)
        per_step.append(entry)
    out = {"walks": len(summaries), "ok": sum(s["status"] == "ok" for s in summaries),
           "steps": per_step}
    compared = [s["rmse_deg"] for s in summaries if s.get("rmse_deg")]
    if compared:
        out["rmse_deg"] = {joint: _stats([r[joint]["full"] for r in compared
                                          if joint in r])
                           for joint in compared[0]}
    return out
