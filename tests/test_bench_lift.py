"""The bundled lift-test dataset (recorded on the plant): the thesis's own analysis finds
its published results."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from benchdata import assert_same_truth

from hafo_id.bench import reference_records
from hafo_id.identify.leakage import identify_leakage
from hafo_id.io.ingest import ingest

ROOT = Path(__file__).resolve().parents[1]
LIFT = ROOT / "data" / "raw" / "lift-hafo-bench"
TABLE_2_4_BY_SPEED = {800: 6e-8, 1400: 1.0e-7, 2000: 1.39e-7}


@pytest.fixture(scope="module")
def lift(tmp_path_factory):
    return ingest(LIFT, tmp_path_factory.mktemp("p") / "lift-hafo-bench")


def test_regeneration_is_byte_identical():
    rec = next(r for r in reference_records() if r.id == "lift-hafo-bench")
    for name, text in rec.files().items():
        assert (LIFT / name).read_text(encoding="utf-8") == text, name
    truth = json.loads((ROOT / "tests" / "truth" / "lift-hafo-bench.json").read_text())
    # the records are byte-identical; the truth's steady-state values to 1e-9 (their
    # last digits follow the numerical libraries' summation order, numpy 2.4 vs 2.3)
    assert_same_truth(truth, json.loads(json.dumps(rec.truth, sort_keys=True)))
    # the truth file states every plant mechanism in the registry's terms
    from hafo_id.bench.mapping import mapping_table

    assert set(truth["registry_terms"]) == set(mapping_table()["mechanisms"])
    assert truth["generator"].endswith("(plant)")


def test_table_2_4_from_the_thesis_analysis(lift):
    """Eq 2.24 with C_d = 0.7 and the thesis's pump (eta_vol = 0.99, eq 2.13 simplified)."""
    pump = {"parameters": {"eta_vol": {"value": 0.99, "stderr": None}}}
    _, runs, by_speed = identify_leakage([lift], {lift.id: pump})
    for _, row in by_speed.iterrows():
        ref = TABLE_2_4_BY_SPEED[int(row["speed_command_rpm"])]
        assert abs(row["orifice_area_m2"] / ref - 1) < 0.15, (row["speed_command_rpm"], row["orifice_area_m2"])
    # per run: the same pattern over loads as the thesis's table (grows with load)
    for speed in (800, 1400):
        a = runs[runs.speed_command_rpm == speed].sort_values("load_lbf")["orifice_area_m2"].to_numpy()
        assert np.all(np.diff(a) > 0), (speed, a)
    # and the area grows with speed
    assert np.all(np.diff(by_speed.sort_values("speed_command_rpm")["orifice_area_m2"]) > 0)


def test_lighter_loads_reach_steady_pressure_later(lift):
    """§4.3: in the records lighter loads rise later than heavier ones."""
    for speed in (800, 1400, 2000):
        times = []
        for load in (55, 80, 105):
            f = lift.run(f"s{speed:04d}_l{load:03d}").frame
            t, p = f["time_s"].to_numpy(), f["pressure_rod_Pa"].to_numpy()
            steady = np.median(p[t > t[-1] - 0.5])
            times.append(t[np.flatnonzero((t > 0.5) & (p >= 0.95 * steady))[0]])
        assert times[0] > times[1] > times[2], (speed, times)
