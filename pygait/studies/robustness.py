"""How robust a walker is: survival rates over plant-mismatch and state-noise seeds and over
pushes, and the largest push it survives.

A walk *survives* when it completes every requested step: it does not fall, each swing
foot touches down and each double support ends (a walk that misses a reference by more than
its tolerance, status ``"infeasible"``, has still survived). Pushes act on the pelvis for
:data:`PUSH_DURATION` s at the planned middle of the single or the double support of step
:data:`PUSH_STEP` (1-based); their magnitudes are given as fractions of the body weight.
The walks run on Dask (:func:`~pygait.studies.sweep.run_sweep`); the largest survivable
push is found by bisection (:func:`bisect_pushes`), one walk per unresolved case per round.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from pygait.control.plan import GaitPlan
from pygait.core.gravity import GRAVITY
from pygait.studies.walk import WalkSpec

__all__ = ["PUSH_STEP", "PUSH_DURATION", "BISECT_TOLERANCE", "STEPS_AFTER", "PUSH_CASES",
           "PushCase", "push_time", "survived",
           "seed_specs", "push_specs", "survival_table", "bisect_pushes",
           "format_robustness", "body_weight"]

#: The pushed step (1-based): the walk has settled from its initial state by then.
PUSH_STEP = 2
#: A push's duration (s).
PUSH_DURATION = 0.1
#: The bisection's resolution (fraction of the body weight).
BISECT_TOLERANCE = 0.02
#: Steps walked after the pushed one: the walker must take them to survive.
STEPS_AFTER = 2


@dataclass(frozen=True)
class PushCase:
    """A push direction (``"forward"``/``"backward"``) at the middle of a phase
    (``"ssp"``/``"dsp"``)."""

    direction: str
    phase: str

    @property
    def name(self) -> str:
        return f"{self.direction}-{self.phase}"

    @property
    def sign(self) -> float:
        return 1.0 if self.direction == "forward" else -1.0


#: The four cases the largest survivable push is reported for.
PUSH_CASES = tuple(PushCase(d, p) for p in ("ssp", "dsp") for d in ("forward", "backward"))


def push_time(plan: GaitPlan, phase: str, step: int = PUSH_STEP) -> float:
    """The planned middle (s from the walk's start) of ``phase`` of ``step`` (1-based)."""
    start = sum(plan.step(k).ssp_duration + plan.step(k).dsp_duration for k in range(step - 1))
    ref = plan.step(step - 1)
    return start + (0.5 * ref.ssp_duration if phase == "ssp"
                    else ref.ssp_duration + 0.5 * ref.dsp_duration)


def survived(row: dict[str, Any]) -> bool:
    """Whether a sweep row's walk completed every requested step."""
    return bool(row.get("completed"))


def seed_specs(base: WalkSpec, seeds: Sequence[int], mismatch: float | None = None,
               noise_deg: float | None = None) -> list[WalkSpec]:
    """One walk of ``base`` per seed, with a plant mismatch of ``mismatch`` and/or a state
    noise of ``noise_deg`` (keys ``mismatch0.05-s1``, ``noise0.5-s1``, ...)."""
    specs = []
    for seed in seeds:
        parts, changes = [], {}
        if mismatch is not None:
            parts.append(f"mismatch{mismatch:g}")
            changes["plant_mismatch"] = {"fraction": mismatch, "seed": int(seed)}
        if noise_deg is not None:
            parts.append(f"noise{noise_deg:g}")
            changes["state_noise"] = {"deg": noise_deg, "seed": int(seed)}
        group = "-".join(parts)
        specs.append(replace(base, key=f"{group}-s{seed}", **changes,
                             meta={**base.meta, "group": group, "seed": int(seed)}))
    return specs


def _push_spec(base: WalkSpec, case: PushCase, fraction: float, weight: float,
               plan: GaitPlan) -> WalkSpec:
    force = round(case.sign * fraction * weight, 3)
    push = {"time_s": round(push_time(plan, case.phase), 6), "force_x_n": force,
            "force_z_n": 0.0, "duration_s": PUSH_DURATION, "body": "pelvis"}
    return replace(base, key=f"push-{case.name}-{fraction:.4f}", pushes=[push],
                   steps=max(base.steps, PUSH_STEP + STEPS_AFTER),
                   meta={**base.meta, "group": f"push-{case.name}-{fraction:g}",
                         "case": case.name, "fraction_of_weight": fraction,
                         "force_n": force})


def push_specs(base: WalkSpec, fractions: Sequence[float], weight: float, plan: GaitPlan,
               cases: Sequence[PushCase] = PUSH_CASES) -> list[WalkSpec]:
    """A walk per case and push magnitude (``fractions`` of the body ``weight``, N)."""
    return [_push_spec(base, case, f, weight, plan) for case in cases for f in fractions]


def survival_table(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per group (in first-seen order): walks, survivors, the survival rate, and the status
    counts."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(row.get("group", row["key"]), []).append(row)
    table = []
    for group, members in groups.items():
        alive = sum(survived(r) for r in members)
        statuses: dict[str, int] = {}
        for r in members:
            statuses[r["status"]] = statuses.get(r["status"], 0) + 1
        table.append({"group": group, "walks": len(members), "survived": alive,
                      "survival_rate": alive / len(members), "statuses": statuses,
                      "failed": [r["key"] for r in members if not survived(r)]})
    return table


def bisect_pushes(base: WalkSpec, weight: float, plan: GaitPlan,
                  run: Callable[[list[WalkSpec]], list[dict[str, Any]]], *,
                  upper: float = 0.5, limit: float = 2.0, tolerance: float = BISECT_TOLERANCE,
                  cases: Sequence[PushCase] = PUSH_CASES,
                  on_round: Callable[[int, dict[str, Any]], None] | None = None
                  ) -> dict[str, Any]:
    """The largest push, as a fraction of the body weight, that the walker survives in each
    case, by bisection.

    Each case starts from the bracket ``[0, upper]`` (no push is assumed survivable); while
    ``upper`` is survived it doubles, up to ``limit``. Then the bracket is halved until it
    is narrower than ``tolerance``. Every round walks one push per unresolved case through
    ``run`` (specs -> rows, in order), so the cases run side by side.

    Returns
    -------
    dict
        Per case name: ``survived`` (the largest survived fraction found), ``failed`` (the
        smallest failed one, ``None`` if even ``limit`` was survived), ``survived_n`` and
        ``failed_n`` (the same in N) and ``walks`` (each tried fraction and whether it was
        survived).
    """
    state = {case.name: {"case": case, "lo": 0.0, "hi": None, "next": upper, "walks": []}
             for case in cases}
    rounds = 0
    while True:
        todo = [s for s in state.values() if s["next"] is not None]
        if not todo:
            break
        rows = run([_push_spec(base, s["case"], s["next"], weight, plan) for s in todo])
        rounds += 1
        for s, row in zip(todo, rows, strict=True):
            tried, ok = s["next"], survived(row)
            s["walks"].append({"fraction_of_weight": tried, "survived": ok,
                               "status": row["status"], "key": row["key"]})
            if ok:
                s["lo"] = tried
            else:
                s["hi"] = tried
            if s["hi"] is None:
                s["next"] = None if tried >= limit else min(limit, 2.0 * tried)
            elif s["hi"] - s["lo"] <= tolerance:
                s["next"] = None
            else:
                s["next"] = round(0.5 * (s["lo"] + s["hi"]), 6)
        if on_round is not None:
            on_round(rounds, {name: s["walks"][-1] for name, s in state.items()
                              if s["walks"]})
    return {name: {"survived": s["lo"], "failed": s["hi"],
                   "survived_n": s["lo"] * weight,
                   "failed_n": None if s["hi"] is None else s["hi"] * weight,
                   "walks": s["walks"]} for name, s in state.items()}


def format_robustness(payload: dict[str, Any]) -> str:
    """The Markdown page of a robustness study (``table.md``)."""
    standing = ", from quiet standing" if payload.get("start") == "standing" else ""
    lines = [f"# Robustness: {payload['subject']}", "",
             f"{payload['steps']} steps per walk (pushed walks: at least {PUSH_STEP} + "
             f"{STEPS_AFTER}){standing}; body weight {payload['body_weight_n']:.1f} N. A walk "
             f"survives when it completes every requested step.", ""]
    table = payload.get("survival") or []
    if table:
        lines += ["| group | walks | survived | rate | statuses |",
                  "| --- | ---: | ---: | ---: | --- |"]
        for row in table:
            statuses = ", ".join(f"{k} {v}" for k, v in sorted(row["statuses"].items()))
            lines.append(f"| {row['group']} | {row['walks']} | {row['survived']} | "
                         f"{100 * row['survival_rate']:.0f} % | {statuses} |")
        lines.append("")
    largest = payload.get("largest_push")
    if largest:
        lines += [f"Largest survived {PUSH_DURATION:g} s push at the middle of step "
                  f"{PUSH_STEP}'s phase (bisection to {payload['tolerance']:g} of the body "
                  "weight):", "",
                  "| case | survived N | survived x BW | failed N | failed x BW | walks |",
                  "| --- | ---: | ---: | ---: | ---: | ---: |"]
        for name, r in largest.items():
            failed = ("-", "-") if r["failed"] is None else (f"{r['failed_n']:.1f}",
                                                             f"{r['failed']:.3f}")
            lines.append(f"| {name} | {r['survived_n']:.1f} | {r['survived']:.3f} | "
                         f"{failed[0]} | {failed[1]} | {len(r['walks'])} |")
        lines.append("")
    lines.append(f"Wall time {payload['wall_time_s']:.0f} s on {payload['workers']} "
                 f"Dask worker(s).")
    return "\n".join(lines) + "\n"


def body_weight(mass: float) -> float:
    """The body weight (N) of ``mass`` kg."""
    return mass * GRAVITY

