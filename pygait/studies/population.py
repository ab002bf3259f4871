"""A population of Winter-scaled subjects walking one dimensionless gait.

Every subject is Winter's anthropometry (:meth:`~pygait.subject.anthropometry.Subject.winter`)
at a height and a body-mass index (mass = BMI x height^2), and walks the embedded gait scaled
to its leg length by Froude similarity (:func:`~pygait.sim.plans.default_plan`: step length
in proportion to the leg, speed to its square root), with the passive parameters and the
controller's numbers carried over in the subject's units. None of them was tuned on: the
study asks whether the predictive controller walks subjects it has never seen.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from pygait.plant.parameters import WALKING_DEFAULT
from pygait.studies.walk import WalkSpec

__all__ = ["HEIGHTS", "BMIS", "population_specs", "population_rows", "population_summary"]

#: Heights of the grid (m).
HEIGHTS = (1.50, 1.65, 1.80, 1.95)
#: Body-mass indices of the grid (kg/m^2).
BMIS = (19.0, 24.0, 29.0)


def population_specs(heights: Sequence[float] = HEIGHTS, bmis: Sequence[float] = BMIS,
                     steps: int = 10, params: str = WALKING_DEFAULT,
                     settings: dict[str, Any] | None = None,
                     prior: str = "effort") -> list[WalkSpec]:
    """One walk per (height, BMI): keys ``h1.50-bmi19`` and so on."""
    specs = []
    for height in heights:
        for bmi in bmis:
            mass = round(bmi * height ** 2, 3)
            specs.append(WalkSpec(key=f"h{height:.2f}-bmi{bmi:g}", params=params, steps=steps,
                                  mass=mass, height=float(height), prior=prior,
                                  settings=dict(settings or {}),
                                  meta={"height_m": float(height), "mass_kg": mass,
                                        "bmi": float(bmi)}))
    return specs


def population_rows(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The ``--json`` rows: ``subject``, ``height_m``, ``mass_kg``, ``bmi``, ``status``,
    ``message`` and ``steps`` (each with ``step_length`` and ``com_velocity`` as the walk
    JSON's)."""
    return [{"subject": row["key"], "height_m": row.get("height_m"),
             "mass_kg": row.get("mass_kg"), "bmi": row.get("bmi"),
             "status": row["status"], "message": row.get("message", ""),
             "steps": [{k: step[k] for k in ("step_length", "com_velocity") if k in step}
                       | {"side": step["stance_side"]} for step in row.get("steps", [])],
             "wall_time_s": row.get("wall_time_s", 0.0)} for row in rows]


def population_summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """How many subjects walked ``"ok"``, and how many of all their reference errors are
    within 0.5 % (``[k, n]``) with the largest."""
    errors = [abs(step[key]["error_pct"]) for row in rows for step in row["steps"]
              for key in ("step_length", "com_velocity") if key in step]
    return {"ok": [sum(row["status"] == "ok" for row in rows), len(rows)],
            "within_0_5_pct": [sum(e <= 0.5 for e in errors), len(errors)],
            "max_abs_error_pct": max(errors, default=0.0)}


def format_population(rows: Sequence[dict[str, Any]], summary: dict[str, Any]) -> str:
    """The study's Markdown table."""
    lines = ["# pygait study population", "",
             f"{summary['ok'][0]} of {summary['ok'][1]} subjects ok; "
             f"{summary['within_0_5_pct'][0]} of {summary['within_0_5_pct'][1]} reference "
             f"errors within 0.5 % (largest {summary['max_abs_error_pct']:.2f} %).", "",
             "| subject | height m | mass kg | status | steps | largest step-length error % "
             "| largest COM-velocity error % |", "| --- | ---: | ---: | --- | ---: | ---: | ---: |"]
    for row in rows:
        def worst(key, row=row):
            values = [abs(s[key]["error_pct"]) for s in row["steps"] if key in s]
            return f"{max(values):.2f}" if values else "-"
        lines.append(f"| {row['subject']} | {row['height_m']:.2f} | {row['mass_kg']:.1f} "
                     f"| {row['status']} | {len(row['steps'])} | {worst('step_length')} "
                     f"| {worst('com_velocity')} |")
    return "\n".join(lines) + "\n"
