"""Regenerate the committed URDFs under urdf/ from their subjects.

    python tools/regenerate_urdf.py [--data DIR]

``urdf/pygait_default.urdf`` is the embedded default subject (Winter's tables, 72.6 kg,
1.8034 m); ``urdf/subject01.urdf`` is built from the shared trial's scaled OpenSim model
(needs the data: ``../shared/data`` or ``$PYGAIT_DATA``). ``tests/test_urdf.py`` checks that
regenerating reproduces both files byte for byte.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def default_data_dir() -> Path:
    return Path(os.environ.get("PYGAIT_DATA", ROOT.parent / "shared" / "data"))


def generated() -> dict[str, str]:
    """File name -> URDF text of every committed URDF whose inputs are available."""
    from pygait.data import Trial
    from pygait.model import default_subject
    from pygait.subject.from_trial import subject_from_trial
    from pygait.urdf import plant_urdf

    out = {"pygait_default.urdf": plant_urdf(default_subject())}
    trial_dir = default_data_dir() / "gait10dof18musc-subject01"
    if trial_dir.exists():
        out["subject01.urdf"] = plant_urdf(subject_from_trial(Trial.load(trial_dir)),
                                           name="subject01")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args()
    for name, text in generated().items():
        (ROOT / "urdf" / name).write_text(text)
        print(f"wrote urdf/{name}")


if __name__ == "__main__":
    main()
