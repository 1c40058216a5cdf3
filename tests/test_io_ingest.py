"""Ingestion: SI conversion, calibration, derived signals, atomic output."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from hafo_id.io.dataset import load_processed
from hafo_id.io.ingest import differentiate, ingest
from hafo_id.io.units import LBF_N, OZIN_NM, PSI_PA
from hafo_id.io.validate import DatasetError, sha256_of


def test_dynamometer_converted_to_si(raw_examples, tmp_path):
    ds = ingest(raw_examples / "dyno-example", tmp_path / "p" / "dyno-example")
    frame = ds.runs[0].frame
    raw = pd.read_csv(raw_examples / "dyno-example" / "cw_0900.csv")
    np.testing.assert_allclose(frame["torque_Nm"], raw["torque_ozin"] * OZIN_NM)
    np.testing.assert_allclose(frame["speed_rad_s"], raw["speed_rpm"] * np.pi / 30)
    assert list(frame.columns) == ["time_s", "speed_rad_s", "torque_Nm", "voltage_V", "current_A"]
    assert ds.runs[0].meta_si["speed_command_rad_s"] == pytest.approx(900 * np.pi / 30)


def test_lift_test_calibration_and_velocity(raw_examples, tmp_path):
    ds = ingest(raw_examples / "lift-example", tmp_path / "lift-example")
    f = ds.runs[0].frame
    raw = pd.read_csv(raw_examples / "lift-example" / "s0800_l105.csv")
    np.testing.assert_allclose(f["position_m"], raw["position_V"] * 10.16e-3)
    np.testing.assert_allclose(f["pressure_rod_Pa"], (raw["pressure_V"] - 0.5) * 125.0 * PSI_PA)
    # the example moves at 15 mm/s after 0.7 s: the derivative recovers it away from the kink
    steady = (f["time_s"] > 1.2) & (f["time_s"] < 2.7)
    np.testing.assert_allclose(f.loc[steady, "velocity_m_s"], 0.015, rtol=2e-3)
    assert ds.runs[0].meta_si["load_N"] == pytest.approx(105 * LBF_N)


def test_differentiator_is_exact_on_quadratics_and_rejects_noise():
    t = np.arange(0, 2, 0.01)
    x = 0.3 * t**2 - 0.1 * t
    np.testing.assert_allclose(differentiate(t, x), 0.6 * t - 0.1, atol=1e-10)
    rng = np.random.default_rng(1)
    noisy = 0.02 * t + rng.normal(0, 1e-5, t.size)
    fd = np.gradient(noisy, t)
    sg = differentiate(t, noisy)
    assert np.std(sg[20:-20] - 0.02) < 0.2 * np.std(fd[20:-20] - 0.02)


def test_gait_time_base_from_stride(raw_examples, tmp_path):
    ds = ingest(raw_examples / "gait-example", tmp_path / "gait-example")
    f = ds.runs[0].frame
    np.testing.assert_allclose(f["time_s"], f["gait_percent"] / 100 * 1.04)
    assert "angular_velocity_rad_s" in f and "angle_rad" in f
    # derived velocity of 10 sin(2 pi pct/100) deg: peak 10 deg * 2 pi / 1.04 s
    assert f["angular_velocity_rad_s"].max() == pytest.approx(np.radians(10) * 2 * np.pi / 1.04, rel=0.01)


def test_outputs_follow_the_results_contract_and_round_trip(raw_examples, tmp_path):
    out = tmp_path / "p" / "pump-example"
    ingest(raw_examples / "pump-example", out)
    info = json.loads((out / "ingest.json").read_text())
    assert info["dataset"] == "pump-example" and info["kind"] == "pump_stand"
    assert [r["name"] for r in info["runs"]] == ["speed_0459"]
    folder = raw_examples / "pump-example"
    assert info["raw_sha256"] == {
        "dataset.yaml": sha256_of(folder / "dataset.yaml"),
        "speed_0459.csv": sha256_of(folder / "speed_0459.csv"),
    }
    back = load_processed(out)
    assert back.id == "pump-example"
    assert list(back.runs[0].frame.columns) == [
        "time_s", "speed_rad_s", "torque_Nm", "flow_m3_s", "pressure_Pa", "temperature_degC"]
    assert [p.name for p in (tmp_path / "p").iterdir()] == ["pump-example"], "no temporary folder left"


def test_bad_dataset_writes_nothing(raw_examples, tmp_path):
    csv = raw_examples / "pump-example" / "speed_0459.csv"
    csv.write_text(csv.read_text().replace("459", "four-five-nine", 1))
    with pytest.raises(DatasetError) as err:
        ingest(raw_examples / "pump-example", tmp_path / "p" / "pump-example")
    assert "'four-five-nine' is not a number" in str(err.value)
    assert not (tmp_path / "p").exists() or not any((tmp_path / "p").rglob("*"))


def test_interrupted_write_leaves_previous_output_intact(raw_examples, tmp_path, monkeypatch):
    out = tmp_path / "p" / "pump-example"
    ingest(raw_examples / "pump-example", out)
    before = (out / "ingest.json").read_text()

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(pd.DataFrame, "to_parquet", boom)
    with pytest.raises(KeyboardInterrupt):
        ingest(raw_examples / "pump-example", out)
    assert (out / "ingest.json").read_text() == before
    assert sorted(p.name for p in (tmp_path / "p").iterdir()) == ["pump-example"]


# --------------------------------------------------------------------------- optional channels

BUNDLED = Path(__file__).resolve().parents[1] / "data" / "raw"

ALL_OPTIONAL_KEYS = {
    "generator": {"name": "a lab's rig emulator", "version": "2.1", "source_sha256": "0" * 64},
    "calibration": {
        "position": {"volts_at_zero": 0.0, "mm_per_volt": 10.16, "accuracy_rel": 0.004},
        "pressure": {"volts_at_zero": 0.5, "psi_per_volt": 125.0, "accuracy_rel": 0.006},
        "pressure_cap": {"volts_at_zero": 0.4, "psi_per_volt": 100.0, "accuracy_rel": 0.007},
        "motor_speed": {"accuracy_rel": 0.003},
        "current": {"accuracy_rel": 0.02},
    },
    "check_valve": {"cap_cracking_psi": 125, "rod_cracking_psi": 1, "cracking_tolerance_rel": 0.05},
    "fluid": {"name": "mineral oil", "density_kg_m3": 870, "viscosity_cSt": 40,
              "bulk_modulus_Pa": 1.8e9, "reference_temperature_degC": 38.0,
              "viscosity_temperature_coeff_per_K": 0.025},
}


def _bundled_copy(tmp_path: Path) -> Path:
    raw = tmp_path / "raw"
    for ds in ("dyno-maxon-370426-bench", "pump-tfh040-bench", "lift-hafo-bench"):
        shutil.copytree(BUNDLED / ds, raw / ds)
    return raw


def _all_channels_lift(tmp_path: Path) -> Path:
    """The bundled lift test with every optional channel and key of the contract."""
    raw = _bundled_copy(tmp_path)
    lift = raw / "lift-hafo-bench"
    meta = yaml.safe_load((lift / "dataset.yaml").read_text())
    meta.update(ALL_OPTIONAL_KEYS)
    (lift / "dataset.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    for run in meta["runs"]:
        f = pd.read_csv(lift / run["file"], comment="#")
        f["pressure_cap_V"] = 0.4 + 0.001 * np.arange(len(f))
        f["motor_speed_rpm"] = run["speed_command_rpm"] * (f["time_s"] > 0.5)
        f["current_A"] = 1.5
        f["temperature_degC"] = 35.0 + 0.1 * f["time_s"]
        f.to_csv(lift / run["file"], index=False)
    return lift


def test_lift_test_with_every_optional_channel_and_key(tmp_path, capsys):
    from hafo_id.cli import main

    lift = _all_channels_lift(tmp_path)
    assert main(["validate", str(lift.parent)]) == 0, capsys.readouterr().out
    out = tmp_path / "p" / "lift-hafo-bench"
    ds = ingest(lift, out)
    raw = pd.read_csv(lift / "s0800_l055.csv")
    f = ds.run("s0800_l055").frame
    np.testing.assert_allclose(f["pressure_cap_Pa"], (raw["pressure_cap_V"] - 0.4) * 100.0 * PSI_PA)
    np.testing.assert_allclose(f["pressure_cap_V"], raw["pressure_cap_V"])
    np.testing.assert_allclose(f["motor_speed_rad_s"], raw["motor_speed_rpm"] * np.pi / 30)
    np.testing.assert_allclose(f["current_A"], 1.5)
    np.testing.assert_allclose(f["temperature_degC"], raw["temperature_degC"])
    info = json.loads((out / "ingest.json").read_text())
    channels = ["position", "pressure_rod", "pressure_cap", "motor_speed", "current", "temperature"]
    assert info["channels"] == channels
    assert all(r["channels"] == channels for r in info["runs"])
    assert info["fallbacks"] == {}, "every value is stated: nothing falls back"
    assert info["metadata"]["generator"]["source_sha256"] == "0" * 64
    assert load_processed(out).runs[0].channels == channels


def test_lift_test_without_pipe_lists_its_fallbacks(tmp_path, capsys):
    from hafo_id.cli import main
    from hafo_id.parameters import load_parameters

    raw = _bundled_copy(tmp_path)
    lift = raw / "lift-hafo-bench"
    meta = yaml.safe_load((lift / "dataset.yaml").read_text())
    del meta["pipe"]
    del meta["dead_volume_mL"]
    del meta["check_valve"]["cracking_tolerance_rel"]
    (lift / "dataset.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    assert main(["validate", str(lift)]) == 0, capsys.readouterr().out
    out = tmp_path / "p" / "lift-hafo-bench"
    ingest(lift, out)
    fallbacks = json.loads((out / "ingest.json").read_text())["fallbacks"]
    proto = load_parameters("prototype")
    # (the bundled lift test states its instrument accuracies)
    assert sorted(fallbacks) == sorted([
        "pipe_diameter_m", "pipe_length_m", "cylinder_dead_volume_cap_m3",
        "cylinder_dead_volume_rod_m3", "check_valve.cracking_tolerance_rel"])
    assert fallbacks["pipe_length_m"]["value"] == proto.pipe_length_m == 2.0
    assert fallbacks["pipe_length_m"]["unit"] == "m"
    assert "Table 2.3 pipe length" in fallbacks["pipe_length_m"]["source"]
    assert fallbacks["pipe_diameter_m"]["key"] == "pipe.inner_diameter_<unit>"
    assert fallbacks["cylinder_dead_volume_cap_m3"]["key"] == "dead_volume_<unit>.cap"
    assert fallbacks["check_valve.cracking_tolerance_rel"] == {
        "value": 0.1, "unit": "1", "key": "check_valve.cracking_tolerance_rel",
        "source": "hafo-id's instrument-class default (docs/raw-data-format.md)"}


def test_non_lift_datasets_have_no_fallbacks_and_list_channels(raw_examples, tmp_path):
    out = tmp_path / "p" / "pump-example"
    ingest(raw_examples / "pump-example", out)
    info = json.loads((out / "ingest.json").read_text())
    assert info["fallbacks"] == {}
    assert info["channels"] == ["speed", "torque", "flow", "pressure", "temperature"]


def test_spreadsheet_exports_are_ingested_and_the_warning_recorded(raw_examples, tmp_path):
    csv = raw_examples / "pump-example" / "speed_0459.csv"
    reference = ingest(raw_examples / "pump-example", tmp_path / "a").runs[0].frame
    lines = csv.read_text().splitlines()
    text = "\n".join(ln.replace(",", ";").replace(".", ",") for ln in lines) + "\n"
    csv.write_bytes(b"\xef\xbb\xbf" + text.encode())
    ingest(raw_examples / "pump-example", tmp_path / "b")
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "b" / "runs" / "speed_0459.parquet"), reference)
    warnings = json.loads((tmp_path / "b" / "ingest.json").read_text())["warnings"]
    assert [w.split(": ", 1)[1][:40] for w in warnings] == [
        "the file starts with a UTF-8 byte-order ", "the file uses ';' as separator and ',' a"]
