"""Replay results, figures, the static meshcat page (and its rendering in headless Chromium)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from pygait.core.coordinates import COORDINATES
from pygait.data import Trial
from pygait.sim.result import ARRAY_FIELDS, WalkResult
from pygait.viz.animation import animate_result
from pygait.viz.figures import plot_result

TRIAL = "gait10dof18musc-subject01"
_META = ("urdf", "phases", "references", "summary", "subject", "params", "settings", "status",
         "message")


@pytest.fixture(scope="module")
def trial(shared_data) -> Trial:
    return Trial.load(shared_data / TRIAL)


@pytest.fixture(scope="module")
def replay(trial) -> WalkResult:
    from pygait.viz.replay import result_from_trial

    return result_from_trial(trial)


# ---------------------------------------------------------------------- replay
def test_replay_matches_trial(trial, replay):
    r = replay
    n = r.time.size
    assert np.allclose(np.diff(r.time), 1 / 120)
    assert r.q.shape == r.v.shape == (n, 9)
    assert r.tau.shape == r.tau_passive.shape == (n, 6)
    assert r.grf.shape == (n, 4, 2) and r.points.shape == (n, 4, 3)
    assert r.phase_index.shape == (n,) and r.phase_index.max() == len(r.phases) - 1
    # window: the trial's complete phases; phases alternate and carry roles and steps
    ph = trial.phases()
    assert r.time[0] == pytest.approx(ph[0].start) and r.time[-1] <= ph[-1].end + 1e-9
    assert [p["kind"] for p in r.phases] == [p.kind for p in ph]
    assert [p["step"] for p in r.phases] == [0, 0, 1, 1, 2, 2, 3]
    assert r.phases[0]["stance_side"] == "left" and r.phases[1]["trailing_side"] == "left"
    # kinematics and moments are the trial's (pelvis height moved to put the floor at z = 0)
    q, v = trial.state_at(r.time)
    ty = COORDINATES.index("pelvis_ty")
    offset = r.settings["floor_offset_m"]
    assert -0.06 < offset < -0.02
    assert np.allclose(np.delete(r.q, ty, 1), np.delete(q, ty, 1), atol=1e-12)
    assert np.allclose(r.q[:, ty], q[:, ty] + offset, atol=1e-12)
    assert np.allclose(r.v, v, atol=1e-12)
    assert np.allclose(r.tau, trial.moments_at(r.time)[:, 3:])
    # GRF split over heel and toe sums back to the measured force
    for side, (a, b) in {"right": (0, 1), "left": (2, 3)}.items():
        g = trial.grf[side]
        fz = np.interp(r.time, g.time, g.force[:, 2])
        assert np.allclose(r.grf[:, a, 1] + r.grf[:, b, 1], fz)
    # loaded feet touch the ground
    loaded = r.grf[:, :, 1] > 50
    assert abs(np.median(r.points[:, :, 2][loaded])) < 0.02


def test_replay_round_trip_is_exact(replay, tmp_path):
    path = replay.save(tmp_path / "replay.npz")
    back = WalkResult.load(path)
    for name in ARRAY_FIELDS:
        a, b = getattr(replay, name), getattr(back, name)
        assert np.asarray(a).dtype == np.asarray(b).dtype, name
        assert np.array_equal(a, b, equal_nan=np.asarray(a).dtype.kind == "f"), name
    for name in _META:
        assert getattr(back, name) == getattr(replay, name), name


def test_time_offset_aligns_first_ssp(trial, replay):
    from dataclasses import replace

    from pygait.viz.replay import align_to_trial, time_offset

    assert time_offset(replay, trial) == pytest.approx(0.0)
    shifted = replace(replay, time=replay.time - 5.0, q=replay.q.copy(),
                      phases=[{**p, "start": p["start"] - 5.0, "end": p["end"] - 5.0}
                              for p in replay.phases])
    shifted.q[:, 0] += 2.0
    dt, dx = align_to_trial(shifted, trial)
    assert dt == pytest.approx(5.0)
    assert dx == pytest.approx(2.0, abs=1e-9)


def test_role_series_switches_sides_at_heel_strike(replay):
    from pygait.viz.figures import role_series

    t, series = role_series(replay, replay.q)
    stance_knee = series["stance"]["knee"]
    assert t.shape == stance_knee.shape
    breaks = np.flatnonzero(np.isnan(stance_knee))
    # one break per SSP start after the first (roles swap at each heel strike -> SSP)
    ssp_starts = [p["start"] for p in replay.phases if p["kind"] == "ssp"][1:]
    assert len(breaks) == len(ssp_starts)
    first = replay.phases[0]  # left stance
    m = (replay.time >= first["start"]) & (replay.time < first["end"])
    assert np.allclose(stance_knee[: m.sum()],
                       replay.q[m, COORDINATES.index("knee_angle_l")])


# ---------------------------------------------------------------------- figures
def test_plot_result_writes_readable_figures(replay, trial, tmp_path):
    import matplotlib.image as mpimg


    out = tmp_path / "figs"
    files = plot_result(replay, out, trial=trial)
    assert [f.name for f in files] == ["angles.png", "moments.png", "grf.png", "stick.png"]
    for f in files:
        assert f.is_file() and f.stat().st_size > 5000
        img = mpimg.imread(f)
        assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 600
        assert float(np.std(img[..., :3])) > 0.02, f"{f.name} looks blank"
    assert not list(out.glob(".*tmp")), "temporary files left behind"
    vector = plot_result(replay, out, formats=("svg", "pdf"))
    assert {f.suffix for f in vector} == {".svg", ".pdf"}
    assert all(f.read_bytes()[:5] in (b"<?xml", b"%PDF-") for f in vector)
    with pytest.raises(ValueError, match="unsupported figure format"):
        plot_result(replay, out, formats=("gif",))


def test_plot_variants_overlays_results(replay, trial, tmp_path):
    from dataclasses import replace

    from pygait.sim.result import step_windows
    from pygait.viz.figures import plot_variants

    assert len(step_windows(replay)) == 3
    bent = replace(replay, q=replay.q + 0.1)
    files = plot_variants([replay, bent], ["replay", "bent"], tmp_path, trial=trial)
    assert [f.name for f in files] == ["variants_angles.png", "variants_moments.png"]
    assert all(f.stat().st_size > 5000 for f in files)
    with pytest.raises(ValueError, match="labels"):
        plot_variants([replay], ["a", "b"], tmp_path)


# ---------------------------------------------------------------------- static html
_SCRIPT_SRC = re.compile(r"<script\b[^>]*\bsrc\s*=", re.IGNORECASE)


def test_static_html_is_self_contained(replay, trial, tmp_path):
    path = animate_result(replay, html=tmp_path / "walk.html", trial=trial)
    assert path == tmp_path / "walk.html"
    text = path.read_text(encoding="utf-8")
    assert not _SCRIPT_SRC.search(text), "page loads an external script"
    for tag in re.findall(r"<(?:script|link|img|iframe)\b[^>]*>", text, re.IGNORECASE):
        assert "http://" not in tag and "https://" not in tag, tag
    assert "MeshCat.Viewer" in text and "handle_command_bytearray" in text
    assert len(text) > 500_000  # the viewer (three.js) itself is inline
    assert not list(tmp_path.glob(".*tmp")), "temporary files left behind"


def test_static_html_never_partial(replay, tmp_path, monkeypatch):
    from pygait.viz import animation

    target = tmp_path / "walk.html"
    target.write_text("old")

    def boom(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(animation, "static_html", boom)
    with pytest.raises(RuntimeError):
        animation.animate_result(replay, html=target)
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.html"]
    with pytest.raises(FileNotFoundError):
        animation.animate_result(replay, html=tmp_path / "missing" / "walk.html")


def test_scene_has_walker_ghost_forces_com_and_labels(replay, trial):
    import meshcat

    from pygait.viz.animation import ROOT, RecordingWindow, build_scene

    window = RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    anim = build_scene(vis, replay, trial, fps=10)
    paths = {p.lower() for p in anim.clips}
    for node in ("walker/visuals/hat_0", "ghost/model/visuals/thigh_r_0", "forces/heel_r",
                 "com", "label/0"):
        assert f"/meshcat/{ROOT}/{node}" in paths, node
    n_frames = int(np.floor((replay.time[-1] - replay.time[0]) * 10)) + 1
    clip = anim.clips[next(p for p in anim.clips if p.lower().endswith("/com"))]
    assert len(clip.tracks["position"].frames) == n_frames
    labels = {p for p in paths if "/label/" in p}
    assert len(labels) == 4  # SSP stance R/L, DSP lead R/L


# ---------------------------------------------------------------------- headless browser
def _chromium() -> str | None:
    for name in (os.environ.get("PYGAIT_CHROMIUM", ""), "chromium", "chromium-browser"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def test_static_html_renders_walker_offline(replay, trial, tmp_path):
    """Open the page in headless Chromium with the network blocked and look at the pixels."""
    import matplotlib.image as mpimg

    exe = _chromium()
    if exe is None:
        msg = ("chromium not found (Debian: apt-get install -y chromium); "
               "cannot render the static page")
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    page = animate_result(replay, html=tmp_path / "walk.html", trial=trial)
    shot = tmp_path / "shot.png"
    cmd = [exe, "--headless=new", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
           "--enable-unsafe-swiftshader", "--window-size=800,600",
           "--virtual-time-budget=3000", "--hide-scrollbars", "--no-first-run",
           "--no-default-browser-check", "--disable-extensions", "--disable-sync",
           "--disable-background-networking", "--disable-component-update",
           "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9",
           "--proxy-bypass-list=<-loopback>", f"--user-data-dir={tmp_path / 'profile'}",
           f"--screenshot={shot}", page.resolve().as_uri()]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60,
                          env={**os.environ, "HOME": str(tmp_path)})
    assert shot.is_file(), f"no screenshot (exit {proc.returncode}): {proc.stderr[-2000:]}"
    img = mpimg.imread(shot)[..., :3]
    assert img.shape[:2] == (600, 800)
    background = img[80, 20]
    assert np.allclose(background, [0.93, 0.95, 0.98], atol=0.03), background
    # The camera follows the pelvis: the walker stands in the middle, above the ground.
    region = img[150:370, 300:500]
    drawn = np.abs(region - background).max(axis=-1) > 0.12
    assert drawn.mean() > 0.03, f"walker not drawn ({drawn.mean():.3%} of the region)"
    reddish = (region[..., 0] > 0.6) & (region[..., 0] - region[..., 2] > 0.25)
    assert reddish.sum() > 100, "right leg (red) not visible"
    assert np.abs(img[:150] - background).max(axis=-1).mean() < 0.2


def test_live_server_serves_the_scene(replay):
    """Without ``html`` a local meshcat server is started (loopback only) and holds the scene."""
    import urllib.request

    from pygait.viz.animation import animate_result

    vis = animate_result(replay, fps=5)
    proc = vis.window.server_proc
    try:
        url = vis.url()
        assert url.startswith("http://127.0.0.1:")
        opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
        with opener.open(url, timeout=10) as response:
            assert response.status == 200
        page = vis.static_html()  # the server's own static export of the same scene
        assert "MeshCat.Viewer" in page and not _SCRIPT_SRC.search(page)
    finally:
        proc.kill()
        proc.wait(timeout=10)


def test_a_live_view_follows_the_walk_at_most_at_real_time():
    """``pygait walk --live``'s view: it waits when the walk runs ahead of the walker's
    clock, redraws at most :data:`MAX_FPS` times a wall second, and moves the scene with
    the pelvis."""
    from meshcat.servers.tree import find_node

    from pygait.model import HumanModel, default_subject
    from pygait.viz.animation import ROOT, RecordingWindow
    from pygait.viz.live import MAX_FPS, LiveView

    human = HumanModel(default_subject())
    wall = [0.0]
    waits = []

    def sleep(seconds):
        waits.append(seconds)
        wall[0] += seconds

    window = RecordingWindow()
    view = LiveView(human.urdf, window=window, clock=lambda: wall[0], sleep=sleep)
    q = human.standing_configuration()
    view(1.0, q)
    wall[0] += 0.1  # computed 0.5 s of walking in 0.1 s: wait 0.4 s
    q2 = q.copy()
    q2[human.index("pelvis_tx")] = 0.3
    view(1.5, q2)
    assert waits == [pytest.approx(0.4)] and view.frames == 2
    wall[0] += 5.0  # slower than real time: no wait, redrawn at once
    view(1.6, q2)
    view(1.6 + 0.1 / MAX_FPS, q2)  # within one frame: not redrawn
    assert len(waits) == 1 and view.frames == 3
    assert "visuals" in find_node(window.tree, ["meshcat", ROOT, "walker"])
    assert find_node(window.tree, ["meshcat", ROOT]).transform is not None


def test_a_walk_hands_every_sample_to_its_watch():
    from pygait.sim.walker import Walker
    from pygait.studies.walk import prepare

    setup = prepare(None)
    seen = []
    result = Walker(setup.subject, setup.params).walk(
        setup.q0, setup.v0, setup.plan, steps=1, watch=lambda t, q: seen.append((t, q[0])))
    assert len(seen) == len(result.time)  # every sample and the walk's end
    assert [t for t, _ in seen] == pytest.approx(list(result.time[1:]) + [result.time[-1]])
