"""pygait's generalized coordinates and their mapping to trial columns.

This module is the single place where pygait's coordinate names, order, units and signs are
defined and where a trial manifest's ``[coordinates]`` table is resolved into file columns.

pygait's signs are clinical: hip flexion, knee flexion and ankle dorsiflexion positive; pelvis
tilt as OpenSim's ``pelvis_tilt``. Units: radians for rotations, metres for translations.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from pygait.core.errors import DataError

__all__ = [
    "COORDINATES",
    "TRANSLATIONS",
    "ColumnMap",
    "resolve_mapping",
]

#: pygait's generalized coordinates, in state order.
COORDINATES: tuple[str, ...] = (
    "pelvis_tx",
    "pelvis_ty",
    "pelvis_tilt",
    "hip_flexion_r",
    "knee_angle_r",
    "ankle_angle_r",
    "hip_flexion_l",
    "knee_angle_l",
    "ankle_angle_l",
)

#: Translational coordinates (metres; their generalized force is a force, ``*_force``).
TRANSLATIONS: frozenset[str] = frozenset({"pelvis_tx", "pelvis_ty"})


@dataclass(frozen=True)
class ColumnMap:
    """Where one pygait coordinate comes from in a trial's files.

    Attributes
    ----------
    coordinate : str
        pygait coordinate name (one of :data:`COORDINATES`).
    column : str
        Kinematics column name.
    sign : float
        ``+1.0`` or ``-1.0``; pygait value = ``sign * file value``.
    """

    coordinate: str
    column: str
    sign: float

    @property
    def is_translation(self) -> bool:
        """Whether the coordinate is a translation (metres, not converted from degrees)."""
        return self.coordinate in TRANSLATIONS

    @property
    def moment_column(self) -> str:
        """Inverse-dynamics column: ``column + "_force"`` (translations) or ``"_moment"``."""
        return self.column + ("_force" if self.is_translation else "_moment")


def resolve_mapping(
    table: Mapping[str, object] | None, source: str = "trial.toml"
) -> list[ColumnMap]:
    """Resolve a manifest ``[coordinates]`` table into one :class:`ColumnMap` per coordinate.

    Parameters
    ----------
    table : mapping or None
        ``pygait_name -> "column"`` or ``"-column"`` (leading minus: sign flip). Coordinates not
        listed map to the column of the same name with a positive sign.
    source : str
        Name used in error messages.

    Returns
    -------
    list of ColumnMap
        In :data:`COORDINATES` order.

    Raises
    ------
    DataError
        Unknown pygait coordinate name or a value that is not a non-empty string.
    """
    table = dict(table or {})
    unknown = sorted(set(table) - set(COORDINATES))
    if unknown:
        raise DataError(
            f"{source}: [coordinates] has unknown pygait coordinate(s) {', '.join(unknown)}; "
            f"expected some of {', '.join(COORDINATES)}"
        )
    out = []
    for name in COORDINATES:
        spec = table.get(name, name)
        if not isinstance(spec, str) or not spec.strip().lstrip("-+").strip():
            raise DataError(f"{source}: [coordinates] {name} must be a column name, got {spec!r}")
        spec = spec.strip()
        sign = 1.0
        if spec[0] in "+-":
            sign = -1.0 if spec[0] == "-" else 1.0
            spec = spec[1:].strip()
        out.append(ColumnMap(name, spec, sign))
    return out
