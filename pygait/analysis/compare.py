"""Simulated walk vs measured trial: kinematic and moment RMSE by joint role (Tables 6.3-6.4).

The simulation starts at the trial's first single support, but its phases need not last as
long as the measured ones, so phase ``i`` of the walk is compared with phase ``i`` of the
trial on a *phase-normalised* time axis (each simulated sample maps to the same fraction of
the measured phase). Roles follow the step (DESIGN.md): in a step's single support and in
its following double support, "stance" is the leg that was the stance leg of the single
support (the trailing, pushing-off leg of the double support), "swing" the other one. The
angles are plant joint angles (clinical signs, degrees); the moments are the plant's net
joint moments (active + passive), compared with the inverse-dynamics moments. Each sample
is weighted by how long it lasted (to the next sample), so the RMSE is over time: the MPC
samples are equally long, but a double support ended by the velocity trigger ends with a
fraction of one (:class:`~pygait.control.phases.DoubleSupport`).
"""

from __future__ import annotations

import numpy as np

from pygait.core.coordinates import COORDINATES
from pygait.core.sides import ROLE_JOINTS, role_coordinate
from pygait.data.trial import Trial
from pygait.sim.result import WalkResult

__all__ = ["compare_with_trial"]


def compare_with_trial(result: WalkResult, trial: Trial) -> dict:
    """RMSE tables ``{"rmse_deg": {...}, "moment_rmse_nm": {...}}`` (``full|ssp|dsp``).

    Only phases that exist in both the walk and the trial (from the trial's first single
    support on) are compared; the number of compared phases is returned as
    ``"compared_phases"``.
    """
    measured = trial.phases()
    first = next(i for i, p in enumerate(measured) if p.kind == "ssp")
    measured = measured[first:]
    angle_err = {rj: {"ssp": [], "dsp": []} for rj in ROLE_JOINTS}
    moment_err = {rj: {"ssp": [], "dsp": []} for rj in ROLE_JOINTS}
    weights: dict[str, list[np.ndarray]] = {"ssp": [], "dsp": []}
    compared = 0
    net = result.tau + result.tau_passive
    actuated = COORDINATES[3:]
    for i, phase in enumerate(result.phases):
        if i >= len(measured) or measured[i].kind != phase["kind"]:
            break
        mask = result.phase_index[:-1] == i  # the last row is the final state
        idx = np.nonzero(mask)[0]
        if idx.size == 0:
            continue
        compared += 1
        stance = phase["stance_side"] if phase["kind"] == "ssp" else phase["trailing_side"]
        m = measured[i]
        t = result.time[idx]
        weights[phase["kind"]].append(result.time[idx + 1] - t)  # each sample's duration
        span = max(phase["end"] - phase["start"], 1e-9)
        t_trial = m.start + (t - phase["start"]) / span * m.duration
        t_trial = np.clip(t_trial, trial.time[0], trial.time[-1])
        q_meas = np.array([trial.state_at(x)[0] for x in t_trial])
        tau_meas = np.array([trial.moments_at(x) for x in t_trial])
        for rj in ROLE_JOINTS:
            col = role_coordinate(rj, stance)
            j = COORDINATES.index(col)
            angle_err[rj][phase["kind"]].append(np.degrees(result.q[idx, j] - q_meas[:, j]))
            k = actuated.index(col)
            moment_err[rj][phase["kind"]].append(net[idx, k] - tau_meas[:, j])

    def rms(errors: list[np.ndarray], durations: list[np.ndarray]) -> float:
        e, w = np.concatenate(errors), np.concatenate(durations)
        return float(np.sqrt(np.sum(w * e ** 2) / np.sum(w)))

    def table(errors: dict) -> dict:
        out = {}
        for rj, by_phase in errors.items():
            row = {}
            kinds = [kind for kind in ("ssp", "dsp") if by_phase[kind]]
            for kind in kinds:
                row[kind] = rms(by_phase[kind], weights[kind])
            if kinds:
                row["full"] = rms([e for k in kinds for e in by_phase[k]],
                                  [w for k in kinds for w in weights[k]])
            out[rj] = row
        return out

    return {"rmse_deg": table(angle_err), "moment_rmse_nm": table(moment_err),
            "compared_phases": compared}
