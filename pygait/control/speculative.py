"""A helper thread for the speculative solves of a free phase end.

A free end (:meth:`~pygait.control.mpc.EndPointMPC.solve_end_time`) solves one NLP per
candidate end, in order, and stops early when the current end's plan is close enough. The
second candidate does not depend on the first (both start from the same warm start), so it
can be solved on a second core while the first is: the plans kept are the same bits, and a
sample that needs both candidates takes the time of one. The model evaluations and QPs are
compiled CasADi calls, which release the GIL, so the two solves run in parallel.

The helper thread works on its own copies of an NLP's buffered functions
(:func:`helper_entry`): a :class:`~pygait.control.buffered.Buffered` function serves one
thread at a time. It has one worker, so its solves never overlap each other. A process
forked from one that used it (``multiprocessing`` on Linux) starts a pool of its own: the
parent's thread does not exist in the child.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

from pygait.control.buffered import Buffered

__all__ = ["available_cpus", "helper_pool", "helper_entry"]

_POOL: ThreadPoolExecutor | None = None


def _forget_pool() -> None:
    # a forked child has none of the parent's threads: it starts its own pool
    global _POOL
    _POOL = None


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool)


def available_cpus() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def helper_pool() -> ThreadPoolExecutor:
    """The process's helper thread (one worker, created on first use)."""
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="pygait-candidate")
    return _POOL


def helper_entry(entry: dict) -> dict:
    """The helper thread's copy of a built NLP ``entry``: the same functions, with buffers
    of their own (made once per entry, on the calling thread)."""
    if "helper" not in entry:
        entry["helper"] = {**entry,
                           "terms": Buffered(entry["terms"].function),
                           "values": Buffered(entry["values"].function),
                           "qp": Buffered(entry["qp"].function, outputs=("x",))}
    return entry["helper"]
