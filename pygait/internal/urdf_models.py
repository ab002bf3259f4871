"""URDF text of the MPC internal models (Ch. 4), generated from the same :class:`Subject`.

Both are planar, fixed-base trees rooted at a ``world`` link (the ground), with every
revolute axis along +-y (the only prismatic joints are the two sliders of a free trailing
toe, :data:`DSP_FREE_JOINTS`), so the symbolic backend (adam) and Pinocchio both read
them. Lateral (y) offsets of the subject are dropped: they do not enter sagittal dynamics.

Single support (Sec. 4.2, :func:`ssp_urdf`)
    ``stance_ankle`` (world -> ``stance_leg``, axis +y, at the origin = stance ankle) ->
    ``swing_hip`` (axis -y, at the hip) -> ``swing_knee`` (+y) -> ``swing_ankle`` (-y).
    ``stance_leg`` is one rigid body: stance thigh and shank with the knee straight, plus
    the HAT as a point mass at the hip (zero rotational inertia: the HAT is held upright by
    the PD loop, so in the model it only translates with the hip; attached rigidly to the
    stance leg it cannot rotate independently, and with zero inertia its rotation stores no
    energy). The stance foot rests on the ground: by default (``stance_foot="ground"``, as
    Eqs. 4.1 and 4.11, which have no stance-foot terms) it is not part of the tree; the
    models add its mass as a fixed point to the whole-body COM. ``stance_foot="folded"``
    folds it into ``stance_leg`` instead.
    Frames: ``hip_point``, ``swing_heel``, ``swing_toe`` (and every link).

Double support (Sec. 4.3, :func:`dsp_urdf`)
    The open chain from the trailing ankle to the leading ankle: ``trail_ankle``
    (world -> ``trail_shank``, +y, at the origin = trailing ankle) -> ``trail_knee``
    (``trail_shank`` -> ``trail_thigh``, -y, at the knee) -> ``hip`` (``trail_thigh`` ->
    ``lead_thigh``, -y, at the hip; the HAT point mass sits on ``trail_thigh`` at the hip) ->
    ``lead_knee`` (+y); frame ``lead_ankle`` at the leading ankle, where the models close the
    loop. Both feet are fixed to the ground and not in the tree.

Axis choices make every coordinate a plant joint angle with its clinical sign (see
:mod:`pygait.internal.state_maps`): a ground -> shank joint about +y is the ankle
angle of a flat foot, a shank -> thigh joint about -y is the knee angle, and so on.
"""

from __future__ import annotations

from xml.sax.saxutils import escape

import numpy as np

from pygait.subject.anthropometry import Subject

__all__ = ["ssp_urdf", "dsp_urdf", "SSP_JOINTS", "SSP_PIVOT_JOINTS", "DSP_JOINTS",
           "DSP_TOE_JOINTS", "DSP_TOE_HEEL_JOINTS", "DSP_FREE_JOINTS",
           "composite_inertia", "sagittal"]

#: Moving joints of the SSP tree, in q order.
SSP_JOINTS = ("stance_ankle", "swing_hip", "swing_knee", "swing_ankle")
#: Moving joints of the SSP tree with the stance foot pivoting about its toe.
SSP_PIVOT_JOINTS = ("stance_toe", *SSP_JOINTS)
#: Moving joints of the DSP tree, in q order.
DSP_JOINTS = ("trail_ankle", "trail_knee", "hip", "lead_knee")
#: Moving joints of the DSP tree with the trailing foot pivoting about its toe.
DSP_TOE_JOINTS = ("trail_toe", *DSP_JOINTS)
#: ... and with the leading foot turning about its heel.
DSP_TOE_HEEL_JOINTS = (*DSP_TOE_JOINTS, "lead_ankle_joint")
#: ... and with the trailing toe free to slide and lift (a planar floating base at it).
DSP_FREE_JOINTS = ("trail_x", "trail_z", *DSP_TOE_HEEL_JOINTS)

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


def ssp_urdf(subject: Subject, stance_foot: str = "ground", name: str | None = None) -> str:
    """URDF of the single-support internal model (Sec. 4.2, Figs. 4.2-4.3).

    Parameters
    ----------
    subject
        The walker.
    stance_foot
        ``"ground"`` (default): the stance foot rests on the ground, outside the tree.
        ``"folded"``: folded into the rigid stance leg. ``"pivot"``: the stance foot is in
        the tree and turns about its toe point (the world origin) through ``stance_toe``
        (+y lifts the heel); the model adds a one-sided heel contact.
    name
        Robot name.

    Returns
    -------
    str
        URDF text; its moving joints are :data:`SSP_JOINTS`.
    """
    if stance_foot not in ("ground", "folded", "pivot"):
        raise ValueError(f"stance_foot must be 'ground', 'folded' or 'pivot', got "
                         f"{stance_foot!r}")
    knee = sagittal(subject.knee_offset)
    ankle = sagittal(subject.ankle_offset)
    hip = -(knee + ankle)  # hip seen from the stance ankle, knee straight
    parts = [
        _segment(subject, "shank", ankle),                       # shank frame at the knee
        _segment(subject, "thigh", knee + ankle),                # thigh frame at the hip
        (subject.hat.mass, hip, np.zeros((3, 3))),               # HAT point mass at the hip
    ]
    if stance_foot == "folded":
        parts.append(_segment(subject, "foot"))
    out = _header(name or f"{subject.name}_ssp", "ssp_urdf")
    if stance_foot == "pivot":
        # world origin at the stance toe; the foot turns about it (+y lifts the heel)
        toe = sagittal(subject.toe)
        out.append(_joint("stance_toe", "revolute", "world", "stance_foot", (0, 0, 0),
                          (0, 1, 0)))
        out.append(_link("stance_foot", _segment(subject, "foot", toe)))
        out.append(_frame("stance_heel", "stance_foot", sagittal(subject.heel) - toe))
        out.append(_joint("stance_ankle", "revolute", "stance_foot", "stance_leg", -toe,
                          (0, 1, 0)))
    else:
        out.append(_joint("stance_ankle", "revolute", "world", "stance_leg", (0, 0, 0),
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


def dsp_urdf(subject: Subject, name: str | None = None, trailing_foot: str = "flat",
             leading_foot: str = "flat") -> str:
    """URDF of the double-support internal model's open chain (Sec. 4.3, Figs. 4.4-4.5).

    Parameters
    ----------
    subject
        The walker.
    name
        Robot name.
    trailing_foot
        ``"flat"`` (default, Sec. 4.3): the trailing foot is fixed flat, the chain starts at
        the trailing ankle. ``"toe"``: the trailing foot pivots about its toe point (the
        world origin) through the passive joint ``trail_toe`` (axis +y: positive lifts the
        heel), so push-off on the forefoot is in the model; the foot is part of the tree.
        ``"free"``: as ``"toe"``, but the toe point itself can slide (``trail_x``) and lift
        (``trail_z``), two prismatic joints along world x and z before ``trail_toe``: a
        planar floating base, so that a model can put the toe on a contact law instead of
        a pin. With either, frame ``trail_heel`` marks the trailing heel.

    Returns
    -------
    str
        URDF text; its moving joints are :data:`DSP_JOINTS` (or :data:`DSP_TOE_JOINTS`,
        :data:`DSP_FREE_JOINTS`); the loop is closed by the model at frame ``lead_ankle``.
    """
    if trailing_foot not in ("flat", "toe", "free"):
        raise ValueError(f"trailing_foot must be 'flat', 'toe' or 'free', got "
                         f"{trailing_foot!r}")
    if leading_foot not in ("flat", "heel"):
        raise ValueError(f"leading_foot must be 'flat' or 'heel', got {leading_foot!r}")
    knee = sagittal(subject.knee_offset)
    ankle = sagittal(subject.ankle_offset)
    trail_thigh = composite_inertia([
        _segment(subject, "thigh", knee),                  # seen from the knee
        (subject.hat.mass, -knee, np.zeros((3, 3))),       # HAT point mass at the hip
    ])
    out = _header(name or f"{subject.name}_dsp", "dsp_urdf")
    if trailing_foot in ("toe", "free"):
        toe = sagittal(subject.toe)  # toe seen from the ankle, foot frame
        root = "world"
        if trailing_foot == "free":
            # massless sliders: the foot's own mass and everything above it move them
            out.append(_joint("trail_x", "prismatic", "world", "trail_slider_x", (0, 0, 0),
                              (1, 0, 0)))
            out.append(_link("trail_slider_x"))
            out.append(_joint("trail_z", "prismatic", "trail_slider_x", "trail_slider_z",
                              (0, 0, 0), (0, 0, 1)))
            out.append(_link("trail_slider_z"))
            root = "trail_slider_z"
        out.append(_joint("trail_toe", "revolute", root, "trail_foot", (0, 0, 0),
                          (0, 1, 0)))
        out.append(_link("trail_foot", _segment(subject, "foot", toe)))  # frame at the toe
        out.append(_frame("trail_ankle_point", "trail_foot", -toe))
        out.append(_frame("trail_heel", "trail_foot", sagittal(subject.heel) - toe))
        out.append(_joint("trail_ankle", "revolute", "trail_foot", "trail_shank", -toe,
                          (0, 1, 0)))
    else:
        out.append(_joint("trail_ankle", "revolute", "world", "trail_shank", (0, 0, 0),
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
    if leading_foot == "heel":
        # the leading foot is in the tree (plant ankle axis, dorsiflexion positive); the
        # model closes the loop at its heel
        out.append(_joint("lead_ankle_joint", "revolute", "lead_shank", "lead_foot", ankle,
                          (0, -1, 0)))
        out.append(_link("lead_foot", _segment(subject, "foot")))
        out.append(_frame("lead_heel", "lead_foot", sagittal(subject.heel)))
        out.append(_frame("lead_toe", "lead_foot", sagittal(subject.toe)))
    out.append("</robot>\n")
    return "".join(out)
