"""Sides, roles and the joint names built from them.

A side is ``"right"`` or ``"left"``; OpenSim's coordinate names carry it as a letter
(``knee_angle_r``). Stance/swing and leading/trailing are roles, not sides: in a single
support the stance leg carries the body and the swing leg moves forward; in a double support
the leading leg has just landed and the trailing leg pushes off. A step's stance leg is the
trailing leg of the double support that follows its single support.
"""

from __future__ import annotations

from typing import Literal

__all__ = ["SIDES", "Side", "LETTER", "letter", "other_side", "ROLES", "JOINTS",
           "ROLE_JOINTS", "joint_coordinate", "role_coordinate", "check_side"]

Side = Literal["right", "left"]
#: The two sides.
SIDES: tuple[Side, Side] = ("right", "left")
#: The letter of a side in OpenSim's coordinate names.
LETTER: dict[str, str] = {"right": "r", "left": "l"}
#: The leg roles of the reports (Table 2.4): stance (single support) or trailing (double
#: support) first, then swing or leading.
ROLES: tuple[str, str] = ("stance", "swing")
#: The sagittal joints of a leg, distal first (Table 2.4's order), and their coordinate
#: prefixes.
JOINTS: dict[str, str] = {"ankle": "ankle_angle", "knee": "knee_angle", "hip": "hip_flexion"}
#: The six ``<role>_<joint>`` keys of the reports, Table 2.4's order.
ROLE_JOINTS: tuple[str, ...] = tuple(f"{role}_{joint}" for role in ROLES for joint in JOINTS)


def check_side(side: str) -> str:
    """``side`` if it is ``"right"`` or ``"left"``; ``ValueError`` otherwise."""
    if side not in LETTER:
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    return side


def letter(side: str) -> str:
    """``"r"`` or ``"l"``."""
    return LETTER[check_side(side)]


def other_side(side: str) -> str:
    """``"left"`` for ``"right"`` and the other way round."""
    return "left" if check_side(side) == "right" else "right"


def joint_coordinate(joint: str, side: str) -> str:
    """The coordinate of ``joint`` (``ankle``, ``knee``, ``hip``) on ``side``:
    ``joint_coordinate("knee", "left") == "knee_angle_l"``."""
    return f"{JOINTS[joint]}_{letter(side)}"


def role_coordinate(role_joint: str, stance: str) -> str:
    """The coordinate of a ``<role>_<joint>`` key with ``stance`` as the stance (or
    trailing) leg: ``role_coordinate("swing_knee", "left") == "knee_angle_r"``."""
    role, joint = role_joint.split("_")
    if role not in ROLES or joint not in JOINTS:
        raise ValueError(f"unknown joint role {role_joint!r}; expected one of "
                         f"{', '.join(ROLE_JOINTS)}")
    return joint_coordinate(joint, stance if role == "stance" else other_side(stance))
