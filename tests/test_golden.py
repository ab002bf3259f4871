"""Default walks pinned array by array: a change that moves a default walk by one bit fails.

The reference arrays in ``tests/data/golden`` are two-step walks of the embedded default
walker and of subject01 with the default settings. The walks run in a subprocess whose
BLAS kernel and SIMD dispatch are fixed (``OPENBLAS_CORETYPE``, ``NPY_DISABLE_CPU_FEATURES``),
so that the same inputs give the same bits on any x86-64 machine with AVX2. A change that
is meant to move a default walk re-records them with ``python tests/test_golden.py``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

GOLDEN = Path(__file__).resolve().parent / "data" / "golden"
#: Fixed numerical kernels of the pinned walks.
ENVIRONMENT = {"OPENBLAS_CORETYPE": "Haswell", "OPENBLAS_NUM_THREADS": "1",
               "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"}
#: Arrays that are wall times, not results.
TIMINGS = ("solve_ms",)


def walks(data: Path) -> dict[str, list[str]]:
    """The pinned walks: file stem -> ``pygait walk`` arguments."""
    return {"default_2steps": ["--steps", "2"],
            "subject01_2steps": ["--trial", str(data / "gait10dof18musc-subject01"),
                                 "--steps", "2"]}


def run_walk(args: list[str], out: Path) -> dict[str, np.ndarray]:
    """One walk in a subprocess with the fixed kernels; its arrays without the timings."""
    env = {**os.environ, **ENVIRONMENT}
    subprocess.run([sys.executable, "-m", "pygait.cli", "walk", *args, "--quiet",
                    "--out", str(out)], env=env, check=False, capture_output=True)
    with np.load(out) as npz:
        return {k: npz[k] for k in npz.files if k != "meta" and k not in TIMINGS}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["default_2steps", "subject01_2steps"])
def test_default_walk_is_bit_identical_to_its_pinned_arrays(name, shared_data, tmp_path):
    got = run_walk(walks(shared_data)[name], tmp_path / "walk.npz")
    with np.load(GOLDEN / f"{name}.npz") as npz:
        expected = {k: npz[k] for k in npz.files}
    assert sorted(got) == sorted(expected)
    different = [k for k in expected
                 if got[k].shape != expected[k].shape
                 or not np.array_equal(got[k], expected[k], equal_nan=True)]
    assert not different, f"{name}: arrays differ from the pinned walk: {different}"


if __name__ == "__main__":  # re-record
    import tempfile

    data = Path(os.environ.get("PYGAIT_DATA", Path(__file__).resolve().parents[2] / "shared"
                               / "data"))
    with tempfile.TemporaryDirectory() as tmp:
        for stem, arguments in walks(data).items():
            arrays = run_walk(arguments, Path(tmp) / f"{stem}.npz")
            np.savez_compressed(GOLDEN / f"{stem}.npz", **arrays)
            print(f"recorded {stem}: {len(arrays['time'])} samples")
