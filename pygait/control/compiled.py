"""Compiled prediction models: C code of a predictor and its Jacobian, built once per
subject and cached on disk.

The MPC's NLP rolls one sample's predictor over its horizon (:mod:`pygait.control.mpc`).
Interpreted, CasADi's SX virtual machine evaluates the whole rolled graph; generating C for
that graph does not pay (its size grows with the horizon: docs/performance.md). The one
sample's predictor, the few functions of the state that the phase's terms evaluate at every
sample, and their Jacobians are small, so :func:`compiled` generates C for them alone,
compiles it with the system's C compiler into a shared library and loads it as CasADi
``external`` functions: the rolled NLP then calls compiled code once per sample, and its
derivatives are the chain rule over the compiled Jacobians.

The library is cached in :func:`cache_directory` under a hash of the generated C source
(which holds the model's numbers and the predictor's structure), the CasADi version and the
compiler command, so that only the first walk of a subject compiles. Where no compiler is
found, or it fails, :func:`compiled` returns ``None`` with one warning line and the caller
keeps the interpreted path.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

import casadi as cs

__all__ = ["cache_directory", "compiled", "compiler", "COMPILER_FLAGS"]

#: gcc's ``-O1`` compiles the double support's predictor (3 MB of C) in 10-15 s; ``-O2``
#: takes half as long again for 8 % faster code.
COMPILER_FLAGS = ("-O1", "-shared", "-fPIC")

_warned = threading.Event()
_lock = threading.Lock()


def cache_directory() -> Path:
    """Where compiled predictors are kept: ``$PYGAIT_CACHE``, or the user cache directory
    (``platformdirs``: ``~/.cache/pygait`` on Linux)."""
    configured = os.environ.get("PYGAIT_CACHE")
    if configured:
        return Path(configured).expanduser()
    import platformdirs

    return platformdirs.user_cache_path("pygait")


def compiler() -> str | None:
    """The C compiler's path: ``$CC``, ``gcc`` or ``cc`` on the ``PATH`` (``None``: there
    is none)."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        path = shutil.which(name) if name else None
        if path:
            return path
    return None


def _warn(message: str) -> None:
    """One line on stderr, once per process."""
    if not _warned.is_set():
        _warned.set()
        print(f"pygait: warning: {message}; the MPC evaluates its models interpreted "
              "(slower)", file=sys.stderr, flush=True)


def compiled(*functions: cs.Function) -> tuple[cs.Function, ...] | None:
    """``functions`` and their Jacobians as compiled code (``external`` functions), or
    ``None``.

    Parameters
    ----------
    *functions
        SX or MX functions (MX is expanded to SX first) with distinct names; they go into
        one library, the first function's name leading its file name.

    Returns
    -------
    tuple of casadi.Function or None
        The loaded functions, in order, whose derivatives call the compiled Jacobians;
        ``None`` when no C compiler is found or compiling fails (one warning line on
        stderr).
    """
    functions = tuple(f if f.is_a("SXFunction") else f.expand() for f in functions)
    names = [f.name() for f in functions]
    if len(set(names)) != len(names):
        raise ValueError(f"functions compiled together need distinct names, got {names}")
    command = compiler()
    if command is None:
        _warn("no C compiler found (gcc, cc or $CC)")
        return None
    generator = cs.CodeGenerator(f"{names[0]}.c", {"with_header": False})
    for function in functions:
        generator.add(function)
        generator.add(function.jacobian())
    source = generator.dump()
    key = hashlib.sha256("\0".join(
        [source, cs.__version__, command, *COMPILER_FLAGS]).encode()).hexdigest()[:32]
    library = cache_directory() / f"{names[0]}-{key}.so"
    with _lock:
        if not library.exists():
            try:
                _build(source, library, command)
            except (OSError, subprocess.SubprocessError) as error:
                _warn(f"compiling {names[0]} failed ({_first_line(error)})")
                return None
    try:
        return tuple(cs.external(name, str(library)) for name in names)
    except RuntimeError:  # not a loadable library (e.g. truncated by a full disk)
        library.unlink(missing_ok=True)
        _warn(f"loading {library} failed")
        return None


def _build(source: str, library: Path, compiler: str) -> None:
    """Compile ``source`` into ``library``; a finished library appears atomically, so
    processes compiling the same predictor at once do not see a partial file."""
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=library.parent, prefix=".build-") as build:
        c_file = Path(build) / f"{library.stem}.c"
        c_file.write_text(source)
        target = Path(build) / library.name
        subprocess.run([compiler, *COMPILER_FLAGS, "-o", str(target), str(c_file)],
                       check=True, capture_output=True, text=True)
        os.replace(target, library)


def _first_line(error: Exception) -> str:
    text = getattr(error, "stderr", None) or str(error)
    return (text.strip().splitlines() or ["unknown error"])[0][:200]
