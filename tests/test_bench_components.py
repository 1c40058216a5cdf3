"""Virtual dynamometer and pump stand: determinism and the raw-data contract form."""

from __future__ import annotations

import datetime
import json
import re

import numpy as np
import pandas as pd
import pytest
import yaml
from benchdata import assert_same_truth
from conftest_bench import CLEAN, DYNO_ID, PUMP_ID, RAW, TRUTH, bench_record

from hafo_id.bench import (
    Effects,
    MotorTruth,
    PumpProtocol,
    PumpTruth,
    record_dynamometer,
    record_pump_stand,
    reference_records,
)
from hafo_id.bench.writer import read_contract_csv, read_dataset_folder
from hafo_id.cli import main
from hafo_id.io.units import UNITS, split_name

REQUIRED = {
    "dynamometer": ("speed", "torque", "voltage", "current"),
    "pump_stand": ("speed", "torque", "flow", "pressure"),
}


def _check_contract(folder, kind):
    meta = yaml.safe_load((folder / "dataset.yaml").read_text(encoding="utf-8"))
    assert meta["id"] == folder.name
    assert re.fullmatch(r"[a-z0-9_-]+", meta["id"])
    assert meta["kind"] == kind
    assert isinstance(meta["description"], str) and meta["description"]
    assert isinstance(meta["date"], datetime.date)
    assert meta["runs"]
    for run in meta["runs"]:
        path = folder / run["file"]
        assert path.exists()
        text = path.read_text(encoding="utf-8")
        raw = pd.read_csv(path, comment="#")
        assert raw.columns[0] == "time_s"
        for col in raw.columns:
            parts = split_name(col)
            assert parts is not None and parts[1].suffix in UNITS, col
        quantities = {split_name(c)[0] for c in raw.columns}
        assert set(REQUIRED[kind]) <= quantities
        t = raw["time_s"].to_numpy()
        assert np.all(np.diff(t) > 0), "time_s must be strictly increasing"
        assert raw.notna().all().all()
        assert not text.count("\r")
        # magnitudes are positive
        for c in raw.columns:
            if split_name(c)[0] in ("speed", "flow", "current"):
                assert (raw[c] >= 0).all(), c
        if kind == "dynamometer":
            assert run["direction"] in ("cw", "ccw")
            assert run["speed_command_rpm"] > 0
        else:
            assert run["speed_command_rpm"] > 0
    if kind == "pump_stand":
        assert meta["pump"]["displacement_cc_rev"] > 0
        assert {"density_kg_m3", "viscosity_cSt"} <= set(meta["fluid"])


def test_bundled_datasets_follow_the_contract():
    _check_contract(RAW / DYNO_ID, "dynamometer")
    _check_contract(RAW / PUMP_ID, "pump_stand")
    names = sorted(p.name for p in (RAW / DYNO_ID).glob("*.csv"))
    assert names == sorted(f"{d}_{s:04d}.csv" for d in ("cw", "ccw") for s in (900, 1400, 2000, 3000, 4950))
    names = sorted(p.name for p in (RAW / PUMP_ID).glob("*.csv"))
    assert names == [f"speed_{s:04d}.csv" for s in (459, 804, 1437, 2012)]


def test_bundled_datasets_regenerate_byte_identical():
    for rec in reference_records():
        for name, text in rec.files().items():
            assert (RAW / rec.id / name).read_bytes() == text.encode("utf-8"), f"{rec.id}/{name}"
        truth = json.loads((TRUTH / f"{rec.id}.json").read_text(encoding="utf-8"))
        assert_same_truth(truth, json.loads(json.dumps(rec.truth, sort_keys=True)), rec.id)


def test_regeneration_is_deterministic(tmp_path):
    a = record_pump_stand(seed=5, dataset_id="p5")
    b = record_pump_stand(seed=5, dataset_id="p5")
    assert a.files() == b.files()
    fa = a.write(tmp_path / "a")
    fb = b.write(tmp_path / "b")
    for f in sorted(fa.iterdir()):
        assert f.read_bytes() == (fb / f.name).read_bytes()
    c = record_pump_stand(seed=6, dataset_id="p5")
    assert c.files()["speed_0459.csv"] != a.files()["speed_0459.csv"]


def test_in_memory_dataset_equals_what_a_reader_gets(tmp_path):
    rec = bench_record("dynamometer", seed=2)
    folder = rec.write(tmp_path)
    disk = read_dataset_folder(folder)
    mem = rec.to_dataset()
    assert [r.name for r in disk.runs] == [r.name for r in mem.runs]
    for r1, r2 in zip(disk.runs, mem.runs, strict=True):
        pd.testing.assert_frame_equal(r1.frame, r2.frame, check_exact=True)
        assert r1.meta == r2.meta
    assert set(mem.runs[0].frame.columns) == {"time_s", "speed_rad_s", "torque_Nm", "voltage_V", "current_A"}
    pump = bench_record("pump_stand", seed=2).to_dataset()
    assert set(pump.runs[0].frame.columns) == {"time_s", "speed_rad_s", "torque_Nm", "flow_m3_s", "pressure_Pa",
                                               "temperature_degC"}
    assert pump.metadata_si["pump"]["displacement_m3_rev"] == pytest.approx(0.4e-6)


def test_csv_units_convert_to_si():
    text = "# comment\ntime_s,torque_ozin,pressure_psi,flow_cc_min\n0.0,1.0,1.0,60.0\n"
    f = read_contract_csv(text)
    assert f["torque_Nm"].iloc[0] == pytest.approx(0.00706155, rel=1e-5)
    assert f["pressure_Pa"].iloc[0] == pytest.approx(6894.757, rel=1e-6)
    assert f["flow_m3_s"].iloc[0] == pytest.approx(1e-6)


def test_truth_documents_describe_every_parameter():
    for ident in (DYNO_ID, PUMP_ID):
        doc = json.loads((TRUTH / f"{ident}.json").read_text(encoding="utf-8"))
        assert doc["dataset"] == ident
        assert doc["mechanisms"]
        for name, p in doc["parameters"].items():
            assert {"value", "unit", "description"} <= set(p), name
            assert p["description"], name
        assert doc["instruments"] and doc["effects"]


def test_effects_switch_off():
    clean = record_dynamometer(seed=1, effects=Effects(**CLEAN)).to_dataset()
    noisy = record_dynamometer(seed=1).to_dataset()
    f0, f1 = clean.runs[1].frame, noisy.runs[1].frame
    late = f0.time_s > 2.5
    assert f0.torque_Nm[late & (f0.time_s < 3.4)].std() < 1e-4
    assert f1.torque_Nm[late & (f1.time_s < 3.4)].std() > 3e-4
    assert np.allclose(np.diff(f0.time_s), 0.01)  # no jitter
    assert not np.allclose(np.diff(f1.time_s), 0.01)


def test_dyno_physics_matches_the_protocol():
    ds = bench_record("dynamometer", seed=0, effects=CLEAN).to_dataset()
    run = ds.run("ccw_0900")
    f = run.frame
    end = f.time_s.iloc[-1]
    assert end == pytest.approx(1.5 + 4 * 2.25, abs=0.02)
    mid_plateau = (f.time_s > 2.9) & (f.time_s < 3.7)  # second step: 5 oz in
    assert f.torque_Nm[mid_plateau].mean() == pytest.approx(5 * 0.00706155, rel=0.01)
    assert f.speed_rad_s[mid_plateau].mean() * 60 / (2 * np.pi) == pytest.approx(900, abs=2)
    last = f.time_s > end - 0.8  # 20 oz in: beyond the current limit, speed sags
    assert f.speed_rad_s[last].mean() * 60 / (2 * np.pi) < 800
    cw = ds.run("cw_4950").frame
    ccw = ds.run("ccw_4950").frame
    step = (cw.time_s > 2.9) & (cw.time_s < 3.7)
    assert cw.speed_rad_s[step].mean() < ccw.speed_rad_s[step].mean() - 40  # cw weaker


def test_pump_truth_and_protocol_are_parameters():
    small = record_pump_stand(PumpTruth(displacement_cc_rev=0.21),
                              PumpProtocol(speeds_rpm=(600, 1500), model="cartridge pump 0.21"), seed=1,
                              dataset_id="cart")
    meta = yaml.safe_load(small.yaml_text())
    assert meta["pump"]["displacement_cc_rev"] == pytest.approx(0.21)
    assert [r["file"] for r in meta["runs"]] == ["speed_0600.csv", "speed_1500.csv"]
    torque_nm = record_pump_stand(seed=1, protocol=PumpProtocol(torque_column="torque_Nm"))
    assert "torque_Nm" in torque_nm.runs[0].columns
    slow = record_dynamometer(MotorTruth(current_limit=2.0), seed=1)
    assert slow.truth["parameters"]["current_limit"]["value"] == 2.0


def test_cli(tmp_path):
    assert main(["bench", "dynamometer", "--out", str(tmp_path), "--seed", "4", "--id", "dyno-x", "--truth-out",
                 str(tmp_path / "t.json"), "--no-effect", "drift"]) == 0
    assert (tmp_path / "dyno-x" / "dataset.yaml").exists()
    doc = json.loads((tmp_path / "t.json").read_text())
    assert doc["seed"] == 4 and doc["effects"]["drift"] is False
    assert main(["bench", "pump_stand", "--out", str(tmp_path), "--id", "pump-x", "--truth",
                 '{"torque_coulomb": 0.02}']) == 0
    assert (tmp_path / "pump-x" / "speed_2012.csv").exists()
    assert main(["bench", "reference", "--out", str(tmp_path / "raw"), "--truth-dir", str(tmp_path / "truth")]) == 0
    for ident in (DYNO_ID, PUMP_ID):
        assert (tmp_path / "raw" / ident / "dataset.yaml").read_bytes() == (RAW / ident / "dataset.yaml").read_bytes()
        assert (tmp_path / "truth" / f"{ident}.json").exists()
