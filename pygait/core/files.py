"""Output files written atomically: a reader sees the old file or the complete new one,
never a partial one (an interrupted run leaves nothing behind); XML input files read with
one-line errors."""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from pygait.core.errors import InputError

__all__ = ["atomic_path", "write_text_atomic", "write_bytes_atomic", "write_json",
           "to_json_text", "read_xml_element"]


def _file_mode() -> int:
    """0666 minus the process umask: the mode ``open()`` gives a new file."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; on success it replaces ``path``, on
    an exception it is removed.

    Raises
    ------
    InputError
        The folder of ``path`` does not exist.
    """
    path = Path(path)
    if not path.parent.exists():
        raise InputError(f"output folder does not exist: {path.parent}")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, _file_mode())  # mkstemp makes 0600; outputs are ordinary files
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def _check_finite(obj, where: str = "") -> None:
    if isinstance(obj, float) and not math.isfinite(obj):
        raise ValueError(f"non-finite number in output at {where or 'top level'}")
    if isinstance(obj, dict):
        for key, value in obj.items():
            _check_finite(value, f"{where}.{key}" if where else str(key))
    elif isinstance(obj, (list, tuple)):
        for i, value in enumerate(obj):
            _check_finite(value, f"{where}[{i}]")


def to_json_text(payload: dict) -> str:
    """``payload`` as indented JSON; ``ValueError`` names a non-finite number."""
    text = json.dumps(payload, indent=2, default=_json_default, allow_nan=False)
    _check_finite(json.loads(text))
    return text + "\n"


def write_json(path: str | os.PathLike, payload: dict) -> Path:
    """Write ``payload`` to ``path`` as JSON, atomically, refusing NaN and infinities."""
    return write_text_atomic(path, to_json_text(payload))


def read_xml_element(path: str | os.PathLike, tag: str, error: type[Exception],
                     what: str) -> ET.Element:
    """The ``<tag>`` element of an XML file (its root, or a child of the root).

    Raises ``error`` with a one-line message naming the file: missing, unreadable, not
    valid XML, or no ``<tag>`` element (``what`` names the kind of file expected).
    """
    src = str(path)
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise error(f"{src}: file not found") from None
    except OSError as exc:
        raise error(f"{src}: cannot read file ({exc.strerror or exc})") from None
    except ET.ParseError as exc:
        raise error(f"{src}: not valid XML ({exc})") from None
    element = root if root.tag == tag else root.find(tag)
    if element is None:
        raise error(f"{src}: no <{tag}> element (not {what})")
    return element
