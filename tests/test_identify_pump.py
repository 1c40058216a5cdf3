"""Pump identification (thesis 2.4.2 / 3.3.1, eqs 2.13-2.16) on bench records."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from conftest_bench import PUMP_ID, RAW, TRUTH, bench_dataset, bench_record, truth_value

from hafo_id.bench import PumpProtocol, PumpTruth, record_pump_stand
from hafo_id.bench.writer import read_dataset_folder
from hafo_id.identify import IdentificationError
from hafo_id.identify.pump import PARAM_UNITS, POINT_COLUMNS, identify_pump
from hafo_id.io.dataset import Dataset, Run
from hafo_id.io.units import PSI_PA, RPM_RAD_S

FITTED = list(PARAM_UNITS)


@pytest.fixture(scope="module")
def bundled():
    ds = read_dataset_folder(RAW / PUMP_ID)
    doc, pts = identify_pump([ds])
    truth = json.loads((TRUTH / f"{PUMP_ID}.json").read_text(encoding="utf-8"))
    return ds, doc, pts, truth


def test_document_follows_the_results_contract(bundled):
    _, doc, pts, _ = bundled
    json.dumps(doc, allow_nan=False)
    assert doc["stage"] == "pump" and doc["datasets"] == [PUMP_ID]
    for name in ("eta_vol", "eta_mech", "k_HP", *FITTED):
        p = doc["parameters"][name]
        assert set(p) >= {"value", "stderr", "unit"}, name
        assert p["stderr"] is not None and p["stderr"] > 0, name
    assert doc["parameters"]["eta_vol"]["unit"] == "1"
    assert set(doc["fit"]) >= {"method", "success", "nfev", "chisqr", "redchi", "aic", "bic"}
    assert doc["fit"]["success"] is True and doc["flags"] == []
    assert list(pts.columns[: len(POINT_COLUMNS)]) == POINT_COLUMNS
    assert len(pts) == 24  # 4 speeds x (open valve + 5 pressures)


def test_thesis_calculations_give_the_published_numbers(bundled):
    """The thesis's own calculations on the bundled records, done here by hand from
    the points table: eta_vol ~ 0.99 (flow-speed slope / D), eta_mech 0.62-0.76
    (D / torque-pressure slope per speed), total ~0.73 above 75 W and ~0.65 at 50 W."""
    _, doc, pts, _ = bundled
    D = 0.40e-6 / (2 * math.pi)
    # eq 2.16 per speed
    eta_mech = []
    for _run, g in pts.groupby("run"):
        slope = np.polyfit(g.pressure_Pa, g.torque_Nm, 1)[0]
        eta_mech.append(D / slope)
    assert min(eta_mech) == pytest.approx(0.62, abs=0.015)
    assert max(eta_mech) == pytest.approx(0.76, abs=0.015)
    assert all(0.6 <= e <= 0.78 for e in eta_mech)
    # depends on speed/flow
    assert np.all(np.diff([eta_mech[i] for i in np.argsort(pts.groupby("run").speed_rpm.mean().to_numpy())]) > 0)
    # simplified eq 2.13 per pressure (the five programmed levels)
    eta_vol = []
    for target in (100, 500, 1000, 1500, 2000):
        g = pts[(pts.pressure_Pa / PSI_PA - target).abs() < 0.1 * target]
        assert len(g) == 4
        eta_vol.append(np.polyfit(g.speed_rpm * RPM_RAD_S, g.flow_m3_s, 1)[0] / D)
    assert np.mean(eta_vol) == pytest.approx(0.99, abs=0.005)
    # total efficiency
    eta_t = pts.pressure_Pa * pts.flow_m3_s / (pts.torque_Nm * pts.speed_rpm * RPM_RAD_S)
    assert np.allclose(eta_t, pts.eta_total)
    p_out = pts.pressure_Pa * pts.flow_m3_s
    assert eta_t[p_out > 75].mean() == pytest.approx(0.73, abs=0.015)
    assert eta_t[(p_out >= 30) & (p_out <= 70)].mean() == pytest.approx(0.65, abs=0.015)
    # and the stage reports the same numbers
    par = doc["parameters"]
    assert par["eta_vol"]["value"] == pytest.approx(np.mean(eta_vol), abs=2e-3)
    assert par["eta_mech_min"]["value"] == pytest.approx(min(eta_mech), abs=2e-3)
    assert par["eta_mech_max"]["value"] == pytest.approx(max(eta_mech), abs=2e-3)
    assert par["eta_total_above_75W"]["value"] == pytest.approx(0.73, abs=0.015)
    assert par["eta_total_at_50W"]["value"] == pytest.approx(0.65, abs=0.015)
    # eq 2.15 at nominal 2000 rpm, 2000 psi with 40 cSt, 870 kg/m3
    w, p = 2000 * RPM_RAD_S, 2000 * PSI_PA
    k_hp = D * w * (1 - par["eta_vol_nominal"]["value"]) * 40e-6 * 870 / p
    assert par["k_HP"]["value"] == pytest.approx(k_hp, rel=1e-6)
    assert pts.eta_mech.to_numpy() == pytest.approx((pts.eta_total / pts.eta_vol).to_numpy())


def test_fitted_parameters_recover_the_truth(bundled):
    """The bundled dataset has oil heating on (viscosity is not constant), so allow
    3 standard errors plus a few percent."""
    _, doc, _, truth = bundled
    for name in FITTED:
        p = doc["parameters"][name]
        t = truth_value(truth, name)
        assert abs(p["value"] - t) < 3 * p["stderr"] + 0.1 * abs(t), name
    assert doc["parameters"]["eta_vol_nominal"]["value"] == pytest.approx(truth_value(truth, "eta_vol_nominal"),
                                                                          abs=3e-3)


def test_second_pump_without_code_changes():
    """A 0.21 cc/rev cartridge pump at other speeds: displacement from the metadata."""
    truth = PumpTruth(displacement_cc_rev=0.21, torque_coulomb=0.006, friction_pressure_inf=0.20, leak_hp=0.8e-16)
    proto = PumpProtocol(speeds_rpm=(600, 1200, 1800, 2400, 3000), pressures_psi=(200, 800, 1500, 2200),
                         model="cartridge pump 0.21", torque_column="torque_Nm")
    rec = record_pump_stand(truth, proto, seed=9, dataset_id="pump-cartridge-021")
    doc, pts = identify_pump([rec.to_dataset()])
    assert doc["parameters"]["displacement"]["value"] == pytest.approx(0.21e-6)
    assert len(pts) == 25
    for name in FITTED:
        p = doc["parameters"][name]
        t = truth_value(rec.truth, name)
        assert abs(p["value"] - t) < 4 * p["stderr"], name
    w = 3000 * RPM_RAD_S
    f = truth.friction_pressure_inf + truth.friction_pressure_stribeck * math.exp(-w / truth.friction_stribeck_speed)
    last = doc["thesis_method"]["per_speed"][-1]
    assert last["speed_rpm"] == pytest.approx(3000, abs=5)
    assert abs(last["eta_mech"] - 1 / (1 + f)) < 3 * last["eta_mech_stderr"] + 0.005


def test_mixing_pumps_and_missing_data_are_clear_errors():
    ds, _ = bench_dataset("pump_stand", seed=0)
    other = record_pump_stand(PumpTruth(displacement_cc_rev=0.21), seed=0, dataset_id="other").to_dataset()
    with pytest.raises(IdentificationError, match="different displacements"):
        identify_pump([ds, other])
    one = Dataset(ds.id, ds.kind, ds.metadata, ds.runs[:1])
    with pytest.raises(IdentificationError, match="at least two speeds"):
        identify_pump([one])
    few = Dataset(ds.id, ds.kind, ds.metadata,
                  [Run(r.name, r.file, r.meta, r.frame[r.frame.time_s < 4.0]) for r in ds.runs])
    with pytest.raises(IdentificationError, match="three steady pressure plateaus"):
        identify_pump([few])
    meta = {k: v for k, v in ds.metadata.items() if k != "pump"}
    with pytest.raises(IdentificationError, match="displacement"):
        identify_pump([Dataset(ds.id, ds.kind, meta, ds.runs)])
    dyno, _ = bench_dataset("dynamometer", seed=0)
    with pytest.raises(IdentificationError, match="pump_stand"):
        identify_pump([dyno])


def test_figures(bundled, tmp_path):
    from hafo_id.report.figures_components import (
        pump_efficiency_power,
        pump_flow_speed,
        pump_torque_pressure,
    )

    _, doc, pts, _ = bundled
    doc = json.loads(json.dumps(doc))
    table = pd.read_csv(pd.io.common.StringIO(pts[POINT_COLUMNS].to_csv(index=False)))
    for fn in (pump_torque_pressure, pump_flow_speed, pump_efficiency_power):
        paths = fn(doc, table, tmp_path / fn.__name__)
        assert {p.suffix for p in paths} == {".pdf", ".png"}
        assert all(p.stat().st_size > 1000 for p in paths)


@pytest.mark.slow
def test_uncertainty_coverage_over_seeds():
    """Over 20 bench seeds (oil temperature held, the other instrument effects on)
    the truth lies within 2 standard errors in >= 90% of (seed, parameter) cases."""
    inside = []
    for seed in range(100, 120):
        rec = bench_record("pump_stand", seed=seed, effects={"temperature": False})
        doc, _ = identify_pump([rec.to_dataset()])
        for name in FITTED:
            p = doc["parameters"][name]
            inside.append(abs(p["value"] - truth_value(rec.truth, name)) <= 2 * p["stderr"])
    frac = float(np.mean(inside))
    assert frac >= 0.9, frac


def test_two_speeds_keep_the_speed_dependence_of_the_pressure_friction(bundled):
    """A stand run at two speeds only (the bundled record's 459 and 2012 rpm): the
    pressure friction's speed scale cannot be told, its size can.  The torque
    at nominal speed and pressure is then still the 2012 rpm run's, and eta_mech there
    agrees with the four-speed fit and with the truth within its uncertainty; the
    friction torques stay physical (a single slope for both speeds made the viscous
    torque negative and eta_mech at nominal 0.681 +- 0.016 against 0.762)."""
    ds, doc4, _, truth = bundled
    two = Dataset(ds.id, ds.kind, ds.metadata, [r for r in ds.runs if r.file in ("speed_0459.csv",
                                                                                  "speed_2012.csv")])
    doc, _ = identify_pump([two])
    p = doc["parameters"]
    assert p["friction_stribeck_speed"]["stderr"] is None and "three speeds" in p["friction_stribeck_speed"]["fixed"]
    assert p["friction_pressure_stribeck"]["stderr"] > 0
    nominal, nominal4 = p["eta_mech_nominal"], doc4["parameters"]["eta_mech_nominal"]
    both = math.hypot(nominal["stderr"], nominal4["stderr"])
    assert abs(nominal["value"] - nominal4["value"]) < 3 * both
    w_nom = 2000 * RPM_RAD_S
    t = 1.0 / (1.0 + truth_value(truth, "friction_pressure_inf") + truth_value(truth, "friction_pressure_stribeck")
               * math.exp(-w_nom / truth_value(truth, "friction_stribeck_speed")))
    assert abs(nominal["value"] - t) < 3 * nominal["stderr"] + 0.01, (nominal, t)
    for name in ("torque_coulomb", "torque_viscous"):
        assert p[name]["value"] > 0, name
