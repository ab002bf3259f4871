"""Shared pytest fixtures.

The reference trial data is not part of the package: it is looked up at ``$PYGAIT_DATA`` or
``<repo>/../shared/data``. Tests that need it are skipped when it is absent, except on CI
(``CI=true``), where absence is a failure.
"""

from __future__ import annotations

import importlib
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


def require(module: str):
    """Import an optional dependency (the ``[opensim]`` extra's ``opensim``, ``ezc3d``).

    Without it the test is skipped (``pytest.importorskip``), except on CI (``CI=true``),
    which installs the extra: there its absence fails the test.
    """
    if os.environ.get("CI", "").lower() == "true":
        try:
            found = importlib.import_module(module)
        except ImportError as exc:
            pytest.fail(f"{module} is not installed (the [opensim] extra): {exc}")
    else:
        found = pytest.importorskip(module,
                                    reason=f"{module} not installed (the [opensim] extra)")
    if module == "opensim":
        found.Logger.removeFileSink()  # no opensim.log in the working directory
        found.Logger.setLevelString("error")
    return found


@pytest.fixture(scope="session")
def opensim():
    """The ``opensim`` package (skips without it, fails on CI)."""
    return require("opensim")
