"""``pygait export``: a saved walk for OpenSim (coordinates, moments, ground reactions)."""

from __future__ import annotations

import argparse
from pathlib import Path

EXAMPLES = """examples:
  pygait export walk.npz --mot walk.mot
  pygait export walk.npz --mot walk.mot --moments walk_moments.sto --grf walk_grf.mot \\
      --model subject01.osim

--mot: the coordinates in the model's names and signs (degrees, pelvis translations in m);
without --model gait10dof18musc's names with knee flexion negative, as OpenSim's gait
models. --moments: the net joint moments as inverse dynamics names them (<coord>_moment).
--grf: the ground reactions per foot (OpenSim axes) and, beside it, the ExternalLoads XML
(FILE.xml) that applies them to the feet. OpenSim's GUI plays the .mot on the model.
"""


def register(sub) -> None:
    p = sub.add_parser("export", help="write a saved walk as OpenSim files",
                       description="Write a saved walk (pygait walk --out) as OpenSim "
                                   "files: coordinates (.mot), joint moments (.sto) and "
                                   "ground reactions (.mot + ExternalLoads .xml).",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("result", type=Path, help="walk result (.npz from pygait walk --out)")
    p.add_argument("--mot", type=Path, help="coordinates to write (.mot)")
    p.add_argument("--moments", type=Path, help="joint moments to write (.sto)")
    p.add_argument("--grf", type=Path,
                   help="ground reactions to write (.mot; its ExternalLoads .xml beside it)")
    p.add_argument("--model", type=Path,
                   help="OpenSim model (.osim) whose coordinate names and knee sign to use "
                        "(default: gait10dof18musc's, knee flexion negative)")
    p.set_defaults(run=run)


def run(args) -> int:
    from pygait.sim.export import export_walk, opensim_names
    from pygait.sim.result import WalkResult

    result = WalkResult.load(args.result)
    names = opensim_names(args.model)
    written = export_walk(result, mot=args.mot, moments=args.moments, grf=args.grf,
                          names=names)
    for reason in names.reasons:
        print(f"knee sign: {reason}")
    for key, path in written.items():
        print(f"wrote {path} ({key})")
    return 0
