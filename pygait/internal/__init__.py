"""MPC internal prediction models (Ch. 4) on a symbolic (CasADi) rigid-body backend.

* :class:`SSPModel` -- single support: stance-leg pendulum, HAT point mass at the hip,
  3-segment swing leg (Sec. 4.2).
* :class:`DSPModel` -- double support: both ankles pinned, five-bar chain closed by
  Lagrange multipliers with Baumgarte stabilisation (Sec. 4.3, Eqs. 4.16-4.20).
* :mod:`~pygait.internal.state_maps` -- plant state <-> internal state, per role.
* :mod:`~pygait.internal.backend` -- the symbolic backend interface and its adam version.

Equations and decisions: ``docs/internal_models.md``.
"""

from pygait.internal.backend import AdamBackend, SymbolicBackend
from pygait.internal.common import METHODS, MPC_SAMPLE, PassiveJoints
from pygait.internal.dsp import DSP_COORDINATES, DSP_INPUTS, DSPModel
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
    "AdamBackend", "SymbolicBackend", "METHODS", "MPC_SAMPLE", "PassiveJoints",
    "DSPModel", "DSP_COORDINATES", "DSP_INPUTS", "SSPModel", "SSP_COORDINATES",
    "InternalState", "plant_to_ssp", "ssp_to_plant", "plant_to_dsp", "dsp_to_plant",
    "SSP_JOINTS", "DSP_JOINTS", "ssp_urdf", "dsp_urdf",
]
