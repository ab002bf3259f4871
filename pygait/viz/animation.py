"""Browser animation of a walk: meshcat through Pinocchio's ``MeshcatVisualizer``.

:func:`animate_result` draws the walker of a :class:`~pygait.sim.result.WalkResult`
(its own URDF's visual geometry), the ground, the ground reaction force at each contact point
(a red bar, :data:`GRF_SCALE` m per N), the whole-body centre of mass (a small yellow
sphere, drawn through the body), a phase label above the walker (``SSP``/``DSP`` with the
roles, over a green/orange bar) and, when a trial is given, the measured walk as a
translucent grey *ghost* over the simulation,
aligned in time and forward position at the first single support
(:func:`pygait.viz.replay.align_to_trial`).
The camera looks at the walker from its right side and follows it forward.

The whole walk is one ``meshcat.animation.Animation`` (one clip per scene node). Two outputs:

* ``html=PATH``: a self-contained static page (three.js/meshcat JavaScript inline, the scene
  and the animation as inline data; no network, no server) written atomically. The scene is
  recorded in-process by :class:`RecordingWindow`, a stand-in for meshcat's server window
  that keeps the same scene tree the meshcat server keeps, so ``Visualizer.static_html()``
  works without starting a server.
* no ``html``: a local meshcat server (zmq + web server on 127.0.0.1) is started, the scene
  sent to it and its URL printed; the returned visualizer keeps the server alive.
"""

from __future__ import annotations

import base64
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pygait.core.coordinates import COORDINATES

__all__ = ["animate_result", "build_scene", "RecordingWindow", "static_html", "GRF_SCALE",
           "pinocchio_permutation", "visual_models", "ROOT", "VIEW_HEIGHT"]

#: Length of a GRF bar per newton (1 m per 1000 N).
GRF_SCALE = 1e-3

#: Scene node holding everything of the walk (moved so that the camera follows the walker).
ROOT = "pygait"
#: Height (m) of the point the camera looks at.
VIEW_HEIGHT = 0.9
_CONTACT_POINTS = ("heel_r", "toe_r", "heel_l", "toe_l")
_GHOST_RGBA = [0.55, 0.55, 0.55, 0.35]
_PHASE_COLOR = {"ssp": 0x1a9850, "dsp": 0xf46d43}
_SIDE = {"right": "R", "left": "L", None: "?"}


# ---------------------------------------------------------------------- in-process window
class RecordingWindow:
    """A meshcat window that records the scene in-process instead of talking to a server.

    It keeps the scene tree exactly as ``meshcat-server`` does (one object, transform,
    property list and animation per path; a later command on a path replaces the earlier
    one), so a ``meshcat.Visualizer(window=RecordingWindow())`` accepts every command and
    ``Visualizer.static_html()`` returns the standalone page (:meth:`get_scene`).
    """

    web_url = None

    def __init__(self) -> None:
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command) -> None:
        """Record one meshcat command (``SetObject``, ``SetTransform``, ...)."""
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        kind = data["type"]
        path = [p for p in data.get("path", "").split("/") if p]
        blob = umsgpack.packb(data)
        if kind == "delete":
            if path:
                parent = find_node(self.tree, path[:-1])
                parent.pop(path[-1], None)
            else:
                self.tree = SceneTree()
            return
        node = find_node(self.tree, path)
        if kind == "set_object":
            node.object = blob
            node.properties = []
        elif kind == "set_transform":
            node.transform = blob
        elif kind == "set_property":
            node.properties.append(blob)
        elif kind == "set_animation":
            node.animation = blob
        else:  # pragma: no cover - meshcat has no other scene commands
            raise ValueError(f"unsupported meshcat command {kind!r}")

    def commands(self) -> list[bytes]:
        """The recorded scene as msgpack command blobs, objects first, animations last."""
        from meshcat.servers.tree import walk

        out, animations = [], []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                animations.append(node.animation)
        return out + animations

    def get_scene(self, title: str = "pygait walk", caption: str = "") -> str:
        """The standalone HTML page of the recorded scene (see :func:`static_html`)."""
        return static_html(self.commands(), title=title, caption=caption)

    def open(self):  # pragma: no cover - nothing to open
        """No browser to open for a recording."""
        return self

    def wait(self) -> str:  # pragma: no cover - nothing to wait for
        """Nothing to wait for."""
        return ""


def _viewer_js() -> str:
    import meshcat

    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    text = path.read_text(encoding="utf-8")
    if "</script" in text.lower():  # pragma: no cover - would end the inline script early
        raise RuntimeError(f"{path} contains '</script': cannot inline it")
    return text


def static_html(commands: Sequence[bytes], title: str = "pygait walk", caption: str = "") -> str:
    """A self-contained HTML page replaying meshcat ``commands`` (msgpack blobs).

    The meshcat viewer (three.js included) from the installed ``meshcat`` package is inlined
    and every command is decoded from inline base64 and applied synchronously, in order, so
    the page needs no network, no server and no ``fetch``.

    Parameters
    ----------
    commands
        meshcat commands as packed by ``umsgpack.packb(command.lower())``.
    title
        Page title.
    caption
        Text shown in the top-left corner (HTML-escaped).

    Returns
    -------
    str
        The page.
    """
    from html import escape

    blobs = ",\n".join(f'"{base64.b64encode(b).decode("ascii")}"' for b in commands)
    return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{escape(title)}</title>
<style>
  body {{ margin: 0; }}
  #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
  #pygait-caption {{ position: absolute; left: 8px; bottom: 6px; font: 13px sans-serif;
                     color: #222; background: rgba(255,255,255,0.7); padding: 2px 6px; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<div id="pygait-caption">{escape(caption)}</div>
<script>
{_viewer_js()}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var pygaitCommands = [
{blobs}
];
for (var k = 0; k < pygaitCommands.length; k++) {{
  var raw = atob(pygaitCommands[k]);
  var bytes = new Uint8Array(raw.length);
  for (var i = 0; i < raw.length; i++) {{ bytes[i] = raw.charCodeAt(i); }}
  viewer.handle_command_bytearray(bytes);
}}
</script>
</body>
</html>
"""


# ---------------------------------------------------------------------- helpers
def pinocchio_permutation(model) -> np.ndarray:
    """``q_pin[perm] == q_coordinates`` for a plant model built from a pygait URDF."""
    return np.array([model.joints[model.getJointId(name)].idx_q for name in COORDINATES])


def _to_pinocchio(q_coord: np.ndarray, perm: np.ndarray) -> np.ndarray:
    out = np.empty_like(q_coord)
    out[..., perm] = q_coord
    return out


def visual_models(urdf: str):
    """``(model, visual geometry)`` of a pygait URDF, as Pinocchio builds them."""
    import pinocchio as pin

    model = pin.buildModelFromXML(urdf)
    visual = pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL)
    return model, visual


def _interp(t_new: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Linear interpolation along axis 0 of an array of any trailing shape."""
    flat = values.reshape(values.shape[0], -1)
    out = np.column_stack([np.interp(t_new, t, col) for col in flat.T])
    return out.reshape((t_new.size, *values.shape[1:]))


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def _rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    return T


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[:3, :3] = [[1, 0, 0], [0, c, -s], [0, s, c]]
    return T


def _phase_label(phase: dict) -> str:
    if phase.get("kind") == "ssp":
        return f"SSP stance {_SIDE[phase.get('stance_side')]}"
    if phase.get("kind") == "dsp":
        return f"DSP lead {_SIDE[phase.get('leading_side')]}"
    return str(phase.get("kind", "?")).upper()


# ---------------------------------------------------------------------- the scene
def build_scene(vis, result, trial=None, *, fps: float = 30.0, grf_scale: float = GRF_SCALE,
                ghost_offset: float = 0.0, follow: bool = True):
    """Draw ``result`` into the meshcat visualizer ``vis`` and return its animation.

    Parameters
    ----------
    vis : meshcat.Visualizer
        Target (a live server or a :class:`RecordingWindow`).
    result : WalkResult
        The walk.
    trial : pygait.data.Trial, optional
        Measured trial drawn as a translucent ghost over the walker (``ghost_offset`` m to
        its left), aligned with
        :func:`pygait.viz.replay.align_to_trial`.
    fps : float
        Animation frame rate (the result's samples are interpolated).
    grf_scale : float
        GRF bar length per newton (m/N).
    ghost_offset : float
        Lateral (y) offset of the ghost, m (0: drawn over the walker).
    follow : bool
        Move the camera forward with the walker.

    Returns
    -------
    meshcat.animation.Animation
        The animation (not yet sent: ``vis.set_animation(anim)``).
    """
    import meshcat.geometry as mg
    import pinocchio as pin
    from meshcat.animation import Animation
    from pinocchio.visualize import MeshcatVisualizer

    t = np.asarray(result.time, float)
    if t.size < 2:
        raise ValueError("a result needs at least two samples to animate")
    n_frames = max(2, int(np.floor((t[-1] - t[0]) * fps + 1e-9)) + 1)
    tf_ = t[0] + np.arange(n_frames) / fps
    tf_ = np.minimum(tf_, t[-1])
    q_frames = _interp(tf_, t, np.asarray(result.q, float))
    grf = _interp(tf_, t, np.asarray(result.grf, float))
    pts = _interp(tf_, t, np.asarray(result.points, float))
    sample = np.clip(np.searchsorted(t, tf_ + 1e-9, side="right") - 1, 0, t.size - 1)
    phase_idx = np.asarray(result.phase_index)[sample] if result.phases else None

    model, visual = visual_models(result.urdf)
    perm = pinocchio_permutation(model)
    qp = _to_pinocchio(q_frames, perm)
    data = model.createData()
    com = np.array([pin.centerOfMass(model, data, q) for q in qp])

    # Scene furniture: hide meshcat's grid/axes, a ground box, lights stay default.
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    vis["/Background"].set_property("top_color", [0.93, 0.95, 0.98])
    vis["/Background"].set_property("bottom_color", [0.93, 0.95, 0.98])
    x_lo = float(min(pts[..., 0].min(), q_frames[:, 0].min())) - 1.5
    x_hi = float(max(pts[..., 0].max(), q_frames[:, 0].max())) + 1.5
    vis[f"{ROOT}/ground"].set_object(mg.Box([x_hi - x_lo, 1.6, 0.02]),
                                     mg.MeshLambertMaterial(color=0xa8a8a0))
    vis[f"{ROOT}/ground"].set_transform(_translation([0.5 * (x_lo + x_hi), 0.0, -0.01]))

    walker = MeshcatVisualizer(model, None, visual)
    walker.initViewer(viewer=vis)
    walker.loadViewerModel(rootNodeName=f"{ROOT}/walker")
    walker.display(qp[0])

    ghost = None
    if trial is not None:
        from pygait.viz.replay import align_to_trial, result_from_trial

        replay = result_from_trial(trial)
        dt, dx = align_to_trial(result, trial)
        g_model, g_visual = visual_models(replay.urdf)
        t_tr = np.clip(tf_ + dt, replay.time[0], replay.time[-1])
        g_q = _interp(t_tr, replay.time, replay.q)
        g_q[:, 0] += dx
        g_qp = _to_pinocchio(g_q, pinocchio_permutation(g_model))
        g_visible = (tf_ + dt >= replay.time[0] - 1e-9) & (tf_ + dt <= replay.time[-1] + 1e-9)
        ghost = MeshcatVisualizer(g_model, None, g_visual)
        ghost.initViewer(viewer=vis)
        ghost.loadViewerModel(rootNodeName=f"{ROOT}/ghost/model", visual_color=_GHOST_RGBA)
        vis[f"{ROOT}/ghost"].set_transform(_translation([0.0, ghost_offset, 0.0]))
        ghost.display(g_qp[0])

    # GRF bars: node at the contact point, rotated so local x is along the force, scaled in x.
    force_mat = mg.MeshLambertMaterial(color=0xd7191c)
    for name in _CONTACT_POINTS:
        vis[f"{ROOT}/forces/{name}/bar"].set_object(mg.Box([1.0, 0.015, 0.015]), force_mat)
        vis[f"{ROOT}/forces/{name}/bar"].set_transform(_translation([0.5, 0.0, 0.0]))
    # The COM lies inside the trunk: draw it on top of everything (no depth test).
    vis[f"{ROOT}/com"].set_object(mg.Sphere(0.035), mg.MeshBasicMaterial(
        color=0xffc400, transparent=True, opacity=0.95, depthTest=False))

    labels: dict[str, int] = {}
    if result.phases:
        for phase in result.phases:
            labels.setdefault(_phase_label(phase), len(labels))
        for text, k in labels.items():
            kind = text[:3].lower()
            texture = mg.GenericTexture({"type": "_text", "text": text, "font_size": 48,
                                         "font_face": "sans-serif"})
            mat = mg.MeshBasicMaterial(color=_PHASE_COLOR.get(kind, 0x333333), map=texture,
                                       transparent=True, side=0)  # front side only
            vis[f"{ROOT}/label/{k}/panel"].set_object(mg.Box([0.9, 0.9, 0.001]), mat)
            vis[f"{ROOT}/label/{k}/panel"].set_transform(_rot_x(np.pi / 2))
            vis[f"{ROOT}/label/{k}/marker"].set_object(
                mg.Box([0.55, 0.002, 0.05]),
                mg.MeshBasicMaterial(color=_PHASE_COLOR.get(kind, 0x333333)))
            vis[f"{ROOT}/label/{k}/marker"].set_transform(_translation([0.0, 0.0, -0.1]))
    label_of = [labels[_phase_label(p)] for p in result.phases]

    # meshcat's orbit controls look at the world origin, so the camera stays put and the
    # scene moves: the root node puts the pelvis (followed) or the walk's middle there.
    view_x = q_frames[:, 0] if follow else np.full(n_frames, 0.5 * (x_lo + x_hi))
    vis[f"{ROOT}"].set_transform(_translation([-view_x[0], 0.0, -VIEW_HEIGHT]))
    vis["/Cameras/default/rotated/<object>"].set_property("position", [0.0, 0.3, 2.8])

    anim = Animation(default_framerate=fps)
    for i in range(n_frames):
        frame = anim.at_frame(vis, i)
        walker.viewer = frame
        walker.display(qp[i])
        if ghost is not None:
            ghost.viewer = frame
            ghost.display(g_qp[i])
            frame[f"{ROOT}/ghost"].set_property("visible", "boolean", bool(g_visible[i]))
        for k, name in enumerate(_CONTACT_POINTS):
            fx, fz = grf[i, k]
            mag = float(np.hypot(fx, fz))
            node = frame[f"{ROOT}/forces/{name}"]
            node.set_transform(_translation(pts[i, k]) @ _rot_y(-np.arctan2(fz, fx)))
            node.set_property("scale", "vector3", [max(mag * grf_scale, 1e-6), 1.0, 1.0])
        frame[f"{ROOT}/com"].set_transform(_translation(com[i]))
        if phase_idx is not None:
            current = label_of[int(phase_idx[i])]
            for k in labels.values():
                node = frame[f"{ROOT}/label/{k}"]
                node.set_transform(_translation([q_frames[i, 0], 0.0, 2.05]))
                node.set_property("visible", "boolean", k == current)
        frame[ROOT].set_transform(_translation([-view_x[i], 0.0, -VIEW_HEIGHT]))
    walker.viewer = vis
    if ghost is not None:
        ghost.viewer = vis
    return anim


def _caption(result, trial) -> str:
    status = getattr(result, "status", "ok")
    dur = float(result.time[-1] - result.time[0])
    who = result.subject.get("name", "") if isinstance(result.subject, dict) else ""
    text = f"pygait walk {who} ({dur:.2f} s, status {status}); red: GRF (1 m per 1000 N), " \
           f"yellow: COM"
    if trial is not None:
        text += f"; grey: measured {trial.name}"
    return text


def _write_text_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def animate_result(result, html: str | Path | None = None, trial=None, *, fps: float = 30.0,
                   open_browser: bool = False, repetitions: int = 1000):
    """Animate a walk in meshcat: a static HTML page, or a live local server.

    Parameters
    ----------
    result : WalkResult
        The walk.
    html : path-like, optional
        Write a self-contained static HTML page here (atomically) instead of starting a
        server. Its folder must exist.
    trial : pygait.data.Trial, optional
        Measured trial drawn as a translucent ghost beside the walker.
    fps : float
        Animation frame rate.
    open_browser : bool
        Live mode: also open the page in the default browser.
    repetitions : int
        How many times the animation loops.

    Returns
    -------
    pathlib.Path or meshcat.Visualizer
        The HTML file written, or the live visualizer (its server lives as long as it does;
        ``vis.url()`` is the page).

    Raises
    ------
    FileNotFoundError
        ``html``'s folder does not exist.
    """
    import meshcat

    if html is not None:
        path = Path(html)
        if not path.parent.is_dir():
            raise FileNotFoundError(f"output folder does not exist: {path.parent}")
        window = RecordingWindow()
        vis = meshcat.Visualizer(window=window)
        anim = build_scene(vis, result, trial, fps=fps)
        vis.set_animation(anim, play=True, repetitions=repetitions)
        page = window.get_scene(title="pygait walk", caption=_caption(result, trial))
        _write_text_atomic(path, page)
        return path
    vis = meshcat.Visualizer()  # starts a local zmq/web server (127.0.0.1), prints its URL
    anim = build_scene(vis, result, trial, fps=fps)
    vis.set_animation(anim, play=True, repetitions=repetitions)
    if open_browser:  # pragma: no cover - needs a desktop
        vis.open()
    return vis
