"""Energy audit of a walk: per phase, where the plant's mechanical energy went.

    python tools/energy_audit.py RESULT.npz

For every phase of a saved walk (``pygait walk --out RESULT.npz``) it prints the change of
the plant's kinetic + gravitational energy, the work of the active moments (MPC and PD
loops), the work of the passive joint moments (springs, dampers, range-of-motion stops) and
the rest, which is the ground contacts' work plus the quadrature error of integrating the
recorded 120 Hz powers with the trapezoid rule. docs/mpc.md quotes it: under Table 2.3's
damping the passive joints take about as much energy per phase as the actuators put in.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def audit(path: Path) -> list[dict]:
    """Per phase: ``kind``, ``step``, ``delta_energy``, ``active_work``, ``passive_work``,
    ``contact_and_error`` (J)."""
    from pygait.core.coordinates import COORDINATES
    from pygait.model import ACTUATED_JOINTS, HumanModel, default_subject
    from pygait.sim.result import WalkResult

    result = WalkResult.load(path)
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("result", type=Path, help="a walk result (.npz) from pygait walk --out")
    args = parser.parse_args()
    print(f"{'phase':<10}{'dE (J)':>9}{'active':>9}{'passive':>9}{'rest':>9}")
    for row in audit(args.result):
        print(f"{row['kind']} {row['step']:<6}{row['delta_energy']:9.1f}{row['active_work']:9.1f}"
              f"{row['passive_work']:9.1f}{row['contact_and_error']:9.1f}")


if __name__ == "__main__":
    main()
