"""Subject -> URDF text for the 9-DOF sagittal plant.

The plant URDF has a planar base made of three joints from the ``world`` link,
``pelvis_tx`` (prismatic along x), ``pelvis_ty`` (prismatic along z, the vertical) and
``pelvis_tilt`` (revolute about -y, so that positive values match OpenSim's
``pelvis_tilt``), then the HAT and per side a thigh, shank and foot on revolute hips, knees
and ankles. Joint axes are chosen so that the joint values have clinical signs: hip
flexion, knee flexion and ankle dorsiflexion positive. Each foot carries fixed ``heel_*`` and
``toe_*`` frames, the contact points of Eqs. 2.1-2.2.

Pinocchio orders the generalised coordinates as the joints appear in the tree (depth
first), which here is :data:`pygait.core.coordinates.COORDINATES`: base, right leg, left leg.

The internal models of the MPC (SSP pendulum chain, DSP five-bar chain) are revolute-only
trees produced by :mod:`pygait.internal`; this module writes the plant.
"""

from __future__ import annotations

import math
from xml.sax.saxutils import escape

import numpy as np

from pygait.subject.anthropometry import Segment, Subject

__all__ = ["plant_urdf", "SIDES", "JOINT_AXES"]

SIDES = {"r": "right", "l": "left"}

#: Axis of each sagittal joint in the world/segment frames (x forward, y left, z up).
#: A rotation about -y turns +x towards +z: flexion for the hip (thigh forward), dorsiflexion
#: for the ankle (toes up). The knee flexes the other way (shank backward), so +y.
JOINT_AXES = {"pelvis_tilt": (0, -1, 0), "hip": (0, -1, 0), "knee": (0, 1, 0), "ankle": (0, -1, 0)}

_COLORS = {
    "hat": (0.55, 0.62, 0.75, 1.0),
    "r": (0.85, 0.45, 0.35, 1.0),
    "l": (0.35, 0.55, 0.85, 1.0),
}


def _fmt(values) -> str:
    return " ".join(f"{float(v):.12g}" for v in values)


def _inertial(seg: Segment) -> str:
    I = seg.inertia  # noqa: E741 (the inertia tensor)
    return (
        "    <inertial>\n"
        f'      <origin xyz="{_fmt(seg.com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{seg.mass:.12g}"/>\n'
        f'      <inertia ixx="{I[0, 0]:.12g}" ixy="{I[0, 1]:.12g}" ixz="{I[0, 2]:.12g}" '
        f'iyy="{I[1, 1]:.12g}" iyz="{I[1, 2]:.12g}" izz="{I[2, 2]:.12g}"/>\n'
        "    </inertial>\n"
    )


def _material(name: str, rgba) -> str:
    return f'      <material name="{name}"><color rgba="{_fmt(rgba)}"/></material>\n'


def _cylinder_between(start, end, radius: float, material: str, rgba) -> str:
    """A visual cylinder from ``start`` to ``end`` (sagittal points in the link frame)."""
    start = np.asarray(start, float)
    end = np.asarray(end, float)
    mid = 0.5 * (start + end)
    d = end - start
    length = float(np.linalg.norm(d))
    # URDF cylinders lie along their local z; pitch about y brings z onto d (d has no y part).
    pitch = math.atan2(d[0], d[2])
    return (
        "    <visual>\n"
        f'      <origin xyz="{_fmt(mid)}" rpy="0 {pitch:.12g} 0"/>\n'
        f'      <geometry><cylinder radius="{radius:.6g}" length="{length:.12g}"/></geometry>\n'
        + _material(material, rgba)
        + "    </visual>\n"
    )


def _sphere(center, radius: float, material: str, rgba) -> str:
    return (
        "    <visual>\n"
        f'      <origin xyz="{_fmt(center)}" rpy="0 0 0"/>\n'
        f'      <geometry><sphere radius="{radius:.6g}"/></geometry>\n'
        + _material(material, rgba)
        + "    </visual>\n"
    )


def _box(center, size, material: str, rgba, pitch: float = 0.0) -> str:
    return (
        "    <visual>\n"
        f'      <origin xyz="{_fmt(center)}" rpy="0 {pitch:.12g} 0"/>\n'
        f'      <geometry><box size="{_fmt(size)}"/></geometry>\n'
        + _material(material, rgba)
        + "    </visual>\n"
    )


def _link(name: str, body: str = "") -> str:
    if not body:
        return f'  <link name="{name}"/>\n'
    return f'  <link name="{name}">\n{body}  </link>\n'


def _joint(name, kind, parent, child, origin, axis=None, limits=None) -> str:
    text = f'  <joint name="{name}" type="{kind}">\n'
    text += f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
    text += f'    <origin xyz="{_fmt(origin)}" rpy="0 0 0"/>\n'
    if axis is not None:
        text += f'    <axis xyz="{_fmt(axis)}"/>\n'
    if limits is not None:
        lo, hi = limits
        text += f'    <limit lower="{lo:.12g}" upper="{hi:.12g}" effort="1000" velocity="100"/>\n'
    text += "  </joint>\n"
    return text


def plant_urdf(subject: Subject, name: str | None = None) -> str:
    """URDF text of the 9-DOF plant of ``subject``.

    Parameters
    ----------
    subject
        The walker's anthropometry.
    name
        Robot name; defaults to ``subject.name``.

    Returns
    -------
    str
        URDF XML. Loading it with ``pinocchio.buildModelFromUrdf`` gives nq = nv = 9 with
        coordinates in the order of :data:`pygait.core.coordinates.COORDINATES`.
    """
    robot = escape(name or subject.name, {'"': "&quot;"})
    rom = {k: tuple(math.radians(v) for v in lim) for k, lim in subject.rom_deg.items()}
    out = ['<?xml version="1.0"?>\n', f'<robot name="{robot}">\n',
           "  <!-- generated by pygait.urdf.plant_urdf; do not edit by hand -->\n"]
    out.append(_link("world"))
    out.append(_joint("pelvis_tx", "prismatic", "world", "base_x", (0, 0, 0), (1, 0, 0),
                      (-1000.0, 1000.0)))
    out.append(_link("base_x"))
    out.append(_joint("pelvis_ty", "prismatic", "base_x", "base_z", (0, 0, 0), (0, 0, 1),
                      (-10.0, 10.0)))
    out.append(_link("base_z"))
    out.append(_joint("pelvis_tilt", "revolute", "base_z", "hat", (0, 0, 0),
                      JOINT_AXES["pelvis_tilt"], (-math.pi, math.pi)))

    hat = subject.hat
    hip = subject.hip_offset
    hat_top = np.array([hip[0], 0.0, hat.com[2] + 0.5 * (hat.com[2] - hip[2])])
    hat_visual = _cylinder_between((hip[0], 0.0, hip[2]), hat_top, 0.12, "hat", _COLORS["hat"])
    hat_visual += _sphere(hat_top + np.array([0.0, 0.0, 0.14]), 0.11, "hat", _COLORS["hat"])
    out.append(_link("hat", _inertial(hat) + hat_visual))

    foot = subject.foot
    for side in ("r", "l"):
        mirror = np.array([1.0, 1.0 if side == "r" else -1.0, 1.0])
        color = _COLORS[side]
        mat = f"leg_{side}"
        thigh_vis = _cylinder_between((0, 0, 0), subject.knee_offset * [1, 0, 1], 0.065, mat,
                                      color)
        shank_vis = _cylinder_between((0, 0, 0), subject.ankle_offset * [1, 0, 1], 0.045, mat,
                                      color)
        sole = 0.5 * (subject.heel + subject.toe)
        foot_len = float(subject.toe[0] - subject.heel[0])
        foot_h = max(0.03, -float(sole[2]))
        foot_vis = _box((sole[0], 0.0, sole[2] + 0.5 * foot_h), (foot_len, 0.09, foot_h), mat,
                        color)
        out.append(_joint(f"hip_flexion_{side}", "revolute", "hat", f"thigh_{side}",
                          subject.hip_offset * mirror, JOINT_AXES["hip"], rom["hip"]))
        out.append(_link(f"thigh_{side}", _inertial(_mirrored(subject.thigh, mirror)) +
                         thigh_vis))
        out.append(_joint(f"knee_angle_{side}", "revolute", f"thigh_{side}", f"shank_{side}",
                          subject.knee_offset * mirror, JOINT_AXES["knee"], rom["knee"]))
        out.append(_link(f"shank_{side}", _inertial(_mirrored(subject.shank, mirror)) +
                         shank_vis))
        out.append(_joint(f"ankle_angle_{side}", "revolute", f"shank_{side}", f"foot_{side}",
                          subject.ankle_offset * mirror, JOINT_AXES["ankle"], rom["ankle"]))
        out.append(_link(f"foot_{side}", _inertial(_mirrored(foot, mirror)) + foot_vis))
        for point in ("heel", "toe"):
            out.append(_joint(f"{point}_{side}_joint", "fixed", f"foot_{side}",
                              f"{point}_{side}", getattr(subject, point) * mirror))
            out.append(_link(f"{point}_{side}"))
    out.append("</robot>\n")
    return "".join(out)


def _mirrored(seg: Segment, mirror: np.ndarray) -> Segment:
    """The segment of the left side: lateral (y) components mirrored."""
    if mirror[1] > 0:
        return seg
    R = np.diag(mirror)
    return Segment(seg.name, seg.mass, seg.com * mirror, R @ seg.inertia @ R, seg.length)
