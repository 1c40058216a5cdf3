"""Tests of the inverse design-requirements method (thesis §2.1, eqs 2.1-2.8).

Closed forms of the method on synthetic and real gait, the bundled gait dataset
against its converter, and the thesis's quoted numbers where this subject's data
can be compared with them (see docs/design-method.md for the reading).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hafo_id.design import gait_source
from hafo_id.design import inverse as inv
from hafo_id.io.units import split_name

A_CAP = math.pi * (1.0625 * 0.0254) ** 2 / 4  # 1-1/16 in bore, m^2


@pytest.fixture(scope="module")
def gait() -> pd.DataFrame:
    return gait_source.load_bundled_gait()


@pytest.fixture
def synthetic() -> pd.DataFrame:
    pct = np.arange(100.0)
    phase = 2 * np.pi * pct / 100
    return pd.DataFrame(
        {
            "gait_percent": pct,
            "time_s": pct / 100 * 1.1,
            "angle_rad": 0.25 * np.sin(phase),
            "torque_Nm": 80 * np.sin(phase) + 10 * np.cos(3 * phase),
            "angular_velocity_rad_s": 4 * np.cos(phase + 0.3),
        }
    )


# -- the bundled dataset ------------------------------------------------------------


def test_bundled_csv_equals_converter_output():
    src = gait_source.source_dir() / gait_source.SOURCE_FILE
    if not src.exists():
        pytest.skip(f"gait source table {src} not available")
    bundled = (gait_source.bundled_dir() / "ankle.csv").read_text(encoding="utf-8")
    assert bundled == gait_source.convert_falisse_csv(src)


def test_conversion_flips_signs_and_keeps_digits():
    src = gait_source.source_dir() / gait_source.SOURCE_FILE
    if not src.exists():
        pytest.skip(f"gait source table {src} not available")
    raw = pd.read_csv(src)
    out = pd.read_csv(gait_source.bundled_dir() / "ankle.csv", comment="#")
    np.testing.assert_array_equal(out["angle_deg"], -raw["ankle_angle_deg_mean"])
    np.testing.assert_array_equal(out["torque_Nm"], -raw["ankle_angle_moment_Nm_mean"])
    np.testing.assert_array_equal(out["angular_velocity_deg_s"], -raw["ankle_angle_vel_degps_mean"])
    np.testing.assert_array_equal(out["torque_std_Nm"], raw["ankle_angle_moment_Nm_std"])
    # the dropped power column is T * omega to within the 2 W the README states
    power = out["torque_Nm"] * np.deg2rad(out["angular_velocity_deg_s"])
    assert np.max(np.abs(power - raw["ankle_angle_power_W_mean"])) < 2.0


def test_bundled_dataset_follows_the_contract():
    import yaml

    folder = gait_source.bundled_dir()
    meta = yaml.safe_load((folder / "dataset.yaml").read_text())
    assert meta["id"] == folder.name == gait_source.BUNDLED_ID
    assert meta["kind"] == "gait"
    assert str(meta["date"]) == "2019-10-01"
    assert meta["subject"]["mass_kg"] == 62
    assert meta["stride_time_s"] == pytest.approx(1.04)
    assert [r["file"] for r in meta["runs"]] == ["ankle.csv"]
    assert (
        (folder / "LICENSE")
        .read_text()
        .startswith("MIT License\nCopyright (c) 2019 antoinefalisse")
    )
    lines = (folder / "ankle.csv").read_text().splitlines()
    header = next(line for line in lines if not line.startswith("#"))
    names = header.split(",")
    assert names[0] == "gait_percent"
    for name in names:
        assert split_name(name) is not None, name
    frame = pd.read_csv(folder / "ankle.csv", comment="#")
    assert frame["gait_percent"].tolist() == list(range(100))


def test_bundled_gait_has_plantarflexion_positive(gait):
    # 90.4 N m plantarflexor peak at 48 %; 18.6 deg plantarflexion to 14.2 deg dorsiflexion
    i = int(gait["torque_Nm"].idxmax())
    assert gait["torque_Nm"].max() == pytest.approx(90.416)
    assert gait["gait_percent"][i] == 48
    assert np.rad2deg(gait["angle_rad"].max()) == pytest.approx(18.608)
    assert np.rad2deg(gait["angle_rad"].min()) == pytest.approx(-14.203)
    assert gait["time_s"].iloc[1] == pytest.approx(0.0104)
    # positive power at push-off: about 206 W at 56 %
    power = gait["torque_Nm"] * gait["angular_velocity_rad_s"]
    assert power.max() == pytest.approx(205.76, abs=0.01)
    assert gait["gait_percent"][int(power.idxmax())] == 56


def test_read_gait_csv_derives_velocity_and_time(tmp_path: Path):
    t = np.arange(50) * 0.02
    angle = 10 * np.sin(2 * np.pi * t / 1.0)
    csv = tmp_path / "g.csv"
    pd.DataFrame({"time_s": t, "angle_deg": angle, "torque_Nm": angle}).to_csv(csv, index=False)
    f = gait_source.read_gait_csv(csv)
    exact = np.deg2rad(10) * 2 * np.pi * np.cos(2 * np.pi * t)
    assert np.max(np.abs(f["angular_velocity_rad_s"] - exact)) < 0.01 * np.max(np.abs(exact))
    assert f["gait_percent"].iloc[-1] == pytest.approx(98.0)


# -- closed forms ---------------------------------------------------------------------


@pytest.mark.parametrize("r", [0.05, 0.10, 0.14])
def test_power_is_conserved_with_ideal_components(synthetic, r):
    d = inv.TransmissionDesign(moment_arm_m=r, K_M_Nm_A=30 / (math.pi * 268), K_N_rpm_V=268)
    f = inv.requirements(synthetic, d)
    p = f["ankle_power_W"].to_numpy()
    for col in ("piston_power_W", "pump_power_W", "motor_power_W", "battery_power_W"):
        np.testing.assert_allclose(f[col], p, rtol=1e-12, atol=1e-9)


#: a design with losses at every stage (and the thesis's motor constants)
LOSSY = dict(eta_f1=0.9, eta_v1=0.95, eta_f2=0.7, eta_v2=0.99, eta_m=0.8, K_M_Nm_A=30 / (math.pi * 268), K_N_rpm_V=268)


def test_efficiencies_divide_power_stage_by_stage(synthetic):
    d = inv.TransmissionDesign(**LOSSY)
    f = inv.requirements(synthetic, d)
    np.testing.assert_allclose(f["piston_power_W"], f["ankle_power_W"], rtol=1e-12)
    np.testing.assert_allclose(f["pump_power_W"], f["piston_power_W"] / (0.9 * 0.95), rtol=1e-12)
    np.testing.assert_allclose(f["motor_power_W"], f["pump_power_W"] / (0.7 * 0.99), rtol=1e-12)
    np.testing.assert_allclose(f["battery_power_W"], f["motor_power_W"] / 0.8, rtol=1e-12)
    # Appendix A divides the voltage by eta_m too: the battery power carries 1/eta_m**2
    f2 = inv.requirements(synthetic, d.replace(motor_efficiency_on_voltage=True))
    np.testing.assert_allclose(f2["battery_power_W"], f["motor_power_W"] / 0.8**2, rtol=1e-12)


def test_power_flow_mode_never_creates_energy(synthetic):
    d = inv.TransmissionDesign(**LOSSY, efficiency_mode="power_flow")
    f = inv.requirements(synthetic, d)
    p_ankle = f["ankle_power_W"].to_numpy()
    p_batt = f["battery_power_W"].to_numpy()
    assert (p_ankle < 0).any() and (p_ankle > 0).any()
    fwd, back = p_ankle > 0, p_ankle < 0
    total = 0.9 * 0.95 * 0.7 * 0.99 * 0.8
    np.testing.assert_allclose(p_batt[fwd], p_ankle[fwd] / total, rtol=1e-12)
    np.testing.assert_allclose(p_batt[back], p_ankle[back] * total, rtol=1e-12)
    # the thesis's mode divides throughout: it asks the battery for more than the ankle returns
    thesis = inv.requirements(synthetic, d.replace(efficiency_mode="thesis"))
    assert np.all(np.abs(thesis["battery_power_W"].to_numpy()[back]) > np.abs(p_ankle[back]))


def test_moment_arm_cancels_in_power(gait):
    short = inv.requirements(gait, inv.TransmissionDesign(moment_arm_m=0.10))
    long = inv.requirements(gait, inv.TransmissionDesign(moment_arm_m=0.14))
    np.testing.assert_allclose(short["piston_power_W"], long["piston_power_W"], rtol=1e-12)
    np.testing.assert_allclose(short["piston_force_N"] / long["piston_force_N"], 1.4, rtol=1e-12)
    np.testing.assert_allclose(
        long["piston_velocity_m_s"] / short["piston_velocity_m_s"], 1.4, rtol=1e-12
    )
    # pressure scales like force, so P(10 cm) / P(14 cm) = 1.4 at every sample
    np.testing.assert_allclose(
        short["pump_pressure_Pa"] / long["pump_pressure_Pa"], 1.4, rtol=1e-12
    )


def test_pump_displacement_trades_torque_for_speed(gait):
    """Fig 3.6 / §4.1: about half the displacement, about half the torque, twice the speed."""
    big = inv.requirements(gait, inv.TransmissionDesign(pump_displacement_m3_rev=0.40e-6))
    small = inv.requirements(gait, inv.TransmissionDesign(pump_displacement_m3_rev=0.21e-6))
    np.testing.assert_allclose(
        small["motor_torque_Nm"] / big["motor_torque_Nm"], 0.21 / 0.40, rtol=1e-12
    )
    np.testing.assert_allclose(
        small["motor_speed_rpm"] / big["motor_speed_rpm"], 0.40 / 0.21, rtol=1e-12
    )
    np.testing.assert_allclose(small["motor_power_W"], big["motor_power_W"], rtol=1e-12)
    np.testing.assert_allclose(small["battery_current_A"] / big["battery_current_A"], 0.21 / 0.40)
    np.testing.assert_allclose(small["battery_voltage_V"] / big["battery_voltage_V"], 0.40 / 0.21)


def test_units_of_each_stage(synthetic):
    d = inv.TransmissionDesign(
        moment_arm_m=0.12, pump_displacement_m3_rev=0.4e-6, K_M_Nm_A=0.0357, K_N_rpm_V=268
    )
    f = inv.requirements(synthetic, d)
    i = 17
    T, w = synthetic["torque_Nm"][i], synthetic["angular_velocity_rad_s"][i]
    F, v = T / 0.12, 0.12 * w
    assert f["piston_force_N"][i] == pytest.approx(F)
    assert f["pump_pressure_Pa"][i] == pytest.approx(F / A_CAP)
    assert f["pump_flow_m3_s"][i] == pytest.approx(v * A_CAP)
    # Appendix A: torque = P D/(2 pi) with D in m^3/rev; speed (rpm) = Q / D * 60
    assert f["motor_torque_Nm"][i] == pytest.approx(F / A_CAP * 0.4e-6 / (2 * math.pi))
    assert f["motor_speed_rpm"][i] == pytest.approx(v * A_CAP / 0.4e-6 * 60)
    assert f["motor_speed_rad_s"][i] == pytest.approx(f["motor_speed_rpm"][i] * math.pi / 30)
    assert f["battery_current_A"][i] == pytest.approx(f["motor_torque_Nm"][i] / 0.0357)
    assert f["battery_voltage_V"][i] == pytest.approx(f["motor_speed_rpm"][i] / 268)


def test_inconsistent_motor_constants_break_power_balance(synthetic):
    """Eq 2.7-2.8 give i U = T2 w2 * 30 / (pi K_M K_N): equal only for a consistent pair."""
    for model in inv.MOTORS:
        d = inv.TransmissionDesign().with_motor(model)
        f = inv.requirements(synthetic, d)
        np.testing.assert_allclose(
            f["battery_power_W"] * d.motor_constant_mismatch,
            f["motor_power_W"],
            rtol=1e-12,
            atol=1e-12,
        )
    assert inv.TransmissionDesign().with_motor(
        "Maxon 370426"
    ).motor_constant_mismatch == pytest.approx(1.0, abs=0.003)
    assert inv.TransmissionDesign().with_motor(
        "Maxon 339286"
    ).motor_constant_mismatch == pytest.approx(1.0, abs=0.003)
    # the thesis's Fig 3.5 pair (36 mN m/A with the controller's 600 rpm/V) is off by 2.26
    assert inv.TransmissionDesign().with_motor(
        "thesis Fig 3.5 constants"
    ).motor_constant_mismatch == pytest.approx(2.262, abs=0.001)


def test_cos_angle_conserves_power_and_changes_force_a_little(gait):
    plain = inv.requirements(gait, inv.TransmissionDesign())
    cos = inv.requirements(gait, inv.TransmissionDesign(cos_angle=True))
    np.testing.assert_allclose(cos["piston_power_W"], plain["piston_power_W"], rtol=1e-12)
    ratio = cos["piston_force_N"] / plain["piston_force_N"]
    np.testing.assert_allclose(ratio, 1 / np.cos(gait["angle_rad"]), rtol=1e-12)
    # |angle| <= 18.6 deg: the cosine changes the force by at most 5.5 %
    assert 1.0 <= ratio.max() < 1 / math.cos(math.radians(18.7))


def test_rod_side_area_for_retraction(synthetic):
    d = inv.TransmissionDesign(rod_diameter_m=0.0098, plantarflexion_side="rod")
    f = inv.requirements(synthetic, d)
    pf = f["piston_force_N"] > 0
    assert d.area_rod_side_m2 == pytest.approx(A_CAP - math.pi * 0.0098**2 / 4)
    np.testing.assert_allclose(f["piston_area_m2"][pf], d.area_rod_side_m2)
    np.testing.assert_allclose(f["piston_area_m2"][~pf], A_CAP)
    np.testing.assert_allclose(f["pump_power_W"], f["piston_power_W"], rtol=1e-12)
    with pytest.raises(ValueError):
        inv.TransmissionDesign(plantarflexion_side="rod")


def test_efficiencies_from_identified(tmp_path: Path):
    pump = {
        "parameters": {
            "eta_vol": {"value": 0.99, "stderr": 0.01},
            "eta_mech": {"value": 0.7},
            "leak_coefficient": {"value": 3e-13},
        }
    }
    path = tmp_path / "pump.json"
    path.write_text(__import__("json").dumps(pump))
    assert inv.efficiencies_from_identified(pump=path) == {"eta_v2": 0.99, "eta_f2": 0.7}
    d = inv.TransmissionDesign().with_identified(pump=pump, motor={"eta_m": 0.79})
    assert (d.eta_v2, d.eta_f2, d.eta_m, d.eta_f1) == (0.99, 0.7, 0.79, 1.0)
    with pytest.raises(ValueError):
        inv.efficiencies_from_identified(pump={"parameters": {"eta_mech": {"value": 1.3}}})


def test_design_validation():
    with pytest.raises(ValueError):
        inv.TransmissionDesign(moment_arm_m=0.0)
    with pytest.raises(ValueError):
        inv.TransmissionDesign(eta_m=0.0)
    assert inv.TransmissionDesign(cap_area_m2=1e-4).area_cap_m2 == 1e-4
    assert inv.TransmissionDesign().area_cap_m2 == pytest.approx(5.7203e-4, rel=1e-4)


# -- the thesis's numbers with this subject's data -----------------------------------
#
# This subject's peak plantarflexor moment is 90.4 N m (thesis's subject: 89 N m,
# +1.6 %), so the torque chain (force, pressure, motor torque, current) can be
# compared; the velocity chain cannot: this subject's peak plantarflexion velocity is
# 5.04 rad/s, while the thesis's 1.25-1.5 m/s at 14 cm imply 8.9-10.7 rad/s.


def _peaks(gait, design):
    return {
        k: v["peak_value"] for k, v in inv.peak_requirements(inv.requirements(gait, design)).items()
    }


def test_force_chain_ideal_components(gait):
    long = _peaks(gait, inv.TransmissionDesign(moment_arm_m=0.14))
    short = _peaks(gait, inv.TransmissionDesign(moment_arm_m=0.10))
    # closed forms from the 90.416 N m peak
    assert long["piston_force_N"] == pytest.approx(90.416 / 0.14)
    assert short["piston_force_N"] == pytest.approx(904.16)
    assert long["pump_pressure_Pa"] == pytest.approx(90.416 / 0.14 / A_CAP * 1e-6)
    # §4.1 "600 N" at 14 cm: 89 N m / 0.14 m = 636 N, so "600" is rounded down; this
    # subject gives 646 N, 7.6 % above the quoted figure and 1.6 % above 636 N.
    assert long["piston_force_N"] == pytest.approx(600, rel=0.08)
    assert long["piston_force_N"] == pytest.approx(89 / 0.14, rel=0.02)
    # With ideal components the pressures are 1.13 MPa (14 cm) and 1.58 MPa (10 cm).
    # The thesis's 1.5 MPa (14 cm) and 2.4 MPa (10 cm) are not reproduced: P ~ 1/r
    # forces a ratio of 1.4, the thesis's is 1.6, and 1.5 MPa is what the data give
    # for the *10 cm* arm (within 6 %).
    assert long["pump_pressure_Pa"] == pytest.approx(1.129, abs=0.001)
    assert short["pump_pressure_Pa"] == pytest.approx(1.581, abs=0.001)
    assert short["pump_pressure_Pa"] / long["pump_pressure_Pa"] == pytest.approx(1.4)
    assert short["pump_pressure_Pa"] == pytest.approx(1.5, rel=0.06)


def test_thesis_torque_chain_reconstructed_with_nonideal_efficiencies(gait):
    """The thesis's torque-chain numbers fit eta_f1 = 0.74, eta_f2 = 0.65, eta_m = 0.79.

    0.65 is the thesis's modelled pump efficiency at 50 W (§3.3.1), 0.79 the motor's
    maximum efficiency on its datasheet; 0.74 is inferred (not stated).  With K_M =
    36 mN m/A (Fig 3.5) these reproduce 1.5 MPa, 0.15 / 0.2 N m, 5 / 7 A and, for the
    two motors, 5.5 / 4 A to within 12 %; only the 2.4 MPa at 10 cm stays off (2.14).
    """
    base = inv.TransmissionDesign(eta_f1=0.74, eta_f2=0.65, eta_m=0.79)
    fig35 = base.with_motor("thesis Fig 3.5 constants")
    long = _peaks(gait, fig35.replace(moment_arm_m=0.14))
    short = _peaks(gait, fig35.replace(moment_arm_m=0.10))
    assert long["pump_pressure_Pa"] == pytest.approx(1.5, rel=0.05)
    assert short["pump_pressure_Pa"] == pytest.approx(2.14, abs=0.01)  # thesis: 2.4
    assert long["motor_torque_Nm"] == pytest.approx(0.15, rel=0.05)
    assert short["motor_torque_Nm"] == pytest.approx(0.20, rel=0.06)
    assert long["battery_current_A"] == pytest.approx(5.0, rel=0.06)
    assert short["battery_current_A"] == pytest.approx(7.0, rel=0.06)
    m1 = _peaks(gait, base.with_motor("Maxon 370426"))
    m2 = _peaks(gait, base.with_motor("Maxon 339286"))
    assert m1["battery_current_A"] == pytest.approx(5.5, rel=0.05)
    assert m2["battery_current_A"] == pytest.approx(4.0, rel=0.02)
    # Fig 3.6: 0.15 N m for 0.40 cc/rev and 0.078 N m for 0.21 cc/rev -- the thesis's
    # text quotes ".07 Nm" and "0.15 Nm" with the two pumps swapped (§4.1 has it right).
    small = _peaks(gait, base.replace(pump_displacement_m3_rev=0.21e-6))
    assert small["motor_torque_Nm"] == pytest.approx(0.078, abs=0.001)


def test_velocity_chain_differs_from_thesis(gait):
    """This subject is slower than the thesis's: flow, speed and voltage come out lower."""
    p = _peaks(gait, inv.TransmissionDesign(moment_arm_m=0.14))
    assert p["piston_velocity_m_s"] == pytest.approx(0.14 * 5.0431, rel=1e-4)
    assert p["piston_velocity_m_s"] < 1.25 / 1.7  # thesis: 1.25 m/s (§3.5), 1.5 m/s (§4.1)
    assert p["pump_flow_m3_s"] == pytest.approx(24_232, rel=1e-3)  # cc/min; thesis 40,000
    assert p["motor_speed_rpm"] == pytest.approx(60_580, rel=1e-3)  # thesis 90,000 (§3.5)
    # voltages scale with 1/K_N: 370426 vs 339286 is 268/201 = 1.33 (thesis: 700/400 = 1.75)
    v1 = _peaks(gait, inv.TransmissionDesign().with_motor("Maxon 370426"))["battery_voltage_V"]
    v2 = _peaks(gait, inv.TransmissionDesign().with_motor("Maxon 339286"))["battery_voltage_V"]
    assert v1 == pytest.approx(226.0, abs=0.5)
    assert v2 / v1 == pytest.approx(268 / 201)


def test_peak_table_and_figures(gait, tmp_path: Path):
    from hafo_id.report import figures_design as fd

    comparisons = inv.thesis_comparisons(gait)
    table = inv.comparison_peak_table(comparisons)
    assert set(table["comparison"]) == {"moment_arm", "pump_displacement", "motor"}
    row = table[(table["configuration"] == "r = 10 cm") & (table["quantity"] == "piston_force_N")]
    assert row["peak_value"].item() == pytest.approx(904.16)
    assert row["gait_percent_at_peak"].item() == 48
    path = inv.write_peak_table_csv(table, tmp_path / "peaks.csv")
    back = pd.read_csv(path)
    assert list(back.columns[:6]) == [
        "comparison",
        "configuration",
        "quantity",
        "peak_value",
        "unit",
        "gait_percent_at_peak",
    ]
    assert len(back) == len(table)
    written = fd.thesis_figures(comparisons, tmp_path / "figs")
    assert sorted(written) == sorted(fd.THESIS_FIGURES)
    for paths in written.values():
        assert [p.suffix for p in paths] == [".pdf", ".png"]
        assert all(p.stat().st_size > 10_000 for p in paths)
    fig = fd.component_figure(comparisons["moment_arm"], "pump")
    ax_a = fig.axes[0]
    assert ax_a.get_ylabel() == "pump pressure P (MPa)"
    assert [line.get_linestyle() for line in ax_a.get_lines() if line.get_label()[0] != "_"] == [
        "-",
        "--",
    ]
    # the plotted data are the frames' values in display units, nothing recomputed
    y = ax_a.get_lines()[0].get_ydata()
    np.testing.assert_allclose(y, comparisons["moment_arm"]["r = 14 cm"]["pump_pressure_Pa"] * 1e-6)


def test_reader_matches_pipeline_ingest(gait):
    """The pipeline's validator accepts the bundled dataset and ingests the same SI frame."""
    validate = pytest.importorskip("hafo_id.io.validate")
    ingest = pytest.importorskip("hafo_id.io.ingest")
    checked = validate.check_path(gait_source.bundled_dir())
    assert len(checked) == 1
    frame = ingest.build_dataset(checked[0]).runs[0].frame
    for col in ("gait_percent", "time_s", "angle_rad", "torque_Nm", "angular_velocity_rad_s"):
        np.testing.assert_allclose(frame[col].to_numpy(), gait[col].to_numpy(), rtol=1e-12)
