"""Passive-parameter identification (Sec. 2.2, Eq. 2.6)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pygait.cli import main

TRIAL = "gait10dof18musc-subject01"


def test_vector_roundtrip_and_bounds():
    from pygait.analysis.identify import VARIABLES, X_LOWER, from_vector, to_vector
    from pygait.plant.parameters import DEG, table_2_3

    start = table_2_3()
    x = to_vector(start)
    assert x.shape == (len(VARIABLES),) and np.all((x >= X_LOWER) & (x <= 0.0))
    back = from_vector(x, start)
    assert back.joints["ankle"].stiffness == pytest.approx(start.joints["ankle"].stiffness)
    assert back.toe.vertical_damping == pytest.approx(start.toe.vertical_damping)
    top = from_vector(np.zeros(len(VARIABLES)), start)  # Table 2.2 upper bounds
    assert top.joints["hip"].stiffness * DEG == pytest.approx(5.0)
    assert top.joints["knee"].damping * DEG == pytest.approx(3.0)
    assert top.heel.vertical_stiffness == pytest.approx(130000.0)
    assert top.toe.horizontal_damping == pytest.approx(50000.0)
    # out-of-range requests are clipped into the box, never rejected
    assert from_vector(np.full(len(VARIABLES), 3.0), start).heel.vertical_damping == 50000.0


def test_load_dependent_vector_roundtrip():
    from pygait.analysis.identify import (
        UNLOADED_VARIABLES,
        VARIABLES,
        from_vector,
        load_dependent_start,
        to_vector,
    )
    from pygait.plant.parameters import DEG, table_2_3, table_2_3_load_dependent

    start = table_2_3_load_dependent()
    x = to_vector(start)
    assert x.shape == (len(VARIABLES) + len(UNLOADED_VARIABLES),)
    back = from_vector(x, start)
    assert back.load_dependent
    # Table 2.3's stance values are the loaded ones, its swing values the unloaded ones
    assert back.joints["ankle"].damping * DEG == pytest.approx(2.205)
    assert back.unloaded["ankle"].damping * DEG == pytest.approx(0.0643)
    assert back.unloaded["hip"].stiffness * DEG == pytest.approx(0.741)
    # the 14-vector gives a load-independent set
    assert not from_vector(x[:len(VARIABLES)], start).load_dependent
    with pytest.raises(ValueError, match="entries"):
        from_vector(x[:5], start)
    made = load_dependent_start(table_2_3())
    assert made.load_dependent and made.joints == table_2_3().joints


def test_fall_gives_large_finite_cost(shared_data):
    """A parameter set that collapses the walker must cost much more, and stay finite."""
    from pygait.analysis.identify import VARIABLES, X_LOWER, Identification, to_vector
    from pygait.analysis.openloop import select_window
    from pygait.data import Trial
    from pygait.model import HumanModel
    from pygait.plant.parameters import table_2_3
    from pygait.subject.from_trial import subject_from_trial

    trial = Trial.load(shared_data / TRIAL)
    human = HumanModel(subject_from_trial(trial))
    ssp, dsp = select_window(trial)
    problem = Identification(trial, human, ssp, dsp, table_2_3(), progress=lambda m: None)
    x_soft = np.full(len(VARIABLES), X_LOWER)  # no joint springs, a ground like a sponge
    r_soft = problem.residuals(x_soft)
    r_start = problem.residuals(to_vector(table_2_3()))
    assert np.all(np.isfinite(r_soft))
    assert r_soft @ r_soft > 2.0 * (r_start @ r_start)
    assert problem.sims == 2


@pytest.mark.slow
def test_identify_short_run_decreases_cost(shared_data, tmp_path):
    """A real, short identification (one Gauss-Newton step on the 20 variables of the
    load-dependent impedance) lowers Eq. 2.6."""
    out = tmp_path / "params.json"
    summary = tmp_path / "id.json"
    rc = main(["identify", "--trial", str(shared_data / TRIAL), "--out", str(out),
               "--json", str(summary), "--max-sims", "24"])
    assert rc == 0
    s = json.loads(summary.read_text())
    assert s["simulations"] <= 24 and s["impedance"] == "load"
    assert s["cost_after"]["both"] < s["cost_before"]["both"]
    for key in ("params", "rmse_deg_before", "rmse_deg_after", "wall_time_s", "simulations"):
        assert key in s
    # the written file is what openloop --params reads
    from pygait.plant.parameters import PlantParameters, load_parameter_sets

    sets, _ = load_parameter_sets(str(out))
    assert isinstance(sets, PlantParameters) and sets.load_dependent
    assert json.loads(out.read_text())["identification"]["simulations"] == s["simulations"]


def test_identify_bad_input_exits_2(shared_data, tmp_path, capsys):
    rc = main(["identify", "--trial", str(shared_data / TRIAL), "--out",
               str(tmp_path / "p.json"), "--start", "0.2", "--end", "0.7"])
    assert rc == 2
    assert "no complete single support" in capsys.readouterr().err
    rc = main(["identify", "--trial", str(shared_data / TRIAL), "--out",
               str(tmp_path / "missing" / "p.json")])
    assert rc == 2


def test_vertical_contact_springs_must_carry_the_body():
    """The one raised Table 2.2 bound: half the body weight on one point sinks <= 1 cm."""
    from pygait.analysis.identify import (
        MAX_STATIC_SINK,
        X_LOWER,
        from_vector,
        lower_bounds,
        to_vector,
        variables,
    )
    from pygait.plant.parameters import table_2_3_load_dependent

    weight = 72.6 * 9.81
    for load_dependent in (False, True):
        lower = lower_bounds(load_dependent, weight)
        names = [n for n, _ in variables(load_dependent)]
        raised = [n for n, lo in zip(names, lower, strict=True) if lo > X_LOWER]
        assert raised == ["heel.vertical_stiffness", "toe.vertical_stiffness"]
    start = table_2_3_load_dependent()
    at_bound = from_vector(np.maximum(np.full(to_vector(start).size, X_LOWER), lower), start)
    assert at_bound.heel.vertical_stiffness * MAX_STATIC_SINK == pytest.approx(0.5 * weight)


def test_each_phase_protocol_is_both_single_phase_problems(shared_data):
    """``phase="each"``: one set, the SSP and the DSP each from its own measured start; its
    residuals are those of the two single-phase problems, one penalty entry per run."""
    from pygait.analysis.identify import Identification, to_vector
    from pygait.analysis.openloop import select_window
    from pygait.data import Trial
    from pygait.model import HumanModel
    from pygait.plant.parameters import table_2_3_load_dependent
    from pygait.subject.from_trial import subject_from_trial

    trial = Trial.load(shared_data / TRIAL)
    human = HumanModel(subject_from_trial(trial))
    ssp, dsp = select_window(trial)
    start = table_2_3_load_dependent()
    x = to_vector(start)
    problems = {ph: Identification(trial, human, ssp, dsp, start, progress=lambda m: None,
                                   phase=ph) for ph in ("each", "ssp", "dsp")}
    r_each = problems["each"].residuals(x)
    r_ssp, r_dsp = problems["ssp"].residuals(x), problems["dsp"].residuals(x)
    joined = np.concatenate([r_ssp[:-1], r_dsp[:-1], r_ssp[-1:], r_dsp[-1:]])
    assert np.array_equal(r_each, joined)
    assert problems["each"].sims == 1
    with pytest.raises(ValueError, match="phase must be"):
        Identification(trial, human, ssp, dsp, start, phase="all")
