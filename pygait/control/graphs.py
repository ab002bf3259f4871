"""Built NLPs shared between controllers whose graphs are the same."""

from __future__ import annotations

import threading

from pygait.control.mpc import EndPointMPC

__all__ = ["share_graphs", "clear_shared_graphs"]


#: built NLPs of recent controllers, per thread (a shared CasADi graph is only ever used
#: by one thread): ``(graph key, model, solvers)``
_GRAPHS = threading.local()
_GRAPH_CACHE_SIZE = 8


def clear_shared_graphs() -> None:
    """Forget this thread's built NLPs: the next controllers build their own (a cold
    start, as ``tools/bench_walk.py`` times it)."""
    _GRAPHS.entries = []


def share_graphs(controller: EndPointMPC) -> None:
    """Let ``controller`` use the built NLPs of an earlier one whose graphs are the same.

    Building a phase's NLPs (rolling its predictor and differentiating the roll; loading or
    compiling the predictor's code, or expanding the roll to SX when it is interpreted)
    takes from tenths of a second to tens. The graphs depend only on the controller's class, its
    terms, constraints and bases (:meth:`EndPointMPC.graph_key`), and its internal model; a
    symmetric walker's left and right models, or the walks of a study with one subject and
    one parameter set, are the same functions, so later controllers reuse the first one's
    graphs. Moment limits, warm starts and statistics stay per controller: they enter at
    solve time, not in the graphs.
    """
    cache = getattr(_GRAPHS, "entries", None)
    if cache is None:
        cache = _GRAPHS.entries = []
    key = controller.graph_key()
    for other_key, model, solvers in cache:
        if other_key == key and controller.model.same_dynamics(model):
            controller.use_solvers(solvers)
            return
    cache.append((key, controller.model, controller.solvers))
    del cache[:-_GRAPH_CACHE_SIZE]
