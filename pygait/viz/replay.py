"""A measured trial replayed as a :class:`~pygait.sim.result.WalkResult`.

The replay is the experimental walk in the result format: the trial's filtered kinematics
sampled at the MPC rate (120 Hz), its inverse-dynamics joint moments as ``tau``, its measured
ground reactions split crudely between heel and toe, and its gait phases. It lets the figures
and the animation be developed and tested without a simulation, and it is the experimental
"ghost" drawn beside a simulated walk.
"""

from __future__ import annotations

import numpy as np

from pygait.core.coordinates import COORDINATES
from pygait.model import FOOT_POINTS
from pygait.sim.result import WalkResult

__all__ = ["result_from_trial", "RATE_HZ", "phase_dicts", "time_offset", "align_to_trial"]

#: Sample rate of a replay (the MPC rate).
RATE_HZ = 120.0



def phase_dicts(phases, start: float | None = None, end: float | None = None) -> list[dict]:
    """Trial phases as result phase dicts, clipped to ``[start, end]``, with step numbers.

    A step is a single support and the double support that follows it (the dissertation's
    step: its stance leg is the trailing, pushing-off leg of its double support). A double
    support before the first single support is step 0 too.

    Parameters
    ----------
    phases : list of pygait.data.Phase
        Complete phases in time order (:meth:`pygait.data.Trial.phases`).
    start, end : float, optional
        Window; phases that do not overlap it are left out, the others clipped to it.

    Returns
    -------
    list of dict
        ``kind``, ``start``, ``end``, ``step`` and the roles (``stance_side``/``swing_side``
        for SSP, ``leading_side``/``trailing_side`` for DSP).
    """
    lo = -np.inf if start is None else float(start)
    hi = np.inf if end is None else float(end)
    out: list[dict] = []
    step = -1
    for ph in phases:
        if ph.kind == "ssp" or step < 0:
            step += 1
        if ph.end <= lo or ph.start >= hi:
            continue
        d = {"kind": ph.kind, "start": float(max(ph.start, lo)), "end": float(min(ph.end, hi)),
             "step": step}
        if ph.kind == "ssp":
            d.update(stance_side=ph.stance_side, swing_side=ph.swing_side)
        else:
            d.update(leading_side=ph.leading_side, trailing_side=ph.trailing_side)
        out.append(d)
    if out:
        first = out[0]["step"]
        for d in out:
            d["step"] -= first
    return out


def _phase_index(time: np.ndarray, phases: list[dict]) -> np.ndarray:
    """Index of the phase each sample is in (the nearest phase outside all of them)."""
    if not phases:
        return np.zeros(time.size, dtype=np.int64)
    starts = np.array([p["start"] for p in phases])
    idx = np.searchsorted(starts, time + 1e-9, side="right") - 1
    return np.clip(idx, 0, len(phases) - 1).astype(np.int64)


def _floor_height(trial, human, time: np.ndarray, q_pin: np.ndarray, data) -> float:
    """Median height of the lowest point of the loaded feet (0 when no foot is loaded)."""
    lows = []
    for t, qp in zip(time, q_pin, strict=True):
        z = human.contact_positions(qp, data)[:, 2]
        loaded = [i for side, pts in FOOT_POINTS.items() if trial.in_contact(side, float(t))
                  for i in pts]
        if loaded:
            lows.append(float(np.min(z[loaded])))
    return float(np.median(lows)) if lows else 0.0


def result_from_trial(trial, human=None, start: float | None = None,
                      end: float | None = None, *, floor_offset: float | None = None
                      ) -> WalkResult:
    """The measured walk of ``trial`` as a :class:`~pygait.sim.result.WalkResult`.

    Parameters
    ----------
    trial : pygait.data.Trial
        The measured trial.
    human : pygait.model.HumanModel, optional
        The plant model; by default the trial's subject
        (:func:`pygait.subject.from_trial.subject_from_trial`).
    start, end : float, optional
        Time window (s, trial time). Defaults: the start of the trial's first complete phase
        and the end of its last one (the whole trial if it has no phases).
    floor_offset : float, optional
        Shift (m) added to ``pelvis_ty``. By default the measured floor is put at the
        model's ``z = 0``: minus the median, over the samples, of the lowest contact point of
        the feet measured in contact (the trial's kinematics put subject01's feet ~4 cm up).
        ``0.0`` keeps the measured heights.

    Returns
    -------
    WalkResult
        Sampled at :data:`RATE_HZ` on the trial's own time base (``time`` is trial time), with

        * ``q``, ``v``: the trial's filtered kinematics (:meth:`~pygait.data.Trial.state_at`),
          passed through the model's coordinate permutation;
        * ``tau``: the inverse-dynamics joint moments, ``tau_passive`` zero (a measurement has
          no active/passive split);
        * ``grf``: each foot's measured horizontal and vertical force split between heel and
          toe by where the centre of pressure lies between them (linear weights, clipped);
        * ``points``: heel and toe positions of the model at ``q``;
        * ``phases``: the trial's complete phases within the window, with step numbers;
        * ``status`` ``"ok"``, ``settings["source"] == "replay"``; no MPC solves.

    Raises
    ------
    pygait.data.DataError
        A window outside the trial.
    ValueError
        An empty window.
    """
    from pygait.urdf import plant_urdf

    if human is None:
        from pygait.model import HumanModel
        from pygait.subject.from_trial import subject_from_trial

        human = HumanModel(subject_from_trial(trial))
    phases_all = trial.phases()
    t0 = float(start) if start is not None else (
        phases_all[0].start if phases_all else float(trial.time[0]))
    t1 = float(end) if end is not None else (
        phases_all[-1].end if phases_all else float(trial.time[-1]))
    if not t1 > t0:
        raise ValueError(f"empty replay window {t0:g}-{t1:g} s")
    n = int(np.floor((t1 - t0) * RATE_HZ + 1e-6)) + 1
    time = t0 + np.arange(n) / RATE_HZ

    q_coord, v_coord = trial.state_at(time)
    data = human.model.createData()
    if floor_offset is None:
        floor_offset = -_floor_height(trial, human, time, human.from_coordinates(q_coord), data)
    q_coord[:, COORDINATES.index("pelvis_ty")] += floor_offset
    q_pin = human.from_coordinates(q_coord)
    q = human.to_coordinates(q_pin)
    v = human.to_coordinates(human.from_coordinates(v_coord))
    moments = np.asarray(trial.moments_at(time))
    tau = moments[:, 3:].copy()
    points = np.array([human.contact_positions(qp, data) for qp in q_pin])

    grf = np.zeros((n, 4, 2))
    for side, (heel, toe) in FOOT_POINTS.items():
        g = trial.grf[side]
        fx = np.interp(time, g.time, g.force[:, 0])
        fz = np.interp(time, g.time, g.force[:, 2])
        cop = np.interp(time, g.time, g.cop[:, 0])
        span = points[:, toe, 0] - points[:, heel, 0]
        w_toe = np.clip((cop - points[:, heel, 0]) / np.where(np.abs(span) > 1e-6, span, 1.0),
                        0.0, 1.0)
        grf[:, heel, 0], grf[:, heel, 1] = (1 - w_toe) * fx, (1 - w_toe) * fz
        grf[:, toe, 0], grf[:, toe, 1] = w_toe * fx, w_toe * fz

    phases = phase_dicts(phases_all, t0, t1)
    subject = human.subject
    return WalkResult(
        time=time, q=q, v=v, tau=tau, tau_passive=np.zeros_like(tau), grf=grf, points=points,
        phase_index=_phase_index(time, phases), solve_ms=np.zeros(0), solve_ok=np.zeros(0, bool),
        urdf=human.urdf or plant_urdf(subject), phases=phases, references=[],
        summary={"status": "ok", "source": "replay", "trial": trial.name},
        subject={"name": subject.name, "mass": subject.mass, "height": subject.height,
                 "segments": subject.summary()},
        params={}, settings={"source": "replay", "trial": trial.name, "rate_hz": RATE_HZ,
                             "start": t0, "end": t1, "floor_offset_m": float(floor_offset),
                             "coordinates": list(COORDINATES)},
        status="ok", message=f"replay of measured trial {trial.name}",
    )


def _first_ssp_start(result) -> float:
    for p in result.phases:
        if p.get("kind") == "ssp":
            return float(p["start"])
    return float(result.time[0])


def time_offset(result, trial) -> float:
    """``dt`` such that ``trial time = result time + dt`` aligns their first single supports.

    The result's first SSP start (its first sample if it has none) is matched with the start
    of the trial's first complete SSP (:meth:`~pygait.data.Trial.first_ssp_dsp`; the trial's
    first sample if it has none). A replay of the same trial gives 0.

    Parameters
    ----------
    result : WalkResult
        The simulated walk.
    trial : pygait.data.Trial
        The measured trial.

    Returns
    -------
    float
        Offset, s.
    """
    from pygait.core.errors import DataError

    try:
        t_trial = float(trial.first_ssp_dsp()[0].start)
    except DataError:
        t_trial = float(trial.time[0])
    return t_trial - _first_ssp_start(result)


def align_to_trial(result, trial) -> tuple[float, float]:
    """Time and forward offsets that align a trial with a result at their first SSP.

    Parameters
    ----------
    result : WalkResult
        The simulated walk.
    trial : pygait.data.Trial
        The measured trial.

    Returns
    -------
    dt, dx : float
        ``trial time = result time + dt`` (:func:`time_offset`), and
        ``result pelvis_tx = trial pelvis_tx + dx`` at the aligned instant.
    """
    dt = time_offset(result, trial)
    t_sim = _first_ssp_start(result)
    x_sim = float(np.interp(t_sim, result.time, result.q[:, 0]))
    q_tr, _ = trial.state_at(float(np.clip(t_sim + dt, trial.time[0], trial.time[-1])))
    return dt, x_sim - float(q_tr[0])
