"""OpenSim ``ExternalLoads`` files: which ground-reaction columns act on which foot.

An ``ExternalLoads`` XML (the file OpenSim's inverse dynamics reads beside a GRF ``.mot``)
lists one ``ExternalForce`` per force plate or foot: the body it is applied to
(``applied_to_body``) and the column prefixes of its force (``force_identifier``, e.g.
``ground_force_v`` for ``ground_force_vx|vy|vz``), point (``point_identifier``,
``ground_force_p``) and torque (``torque_identifier``). pygait's manifest names a foot's
columns by one prefix (``[grf_columns]``: prefix + ``vx|vy|vz|px|py|pz``), so a force is
usable when its force and point identifiers are that prefix + ``v`` and + ``p``.

A force's side is read from the body it is applied to (a name ending in ``_r`` or ``_l``,
as ``calcn_r``), or else from the force's own name (``right``, ``left``, ``..._r``, ``..._l``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from pygait.core.errors import DataError
from pygait.core.files import read_xml_element, write_text_atomic
from pygait.core.sides import SIDES

__all__ = ["ExternalForce", "read_external_loads", "foot_prefixes", "external_loads_xml",
           "write_external_loads"]


@dataclass(frozen=True)
class ExternalForce:
    """One ``ExternalForce`` of an ``ExternalLoads`` file.

    Attributes
    ----------
    name : str
        The force's name.
    body : str
        ``applied_to_body``.
    force_identifier, point_identifier, torque_identifier : str
        Column prefixes (``ground_force_v``, ``ground_force_p``, ``ground_torque_``); empty
        where the file has none.
    side : str or None
        ``"right"`` or ``"left"`` (from the body's or the force's name), ``None`` if neither
        says.
    """

    name: str
    body: str
    force_identifier: str
    point_identifier: str
    torque_identifier: str
    side: str | None

    @property
    def prefix(self) -> str | None:
        """The pygait column prefix (``ground_force_``), ``None`` when the force and point
        identifiers are not one prefix + ``v`` and + ``p``."""
        f, p = self.force_identifier, self.point_identifier
        if f.endswith("v") and p.endswith("p") and f[:-1] == p[:-1]:
            return f[:-1]
        return None


def _side_of(*names: str) -> str | None:
    for name in names:
        low = name.strip().lower()
        if low.endswith("_r") or low in ("r", "right") or low.startswith("right"):
            return "right"
        if low.endswith("_l") or low in ("l", "left") or low.startswith("left"):
            return "left"
    return None


def read_external_loads(path: str | os.PathLike[str]) -> tuple[list[ExternalForce], str]:
    """Read an OpenSim ``ExternalLoads`` XML file (OpenSim 3.x or 4.x).

    Parameters
    ----------
    path : path-like
        The XML file.

    Returns
    -------
    forces : list of ExternalForce
        The enabled forces, in file order.
    datafile : str
        The ``<datafile>`` it names (may be empty).

    Raises
    ------
    DataError
        Missing file, XML that does not parse, or no ``ExternalLoads`` element.
    """
    loads = read_xml_element(path, "ExternalLoads", DataError,
                             "an OpenSim external-loads file")
    forces = []
    for elem in loads.iter("ExternalForce"):
        if (elem.findtext("isDisabled") or "false").strip().lower() == "true":
            continue
        name = elem.get("name", "")
        body = (elem.findtext("applied_to_body") or "").strip()
        forces.append(ExternalForce(
            name=name, body=body,
            force_identifier=(elem.findtext("force_identifier") or "").strip(),
            point_identifier=(elem.findtext("point_identifier") or "").strip(),
            torque_identifier=(elem.findtext("torque_identifier") or "").strip(),
            side=_side_of(body, name)))
    return forces, (loads.findtext("datafile") or "").strip()


def foot_prefixes(path: str | os.PathLike[str]) -> dict[str, ExternalForce]:
    """The force acting on each foot in an ``ExternalLoads`` file.

    Returns
    -------
    dict
        ``{"right": ExternalForce, "left": ExternalForce}``.

    Raises
    ------
    DataError
        A side with no force or with two, or a foot's force whose identifiers are not one
        column prefix (the message names the file and the force).
    """
    forces, _ = read_external_loads(path)
    out = {}
    for side in SIDES:
        mine = [f for f in forces if f.side == side]
        if len(mine) != 1:
            found = ", ".join(f"{f.name} on {f.body or '?'}" for f in forces) or "none"
            raise DataError(f"{path}: expected one external force on the {side} foot, found "
                            f"{len(mine)} (forces: {found})")
        force = mine[0]
        if force.prefix is None:
            raise DataError(f"{path}: force {force.name}: force_identifier "
                            f"{force.force_identifier!r} and point_identifier "
                            f"{force.point_identifier!r} are not one prefix + 'v' and + 'p'")
        out[side] = force
    return out


def external_loads_xml(datafile: str, prefixes: Mapping[str, str],
                       bodies: Mapping[str, str], torques: Mapping[str, str] | None = None,
                       name: str = "externalloads") -> str:
    """The text of an OpenSim 4 ``ExternalLoads`` file.

    Parameters
    ----------
    datafile : str
        The GRF ``.mot`` it refers to (as written in the file: a name beside the XML).
    prefixes : mapping
        Side -> column prefix (``ground_force_``: force ``ground_force_v``, point
        ``ground_force_p``).
    bodies : mapping
        Side -> the body the force is applied to (``calcn_r``).
    torques : mapping, optional
        Side -> torque identifier (``ground_torque_``); default none.
    name : str
        The ``ExternalLoads`` object's name.

    Returns
    -------
    str
    """
    torques = dict(torques or {})
    parts = ['<?xml version="1.0" encoding="UTF-8" ?>', '<OpenSimDocument Version="40000">',
             f'\t<ExternalLoads name="{_xml(name)}">', "\t\t<objects>"]
    for side in SIDES:
        parts += [
            f'\t\t\t<ExternalForce name="{side}">',
            "\t\t\t\t<isDisabled>false</isDisabled>",
            f"\t\t\t\t<applied_to_body>{_xml(bodies[side])}</applied_to_body>",
            "\t\t\t\t<force_expressed_in_body>ground</force_expressed_in_body>",
            "\t\t\t\t<point_expressed_in_body>ground</point_expressed_in_body>",
            f"\t\t\t\t<force_identifier>{_xml(prefixes[side])}v</force_identifier>",
            f"\t\t\t\t<point_identifier>{_xml(prefixes[side])}p</point_identifier>",
        ]
        if side in torques:
            parts.append(f"\t\t\t\t<torque_identifier>{_xml(torques[side])}</torque_identifier>")
        parts.append("\t\t\t</ExternalForce>")
    parts += ["\t\t</objects>", "\t\t<groups />", f"\t\t<datafile>{_xml(datafile)}</datafile>",
              "\t</ExternalLoads>", "</OpenSimDocument>"]
    return "\n".join(parts) + "\n"


def write_external_loads(path: str | os.PathLike[str], datafile: str,
                         prefixes: Mapping[str, str], bodies: Mapping[str, str],
                         torques: Mapping[str, str] | None = None) -> Path:
    """Write :func:`external_loads_xml` to ``path`` atomically."""
    return write_text_atomic(path, external_loads_xml(datafile, prefixes, bodies, torques,
                                                      name=Path(path).stem))


def _xml(text: str) -> str:
    return (str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            .replace('"', "&quot;"))
