"""Data layer: OpenSim ``.mot``/``.sto`` I/O, trial manifests, gait events and phases."""

from .coordinates import COORDINATES, TRANSLATIONS, ColumnMap, resolve_mapping
from .errors import DataError
from .opensim_io import Table, read_table, write_table
from .trial import SIDES, FootGRF, GaitEvent, Phase, Trial

__all__ = [
    "COORDINATES",
    "SIDES",
    "TRANSLATIONS",
    "ColumnMap",
    "DataError",
    "FootGRF",
    "GaitEvent",
    "Phase",
    "Table",
    "Trial",
    "read_table",
    "resolve_mapping",
    "write_table",
]
