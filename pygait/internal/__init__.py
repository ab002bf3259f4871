"""MPC internal prediction models (Ch. 4) on a symbolic (CasADi) rigid-body backend.

* :class:`SSPModel` -- single support: the stance foot rolling over its toe on a one-sided
  heel contact, the stance leg straight with the HAT as a point mass at the hip, a
  3-segment swing leg (Sec. 4.2).
* :class:`DSPContactModel` -- double support: the chain from the trailing toe (a pivot) to
  the leading foot, which is free on the plant's penalty contact (Sec. 4.3).
* :mod:`~pygait.internal.state_maps` -- plant state <-> internal state, per role.
* :mod:`~pygait.internal.backend` -- the symbolic backend interface and its adam version.

Where these depart from the dissertation's models, which pin a flat stance foot and both
ankles, and why: ``docs/internal_models.md``.
"""

from pygait.internal.backend import AdamBackend, BackendFactory, SymbolicBackend
from pygait.internal.common import MPC_SAMPLE, PassiveJoints
from pygait.internal.dsp_contact import DSP_INPUTS, DSPContactModel, contact_parameters
from pygait.internal.ssp import SSP_COORDINATES, SSPModel
from pygait.internal.state_maps import (
    InternalState,
    dsp_to_plant,
    plant_to_dsp,
    plant_to_ssp,
    ssp_to_plant,
)
from pygait.internal.urdf_models import DSP_JOINTS, SSP_JOINTS, dsp_urdf, ssp_urdf

__all__ = [
    "AdamBackend", "BackendFactory", "SymbolicBackend", "MPC_SAMPLE", "PassiveJoints",
    "DSPContactModel", "DSP_INPUTS", "contact_parameters", "SSPModel", "SSP_COORDINATES",
    "InternalState", "plant_to_ssp", "ssp_to_plant", "plant_to_dsp", "dsp_to_plant",
    "SSP_JOINTS", "DSP_JOINTS", "ssp_urdf", "dsp_urdf",
]
