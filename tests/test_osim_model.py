"""Tests of pygait.subject.osim_model: folding an OpenSim model into the 7-segment Subject."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from pygait.core.errors import SubjectError
from pygait.subject.anthropometry import DEFAULT_ROM_DEG
from pygait.subject.osim_model import (
    OPENSIM_TO_PYGAIT,
    _evaluate_function,
    _fmm_spline,
    composite,
    read_osim,
    subject_from_osim,
    trunk_coordinates,
    trunk_pose,
)

TRIAL = "gait10dof18musc-subject01"


@pytest.fixture(scope="module")
def osim(shared_data: Path) -> Path:
    return shared_data / TRIAL / "subject01.osim"


def _os(v) -> np.ndarray:
    """OpenSim (x fwd, y up, z right) -> pygait (x fwd, y left, z up)."""
    return OPENSIM_TO_PYGAIT @ np.asarray(v, dtype=float)


def _rot(axis: str, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


# ---------------------------------------------------------------------- subject01
def test_subject01_total_mass(osim: Path) -> None:
    s = subject_from_osim(osim)
    masses = [float(m) for m in re.findall(r"<mass>([^<]*)</mass>", osim.read_text())]
    assert len(masses) == 12
    assert s.mass == pytest.approx(sum(masses), rel=1e-9)
    assert s.mass == pytest.approx(72.6, rel=1e-9)
    assert s.hat.mass + 2 * (s.thigh.mass + s.shank.mass + s.foot.mass) == pytest.approx(
        72.6, rel=1e-12
    )
    assert s.rom_deg == DEFAULT_ROM_DEG
    assert s.name == "walk_subject01"


def test_subject01_hat_is_pelvis_plus_torso(osim: Path) -> None:
    s = subject_from_osim(osim, name="s01", height=1.8034)
    m_pelvis, m_torso = 11.3751712907406, 33.068454565047901
    assert s.hat.mass == pytest.approx(m_pelvis + m_torso, rel=1e-12)
    assert s.name == "s01" and s.height == 1.8034
    # Hand computation in OpenSim axes: torso origin at the back joint (pelvis frame).
    c_p = np.array([-0.0724378, 0.0, 0.0])
    c_t = np.array([-0.103175, 0.0835033, 0.0]) + np.array([-0.0323916, 0.34551, 0.0])
    com = (m_pelvis * c_p + m_torso * c_t) / (m_pelvis + m_torso)
    np.testing.assert_allclose(s.hat.com, _os(com), atol=1e-9)
    # Sagittal inertia (pygait y = OpenSim z): Izz of both plus the parallel-axis terms.
    izz = 0.0587075 + 1.61178
    for m, c in ((m_pelvis, c_p), (m_torso, c_t)):
        izz += m * ((c[0] - com[0]) ** 2 + (c[1] - com[1]) ** 2)
    assert s.hat.sagittal_inertia == pytest.approx(izz, rel=1e-9)
    assert s.hat.length == pytest.approx(2 * np.linalg.norm(com), rel=1e-12)


def test_subject01_hat_folded_at_a_trunk_pose(osim: Path, shared_data: Path) -> None:
    """The torso turns about the back joint by the lumbar angle (OpenSim z: positive =
    extension), the legs do not move, and the trial's mean lumbar angle is what
    ``trunk_pose`` gives."""
    from pygait.data import Trial

    assert trunk_coordinates(read_osim(osim)) == ["lumbar_extension"]
    trial = Trial.load(shared_data / TRIAL)
    pose = trunk_pose(osim, trial.kinematics_table)
    lumbar = np.mean(trial.kinematics_table.column("lumbar_extension"))
    assert lumbar == pytest.approx(-20.82, abs=0.01)  # subject01 walks flexed forward
    assert pose == {"lumbar_extension": pytest.approx(math.radians(lumbar), rel=1e-12)}
    theta = pose["lumbar_extension"]
    default, posed = subject_from_osim(osim), subject_from_osim(osim, pose=pose)
    m_pelvis, m_torso = 11.3751712907406, 33.068454565047901
    c_p = np.array([-0.0724378, 0.0, 0.0])
    c_t = np.array([-0.103175, 0.0835033, 0.0]) + _rot("z", theta) @ np.array(
        [-0.0323916, 0.34551, 0.0])
    com = (m_pelvis * c_p + m_torso * c_t) / (m_pelvis + m_torso)
    np.testing.assert_allclose(posed.hat.com, _os(com), atol=1e-9)
    assert posed.hat.com[0] - default.hat.com[0] == pytest.approx(0.0929, abs=5e-4)
    assert posed.hat.mass == default.hat.mass
    for name in ("thigh", "shank", "foot"):
        a, b = getattr(posed, name), getattr(default, name)
        assert a.mass == b.mass and a.length == b.length
        np.testing.assert_array_equal(a.com, b.com)
        np.testing.assert_array_equal(a.inertia, b.inertia)
    for name in ("hip_offset", "knee_offset", "ankle_offset", "heel", "toe"):
        np.testing.assert_array_equal(getattr(posed, name), getattr(default, name))
    # the default angle is the default fold, exactly
    zero = subject_from_osim(osim, pose={"lumbar_extension": 0.0})
    np.testing.assert_array_equal(zero.hat.com, default.hat.com)


def test_trunk_pose_rejects_non_trunk_coordinates(osim: Path) -> None:
    with pytest.raises(SubjectError, match="'knee_angle_r' moves tibia_r, not the trunk"):
        subject_from_osim(osim, pose={"knee_angle_r": 0.1})
    with pytest.raises(SubjectError, match="'pelvis_tilt' moves pelvis"):
        subject_from_osim(osim, pose={"pelvis_tilt": 0.1})
    with pytest.raises(SubjectError, match="'nosuch' is not in the model"):
        subject_from_osim(osim, pose={"nosuch": 0.1})
    with pytest.raises(SubjectError, match="'lumbar_extension' is nan"):
        subject_from_osim(osim, pose={"lumbar_extension": float("nan")})


def test_subject01_segments_and_offsets(osim: Path) -> None:
    s = subject_from_osim(osim)
    assert s.thigh.mass == pytest.approx(8.9840382307628808, rel=1e-12)
    assert s.shank.mass == pytest.approx(3.5810008966987099, rel=1e-12)
    assert s.foot.mass == pytest.approx(0.0965880214888392 + 1.20735026861049 + 0.209209654544826)
    # Right hip: OpenSim (-0.0724, -0.0677, +0.0856) -> pygait y = -0.0856 (right).
    np.testing.assert_allclose(s.hip_offset, [-0.0724378, -0.0855524, -0.0677247], atol=1e-9)
    # Knee: SimmSpline(q=0) * 1.14724, ~0.395 * 1.14724.
    assert np.linalg.norm(s.knee_offset) == pytest.approx(0.395 * 1.14724, rel=3e-3)
    assert s.knee_offset[1] == 0.0
    assert s.thigh.length == pytest.approx(np.linalg.norm(s.knee_offset))
    np.testing.assert_allclose(s.ankle_offset, [0.0, 0.0, -0.425065], atol=1e-12)
    # Heel = calcn origin in the talus frame; toe = toes origin (MTP, metatarsal heads).
    np.testing.assert_allclose(s.heel, _os([-0.0543288, -0.0467315, 0.00882272]), atol=1e-9)
    np.testing.assert_allclose(
        s.toe, _os([-0.0543288 + 0.183642, -0.0467315 - 0.00205416, 0.00882272 + 0.00110925]),
        atol=1e-9,
    )
    assert s.foot.length == pytest.approx(np.linalg.norm(s.toe - s.heel))
    # Standing sole near the model's default pelvis height (pelvis_ty = 1.015 m).
    sole = s.hip_offset[2] + s.knee_offset[2] + s.ankle_offset[2] + s.heel[2]
    assert -1.05 < sole < -0.95
    # Default height from the leg length / 0.530.
    assert s.height == pytest.approx(s.leg_length / 0.530, rel=0.01)


def test_knee_spline_matches_opensim_simmspline() -> None:
    # A cubic is reproduced exactly by the FMM end conditions (not by a natural spline).
    x = np.array([-2.0, -1.1, -0.3, 0.4, 1.0, 2.5])
    f = lambda u: 0.3 - 0.2 * u + 0.05 * u**2 - 0.07 * u**3  # noqa: E731
    spline = _fmm_spline(x, f(x))
    for u in (-1.7, -0.2, 0.0, 0.33, 2.2):
        assert spline(u) == pytest.approx(f(u), abs=1e-12)


def test_functions() -> None:
    import xml.etree.ElementTree as ET

    def ev(xml: str, u: float) -> float:
        return _evaluate_function(ET.fromstring(xml), u, "test")

    assert ev("<Constant><value>0.3</value></Constant>", 5.0) == 0.3
    assert ev("<LinearFunction><coefficients>2 1</coefficients></LinearFunction>", 3.0) == 7.0
    # Highest power first, as Simbody's Function::Polynomial.
    assert ev("<PolynomialFunction><coefficients>1 0 2</coefficients></PolynomialFunction>",
              3.0) == 11.0
    assert ev("<MultiplierFunction><function><Constant><value>2</value></Constant></function>"
              "<scale>1.5</scale></MultiplierFunction>", 0.0) == 3.0
    assert ev("<PiecewiseLinearFunction><x>0 1</x><y>0 2</y></PiecewiseLinearFunction>",
              0.25) == 0.5
    assert ev("<NaturalCubicSpline><x>0 1 2</x><y>0 1 2</y></NaturalCubicSpline>",
              0.5) == pytest.approx(0.5)
    with pytest.raises(SubjectError, match="Sine"):
        ev("<Sine><amplitude>1</amplitude></Sine>", 0.0)


def test_composite_two_bodies_by_hand() -> None:
    inertia_body = np.diag([1.0, 2.0, 3.0])
    m, com, inertia = composite([
        (2.0, [1.0, 0.0, 0.0], inertia_body, np.eye(3), [0.0, 0.0, 0.0]),
        (1.0, [1.0, 0.0, 0.0], inertia_body, _rot("z", math.pi / 2), [0.0, 1.0, 0.0]),
    ])
    assert m == 3.0
    np.testing.assert_allclose(com, [2 / 3, 2 / 3, 0.0], atol=1e-15)
    expected = np.array([[17 / 3, 4 / 3, 0.0], [4 / 3, 11 / 3, 0.0], [0.0, 0.0, 28 / 3]])
    np.testing.assert_allclose(inertia, expected, atol=1e-12)


# ---------------------------------------------------------------------- synthetic 3D model
def _fn(spec, v4: bool) -> str:
    kind = spec[0]
    if kind == "const":
        body = f"<value>{spec[1]}</value>"
        tag = "Constant"
    elif kind == "linear":
        body, tag = f"<coefficients>{spec[1]} {spec[2]}</coefficients>", "LinearFunction"
    elif kind == "poly":
        body = "<coefficients>" + " ".join(map(str, spec[1])) + "</coefficients>"
        tag = "PolynomialFunction"
    elif kind == "simm":
        body = ("<x>" + " ".join(map(str, spec[1])) + "</x><y>"
                + " ".join(map(str, spec[2])) + "</y>")
        tag = "SimmSpline"
    elif kind == "mult":
        body = f"<function>{_fn(spec[2], False)}</function><scale>{spec[1]}</scale>"
        tag = "MultiplierFunction"
    else:  # pragma: no cover
        raise ValueError(kind)
    return f"<{tag}>{body}</{tag}>"


def _vec(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def _coords(coords, v4: bool) -> str:
    items = "".join(
        f'<Coordinate name="{n}"><default_value>{d}</default_value>'
        f"<range>-2 2</range></Coordinate>"
        for n, d in coords
    )
    return f"<coordinates>{items}</coordinates>" if v4 else (
        f"<CoordinateSet><objects>{items}</objects></CoordinateSet>"
    )


def _spatial(axes, v4: bool) -> str:
    if not axes:
        return ""
    out = []
    for name, coord, axis, fn in axes:
        f = _fn(fn, v4)
        if v4:
            f = f.replace(">", ' name="function">', 1)
        else:
            f = f"<function>{f}</function>"
        out.append(f'<TransformAxis name="{name}"><coordinates>{coord}</coordinates>'
                   f"<axis>{_vec(axis)}</axis>{f}</TransformAxis>")
    return "<SpatialTransform>" + "".join(out) + "</SpatialTransform>"


Z3 = (0.0, 0.0, 0.0)


def _model_spec(left_femur_mass: float = 8.0, spheres: bool = False):
    """Bodies and joints of a small 3D full-body model (OpenSim axes)."""
    bodies = [  # name, mass, com, inertia diagonal
        ("pelvis", 10.0, (-0.07, 0.0, 0.0), (0.1, 0.09, 0.06)),
        ("torso", 25.0, (0.0, 0.3, 0.0), (1.0, 0.5, 1.0)),
        ("head", 5.0, (0.0, 0.1, 0.0), (0.03, 0.02, 0.03)),
    ]
    joints = [  # type, name, parent, child, parent (t, o), child (t, o), coords, spatial
        ("FreeJoint", "ground_pelvis", "ground", "pelvis", (Z3, Z3), (Z3, Z3),
         [("pelvis_tilt", 0), ("pelvis_list", 0), ("pelvis_rotation", 0), ("pelvis_tx", 0),
          ("pelvis_ty", 0.95), ("pelvis_tz", 0)], None),
        ("CustomJoint", "back", "pelvis", "torso", ((-0.1, 0.08, 0.0), Z3), (Z3, Z3),
         [("lumbar_extension", 0)],
         [("rotation1", "lumbar_extension", (0, 0, 1), ("linear", 1, 0)),
          ("rotation2", "", (1, 0, 0), ("const", 0)),
          ("rotation3", "", (0, 1, 0), ("const", 0))]),
        ("WeldJoint", "neck", "torso", "head", ((0.0, 0.5, 0.0), Z3), (Z3, Z3), [], None),
    ]
    for side, sgn in (("r", 1.0), ("l", -1.0)):
        s = side
        bodies += [
            (f"humerus_{s}", 2.0, Z3, (0.01, 0.002, 0.01)),
            (f"ulna_{s}", 0.6, Z3, (0.003, 0.001, 0.003)),
            (f"radius_{s}", 0.6, Z3, (0.003, 0.001, 0.003)),
            (f"hand_{s}", 0.5, Z3, (0.001, 0.0005, 0.001)),
            (f"femur_{s}", 8.0 if s == "r" else left_femur_mass, (0.0, -0.17, 0.0),
             (0.15, 0.04, 0.15)),
            (f"patella_{s}", 0.1, (0.01, 0.0, 0.0), (1e-5, 1e-5, 1e-5)),
            (f"tibia_{s}", 3.5, (0.0, -0.18, 0.0), (0.05, 0.005, 0.05)),
            (f"talus_{s}", 0.1, Z3, (0.001, 0.001, 0.001)),
            (f"calcn_{s}", 1.2, (0.1, 0.03, 0.0), (0.0014, 0.004, 0.004)),
            (f"toes_{s}", 0.2, (0.03, 0.0, 0.0), (0.0001, 0.0002, 0.0001)),
        ]
        knee = f"knee_angle_{s}"
        # Cubic through the knots: the SimmSpline (FMM) reproduces it exactly, -0.40 at 0.
        kx = [-1.0, -0.5, 0.3, 1.0, 2.0]
        ky = [-0.4 + 0.02 * x + 0.01 * x**3 for x in kx]
        joints += [
            ("CustomJoint", f"acromial_{s}", "torso", f"humerus_{s}",
             ((0.0, 0.4, sgn * 0.17), (sgn * 0.3, 0.0, 0.0)), (Z3, Z3),
             [(f"arm_flex_{s}", 0), (f"arm_add_{s}", 0), (f"arm_rot_{s}", 0)],
             [("rotation1", f"arm_flex_{s}", (0, 0, 1), ("linear", 1, 0)),
              ("rotation2", f"arm_add_{s}", (1, 0, 0), ("linear", 1, 0)),
              ("rotation3", f"arm_rot_{s}", (0, 1, 0), ("linear", 1, 0))]),
            ("PinJoint", f"elbow_{s}", f"humerus_{s}", f"ulna_{s}", ((0.0, -0.3, 0.0), Z3),
             (Z3, Z3), [(f"elbow_flex_{s}", 0)], None),
            ("WeldJoint", f"radioulnar_{s}", f"ulna_{s}", f"radius_{s}", (Z3, Z3), (Z3, Z3),
             [], None),
            ("WeldJoint", f"radius_hand_{s}", f"radius_{s}", f"hand_{s}",
             ((0.0, -0.25, 0.0), Z3), (Z3, Z3), [], None),
            ("PinJoint", f"hip_{s}", "pelvis", f"femur_{s}", ((-0.07, -0.07, sgn * 0.085), Z3),
             (Z3, Z3), [(f"hip_flexion_{s}", 0)], None),
            ("CustomJoint", f"patellofemoral_{s}", f"femur_{s}", f"patella_{s}", (Z3, Z3),
             (Z3, Z3), [],
             [("translation1", knee, (1, 0, 0), ("linear", 0.01, 0.05)),
              ("translation2", knee, (0, 1, 0), ("simm", kx, ky)),
              ("translation3", "", (0, 0, 1), ("const", 0))]),
            ("CustomJoint", f"knee_{s}", f"femur_{s}", f"tibia_{s}", ((0.0, -0.02, 0.0), Z3),
             (Z3, Z3), [(knee, 0)],
             [("rotation1", knee, (0, 0, 1), ("linear", 1, 0)),
              ("translation1", knee, (1, 0, 0), ("poly", [0.01, -0.002])),
              ("translation2", knee, (0, 1, 0), ("mult", 1.1, ("const", -0.4)))]),
            ("PinJoint", f"ankle_{s}", f"tibia_{s}", f"talus_{s}", ((0.0, -0.43, 0.0), Z3),
             (Z3, Z3), [(f"ankle_angle_{s}", 0)], None),
            ("WeldJoint", f"subtalar_{s}", f"talus_{s}", f"calcn_{s}",
             ((-0.05, -0.04, sgn * 0.01), Z3), (Z3, Z3), [], None),
            ("PinJoint", f"mtp_{s}", f"calcn_{s}", f"toes_{s}",
             ((0.18, -0.002, sgn * 0.001), Z3), (Z3, Z3), [(f"mtp_angle_{s}", 0)], None),
        ]
    sph = []
    if spheres:
        for s, sgn in (("r", 1.0), ("l", -1.0)):
            sph += [(f"heel_{s}", f"calcn_{s}", (0.0, 0.01, sgn * 0.005), 0.02),
                    (f"front_{s}", f"toes_{s}", (0.02, 0.0, 0.0), 0.015),
                    (f"mid_{s}", f"calcn_{s}", (0.1, 0.0, 0.0), 0.02)]
    return bodies, joints, sph


def _write_model(path: Path, version: int = 4, **kw) -> Path:
    bodies, joints, spheres = _model_spec(**kw)
    v4 = version == 4
    joint_of = {j[3]: j for j in joints}

    def joint_xml(j) -> str:
        kind, name, parent, child, (pt, po), (ct, co), coords, spatial = j
        if v4:
            ppath = "/ground" if parent == "ground" else f"/bodyset/{parent}"
            frames = (
                f'<frames><PhysicalOffsetFrame name="{parent}_offset">'
                f"<socket_parent>{ppath}</socket_parent><translation>{_vec(pt)}</translation>"
                f"<orientation>{_vec(po)}</orientation></PhysicalOffsetFrame>"
                f'<PhysicalOffsetFrame name="{child}_offset">'
                f"<socket_parent>/bodyset/{child}</socket_parent>"
                f"<translation>{_vec(ct)}</translation><orientation>{_vec(co)}</orientation>"
                f"</PhysicalOffsetFrame></frames>"
            )
            return (f'<{kind} name="{name}"><socket_parent_frame>{parent}_offset'
                    f"</socket_parent_frame><socket_child_frame>{child}_offset"
                    f"</socket_child_frame>{_coords(coords, True)}{frames}"
                    f"{_spatial(spatial, True)}</{kind}>")
        return (f'<{kind} name="{name}"><parent_body>{parent}</parent_body>'
                f"<location_in_parent>{_vec(pt)}</location_in_parent>"
                f"<orientation_in_parent>{_vec(po)}</orientation_in_parent>"
                f"<location>{_vec(ct)}</location><orientation>{_vec(co)}</orientation>"
                f"{_coords(coords, False)}{_spatial(spatial, False)}</{kind}>")

    body_xml = []
    if not v4:
        body_xml.append('<Body name="ground"><mass>0</mass><Joint /></Body>')
    for name, m, c, diag in bodies:
        if v4:
            inertia = f"<inertia>{_vec(diag)} 0 0 0</inertia>"
        else:
            inertia = "".join(f"<inertia_{k}>{v!r}</inertia_{k}>"
                              for k, v in zip(("xx", "yy", "zz"), diag, strict=True))
            inertia += "<inertia_xy>0</inertia_xy><inertia_xz>0</inertia_xz>"
            inertia += "<inertia_yz>0</inertia_yz>"
        joint = "" if v4 else f"<Joint>{joint_xml(joint_of[name])}</Joint>"
        body_xml.append(f'<Body name="{name}"><mass>{m!r}</mass>'
                        f"<mass_center>{_vec(c)}</mass_center>{inertia}{joint}</Body>")
    jointset = ""
    if v4:
        jointset = ('<JointSet name="jointset"><objects>'
                    + "".join(joint_xml(j) for j in joints) + "</objects></JointSet>")
    contact = "".join(
        f'<ContactSphere name="{n}">'
        + (f"<socket_frame>/bodyset/{b}</socket_frame>" if v4 else f"<body_name>{b}</body_name>")
        + f"<location>{_vec(c)}</location><radius>{r}</radius></ContactSphere>"
        for n, b, c, r in spheres
    )
    xml = (f'<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="{version}0000">'
           f'<Model name="synthetic3d"><BodySet name="bodyset"><objects>{"".join(body_xml)}'
           f"</objects></BodySet>{jointset}<ContactGeometrySet><objects>{contact}</objects>"
           f"</ContactGeometrySet></Model></OpenSimDocument>\n")
    path.write_text(xml)
    return path


def _body_masses(**kw) -> dict[str, float]:
    return {name: m for name, m, _, _ in _model_spec(**kw)[0]}


def test_synthetic_3d_folding(tmp_path: Path) -> None:
    s = subject_from_osim(_write_model(tmp_path / "m.osim"))
    m = _body_masses()
    assert s.mass == pytest.approx(sum(m.values()), rel=1e-12)
    arm = sum(m[f"{b}_r"] for b in ("humerus", "ulna", "radius", "hand"))
    assert s.hat.mass == pytest.approx(m["pelvis"] + m["torso"] + m["head"] + 2 * arm)
    assert s.thigh.mass == pytest.approx(m["femur_r"])
    assert s.shank.mass == pytest.approx(m["tibia_r"] + m["patella_r"])
    assert s.foot.mass == pytest.approx(m["talus_r"] + m["calcn_r"] + m["toes_r"])

    # HAT COM by hand (OpenSim axes, pelvis frame). The arms hang from a frame rotated
    # about x by +-0.3 rad, so their distal bodies swing laterally.
    torso = np.array([-0.1, 0.08, 0.0])
    pts = [(m["pelvis"], np.array([-0.07, 0.0, 0.0])), (m["torso"], torso + [0.0, 0.3, 0.0]),
           (m["head"], torso + [0.0, 0.6, 0.0])]
    for sgn in (1.0, -1.0):
        R = _rot("x", sgn * 0.3)
        shoulder = torso + [0.0, 0.4, sgn * 0.17]
        elbow = shoulder + R @ [0.0, -0.3, 0.0]
        pts += [(2.0, shoulder), (0.6, elbow), (0.6, elbow), (0.5, elbow + R @ [0.0, -0.25, 0.0])]
    com = sum(w * p for w, p in pts) / sum(w for w, _ in pts)
    np.testing.assert_allclose(s.hat.com, _os(com), atol=1e-12)

    # Knee: offset frame (0, -0.02, 0) + poly(0) = -0.002 in x + 1.1 * -0.4 in y.
    np.testing.assert_allclose(s.knee_offset, _os([-0.002, -0.46, 0.0]), atol=1e-12)
    # Patella at (0.05, SimmSpline(0) = -0.40, 0) in the femur: in the tibia frame
    # (0.052, 0.06, 0), its COM 1 cm further forward.
    patella_com = np.array([0.062, 0.06, 0.0])
    shank_com = (3.5 * np.array([0.0, -0.18, 0.0]) + 0.1 * patella_com) / 3.6
    np.testing.assert_allclose(s.shank.com, _os(shank_com), atol=1e-12)
    np.testing.assert_allclose(s.hip_offset, _os([-0.07, -0.07, 0.085]), atol=1e-12)
    assert s.hip_offset[1] < 0  # right hip
    np.testing.assert_allclose(s.ankle_offset, _os([0.0, -0.43, 0.0]), atol=1e-12)
    np.testing.assert_allclose(s.heel, _os([-0.05, -0.04, 0.01]), atol=1e-12)
    np.testing.assert_allclose(s.toe, _os([0.13, -0.042, 0.011]), atol=1e-12)


def test_synthetic_3x_format_matches_4x(tmp_path: Path) -> None:
    s4 = subject_from_osim(_write_model(tmp_path / "m4.osim", version=4))
    s3 = subject_from_osim(_write_model(tmp_path / "m3.osim", version=3))
    assert s3.mass == pytest.approx(s4.mass, rel=1e-12)
    for key in ("hip_offset", "knee_offset", "ankle_offset", "heel", "toe"):
        np.testing.assert_allclose(getattr(s3, key), getattr(s4, key), atol=1e-12)
    for key, seg in s4.segments().items():
        other = s3.segments()[key]
        assert other.mass == pytest.approx(seg.mass, rel=1e-12)
        np.testing.assert_allclose(other.com, seg.com, atol=1e-12)
        np.testing.assert_allclose(other.inertia, seg.inertia, atol=1e-12)


def test_contact_spheres_set_heel_and_toe(tmp_path: Path) -> None:
    s = subject_from_osim(_write_model(tmp_path / "m.osim", spheres=True))
    # Lowest points of the rearmost (calcn) and frontmost (toes) spheres, talus frame.
    heel = _os(np.array([-0.05, -0.04, 0.01]) + [0.0, 0.01, 0.005]) - [0.0, 0.0, 0.02]
    toe = _os(np.array([-0.05 + 0.18 + 0.02, -0.042, 0.011])) - [0.0, 0.0, 0.015]
    np.testing.assert_allclose(s.heel, heel, atol=1e-12)
    np.testing.assert_allclose(s.toe, toe, atol=1e-12)


# ---------------------------------------------------------------------- bad inputs
def test_asymmetric_sides_raise(tmp_path: Path) -> None:
    with pytest.raises(SubjectError, match="femur"):
        subject_from_osim(_write_model(tmp_path / "m.osim", left_femur_mass=8.2))


def test_bad_inputs(tmp_path: Path) -> None:
    with pytest.raises(SubjectError, match="not found"):
        subject_from_osim(tmp_path / "missing.osim")
    bad = tmp_path / "bad.osim"
    bad.write_text("<OpenSimDocument><Model>")
    with pytest.raises(SubjectError, match="not valid XML"):
        subject_from_osim(bad)
    bad.write_text("<html><body/></html>")
    with pytest.raises(SubjectError, match="no <Model>"):
        subject_from_osim(bad)

    good = _write_model(tmp_path / "m.osim").read_text()

    # A model whose leg bodies carry other names lacks the bodies the folding needs.
    for old, new, missing in (("femur_r", "thighbone_r", "femur_r"),
                              ("tibia_r", "shinbone_r", "tibia_r"),
                              ("talus_r", "astragalus_r", None)):
        text = good.replace(old, new)
        if missing is None:
            text = text.replace("calcn_r", "heelbone_r")
            missing = "talus_r or calcn_r"
        p = tmp_path / f"renamed_{old}.osim"
        p.write_text(text)
        with pytest.raises(SubjectError, match=f"no body {missing}"):
            subject_from_osim(p)
    # A dangling joint reference names the frame.
    bad.write_text(re.sub(r'<Body name="tibia_r">.*?</Body>', "", good))
    with pytest.raises(SubjectError, match="tibia_r"):
        subject_from_osim(bad)
    bad.write_text(good.replace("<mass>3.5</mass>", "<mass>heavy</mass>", 1))
    with pytest.raises(SubjectError, match="tibia_r mass"):
        subject_from_osim(bad)


def test_walks_can_fold_the_trunk_at_the_trials_posture(shared_data: Path) -> None:
    """``pygait walk --trunk trial`` (``WalkSpec.trunk``, ``prepare``) folds subject01's HAT
    at the trial's mean lumbar angle, the default ``"model"`` at the model's default; the
    plan's references follow the model's COM. Bad values are input errors."""
    from pygait.core.errors import InputError
    from pygait.data import Trial
    from pygait.studies.walk import WalkSpec, prepare
    from pygait.subject.from_trial import subject_from_trial

    trial = str(shared_data / TRIAL)
    assert WalkSpec("w", trial=trial).trunk == "model"
    walking, default = prepare(trial, trunk="trial"), prepare(trial)
    shift = walking.subject.hat.com[0] - default.subject.hat.com[0]
    assert shift == pytest.approx(0.0929, abs=5e-4)
    np.testing.assert_array_equal(default.subject.hat.com,
                                  subject_from_trial(Trial.load(trial)).hat.com)
    assert walking.plan.step(0).com_velocity != default.plan.step(0).com_velocity
    with pytest.raises(InputError, match="--trunk must be one of model, trial"):
        prepare(trial, trunk="upright")
    with pytest.raises(InputError, match="--trunk trial needs --trial"):
        prepare(None, trunk="trial")
    with pytest.raises(ValueError, match="trunk must be one of"):
        subject_from_trial(Trial.load(trial), trunk="upright")
