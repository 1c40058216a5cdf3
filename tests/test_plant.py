"""The lift-test plant: written apart from the model, physically sound, and its
truth stated in the registry's terms."""

from __future__ import annotations

import ast
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from hafo_id.bench import lift_rig
from hafo_id.bench.lift_rig import Hardware, LiftRig, LiftRigTruth, RunConditions, _poppet_flow
from hafo_id.bench.lift_test import LiftProtocol, plant_source_sha256, record_lift_test
from hafo_id.bench.mapping import classify, effect_sets, mapping_table
from hafo_id.io.units import LBF_N, RPM_RAD_S

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "src" / "hafo_id" / "bench"
MODEL_PACKAGES = ("circuit", "effects", "solvers", "components", "parameters", "identify", "diagnose")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


def test_bench_imports_nothing_of_the_model():
    """No module under bench/ imports the model or the identification (including
    imports inside functions)."""
    offenders = {}
    for path in sorted(BENCH.glob("*.py")):
        bad = {m for m in _imports(path)
               if any(m == f"hafo_id.{p}" or m.startswith(f"hafo_id.{p}.") for p in MODEL_PACKAGES)}
        if bad:
            offenders[path.name] = sorted(bad)
    assert offenders == {}


def _clean_rig(**changes) -> LiftRigTruth:
    """No gas, no friction, no leak: the limit case with a closed form."""
    base = dict(free_gas_fraction=0.0, friction_preload_N=0.0, friction_piston_seal_m2=0.0,
                friction_rod_seal_m2=0.0, friction_viscous_N_s_m=0.0, seal_film_m=1e-9, bypass_gap_m=0.0,
                cap_valve_seat_leak_m3_s_Pa=0.0, line_length_m=0.3)
    base.update(changes)
    return LiftRigTruth(**base)


def test_steady_state_matches_the_closed_form():
    """Frictionless, leak-free, gas-free: at steady lift the piston force balance gives
    p_R = (W + A_C p_C) / A_R (eq. 2.9 with v steady) and the flow balance gives
    v = Q_pump / A_R; the cap pressure sits where the relief valve passes (A_C - A_R) v."""
    hw = Hardware(rig=_clean_rig())
    plant = LiftRig(hw.rig, hw.motor, hw.pump)
    cond = RunConditions(1400, 80, 0.5, 2.0, 40.0, 0.0)
    sig = plant.simulate(cond)
    sel = sig["time_s"] > 1.7
    p_r, p_c = sig["pressure_rod_Pa"][sel].mean(), sig["pressure_cap_Pa"][sel].mean()
    v, w = sig["velocity_m_s"][sel].mean(), sig["motor_speed_rad_s"][sel].mean()
    rig = hw.rig
    weight = 80 * LBF_N + rig.piston_mass_kg * lift_rig.GRAVITY_M_S2
    assert p_r == pytest.approx((weight + rig.area_cap_m2 * p_c) / rig.area_rod_m2, rel=1e-3)
    from hafo_id.bench.pump_stand import pump_flow

    q = float(pump_flow(hw.pump, w, sig["pressure_rod_Pa"][sel].mean() - p_c, hw.pump.viscosity(40.0)))
    assert v == pytest.approx(q / rig.area_rod_m2, rel=5e-3)
    # the relief valve passes the excess (A_C - A_R) v at a pressure just above cracking
    q_relief = _poppet_flow(p_c, rig.cap_valve_cracking_Pa, rig.cap_valve_full_lift_Pa, rig.cap_valve_seat_m,
                            rig.cap_valve_max_lift_m, rig.valve_discharge_coefficient,
                            rig.valve_critical_flow_number, 0.0, hw.pump.density)
    assert q_relief == pytest.approx((rig.area_cap_m2 - rig.area_rod_m2) * v, rel=2e-2)
    # (the soft seat starts to pass a few per cent of the regulation range early)
    ease = 0.05 * rig.cap_valve_full_lift_Pa
    assert rig.cap_valve_cracking_Pa - ease < p_c < rig.cap_valve_cracking_Pa + rig.cap_valve_full_lift_Pa
    assert w == pytest.approx(1400 * RPM_RAD_S, rel=2e-3)


def test_poppet_closed_form_at_full_lift():
    rig = LiftRigTruth()
    dp = rig.cap_valve_cracking_Pa + 3 * rig.cap_valve_full_lift_Pa
    q = _poppet_flow(dp, rig.cap_valve_cracking_Pa, rig.cap_valve_full_lift_Pa, rig.cap_valve_seat_m,
                     rig.cap_valve_max_lift_m, rig.valve_discharge_coefficient, rig.valve_critical_flow_number,
                     0.0, 870.0)
    area = math.pi * rig.cap_valve_seat_m * rig.cap_valve_max_lift_m
    assert q == pytest.approx(rig.valve_discharge_coefficient * area * math.sqrt(2 * dp / 870.0), rel=1e-9)
    # closed below cracking: the seat leak only
    assert _poppet_flow(0.5 * rig.cap_valve_cracking_Pa, rig.cap_valve_cracking_Pa, rig.cap_valve_full_lift_Pa,
                        rig.cap_valve_seat_m, rig.cap_valve_max_lift_m, 0.65, 0.2, 1e-14, 870.0) == pytest.approx(
        1e-14 * 0.5 * rig.cap_valve_cracking_Pa, rel=1e-6)


def test_friction_holds_the_piston_until_breakaway():
    """With a preload friction of F, the piston stays on its stop until the rod pressure
    exceeds (W + F_breakaway)/A_R (the cap side is at tank before lift-off)."""
    rig = _clean_rig(friction_preload_N=60.0, friction_breakaway_ratio=1.5)
    hw = Hardware(rig=rig)
    sig = LiftRig(rig, hw.motor, hw.pump).simulate(RunConditions(800, 55, 0.5, 1.5, 40.0, 0.0))
    moving = np.flatnonzero(sig["velocity_m_s"] > 0)
    k = moving[0]
    weight = 55 * LBF_N + rig.piston_mass_kg * lift_rig.GRAVITY_M_S2
    f_net = rig.area_rod_m2 * sig["pressure_rod_Pa"] - rig.area_cap_m2 * sig["pressure_cap_Pa"] - weight
    # the last sample on the stop is below the breakaway force, the first one moving above
    assert f_net[k - 1] <= 1.5 * 60.0 <= f_net[k]
    assert sig["position_m"][k - 1] == 0.0


def test_gas_dissolves_along_the_session_and_light_loads_rise_later():
    """The bundled reference: the gas content falls run by run (loads hung in increasing
    order), so at every speed the lighter load reaches 95 % of its steady rod pressure later."""
    doc = json.loads((ROOT / "tests" / "truth" / "lift-hafo-bench.json").read_text(encoding="utf-8"))
    gas = [r["free_gas_fraction"] for r in sorted(doc["runs"], key=lambda r: r["order"])]
    assert all(a > b for a, b in zip(gas, gas[1:], strict=False))


def test_mapping_table_is_complete_and_floors_frozen():
    table = mapping_table()["mechanisms"]
    for name, row in table.items():
        assert row["balance"] in {"piston_force", "rod_flow", "cap_flow", "motor_torque", "pressure_measurement",
                                  "position_measurement", "speed_measurement", "current_measurement"}, name
        assert set(row) >= {"plant", "registry", "parameters", "magnitude", "floor", "balance"}
    from hafo_id.effects.registry import get_effect, list_effects  # a test may read the model

    for row in table.values():
        for eff in row["registry"]:
            assert eff in list_effects(), eff
        for key in row["parameters"]:
            eff, par = key.split(".")
            assert par in {p.name for p in get_effect(eff).parameters}, key


def test_reference_truth_in_registry_terms():
    doc = json.loads((ROOT / "tests" / "truth" / "lift-hafo-bench.json").read_text(encoding="utf-8"))
    terms = classify(doc, doc["nominal"])
    assert terms == json.loads(json.dumps(doc["registry_terms"]))
    sets = effect_sets(terms)
    assert sets["truth"] >= {"seal_friction", "speed_dependent_seal_leakage", "motor_torque_limit"}
    assert {"entrained_air", "entrained_air_by_load"} <= sets["truth"]
    assert doc["plant_sha256"] == plant_source_sha256()


def test_every_dataset_records_the_plant_version_and_hash():
    rec = record_lift_test("lift-x", Hardware(), seed=1, protocol=LiftProtocol(speeds_rpm=(800,), loads_lbf=(55,),
                                                                             duration_s=1.2))
    gen = rec.metadata["generator"]
    assert gen["source_sha256"] == plant_source_sha256() and gen["version"]
    assert set(rec.runs[0].columns) == {"time_s", "position_V", "pressure_V", "motor_speed_rpm", "current_A",
                                        "temperature_degC"}


def test_oil_warming_changes_viscosity_run_to_run():
    rig = dataclasses.replace(LiftRigTruth(), external_warming_K_per_run=3.0)
    rec = record_lift_test("lift-w", Hardware(rig=rig), seed=2,
                           protocol=LiftProtocol(speeds_rpm=(800,), loads_lbf=(55, 80, 105), duration_s=1.0))
    temps = [r["temperature_degC"] for r in rec.truth["runs"]]
    assert temps[-1] - temps[0] > 3.0


def test_seal_friction_truth_is_the_registry_law_closest_to_the_plant():
    """Limit case with a closed form: a plant whose seal friction is in the registry's
    family (one pressure coefficient for both seals, no Stribeck rise, no viscous
    part) projects onto exactly its own preload and coefficient; with the plant's
    two coefficients the projection's F_C is not the preload, and the projected law
    reproduces the plant's friction at the steady points on average."""
    from hafo_id.bench.mapping import _friction_projection, plant_friction_at_steady_N, registry_friction_at_steady_N

    proto = LiftProtocol(speeds_rpm=(800, 2000), loads_lbf=(15, 80), duration_s=1.6)
    rig = dataclasses.replace(LiftRigTruth(), friction_preload_N=6.0, friction_piston_seal_m2=3e-6,
                              friction_rod_seal_m2=3e-6, friction_breakaway_ratio=1.0, friction_viscous_N_s_m=0.0)
    doc = record_lift_test("lift-x", Hardware(rig=rig), seed=3, protocol=proto).truth
    f_c, c_p, b = _friction_projection(doc)
    assert f_c == pytest.approx(6.0, rel=1e-6) and c_p == pytest.approx(3e-6, rel=1e-6)
    assert b == pytest.approx(0.0, abs=1e-6)
    terms = classify(doc, doc["nominal"])["seal_friction"]["parameters"]
    assert terms["seal_friction.F_coulomb_N"] == f_c and terms["seal_friction.pressure_coefficient_m2"] == c_p
    two = dataclasses.replace(rig, friction_rod_seal_m2=1e-6, friction_viscous_N_s_m=60.0)
    doc2 = record_lift_test("lift-x", Hardware(rig=two), seed=3, protocol=proto).truth
    f_c2, c_p2, b2 = _friction_projection(doc2)
    assert abs(f_c2 - 6.0) > 0.1 and 1e-6 < c_p2 < 3e-6
    assert registry_friction_at_steady_N(doc2, f_c2, c_p2, b2) == pytest.approx(plant_friction_at_steady_N(doc2),
                                                                                 rel=1e-9)


def test_a_scenario_can_carry_a_worn_seal_on_the_designs_hardware(tmp_path):
    """``draw_scenario(id, mechanisms, channel_set)`` keeps the drawn hardware (the seed's
    motor, pump and rig but for the mechanism) and puts a worn seal's film leak above its
    floor, at most 4x: the records of benchmarks/registry_effects.py."""
    from hafo_id.bench.scenarios import draw_scenario, write_scenario

    drawn, worn = draw_scenario("mc-000"), draw_scenario("mc-000", ("seal_film_leakage",), "all")
    assert dataclasses.asdict(drawn.hardware.pump) == dataclasses.asdict(worn.hardware.pump)
    assert drawn.hardware.rig.bore_m == worn.hardware.rig.bore_m
    assert worn.hardware.rig.seal_film_m > 3 * drawn.hardware.rig.seal_film_m
    assert worn.nominal["seal_film_leakage"] is False and worn.channel_set == "all"
    film = write_scenario(worn, tmp_path)["mechanisms"]["seal_film_leakage"]
    floor = mapping_table()["mechanisms"]["seal_film_leakage"]["floor"]
    assert film["status"] == "truth" and floor < film["magnitude"] < 4 * floor * 1.3
    with pytest.raises(ValueError, match="unknown mechanism"):
        draw_scenario("mc-000", ("worn_pump",))
