"""Shared pytest fixtures.

The reference trial data is not part of the package: it is looked up at ``$PYGAIT_DATA`` or
``<repo>/../shared/data``. Tests that need it are skipped when it is absent, except on CI
(``CI=true``), where absence is a failure.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
import subprocess
import sys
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


def contract_schema(name: str) -> dict:
    """The contract's JSON schema ``name`` (``walk``, ``openloop``, ...) from
    ``../shared/contract`` (skips, or fails on CI, if absent)."""
    path = REPO.parent / "shared" / "contract" / f"{name}.schema.json"
    if path.is_file():
        return json.loads(path.read_text())
    if os.environ.get("CI", "").lower() == "true":  # on CI the contract must be there
        pytest.fail(f"contract schema not found: {path}")
    pytest.skip(f"contract schema not found: {path}")


def require(module: str):
    """Import an optional dependency of the ``[opensim]`` extra (``ezc3d``).

    Without it the test is skipped (``pytest.importorskip``), except on CI (``CI=true``),
    which installs the extra: there its absence fails the test. ``opensim`` itself is never
    imported in the tests' process (:func:`run_opensim`).
    """
    if os.environ.get("CI", "").lower() == "true":
        try:
            return importlib.import_module(module)
        except ImportError as exc:
            pytest.fail(f"{module} is not installed (the [opensim] extra): {exc}")
    return pytest.importorskip(module, reason=f"{module} not installed (the [opensim] extra)")


_OPENSIM_PREAMBLE = """
import json, math, sys
import numpy as np
import opensim as osim
osim.Logger.removeFileSink()
osim.Logger.setLevelString("error")
globals().update(json.loads(sys.stdin.read()))
"""


def run_opensim(script: str, **inputs) -> dict:
    """Run ``script`` in a fresh Python with ``opensim`` imported as ``osim`` and ``inputs``
    (JSON values) as variables; the script leaves a JSON-able dict in ``out``, returned.

    OpenSim's package bundles its own CasADi, which cannot be loaded in a process that has
    loaded pygait's (nor the other way round), so OpenSim runs in a process of its own.
    Skips without ``opensim`` (fails on CI, which installs it).
    """
    if importlib.util.find_spec("opensim") is None:
        msg = "opensim is not installed (the [opensim] extra)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    code = _OPENSIM_PREAMBLE + script + "\nprint('@@out@@' + json.dumps(out))\n"
    proc = subprocess.run([sys.executable, "-c", code], input=json.dumps(inputs),
                          capture_output=True, text=True, timeout=600)
    if proc.returncode != 0 or "@@out@@" not in proc.stdout:
        raise AssertionError(f"the OpenSim script failed ({proc.returncode}):\n"
                             f"{proc.stderr[-3000:]}")
    # the first line after the marker (SWIG may add notes at the interpreter's exit)
    return json.loads(proc.stdout.rsplit("@@out@@", 1)[1].splitlines()[0])
