"""The lift model takes the characterised motor and pump (issue #14 item 2): the motor
stage's resistance, torque constant and friction, the pump stage's efficiencies at
nominal conditions (eq. 2.15), with their stderr and where they come from; no
datasheet copies and no efficiency above 1."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import pytest
from conftest_bench import CLEAN, bench_dataset

from hafo_id.diagnose.jobs import characterised_parts, characterization_block, lift_parameters
from hafo_id.identify.motor import identify_motor
from hafo_id.parameters import load_parameters

#: the lift rig's metadata (SI) as a lift test gives it (only what the test needs)
META_SI = {"motor": {"supply_voltage_V": 24.0}}


@pytest.fixture(scope="module")
def motor_doc():
    """The motor stage on a dynamometer record of a motor whose winding resistance is
    0.80 ohm, not the datasheet's 0.567 ohm (plus the drive's 0.15 ohm)."""
    ds, truth = bench_dataset("dynamometer", seed=2, truth={"resistance_motor": 0.80},
                              effects=dict(CLEAN))
    doc, _ = identify_motor([ds])
    return json.loads(json.dumps(doc, allow_nan=False)), truth


def test_the_motor_stage_resistance_reaches_the_lift_model(motor_doc):
    doc, _ = motor_doc
    datasheet = load_parameters("prototype")
    r = doc["parameters"]["resistance"]
    assert r["value"] == pytest.approx(0.80 + 0.15, rel=0.02)  # winding + drive, what the stage sees
    params = lift_parameters(META_SI, None, doc)
    assert params.motor_resistance_ohm == pytest.approx(r["value"], rel=1e-12)
    assert abs(params.motor_resistance_ohm - datasheet.motor_resistance_ohm) > 0.3
    assert params.sources["motor_resistance_ohm"].startswith("the motor stage (dataset dyno-seed-2)")
    fc = doc["parameters"]["friction_coulomb"]["value"]
    assert params.motor_friction_torque_Nm == pytest.approx(fc, rel=1e-12)
    # k is held at the datasheet by the stage: not a characterisation, the datasheet value stays
    assert doc["parameters"]["torque_constant"].get("fixed") == "datasheet"
    assert params.sources["motor_torque_constant_Nm_A"] == datasheet.sources["motor_torque_constant_Nm_A"]
    # the stage fitted R with back-EMF constant = k: the lift model's speed constant is 1/k
    assert params.motor_speed_constant_rad_s_V == pytest.approx(1.0 / params.motor_torque_constant_Nm_A)
    # without a motor document the datasheet values
    assert lift_parameters(META_SI).motor_resistance_ohm == datasheet.motor_resistance_ohm


def test_provenance_of_the_characterised_parts(motor_doc):
    doc, _ = motor_doc
    pump = {"datasets": ["pump-x"], "parameters": {
        "eta_vol": {"value": 0.992, "stderr": 2e-4}, "eta_mech": {"value": 0.70, "stderr": 1e-3},
        "eta_vol_nominal": {"value": 0.985, "stderr": 1e-3}, "eta_mech_nominal": {"value": 0.76, "stderr": 2e-3}}}
    parts = characterised_parts(pump, doc, {"motor": "dyno-seed-2", "pump": "pump-other"})
    params = lift_parameters(META_SI, pump, doc)
    # the efficiencies at nominal conditions (eq. 2.15), not the thesis's slope estimates
    assert params.pump_volumetric_efficiency == 0.985
    assert params.pump_total_efficiency == pytest.approx(0.985 * 0.76)
    se_tot = parts["parameters"]["pump_total_efficiency"]["stderr"]
    assert se_tot == pytest.approx(0.985 * 0.76 * ((1e-3 / 0.985) ** 2 + (2e-3 / 0.76) ** 2) ** 0.5)
    block = characterization_block(params, parts, SimpleNamespace(
        metadata={"characterization": {"motor": "dyno-seed-2", "pump": "pump-other"}}))
    r = block["parameters"]["motor_resistance_ohm"]
    assert (r["stage"], r["entry"], r["dataset"]) == ("motor", "resistance", "dyno-seed-2")
    assert r["stderr"] == doc["parameters"]["resistance"]["stderr"] and r["clipped"] is False
    assert block["parameters"]["pump_volumetric_efficiency"]["entry"] == "eta_vol_nominal"
    assert "motor_torque_constant_Nm_A" in block["not_taken"]
    # the pump document is not of the dataset the lift test names: said
    assert any("pump-other" in f and "pump-x" in f for f in block["flags"])
    assert not any("motor" in f for f in block["flags"])


def test_an_efficiency_above_one_is_clipped_and_flagged_or_refused():
    """A mechanical efficiency a hair above 1 (noise) is clipped to 1: eta_total =
    eta_vol; farther out than noise explains it is refused, naming the stage."""
    pump = {"datasets": ["pump-x"], "parameters": {
        "eta_vol_nominal": {"value": 0.98, "stderr": 1e-3},
        "eta_mech_nominal": {"value": 1.002, "stderr": 1e-3}}}
    params = lift_parameters(META_SI, pump)
    assert params.pump_total_efficiency == params.pump_volumetric_efficiency == 0.98
    assert any("eqs 2.15-2.16" in f and "clipped" in f for f in params.flags)
    pump["parameters"]["eta_mech_nominal"] = {"value": 1.10, "stderr": 1e-3}
    with pytest.raises(ValueError, match="pump stage"):
        lift_parameters(META_SI, pump)
    pump["parameters"]["eta_mech_nominal"] = {"value": 0.75, "stderr": 1e-3}
    pump["parameters"]["eta_vol_nominal"] = {"value": 1.0004, "stderr": 2e-4}
    params = lift_parameters(META_SI, pump)
    assert params.pump_volumetric_efficiency == 1.0
    assert any("parameter pump_volumetric_efficiency clipped" in f for f in params.flags)


def test_the_pump_stages_torque_law_is_the_lift_models_shaft_load():
    """A pump stage with its whole torque law (``T = T_c + b w + D p (1 + f_inf + f_s
    exp(-w/w_s))``): its drag terms and low-speed friction are lift-model parameters,
    eq. 2.16's eta_mech is the law's high-speed pressure part 1/(1 + f_inf) (its stderr
    propagated), and a drag term a hair below 0 (noise) is clipped to 0 and flagged."""
    law = {"torque_coulomb": {"value": 0.0073, "stderr": 1.8e-3},
           "torque_viscous": {"value": -2e-6, "stderr": 1.3e-5},
           "friction_pressure_inf": {"value": 0.27, "stderr": 5.6e-3},
           "friction_pressure_stribeck": {"value": 0.63, "stderr": 1e-2},
           "friction_stribeck_speed": {"value": 76.7, "stderr": 3.2}}
    pump = {"stage": "pump", "datasets": ["pump-x"], "parameters": {
        "eta_vol_nominal": {"value": 0.984, "stderr": 1e-3}, "eta_mech_nominal": {"value": 0.762, "stderr": 1.4e-3},
        **law}}
    parts = characterised_parts(pump, None)
    params = lift_parameters(META_SI, pump)
    assert params.pump_torque_coulomb_Nm == 0.0073
    assert params.pump_torque_viscous_Nm_s_rad == 0.0  # clipped: within 3 stderr of 0
    assert any("pump_torque_viscous_Nm_s_rad" in f and "clipped" in f for f in params.flags)
    assert (params.pump_pressure_friction_stribeck, params.pump_friction_stribeck_speed_rad_s) == (0.63, 76.7)
    eta_mech = params.pump_total_efficiency / params.pump_volumetric_efficiency
    assert eta_mech == pytest.approx(1.0 / 1.27, rel=1e-12)
    tot = parts["parameters"]["pump_total_efficiency"]
    assert tot["eta_mech"]["stderr"] == pytest.approx(5.6e-3 / 1.27**2, rel=1e-12)
    assert tot["eta_mech"]["entry"] == "1/(1 + friction_pressure_inf)"
    # at the stand's nominal speed the law's pressure part is the stage's eta_mech_nominal
    w_nom = params.pump_nominal_speed_rad_s
    f_nom = 1.0 / eta_mech + 0.63 * math.exp(-w_nom / 76.7)
    assert 1.0 / f_nom == pytest.approx(0.762, abs=2e-3)
    # an incomplete law: eq. 2.16 with the nominal efficiency, and said
    del pump["parameters"]["friction_stribeck_speed"]
    parts = characterised_parts(pump, None)
    assert "pump stage torque law" in parts["not_taken"]
    params = lift_parameters(META_SI, pump)
    assert params.pump_torque_coulomb_Nm == 0.0
    assert params.pump_total_efficiency == pytest.approx(0.984 * 0.762)
