"""Motor and speed-controller identification (thesis 2.4.1 / 3.3.2) on bench records."""

from __future__ import annotations

import json

import lmfit
import numpy as np
import pytest
from conftest_bench import DYNO_ID, RAW, TRUTH, bench_dataset, truth_value

from hafo_id.bench.writer import read_dataset_folder
from hafo_id.identify import IdentificationError, fit_flags
from hafo_id.identify.motor import POINT_COLUMNS, identify_motor
from hafo_id.io.dataset import Dataset, Run
from hafo_id.io.units import RPM_RAD_S

FITTED = ["resistance", "friction_coulomb", "friction_viscous", "quiescent_current", "modulation_max_cw",
          "modulation_max_ccw", "current_limit", "current_limit_droop"]


@pytest.fixture(scope="module")
def bundled():
    ds = read_dataset_folder(RAW / DYNO_ID)
    doc, pts = identify_motor([ds])
    truth = json.loads((TRUTH / f"{DYNO_ID}.json").read_text(encoding="utf-8"))
    return ds, doc, pts, truth


def test_document_follows_the_results_contract(bundled):
    _, doc, pts, _ = bundled
    json.dumps(doc, allow_nan=False)
    assert doc["stage"] == "motor" and doc["datasets"] == [DYNO_ID]
    for name, p in doc["parameters"].items():
        assert set(p) >= {"value", "stderr", "unit"}, name
    assert doc["parameters"]["torque_constant"]["stderr"] is None  # fixed to the datasheet
    assert set(doc["fit"]) >= {"method", "success", "nfev", "chisqr", "redchi", "aic", "bic"}
    assert doc["fit"]["success"] is True
    assert doc["flags"] == []
    assert list(pts.columns[: len(POINT_COLUMNS)]) == POINT_COLUMNS
    assert len(pts) == 50  # 10 runs x (residual drag + 4 torque steps)


def test_thesis_calculations_give_the_published_numbers(bundled):
    """Eq 2.23 per plateau, the torque-speed envelope: max speed about 4500 rpm cw and
    5000 rpm ccw; maximum continuous torque between 0.12 and 0.14 N m."""
    _, doc, pts, _ = bundled
    eta = pts.speed_rpm * RPM_RAD_S * pts.torque_Nm / (pts.voltage_V * pts.current_A)
    assert np.allclose(eta, pts.efficiency)
    env = doc["envelope"]
    assert env["cw"]["max_speed_rpm"] == pytest.approx(4500, rel=0.03)
    assert env["ccw"]["max_speed_rpm"] == pytest.approx(5000, rel=0.03)
    assert env["cw"]["max_speed_rpm"] < env["ccw"]["max_speed_rpm"] - 300
    knee = doc["parameters"]["max_continuous_torque"]["value"]
    assert 0.12 <= knee <= 0.14
    for d in ("cw", "ccw"):
        lo, hi = env[d]["continuous_torque_bracket_Nm"]
        assert lo < knee < hi  # held at 15 oz in, lost at 20 oz in
    for v in doc["max_continuous_torque_by_speed_Nm"].values():
        assert 0.12 <= v <= 0.14
    loaded = pts[pts.torque_Nm > 0.03]
    assert 0.3 < loaded.efficiency.min() and loaded.efficiency.max() < 0.9


def test_fitted_parameters_recover_the_truth(bundled):
    _, doc, _, truth = bundled
    for name in FITTED:
        p = doc["parameters"][name]
        assert p["stderr"] is not None and p["stderr"] > 0, name
        assert abs(p["value"] - truth_value(truth, name)) < 3 * p["stderr"], name
    assert (abs(doc["parameters"]["max_continuous_torque"]["value"] - truth_value(truth, "max_continuous_torque"))
            < 3 * doc["parameters"]["max_continuous_torque"]["stderr"])


def test_directions_and_other_seeds():
    ds, truth = bench_dataset("dynamometer", seed=3)
    doc, pts = identify_motor([ds])
    assert set(pts.direction) == {"cw", "ccw"}
    assert doc["parameters"]["u_max_cw_24V"]["value"] < doc["parameters"]["u_max_ccw_24V"]["value"]
    assert doc["parameters"]["resistance"]["value"] == pytest.approx(truth_value(truth, "resistance"), rel=0.02)


def test_too_few_plateaus_is_a_clear_error():
    ds, _ = bench_dataset("dynamometer", seed=0)
    short = Dataset(ds.id, ds.kind, ds.metadata,
                    [Run(r.name, r.file, r.meta, r.frame[r.frame.time_s < 1.2]) for r in ds.runs[:1]])
    with pytest.raises(IdentificationError, match="plateau"):
        identify_motor([short])
    held_only = Dataset(ds.id, ds.kind, ds.metadata,
                        [Run(r.name, r.file, r.meta, r.frame[r.frame.time_s < 7.5]) for r in ds.runs
                         if r.meta["speed_command_rpm"] < 4000])
    with pytest.raises(IdentificationError, match="limits cannot be identified"):
        identify_motor([held_only])
    pump, _ = bench_dataset("pump_stand", seed=0)
    with pytest.raises(IdentificationError, match="dynamometer"):
        identify_motor([pump])
    with pytest.raises(IdentificationError):
        identify_motor([])


def test_flags_for_a_parameter_on_its_bound():
    x = np.linspace(0, 1, 20)
    y = 2.0 * x
    p = lmfit.Parameters()
    p.add("a", value=1.0, min=0.0, max=1.5)
    res = lmfit.minimize(lambda q: q["a"] * x - y, p, method="least_squares")
    flags = fit_flags(res)
    assert any("upper bound" in f for f in flags)


def test_figures(bundled, tmp_path):
    import pandas as pd

    from hafo_id.report.figures_components import motor_efficiency, motor_torque_speed

    _, doc, pts, _ = bundled
    doc = json.loads(json.dumps(doc))  # as read back from identified/motor.json
    table = pd.read_csv(pd.io.common.StringIO(pts[POINT_COLUMNS].to_csv(index=False)))  # as motor_points.csv
    for fn in (motor_torque_speed, motor_efficiency):
        paths = fn(doc, table, tmp_path / fn.__name__)
        assert {p.suffix for p in paths} == {".pdf", ".png"}
        assert all(p.stat().st_size > 1000 for p in paths)


@pytest.mark.slow
def test_uncertainty_coverage_over_seeds():
    """Over 20 bench seeds the truth lies within 2 standard errors in >= 90% of
    (seed, parameter) cases."""
    inside = []
    for seed in range(100, 120):
        ds, truth = bench_dataset("dynamometer", seed=seed)
        doc, _ = identify_motor([ds])
        for name in FITTED:
            p = doc["parameters"][name]
            inside.append(abs(p["value"] - truth_value(truth, name)) <= 2 * p["stderr"])
    frac = float(np.mean(inside))
    assert frac >= 0.9, frac


def _with_motor(ds, **motor):
    """The same records, with the motor's metadata changed (as the lab would state it)."""
    import copy

    meta = copy.deepcopy(ds.metadata)
    meta["motor"] = {**meta["motor"], **motor}
    return Dataset(id=ds.id, kind=ds.kind, metadata=meta, runs=ds.runs)


def test_a_stated_torque_constant_scales_the_fit_as_the_supply_side_invariance_says(bundled):
    """Supply-side records fix (k, R, m, I_lim) only up to (a k, a^2 R, a m, I_lim / a):
    stating a torque constant 0.8 times the datasheet's (1.5 times would need a
    modulation above 1) gives the same fit scaled so, the source is written beside the
    value, and an unknown motor without a stated constant is flagged."""
    ds, doc, _, _ = bundled
    a = 0.8
    scaled, _ = identify_motor([_with_motor(ds, torque_constant_mNm_A=1e3 * a * 0.0357)])
    p0, p1 = doc["parameters"], scaled["parameters"]
    assert p1["torque_constant"]["value"] == pytest.approx(a * 0.0357, rel=1e-12)
    assert p1["torque_constant"]["source"] == "dataset.yaml motor.torque_constant"
    assert p1["resistance"]["value"] == pytest.approx(a**2 * p0["resistance"]["value"], rel=2e-3)
    assert p1["current_limit"]["value"] == pytest.approx(p0["current_limit"]["value"] / a, rel=2e-3)
    assert p1["modulation_max_cw"]["value"] == pytest.approx(a * p0["modulation_max_cw"]["value"], rel=2e-3)
    # the shaft's friction torque is measured on the shaft: it does not scale
    assert p1["friction_coulomb"]["value"] == pytest.approx(p0["friction_coulomb"]["value"], rel=2e-3)
    assert scaled["flags"] == []
    other, _ = identify_motor([_with_motor(ds, model="Faulhaber 3274 BP4")])
    assert any("Faulhaber 3274 BP4" in f and "torque_constant_mNm_A" in f for f in other["flags"]), other["flags"]


def test_the_torque_constant_key_is_in_the_contract(tmp_path):
    import shutil

    from hafo_id.io.validate import check_dataset

    shutil.copytree(RAW / DYNO_ID, tmp_path / DYNO_ID)
    y = tmp_path / DYNO_ID / "dataset.yaml"
    text = y.read_text()
    assert "nominal_voltage_V" in text
    y.write_text(text.replace("nominal_voltage_V:", "torque_constant_mNm_A: 35.7, nominal_voltage_V:", 1))
    checked = check_dataset(tmp_path / DYNO_ID)
    assert checked.ok, [str(p) for p in checked.problems]
    y.write_text(text.replace("nominal_voltage_V:", "torque_constant_Nm_V: 35.7, nominal_voltage_V:", 1))
    assert not check_dataset(tmp_path / DYNO_ID).ok


def _runs(ds, keep):
    """The same dataset cut to the runs whose file names ``keep`` accepts."""
    return Dataset(ds.id, ds.kind, ds.metadata, [r for r in ds.runs if keep(r.file)])


def test_a_record_of_one_direction_identifies_everything_but_the_other_modulation(bundled, tmp_path):
    """A lab that tests only the direction its pump turns: the other direction's
    modulation has no data.  Left free it drifted along a flat direction, the fit ran
    to its evaluation budget (36 000) and no parameter had a standard error; held out,
    the fit converges and recovers the rest as the two-direction record does."""
    from hafo_id.report.figures_components import motor_torque_speed

    ds, both, _, truth = bundled
    for d, other in (("cw", "ccw"), ("ccw", "cw")):
        doc, pts = identify_motor([_runs(ds, lambda f, d=d: f.startswith(f"{d}_"))])
        assert doc["fit"]["success"] is True
        p = doc["parameters"]
        assert p[f"modulation_max_{other}"]["value"] is None
        assert p[f"modulation_max_{other}"]["not_identified"] == f"no {other} runs"
        assert p[f"u_max_{other}_24V"]["value"] is None
        assert doc["flags"] == [f"no {other} runs: modulation_max_{other} not identified"]
        for name in [n for n in FITTED if n != f"modulation_max_{other}"]:
            assert p[name]["stderr"] is not None and p[name]["stderr"] > 0, (d, name)
            assert abs(p[name]["value"] - truth_value(truth, name)) < 3 * p[name]["stderr"], (d, name)
        assert p["max_continuous_torque"]["stderr"] is not None
        paths = motor_torque_speed(json.loads(json.dumps(doc)), pts[POINT_COLUMNS], tmp_path / f"only_{d}")
        assert all(q.stat().st_size > 1000 for q in paths)


def test_a_limit_no_plateau_reaches_is_a_lower_bound_not_a_value(bundled):
    """Two cw runs at 900 and 2000 rpm: the brake stalls the drive at its current
    limit, never at its output voltage.  The modulation is then known only to exceed
    what the plateaus needed (it was fitted as 0.48, against 0.736, with no standard
    error anywhere); the true value lies above that bound and the current limit is
    recovered within its uncertainty."""
    ds, _, _, truth = bundled
    doc, _ = identify_motor([_runs(ds, lambda f: f in ("cw_0900.csv", "cw_2000.csv"))])
    m = doc["parameters"]["modulation_max_cw"]
    assert m["value"] is None and m["not_identified"] == "no speed-limited plateau reaches it"
    low = m["interval95"][0]
    assert m["interval95"][1] is None
    assert 0.2 < low < truth_value(truth, "modulation_max_cw")
    assert doc["parameters"]["u_max_cw_24V"]["interval95"][0] == pytest.approx(24.0 * low)
    il = doc["parameters"]["current_limit"]
    assert abs(il["value"] - truth_value(truth, "current_limit")) < 3 * il["stderr"]
    assert any(f.startswith("no speed-limited plateau reaches it: modulation_max_cw not identified (the measured "
                            "plateaus need at least") for f in doc["flags"]), doc["flags"]


def test_a_limit_the_plateaus_do_not_need_is_not_claimed(bundled):
    """900 and 1400 rpm runs, both directions: one clockwise plateau stops a little
    below its command, which the current limit or the output voltage can explain
    alike; the fit put it on the voltage and reported the modulation as 0.293 +- 0.001
    (truth 0.736).  Held where it stops nothing the chi-square hardly rises (the
    likelihood-ratio test), so the modulation is a lower bound and the current limit
    is recovered within its uncertainty."""
    ds, _, _, truth = bundled
    doc, _ = identify_motor([_runs(ds, lambda f: f.split("_")[1] in ("0900.csv", "1400.csv"))])
    m = doc["parameters"]["modulation_max_cw"]
    assert m["value"] is None and m["not_identified"].startswith("the measured plateaus do not need it")
    assert m["interval95"][0] < truth_value(truth, "modulation_max_cw")
    il = doc["parameters"]["current_limit"]
    assert abs(il["value"] - truth_value(truth, "current_limit")) < 3 * il["stderr"]
