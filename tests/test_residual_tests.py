"""Residual tests (hafo_id.diagnose.residual_tests) on series with known answers.

Each statistic on synthetic series whose truth is known: white noise is rejected at
the nominal rate, an AR(1) noise model is recovered and whitens its series, a lagged
dependence on an input is found at its lag, Holm's adjusted p-values match a hand
computation; and, on records the model makes itself, the exact model passes the
position tests while a model without the seal friction the rig has is rejected.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import stats

from hafo_id.diagnose import residual_tests as rt


def _binomial_band(n: int, rate: float, level: float = 0.999) -> tuple[int, int]:
    """Two-sided ``level`` band of the number of rejections among ``n`` draws."""
    lo, hi = stats.binom.interval(level, n, rate)
    return int(lo), int(hi)


def _quiet(rng, make) -> list[tuple[np.ndarray, int]]:
    """Six rest segments (50 samples, mean removed) and six steady tails (60 samples,
    quadratic removed), as a record of six runs has them."""
    return [(make(50), 0) for _ in range(6)] + [(make(60), 2) for _ in range(6)]


def _ar1(rng, n: int, phi: float, sigma: float = 1.0) -> np.ndarray:
    x = np.empty(n + 200)
    a = rng.normal(0.0, sigma, n + 200)
    x[0] = a[0] / math.sqrt(1 - phi**2)
    for k in range(1, x.size):
        x[k] = phi * x[k - 1] + a[k]
    return x[200:]


def test_white_noise_is_rejected_at_the_nominal_rate():
    """200 white records: noise model from the quiet parts, whitened 140-sample phase,
    Ljung-Box; the rejections at 1 % and 5 % are within the binomial 99.9 % band."""
    rng = np.random.default_rng(11)
    p = []
    for _ in range(200):
        model = rt.fit_noise_model(_quiet(rng, rng.standard_normal))
        x = rng.standard_normal(140)
        e = model.whiten(x - x.mean())
        p.append(rt.ljung_box(e, 10)[1])
    p = np.asarray(p)
    for alpha in (0.01, 0.05):
        lo, hi = _binomial_band(p.size, alpha)
        assert lo <= int(np.sum(p < alpha)) <= hi, (alpha, int(np.sum(p < alpha)))
    # and the p-values are uniform (Kolmogorov-Smirnov)
    assert stats.kstest(p, "uniform").pvalue > 0.001


def test_ar1_noise_model_recovered_and_its_whitened_series_white():
    phi, sigma = 0.7, 2.0e3
    rng = np.random.default_rng(5)
    model = rt.fit_noise_model(_quiet(rng, lambda n: _ar1(rng, n, phi, sigma)))
    n = model.n
    assert model.order == 1
    # Yule-Walker's standard error sqrt((1 - phi^2) / N) (Brockwell & Davis, Example 5.1.1)
    assert abs(model.phi[0] - phi) < 3 * math.sqrt((1 - phi**2) / n), model.phi
    assert abs(model.sigma / sigma - 1) < 3 / math.sqrt(2 * n), model.sigma
    # the series it models, whitened: the raw series fails Ljung-Box, the whitened one passes
    p_raw, p_white = [], []
    for _ in range(100):
        x = _ar1(rng, 140, phi, sigma)
        p_raw.append(rt.ljung_box(x, 10)[1])
        e = model.whiten(x - x.mean())
        p_white.append(rt.ljung_box(e, 10)[1])
        assert e.size == 139
    assert np.all(np.asarray(p_raw) < 1e-6)
    lo, hi = _binomial_band(100, 0.05)
    assert lo <= int(np.sum(np.asarray(p_white) < 0.05)) <= hi


def test_detrending_bias_is_removed_from_the_autocovariance():
    """White noise in 30-sample segments each detrended by a quadratic: the naive
    lag-1 autocorrelation is biased negative (about -(d + 1)/n); the corrected
    estimate is not."""
    rng = np.random.default_rng(2)
    segs = [(rng.standard_normal(30), 2) for _ in range(3000)]
    naive = []
    for y, _ in segs:
        t = np.linspace(-1, 1, y.size)
        e = y - np.polyval(np.polyfit(t, y, 2), t)
        naive.append(float(e[:-1] @ e[1:]) / float(e @ e))
    c, dof = rt.pooled_autocovariance(segs, 4)
    assert dof == 3000 * 27
    assert np.mean(naive) < -0.05
    se = 1 / math.sqrt(dof)
    assert np.all(np.abs(c[1:] / c[0]) < 4 * se), c / c[0]
    assert abs(c[0] - 1.0) < 4 * math.sqrt(2 / dof)


def test_levinson_durbin_solves_yule_walker_of_a_known_ar2():
    """Autocovariances of AR(2) phi = (0.5, -0.3), sigma^2 = 1 (closed form,
    Brockwell & Davis §3.3): order 2 gives the coefficients back, order 3 a zero."""
    p1, p2 = 0.5, -0.3
    rho1 = p1 / (1 - p2)
    rho = [1.0, rho1, p1 * rho1 + p2]
    for _ in range(3):
        rho.append(p1 * rho[-1] + p2 * rho[-2])
    g0 = 1.0 / (1 - p1 * rho[1] - p2 * rho[2])
    fits = rt.levinson_durbin(g0 * np.asarray(rho))
    phi2, s2 = fits[2]
    np.testing.assert_allclose(phi2, [p1, p2], atol=1e-12)
    assert s2 == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(fits[3][0], [p1, p2, 0.0], atol=1e-12)


def test_ljung_box_matches_its_formula():
    rng = np.random.default_rng(3)
    e = _ar1(rng, 80, 0.3)
    rho = rt.normalised_acf(e, 6)
    q_hand = 80 * 82 * float(np.sum(rho**2 / (80 - np.arange(1, 7))))
    q, p = rt.ljung_box(e, 6)
    assert q == pytest.approx(q_hand, rel=1e-10)
    assert p == pytest.approx(stats.chi2.sf(q_hand, 6), rel=1e-10)


def test_lagged_input_dependence_found_at_its_lag():
    """e_t = 0.5 w_(t-3) + a_t: the cross-correlation peaks at +3 with
    r = 0.5 / sqrt(1.25), outside the band, and nowhere else is the peak; an
    independent residual is not rejected at the nominal rate."""
    rng = np.random.default_rng(7)
    n = 400
    w = rng.standard_normal(n + 3)
    e = 0.5 * w[:-3] + rng.standard_normal(n + 3)[3:]
    res = rt.cross_correlation_test(e, w[3:], 5)
    r = np.asarray(res["ccf"])
    lags = np.arange(-5, 6)
    assert lags[np.argmax(np.abs(r))] == 3
    assert r[lags == 3][0] == pytest.approx(0.5 / math.sqrt(1.25), abs=3 / math.sqrt(n))
    assert 3 in res["lags_outside_band"]
    assert res["df"] == 11 and res["p"] < 1e-10
    # the sign convention: the residual leading the input shows at negative lags
    lead = rt.cross_correlation_test(w[3:], e, 5)
    assert lags[np.argmax(np.abs(lead["ccf"]))] == -3
    p_null = [rt.cross_correlation_test(rng.standard_normal(200), rng.standard_normal(200), 5)["p"]
              for _ in range(200)]
    lo, hi = _binomial_band(200, 0.05)
    assert lo <= int(np.sum(np.asarray(p_null) < 0.05)) <= hi


def test_holm_adjusted_p_values_by_hand():
    """p = (0.01, 0.04, 0.03, 0.005), m = 4: sorted 0.005, 0.01, 0.03, 0.04 times
    4, 3, 2, 1 -> 0.02, 0.03, 0.06, 0.04 -> monotone 0.02, 0.03, 0.06, 0.06."""
    adj, reject = rt.holm([0.01, 0.04, 0.03, 0.005], alpha=0.05)
    np.testing.assert_allclose(adj, [0.03, 0.06, 0.06, 0.02], rtol=1e-12)
    assert reject.tolist() == [True, False, False, True]
    adj, reject = rt.holm([0.01, 0.04, 0.03, 0.005], alpha=0.01)
    assert not reject.any()


def test_noise_model_refuses_a_constant_signal():
    with pytest.raises(ValueError, match="constant"):
        rt.fit_noise_model([(np.zeros(60), 0), (np.full(60, 3.0), 0)])
    with pytest.raises(ValueError, match="too few"):
        rt.fit_noise_model([(np.arange(10.0), 0)])


@pytest.mark.slow
def test_model_bench_exact_model_passes_and_missing_friction_is_rejected(tmp_path):
    """Records the model makes itself (seal friction 40 N): the exact model (true
    parameters and calibration gains) leaves a position residual no test rejects;
    the model without the friction is rejected, Holm-controlled."""
    from benchdata import ingest_record
    from model_bench import LiftTruth, record_lift_test

    from hafo_id.identify.transient import BASELINE_FREE, ModelSpec, prepare_runs

    truth = LiftTruth(effects={"seal_friction": {"F_coulomb_N": 40.0}}, duration_s=2.3)
    rec = record_lift_test("lift-rt", truth, seed=4, speeds_rpm=(800, 2000), loads_lbf=(55, 105))
    runs = prepare_runs([ingest_record(rec, tmp_path)])
    gains = {"position_gain_error": rec.truth["instruments"]["position"]["gain_error"],
             "pressure_gain_error": rec.truth["instruments"]["pressure"]["gain_error"]}
    sensors = tuple(dataclasses.replace(fp, value=gains[fp.name]) for fp in BASELINE_FREE
                    if fp.effect == "sensor")
    exact = rt.residual_tests(ModelSpec(truth.parameter_set(), truth.effects, sensors), runs, n_jobs=1)
    assert exact["n_tests"] >= 3 * len(runs)
    assert {t["channel"] for t in exact["tests"]} == {"position", "pressure_rod"}
    position = [t for t in exact["tests"] if t["channel"] == "position" and "p" in t]
    assert position and not any(t["reject"] for t in position)
    assert set(exact["noise_models"]) == {"lift-rt/position", "lift-rt/pressure_rod"}
    # the rest samples on the potentiometer's rail (0 V) are censored, never tested
    for t in position:
        if t["phase"] == "start" and "t_from_s" in t:
            run = next(r for r in runs if r.name == t["run"])
            k = int(np.searchsorted(run.t_full_s, t["t_from_s"]))
            assert run.measured["position_V"][k] > 0
    missing = rt.residual_tests(ModelSpec(truth.parameter_set(), {}, sensors), runs, n_jobs=1)
    assert missing["structure_remains"]
    assert missing["whiteness_p"] < 1e-6
    assert any(r.split("/")[1] == "position" for r in missing["rejected"])


def test_the_fits_estimation_error_is_taken_out_before_the_tests(tmp_path):
    """Records the model makes itself (old same-code bench): with the exact structure
    fitted, the position drifts from the record by the fit's estimation error, which
    the fit's own objective (filtered velocity, rod pressure) cannot see but the
    position's noise shows.  Seed 2006 of the benchmark: tested at the fitted values
    the family rejects; after the linearised correction on the tested channels
    nothing does, and the whitened residual's sum of squares is the number of its rows
    to within its chi-square spread.  At the true parameters the correction removes
    about as much as its rank (the expectation of a chi-square with that many degrees
    of freedom)."""
    from benchdata import ingest_record
    from model_bench import LiftTruth, record_lift_test

    from hafo_id.identify.transient import BASELINE_FREE, ModelSpec, fit, prepare_runs

    truth = LiftTruth(duration_s=2.3)
    rec = record_lift_test("lift-rt2006", truth, seed=2006, speeds_rpm=(800, 2000))
    runs = prepare_runs([ingest_record(rec, tmp_path)])
    res = fit(ModelSpec(truth.parameter_set(), {}, BASELINE_FREE), runs, 40, n_jobs=1)
    plain = rt.residual_tests(res.spec, runs, n_jobs=1, adjust_for_fit=False)
    adjusted = rt.residual_tests(res.spec, runs, n_jobs=1)
    assert plain["structure_remains"] and plain["fit_adjustment"] is None
    assert not adjusted["structure_remains"], adjusted["rejected"]
    fa = adjusted["fit_adjustment"]
    assert fa["rank"] == len(BASELINE_FREE) and not fa["left_out"]
    before, after = fa["sum_of_squares"]
    assert after < before
    assert abs(after - fa["rows"]) < 5 * math.sqrt(2 * fa["rows"]), (after, fa["rows"])
    # at the true parameters (free: the two calibration gains, at their true values)
    gains = {"position_gain_error": rec.truth["instruments"]["position"]["gain_error"],
             "pressure_gain_error": rec.truth["instruments"]["pressure"]["gain_error"]}
    sensors = tuple(dataclasses.replace(fp, value=gains[fp.name]) for fp in BASELINE_FREE if fp.effect == "sensor")
    at_truth = rt.residual_tests(ModelSpec(truth.parameter_set(), {}, sensors), runs, n_jobs=1)["fit_adjustment"]
    drop = at_truth["sum_of_squares"][0] - at_truth["sum_of_squares"][1]
    assert at_truth["rank"] == 2 and 0 <= drop < 25, drop


def test_structure_remains_is_said_only_when_a_holm_controlled_test_rejects():
    from hafo_id.diagnose.residuals import describe

    sig = {"detail": {}}
    quiet = {"structure_remains": False, "rejected": [], "whiteness_p": 0.03, "cross_correlation_p": 1.0}
    assert "structure remains" not in describe(sig, quiet)
    assert "consistent with the instruments' noise" in describe(sig, quiet)
    loud = {"structure_remains": True, "rejected": ["s0800_l055/position/plateau/ljung_box"],
            "whiteness_p": 1e-9, "cross_correlation_p": 0.4}
    words = describe(sig, loud)
    assert "structure remains" in words and "position plateau" in words and "1e-09" in words
    # synthetic runs without measured channels: nothing is claimed either way
    none = {"structure_remains": None, "rejected": [], "whiteness_p": None}
    assert "structure" not in describe(sig, none) and "noise" not in describe(sig, none)


def test_phases_end_where_the_piston_moves_and_where_both_signals_reach_ninety_percent():
    """A synthetic run: the piston leaves rest at 0.55 s (velocity 0.02 m/s, time
    constant 0.05 s), the rod pressure rises from the command at 0.5 s with 0.15 s.
    The start ends when the position has moved six noise sd (closed form), the rise
    when the slower signal, the pressure, reaches 90 %: 0.5 + 0.15 ln 10 s."""
    from types import SimpleNamespace

    t = np.arange(0, 2.3, 0.01)
    tau_v, v_ss, t_go = 0.05, 0.02, 0.55
    s = np.clip(t - t_go, 0, None)
    v = v_ss * (1 - np.exp(-s / tau_v))
    x = v_ss * (s - tau_v * (1 - np.exp(-s / tau_v)))
    p = 1.5e6 * (1 - np.exp(-np.clip(t - 0.5, 0, None) / 0.15))
    keep = t >= 0.4
    run = SimpleNamespace(t_s=t[keep], t_full_s=t, velocity_m_s=v[keep], pressure_Pa=p[keep],
                          experiment=SimpleNamespace(command_start_s=0.5), position_noise_m=1e-5,
                          measured={"position_m": x})
    ph = rt.run_phases(run)
    assert ph["start"][0] == pytest.approx(0.4)
    # first sample with x > 6e-5 m
    assert ph["start"][1] == pytest.approx(t[np.flatnonzero(x > 6e-5)[0]])
    assert ph["rise"] == (ph["start"][1], ph["plateau"][0])
    t90 = 0.5 + 0.15 * math.log(10)
    assert t90 <= ph["plateau"][0] < t90 + 0.0101
