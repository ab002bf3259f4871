"""A trial folder from motion capture: OpenSim's scaling, inverse kinematics and inverse
dynamics (the ``opensim`` package, extra ``[opensim]``), then a manifest.

:func:`build_trial` is ``pygait trial build``. It

1. reads the static and the walking trial's markers (``.trc`` in OpenSim's axes, or ``.c3d``
   through :mod:`pygait.data.c3d`, a static C3D turned as its walk) and the walk's ground
   reactions (``--grf``, or the C3D's force plates as one reaction per foot);
2. matches the trial's markers to the model's (:func:`~pygait.data.marker_names.match_markers`:
   the same name, or a Plug-in Gait name to the OpenSim gait models' name of the same
   landmark; a marker-set XML, when given, replaces and adds to the model's markers first),
   and writes them under the model's names (``static.trc``, ``walk.trc``);
3. scales the generic model to the static trial (OpenSim's ``ScaleTool``, mass distribution
   preserved at the given mass) with one uniform measurement per body that has markers
   (:func:`scale_measurements`: the distances between its own markers, or from its nearest
   marked ancestor's); a body without markers is scaled with its nearest measured ancestor.
   The model's markers are then placed on the static pose;
4. runs inverse kinematics on the walk (every matched marker weighted 1) and inverse dynamics
   with the ground reactions applied to the feet (``calcn_r``/``calcn_l``, or the model's
   foot bodies), its coordinates low-pass filtered at 6 Hz as OpenSim's gait examples do;
5. writes the manifest with :func:`~pygait.subject.trial_init.init_trial`.

Every OpenSim setup file is left in the folder (``setup_scale.xml``, ``setup_ik.xml``,
``setup_id.xml``), so each step can be re-run or inspected in OpenSim's GUI. The tools run in
a process of their own: the ``opensim`` package bundles a CasADi of its own that cannot be
loaded beside pygait's (whichever comes first, the other's import fails), so pygait's process
never imports ``opensim``. The model's markers and bodies are read from its file
(:func:`~pygait.subject.osim_model.read_osim`).
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import importlib.util
import math
import multiprocessing
import os
import shutil
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np

from pygait.core.errors import DataError, InputError
from pygait.core.files import write_text_atomic
from pygait.data.external_loads import external_loads_xml, foot_prefixes
from pygait.data.marker_names import match_markers
from pygait.data.opensim_io import read_table, write_table
from pygait.data.trc import Markers, read_trc, write_trc
from pygait.subject.osim_model import read_osim
from pygait.subject.trial_init import (
    MANIFEST,
    TrialInit,
    feet_from_cop,
    grf_prefixes,
    init_trial,
    writable,
)

__all__ = ["build_trial", "scale_measurements", "run_tools", "MIN_MARKERS", "CUTOFF_HZ",
           "MIN_PAIR_DISTANCE"]

#: The fewest matched markers a build accepts.
MIN_MARKERS = 6
#: Low-pass cut-off of the coordinates for inverse dynamics (Hz).
CUTOFF_HZ = 6.0


def _check_opensim() -> None:
    if importlib.util.find_spec("opensim") is None:
        raise InputError("pygait trial build needs OpenSim: pip install -e \".[opensim]\"")


def _read_markers(path: Path, option: str, forward=None) -> tuple[Markers, object]:
    """Markers of a .trc or .c3d file (and the C3D trial, or None); ``forward``: the C3D
    laboratory's walking direction, default the file's own (:func:`~pygait.data.c3d.heading`)."""
    if not path.is_file():
        raise InputError(f"{option}: file not found: {path}")
    suffix = path.suffix.lower()
    if suffix == ".trc":
        return read_trc(path), None
    if suffix == ".c3d":
        from pygait.data.c3d import read_c3d

        c3d = read_c3d(path, forward=forward)
        return c3d.markers, c3d
    raise InputError(f"{option}: expected a .trc or .c3d file, got {path.name}")


def _marker_set(path: Path) -> dict[str, tuple[str, np.ndarray]]:
    """Marker -> (body, location) of an OpenSim ``MarkerSet`` XML file."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise DataError(f"{path}: cannot read the marker set ({exc})") from None
    out = {}
    for m in root.iter("Marker"):
        frame = (m.findtext("socket_parent_frame") or m.findtext("body") or "").strip()
        try:
            location = np.array([float(v) for v in (m.findtext("location") or "").split()])
        except ValueError:
            location = np.zeros(0)
        if location.size != 3:
            raise DataError(f"{path}: marker {m.get('name')} has no location x y z")
        out[m.get("name", "")] = (frame.rstrip("/").split("/")[-1], location)
    if not out:
        raise DataError(f"{path}: no markers (not an OpenSim MarkerSet)")
    return out


def _model_facts(model: Path, markers: Path | None
                 ) -> tuple[dict[str, str], dict[str, str], dict[str, np.ndarray], list[str]]:
    """(marker -> body, body -> parent body, marker -> position in ground at the default
    pose, bodies) of a model, a marker set replacing and adding to its markers."""
    osim = read_osim(model)
    placed = dict(osim.markers)
    if markers is not None:
        placed.update(_marker_set(markers))
    bodies = list(osim.bodies)
    marker_bodies, positions = {}, {}
    for name, (body, location) in placed.items():
        if body not in osim.bodies:
            continue
        marker_bodies[name] = body
        positions[name] = (osim.pose[body] @ np.append(location, 1.0))[:3]
    return marker_bodies, dict(osim.parent), positions, bodies


#: Two markers of one body measure it when at least this far apart in the model (m).
MIN_PAIR_DISTANCE = 0.1


def scale_measurements(marker_bodies: dict[str, str], parent: dict[str, str],
                       bodies: list[str], positions: dict[str, np.ndarray]
                       ) -> dict[str, tuple[list[tuple[str, str]], list[str]]]:
    """The scaling measurements (see the module docstring, step 3).

    A body is measured by the pairs of its own markers at least :data:`MIN_PAIR_DISTANCE`
    apart in the model; without such a pair, by the pairs of a marker of its nearest marked
    ancestor and one of its own; a body without markers is scaled with its nearest measured
    ancestor.

    Parameters
    ----------
    marker_bodies : dict
        Matched marker -> the body it is on.
    parent : dict
        Body -> parent body (``"ground"`` for the root).
    bodies : list of str
        The model's bodies.
    positions : dict
        Marker -> its position in the model at the default pose (m).

    Returns
    -------
    dict
        Measurement name (the body measured) -> (marker pairs, bodies it scales).
    """
    on: dict[str, list[str]] = {}
    for marker, body in marker_bodies.items():
        on.setdefault(body, []).append(marker)

    def marked_ancestor(body: str) -> str | None:
        node = parent.get(body)
        while node is not None and node != "ground":
            if node in on:
                return node
            node = parent.get(node)
        return None

    def apart(a: str, b: str) -> bool:
        return float(np.linalg.norm(positions[a] - positions[b])) >= MIN_PAIR_DISTANCE

    out: dict[str, tuple[list[tuple[str, str]], list[str]]] = {}
    for body in bodies:
        if body not in on:
            continue
        own = sorted(on[body])
        pairs = [(a, b) for i, a in enumerate(own) for b in own[i + 1:] if apart(a, b)]
        above = marked_ancestor(body)
        if not pairs and above is not None:
            pairs = [(a, b) for a in sorted(on[above]) for b in own]
        if pairs:
            out[body] = (pairs, [body])
    for body in bodies:  # bodies without a measurement follow their nearest measured ancestor
        if body in out:
            continue
        node = parent.get(body)
        while node is not None and node != "ground" and node not in out:
            node = parent.get(node)
        if node in out:
            out[node][1].append(body)
    return out


def _ik_tasks(markers: list[str]) -> str:
    return "".join(f'<IKMarkerTask name="{escape(m)}"><apply>true</apply><weight>1</weight>'
                   "</IKMarkerTask>" for m in markers)


def _scale_setup(generic: Path, marker_set: Path | None, mass: float, static: Path,
                 t0: float, t1: float, measurements: dict, markers: list[str], out: Path,
                 scaled: Path) -> str:
    meas = []
    for name, (pairs, bodies) in measurements.items():
        pair_xml = "".join(f"<MarkerPair><markers> {escape(a)} {escape(b)}</markers>"
                           "</MarkerPair>" for a, b in pairs)
        body_xml = "".join(f'<BodyScale name="{escape(b)}"><axes> X Y Z</axes></BodyScale>'
                           for b in bodies)
        meas.append(f'<Measurement name="{escape(name)}"><apply>true</apply>'
                    f"<MarkerPairSet><objects>{pair_xml}</objects></MarkerPairSet>"
                    f"<BodyScaleSet><objects>{body_xml}</objects></BodyScaleSet></Measurement>")
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <ScaleTool name="{escape(scaled.stem)}">
    <mass>{mass!r}</mass>
    <height>-1</height>
    <age>-1</age>
    <GenericModelMaker>
      <model_file>{escape(str(generic))}</model_file>
      <marker_set_file>{escape(str(marker_set)) if marker_set else "Unassigned"}</marker_set_file>
    </GenericModelMaker>
    <ModelScaler>
      <apply>true</apply>
      <scaling_order> measurements</scaling_order>
      <MeasurementSet><objects>{"".join(meas)}</objects></MeasurementSet>
      <ScaleSet><objects /></ScaleSet>
      <marker_file>{escape(str(static))}</marker_file>
      <time_range> {t0!r} {t1!r}</time_range>
      <preserve_mass_distribution>true</preserve_mass_distribution>
      <output_scale_file>{escape(str(out / "scale_factors.xml"))}</output_scale_file>
    </ModelScaler>
    <MarkerPlacer>
      <apply>true</apply>
      <IKTaskSet><objects>{_ik_tasks(markers)}</objects></IKTaskSet>
      <marker_file>{escape(str(static))}</marker_file>
      <coordinate_file>Unassigned</coordinate_file>
      <time_range> {t0!r} {t1!r}</time_range>
      <output_motion_file>{escape(str(out / "static_pose.mot"))}</output_motion_file>
      <output_model_file>{escape(str(scaled))}</output_model_file>
      <max_marker_movement>-1</max_marker_movement>
    </MarkerPlacer>
  </ScaleTool>
</OpenSimDocument>
"""


def _ik_setup(model: Path, walk: Path, t0: float, t1: float, markers: list[str],
              ik: Path) -> str:
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <InverseKinematicsTool name="walk">
    <results_directory>{escape(str(ik.parent))}</results_directory>
    <model_file>{escape(str(model))}</model_file>
    <constraint_weight>Inf</constraint_weight>
    <accuracy>1e-06</accuracy>
    <IKTaskSet><objects>{_ik_tasks(markers)}</objects></IKTaskSet>
    <marker_file>{escape(str(walk))}</marker_file>
    <coordinate_file>Unassigned</coordinate_file>
    <time_range> {t0!r} {t1!r}</time_range>
    <report_errors>false</report_errors>
    <output_motion_file>{escape(str(ik))}</output_motion_file>
    <report_marker_locations>false</report_marker_locations>
  </InverseKinematicsTool>
</OpenSimDocument>
"""


def _id_setup(model: Path, ik: Path, loads: Path, t0: float, t1: float, out: Path,
              name: str) -> str:
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <InverseDynamicsTool name="walk">
    <results_directory>{escape(str(out))}</results_directory>
    <model_file>{escape(str(model))}</model_file>
    <time_range> {t0!r} {t1!r}</time_range>
    <forces_to_exclude> Muscles</forces_to_exclude>
    <external_loads_file>{escape(str(loads))}</external_loads_file>
    <coordinates_file>{escape(str(ik))}</coordinates_file>
    <lowpass_cutoff_frequency_for_coordinates>{CUTOFF_HZ!r}</lowpass_cutoff_frequency_for_coordinates>
    <output_gen_force_file>{escape(name)}</output_gen_force_file>
  </InverseDynamicsTool>
</OpenSimDocument>
"""


@contextlib.contextmanager
def _no_stdout():
    """OpenSim's tools print a model summary on the process' standard output (C++ level):
    send it to /dev/null while they run (its errors go to the log, on standard error)."""
    sys.stdout.flush()
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # no real file (a notebook, a capture)
        yield
        return
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def run_tools(jobs: list[tuple[str, str, str]]) -> tuple[str, str] | None:
    """Run OpenSim tools from their setup files, in order, in this process.

    Parameters
    ----------
    jobs : list of (what, tool class, setup file)
        E.g. ``("scaling", "ScaleTool", "setup_scale.xml")``.

    Returns
    -------
    None, or (what, message) of the first tool that failed.
    """
    import opensim

    opensim.Logger.setLevelString("error")
    opensim.Logger.removeFileSink()  # no opensim.log where the tools run
    for what, kind, setup in jobs:
        try:
            tool = getattr(opensim, kind)(setup)
            with _no_stdout():
                ok = tool.run()
        except Exception as exc:  # OpenSim raises RuntimeError with multi-line messages
            return what, " ".join(str(exc).split())
        if ok is False:
            return what, "see its messages above"
    return None


def _run_in_child(jobs: list[tuple[str, str, str]]) -> None:
    """:func:`run_tools` in a fresh interpreter: OpenSim's package bundles its own CasADi,
    which cannot share a process with pygait's (whichever loads first, the other's import
    fails), so OpenSim never runs in the caller's process."""
    context = multiprocessing.get_context("spawn")
    try:
        with concurrent.futures.ProcessPoolExecutor(1, mp_context=context) as pool:
            failure = pool.submit(run_tools, jobs).result()
    except concurrent.futures.process.BrokenProcessPool:
        raise DataError("OpenSim's tools stopped (their process crashed)") from None
    if failure is not None:
        raise DataError(f"OpenSim's {failure[0]} failed: {failure[1]}")


def _foot_body(bodies: list[str], letter: str) -> str:
    for name in (f"calcn_{letter}", f"foot_{letter}", f"talus_{letter}"):
        if name in bodies:
            return name
    raise DataError(f"the model has no foot body calcn_{letter}, foot_{letter} or "
                    f"talus_{letter} to apply the ground reaction to")


def build_trial(*, static: str | os.PathLike, walk: str | os.PathLike, mass: float,
                model: str | os.PathLike, out: str | os.PathLike,
                grf: str | os.PathLike | None = None,
                external_loads: str | os.PathLike | None = None,
                height: float | None = None, markers: str | os.PathLike | None = None,
                treadmill_speed: float | None = None, name: str | None = None,
                force: bool = False, log: Callable[[str], None] | None = None) -> TrialInit:
    """Scale, IK and ID with OpenSim, then a trial manifest (see the module docstring).

    Parameters
    ----------
    static : path-like
        Static standing trial, ``.trc`` (OpenSim's axes) or ``.c3d``.
    walk : path-like
        Walking trial, ``.trc`` or ``.c3d`` (with force plates when ``grf`` is not given).
    mass : float
        Body mass, kg.
    model : path-like
        Generic OpenSim model with markers.
    out : path-like
        Trial folder to write (made if missing; its parent must exist).
    grf : path-like, optional
        Ground reactions (``.mot``), OpenSim's axes.
    external_loads : path-like, optional
        The ``ExternalLoads`` XML of ``grf`` (which prefix acts on which foot); default:
        its two column prefixes, told apart by the centre of pressure.
    height : float, optional
        m; default from the scaled model (:func:`~pygait.subject.osim_model.standing_height`).
    markers : path-like, optional
        An OpenSim ``MarkerSet`` XML placed on the generic model before scaling.
    treadmill_speed : float, optional
        As :func:`~pygait.subject.trial_init.init_trial`.
    name : str, optional
        Trial name; default the folder's name.
    force : bool
        Write into a folder that already has a manifest.
    log : callable, optional
        Receives one line per step.

    Returns
    -------
    TrialInit

    Raises
    ------
    InputError
        OpenSim missing, missing inputs, an existing manifest without ``force``, too few
        markers matched.
    DataError
        Data that does not read or an OpenSim tool that fails (one line).
    """
    say = log or (lambda _line: None)
    static, walk, model = Path(static), Path(walk), Path(model)
    out = Path(out)
    if not (mass > 0 and math.isfinite(mass)):
        raise InputError(f"--mass must be positive, got {mass:g}")
    if not model.is_file():
        raise InputError(f"--model: file not found: {model}")
    if markers is not None and not Path(markers).is_file():
        raise InputError(f"--markers: file not found: {markers}")
    if grf is not None and not Path(grf).is_file():
        raise InputError(f"--grf: file not found: {grf}")
    if not out.parent.is_dir():
        raise InputError(f"--out: its parent folder does not exist: {out.parent}")
    if not writable(out if out.is_dir() else out.parent):
        raise InputError(f"--out: cannot write in {out if out.is_dir() else out.parent}")
    if (out / MANIFEST).exists() and not force:
        raise InputError(f"{out / MANIFEST} exists: pass --force to replace it")
    _check_opensim()
    walk_markers, walk_c3d = _read_markers(walk, "--walk")
    forward = None if walk_c3d is None else walk_c3d.rotation[0, :2]
    static_markers, _ = _read_markers(static, "--static", forward)
    if grf is None and walk_c3d is None:
        raise InputError("--grf is needed with a .trc walk (a .c3d brings its force plates)")
    out.mkdir(exist_ok=True)
    out = out.resolve()

    # ---- markers under the model's names
    marker_bodies, parent, positions, bodies = _model_facts(
        model, Path(markers) if markers is not None else None)

    both = [m for m in walk_markers.names if m in set(static_markers.names)]
    matched = match_markers(both, marker_bodies)
    if len(matched) < MIN_MARKERS:
        raise InputError(f"only {len(matched)} of the trials' markers match the model's "
                         f"(need {MIN_MARKERS}; trial: {', '.join(both[:12]) or 'none'}; "
                         f"model: {', '.join(list(marker_bodies)[:12])}): give --markers")
    say(f"markers: {len(matched)} matched to the model's "
        f"({', '.join(f'{a}->{b}' if a != b else a for a, b in matched.items())})")

    def keep(m: Markers) -> Markers:
        idx = [m.names.index(n) for n in matched]
        return Markers([matched[n] for n in matched], m.time, m.xyz[:, idx], m.source)

    static_trc, walk_trc = out / "static.trc", out / "walk.trc"
    write_trc(keep(static_markers), static_trc)
    walk_kept = keep(walk_markers)
    write_trc(walk_kept, walk_trc)
    names = list(matched.values())

    # ---- scaling and marker placement
    stem = model.stem.replace("_generic", "")
    scaled = out / f"{name or stem}_scaled.osim"
    measurements = scale_measurements({m: marker_bodies[m] for m in names}, parent, bodies,
                                      positions)
    # the ScaleTool reads its files relative to its setup's folder: copies beside it
    generic_copy = out / "generic.osim"
    shutil.copyfile(model, generic_copy)
    marker_copy = None
    if markers is not None:
        marker_copy = out / "generic_markers.xml"
        shutil.copyfile(markers, marker_copy)
    setup = out / "setup_scale.xml"
    write_text_atomic(setup, _scale_setup(
        Path(generic_copy.name), Path(marker_copy.name) if marker_copy else None, float(mass),
        Path(static_trc.name), float(static_markers.time[0]), float(static_markers.time[-1]),
        measurements, names, Path("."), Path(scaled.name)))
    jobs = [("scaling", "ScaleTool", str(setup))]

    # ---- ground reactions
    t0, t1 = float(walk_kept.time[0]), float(walk_kept.time[-1])
    grf_mot, loads = out / "walk_grf.mot", out / "walk_grf.xml"
    feet = {"right": _foot_body(bodies, "r"), "left": _foot_body(bodies, "l")}
    if grf is None:
        from pygait.data.c3d import GRF_PREFIXES, TORQUE_PREFIXES, feet_grf

        table = feet_grf(walk_c3d.plates, walk_c3d.markers, str(walk))
        write_table(table, grf_mot)
        prefixes, torques = GRF_PREFIXES, TORQUE_PREFIXES
        say(f"ground reactions: {len(walk_c3d.plates)} force plates of {walk.name} -> "
            f"{grf_mot.name}")
    else:
        table = read_table(grf)
        if Path(grf).resolve() != grf_mot:
            shutil.copyfile(grf, grf_mot)
        if external_loads is not None:
            found = foot_prefixes(external_loads)
            prefixes = {s: f.prefix for s, f in found.items()}
            torques = {s: f.torque_identifier for s, f in found.items() if f.torque_identifier}
        else:
            found_prefixes = grf_prefixes(table)
            if len(found_prefixes) != 2:
                raise InputError(f"{grf}: {len(found_prefixes)} force prefixes "
                                 f"({', '.join(found_prefixes) or 'none'}): give "
                                 "--external-loads")
            prefixes, _reason = feet_from_cop(table, found_prefixes, Path(grf).name)
            torques = {}
    write_text_atomic(loads, external_loads_xml(grf_mot.name, prefixes, feet, torques,
                                                name="walk_grf"))

    # ---- inverse kinematics and dynamics
    ik = out / "walk_ik.mot"
    setup = out / "setup_ik.xml"
    write_text_atomic(setup, _ik_setup(scaled, walk_trc, t0, t1, names, ik))
    jobs.append(("inverse kinematics", "InverseKinematicsTool", str(setup)))
    grf_time = table.time
    i0, i1 = max(t0, float(grf_time[0])), min(t1, float(grf_time[-1]))
    if not i1 > i0:
        raise DataError(f"the ground reactions ({grf_time[0]:g}-{grf_time[-1]:g} s) and the "
                        f"markers ({t0:g}-{t1:g} s) have no common time")
    setup = out / "setup_id.xml"
    write_text_atomic(setup, _id_setup(scaled, ik, loads, i0, i1, out, "walk_id.sto"))
    jobs.append(("inverse dynamics", "InverseDynamicsTool", str(setup)))
    _run_in_child(jobs)
    say(f"scaled: {scaled.name} ({len(measurements)} measurements, {mass:g} kg)")
    say(f"inverse kinematics: {ik.name} ({t0:g}-{t1:g} s)")
    say(f"inverse dynamics: walk_id.sto ({i0:g}-{i1:g} s, coordinates low-passed at "
        f"{CUTOFF_HZ:g} Hz)")

    origins = {"model": f"OpenSim's scaling of {model.name} to {static.name}",
               "kinematics": f"OpenSim's inverse kinematics of {walk.name}",
               "moments": "OpenSim's inverse dynamics", "mass": "given (--mass)",
               "grf": (f"the force plates of {walk.name}" if grf is None
                       else f"a copy of {Path(grf).name}")}
    return init_trial(out, model=scaled, kinematics=ik, moments=out / "walk_id.sto",
                      grf=grf_mot, external_loads=loads, treadmill_speed=treadmill_speed,
                      mass=float(mass), height=height, name=name, force=True,
                      origins=origins)
