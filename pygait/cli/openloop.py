"""``pygait openloop``: drive the plant open loop with measured joint moments (Sec. 2.3)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from pygait.cli import TaskFailed
from pygait.core.errors import InputError
from pygait.core.files import write_json

EXAMPLES = """examples:
  pygait openloop --trial ../shared/data/gait10dof18musc-subject01 --json ol.json --plot ol.png
  pygait openloop --trial DIR --params table2.3 --phase ssp
  pygait openloop --trial DIR --params identified.json --start 0.7 --end 1.5
  pygait openloop --trial DIR --params subject01-each --phase each

--params takes a JSON file written by 'pygait identify' or a packaged set:
  subject01            identified for subject01 in one continuous run (the default; joints
                       follow the foot load)
  subject01-each       identified for subject01 with each phase from its own start (use
                       with --phase each, the protocol of the dissertation's Table 2.4)
  subject01-per-phase  the per-phase fallback: one set per phase
  subject01-fixed      identified with load-independent joints
  table2.3             Table 2.3's SSP column, stance and swing values averaged
  table2.3-load        the same column, stance values loaded, swing values unloaded
  table2.3-ankle11     table2.3 with the closed-loop scan's ankle damping (11 N m s/rad)
The window is the first complete single support (starting at or after --start) with the
double support that follows it (ending at or before --end).
"""


def register(sub) -> None:
    p = sub.add_parser("openloop", help="open-loop plant validation against a trial",
                       description="Start the plant at the measured state of a single support, "
                                   "drive its six joints with the measured inverse-dynamics "
                                   "moments through that SSP and the following DSP, and report "
                                   "the joint-angle RMSE per role and phase (Table 2.4).",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--trial", type=Path, required=True, help="trial folder or trial.toml")
    p.add_argument("--phase", choices=("ssp", "dsp", "both", "each"), default="both",
                   help="simulate the SSP, the DSP (from its own start), both in one run "
                        "(default) or each from its own measured start (the protocol of "
                        "the dissertation's Table 2.4)")
    p.add_argument("--params", default="subject01",
                   help="parameter file or packaged set (below; default subject01)")
    p.add_argument("--start", type=float, help="window start (s)")
    p.add_argument("--end", type=float, help="window end (s)")
    p.add_argument("--json", type=Path, help="write the results as JSON here")
    p.add_argument("--plot", type=Path, help="write a PNG of simulated vs measured angles")
    p.set_defaults(run=run)


def format_table(rmse: dict) -> str:
    """Table 2.4 layout as text."""
    lines = [f"{'joint':<14}{'SSP RMSE':>10}{'DSP RMSE':>10}  (deg)"]
    for key, per in rmse.items():
        cells = "".join(f"{per[p]:10.2f}" if p in per else f"{'-':>10}" for p in ("ssp", "dsp"))
        lines.append(f"{key.replace('_', ' '):<14}{cells}")
    return "\n".join(lines)


def run(args) -> int:
    from pygait.analysis.openloop import merged_rmse, run_openloop, select_window
    from pygait.data import Trial
    from pygait.model import HumanModel
    from pygait.plant.parameters import load_parameter_sets
    from pygait.subject.from_trial import subject_from_trial

    wall = time.perf_counter()
    if args.plot is not None and args.plot.suffix.lower() != ".png":
        raise InputError(f"--plot must name a .png file, got {args.plot}")
    trial = Trial.load(args.trial)
    ssp, dsp = select_window(trial, args.start, args.end)
    sets, source = load_parameter_sets(args.params)
    human = HumanModel(subject_from_trial(trial))
    results = run_openloop(trial, human, sets, ssp, dsp, args.phase)
    rmse = merged_rmse(results)
    failed = [r.failed for r in results if r.failed]
    per_phase = not hasattr(sets, "joints")
    payload = {
        "rmse_deg": rmse,
        "params": ({k: v.to_dict() for k, v in sets.items()} if per_phase
                   else sets.to_dict()),
        "params_source": source,
        "per_phase_params": per_phase,
        "wall_time_s": time.perf_counter() - wall,
        "trial": trial.name,
        "phase": args.phase,
        "window": {name: ph for r in results for name, ph in r.phases.items()},
        "roles": {name: roles for r in results for name, roles in r.roles.items()},
        "floor_offset_m": {name: r.floor_offset_m for r in results for name in r.roles},
        "grf": {name: {side: per[name] for side, per in r.grf.items() if name in per}
                for r in results for name in r.roles},
        "max_rmse_deg": max(r.max_rmse_deg for r in results),
        "status": "ok" if not failed else "fell",
        "failure": "; ".join(failed) if failed else None,
        "simulated_time_s": sum(r.simulated_until - r.t[0] for r in results),
    }
    if args.json:
        write_json(args.json, payload)
    if args.plot:
        from pygait.viz.openloop_plot import plot_openloop

        plot_openloop(results, args.plot, trial=trial,
                      title=f"{trial.name}: open loop, parameters {source}")
    print(format_table(rmse))
    offsets = ", ".join(f"{k} {v * 1000:+.1f} mm" for k, v in payload["floor_offset_m"].items())
    print(f"floor offset (pelvis_ty) {offsets}; parameters: {source}; "
          f"{payload['wall_time_s']:.1f} s")
    if failed:
        raise TaskFailed(payload["failure"])
    return 0
