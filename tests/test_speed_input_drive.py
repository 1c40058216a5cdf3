"""The recorded speed as a smoothed model input, and the drive identified on its own
against that channel (issue #14, item 1).

The input table must reproduce a cubic exactly (closed form); the smoothing must
recover a known spin-up from a quantised, noisy monitor; the drive fit, on plant
records (the plant's drive is a current-mode PI with a clamp, not the model's
voltage-mode PI), must name a current limit that clamps the start and must not name
one when the plant has none.
"""

from __future__ import annotations

import numpy as np
import pytest

from hafo_id.circuit.recorded_input import make_table, table_input
from hafo_id.identify.speed_input import smoothed_speed_input


def test_table_reproduces_a_cubic_with_its_derivatives():
    a, b, c, d = 2.0, -3.0, 0.5, 7.0

    def y(t):
        return a * t**3 + b * t**2 + c * t + d

    def dy(t):
        return 3 * a * t**2 + 2 * b * t + c

    grid = 0.2 + 0.05 * np.arange(40)
    tab = make_table(grid[0], 0.05, y(grid), dy(grid))
    for t in (0.2137, 0.9, 1.4444, 2.1):
        v, d1, d2 = table_input(t, tab, 0)
        assert v == pytest.approx(y(t), rel=1e-12)
        assert d1 == pytest.approx(dy(t), rel=1e-10)
        assert d2 == pytest.approx(6 * a * t + 2 * b, rel=1e-8, abs=1e-9)
    # held outside the grid, zero slope
    assert table_input(0.0, tab, 0) == (pytest.approx(y(0.2)), 0.0, 0.0)
    assert table_input(10.0, tab, 0)[0] == pytest.approx(y(grid[-1]))


def test_smoothing_recovers_a_spin_up_from_a_quantised_noisy_monitor():
    rng = np.random.default_rng(7)
    t = np.arange(0.0, 3.0, 0.01) + rng.normal(0, 1e-4, 300)  # clock jitter
    t[0] = 0.0
    t_cmd, w_end, tau = 0.5, 180.0, 0.05

    def truth(tt):
        return np.where(tt >= t_cmd, w_end * (1 - np.exp(-(tt - t_cmd) / tau)), 0.0)

    quantum, sd = 0.52, 0.2  # 5 rpm steps, 2 rpm noise
    meas = np.round((truth(t) + rng.normal(0, sd, t.size)) / quantum) * quantum
    si = smoothed_speed_input(t, meas, t_cmd)
    noise = np.hypot(sd, quantum / np.sqrt(12))
    assert 0.5 * noise < si.residual_rms_rad_s < 3 * noise
    late = np.linspace(t_cmd + 6 * tau, 2.9, 200)
    err = si.at(late) - truth(late)
    assert np.sqrt(np.mean(err**2)) < noise  # smoother than the samples
    assert np.all(si.at(np.array([0.0, 0.3, t_cmd])) == pytest.approx(0.0, abs=1e-3 * w_end))


@pytest.mark.parametrize("tau", [0.015, 0.05, 0.15])
def test_the_spin_up_is_followed_where_one_smoothing_for_the_run_blurs_it(tau, monkeypatch):
    """A first-order spin-up (time constant 15, 50 or 150 ms) read by a quantised,
    noisy monitor at 100 Hz: in the first 150 ms after the command the stretched
    spline is within a few noise deviations of the true speed and, where one
    smoothing for the whole run (no stretch) blurs the spin-up beyond the noise, at
    most half as far off; after it, no worse.  (Measured: 15 ms 10.1 -> 0.23 rad/s,
    50 ms 1.65 -> 0.19, 150 ms 0.25 -> 0.16 rad/s RMS in the first 150 ms, noise
    0.25; after it 0.11 -> 0.03-0.06.)"""
    import hafo_id.identify.speed_input as si_mod

    rng = np.random.default_rng(8)
    t = np.arange(0.0, 3.0, 0.01)
    t_cmd, w_end = 0.5, 180.0

    def truth(tt):
        return np.where(tt >= t_cmd, w_end * (1 - np.exp(-(tt - t_cmd) / tau)), 0.0)

    quantum, sd = 0.52, 0.2
    meas = np.round((truth(t) + rng.normal(0, sd, t.size)) / quantum) * quantum
    noise = np.hypot(sd, quantum / np.sqrt(12))
    early = np.linspace(t_cmd, t_cmd + 0.15, 300)
    late = np.linspace(t_cmd + 0.15, 2.99, 500)

    def errors():
        s = smoothed_speed_input(t, meas, t_cmd)
        return [float(np.sqrt(np.mean((s.at(x) - truth(x)) ** 2))) for x in (early, late)]

    stretched = errors()
    monkeypatch.setattr(si_mod, "SPIN_UP_STRETCH", 1.0)
    plain = errors()
    if tau <= 0.05:
        assert plain[0] > 4 * noise, plain  # one smoothing for the run does blur these
    assert stretched[0] < max(0.5 * plain[0], noise), (stretched, plain)
    assert stretched[0] < 6 * noise, (stretched, noise)
    assert stretched[1] < 1.2 * plain[1] + 0.02, (stretched, plain)


def test_a_record_without_a_plateau_is_not_stretched():
    from hafo_id.identify.speed_input import spin_up_warp

    ts = np.linspace(0.5, 2.0, 50)
    phi, dphi = spin_up_warp(ts, np.zeros_like(ts), 0.01)
    assert np.allclose(phi(ts), ts - 0.5) and np.allclose(dphi(ts), 1.0)
    w = np.where(ts > 0.5, 100.0, 0.0)
    phi, dphi = spin_up_warp(ts, w, 0.01)
    assert dphi(0.5) == pytest.approx(100.0) and dphi(2.0) == pytest.approx(1.0, abs=1e-6)
    assert np.all(np.diff(phi(ts)) > 0)  # a stretched time, still increasing


def test_bad_speed_records_are_named():
    t = np.arange(0, 1, 0.01)
    w = np.ones_like(t)
    t_bad = t.copy()
    t_bad[50] = t_bad[49]
    with pytest.raises(ValueError, match=r"lift-a/s0800_l055: time does not increase at t = 0\.49"):
        smoothed_speed_input(t_bad, w, 0.2, where="lift-a/s0800_l055")
    w_bad = w.copy()
    w_bad[30] = np.nan
    with pytest.raises(ValueError, match="speed reading at t = 0.300 s is not a number"):
        smoothed_speed_input(t, w_bad, 0.2)
    with pytest.raises(ValueError, match="fewer than 10 speed samples"):
        smoothed_speed_input(t, w, 0.95)


def _drive_runs(hardware, seed):
    from hafo_id.bench.lift_test import CHANNEL_SETS, LiftProtocol, record_lift_test
    from hafo_id.identify.drive import DriveRun
    from hafo_id.io.units import PSI_PA, RPM_RAD_S

    protocol = LiftProtocol(channels=CHANNEL_SETS["all"], speeds_rpm=(800, 2000), loads_lbf=(55, 105))
    rec = record_lift_test("lift-drive", hardware, seed=seed, protocol=protocol)
    runs = []
    for r in rec.runs:
        c = r.columns
        dp = (c["pressure_V"] - c["pressure_cap_V"]) * 125.0 * PSI_PA
        runs.append(DriveRun.from_series(r.name, c["time_s"], c["motor_speed_rpm"] * RPM_RAD_S,
                                         r.meta["speed_command_rpm"] * RPM_RAD_S, r.meta["command_start_s"], dp))
    return rec, runs


@pytest.mark.slow
def test_drive_fit_names_a_current_limit_only_where_the_plant_has_one():
    from hafo_id.bench.lift_rig import Hardware, LiftRigTruth
    from hafo_id.bench.truth import MotorTruth
    from hafo_id.identify.drive import identify_drive
    from hafo_id.parameters import load_parameters

    params = load_parameters("prototype")
    rec, runs = _drive_runs(Hardware(), seed=3)  # the plant's drive clamps at 3.8 A
    assert rec.truth["registry_terms"]["drive_current_limit"]["status"] == "truth"
    doc = identify_drive(params, runs)
    assert doc["selected"] == ["motor_torque_limit"], doc["delta_bic"]
    limit = doc["fits"]["with"]["values"]["current_limit_A"]
    # the model's limiter is proportional on a voltage-mode PI, the plant's a clamp on a
    # current-mode PI, and the load here omits the pipe's drop: a bias, but the right scale
    assert 2.0 < limit < 6.0
    free = Hardware(motor=MotorTruth(current_limit=40.0), rig=LiftRigTruth(supply_current_limit_A=50.0))
    rec, runs = _drive_runs(free, seed=3)
    assert rec.truth["registry_terms"]["drive_current_limit"]["status"] == "absent"
    assert identify_drive(params, runs)["selected"] == []


@pytest.mark.slow
def test_a_drive_that_clamps_its_current_command_is_read_as_a_cascade():
    """The plant's drive with its current limit a hard clamp on the PI's current
    command (no droop: a servo amplifier's cascade) and limits of 2.5 and 3 A, recorded
    through the plant's speed monitor (not the fit's drive code): the cascaded
    architecture is chosen over the thesis's voltage-mode one, with a limit.  With the
    plant's default proportional clamp (i <= I_lim + g e, a finite-gain limiter) the
    voltage-mode drive, whose limiter is also of finite gain, is the closer one."""
    from hafo_id.bench.lift_rig import Hardware
    from hafo_id.bench.truth import MotorTruth
    from hafo_id.identify.drive import identify_drive
    from hafo_id.parameters import load_parameters

    params = load_parameters("prototype")
    for limit in (2.5, 3.0):
        _, runs = _drive_runs(Hardware(motor=MotorTruth(current_limit=limit, current_limit_droop=0.0)), seed=3)
        doc = identify_drive(params, runs)
        assert doc["architecture"] == "current", doc["architectures"]
        assert doc["selected"] == ["motor_torque_limit"]
        # the load is the rod-minus-cap pressure (no pipe drop) and the pump's torque per
        # pascal the prototype's, not the plant's: the right scale, not an unbiased value
        assert 0.7 * limit < doc["fits"]["with"]["values"]["current_limit_A"] < 1.2 * limit
    _, runs = _drive_runs(Hardware(motor=MotorTruth(current_limit=2.5)), seed=3)
    assert identify_drive(params, runs)["architecture"] == "voltage"


def test_the_model_driven_by_its_own_speed_gives_its_own_hydraulics():
    """Limit case: the hydraulic model driven by the speed its own drive produced (a
    table at 1 kHz) reproduces that simulation's pressures and stroke, and the shaft's
    torque balance gives back the drive's current (eq. 2.12 holds exactly)."""
    from hafo_id.circuit import LiftExperiment, simulate
    from hafo_id.parameters import load_parameters

    params = load_parameters("prototype")
    lift = LiftExperiment.from_test_point(1400, 80, duration_s=3.0, command_start_s=0.5)
    ref = simulate(params, lift)
    fine = simulate(params, lift.replace(sample_rate_Hz=1000.0))
    after = fine.time_s >= 0.5
    table = make_table(0.5, 1e-3, fine["motor_speed_rad_s"][after], fine.derivatives()[after, 1])
    res = simulate(params, lift.replace(speed_input=table))
    for name in ("pressure_rod_Pa", "pressure_cap_Pa", "position_m", "motor_speed_rad_s"):
        assert np.max(np.abs(res[name] - ref[name])) < 1e-4 * np.max(np.abs(ref[name])), name
    assert np.max(np.abs(res["drive_current_A"] - ref["motor_current_A"])) < 1e-3
    # the drive's own states are held in input mode
    assert np.all(res["motor_current_A"] == 0.0) and np.all(res["controller_integrator_V"] == 0.0)
    # a batch mixes runs with and without a table
    from hafo_id.circuit.simulation import simulate_batch

    both = simulate_batch([params, params], [lift, lift.replace(speed_input=table)])
    assert np.allclose(both[1]["pressure_rod_Pa"], res["pressure_rod_Pa"], rtol=1e-9, atol=1e-3)
    assert np.allclose(both[0]["pressure_rod_Pa"], ref["pressure_rod_Pa"], rtol=1e-9, atol=1e-3)


def test_a_bad_speed_table_is_refused():
    from hafo_id.circuit import LiftExperiment

    with pytest.raises(ValueError, match="recorded-input table"):
        LiftExperiment.from_test_point(800, 55, speed_input=np.array([0.5, 0.01, 4.0, 1.0]))


def test_the_drive_without_a_limit_recovers_its_gains_and_names_no_limit():
    """Limit case: speed records of the model's own drive without a limit (known PI
    gains, noisy monitor), fitted from the hardware set's gains: the gains are
    recovered within 10 % and no limit is selected."""
    from hafo_id.identify.drive import DriveRun, drive_vector, identify_drive, simulate_drive
    from hafo_id.parameters import load_parameters

    truth = {"controller_kp_V_s_rad": 0.02, "controller_ki_V_rad": 2.0}
    params = load_parameters("prototype")
    rng = np.random.default_rng(5)
    runs = []
    for w_cmd, dp in ((83.8, 1.5e6), (209.4, 2.0e6)):
        t = np.arange(0.0, 1.5, 0.01)
        dp_series = np.where(t > 0.2, dp, 0.0)
        run = DriveRun.from_series(f"w{w_cmd:.0f}", t, np.zeros_like(t), w_cmd, 0.2, dp_series, 0.5)
        w = simulate_drive(drive_vector(params.replace(**truth), run), run)[:, 1]
        runs.append(DriveRun(run.name, t, w + rng.normal(0.0, 0.5, t.size), w_cmd, 0.2, run.pump_dp_table, 0.5))
    doc = identify_drive(params, runs)
    assert doc["selected"] == [], (doc["delta_bic"], doc["limit_reached"])
    fit_without = doc["fits"]["without"]
    assert fit_without["values"]["controller_kp_V_s_rad"] == pytest.approx(truth["controller_kp_V_s_rad"], rel=0.1)
    assert fit_without["values"]["controller_ki_V_rad"] == pytest.approx(truth["controller_ki_V_rad"], rel=0.1)


def test_a_limit_is_not_credited_with_a_better_basin_of_the_gains(monkeypatch):
    """Nested models (measured on the bundled lift test: the fit without a limit
    stopped at kp 0.057, ki 0.99; the fit with one found kp 0.018, ki 2.09 and a
    23.8 A limit above the 13.3 A it ever draws, ΔBIC +51).  The fit without the limit
    is started again from the limited fit's gains; a limit above every current drawn
    is never selected."""
    from hafo_id.identify import drive

    def fake_fit(params, runs, current_limit=False, gain_starts=None, **kw):
        kp = (gain_starts or [{"controller_kp_V_s_rad": 0.09}])[-1]["controller_kp_V_s_rad"]
        good = current_limit or abs(kp - 0.018) < 1e-9  # the better basin: found by the limited fit
        values = {"controller_kp_V_s_rad": 0.018 if good else 0.057, "controller_ki_V_rad": 2.09 if good else 0.99}
        if current_limit:
            values["current_limit_A"] = 23.8
        chisqr = 45845.0 if good else 62529.0
        return drive.DriveFit(values, dict.fromkeys(values), {}, chisqr, 4000, 13.0, 0.0, 30, True,
                              current_limit, [], 7.0, 13.3)

    from hafo_id.parameters import load_parameters

    monkeypatch.setattr(drive, "fit_drive", fake_fit)
    doc = drive.identify_drive(load_parameters("prototype"), [], architectures=("voltage",))
    assert doc["fits"]["without"]["values"]["controller_kp_V_s_rad"] == 0.018
    assert doc["delta_bic"] < 10 and doc["selected"] == []
    assert doc["limit_reached"] is False
    # a limit the drive does reach, with strong support, is selected
    reached = drive.DriveFit({"controller_kp_V_s_rad": 0.1, "controller_ki_V_rad": 1.0, "current_limit_A": 3.0},
                             {}, {}, 1.0, 10, 1.0, 0.0, 1, True, True, [], 1.0, 3.4)
    assert reached.limit_reached


def test_the_drive_fit_profiles_its_current_limit_and_covers_the_truth():
    """Limit case: speed records of the model's own drive with a 2.5 A limit (three
    runs that reach it, noisy monitor): the limit is selected, and its 95 % profile
    interval (gains re-fitted along it, widened to the cluster-robust one where the
    three runs scatter) contains the value and the truth, in each of three noise draws."""
    from hafo_id.identify.drive import DriveRun, drive_vector, identify_drive, simulate_drive
    from hafo_id.parameters import load_parameters

    params = load_parameters("prototype")
    for seed in range(3):
        rng = np.random.default_rng(seed)
        runs = []
        for w_cmd, dp in ((146.6, 2.0e6), (209.4, 2.5e6), (209.4, 1.5e6)):
            t = np.arange(0.0, 1.5, 0.01)
            run = DriveRun.from_series(f"w{w_cmd:.0f}_{dp:.0f}", t, np.zeros_like(t), w_cmd, 0.2,
                                       np.where(t > 0.2, dp, 0.0), 0.5)
            w = simulate_drive(drive_vector(params, run, current_limit_A=2.5), run)[:, 1]
            runs.append(DriveRun(run.name, t, w + rng.normal(0.0, 0.5, t.size), w_cmd, 0.2,
                                 run.pump_dp_table, 0.5))
        doc = identify_drive(params, runs)
        assert doc["selected"] == ["motor_torque_limit"]
        assert doc["architecture"] == "voltage"  # the records' own: the cascade fits them worse
        fit_with = doc["fits"]["with"]
        low, high = fit_with["interval95"]["current_limit_A"]
        assert low < fit_with["values"]["current_limit_A"] < high
        assert low <= 2.5 <= high, (seed, low, high)
        assert high - low < 0.05  # under 2 % of the limit: not a blown-up interval


def test_a_failed_profile_leaves_the_drive_fit_without_an_interval(monkeypatch):
    """A simulation that fails along the limit's profile costs the interval, not the
    drive's identification: the limit is still selected, its interval is None with a
    note that says why."""
    from hafo_id.identify import drive
    from hafo_id.parameters import load_parameters

    params = load_parameters("prototype")
    rng = np.random.default_rng(0)
    runs = []
    for w_cmd, dp in ((146.6, 2.0e6), (209.4, 2.5e6)):
        t = np.arange(0.0, 1.5, 0.01)
        run = drive.DriveRun.from_series(f"w{w_cmd:.0f}", t, np.zeros_like(t), w_cmd, 0.2,
                                         np.where(t > 0.2, dp, 0.0), 0.5)
        w = drive.simulate_drive(drive.drive_vector(params, run, current_limit_A=2.5), run)[:, 1]
        runs.append(drive.DriveRun(run.name, t, w + rng.normal(0.0, 0.5, t.size), w_cmd, 0.2,
                                   run.pump_dp_table, 0.5))

    def failing(*args, **kwargs):
        raise drive.DriveIdentificationError("w147: drive simulation failed at t = 0.3 s")

    monkeypatch.setattr(drive, "profile_intervals", failing)
    doc = drive.identify_drive(params, runs)
    assert doc["selected"] == ["motor_torque_limit"]
    fit_with = doc["fits"]["with"]
    assert fit_with["values"]["current_limit_A"] == pytest.approx(2.5, rel=0.02)
    assert fit_with["interval95"]["current_limit_A"] is None
    assert "drive simulation failed" in fit_with["interval_notes"]["current_limit_A"][0]


def test_a_rival_architecture_widens_the_reported_limit_to_both_readings():
    """Two readings of the drive that the speed record does not tell apart: the
    reported interval is the hull of both; one without an interval leaves none; a rival
    that names no limit changes nothing."""
    from hafo_id.identify.drive import reported_limit

    def fits(value, iv):
        return {"with": {"values": {"current_limit_A": value}, "stderr": {"current_limit_A": 0.01},
                         "interval95": {"current_limit_A": iv}, "interval_notes": {}}}

    found = {"fits": fits(2.0, [1.9, 2.1]),
             "rival": {"architecture": "current", "delta_bic_to_chosen": 3.0, "selected": ["motor_torque_limit"],
                       "fits": fits(2.6, [2.5, 2.7])}}
    entry = reported_limit(found)
    assert entry["value"] == 2.0 and entry["interval95"] == [1.9, 2.7]
    assert "current-mode drive fits the speed record nearly as well" in entry["interval_notes"][0]
    found["rival"]["fits"] = fits(2.6, [2.5, None])  # one-sided: the hull is one-sided too
    assert reported_limit(found)["interval95"] == [1.9, None]
    found["rival"]["fits"] = fits(2.6, None)
    assert reported_limit(found)["interval95"] is None
    found["rival"]["selected"] = []
    assert reported_limit(found)["interval95"] == [1.9, 2.1]
    assert "interval_notes" not in reported_limit({"fits": fits(2.0, [1.9, 2.1]), "rival": None})


@pytest.mark.parametrize("architecture", ["voltage", "current"])
@pytest.mark.parametrize("limit_A", [None, 2.0])
@pytest.mark.parametrize("pump_law", [False, True])
def test_the_drive_jacobians_match_central_differences(architecture, limit_A, pump_law):
    """The analytic Jacobians the stiff integrator uses, against central differences of
    the right-hand side, at states inside and at the limiter's and integrator's corners,
    with the load of eq. (2.16) and with the characterised pump's torque law."""
    from hafo_id.identify import drive as d
    from hafo_id.parameters import load_parameters

    t = np.linspace(0.0, 1.0, 101)
    terms = (0.01, 4e-5, 0.275, 0.65, 73.0) if pump_law else None
    run = d.DriveRun.from_series("j", t, np.zeros_like(t), 150.0, 0.1, 2e6 * np.clip((t - 0.1) / 0.3, 0.0, 1.0),
                                 load_torque_terms=terms)
    gains = (0.15, 1.3) if architecture == "current" else (0.09, 0.75)
    p = d.drive_vector(load_parameters("prototype"), run, limit_A, gains=gains)
    kern = d._drive_current_mode if architecture == "current" else d._drive
    for y in ([1.0, 50.0, 0.5], [2.1, 20.0, 3.0], [1.95, 100.0, 1.9], [0.5, 140.0, -0.2]):
        y = np.array(y)
        dy, jac, dfdt = np.zeros(3), np.zeros((3, 3)), np.zeros(3)
        kern(0.3, 0.3, y, p, dy, jac, dfdt)
        num = np.zeros((3, 3))
        for k in range(3):
            h = 1e-6 * max(1.0, abs(y[k]))
            up, dn = y.copy(), y.copy()
            up[k] += h
            dn[k] -= h
            a, b = np.zeros(3), np.zeros(3)
            kern(0.3, 0.3, up, p, a, None, None)
            kern(0.3, 0.3, dn, p, b, None, None)
            num[:, k] = (a - b) / (2 * h)
        np.testing.assert_allclose(jac, num, rtol=1e-5, atol=1e-6 * np.max(np.abs(num)))
        a, b = np.zeros(3), np.zeros(3)  # df/dt: the load table is the only time dependence
        kern(0.3 + 1e-6, 0.3 + 1e-6, y, p, a, None, None)
        kern(0.3 - 1e-6, 0.3 - 1e-6, y, p, b, None, None)
        np.testing.assert_allclose(dfdt, (a - b) / 2e-6, rtol=1e-5, atol=1e-6 * max(1.0, np.max(np.abs(dfdt))))
