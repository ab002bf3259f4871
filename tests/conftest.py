"""Shared pytest fixtures.

The reference trial data is not part of the package: it is looked up at ``$PYGAIT_DATA`` or
``<repo>/../shared/data``. Tests that need it are skipped when it is absent, except on CI
(``CI=true``), where absence is a failure.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TRIAL_NAME = "gait10dof18musc-subject01"


def _data_dir() -> Path:
    env = os.environ.get("PYGAIT_DATA")
    return Path(env) if env else REPO.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Folder containing ``gait10dof18musc-subject01`` (skips, or fails on CI, if absent)."""
    d = _data_dir()
    if not (d / TRIAL_NAME / "trial.toml").is_file():
        msg = (
            f"reference data not found: {d / TRIAL_NAME} "
            "(set PYGAIT_DATA to the folder containing it)"
        )
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return d
