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

__all__ = ["compare_with_trial", "whole_step_rmse"]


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
            "compared_phases": compared, **whole_step_rmse(result, trial)}


def _heel_strikes(phases: list) -> list[tuple[float, str]]:
    """``(time, side)`` of each heel strike: the end of a single support, the swing leg's."""
    out = []
    for p in phases:
        kind, end = (p["kind"], p["end"]) if isinstance(p, dict) else (p.kind, p.end)
        if kind == "ssp":
            side = p["swing_side"] if isinstance(p, dict) else p.swing_side
            out.append((float(end), side))
    return out


def whole_step_rmse(result: WalkResult, trial: Trial) -> dict:
    """Kinematic RMSE over whole steps, heel strike to heel strike, and the steps' times.

    Each of the walk's steps from one heel strike to the next (a double support and the
    single support that follows) is set against the trial's on one time axis normalised
    over the whole step, so a phase that lasts longer or shorter than the data's counts as
    an error (the per-phase RMSE of :func:`compare_with_trial` normalises each phase on its
    own). Roles: ``stance`` is the leg whose heel strikes at the step's start.

    Returns
    -------
    dict
        ``rmse_step_deg`` (``{"stance_ankle": x, ...}``, deg, over all compared steps) and
        ``step_times`` (per compared step: ``walk_s`` and ``data_s``, heel strike to heel
        strike).
    """
    measured = trial.phases()
    measured = measured[next(i for i, p in enumerate(measured) if p.kind == "ssp"):]
    walk_strikes, data_strikes = _heel_strikes(result.phases), _heel_strikes(measured)
    errors = {rj: [] for rj in ROLE_JOINTS}
    weights, times = [], []
    n = min(len(walk_strikes), len(data_strikes)) - 1
    for k in range(max(n, 0)):
        (w0, side), (w1, _) = walk_strikes[k], walk_strikes[k + 1]
        (d0, data_side), (d1, _) = data_strikes[k], data_strikes[k + 1]
        if side != data_side:
            break
        idx = np.nonzero((result.time[:-1] >= w0 - 1e-9) & (result.time[:-1] < w1 - 1e-9))[0]
        if idx.size == 0:
            continue
        t = result.time[idx]
        t_trial = np.clip(d0 + (t - w0) / (w1 - w0) * (d1 - d0), trial.time[0], trial.time[-1])
        q_meas = np.array([trial.state_at(x)[0] for x in t_trial])
        for rj in ROLE_JOINTS:
            j = COORDINATES.index(role_coordinate(rj, side))
            errors[rj].append(np.degrees(result.q[idx, j] - q_meas[:, j]))
        weights.append(result.time[idx + 1] - t)
        times.append({"walk_s": float(w1 - w0), "data_s": float(d1 - d0)})
    if not weights:
        return {"rmse_step_deg": {}, "step_times": []}
    w = np.concatenate(weights)
    rmse = {rj: float(np.sqrt(np.sum(w * np.concatenate(e) ** 2) / np.sum(w)))
            for rj, e in errors.items()}
    return {"rmse_step_deg": rmse, "step_times": times}
