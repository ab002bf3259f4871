"""Running many walks: design sweeps on Dask.

Each walk is a :class:`~pygait.studies.walk.WalkSpec` (plain values, see
:mod:`pygait.studies.walk`); :func:`run_point` walks one in a worker and returns a plain
``dict`` row, never raising (an exception becomes a row with status ``"error"`` and its
message).

:func:`run_sweep` runs a list of specifications on ``dask.distributed`` -- a
:class:`~distributed.LocalCluster` over this machine's cores (worker processes, one thread
each, work stealing off so that walks stay on the worker :func:`assign_workers` prefers;
a walk in a worker solves its MPC candidates on that one thread)
by default, or an existing cluster given by its scheduler address -- and writes every
finished row to ``OUT/runs/<key>.json`` as it completes (atomically); specifications whose
file already exists are not run again. :func:`write_sweep` gathers the rows into
``sweep.json`` and ``sweep.csv``; :func:`plot_shortfall` draws the COM-velocity shortfall
against the prosthesis stiffness per speed.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import logging
import math
import os
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pygait.control.mpc import EndPointMPC
from pygait.plant.parameters import WALKING_DEFAULT
from pygait.studies.walk import WalkSpec, run_walk

__all__ = ["result_row", "error_row", "run_fingerprint", "run_point", "sweep_specs",
           "run_sweep", "write_sweep", "plot_shortfall", "CSV_COLUMNS", "spec_key",
           "graph_group", "assign_workers", "walk_completed", "dask_client"]

#: Columns of ``sweep.csv`` before the per-step columns.
CSV_COLUMNS = ("key", "stiffness_nm_per_rad", "prosthesis", "side", "speed",
               "step_length_reference", "com_velocity_reference", "status", "message",
               "wall_time_s", "simulated_time_s", "mpc_failures",
               "com_velocity_error_pct_prosthesis_stance", "com_velocity_error_pct_intact_stance",
               "com_velocity_shortfall_pct_prosthesis_stance")
_STEP_COLUMNS = ("stance_side", "prosthesis_role", "step_length", "step_length_error_pct",
                 "com_velocity", "com_velocity_error_pct")


def _prosthesis_fields(spec: WalkSpec) -> tuple[str, str | None, float | None]:
    from pygait.plant.prosthesis import parse_prosthesis

    parsed = parse_prosthesis(spec.prosthesis)
    if parsed is None:
        return "none", None, None
    return parsed


def run_fingerprint(spec: WalkSpec) -> str:
    """What a row's result depends on besides the machine: the walk's specification (its
    key and labels aside), the controller settings it walks with (all of them, the defaults
    included: :func:`~pygait.studies.walk.walk_settings`) and the pygait version. A
    resumed sweep re-uses a row only if its fingerprint is this one, so a row from other
    code or settings is run again."""
    import hashlib

    from pygait import __version__
    from pygait.studies.walk import walk_settings

    what = {k: v for k, v in spec.to_dict().items() if k not in ("key", "meta", "settings")}
    try:
        settings = walk_settings(spec.settings).to_dict()
    except (TypeError, ValueError):  # a bad setting: its row records the error
        settings = {"invalid": spec.settings}
    text = json.dumps({"spec": what, "settings": settings,
                       "pygait": __version__}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def result_row(spec: WalkSpec, summary: dict[str, Any]) -> dict[str, Any]:
    """The plain row of one finished walk (JSON-ready)."""
    kind, side, stiffness = _prosthesis_fields(spec)
    # the default spring is the subject's (pygait.plant.prosthesis.default_spring_stiffness)
    stiffness = summary.get("prosthesis_stiffness_nm_per_rad", stiffness)
    steps = []
    errors: dict[str, list[float]] = {"stance": [], "swing": []}
    for step in summary.get("steps", []):
        role = None if side is None else ("stance" if step["side"] == side else "swing")
        row = {"stance_side": step["side"], "prosthesis_role": role}
        for key in ("step_length", "com_velocity"):
            if key in step:
                row[key] = {k: float(step[key][k]) for k in ("reference", "achieved",
                                                             "error_pct")}
        if role is not None and "com_velocity" in row:
            errors[role].append(row["com_velocity"]["error_pct"])
        steps.append(row)
    refs = spec.step_length, spec.com_velocity
    if steps:
        first = summary["steps"][0]
        refs = (first["step_length"]["reference"],
                first.get("com_velocity", {}).get("reference", spec.com_velocity))
    mpc = summary.get("mpc", {})
    mean = {r: (float(np.mean(v)) if v else None) for r, v in errors.items()}
    return {"key": spec.key, **spec.meta, "prosthesis": spec.prosthesis, "kind": kind,
            "side": side, "stiffness_nm_per_rad": stiffness, "trial": spec.trial,
            "settings": dict(spec.settings), "walk": spec.inputs(),
            "steps_requested": spec.steps,
            "references": {"step_length": refs[0], "com_velocity": refs[1]},
            "steps": steps,
            "com_velocity_error_pct": {"prosthesis_stance": mean["stance"],
                                       "intact_stance": mean["swing"]},
            "status": summary.get("status", "error"), "message": summary.get("message", ""),
            "completed": walk_completed(summary, spec.steps),
            **({"pushes": summary["pushes"]} if summary.get("pushes") else {}),
            "wall_time_s": float(summary.get("wall_time_s", 0.0)),
            "simulated_time_s": float(summary.get("simulated_time_s", 0.0)),
            "mpc": {k: mpc[k] for k in ("solves", "median_solve_ms", "max_solve_ms",
                                        "failures") if k in mpc},
            "fingerprint": run_fingerprint(spec)}


def walk_completed(summary: dict[str, Any], steps: int) -> bool:
    """Whether a walk took all its ``steps`` steps: it did not fall, every swing foot
    touched down and every double support ended (the last one in quiet standing, with a
    stop)."""
    done = summary.get("steps", [])
    stopped = (summary.get("stop") or {}).get("at_rest", False)
    ends = ["double_support_end"] * (steps - 1) + ["stop" if stopped else
                                                   "double_support_end"]
    return (summary.get("status") in ("ok", "infeasible") and len(done) == steps
            and all(step.get("touched_down") and step.get("com_velocity", {}).get("at") == end
                    for step, end in zip(done, ends, strict=False)))


def error_row(spec: WalkSpec, message: str, wall_time_s: float = 0.0) -> dict[str, Any]:
    """The row of a walk that raised instead of finishing (status ``"error"``)."""
    try:
        kind, side, stiffness = _prosthesis_fields(spec)
    except Exception:  # noqa: BLE001 - a bad prosthesis is itself the error being recorded
        kind, side, stiffness = None, None, None
    return {"key": spec.key, **spec.meta, "prosthesis": spec.prosthesis, "kind": kind,
            "side": side, "stiffness_nm_per_rad": stiffness, "trial": spec.trial,
            "settings": dict(spec.settings), "walk": spec.inputs(),
            "steps_requested": spec.steps,
            "references": {"step_length": spec.step_length,
                           "com_velocity": spec.com_velocity},
            "steps": [], "com_velocity_error_pct": {"prosthesis_stance": None,
                                                     "intact_stance": None},
            "status": "error", "message": message, "completed": False,
            "wall_time_s": float(wall_time_s),
            "simulated_time_s": 0.0, "mpc": {}, "fingerprint": run_fingerprint(spec)}


@contextlib.contextmanager
def _silent_process_output():
    """Send this process's stdout/stderr (Python and C level) to the null device."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        with contextlib.redirect_stdout(io.StringIO()), \
                contextlib.redirect_stderr(io.StringIO()):
            yield
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


def _in_dask_worker() -> bool:
    try:
        from distributed import get_worker

        get_worker()
        return True
    except (ImportError, ValueError):
        return False


def run_point(spec: dict[str, Any] | WalkSpec, silent: bool | None = None) -> dict[str, Any]:
    """Run one walk and return its plain row; never raises.

    Parameters
    ----------
    spec : dict or WalkSpec
        The walk (:meth:`WalkSpec.to_dict` for transport).
    silent : bool, optional
        Discard everything the walk prints (C-level output included); default: only inside
        a Dask worker, so that workers print no solver banners or progress.

    Returns
    -------
    dict
        :func:`result_row`, or :func:`error_row` with the exception's type, message and the
        last traceback line when the walk raised.
    """
    t0 = time.perf_counter()
    try:
        spec = spec if isinstance(spec, WalkSpec) else WalkSpec.from_dict(spec)
    except Exception as exc:  # noqa: BLE001
        bad = WalkSpec(key=str(spec.get("key", "invalid")) if isinstance(spec, dict)
                       else "invalid")
        return error_row(bad, f"invalid specification: {type(exc).__name__}: {exc}")
    worker = _in_dask_worker()
    quiet = worker if silent is None else silent
    if worker:
        # a sweep's parallelism is its worker processes, one thread each: no helper thread
        # beside them (its speculative solves would compete with the other workers' walks)
        EndPointMPC.concurrent_candidates = False
    try:
        with _silent_process_output() if quiet else contextlib.nullcontext():
            result = run_walk(spec)
        return result_row(spec, result.summary)
    except Exception as exc:  # noqa: BLE001 - every failure becomes a recorded row
        where = traceback.extract_tb(exc.__traceback__)[-1:]
        at = f" (at {where[0].filename}:{where[0].lineno})" if where else ""
        message = " ".join(f"{type(exc).__name__}: {exc}".split()) + at
        return error_row(spec, message, time.perf_counter() - t0)


# ---------------------------------------------------------------------- the grid
def spec_key(stiffness: float | None, speed: str) -> str:
    """Run key of a grid point: ``k540_ssws``, ``none_fast``, ``k0_1.4`` ..."""
    head = "none" if stiffness is None else f"k{stiffness:g}"
    safe = "".join(c if (c.isalnum() or c in "._-") else "-" for c in speed)
    return f"{head}_{safe}"


def sweep_specs(stiffnesses: Sequence[float | None], speeds: Sequence, *,
                trial: str | None = None, steps: int = 2, side: str = "right",
                params: str = WALKING_DEFAULT, settings: dict[str, Any] | None = None,
                trunk: str = "model", prior: str = "effort") -> list[WalkSpec]:
    """The grid ``stiffnesses x speeds`` as walk specifications.

    Parameters
    ----------
    stiffnesses : sequence of float or None
        Prosthetic ankle spring stiffness (N m/rad; 0 is the pure passive ankle); ``None``:
        no prosthesis (the intact walker, a baseline).
    speeds : sequence of SpeedReference
        The references of each speed (:func:`pygait.studies.speeds.parse_speeds`).
    trial, steps, side, params, settings, trunk, prior
        As :class:`WalkSpec`; ``side`` is the prosthetic side; ``settings`` (controller
        settings, plain values) are every run's.
    """
    out = []
    for k in stiffnesses:
        for ref in speeds:
            if k is None:
                prosthesis = "none"
            elif k == 0:
                prosthesis = f"passive:{side}"
            else:
                prosthesis = f"spring:{k:.12g}:{side}"
            out.append(WalkSpec(
                key=spec_key(k, ref.name), trial=None if trial is None else str(trial),
                params=params, steps=steps, step_length=ref.step_length,
                com_velocity=ref.com_velocity, prosthesis=prosthesis, trunk=trunk, prior=prior,
                meta={"speed": ref.name, "stiffness_nm_per_rad": k},
                settings=dict(settings or {})))
    keys = [s.key for s in out]
    if len(set(keys)) != len(keys):
        raise ValueError("the grid has duplicate points")
    return out


def _read_row(path: Path) -> dict[str, Any] | None:
    try:
        row = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return row if isinstance(row, dict) and "status" in row else None


def dask_client(scheduler: str | None, workers: int | None):
    """``(client, cluster or None)``: a client of ``scheduler`` or of a new LocalCluster."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="30s"), None
    n = workers or os.cpu_count() or 1
    # CRITICAL: a worker whose heartbeat races the cluster's shutdown logs a traceback at
    # ERROR level (seen once in six benchmark clusters); a failed walk reaches its row
    # through its future, not through the log
    # no work stealing: an idle worker would otherwise steal a walk placed behind its
    # group's first one (a loose restriction does not stop a thief) and build that
    # group's NLPs a second time, which is slower than waiting for the warm worker
    # (measured: 2 workers took 97.5-102.5 s in two of three runs with stealing, 65.2 s in
    # the third, where the walk stayed; docs/decisions.md)
    with dask.config.set({"distributed.scheduler.work-stealing": False}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.CRITICAL)
    return Client(cluster), cluster


def graph_group(spec: WalkSpec) -> tuple:
    """What a walk's MPC graphs depend on: walks with the same group can reuse one
    worker's built NLPs (:func:`pygait.control.graphs.share_graphs`); the references and
    the number of steps do not enter them."""
    return (spec.trial, spec.osim, spec.mass, spec.height, spec.params, spec.prosthesis)


#: Cost of a walk, in units of a walk that reuses its worker's NLPs, when its worker has
#: to build them first (measured: about 2.7 x, docs/studies.md).
COLD_WALK_COST = 2.7


def assign_workers(specs: Sequence[WalkSpec], addresses: Sequence[str]
                   ) -> dict[str, list[str]]:
    """A preferred worker per walk, so that walks of a graph group share a worker's NLPs.

    With at least as many groups as workers, whole groups go to the least-loaded worker,
    largest first (a group of ``n`` walks costs :data:`COLD_WALK_COST` ``+ n - 1`` warm
    walks). With fewer groups, the spare workers go one by one to the group whose walks
    would otherwise finish last, and a group's walks are dealt round its workers.
    Returns ``{key: [address]}`` (empty without workers).
    """
    if not addresses:
        return {}
    groups: dict[tuple, list[WalkSpec]] = {}
    for spec in specs:
        groups.setdefault(graph_group(spec), []).append(spec)
    ordered = sorted(groups.values(), key=len, reverse=True)  # stable: spec order on ties

    def cost(n: int, k: int) -> float:
        """Time of a group of ``n`` walks on ``k`` workers (the busiest one)."""
        return COLD_WALK_COST + math.ceil(n / k) - 1

    out: dict[str, list[str]] = {}
    if len(ordered) >= len(addresses):
        load = dict.fromkeys(addresses, 0.0)
        for members in ordered:
            best = min(addresses, key=lambda a: (load[a], addresses.index(a)))
            load[best] += cost(len(members), 1)
            out.update({spec.key: [best] for spec in members})
        return out
    share = [1] * len(ordered)
    for _ in range(len(addresses) - len(ordered)):
        worst = max(range(len(ordered)), key=lambda g: (cost(len(ordered[g]), share[g]), -g))
        if share[worst] >= len(ordered[worst]):
            break  # every walk has its own worker already
        share[worst] += 1
    free = iter(addresses)
    for members, k in zip(ordered, share, strict=True):
        mine = [next(free) for _ in range(k)]
        out.update({spec.key: [mine[i % k]] for i, spec in enumerate(members)})
    return out


def run_sweep(specs: Sequence[WalkSpec], out_dir: str | os.PathLike, *,
              scheduler: str | None = None, workers: int | None = None,
              on_row: Callable[[dict[str, Any], bool], None] | None = None,
              client=None) -> dict[str, Any]:
    """Run the walks on Dask, each finished row written to ``out_dir/runs/<key>.json``.

    Parameters
    ----------
    specs : sequence of WalkSpec
        The runs (unique keys).
    out_dir : path-like
        Output folder (``runs/`` is created in it).
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``); its workers need
        pygait (and the trial folder at the same path). Default: a LocalCluster of
        ``workers`` processes with one thread each.
    workers : int, optional
        LocalCluster size (default: this machine's cores).
    on_row : callable, optional
        ``on_row(row, skipped)`` after each row is available (``skipped``: read back from
        an earlier run).
    client : distributed.Client, optional
        A client to run on (:func:`dask_client`; left open), instead of ``scheduler`` or
        ``workers``: successive sweeps keep its workers warm.

    Returns
    -------
    dict
        ``rows`` (in ``specs`` order), ``ran`` and ``skipped`` (keys), ``workers`` (number
        of Dask workers, 0 when nothing ran), ``scheduler`` and ``wall_time_s``.
    """
    from pygait.core.files import write_json

    t0 = time.perf_counter()
    runs = Path(out_dir) / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    rows: dict[str, dict[str, Any]] = {}
    todo = []
    skipped = []
    for spec in specs:
        row = _read_row(runs / f"{spec.key}.json")
        if row is not None and row.get("fingerprint") == run_fingerprint(spec):
            rows[spec.key] = row
            skipped.append(spec.key)
            if on_row is not None:
                on_row(row, True)
        else:
            todo.append(spec)
    n_workers = 0
    where = scheduler or "LocalCluster"
    if todo:
        from distributed import as_completed

        own = client is None
        if own:
            client, cluster = dask_client(scheduler, workers)
        try:
            addresses = sorted(client.scheduler_info().get("workers", {}))
            n_workers = len(addresses)
            placement = assign_workers(todo, addresses)
            # a preference, not a pin: an idle or surviving worker may still take a walk
            futures = {client.submit(run_point, spec.to_dict(), pure=False,
                                     **({"workers": placement[spec.key],
                                         "allow_other_workers": True}
                                        if spec.key in placement else {})): spec
                       for spec in todo}
            for future in as_completed(futures):
                spec = futures[future]
                try:
                    row = future.result()
                except Exception as exc:  # noqa: BLE001 - e.g. a worker that died
                    row = error_row(spec, f"{type(exc).__name__}: {exc}")
                write_json(runs / f"{spec.key}.json", row)
                rows[spec.key] = row
                if on_row is not None:
                    on_row(row, False)
        finally:
            if own:
                client.close()
                if cluster is not None:
                    cluster.close()
    return {"rows": [rows[s.key] for s in specs], "ran": [s.key for s in todo],
            "skipped": skipped, "workers": n_workers, "scheduler": where,
            "wall_time_s": time.perf_counter() - t0}


# ---------------------------------------------------------------------- outputs
def _flat(row: dict[str, Any], n_steps: int) -> dict[str, Any]:
    err = row.get("com_velocity_error_pct") or {}
    stance = err.get("prosthesis_stance")
    out = {"key": row["key"], "stiffness_nm_per_rad": row.get("stiffness_nm_per_rad"),
           "prosthesis": row.get("prosthesis"), "side": row.get("side"),
           "speed": row.get("speed"),
           "step_length_reference": row["references"].get("step_length"),
           "com_velocity_reference": row["references"].get("com_velocity"),
           "status": row["status"], "message": row.get("message", ""),
           "wall_time_s": row.get("wall_time_s"),
           "simulated_time_s": row.get("simulated_time_s"),
           "mpc_failures": row.get("mpc", {}).get("failures"),
           "com_velocity_error_pct_prosthesis_stance": stance,
           "com_velocity_error_pct_intact_stance": err.get("intact_stance"),
           "com_velocity_shortfall_pct_prosthesis_stance": None if stance is None else -stance}
    for k in range(n_steps):
        step = row["steps"][k] if k < len(row.get("steps", [])) else {}
        pre = f"step{k + 1}_"
        out[pre + "stance_side"] = step.get("stance_side")
        out[pre + "prosthesis_role"] = step.get("prosthesis_role")
        for q in ("step_length", "com_velocity"):
            c = step.get(q, {})
            out[pre + q] = c.get("achieved")
            out[pre + q + "_error_pct"] = c.get("error_pct")
    return out


def write_sweep(outcome: dict[str, Any], out_dir: str | os.PathLike,
                grid: dict[str, Any] | None = None) -> list[Path]:
    """Write ``sweep.json`` (rows and run facts) and ``sweep.csv`` (one flat line per run)."""
    from pygait.core.files import write_json, write_text_atomic

    out = Path(out_dir)
    rows = outcome["rows"]
    n_steps = max([len(r.get("steps", [])) for r in rows] + [0])
    statuses: dict[str, int] = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    payload = {"grid": grid or {}, "rows": rows, "statuses": statuses,
               **{k: outcome[k] for k in ("ran", "skipped", "workers", "scheduler",
                                          "wall_time_s")}}
    write_json(out / "sweep.json", payload)
    columns = list(CSV_COLUMNS) + [f"step{k + 1}_{c}" for k in range(n_steps)
                                   for c in _STEP_COLUMNS]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for r in rows:
        flat = _flat(r, n_steps)
        writer.writerow({c: ("" if flat.get(c) is None else flat[c]) for c in columns})
    write_text_atomic(out / "sweep.csv", buffer.getvalue())
    return [out / "sweep.json", out / "sweep.csv"]


def plot_shortfall(rows: Iterable[dict[str, Any]], path: str | os.PathLike) -> Path:
    """COM-velocity shortfall vs prosthesis stiffness, one colour per speed (PNG).

    Shortfall is ``(reference - achieved) / reference`` in % at the end of the double
    supports (positive: too slow), averaged over the steps in which the prosthetic limb is
    the stance (pushing-off) leg (solid) and over those in which the intact limb is
    (dashed). Runs without a prosthesis are drawn as dotted horizontal lines, runs that
    reported no value are left out.
    """
    from matplotlib.figure import Figure

    rows = list(rows)
    speeds = list(dict.fromkeys(r.get("speed") for r in rows))
    fig = Figure(figsize=(7.5, 4.6), layout="constrained")
    ax = fig.subplots()
    for c, speed in enumerate(speeds):
        mine = [r for r in rows if r.get("speed") == speed]
        colour = f"C{c}"
        for role, style, what in (("prosthesis_stance", "o-", "prosthesis in stance"),
                                  ("intact_stance", "s--", "intact limb in stance")):
            pts = sorted((r["stiffness_nm_per_rad"], -r["com_velocity_error_pct"][role])
                         for r in mine if r.get("stiffness_nm_per_rad") is not None
                         and r["com_velocity_error_pct"].get(role) is not None)
            if pts:
                x, y = zip(*pts, strict=True)
                ax.plot(x, y, style, color=colour, lw=1.4, ms=5, label=f"{speed}: {what}")
        base = [r for r in mine if r.get("stiffness_nm_per_rad") is None]
        for r in base:
            e = [s["com_velocity"]["error_pct"] for s in r.get("steps", [])
                 if "com_velocity" in s]
            if e:
                ax.axhline(-float(np.mean(e)), color=colour, ls=":", lw=1.0,
                           label=f"{speed}: no prosthesis")
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set_xlabel("prosthetic ankle stiffness (N m/rad; 0 = pure passive)")
    ax.set_ylabel("COM velocity shortfall (%)")
    ax.set_title("COM velocity shortfall at double-support end vs prosthesis stiffness",
                 fontsize=10)
    ax.grid(True, lw=0.3, alpha=0.6)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="best")
    else:
        ax.text(0.5, 0.5, "no run reported a COM velocity", ha="center", va="center",
                transform=ax.transAxes)
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        fig.savefig(tmp, format="png", dpi=110)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
