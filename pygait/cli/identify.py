"""``pygait identify``: identify the plant's passive parameters from a trial (Sec. 2.2)."""

from __future__ import annotations

import argparse
import os
import time
from functools import partial
from pathlib import Path

from pygait.core.errors import InputError
from pygait.core.files import write_json

EXAMPLES = """examples:
  pygait identify --trial ../shared/data/gait10dof18musc-subject01 --out params.json --json id.json
  pygait identify --trial DIR --out params.json --max-sims 20          # a quick, partial run
  pygait identify --trial DIR --out per_phase.json --per-phase         # fallback: SSP and DSP sets
  pygait identify --trial DIR --out fixed.json --impedance fixed  # the dissertation's joint law
  pygait identify --trial DIR --out each.json --phase each  # one set, Table 2.4's protocol

Minimises Eq. 2.6 (stance joints weighted 2, swing joints 1) over one continuous open-loop
run through the first complete single support and the double support after it, with one
parameter set for both phases, within Table 2.2's bounds. By default the joint springs and
dampers follow the foot load (a loaded and an unloaded value per joint, blended by the
foot's vertical force, 20 variables); --impedance fixed keeps them load-independent (14).
scipy least_squares (trust-region reflective) on log-scaled variables. Progress goes to
stderr. The --out file is what 'pygait openloop --params' and 'pygait walk --params' read.
"""


def register(sub) -> None:
    p = sub.add_parser("identify", help="identify passive joint and contact parameters",
                       description="Identify the joint springs/dampers and the heel and toe "
                                   "contact springs/dampers so that the plant, driven open "
                                   "loop by the measured moments, follows the measured "
                                   "kinematics (Eq. 2.6, Tables 2.1-2.2).",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trial", type=Path, required=True, help="trial folder or trial.toml")
    p.add_argument("--out", type=Path, required=True, help="parameter file (JSON) to write")
    p.add_argument("--json", type=Path, help="write a JSON summary here")
    p.add_argument("--max-sims", type=int, default=400,
                   help="budget of plant simulations (default 400)")
    p.add_argument("--start-params", default="table2.3",
                   help="starting values: 'table2.3' (default; with --impedance load its "
                        "stance values are the loaded ones, its swing values the unloaded "
                        "ones), 'subject01' or a JSON file")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                   help="processes for the Jacobian's simulations (default: min(2, cores))")
    p.add_argument("--start", type=float, help="window start (s)")
    p.add_argument("--end", type=float, help="window end (s)")
    p.add_argument("--impedance", choices=("load", "fixed"), default="load",
                   help="joint springs/dampers that follow the foot load, blending an "
                        "unloaded (swing) and a loaded (stance) value (default), or fixed "
                        "ones, the same in stance and swing (the dissertation's law)")
    p.add_argument("--fix-contact", action="store_true",
                   help="keep the start set's heel and toe contact parameters and identify "
                        "the joints only (default: the joints first, then everything)")
    p.add_argument("--phase", choices=("both", "each"), default="both",
                   help="the open-loop protocol of Eq. 2.6: one continuous run through the "
                        "SSP and the DSP (default) or each phase from its own measured start "
                        "(the dissertation's Table 2.4), one set for both either way")
    p.add_argument("--per-phase", action="store_true",
                   help="fallback: identify one set for the SSP and one for the DSP, each "
                        "simulated from its own measured start")
    p.set_defaults(run=run)


def run(args) -> int:
    from pygait.analysis.identify import (
        WEIGHTS,
        identify,
        identify_staged,
        load_dependent_start,
        table_units,
    )
    from pygait.analysis.openloop import merged_rmse, run_openloop, select_window
    from pygait.cli.openloop import format_table
    from pygait.data import Trial
    from pygait.model import HumanModel
    from pygait.plant.parameters import (
        PlantParameters,
        load_parameter_sets,
        table_2_3_load_dependent,
    )
    from pygait.subject.from_trial import subject_from_trial

    wall = time.perf_counter()
    if args.max_sims < 1:
        raise InputError(f"--max-sims must be at least 1, got {args.max_sims}")
    if args.workers < 1:
        raise InputError(f"--workers must be at least 1, got {args.workers}")
    if not args.out.parent.exists():
        raise InputError(f"output folder does not exist: {args.out.parent}")
    trial = Trial.load(args.trial)
    ssp, dsp = select_window(trial, args.start, args.end)
    start, source = load_parameter_sets(args.start_params)
    if not isinstance(start, PlantParameters):
        raise InputError("--start-params must hold one parameter set, not per-phase sets")
    if args.impedance == "load":
        start = (table_2_3_load_dependent() if args.start_params in ("table2.3", "table-2.3")
                 else load_dependent_start(start))
    elif start.load_dependent:
        raise InputError("--impedance fixed needs load-independent --start-params; "
                         f"{source} has unloaded joint values")
    human = HumanModel(subject_from_trial(trial))

    if args.per_phase and args.phase != "both":
        raise InputError("--per-phase identifies one set per phase; it takes no --phase")
    phases = ("ssp", "dsp") if args.per_phase else (args.phase,)
    budget = args.max_sims // len(phases)
    # --fix-contact: the joints only; by default the joints first, then everything
    fit = partial(identify, fix_contact=True) if args.fix_contact else identify_staged
    results = {ph: fit(trial, human, ssp, dsp, start, max_sims=budget, workers=args.workers,
                       phase=ph) for ph in phases}
    if args.per_phase:
        identified = {ph: r.params for ph, r in results.items()}
    else:
        identified = results[args.phase].params
    # same protocol before and after: one continuous run, or each phase from its own start
    start_sets = {"ssp": start, "dsp": start} if args.per_phase else start
    before = merged_rmse(run_openloop(trial, human, start_sets, ssp, dsp, args.phase))
    after_runs = run_openloop(trial, human, identified, ssp, dsp, args.phase)
    after = merged_rmse(after_runs)
    sims = sum(r.simulations for r in results.values())
    ident_wall = sum(r.wall_time_s for r in results.values())
    meta = {
        "trial": trial.name,
        "window": {"ssp": [ssp.start, ssp.end], "dsp": [dsp.start, dsp.end]},
        "start_params": source,
        "impedance": args.impedance,
        "fix_contact": args.fix_contact,
        "protocol": "per-phase sets" if args.per_phase else args.phase,
        "weights": WEIGHTS,
        "simulations": sims,
        "wall_time_s": ident_wall,
        "cost_before": {ph: r.cost_start for ph, r in results.items()},
        "cost_after": {ph: r.cost for ph, r in results.items()},
        "message": {ph: r.message for ph, r in results.items()},
        "rmse_deg_after": after,
    }
    if args.per_phase:
        file_payload = {"per_phase": {ph: p.to_dict() for ph, p in identified.items()},
                        "identification": meta}
        params_json = file_payload["per_phase"]
        units = {ph: table_units(p) for ph, p in identified.items()}
    else:
        file_payload = {**identified.to_dict(), "identification": meta}
        params_json = identified.to_dict()
        units = table_units(identified)
    write_json(args.out, file_payload)
    if args.json:
        write_json(args.json, {
            "params": params_json,
            "params_table_units": units,
            "start_params": start.to_dict(),
            "rmse_deg_before": before,
            "rmse_deg_after": after,
            "rmse_deg": after,
            "max_rmse_deg_after": max(r.max_rmse_deg for r in after_runs),
            "cost_before": meta["cost_before"],
            "cost_after": meta["cost_after"],
            "simulations": sims,
            "identification_wall_time_s": ident_wall,
            "wall_time_s": time.perf_counter() - wall,
            "weights": WEIGHTS,
            "per_phase": args.per_phase,
            "impedance": args.impedance,
            "protocol": meta["protocol"],
            "message": meta["message"],
            "out": str(args.out),
        })
    print("before (start values):")
    print(format_table(before))
    print("after (identified):")
    print(format_table(after))
    print(f"{sims} simulations, {ident_wall:.0f} s; wrote {args.out}")
    return 0
