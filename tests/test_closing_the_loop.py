"""Closing the loop on data with undeclared effects, through the workflow.

The virtual rig records lift tests whose truth holds an effect the starting model
(the thesis's) does not declare; the whole chain — ingestion, motor, pump and
leakage stages, transient fit, diagnosis — runs through Snakemake with
``--config raw_dir=...`` on a temporary raw directory, and the diagnoses must

* select the injected effect (alone, or both of two), with its parameters within
  their stated uncertainty of the truth or within 25 %;
* leave the held-out error well below the baseline's: at most half of it (the
  bar: every effect here is sized as a lab would care about it, and moves the
  held-out NRMSE by far more than the few per cent a correct model fluctuates);
* select nothing on clean data (no false discoveries, three seeds);
* with an effect outside the registry (a pressure-transducer lag), claim nothing
  as significant, and report the residual as unexplained with its signature.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from model_bench import BENCH_PUMP, record_lift_test
from model_bench import LiftTruth as _LiftTruth

ROOT = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.slow, pytest.mark.workflow]

#: the lift rig's pump as the pump stage identifies it on the ``pump-test`` record these
#: lift tests' characterization names (seed 12; the lift model takes its torque law,
#: docs/model.md "Characterised parts"): the records are made with that law, so that
#: the bench's lift model is the right model of its records
PUMP_TEST = {**BENCH_PUMP, "pump_total_efficiency": 0.992 / 1.2719, "pump_torque_coulomb_Nm": 0.01197,
             "pump_torque_viscous_Nm_s_rad": 2.98e-5, "pump_pressure_friction_stribeck": 0.641,
             "pump_friction_stribeck_speed_rad_s": 74.7}


def LiftTruth(parameters=None, **kw):  # noqa: N802 - the bench's LiftTruth with this pump
    return _LiftTruth(parameters={**PUMP_TEST, **(parameters or {})}, **kw)


SCENARIOS = {
    "lift-friction": (LiftTruth(effects={"seal_friction": {"F_coulomb_N": 40.0}}),
                      {"seal_friction": {"F_coulomb_N": 40.0}}),
    "lift-air": (LiftTruth(effects={"entrained_air": {"alpha": 0.002}}),
                 {"entrained_air": {"alpha": 0.002}}),
    "lift-laminar": (LiftTruth(parameters={"cylinder_leak_area_m2": 3e-8},
                               effects={"laminar_leakage": {"coefficient_m3_s_Pa": 3e-12}}),
                     {"laminar_leakage": {"coefficient_m3_s_Pa": 3e-12}}),
    "lift-speedloss": (LiftTruth(effects={"speed_proportional_flow_loss": {"loss_fraction": 0.15}}),
                       {"speed_proportional_flow_loss": {"loss_fraction": 0.15}}),
    "lift-two": (LiftTruth(effects={"seal_friction": {"F_coulomb_N": 40.0},
                                    "entrained_air": {"alpha": 0.002}}),
                 {"seal_friction": {"F_coulomb_N": 40.0}, "entrained_air": {"alpha": 0.002}}),
    "lift-clean-a": (LiftTruth(), {}),
    "lift-clean-b": (LiftTruth(), {}),
    "lift-clean-c": (LiftTruth(), {}),
    "lift-outside": (LiftTruth(pressure_sensor_lag_s=0.06), None),
}


def _score(metrics: dict) -> float:
    return 0.5 * (metrics["velocity_nrmse"] + metrics["pressure_nrmse"])


@pytest.fixture(scope="module")
def diagnoses(tmp_path_factory):
    from hafo_id.bench.cli import BENCHES
    from hafo_id.bench.truth import Effects

    root = tmp_path_factory.mktemp("loop")
    raw = root / "raw"
    BENCHES["dynamometer"][0](11, "dyno-test", {}, Effects()).write(raw)
    BENCHES["pump_stand"][0](12, "pump-test", {}, Effects()).write(raw)
    for k, (name, (truth, _)) in enumerate(SCENARIOS.items()):
        rec = record_lift_test(name, truth.replace(duration_s=2.3), seed=300 + k, speeds_rpm=(800, 2000),
                               characterization={"motor": "dyno-test", "pump": "pump-test"})
        rec.write(raw)
    cmd = [sys.executable, "-m", "snakemake", "--cores", "2", "--snakefile", str(ROOT / "Snakefile"),
           "--directory", str(ROOT), "diagnose_all", "--config", f"raw_dir={raw}",
           f"processed_dir={root / 'p'}", f"reports_dir={root / 'r'}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]
    return {name: json.loads((root / "r" / "diagnosis" / f"{name}.json").read_text()) for name in SCENARIOS}


@pytest.mark.parametrize("name", ["lift-friction", "lift-air", "lift-laminar", "lift-speedloss"])
def test_single_undeclared_effect_is_found(diagnoses, name):
    doc = diagnoses[name]
    injected = SCENARIOS[name][1]
    (effect, values), = injected.items()
    assert doc["selected_effects"] == [effect], doc["selected_effects"]
    assert _score(doc["final"]["metrics"]) <= 0.5 * _score(doc["baseline"]["metrics"])
    for pname, truth in values.items():
        got = doc["final"]["parameters"][f"{effect}.{pname}"]
        err = abs(got["value"] - truth)
        assert err <= 2 * (got["stderr"] or 0.0) or err <= 0.25 * truth, (got, truth)
    # what is left is small: within a few times the measurement noise floor
    assert max(doc["noise_floor"]["final_to_noise"].values()) < 5.0


def test_two_effects_are_both_found(diagnoses):
    doc = diagnoses["lift-two"]
    assert sorted(doc["selected_effects"]) == ["entrained_air", "seal_friction"]
    assert _score(doc["final"]["metrics"]) <= 0.5 * _score(doc["baseline"]["metrics"])


@pytest.mark.parametrize("name", ["lift-clean-a", "lift-clean-b", "lift-clean-c"])
def test_no_false_discoveries_on_clean_data(diagnoses, name):
    doc = diagnoses[name]
    assert doc["selected_effects"] == []
    assert doc["unexplained"]["remaining"] is False


def test_effect_outside_registry_stays_unexplained(diagnoses):
    doc = diagnoses["lift-outside"]
    assert doc["selected_effects"] == []
    assert doc["unexplained"]["remaining"] is True
    assert "rise-time" in doc["unexplained"]["description"]
    # the contract's keys are all there
    for key in ("baseline", "residual_tests", "candidates", "selected_effects", "final", "unexplained"):
        assert key in doc
    assert {"whiteness_p", "signatures"} <= set(doc["residual_tests"])
