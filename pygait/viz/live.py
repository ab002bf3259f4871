"""A walk shown in meshcat while it is computed (``pygait walk --live``).

:class:`LiveView` draws the plant's walker (its URDF's visual geometry) on a ground strip
and moves it to every MPC sample's plant state as the walk hands it over. When the machine
computes faster than the walker walks, it waits so that the walk plays at real time; when
it is slower (the usual case, docs/performance.md) it shows each sample as soon as it has
it. The camera follows the walker. A live view starts a local meshcat server (zmq and a web
server on 127.0.0.1) and prints its URL on stderr; a test passes a
:class:`~pygait.viz.animation.RecordingWindow` instead.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable

import numpy as np

from pygait.viz.animation import ROOT, VIEW_HEIGHT

__all__ = ["LiveView", "MAX_FPS"]

#: The view is redrawn at most this often (frames per wall second).
MAX_FPS = 60.0


class LiveView:
    """A meshcat scene that follows a walk sample by sample.

    Parameters
    ----------
    urdf
        The plant's URDF (its visual geometry is drawn).
    window
        A meshcat window (default: start a local server; its URL goes to stderr).
    clock, sleep
        Wall clock and wait (for tests).

    Notes
    -----
    Call the view as ``view(t, q)`` with the plant time (s) and the plant's configuration
    (Pinocchio order of the plant built from ``urdf``).
    """

    def __init__(self, urdf: str, window=None, clock: Callable[[], float] = time.perf_counter,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        import meshcat
        import meshcat.geometry as mg
        from pinocchio.visualize import MeshcatVisualizer

        from pygait.viz.animation import pinocchio_permutation, visual_models

        if window is not None:
            self.vis = meshcat.Visualizer(window=window)
        else:
            # meshcat announces its URL on stdout, which carries the walk's summary
            with contextlib.redirect_stdout(sys.stderr):
                self.vis = meshcat.Visualizer()
        self.vis["/Grid"].set_property("visible", False)
        self.vis["/Axes"].set_property("visible", False)
        self.vis[f"{ROOT}/ground"].set_object(mg.Box([200.0, 1.6, 0.02]),
                                              mg.MeshLambertMaterial(color=0xa8a8a0))
        self.vis[f"{ROOT}/ground"].set_transform(_shift(50.0, -0.01))
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 0.3, 2.8])
        model, visual = visual_models(urdf)
        self.pelvis_x = int(pinocchio_permutation(model)[0])
        self.walker = MeshcatVisualizer(model, None, visual)
        self.walker.initViewer(viewer=self.vis)
        self.walker.loadViewerModel(rootNodeName=f"{ROOT}/walker")
        self.clock, self.sleep = clock, sleep
        self.start: tuple[float, float] | None = None  # (plant time, wall time)
        self.last_frame = -np.inf
        self.frames = 0

    def __call__(self, t: float, q: np.ndarray) -> None:
        now = self.clock()
        if self.start is None:
            self.start = (t, now)
        ahead = (t - self.start[0]) - (now - self.start[1])
        if ahead > 0:  # faster than the walker: wait for its clock
            self.sleep(ahead)
            now += ahead
        if now - self.last_frame < 1.0 / MAX_FPS:
            return
        self.last_frame = now
        self.walker.display(np.asarray(q, float))
        # the scene moves so that the camera follows the pelvis
        self.vis[ROOT].set_transform(_shift(-float(q[self.pelvis_x]), -VIEW_HEIGHT))
        self.frames += 1


def _shift(x: float, z: float) -> np.ndarray:
    out = np.eye(4)
    out[0, 3], out[2, 3] = x, z
    return out
