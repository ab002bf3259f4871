"""``pygait model``: write a subject's plant URDF."""

from __future__ import annotations

import argparse
from pathlib import Path

from pygait.core.errors import InputError
from pygait.core.files import write_json, write_text_atomic
from pygait.subject.anthropometry import Subject
from pygait.subject.from_trial import TRUNK_POSTURES, subject_from_trial

EXAMPLES = """examples:
  pygait model --mass 72.6 --height 1.80 --out walker.urdf
  pygait model --trial ../shared/data/gait10dof18musc-subject01 --out subject01.urdf --json m.json
  pygait model --osim subject01.osim --out subject01.urdf
"""


def register(sub) -> None:
    p = sub.add_parser("model", help="write the plant URDF of a subject",
                       description="Build the 7-segment, 9-DOF sagittal walker of a subject "
                                   "and write its URDF.",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    source = p.add_mutually_exclusive_group()
    source.add_argument("--trial", type=Path, help="trial folder or trial.toml (uses its model "
                        "if it names one, else Winter's tables at its mass and height)")
    source.add_argument("--osim", type=Path, help="scaled OpenSim model (.osim)")
    p.add_argument("--trunk", default="model", choices=TRUNK_POSTURES,
                   help="with --trial: fold the HAT with the trunk joints at the model's "
                        "defaults ('model', default) or at their mean over the trial "
                        "('trial', as pygait walk --trunk trial)")
    p.add_argument("--mass", type=float, help="body mass, kg (Winter's tables)")
    p.add_argument("--height", type=float, help="body height, m")
    p.add_argument("--out", type=Path, required=True, help="URDF file to write")
    p.add_argument("--json", type=Path, help="write a JSON summary here")
    p.set_defaults(run=run)


def subject_from_args(args) -> Subject:
    """The subject named by --trial / --osim / --mass --height (default subject if none)."""
    from pygait.model import default_subject

    if getattr(args, "trunk", "model") == "trial" and args.trial is None:
        raise InputError("--trunk trial needs --trial (only a trial has a trunk posture)")
    if args.trial is not None:
        if args.mass is not None or args.height is not None:
            raise InputError("--mass/--height cannot be combined with --trial")
        from pygait.data import Trial

        return subject_from_trial(Trial.load(args.trial), trunk=getattr(args, "trunk", "model"))
    if args.osim is not None:
        from pygait.subject.osim_model import subject_from_osim

        return subject_from_osim(args.osim, height=args.height)
    if args.mass is None and args.height is None:
        return default_subject()
    if args.mass is None or args.height is None:
        raise InputError("give both --mass and --height (or --trial, or --osim)")
    return Subject.winter(args.mass, args.height)


def run(args) -> int:
    from pygait.model import HumanModel
    from pygait.urdf import plant_urdf

    subject = subject_from_args(args)
    text = plant_urdf(subject)
    human = HumanModel(subject, text)
    write_text_atomic(args.out, text)
    if args.json:
        write_json(args.json, {
            "mass": subject.mass,
            "height": subject.height,
            "name": subject.name,
            "segments": subject.summary(),
            "model_mass": human.total_mass,
            "nq": human.model.nq,
            "nv": human.model.nv,
            "urdf": str(args.out),
        })
    print(f"wrote {args.out} ({subject.name}: {subject.mass:.3f} kg, {subject.height:.3f} m, "
          f"nq={human.model.nq})")
    return 0
