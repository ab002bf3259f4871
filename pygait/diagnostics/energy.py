"""Where a walk's mechanical energy went, phase by phase.

For every phase of a saved walk: the change of the plant's kinetic + gravitational energy,
the work of the active moments (MPC and PD loops), the work of the passive joint moments
(springs, dampers, range-of-motion stops), and the rest: the ground contacts' work plus the
error of integrating the recorded 120 Hz powers with the trapezoid rule.
"""

from __future__ import annotations

import numpy as np

from pygait.core.coordinates import COORDINATES
from pygait.model import ACTUATED_JOINTS, HumanModel, default_subject
from pygait.sim.result import WalkResult

__all__ = ["energy_audit"]


def energy_audit(result: WalkResult) -> list[dict]:
    """Per phase: ``kind``, ``step`` (1-based), ``delta_energy``, ``active_work``,
    ``passive_work`` and ``contact_and_error`` (J)."""
    # the energy needs only the plant URDF the walk used (stored in the result)
    human = HumanModel(default_subject(), urdf=result.urdf)
    actuated = [COORDINATES.index(name) for name in ACTUATED_JOINTS]
    rows = []
    for phase in result.phases:
        rows_in = np.where((result.time >= phase["start"] - 1e-9) &
                           (result.time <= phase["end"] + 1e-9))[0]
        if rows_in.size < 2:
            continue
        energy = np.array([human.mechanical_energy(human.from_coordinates(result.q[i]),
                                                   human.from_coordinates(result.v[i]))
                           for i in rows_in])
        rates = result.v[rows_in][:, actuated]
        dt = np.diff(result.time[rows_in])

        def work(moments, rates=rates, dt=dt):
            power = np.sum(moments * rates, axis=1)
            return float(np.sum(0.5 * (power[1:] + power[:-1]) * dt))

        active = work(result.tau[rows_in])
        passive = work(result.tau_passive[rows_in])
        delta = float(energy[-1] - energy[0])
        rows.append({"kind": phase["kind"], "step": phase["step"] + 1,
                     "delta_energy": delta, "active_work": active, "passive_work": passive,
                     "contact_and_error": delta - active - passive})
    return rows
