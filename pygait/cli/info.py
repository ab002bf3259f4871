"""``pygait info``: versions of pygait and its dependencies, and a subject/model summary."""

from __future__ import annotations

import argparse
import platform
from importlib import metadata
from pathlib import Path

from pygait.core.files import write_json

EXAMPLES = """examples:
  pygait info
  pygait info --trial ../shared/data/gait10dof18musc-subject01 --json info.json
  pygait info --mass 60 --height 1.65
"""

#: Reported distributions: label -> PyPI distribution name.
DISTRIBUTIONS = {"pygait": "pygait", "pinocchio": "pin", "casadi": "casadi", "numpy": "numpy",
                 "scipy": "scipy", "matplotlib": "matplotlib", "meshcat": "meshcat",
                 "adam": "adam-robotics", "example-robot-data": "example-robot-data"}


def register(sub) -> None:
    p = sub.add_parser("info", help="versions and the subject/model summary",
                       description="Print the versions of pygait, Python and the libraries it "
                                   "uses, and a summary of the subject's model (default "
                                   "subject, a trial's, or Winter's tables at a mass and "
                                   "height).",
                       epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    source = p.add_mutually_exclusive_group()
    source.add_argument("--trial", type=Path, help="trial folder or trial.toml")
    source.add_argument("--osim", type=Path, help="scaled OpenSim model (.osim)")
    p.add_argument("--mass", type=float, help="body mass, kg (Winter's tables)")
    p.add_argument("--height", type=float, help="body height, m")
    p.add_argument("--json", type=Path, help="write the summary as JSON here")
    p.set_defaults(run=run)


def versions() -> dict[str, str | None]:
    """Installed versions: ``python`` and each of :data:`DISTRIBUTIONS` (None if absent)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for label, dist in DISTRIBUTIONS.items():
        try:
            out[label] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[label] = None
    if out["pygait"] is None:  # running from a source tree that is not installed
        import pygait

        out["pygait"] = getattr(pygait, "__version__", None)
    return out


def model_summary(subject) -> dict:
    """Subject and plant-model facts: mass, height, segments, nq/nv, joints, contacts."""
    from pygait.model import CONTACT_POINTS, HumanModel

    human = HumanModel(subject)
    model = human.model
    return {
        "name": subject.name,
        "mass": subject.mass,
        "height": subject.height,
        "leg_length": subject.leg_length,
        "segments": subject.summary(),
        "model_mass": human.total_mass,
        "nq": model.nq,
        "nv": model.nv,
        "coordinates": list(human.named(human.standing_configuration())),
        "contact_points": list(CONTACT_POINTS),
        "rom_deg": {k: list(v) for k, v in subject.rom_deg.items()},
    }


def run(args) -> int:
    from pygait.cli.model import subject_from_args

    subject = subject_from_args(args)
    from pygait.control.compiled import cache_directory, compiler
    from pygait.control.mpc import EndPointMPC
    from pygait.control.speculative import available_cpus

    payload = {"versions": versions(), "subject": model_summary(subject),
               "compiled_models": {"compiler": compiler(),
                                   "cache": str(cache_directory())},
               "mpc_threads": {"cpus": available_cpus(),
                               "threads": 2 if EndPointMPC.concurrent_candidates else 1}}
    if args.json:
        write_json(args.json, payload)
    v = payload["versions"]
    print("versions: " + ", ".join(f"{k} {v[k] or 'not installed'}" for k in v))
    c = payload["compiled_models"]
    print(f"compiled prediction models: compiler {c['compiler'] or 'none (interpreted)'}, "
          f"cache {c['cache']}")
    t = payload["mpc_threads"]
    print(f"MPC candidate solves: {t['threads']} thread(s) ({t['cpus']} CPU(s) available)")
    s = payload["subject"]
    print(f"subject {s['name']}: {s['mass']:.2f} kg, {s['height']:.3f} m, leg "
          f"{s['leg_length']:.3f} m; model {s['model_mass']:.2f} kg, nq={s['nq']}, "
          f"nv={s['nv']}")
    print(f"{'segment':<8}{'count':>6}{'mass kg':>10}{'length m':>10}")
    for name, seg in s["segments"].items():
        print(f"{name:<8}{seg['count']:>6}{seg['mass']:>10.3f}{seg['length']:>10.3f}")
    return 0
