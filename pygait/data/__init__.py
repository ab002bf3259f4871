"""Data layer: OpenSim ``.mot``/``.sto`` I/O, trial manifests, gait events and phases."""

from pygait.data.opensim_io import Table, read_table, write_table
from pygait.data.trial import FootGRF, GaitEvent, Phase, Trial

__all__ = [
    "FootGRF",
    "GaitEvent",
    "Phase",
    "Table",
    "Trial",
    "read_table",
    "write_table",
]
