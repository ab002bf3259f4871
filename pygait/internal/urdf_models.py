"""URDF text of the MPC internal models (Ch. 4), generated from the same :class:`Subject`.

Both are planar, fixed-base trees rooted at a ``world`` link (the ground) whose origin is a
toe point on the ground, with every axis along +-y, so the symbolic backend (adam) and
Pinocchio both read them. Lateral (y) offsets of the subject are dropped: they do not enter
sagittal dynamics.

Single support (Sec. 4.2, :func:`ssp_urdf`)
    ``stance_toe`` (world -> ``stance_foot``, axis +y: positive lifts the heel, about the
    stance toe at the origin) -> ``stance_ankle`` (``stance_foot`` -> ``stance_leg``, +y) ->
    ``swing_hip`` (axis -y, at the hip) -> ``swing_knee`` (+y) -> ``swing_ankle`` (-y).
    ``stance_leg`` is one rigid body: stance thigh and shank with the knee straight, plus
    the HAT as a point mass at the hip (zero rotational inertia: the HAT is held upright by
    the PD loop, so in the model it only translates with the hip; attached rigidly to the
    stance leg it cannot rotate independently, and with zero inertia its rotation stores no
    energy). The dissertation's tree starts at a stance ankle pinned over a flat foot
    (Eqs. 4.1, 4.11); this one rolls the foot over its toe, so that the MPC can lift the
    heel and push off before heel strike as the plant does (docs/internal_models.md).
    Frames: ``hip_point``, ``stance_heel``, ``swing_heel``, ``swing_toe`` (and every link).

Double support (Sec. 4.3, :func:`dsp_urdf`)
    The open chain from the trailing toe to the leading foot: ``trail_toe`` (world ->
    ``trail_foot``, +y: positive lifts the heel) -> ``trail_ankle`` (``trail_foot`` ->
    ``trail_shank``, +y) -> ``trail_knee`` (``trail_shank`` -> ``trail_thigh``, -y, at the
    knee) -> ``hip`` (``trail_thigh`` -> ``lead_thigh``, -y, at the hip; the HAT point mass
    sits on ``trail_thigh`` at the hip) -> ``lead_knee`` (+y) -> ``lead_ankle_joint``
    (``lead_shank`` -> ``lead_foot``, -y, the plant's ankle axis). Frames
    ``trail_ankle_point``, ``trail_heel``, ``hip_point``, ``lead_ankle``, ``lead_heel``,
    ``lead_toe``. The dissertation pins both ankles over flat feet and closes the loop at
    the leading ankle; here the trailing foot rolls over its toe and the leading foot is
    free, on the plant's contact law (:mod:`pygait.internal.dsp_contact`).

Axis choices make every coordinate a plant joint angle with its clinical sign (see
:mod:`pygait.internal.state_maps`): a shank -> thigh joint about -y is the knee angle, a
foot -> shank joint about +y is the ankle angle, and so on.
"""

from __future__ import annotations

from xml.sax.saxutils import escape

import numpy as np

from pygait.subject.anthropometry import Subject

__all__ = ["ssp_urdf", "dsp_urdf", "SSP_JOINTS", "DSP_JOINTS", "composite_inertia",
           "sagittal"]

#: Moving joints of the SSP tree, in q order.
SSP_JOINTS = ("stance_toe", "stance_ankle", "swing_hip", "swing_knee", "swing_ankle")
#: Moving joints of the DSP tree, in q order.
DSP_JOINTS = ("trail_toe", "trail_ankle", "trail_knee", "hip", "lead_knee",
              "lead_ankle_joint")

_WIDE = np.pi  # joint limits of the trees; the ROM law lives in the passive moments


def sagittal(vec) -> np.ndarray:
    """``vec`` with its lateral (y) component dropped."""
    out = np.array(vec, dtype=float)
    out[1] = 0.0
    return out


def composite_inertia(parts: list[tuple[float, np.ndarray, np.ndarray]]
                      ) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, COM and inertia about that COM of rigidly joined parts.

    Parameters
    ----------
    parts
        ``(mass, com, inertia about own com)`` per part, all in one frame.
    """
    mass = sum(m for m, _, _ in parts)
    com = sum(m * np.asarray(c, float) for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, I in parts:  # noqa: E741
        d = np.asarray(c, float) - com
        inertia += I + m * (d @ d * np.eye(3) - np.outer(d, d))  # parallel axis theorem
    return mass, com, inertia


def _fmt(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in values)


def _inertial(mass: float, com, inertia) -> str:
    I = np.asarray(inertia, float)  # noqa: E741
    return (
        "    <inertial>\n"
        f'      <origin xyz="{_fmt(com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{mass:.17g}"/>\n'
        f'      <inertia ixx="{I[0, 0]:.17g}" ixy="{I[0, 1]:.17g}" ixz="{I[0, 2]:.17g}" '
        f'iyy="{I[1, 1]:.17g}" iyz="{I[1, 2]:.17g}" izz="{I[2, 2]:.17g}"/>\n'
        "    </inertial>\n"
    )


def _link(name: str, inertial: tuple | None = None) -> str:
    if inertial is None:
        return f'  <link name="{name}"/>\n'
    return f'  <link name="{name}">\n{_inertial(*inertial)}  </link>\n'


def _joint(name: str, kind: str, parent: str, child: str, origin, axis=None) -> str:
    # adam needs an explicit <origin> on every joint, fixed ones included.
    text = (f'  <joint name="{name}" type="{kind}">\n'
            f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
            f'    <origin xyz="{_fmt(origin)}" rpy="0 0 0"/>\n')
    if axis is not None:
        text += f'    <axis xyz="{_fmt(axis)}"/>\n'
        text += (f'    <limit lower="{-_WIDE:.17g}" upper="{_WIDE:.17g}" effort="1000" '
                 'velocity="100"/>\n')
    return text + "  </joint>\n"


def _frame(name: str, parent: str, origin) -> str:
    return _joint(f"{name}_frame", "fixed", parent, name, origin) + _link(name)


def _segment(subject: Subject, key: str, origin=None) -> tuple:
    """(mass, com, inertia) of a segment, its COM seen from ``origin`` (segment frame)."""
    seg = getattr(subject, key)
    shift = np.zeros(3) if origin is None else sagittal(origin)
    return seg.mass, sagittal(seg.com) - shift, seg.inertia


def _header(name: str, what: str) -> list[str]:
    robot = escape(name, {'"': "&quot;"})
    return ['<?xml version="1.0"?>\n', f'<robot name="{robot}">\n',
            f"  <!-- generated by pygait.internal.urdf_models.{what}; do not edit -->\n",
            _link("world")]


def ssp_urdf(subject: Subject, name: str | None = None) -> str:
    """URDF of the single-support internal model (Sec. 4.2, Figs. 4.2-4.3).

    Parameters
    ----------
    subject
        The walker.
    name
        Robot name.

    Returns
    -------
    str
        URDF text; its moving joints are :data:`SSP_JOINTS`. The stance foot turns about its
        toe point (the world origin) through ``stance_toe`` (+y lifts the heel); the model
        adds a one-sided heel contact.
    """
    knee = sagittal(subject.knee_offset)
    ankle = sagittal(subject.ankle_offset)
    hip = -(knee + ankle)  # hip seen from the stance ankle, knee straight
    parts = [
        _segment(subject, "shank", ankle),                       # shank frame at the knee
        _segment(subject, "thigh", knee + ankle),                # thigh frame at the hip
        (subject.hat.mass, hip, np.zeros((3, 3))),               # HAT point mass at the hip
    ]
    out = _header(name or f"{subject.name}_ssp", "ssp_urdf")
    # world origin at the stance toe; the foot turns about it (+y lifts the heel)
    toe = sagittal(subject.toe)
    out.append(_joint("stance_toe", "revolute", "world", "stance_foot", (0, 0, 0),
                      (0, 1, 0)))
    out.append(_link("stance_foot", _segment(subject, "foot", toe)))
    out.append(_frame("stance_heel", "stance_foot", sagittal(subject.heel) - toe))
    out.append(_joint("stance_ankle", "revolute", "stance_foot", "stance_leg", -toe,
                      (0, 1, 0)))
    out.append(_link("stance_leg", composite_inertia(parts)))
    out.append(_frame("hip_point", "stance_leg", hip))
    out.append(_joint("swing_hip", "revolute", "stance_leg", "swing_thigh", hip, (0, -1, 0)))
    out.append(_link("swing_thigh", _segment(subject, "thigh")))
    out.append(_joint("swing_knee", "revolute", "swing_thigh", "swing_shank", knee, (0, 1, 0)))
    out.append(_link("swing_shank", _segment(subject, "shank")))
    out.append(_joint("swing_ankle", "revolute", "swing_shank", "swing_foot", ankle,
                      (0, -1, 0)))
    out.append(_link("swing_foot", _segment(subject, "foot")))
    out.append(_frame("swing_heel", "swing_foot", sagittal(subject.heel)))
    out.append(_frame("swing_toe", "swing_foot", sagittal(subject.toe)))
    out.append("</robot>\n")
    return "".join(out)


def dsp_urdf(subject: Subject, name: str | None = None) -> str:
    """URDF of the double-support internal model's open chain (Sec. 4.3, Figs. 4.4-4.5).

    Parameters
    ----------
    subject
        The walker.
    name
        Robot name.

    Returns
    -------
    str
        URDF text; its moving joints are :data:`DSP_JOINTS`. The trailing foot pivots about
        its toe point (the world origin) through ``trail_toe`` (+y lifts the heel); the
        leading foot hangs from the leading ankle (``lead_ankle_joint``).
    """
    knee = sagittal(subject.knee_offset)
    ankle = sagittal(subject.ankle_offset)
    trail_thigh = composite_inertia([
        _segment(subject, "thigh", knee),                  # seen from the knee
        (subject.hat.mass, -knee, np.zeros((3, 3))),       # HAT point mass at the hip
    ])
    out = _header(name or f"{subject.name}_dsp", "dsp_urdf")
    toe = sagittal(subject.toe)  # toe seen from the ankle, foot frame
    out.append(_joint("trail_toe", "revolute", "world", "trail_foot", (0, 0, 0), (0, 1, 0)))
    out.append(_link("trail_foot", _segment(subject, "foot", toe)))  # frame at the toe
    out.append(_frame("trail_ankle_point", "trail_foot", -toe))
    out.append(_frame("trail_heel", "trail_foot", sagittal(subject.heel) - toe))
    out.append(_joint("trail_ankle", "revolute", "trail_foot", "trail_shank", -toe,
                      (0, 1, 0)))
    out.append(_link("trail_shank", _segment(subject, "shank", ankle)))
    out.append(_joint("trail_knee", "revolute", "trail_shank", "trail_thigh", -ankle,
                      (0, -1, 0)))
    out.append(_link("trail_thigh", trail_thigh))
    out.append(_frame("hip_point", "trail_thigh", -knee))
    out.append(_joint("hip", "revolute", "trail_thigh", "lead_thigh", -knee, (0, -1, 0)))
    out.append(_link("lead_thigh", _segment(subject, "thigh")))
    out.append(_joint("lead_knee", "revolute", "lead_thigh", "lead_shank", knee, (0, 1, 0)))
    out.append(_link("lead_shank", _segment(subject, "shank")))
    out.append(_frame("lead_ankle", "lead_shank", ankle))
    # the leading foot (plant ankle axis, dorsiflexion positive)
    out.append(_joint("lead_ankle_joint", "revolute", "lead_shank", "lead_foot", ankle,
                      (0, -1, 0)))
    out.append(_link("lead_foot", _segment(subject, "foot")))
    out.append(_frame("lead_heel", "lead_foot", sagittal(subject.heel)))
    out.append(_frame("lead_toe", "lead_foot", sagittal(subject.toe)))
    out.append("</robot>\n")
    return "".join(out)
