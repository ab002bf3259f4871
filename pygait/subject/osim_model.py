"""A :class:`~pygait.subject.anthropometry.Subject` from a scaled OpenSim model (``.osim``).

The model file is read with :mod:`xml.etree.ElementTree` (no OpenSim dependency). Both the
OpenSim 4.x layout (a ``JointSet`` whose joints own ``PhysicalOffsetFrame`` s under
``<frames>``) and the 3.x layout (each joint nested in its child body, with
``location_in_parent`` / ``orientation_in_parent`` / ``location`` / ``orientation``) are read.

Folding, at the model's default pose (every coordinate at its ``default_value``), except
for the trunk coordinates given as a ``pose`` (:func:`subject_from_osim`):

* ``hat``: the pelvis and every body that is not on a leg below a hip (torso, head, arms, ...);
  origin at the pelvis origin.
* ``thigh``: the femur (and any other body hanging from the femur that is neither the shank
  nor the foot); origin at the femur origin, the hip joint centre.
* ``shank``: the tibia, a patella and anything else below the knee but above the ankle;
  origin at the tibia origin (the knee).
* ``foot``: the talus (or, without one, the calcaneus) and everything distal to it (calcn,
  toes); origin at the talus origin (the ankle joint centre).

Every segment frame has the pelvis' axes (the standing pose of pygait has all segment frames
aligned with the world), so a body whose frame is rotated at the default pose has its
inertia rotated into the pelvis axes before the parallel-axis sum. Vectors are then mapped
from OpenSim's axes (x forward, y up, z right) to pygait's (x forward, y left, z up):
``(x, y, z) -> (x, -z, y)``, and inertia tensors by the same rotation, ``R I R^T``.

Choices worth knowing:

* Both sides are folded; they must agree within 1 % (else :class:`SubjectError`), and the
  subject gets their mean with the left side mirrored into the right (``y -> -y``), so
  lateral components carry the right side's sign; ``hip_offset`` is the right hip (y < 0).
* Contact points: if ``ContactSphere`` s are attached to the right foot bodies, the heel is
  the lowest point of the rearmost sphere and the toe that of the frontmost one. Otherwise
  the heel is the calcaneus origin (the posterior-inferior heel point in Delp-type gait
  models) and the toe is the toes body origin, i.e. the MTP joint at the metatarsal heads,
  which is the "forefoot" contact point of the dissertation's Fig. 2.3 (no toe-tip offset).
  Skin markers are *not* used for contact: they sit on the dorsal and posterior skin, not
  on the sole, so they would lift the contact points by one to two centimetres.
* Ranges of motion are :data:`~pygait.subject.anthropometry.DEFAULT_ROM_DEG`, not the model's
  coordinate ``<range>`` s: those are clamp limits for inverse kinematics (often +-120 deg
  or +-90 deg), not passive ranges of motion.
* ``height``: OpenSim models do not store it. Pass it (e.g. from the trial manifest);
  otherwise it is estimated as the leg length (hip joint centre to sole, standing) divided
  by Winter's 0.530 (greater trochanter height per body height), which underestimates a
  little because the hip centre lies below the trochanter.
* The HAT is rigid, so the trunk joints (``lumbar_extension`` of gait10dof18musc, the
  ``back`` joint of gait2392, ...) are frozen at one angle. At the model's default (0 in
  gait10dof18musc) a subject who walks with a flexed lumbar spine gets a HAT whose
  centre of mass is centimetres behind theirs: subject01 walks at ``lumbar_extension``
  -20.8 deg on average, and folded at 0 the HAT COM lies 9.3 cm further back in the pelvis
  frame (4.7 cm for the whole body) than folded at that angle. :func:`trunk_pose` gives a
  trial's mean trunk angles, and ``pose`` folds the HAT there.
* ``Segment.length`` of the HAT is twice the pelvis-origin-to-HAT-COM distance; it only
  sizes visuals.
* ``SimmSpline`` is evaluated as OpenSim does: the Forsythe-Malcolm-Moler cubic spline,
  whose end conditions match the third derivatives of the cubics through the four end
  knots (exact for cubic data). ``NaturalCubicSpline`` and ``GCVSpline`` are evaluated as
  natural cubic splines through their knots (exact for the former, an approximation for the
  latter, which smooths).
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pygait.core.errors import SubjectError
from pygait.core.files import read_xml_element
from pygait.subject.anthropometry import DEFAULT_ROM_DEG, Segment, Subject

__all__ = [
    "OsimModel",
    "OsimBody",
    "read_osim",
    "subject_from_osim",
    "trunk_coordinates",
    "trunk_pose",
    "composite",
    "OPENSIM_TO_PYGAIT",
    "WINTER_HIP_HEIGHT_FRACTION",
    "HEAD_TOP_MARKERS",
    "standing_height",
    "knee_flexion_sign",
]

#: Rotation taking OpenSim axes (x forward, y up, z right) to pygait's (x forward, y left,
#: z up): ``v_pygait = R @ v_opensim``.
OPENSIM_TO_PYGAIT = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

#: Winter (2009) Fig. 4.1: greater trochanter height per body height, used to estimate the
#: height from the leg length when none is given.
WINTER_HIP_HEIGHT_FRACTION = 0.530

#: Relative tolerance on the left/right agreement of the folded segments.
SIDE_TOLERANCE = 0.01

_MIRROR = np.diag([1.0, -1.0, 1.0])  # pygait sagittal-plane mirror (y lateral)


# ---------------------------------------------------------------------- rigid transforms
def _rot_axis(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix about a unit ``axis`` by ``angle`` (Rodrigues)."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


_EX, _EY, _EZ = np.eye(3)


def _euler_xyz(angles: np.ndarray) -> np.ndarray:
    # OpenSim's frame orientations are body-fixed X-Y-Z sequences.
    return _rot_axis(_EX, angles[0]) @ _rot_axis(_EY, angles[1]) @ _rot_axis(_EZ, angles[2])


def _transform(R: np.ndarray | None = None, p: Iterable[float] | None = None) -> np.ndarray:
    X = np.eye(4)
    if R is not None:
        X[:3, :3] = R
    if p is not None:
        X[:3, 3] = np.asarray(p, dtype=float)
    return X


def _inv(X: np.ndarray) -> np.ndarray:
    R, p = X[:3, :3], X[:3, 3]
    return _transform(R.T, -R.T @ p)


# ---------------------------------------------------------------------- functions
def _fmm_spline(x: np.ndarray, y: np.ndarray) -> Callable[[float], float]:
    """OpenSim's ``SimmSpline``: the Forsythe-Malcolm-Moler cubic spline.

    Port of the classic ``spline``/``seval`` pair (Forsythe, Malcolm & Moler, *Computer
    Methods for Mathematical Computations*, 1977) that SIMM and OpenSim use: the end
    conditions match the third derivative of the cubic through the four end knots.
    Outside the knots it extrapolates linearly with the end slopes, as OpenSim does.
    """
    n = len(x)
    b = np.zeros(n)
    c = np.zeros(n)
    d = np.zeros(n)
    if n == 2:
        b[:] = (y[1] - y[0]) / (x[1] - x[0])
    else:
        nm1 = n - 1
        d[0] = x[1] - x[0]
        c[1] = (y[1] - y[0]) / d[0]
        for i in range(1, nm1):
            d[i] = x[i + 1] - x[i]
            b[i] = 2.0 * (d[i - 1] + d[i])
            c[i + 1] = (y[i + 1] - y[i]) / d[i]
            c[i] = c[i + 1] - c[i]
        b[0] = -d[0]
        b[nm1] = -d[n - 2]
        c[0] = c[nm1] = 0.0
        if n > 3:
            c[0] = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0])
            c[nm1] = c[n - 2] / (x[nm1] - x[n - 3]) - c[n - 3] / (x[n - 2] - x[n - 4])
            c[0] = c[0] * d[0] * d[0] / (x[3] - x[0])
            c[nm1] = -c[nm1] * d[n - 2] * d[n - 2] / (x[nm1] - x[n - 4])
        for i in range(1, n):
            t = d[i - 1] / b[i - 1]
            b[i] -= t * d[i - 1]
            c[i] -= t * c[i - 1]
        c[nm1] /= b[nm1]
        for i in range(n - 2, -1, -1):
            c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
        b[nm1] = (y[nm1] - y[n - 2]) / d[n - 2] + d[n - 2] * (c[n - 2] + 2.0 * c[nm1])
        for i in range(nm1):
            b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
            d[i] = (c[i + 1] - c[i]) / d[i]
            c[i] = 3.0 * c[i]
        c[nm1] = 3.0 * c[nm1]
        d[nm1] = d[n - 2]

    def evaluate(u: float) -> float:
        if u < x[0]:
            return float(y[0] + b[0] * (u - x[0]))
        if u > x[-1]:
            return float(y[-1] + b[-1] * (u - x[-1]))
        i = int(np.clip(np.searchsorted(x, u, side="right") - 1, 0, n - 2))
        dx = u - x[i]
        return float(y[i] + dx * (b[i] + dx * (c[i] + dx * d[i])))

    return evaluate


def _floats(elem: ET.Element | None, what: str, count: int | None = None) -> np.ndarray:
    if elem is None or elem.text is None:
        raise SubjectError(f"{what} is missing")
    try:
        values = np.array([float(t) for t in elem.text.split()], dtype=float)
    except ValueError:
        raise SubjectError(f"{what} is not a list of numbers: {elem.text.strip()!r}") from None
    if count is not None and values.size != count:
        raise SubjectError(f"{what} must have {count} numbers, got {values.size}")
    if not np.all(np.isfinite(values)):
        raise SubjectError(f"{what} contains NaN or infinity")
    return values


_FUNCTION_TAGS = {
    "Constant", "LinearFunction", "SimmSpline", "NaturalCubicSpline", "GCVSpline",
    "PiecewiseLinearFunction", "MultiplierFunction", "PolynomialFunction",
}


def _find_function(parent: ET.Element) -> ET.Element | None:
    """The function element under ``parent`` (4.x: typed child; 3.x: ``<function>`` wrapper)."""
    for child in parent:
        if child.tag in _FUNCTION_TAGS:
            return child
    wrapper = parent.find("function")
    if wrapper is not None:
        if wrapper.tag in _FUNCTION_TAGS:  # pragma: no cover - tag is "function"
            return wrapper
        for child in wrapper:
            if child.tag in _FUNCTION_TAGS:
                return child
        for child in wrapper:  # an unknown function type: report it by name
            return child
    for child in parent:
        if child.tag.endswith("Function") or child.tag.endswith("Spline"):
            return child
    return None


def _evaluate_function(elem: ET.Element, u: float, what: str) -> float:
    """Value of an OpenSim function element at ``u``."""
    tag = elem.tag
    if tag == "Constant":
        return float(_floats(elem.find("value"), f"{what} Constant value", 1)[0])
    if tag == "LinearFunction":
        slope, intercept = _floats(elem.find("coefficients"), f"{what} LinearFunction", 2)
        return float(slope * u + intercept)
    if tag == "PolynomialFunction":
        # Simbody's Function::Polynomial: coefficients from the highest power down.
        coeffs = _floats(elem.find("coefficients"), f"{what} PolynomialFunction")
        return float(np.polyval(coeffs, u))
    if tag == "MultiplierFunction":
        inner = _find_function(elem)
        if inner is None:
            raise SubjectError(f"{what}: MultiplierFunction has no inner function")
        scale_elem = elem.find("scale")
        scale = 1.0 if scale_elem is None else float(_floats(scale_elem, f"{what} scale", 1)[0])
        return scale * _evaluate_function(inner, u, what)
    if tag in ("SimmSpline", "NaturalCubicSpline", "GCVSpline", "PiecewiseLinearFunction"):
        x = _floats(elem.find("x"), f"{what} {tag} x")
        y = _floats(elem.find("y"), f"{what} {tag} y")
        if x.size != y.size or x.size < 2 or np.any(np.diff(x) <= 0):
            raise SubjectError(f"{what}: {tag} needs >= 2 knots with increasing x")
        if tag == "SimmSpline":
            return _fmm_spline(x, y)(u)
        if tag == "PiecewiseLinearFunction" or x.size < 3:
            return float(np.interp(u, x, y))
        from scipy.interpolate import CubicSpline

        return float(CubicSpline(x, y, bc_type="natural", extrapolate=True)(u))
    raise SubjectError(f"{what}: unsupported OpenSim function type {tag}")


# ---------------------------------------------------------------------- model description
@dataclass(frozen=True)
class OsimBody:
    """One body of an OpenSim model, in OpenSim axes.

    Attributes
    ----------
    name
        Body name.
    mass
        kg.
    com
        Centre of mass in the body frame, m.
    inertia
        3x3 inertia about the COM in body axes, kg m^2.
    """

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class OsimModel:
    """The parts of an ``.osim`` file that the folding needs.

    Attributes
    ----------
    name
        The model's ``name`` attribute (or the file stem).
    bodies
        Bodies by name, in file order.
    parent
        Child body name -> parent body (or ``"ground"``) name.
    pose
        Body name -> 4x4 transform of the body frame in the ground frame at the default
        pose, OpenSim axes.
    spheres
        ``(body, centre in body frame, radius)`` of every ``ContactSphere``.
    source
        The file, for messages.
    coordinates
        Coordinate name -> ``(child body of its joint, rotational?)``.
    ranges
        Coordinate name -> its ``<range>`` ``(low, high)`` (rad or m), where it has one.
    markers
        Marker name -> ``(body, location in the body frame)`` of the model's ``MarkerSet``
        (markers on a body; those on other frames are left out).
    """

    name: str
    bodies: dict[str, OsimBody]
    parent: dict[str, str]
    pose: dict[str, np.ndarray]
    spheres: list[tuple[str, np.ndarray, float]]
    source: str
    coordinates: dict[str, tuple[str, bool]] = field(default_factory=dict)
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    markers: dict[str, tuple[str, np.ndarray]] = field(default_factory=dict)

    def relative(self, body: str, frame: str) -> np.ndarray:
        """4x4 transform of ``body``'s frame in ``frame``'s frame (default pose)."""
        return _inv(self.pose[frame]) @ self.pose[body]

    def descendants(self, body: str) -> list[str]:
        """``body`` and every body distal to it, in file order."""
        out = []
        for name in self.bodies:
            node = name
            while node in self.parent and node != body:
                node = self.parent[node]
            if node == body:
                out.append(name)
        return out


def _path_name(path: str) -> str:
    return path.strip().rstrip("/").split("/")[-1]


@dataclass
class _Joint:
    name: str
    kind: str
    parent: str  # body name
    child: str  # body name
    X_parent_frame: np.ndarray  # joint parent frame in the parent body
    X_child_frame: np.ndarray  # joint child frame in the child body
    coordinates: list[str]
    element: ET.Element


def _coordinate_defaults(elements: Iterable[ET.Element], src: str) -> dict[str, float]:
    out = {}
    for coord in elements:
        name = coord.get("name", "")
        dv = coord.find("default_value")
        out[name] = 0.0 if dv is None else float(
            _floats(dv, f"{src}: coordinate {name} default_value", 1)[0]
        )
    return out


def _read_body(elem: ET.Element, src: str) -> OsimBody:
    name = elem.get("name", "")
    what = f"{src}: body {name}"
    mass = float(_floats(elem.find("mass"), f"{what} mass", 1)[0])
    if mass < 0:
        raise SubjectError(f"{what} has a negative mass {mass}")
    com_elem = elem.find("mass_center")
    com = np.zeros(3) if com_elem is None else _floats(com_elem, f"{what} mass_center", 3)
    if elem.find("inertia") is not None:  # 4.x: Ixx Iyy Izz Ixy Ixz Iyz
        v = _floats(elem.find("inertia"), f"{what} inertia", 6)
    else:  # 3.x: one element per component
        keys = ("xx", "yy", "zz", "xy", "xz", "yz")
        v = np.array([
            0.0 if elem.find(f"inertia_{k}") is None
            else _floats(elem.find(f"inertia_{k}"), f"{what} inertia_{k}", 1)[0]
            for k in keys
        ])
    inertia = np.array([[v[0], v[3], v[4]], [v[3], v[1], v[5]], [v[4], v[5], v[2]]])
    return OsimBody(name, mass, com, inertia)


def _offset_frame(frame: ET.Element, what: str) -> tuple[str, np.ndarray]:
    """(socket_parent path, transform of the frame in its parent) of a PhysicalOffsetFrame."""
    parent = frame.findtext("socket_parent", default="").strip()
    t_elem = frame.find("translation")
    o_elem = frame.find("orientation")
    t = np.zeros(3) if t_elem is None else _floats(t_elem, f"{what} translation", 3)
    o = np.zeros(3) if o_elem is None else _floats(o_elem, f"{what} orientation", 3)
    return parent, _transform(_euler_xyz(o), t)


def _read_joints_4x(model: ET.Element, bodies: dict[str, OsimBody], src: str) -> list[_Joint]:
    joints = []
    jointset = model.find("JointSet/objects")
    if jointset is None:
        return joints
    for jelem in jointset:
        jname = jelem.get("name", "")
        what = f"{src}: joint {jname}"
        local = {}
        frames = jelem.find("frames")
        for frame in [] if frames is None else frames:
            if frame.tag == "PhysicalOffsetFrame":
                local[frame.get("name", "")] = _offset_frame(frame, f"{what} frame")

        def resolve(path: str, local=local, what=what) -> tuple[str, np.ndarray]:
            # Follow offset frames (possibly chained) down to a body; returns (body, X).
            X = np.eye(4)
            seen = set()
            while True:
                name = _path_name(path)
                if not name:
                    raise SubjectError(f"{what}: empty frame path")
                if name in local and "bodyset" not in path and name not in seen:
                    seen.add(name)
                    path, X_rel = local[name]
                    X = X_rel @ X
                    continue
                if name in bodies or name == "ground":
                    return name, X
                raise SubjectError(f"{what}: frame {path!r} is neither a body nor a joint frame")

        parent, X_pf = resolve(jelem.findtext("socket_parent_frame", default=""))
        child, X_cf = resolve(jelem.findtext("socket_child_frame", default=""))
        coords = [c.get("name", "") for c in jelem.findall("coordinates/Coordinate")]
        joints.append(_Joint(jname, jelem.tag, parent, child, X_pf, X_cf, coords, jelem))
    return joints


def _read_joints_3x(bodyset: ET.Element, bodies: dict[str, OsimBody], src: str) -> list[_Joint]:
    joints = []
    for belem in bodyset:
        jwrap = belem.find("Joint")
        if jwrap is None or len(jwrap) == 0:
            continue
        jelem = jwrap[0]
        jname = jelem.get("name", "")
        what = f"{src}: joint {jname}"
        parent = jelem.findtext("parent_body", default="").strip()
        if parent not in bodies and parent != "ground":
            raise SubjectError(f"{what}: parent body {parent!r} not in the model")

        def vec(tag: str, jelem=jelem, what=what) -> np.ndarray:
            e = jelem.find(tag)
            return np.zeros(3) if e is None else _floats(e, f"{what} {tag}", 3)

        X_pf = _transform(_euler_xyz(vec("orientation_in_parent")), vec("location_in_parent"))
        X_cf = _transform(_euler_xyz(vec("orientation")), vec("location"))
        coords = [c.get("name", "") for c in jelem.findall("CoordinateSet/objects/Coordinate")]
        joints.append(
            _Joint(jname, jelem.tag, parent, belem.get("name", ""), X_pf, X_cf, coords, jelem)
        )
    return joints


def _rotational(joint: _Joint, coordinate: str) -> bool:
    """Whether ``coordinate`` turns ``joint`` (an angle) rather than sliding it."""
    kind = joint.kind
    if kind == "SliderJoint":
        return False
    index = joint.coordinates.index(coordinate)
    if kind == "FreeJoint":
        return index < 3
    if kind == "PlanarJoint":
        return index == 0
    if kind == "CustomJoint":
        for ta in joint.element.findall("SpatialTransform/TransformAxis"):
            if coordinate in (ta.findtext("coordinates") or "").split():
                return (ta.get("name") or "").startswith("rotation")
    return True


def _mobilizer(joint: _Joint, q: dict[str, float], src: str) -> np.ndarray:
    """Transform of the joint child frame in the joint parent frame at the default pose."""
    what = f"{src}: joint {joint.name}"
    values = [q.get(c, 0.0) for c in joint.coordinates]
    kind = joint.kind
    if kind == "WeldJoint":
        return np.eye(4)
    if kind == "PinJoint":  # rotation about the common z axis
        return _transform(_rot_axis(_EZ, values[0]))
    if kind == "SliderJoint":  # translation along the common x axis
        return _transform(None, [values[0], 0.0, 0.0])
    if kind in ("BallJoint", "GimbalJoint"):  # body-fixed X-Y-Z
        return _transform(_euler_xyz(np.array(values[:3])))
    if kind == "UniversalJoint":
        return _transform(_rot_axis(_EX, values[0]) @ _rot_axis(_EY, values[1]))
    if kind == "FreeJoint":
        return _transform(_euler_xyz(np.array(values[:3])), values[3:6])
    if kind == "PlanarJoint":
        return _transform(_rot_axis(_EZ, values[0]), [values[1], values[2], 0.0])
    if kind == "CustomJoint":
        st = joint.element.find("SpatialTransform")
        if st is None:
            raise SubjectError(f"{what}: CustomJoint without a SpatialTransform")
        R = np.eye(3)
        p = np.zeros(3)
        for i, axis_name in enumerate(
            ("rotation1", "rotation2", "rotation3", "translation1", "translation2", "translation3")
        ):
            ta = st.find(f"TransformAxis[@name='{axis_name}']")
            if ta is None:
                continue
            axis = _floats(ta.find("axis"), f"{what} {axis_name} axis", 3)
            norm = np.linalg.norm(axis)
            if norm == 0:
                raise SubjectError(f"{what} {axis_name}: zero axis")
            axis = axis / norm
            coord_names = (ta.findtext("coordinates") or "").split()
            func = _find_function(ta)
            if func is None:
                # No function: OpenSim's default is the identity of the one coordinate.
                value = q.get(coord_names[0], 0.0) if coord_names else 0.0
            else:
                if len(coord_names) > 1:
                    raise SubjectError(
                        f"{what} {axis_name}: functions of several coordinates are not supported"
                    )
                u = q.get(coord_names[0], 0.0) if coord_names else 0.0
                value = _evaluate_function(func, u, f"{what} {axis_name}")
            if i < 3:
                # Rotations are body-fixed: each about its axis in the frame left by the
                # previous ones (Simbody FunctionBased mobilizer).
                R = R @ _rot_axis(axis, value)
            else:
                p = p + value * axis  # translations are along axes of the parent frame
        return _transform(R, p)
    if all(abs(v) < 1e-15 for v in values):
        return np.eye(4)  # any other joint type is the identity at zero coordinates
    raise SubjectError(f"{what}: unsupported joint type {kind} with nonzero default coordinates")


def read_osim(path: str | os.PathLike[str],
              pose: Mapping[str, float] | None = None) -> OsimModel:
    """Read the bodies, joints and contact spheres of an OpenSim model file.

    Parameters
    ----------
    path
        The ``.osim`` file (OpenSim 3.x or 4.x XML).
    pose
        Coordinate values (OpenSim's names and signs; rad or m) that replace their
        ``default_value`` in the pose the bodies are placed at.

    Returns
    -------
    OsimModel
        Bodies with their transforms in the ground frame (OpenSim axes) at the default
        pose, or at ``pose`` where given.

    Raises
    ------
    SubjectError
        Missing or unreadable file, XML that does not parse, no ``<Model>``, malformed
        numbers, a body without a joint or a joint to an unknown body, a ``pose``
        coordinate the model does not have or a non-finite ``pose`` value.
    """
    src = str(path)
    model = read_xml_element(path, "Model", SubjectError, "an OpenSim model file")
    bodyset = model.find("BodySet/objects")
    if bodyset is None:
        raise SubjectError(f"{src}: the model has no BodySet")
    bodies = {}
    for belem in bodyset:
        if belem.tag != "Body":
            continue
        if belem.get("name") == "ground":  # 3.x keeps ground in the BodySet
            continue
        body = _read_body(belem, src)
        bodies[body.name] = body
    if not bodies:
        raise SubjectError(f"{src}: the model has no bodies")

    joints = _read_joints_4x(model, bodies, src)
    if not joints:
        joints = _read_joints_3x(bodyset, bodies, src)
    # Coordinates are global: a patella's CustomJoint may be a function of the knee angle.
    coord_elems = model.findall("JointSet/objects/*/coordinates/Coordinate")
    coord_elems += bodyset.findall("Body/Joint/*/CoordinateSet/objects/Coordinate")
    q = _coordinate_defaults(coord_elems, src)
    for cname, value in (pose or {}).items():
        if cname not in q:
            raise SubjectError(f"{src}: pose coordinate {cname!r} is not in the model")
        if not math.isfinite(value):
            raise SubjectError(f"{src}: pose coordinate {cname!r} is {value}")
        q[cname] = float(value)

    by_child: dict[str, _Joint] = {}
    for joint in joints:
        if joint.child == "ground":
            raise SubjectError(f"{src}: joint {joint.name} has ground as its child (reversed)")
        if joint.child in by_child:
            raise SubjectError(f"{src}: body {joint.child} is the child of two joints")
        by_child[joint.child] = joint
    parent = {child: j.parent for child, j in by_child.items()}
    for name in bodies:
        if name not in by_child:
            raise SubjectError(f"{src}: body {name} has no joint")

    placed: dict[str, np.ndarray] = {"ground": np.eye(4)}

    def place(name: str, depth: int = 0) -> np.ndarray:
        if name in placed:
            return placed[name]
        if depth > len(bodies):
            raise SubjectError(f"{src}: the joints form a loop through body {name}")
        j = by_child[name]
        X_parent = place(j.parent, depth + 1)
        placed[name] = (X_parent @ j.X_parent_frame @ _mobilizer(j, q, src)
                        @ _inv(j.X_child_frame))
        return placed[name]

    for name in bodies:
        place(name)

    spheres = []
    for sph in model.findall("ContactGeometrySet/objects/ContactSphere"):
        frame = sph.findtext("socket_frame") or sph.findtext("body_name") or ""
        body = _path_name(frame)
        if body not in bodies:
            continue  # e.g. spheres on ground or on offset frames: not foot contact
        loc_elem = sph.find("location")
        loc = np.zeros(3) if loc_elem is None else _floats(loc_elem, f"{src}: sphere location", 3)
        radius = float(_floats(sph.find("radius"), f"{src}: sphere radius", 1)[0])
        spheres.append((body, loc, radius))

    coordinates = {c: (j.child, _rotational(j, c)) for j in joints for c in j.coordinates}
    ranges = {}
    for coord in coord_elems:
        r = coord.find("range")
        if r is not None:
            low, high = _floats(r, f"{src}: coordinate {coord.get('name', '')} range", 2)
            ranges[coord.get("name", "")] = (float(low), float(high))
    markers = {}
    for marker in model.findall("MarkerSet/objects/Marker"):
        frame = marker.findtext("socket_parent_frame") or marker.findtext("body") or ""
        body = _path_name(frame)
        if body not in bodies:
            continue
        loc = _floats(marker.find("location"), f"{src}: marker {marker.get('name')} location",
                      3)
        markers[marker.get("name", "")] = (body, loc)
    return OsimModel(model.get("name") or Path(src).stem, bodies, parent, placed, spheres, src,
                     coordinates, ranges, markers)


# ---------------------------------------------------------------------- folding
def composite(
    parts: Iterable[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, COM and inertia about the COM of rigidly joined bodies.

    Parameters
    ----------
    parts
        ``(mass, com, inertia, R, p)`` per body: COM (3,) and inertia (3, 3) about the COM in
        the body's axes, and the body frame's rotation ``R`` (3, 3) and origin ``p`` (3,) in
        the composite frame.

    Returns
    -------
    tuple
        Total mass, COM (3,) in the composite frame, inertia (3, 3) about that COM in
        composite axes (parallel-axis theorem).

    Raises
    ------
    SubjectError
        If the total mass is not positive.
    """
    parts = list(parts)
    total = float(sum(m for m, *_ in parts))
    if not total > 0:
        raise SubjectError("composite body has no mass")
    coms = [R @ np.asarray(c, float) + np.asarray(p, float) for _, c, _, R, p in parts]
    com = sum(m * c for (m, *_), c in zip(parts, coms, strict=True)) / total
    inertia = np.zeros((3, 3))
    for (m, _, I_body, R, _), c in zip(parts, coms, strict=True):
        d = c - com
        inertia += R @ np.asarray(I_body, float) @ R.T + m * (d @ d * np.eye(3) - np.outer(d, d))
    return total, com, 0.5 * (inertia + inertia.T)


@dataclass(frozen=True)
class _Fold:
    mass: float
    com: np.ndarray  # pygait axes, segment frame
    inertia: np.ndarray  # pygait axes


def _fold(model: OsimModel, names: list[str], origin_body: str, axes_body: str) -> _Fold:
    """Fold ``names`` into one segment with origin at ``origin_body``'s origin and the axes of
    ``axes_body`` (the pelvis), returned in pygait axes."""
    X_axes = model.pose[axes_body]
    R_axes = X_axes[:3, :3]
    origin = model.pose[origin_body][:3, 3]
    parts = []
    for name in names:
        b = model.bodies[name]
        X = model.pose[name]
        parts.append((b.mass, b.com, b.inertia, R_axes.T @ X[:3, :3],
                      R_axes.T @ (X[:3, 3] - origin)))
    m, c, inertia = composite(parts)
    R = OPENSIM_TO_PYGAIT
    return _Fold(m, R @ c, R @ inertia @ R.T)


def _point(model: OsimModel, body: str, local: np.ndarray, origin_body: str,
           axes_body: str) -> np.ndarray:
    """A point fixed in ``body`` relative to ``origin_body``'s origin, pelvis axes, pygait."""
    X = model.pose[body]
    p = X[:3, :3] @ local + X[:3, 3] - model.pose[origin_body][:3, 3]
    return OPENSIM_TO_PYGAIT @ (model.pose[axes_body][:3, :3].T @ p)


def _first(model: OsimModel, *names: str) -> str | None:
    return next((n for n in names if n in model.bodies), None)


@dataclass(frozen=True)
class _Leg:
    side: str
    thigh: _Fold
    shank: _Fold
    foot: _Fold
    hip: np.ndarray
    knee: np.ndarray
    ankle: np.ndarray
    heel: np.ndarray
    toe: np.ndarray
    bodies: frozenset


def _leg(model: OsimModel, side: str, pelvis: str) -> _Leg:
    src = model.source
    femur, tibia = f"femur_{side}", f"tibia_{side}"
    for needed in (femur, tibia):
        if needed not in model.bodies:
            raise SubjectError(f"{src}: the model has no body {needed}")
    foot_root = _first(model, f"talus_{side}", f"calcn_{side}")
    if foot_root is None:
        raise SubjectError(f"{src}: the model has no body talus_{side} or calcn_{side}")
    leg = model.descendants(femur)
    below_knee = model.descendants(tibia)
    if tibia not in leg:
        raise SubjectError(f"{src}: body {tibia} does not hang from {femur}")
    if foot_root not in below_knee:
        raise SubjectError(f"{src}: body {foot_root} does not hang from {tibia}")
    foot = model.descendants(foot_root)
    # A patella hangs from the femur in Rajagopal-type models but moves with the shank.
    patellae = [b for b in leg if b.startswith("patella") and b not in foot]
    shank = [b for b in leg if (b in below_knee and b not in foot) or b in patellae]
    thigh = [b for b in leg if b not in shank and b not in foot]

    calcn = _first(model, f"calcn_{side}") or foot_root
    toes = _first(model, f"toes_{side}")
    spheres = [(b, c, r) for b, c, r in model.spheres if b in foot]
    if spheres:
        # Lowest point of each sphere in the standing pose: centre minus radius, vertically.
        points = [_point(model, b, c, foot_root, pelvis) - np.array([0.0, 0.0, r])
                  for b, c, r in spheres]
        points.sort(key=lambda v: v[0])
        heel, toe = points[0], points[-1]
    else:
        heel = _point(model, calcn, np.zeros(3), foot_root, pelvis)
        if toes is None:
            raise SubjectError(f"{src}: no toes_{side} body and no contact spheres on the foot")
        toe = _point(model, toes, np.zeros(3), foot_root, pelvis)
    return _Leg(
        side=side,
        thigh=_fold(model, thigh, femur, pelvis),
        shank=_fold(model, shank, tibia, pelvis),
        foot=_fold(model, foot, foot_root, pelvis),
        hip=_point(model, femur, np.zeros(3), pelvis, pelvis),
        knee=_point(model, tibia, np.zeros(3), femur, pelvis),
        ankle=_point(model, foot_root, np.zeros(3), tibia, pelvis),
        heel=heel,
        toe=toe,
        bodies=frozenset(leg),
    )


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = max(float(np.linalg.norm(a)), float(np.linalg.norm(b)))
    return float(np.linalg.norm(a - b)) <= SIDE_TOLERANCE * scale + 1e-9


def _mean_sides(right: _Leg, left: _Leg, src: str) -> dict[str, object]:
    """Right and mirrored left averaged, after checking they agree within 1 %."""
    M = _MIRROR
    out: dict[str, object] = {}
    labels = {"thigh": "femur", "shank": "tibia/patella", "foot": "talus/calcn/toes"}
    for seg in ("thigh", "shank", "foot"):
        r, lf = getattr(right, seg), getattr(left, seg)
        l_com, l_inertia = M @ lf.com, M @ lf.inertia @ M
        for what, a, b in (("mass", r.mass, lf.mass), ("COM", r.com, l_com),
                           ("inertia", r.inertia, l_inertia)):
            if not _close(np.atleast_1d(a), np.atleast_1d(b)):
                raise SubjectError(
                    f"{src}: left and right {labels[seg]} ({seg}) differ by more than 1 % in {what}"
                )
        out[seg] = _Fold(0.5 * (r.mass + lf.mass), 0.5 * (r.com + l_com),
                         0.5 * (r.inertia + l_inertia))
    names = {"hip": "hip joint centre (femur origin)", "knee": "knee (tibia origin)",
             "ankle": "ankle (talus origin)", "heel": "heel (calcn)", "toe": "toe (toes)"}
    for key, label in names.items():
        a, b = getattr(right, key), M @ getattr(left, key)
        if not _close(a, b):
            raise SubjectError(f"{src}: left and right {label} differ by more than 1 %")
        out[key] = 0.5 * (a + b)
    return out


def trunk_coordinates(model: OsimModel) -> list[str]:
    """The model's trunk coordinates: those of the joints inside the HAT.

    A coordinate is a trunk coordinate when its joint moves a body that is neither on a leg
    (a femur and everything hanging from it) nor the pelvis (whose joint places the whole
    model): ``lumbar_extension`` (and ``lumbar_bending``, ``lumbar_rotation``, arm
    coordinates) in OpenSim's gait models. They are the coordinates a ``pose`` of
    :func:`subject_from_osim` may set.
    """
    legs = set()
    for side in ("r", "l"):
        if f"femur_{side}" in model.bodies:
            legs.update(model.descendants(f"femur_{side}"))
    return [c for c, (body, _) in model.coordinates.items()
            if body in model.bodies and body not in legs and body != "pelvis"]


def trunk_pose(path: str | os.PathLike[str], kinematics) -> dict[str, float]:
    """A trial's mean trunk posture: the mean of each trunk coordinate (rad or m).

    Parameters
    ----------
    path
        The trial's scaled ``.osim`` model.
    kinematics
        The trial's inverse-kinematics :class:`~pygait.data.opensim_io.Table`; columns
        named after the model's :func:`trunk_coordinates` are averaged (over the whole
        table; degrees converted when the table says ``inDegrees=yes``); a trunk
        coordinate without a column keeps its default.

    Returns
    -------
    dict
        Coordinate name -> mean value, for ``subject_from_osim(..., pose=...)``.
    """
    model = read_osim(path)
    pose = {}
    for cname in trunk_coordinates(model):
        if not kinematics.has_column(cname):
            continue
        values = np.asarray(kinematics.column(cname), dtype=float)
        if values.size == 0 or not np.all(np.isfinite(values)):
            raise SubjectError(f"{kinematics.source}: column {cname} is empty or not finite")
        mean = float(np.mean(values))
        rotational = model.coordinates[cname][1]
        pose[cname] = math.radians(mean) if rotational and kinematics.in_degrees else mean
    return pose


#: Names of a marker on the top of the head (compared in lower case without punctuation):
#: OpenSim's gait models call it ``Top.Head``.
HEAD_TOP_MARKERS = ("tophead", "headtop", "vertex", "vrtx", "head")


def standing_height(path: str | os.PathLike[str] | OsimModel) -> tuple[float, str]:
    """A subject's height from a scaled OpenSim model, and the rule that gave it.

    OpenSim models do not store a height. The rule: the height above the soles of a marker
    on the top of the head (one named as :data:`HEAD_TOP_MARKERS` say, ``Top.Head`` in
    OpenSim's gait models) at the model's default pose, the soles being the lowest of the
    heel and toe contact points that :func:`subject_from_osim` folds (the calcaneus and toes
    origins, or the lowest points of the feet's contact spheres). Without such a marker, the
    leg length (hip joint centre to sole) divided by :data:`WINTER_HIP_HEIGHT_FRACTION`, as
    :func:`subject_from_osim` estimates it.

    Parameters
    ----------
    path : path-like or OsimModel
        The model (its file, or as :func:`read_osim` read it).

    Returns
    -------
    height : float
        m.
    rule : str
        One line saying which rule gave it (for a person to read).

    Raises
    ------
    SubjectError
        As :func:`read_osim`, or a model without the leg bodies the folding needs.
    """
    model = path if isinstance(path, OsimModel) else read_osim(path)
    if "pelvis" not in model.bodies:
        raise SubjectError(f"{model.source}: the model has no body pelvis")
    leg = _leg(model, "r", "pelvis")
    sole = leg.hip[2] + leg.knee[2] + leg.ankle[2] + min(leg.heel[2], leg.toe[2])
    for name, (body, location) in model.markers.items():
        if "".join(ch for ch in name.lower() if ch.isalnum()) in HEAD_TOP_MARKERS:
            top = _point(model, body, location, "pelvis", "pelvis")[2]
            if top > 0:
                return float(top - sole), (f"marker {name} {top - sole:.3f} m above the soles "
                                           "at the model's default pose")
    leg_length = leg.hip[2] - sole  # hip joint centre to sole
    return (float(leg_length / WINTER_HIP_HEIGHT_FRACTION),
            f"no top-of-head marker: leg length {leg_length:.3f} m / "
            f"{WINTER_HIP_HEIGHT_FRACTION} (Winter's hip height per body height)")


def knee_flexion_sign(path_or_model: str | os.PathLike[str] | OsimModel, side: str = "r"
                      ) -> tuple[float | None, str]:
    """The sign of knee flexion in an OpenSim model, from its knee coordinate's range.

    OpenSim's gait models (gait2354, gait2392, gait10dof18musc) measure knee flexion as
    negative (``knee_angle_r`` in -120 to 10 deg), Rajagopal's as positive (0 to 120 deg):
    the side of zero that the range reaches further is flexion.

    Parameters
    ----------
    path_or_model : path-like or OsimModel
        The model.
    side : {"r", "l"}
        Which knee (``knee_angle_<side>``).

    Returns
    -------
    sign : float or None
        ``-1.0`` (flexion negative), ``+1.0`` (flexion positive) or ``None`` (no such
        coordinate, no range, or a range as long on both sides).
    reason : str
        One line: the range it was read from, or why there is no answer.
    """
    model = path_or_model if isinstance(path_or_model, OsimModel) else read_osim(path_or_model)
    name = f"knee_angle_{side}"
    if name not in model.coordinates:
        return None, f"the model has no coordinate {name}"
    if name not in model.ranges:
        return None, f"{name} has no range"
    low, high = model.ranges[name]
    text = f"{name} range {math.degrees(low):.0f} to {math.degrees(high):.0f} deg"
    if abs(low) > abs(high) * 1.5:
        return -1.0, f"{text}: flexion negative"
    if abs(high) > abs(low) * 1.5:
        return 1.0, f"{text}: flexion positive"
    return None, f"{text}: symmetric, says nothing"


def subject_from_osim(
    path: str | os.PathLike[str],
    name: str | None = None,
    height: float | None = None,
    pose: Mapping[str, float] | None = None,
) -> Subject:
    """Fold a scaled OpenSim model into the 7-segment sagittal :class:`Subject`.

    Parameters
    ----------
    path
        The ``.osim`` file, OpenSim 4.x (or 3.x) format, 2D or 3D.
    name
        Subject name; default the model's ``name`` attribute.
    height
        Body height in m. OpenSim models do not store it; default: the standing leg length
        (hip joint centre to sole) divided by :data:`WINTER_HIP_HEIGHT_FRACTION`.
    pose
        Trunk coordinate values (:func:`trunk_coordinates`; OpenSim's names and signs,
        rad) at which the HAT is folded, e.g. a trial's :func:`trunk_pose`; the others
        stay at their defaults.

    Returns
    -------
    Subject
        Total mass = sum of every body's mass; segments folded at the default pose (the
        trunk at ``pose``) as the module docstring describes; ``rom_deg`` =
        :data:`DEFAULT_ROM_DEG`.

    Raises
    ------
    SubjectError
        Unreadable or malformed file, a missing pelvis, femur, tibia or talus/calcaneus,
        left and right sides that differ by more than 1 %, an impossible subject, or a
        ``pose`` coordinate that is not a trunk coordinate.
    """
    model = read_osim(path, pose)
    trunk = trunk_coordinates(model)
    for cname in pose or {}:
        if cname not in trunk:
            body = model.coordinates[cname][0]
            raise SubjectError(f"{model.source}: pose coordinate {cname!r} moves {body}, "
                               "not the trunk; only trunk coordinates (inside the HAT) "
                               "can be posed")
    src = model.source
    pelvis = "pelvis"
    if pelvis not in model.bodies:
        raise SubjectError(f"{src}: the model has no body pelvis")
    right = _leg(model, "r", pelvis)
    left = _leg(model, "l", pelvis)
    if right.bodies & left.bodies:
        raise SubjectError(f"{src}: the legs share bodies {sorted(right.bodies & left.bodies)}")
    hat_bodies = [b for b in model.bodies if b not in right.bodies and b not in left.bodies]
    if pelvis not in hat_bodies:  # pragma: no cover - guarded by the leg checks
        raise SubjectError(f"{src}: the pelvis hangs from a leg")
    hat = _fold(model, hat_bodies, pelvis, pelvis)
    sides = _mean_sides(right, left, src)
    # The hip offset keeps the right side's lateral sign (y < 0) by construction.
    hip, knee, ankle = sides["hip"], sides["knee"], sides["ankle"]
    heel, toe = sides["heel"], sides["toe"]
    thigh, shank, foot = sides["thigh"], sides["shank"], sides["foot"]

    total = float(sum(b.mass for b in model.bodies.values()))
    # Make the folded masses sum exactly to the total (they differ by rounding only).
    hat_mass = total - 2.0 * (thigh.mass + shank.mass + foot.mass)
    if abs(hat_mass - hat.mass) > 1e-9 * total:  # pragma: no cover - arithmetic guard
        raise SubjectError(f"{src}: folded masses do not add up to the model's mass")

    if height is None:
        leg_length = -(knee[2] + ankle[2] + min(heel[2], toe[2]))
        height = leg_length / WINTER_HIP_HEIGHT_FRACTION

    def segment(key: str, fold: _Fold, length: float, mass: float | None = None) -> Segment:
        return Segment(key, fold.mass if mass is None else mass, fold.com, fold.inertia,
                       float(length))

    return Subject(
        mass=total,
        height=float(height),
        hat=segment("hat", hat, 2.0 * float(np.linalg.norm(hat.com)), mass=hat_mass),
        thigh=segment("thigh", thigh, np.linalg.norm(knee)),
        shank=segment("shank", shank, np.linalg.norm(ankle)),
        foot=segment("foot", foot, np.linalg.norm(toe - heel)),
        hip_offset=hip,
        knee_offset=knee,
        ankle_offset=ankle,
        heel=heel,
        toe=toe,
        rom_deg=dict(DEFAULT_ROM_DEG),
        name=name or model.name,
    )
