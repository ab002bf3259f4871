"""How a walk responded to its pushes: the steps until its references were met again."""

from __future__ import annotations

from collections.abc import Sequence

from pygait.plant.disturbances import Push

__all__ = ["RECOVERED_PCT", "push_responses"]

#: A step has recovered when its reference errors are within this (%).
RECOVERED_PCT = 2.0


def _checks_after(step: dict, phases: list[dict], index: int, t: float) -> list[float] | None:
    """Step ``index``'s reference errors (%) measured after time ``t``, or ``None`` when
    the step did not end (the walk stopped in it)."""
    ends = {phase["kind"]: phase.get("end") for phase in phases if phase["step"] == index}
    if ends.get("dsp") is None or "com_velocity" not in step:
        return None
    errors = [step["com_velocity"]["error_pct"]]
    if ends["ssp"] > t:
        errors.append(step["step_length"]["error_pct"])
    return errors


def push_responses(pushes: Sequence[Push], start: float, phases: list[dict],
                   steps: list[dict], status: str) -> list[dict]:
    """Each push's record for the walk JSON: the push, the step and the phase kind it began
    in (``step``, 1-based; ``phase``: ``"ssp"``, ``"dsp"``, ``"start"`` or ``"stand"``) and
    ``recovered_after_steps``.

    ``recovered_after_steps`` counts the steps from the pushed one (0: the pushed step
    itself) to the first from which on every step meets its references within
    :data:`RECOVERED_PCT` (only the checks measured after the push count in the pushed
    step); ``None`` when the walker fell or the walk ended before that (a walk that missed
    a reference by more than its tolerance, status ``"infeasible"``, may still recover).

    Parameters
    ----------
    pushes
        The walk's pushes (times from the walk's start).
    start
        The plant time of the walk's start (s).
    phases, steps
        The walk's phase records (``kind``, 0-based ``step``, ``start``, ``end``) and its
        step reports (the walk JSON's ``steps``).
    status
        The walk's status.
    """
    out = []
    for push in pushes:
        t = start + push.time
        during = next((phase for phase in phases
                       if phase["start"] <= t < phase.get("end", float("inf"))), None)
        pushed = None if during is None else during["step"]
        recovered = None
        if pushed is not None and status != "fell":
            for first in range(pushed, len(steps)):
                checks = [_checks_after(steps[k], phases, k, t) for k in range(first,
                                                                              len(steps))]
                if all(c is not None and all(abs(e) <= RECOVERED_PCT for e in c)
                       for c in checks):
                    recovered = first - pushed
                    break
        out.append({**push.to_dict(), "step": None if pushed is None else pushed + 1,
                    "phase": None if during is None else during["kind"],
                    "recovered_after_steps": recovered})
    return out
