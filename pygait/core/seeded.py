"""A random quantity named by a value and a seed (``VALUE[:SEED]`` on the command line,
``{KEY: value, "seed": seed}`` in a walk specification): the plant mismatch and the state
noise."""

from __future__ import annotations

from pygait.core.errors import InputError

__all__ = ["parse_seeded", "seeded_fields"]


def parse_seeded(text: str, flag: str, usage: str) -> tuple[float, int]:
    """``(value, seed)`` of ``VALUE[:SEED]`` (the seed defaults to 0).

    Raises
    ------
    InputError
        Not a number and an optional integer separated by a colon; the message says
        ``flag takes usage``.
    """
    value, _, seed = text.partition(":")
    try:
        return float(value), (int(seed) if seed else 0)
    except ValueError:
        raise InputError(f"{flag} takes {usage}, got {text!r}") from None


def seeded_fields(data: dict, key: str, what: str) -> tuple:
    """``(data[key], data.get("seed", 0))`` of a plain form.

    Raises
    ------
    InputError
        No ``key``, or a key other than ``key`` and ``seed``.
    """
    if key not in data or set(data) - {key, "seed"}:
        raise InputError(f"a {what} takes '{key}' and 'seed', got {data!r}")
    return data[key], data.get("seed", 0)
