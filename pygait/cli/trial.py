"""``pygait trial init|build``: a trial folder and its manifest from what a lab has."""

from __future__ import annotations

import argparse
from pathlib import Path

from pygait.core.errors import InputError

INIT_EXAMPLES = """examples:
  pygait trial init my_trial/
  pygait trial init ../shared/data/opensim-gait2354-subject01-walk1 --treadmill-speed 1.08 \\
      --out gait2354/trial.toml
  pygait trial init capture/ --model scaled.osim --ik walk_ik.mot --id walk_id.sto \\
      --grf walk_grf.mot --mass 70 --height 1.75

Finds the folder's scaled model (.osim), inverse kinematics and inverse dynamics and GRF
(.mot/.sto, told apart by their columns) and ExternalLoads XML, and writes a trial.toml
(paths relative to the manifest's folder when the files are inside it, else absolute).
It prints each value it guessed and why, one line each. A trial that looks like treadmill
walking needs --treadmill-speed.
"""

BUILD_EXAMPLES = """examples:
  pygait trial build --static static.trc --walk walk.c3d --mass 72.6 \\
      --model gait2354_simbody.osim --out subject01/
  pygait trial build --static static.trc --walk walk.trc --grf walk_grf.mot --mass 72.6 \\
      --model generic.osim --markers markers.xml --out subject01/

Needs the optional extra: pip install -e ".[opensim]" (OpenSim and ezc3d). Scales the
generic model to the static trial's markers, runs inverse kinematics on the walk's markers
and inverse dynamics with its ground reactions, and writes a trial folder with its
trial.toml (as 'pygait trial init' would) that 'pygait walk --trial' walks.
"""


def register(sub) -> None:
    p = sub.add_parser("trial", help="write a trial folder's manifest (init) or build a trial "
                                     "from motion capture (build)",
                       description="A trial folder and its manifest from what a lab has.")
    group = p.add_subparsers(dest="trial_command", metavar="ACTION")
    init = group.add_parser("init", help="write a trial.toml from a folder of OpenSim files",
                            description="Write a trial.toml from the OpenSim files a folder "
                                        "holds, printing what it guessed and why.",
                            epilog=INIT_EXAMPLES,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    init.add_argument("folder", type=Path, help="folder with the trial's OpenSim files")
    init.add_argument("--model", type=Path, help="scaled OpenSim model (.osim)")
    init.add_argument("--ik", type=Path, help="inverse kinematics (.mot)")
    init.add_argument("--id", type=Path, help="inverse dynamics (.sto)")
    init.add_argument("--grf", type=Path, help="ground reactions (.mot)")
    init.add_argument("--external-loads", type=Path,
                      help="OpenSim ExternalLoads XML (which GRF columns act on which foot)")
    init.add_argument("--treadmill-speed", type=float, metavar="M/S",
                      help="belt speed of a treadmill trial (0: over-ground)")
    init.add_argument("--mass", type=float, help="body mass, kg (default: the model's)")
    init.add_argument("--height", type=float, help="body height, m (default: from the model)")
    init.add_argument("--name", help="trial name (default: the folder's name)")
    init.add_argument("--out", type=Path,
                      help="manifest to write, or a folder for its trial.toml (default: "
                           "FOLDER/trial.toml)")
    init.add_argument("--force", action="store_true", help="replace an existing manifest")
    init.set_defaults(run=run_init, command="trial init")

    build = group.add_parser("build", help="scale, IK and ID with OpenSim into a trial folder",
                             description="Motion capture to a trial: OpenSim's scaling, "
                                         "inverse kinematics and inverse dynamics (the "
                                         "[opensim] extra).",
                             epilog=BUILD_EXAMPLES,
                             formatter_class=argparse.RawDescriptionHelpFormatter)
    build.add_argument("--static", type=Path, required=True,
                       help="static standing trial: markers (.trc or .c3d)")
    build.add_argument("--walk", type=Path, required=True,
                       help="walking trial: markers (.trc), or a .c3d with markers and "
                            "force plates")
    build.add_argument("--grf", type=Path,
                       help="ground reactions (.mot; default: the .c3d's force plates)")
    build.add_argument("--external-loads", type=Path,
                       help="ExternalLoads XML of --grf (default: its two column prefixes, "
                            "the feet told apart by the centre of pressure)")
    build.add_argument("--mass", type=float, required=True, help="body mass, kg")
    build.add_argument("--height", type=float, help="body height, m (default: from the "
                                                    "scaled model)")
    build.add_argument("--model", type=Path, required=True,
                       help="generic OpenSim model (.osim) with markers")
    build.add_argument("--markers", type=Path,
                       help="marker set XML (OpenSim MarkerSet) to place on the model")
    build.add_argument("--treadmill-speed", type=float, metavar="M/S",
                       help="belt speed of a treadmill trial (0: over-ground)")
    build.add_argument("--name", help="trial name (default: the --out folder's name)")
    build.add_argument("--out", type=Path, required=True, help="trial folder to write")
    build.add_argument("--force", action="store_true",
                       help="write into an --out folder that already has a trial.toml")
    build.set_defaults(run=run_build, command="trial build")
    p.set_defaults(run=lambda args: _no_action(p))


def _no_action(parser) -> int:
    parser.print_help()
    return 2


def run_init(args) -> int:
    from pygait.subject.trial_init import init_trial

    done = init_trial(args.folder, model=args.model, kinematics=args.ik, moments=args.id,
                      grf=args.grf, external_loads=args.external_loads,
                      treadmill_speed=args.treadmill_speed, mass=args.mass,
                      height=args.height, name=args.name, out=args.out, force=args.force)
    for g in done.guesses:
        print(g)
    print(f"wrote {done.manifest}")
    return 0


def run_build(args) -> int:
    from pygait.subject.trial_build import build_trial

    if args.mass is not None and not args.mass > 0:
        raise InputError(f"--mass must be positive, got {args.mass:g}")
    done = build_trial(static=args.static, walk=args.walk, grf=args.grf,
                       external_loads=args.external_loads, mass=args.mass, height=args.height,
                       model=args.model, markers=args.markers,
                       treadmill_speed=args.treadmill_speed, name=args.name, out=args.out,
                       force=args.force, log=print)
    for g in done.guesses:
        print(g)
    print(f"wrote {done.manifest}")
    return 0
