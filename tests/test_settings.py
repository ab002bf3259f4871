"""Settings: checked in one place, read from TOML or a walk JSON, written back losslessly."""

import json

import pytest

from pygait.control.laguerre import Laguerre
from pygait.control.settings import (
    DoubleSupportSettings,
    PDSettings,
    SimulationSettings,
    SingleSupportSettings,
    SolverSettings,
    WalkSettings,
    load_settings,
)
from pygait.core.errors import InputError


def test_defaults_round_trip_through_their_plain_form():
    settings = WalkSettings()
    plain = settings.to_dict()
    assert set(plain) == {"ssp", "dsp", "pd", "solver", "simulation"}
    assert plain["ssp"]["basis"] == {"a": 0.9, "order": 6}
    assert plain["dsp"]["max_moments"] == [0.367, 0.294, 0.176, 0.176]  # m g L
    assert WalkSettings.from_dict(json.loads(json.dumps(plain))) == settings
    changed = WalkSettings.from_dict({"dsp": {"lead_knee_max_deg": 30, "end_range": [0.8, 1.4]},
                                      "solver": {"max_iter": 4}})
    assert changed.dsp.lead_knee_max_deg == 30.0 and changed.dsp.end_range == (0.8, 1.4)
    assert changed.solver.max_iter == 4 and changed.ssp == settings.ssp
    assert WalkSettings.from_dict(changed.to_dict()) == changed
    # what a partial update leaves out is its base's
    again = WalkSettings.from_dict({"pd": {"hat_kp": 1000}}, changed)
    assert again.pd.hat_kp == 1000.0 and again.solver.max_iter == 4


def test_the_controller_has_at_most_fifteen_settings():
    parts = (SingleSupportSettings, DoubleSupportSettings, PDSettings, SolverSettings)
    count = sum(len(WalkSettings().to_dict()[p]) for p in ("ssp", "dsp", "pd", "solver"))
    assert len(parts) == 4 and count <= 15


@pytest.mark.parametrize("data, named", [
    ({"ssp": {"max_moments": [200, 150, 150]}}, "ssp.max_moments"),
    ({"ssp": {"max_moments": [200, 150, 0, 80]}}, "ssp.max_moments"),
    ({"ssp": {"max_moments": "200,150,150,80"}}, "ssp.max_moments"),
    ({"ssp": {"touchdown_band": -0.01}}, "ssp.touchdown_band"),
    ({"ssp": {"touchdown_band": float("nan")}}, "ssp.touchdown_band"),
    ({"ssp": {"basis": {"a": 1.2, "order": 6}}}, "ssp.basis.a"),
    ({"ssp": {"basis": {"a": 0.9, "order": 0}}}, "ssp.basis.order"),
    ({"dsp": {"lead_knee_max_deg": 0}}, "dsp.lead_knee_max_deg"),
    ({"dsp": {"min_lead_load": 1.5}}, "dsp.min_lead_load"),
    ({"dsp": {"end_range": [1.2, 1.5]}}, "dsp.end_range"),
    ({"dsp": {"end_range": [0.7]}}, "dsp.end_range"),
    ({"pd": {"hat_kp": -1}}, "pd.hat_kp"),
    ({"pd": {"knee_ramp": 0}}, "pd.knee_ramp"),
    ({"pd": {"knee_kd": "fast"}}, "pd.knee_kd"),
    ({"solver": {"max_iter": 0}}, "solver.max_iter"),
    ({"solver": {"max_iter": 2.5}}, "solver.max_iter"),
    ({"solver": {"effort_weight": float("inf")}}, "solver.effort_weight"),
    ({"simulation": {"overrun": 0.5}}, "simulation.overrun"),
    ({"simulation": {"fall_height": True}}, "simulation.fall_height"),
    ({"simulation": {"compiled": "yes"}}, "simulation.compiled"),
    ({"ssp": {"no_such": 1}}, "ssp.no_such"),
    ({"pdd": {}}, "pdd"),
    ({"ssp": 3}, "settings.ssp"),
])
def test_a_bad_setting_is_refused_and_named(data, named):
    with pytest.raises(InputError, match=named.replace(".", r"\.")):
        WalkSettings.from_dict(data)


def test_the_dataclasses_check_their_values_when_made():
    with pytest.raises(InputError, match="ssp.touchdown_band"):
        SingleSupportSettings(touchdown_band=0.0)
    with pytest.raises(InputError, match="solver.max_iter"):
        SolverSettings(max_iter=-1)
    with pytest.raises(InputError, match="simulation.tolerance"):
        SimulationSettings(tolerance=0.0)
    with pytest.raises(InputError, match="settings.pd"):
        WalkSettings(pd=SolverSettings())
    assert SingleSupportSettings(basis={"a": 0.8, "order": 5}).basis == Laguerre(0.8, 5)


def test_settings_load_from_toml_and_from_a_walk_json(tmp_path):
    toml = tmp_path / "s.toml"
    toml.write_text("[solver]\nmax_iter = 3\n\n[dsp]\nlead_knee_max_deg = 30.0\n")
    settings = load_settings(toml)
    assert settings.solver.max_iter == 3 and settings.dsp.lead_knee_max_deg == 30.0
    walk = tmp_path / "walk.json"
    walk.write_text(json.dumps({"status": "ok", "settings": settings.to_dict()}))
    assert load_settings(walk) == settings
    bad = tmp_path / "bad.toml"
    bad.write_text("[solver]\nmax_iter = 0\n")
    with pytest.raises(InputError, match=r"bad\.toml: solver\.max_iter"):
        load_settings(bad)
    broken = tmp_path / "broken.toml"
    broken.write_text("[solver\n")
    with pytest.raises(InputError, match="not a settings file"):
        load_settings(broken)
    with pytest.raises(InputError, match="not found"):
        load_settings(tmp_path / "missing.toml")
