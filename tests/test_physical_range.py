"""Estimates outside their physical range (issue #12 item 4): what noise explains is
clipped and flagged, carried downstream and into the reports; what no noise explains
raises, naming the dataset and what to check."""

from __future__ import annotations

import json
import shutil
from functools import lru_cache
from pathlib import Path

import pytest
from conftest_bench import RAW

from hafo_id.bench import Effects, MotorTruth, PumpTruth, record_dynamometer, record_pump_stand
from hafo_id.diagnose.jobs import baseline_spec, lift_parameters
from hafo_id.identify import NonPhysicalEstimate, physical_entry
from hafo_id.identify.leakage import identify_leakage
from hafo_id.identify.motor import identify_motor
from hafo_id.identify.pump import identify_pump
from hafo_id.parameters import load_parameters
from hafo_id.parameters.spec import clip_to_range

PUMP_ID = "pump-tfh040-bench"
LIFT_ID = "lift-hafo-bench"
#: the flow meter reads 0.4 % high (within its +-0.5 % accuracy)
FLOW_GAIN_ERROR = 0.004


@lru_cache(maxsize=4)
def gain_record(dataset_id: str = PUMP_ID):
    """A pump with (almost) no volumetric loss, measured by a flow meter reading 0.4 %
    high: the thesis's flow-speed slope / D comes out above 1."""
    truth = PumpTruth(speed_loss=0.0, leak_hp=1e-19, compression_loss=1e-13)
    rec = record_pump_stand(truth, seed=3, dataset_id=dataset_id,
                            effects=Effects(temperature=False, calibration_gain=False))
    for run in rec.runs:
        run.columns["flow_cc_min"] = run.columns["flow_cc_min"] * (1.0 + FLOW_GAIN_ERROR)
    return rec


@pytest.fixture(scope="module")
def lift():
    """The bundled lift test, ingested (SI position, velocity and pressure)."""
    from hafo_id.io.ingest import build_dataset
    from hafo_id.io.validate import check_dataset

    known = {p.name: ("lift_test" if p.name == LIFT_ID else "other") for p in RAW.iterdir() if p.is_dir()}
    known |= {"dyno-maxon-370426-bench": "dynamometer", PUMP_ID: "pump_stand"}
    return build_dataset(check_dataset(RAW / LIFT_ID, known))


@pytest.fixture(scope="module")
def gain_pump():
    doc, _ = identify_pump([gain_record().to_dataset()])
    return json.loads(json.dumps(doc, allow_nan=False))


def test_eta_vol_above_one_from_flow_meter_gain_is_clipped_and_flagged(gain_pump):
    eta = gain_pump["parameters"]["eta_vol"]
    assert eta["raw_value"] > 1.002  # the estimate is kept
    assert eta["clipped"] is True and eta["value"] == 1.0  # what downstream models use
    assert eta["stderr"] is not None and eta["raw_value"] - 1 > 3 * eta["stderr"]  # not noise alone: the gain
    assert any("eta_vol" in f and "clipped" in f and "raw 1.00" in f for f in gain_pump["flags"])
    assert eta["flags"] and "flow" in eta["flags"][0]
    # the model-based nominal efficiency and the Hagen-Poiseuille coefficient alike
    nom = gain_pump["parameters"]["eta_vol_nominal"]
    assert nom["clipped"] and nom["value"] == 1.0 and nom["raw_value"] > 1.0
    assert gain_pump["parameters"]["k_HP"]["value"] >= 0.0
    assert gain_pump["parameters"]["eta_total_nominal"]["value"] <= nom["value"]


def test_lift_parameters_load_from_a_clipped_pump(gain_pump, lift):
    params = lift_parameters(lift.metadata_si, gain_pump)
    assert params.pump_volumetric_efficiency == 1.0
    assert params.pump_total_efficiency <= params.pump_volumetric_efficiency
    assert any(f.startswith("pump_volumetric_efficiency (from the pump stage") and "clipped" in f
               for f in params.flags)
    # an unclipped estimate slightly above 1 (an older pump document) is clipped at loading
    raw = json.loads(json.dumps(gain_pump))
    for newer in ("eta_vol_nominal", "eta_mech_nominal"):  # the lift model prefers them (eq. 2.15)
        raw["parameters"].pop(newer)
    ev = raw["parameters"]["eta_vol"]
    ev["value"] = ev.pop("raw_value")
    ev.pop("clipped"), ev.pop("flags")
    params = lift_parameters(lift.metadata_si, raw)
    assert params.pump_volumetric_efficiency == 1.0
    assert any("parameter pump_volumetric_efficiency clipped" in f for f in params.flags)


def test_eta_vol_no_noise_explains_raises_naming_the_dataset():
    """A displacement of 0.3 cc/rev in dataset.yaml for a 0.4 cc/rev pump: eta_vol 1.33."""
    rec = record_pump_stand(PumpTruth(), seed=5, dataset_id="pump-wrong-displacement",
                            effects=Effects(temperature=False))
    rec.metadata["pump"]["displacement_cc_rev"] = 0.3
    with pytest.raises(NonPhysicalEstimate) as err:
        identify_pump([rec.to_dataset()])
    msg = str(err.value)
    assert "pump-wrong-displacement" in msg and "pump stage" in msg and "eta_vol" in msg
    assert "1.3" in msg and "±" in msg
    assert "flow meter" in msg and "displacement in dataset.yaml" in msg


def test_loader_clips_what_noise_explains_and_refuses_the_rest():
    entry = {"value": 1.003, "stderr": 2e-4, "allowance": 0.005, "source": "pump stage (dataset X)"}
    p = load_parameters("prototype", {"pump_volumetric_efficiency": entry})
    assert p.pump_volumetric_efficiency == 1.0 and "dataset X" in p.flags[0]
    assert p.replace(piston_mass_kg=0.1).pump_volumetric_efficiency == 1.0
    with pytest.raises(ValueError, match=r"pump_volumetric_efficiency = 1\.3 .*dataset X"):
        load_parameters("prototype", {"pump_volumetric_efficiency": entry | {"value": 1.3}})
    with pytest.raises(ValueError, match="non-physical parameter pump_volumetric_efficiency"):
        load_parameters("prototype", {"pump_volumetric_efficiency": 1.003})  # says nothing about noise
    # eqs 2.15-2.16: total above volumetric efficiency within their noise -> clipped
    p = load_parameters("prototype", {
        "pump_volumetric_efficiency": {"value": 0.99, "stderr": 1e-3},
        "pump_total_efficiency": {"value": 0.992, "stderr": 1e-3}})
    assert p.pump_total_efficiency == p.pump_volumetric_efficiency == 0.99
    assert any("eqs 2.15-2.16" in f for f in p.flags)
    with pytest.raises(ValueError, match="total efficiency exceeds volumetric efficiency"):
        load_parameters("prototype", {
            "pump_volumetric_efficiency": {"value": 0.90, "stderr": 1e-3},
            "pump_total_efficiency": {"value": 0.95, "stderr": 1e-3}})


def test_the_rule():
    assert clip_to_range("pump_volumetric_efficiency", 1.004, 1e-4, 0.005).clipped
    assert not clip_to_range("pump_volumetric_efficiency", 1.004, 1e-4, 0.0).explained
    assert clip_to_range("pump_volumetric_efficiency", 1.004, 2e-3).clipped  # 3 sigma
    c = clip_to_range("cylinder_leak_area_m2", -1e-9, 1e-9)
    assert c.clipped and c.value == 0.0
    # a friction of exactly 0 is on its bound, inside the range
    c = clip_to_range("motor_friction_torque_Nm", 0.0, None)
    assert c.explained and not c.clipped and c.value == 0.0
    # a resistance must be > 0: no value on the bound may be used, whatever the noise
    assert not clip_to_range("motor_resistance_ohm", 0.0, 1.0).explained
    entry = {"value": -0.2, "stderr": 0.01, "unit": "ohm"}
    with pytest.raises(NonPhysicalEstimate, match=r"motor stage, dataset D.*check the current channel"):
        physical_entry(entry, "motor_resistance_ohm", name="resistance", stage="motor", dataset="D",
                       check="the current channel")


def test_fitted_friction_of_zero_is_flagged_and_passes():
    """A fit whose friction ends on its bound 0 is flagged as on its bound, not
    clipped, and loads into the model; a frictionless drive passes the motor stage."""
    import lmfit
    import numpy as np

    from hafo_id.identify import fit_flags

    x = np.linspace(0.0, 1.0, 20)
    params = lmfit.Parameters()
    params.add("friction_coulomb", value=0.01, min=0.0, max=0.1)
    params.add("slope", value=1.0)
    result = lmfit.minimize(lambda p: p["friction_coulomb"] + p["slope"] * x - (2.0 * x - 0.01), params,
                            method="least_squares")
    assert result.params["friction_coulomb"].value == pytest.approx(0.0, abs=1e-6)
    flags = fit_flags(result)
    assert any("friction_coulomb on its lower bound" in f for f in flags)
    entry = {"value": 0.0, "stderr": None, "unit": "N m"}
    physical_entry(entry, "motor_friction_torque_Nm", name="friction_coulomb", stage="motor",
                   dataset="D", flags=flags)
    assert entry == {"value": 0.0, "stderr": None, "unit": "N m"}
    assert load_parameters("prototype", {"motor_friction_torque_Nm": 0.0}).motor_friction_torque_Nm == 0.0
    rec = record_dynamometer(MotorTruth(friction_coulomb=0.0), seed=0, dataset_id="dyno-no-friction")
    doc, _ = identify_motor([rec.to_dataset()])
    assert doc["parameters"]["friction_coulomb"]["value"] >= 0.0
    assert not any("clipped" in f for f in doc["flags"])


def test_transient_parameter_on_its_bound_stays_in_range():
    from hafo_id.diagnose.candidates import candidate_parameters
    from hafo_id.effects import get_effect
    from hafo_id.identify.transient import BASELINE_FREE

    for fps in [BASELINE_FREE, *candidate_parameters().values()]:
        for fp in fps:
            for u in fp.bounds_u():
                x = fp.from_u(u)
                assert fp.lower <= x <= fp.upper, fp.key
                if fp.effect and fp.effect != "sensor":
                    get_effect(fp.effect).resolve({fp.name: x})


def test_leakage_with_the_clipped_pump_and_a_pump_no_noise_explains(gain_pump, lift):
    doc, runs, _ = identify_leakage([lift], {LIFT_ID: gain_pump})
    # the joint model's efficiency at the lift's operating points is above 1 too: capped at D w
    assert runs["pump_flow_clipped"].any()
    assert any("volumetric efficiency" in f and "clipped" in f for f in doc["flags"])
    assert all(p["value"] >= 0 for k, p in doc["parameters"].items() if k.startswith("orifice_area_0"))
    half = {"datasets": ["pump-x"], "parameters": {"eta_vol": {"value": 0.5, "stderr": 1e-3}}}
    with pytest.raises(NonPhysicalEstimate, match=rf"leakage stage, dataset {LIFT_ID}.*rod area"):
        identify_leakage([lift], {LIFT_ID: half})


@pytest.mark.workflow
def test_workflow_through_pump_and_leakage_to_the_lift_model(tmp_path):
    """The bundled raw directory with its pump dataset replaced by one whose eta_vol
    comes out above 1: the pump and leakage jobs complete and the lift model loads."""
    import numpy as np
    from test_workflow import snakemake

    from hafo_id.identify.transient import prepare_runs, simulate_runs
    from hafo_id.io.dataset import load_processed

    raw = tmp_path / "raw"
    for name in ("dyno-maxon-370426-bench", LIFT_ID):
        shutil.copytree(RAW / name, raw / name)
    rec = gain_record()
    rec.metadata.update({k: v for k, v in _bundled_pump_metadata().items() if k not in rec.metadata})
    rec.write(raw)
    target = tmp_path / "p" / "identified" / "leakage" / f"{LIFT_ID}.json"
    snakemake(tmp_path, str(target))
    pump = json.loads((tmp_path / "p" / "identified" / "pump" / f"{PUMP_ID}.json").read_text())
    leak = json.loads(target.read_text())
    assert pump["parameters"]["eta_vol"]["clipped"] and pump["parameters"]["eta_vol"]["value"] == 1.0
    ds = load_processed(tmp_path / "p" / LIFT_ID)
    params = lift_parameters(ds.metadata_si, pump)
    assert params.pump_volumetric_efficiency == 1.0 and params.flags
    spec = baseline_spec(params, leak)
    runs = prepare_runs([ds])[:1]
    (sim,) = simulate_runs(spec, [spec.u0()], runs, n_jobs=1)[0]
    assert sim is not None and np.all(np.isfinite(sim[0]))


def _bundled_pump_metadata() -> dict:
    import yaml

    return yaml.safe_load((RAW / PUMP_ID / "dataset.yaml").read_text())


def test_reports_show_clipped_values(tmp_path):
    """Both reports mark a clipped value and give the raw estimate: the pump's own
    parameter table and the transient stage's lift-model inputs."""
    import pypdf
    from test_report import CONFIG, populate

    from hafo_id.report.build import build_dataset_report, build_validation_report

    processed, reports = populate(tmp_path)
    ident = processed / "identified"
    pump = json.loads((ident / "pump.json").read_text())
    msg = ("parameter eta_vol clipped to its physical range (0, 1]: raw 1.0032 ± 0.0011 exceeds 1 by 0.0032; "
           "used 1 (within what noise can produce: max(3 σ, flow and speed gain accuracy ±0.5 %) = 0.005)")
    pump["parameters"]["eta_vol"] = {"value": 1.0, "raw_value": 1.0032, "stderr": 0.0011, "unit": "1",
                                     "clipped": True, "flags": [msg]}
    pump["flags"] = [msg]
    (ident / "pump.json").write_text(json.dumps(pump))
    tr = json.loads((ident / "transient.json").read_text())
    tr["inputs"] = {"pump_volumetric_efficiency": {
        "value": 1.0, "unit": "1", "clipped": True, "source": "the pump stage (dataset pump-example)",
        "flags": [f"pump_volumetric_efficiency (from the pump stage): {msg}"]}}
    (ident / "transient.json").write_text(json.dumps(tr))

    def text(pdf: Path) -> str:
        return " ".join(" ".join(p.extract_text().split()) for p in pypdf.PdfReader(pdf).pages)

    val = text(build_validation_report(processed, reports, CONFIG, reports / "validation-report.pdf"))
    ds = text(build_dataset_report(processed, reports, "pump-example", CONFIG, reports / "datasets" / "pump.pdf"))
    for t in (val, ds):
        assert "raw estimate 1.00" in t and "clipped to its physical range" in t
    assert "pump_volumetric_efficiency" in val and "input from an earlier stage" in val
