"""The term library and sparse regression of ``diagnose.locate`` (issue #16 part 2).

A disturbance that IS a known combination of library terms plus coloured noise is
regressed on the library: the support must be the terms that made it and each true
coefficient inside its 95 % interval; coloured noise alone must give no term.  The
disturbances here are synthetic ``BalanceDisturbance``-like objects on lift-like
signals (the regression sees only the interface's fields).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from hafo_id.diagnose.locate import (
    build_library,
    coefficient_unit,
    integrated_time,
    locate,
    sparse_regression,
)


def _signals(rng, speed_m_s: float, load_Pa: float, n: int = 600, dt: float = 0.005):
    """A lift and a lowering: up at ``speed_m_s`` after a ramp, a stop, down slower."""
    t = np.arange(n) * dt
    v = np.where(t < 0.2, speed_m_s * t / 0.2, speed_m_s)
    v = np.where(t > 1.6, speed_m_s * np.clip(1 - (t - 1.6) / 0.1, 0, 1), v)
    v = np.where(t > 2.2, -0.5 * speed_m_s * np.clip((t - 2.2) / 0.1, 0, 1), v)
    x = np.cumsum(v) * dt
    p_rod = load_Pa * (1 - np.exp(-t / 0.05)) + 2e5 * v / speed_m_s
    p_cap = 1e5 + 0.3e5 * np.sin(2 * np.pi * t / 2.9) + 0.1e5 * v / speed_m_s
    omega = 150 * v / speed_m_s + 5.0
    pm = p_rod + rng.normal(0, 2e3, n)
    return {"t_s": t, "x_m": x, "v_m_s": v, "p_rod_Pa": p_rod, "p_cap_Pa": p_cap,
            "dp_Pa": p_cap - p_rod, "omega_rad_s": omega,
            "dp_rod_dt_Pa_s": np.gradient(p_rod, t), "measured_p_rod_Pa": pm}


def _ar1(rng, n: int, sd: float, phi: float = 0.97):
    e = rng.normal(0, sd * np.sqrt(1 - phi**2), n)
    out = np.empty(n)
    out[0] = rng.normal(0, sd)
    for i in range(1, n):
        out[i] = phi * out[i - 1] + e[i]
    return out


def _disturbance(rng, truth: dict, noise_sd: float):
    runs = []
    for k, (speed, load) in enumerate([(0.04, 2e6), (0.08, 3e6), (0.12, 4e6), (0.06, 2.5e6)]):
        s = _signals(rng, speed, load)
        lib = build_library([s])
        cols = dict(zip(lib.keys(), lib.theta.T, strict=True))
        d = sum(c * cols[key] for key, c in truth.items()) if truth else np.zeros(s["t_s"].size)
        value = d + _ar1(rng, s["t_s"].size, noise_sd)
        sd = np.full(s["t_s"].size, noise_sd)
        runs.append(SimpleNamespace(run=f"r{k}", t_s=s["t_s"], value=value, sd=sd,
                                    signals={k2: v for k2, v in s.items() if k2 != "t_s"}))
    # the walk's intensity that makes the estimate's error as correlated as the AR(1):
    # P/q = tau dt with tau = (1 + phi)/(1 - phi) (``locate.error_time``)
    q = noise_sd**2 / ((1 + 0.97) / (1 - 0.97) * 0.005)
    return SimpleNamespace(balance="piston_force", unit="N", runs=runs, q=q, loglik_gain=50.0,
                           delta_bic=90.0, explained_fraction=0.6, p_value=1e-9)


def test_a_known_combination_is_recovered_with_its_support_and_coefficients():
    """d = 20 N sign(v) + 300 N s/m v + AR(1) noise of 2 N: the support is {sign(v), v}
    and each true coefficient is inside its HAC 95 % interval."""
    rng = np.random.default_rng(16)
    truth = {"sign_v": 20.0, "v": 300.0}
    bd = _disturbance(rng, truth, noise_sd=2.0)
    entry, reg, lib = locate(bd)
    got = {lib.terms[k].key: j for j, k in enumerate(reg.support)}
    assert set(got) == set(truth), entry["terms"]
    for key, c in truth.items():
        lo, hi = reg.interval95[got[key]]
        assert lo < c < hi, (key, c, lo, hi)
        assert hi - lo < 0.3 * abs(c), (key, lo, hi)  # informative, not just wide
    assert reg.explained_fraction > 0.9
    units = {t["key"]: t["unit"] for t in entry["terms"]}
    assert units == {"sign_v": "N", "v": "N/(m/s)"}
    assert "seal_friction" in entry["matches_registry_effect"]


def test_a_pressure_lag_term_in_the_pressure_measurement():
    """A first-order transducer lag τ = 20 ms reads p - τ dp/dt: the located term is
    dp_rod/dt with coefficient -τ [s], and the words give the lag in ms."""
    rng = np.random.default_rng(7)
    bd = _disturbance(rng, {"dp_dt": -0.02}, noise_sd=300.0)
    bd.balance, bd.unit = "pressure_measurement", "Pa"
    entry, reg, lib = locate(bd)
    keys = [lib.terms[k].key for k in reg.support]
    assert "dp_dt" in keys, entry["terms"]
    j = keys.index("dp_dt")
    assert reg.interval95[j, 0] < -0.02 < reg.interval95[j, 1]
    assert "lags the pressure by about" in entry["words"]


def test_coloured_noise_alone_gives_no_term():
    """A disturbance of pure AR(1) noise (correlation time ~65 samples): no term."""
    for seed in (1, 2, 3):
        rng = np.random.default_rng(seed)
        bd = _disturbance(rng, {}, noise_sd=5.0)
        entry, reg, _ = locate(bd)
        assert reg.support == [], (seed, entry["terms"])
        assert entry["terms"] == []


def test_integrated_time_of_an_ar1_matches_its_closed_form():
    """τ = (1 + φ)/(1 - φ) for AR(1)."""
    rng = np.random.default_rng(0)
    x = _ar1(rng, 200_000, 1.0, phi=0.8)
    assert integrated_time(x) == pytest.approx(9.0, rel=0.1)


def test_units_and_errors():
    assert coefficient_unit("m3/s", "Pa") == "m3/s/Pa"
    assert coefficient_unit("N", "m2/s2") == "N/(m2/s2)"
    assert coefficient_unit("Pa", "1") == "Pa"
    rng = np.random.default_rng(0)
    s = _signals(rng, 0.05, 2e6)
    lib = build_library([s])
    with pytest.raises(ValueError, match="not finite"):
        sparse_regression(lib, np.full(lib.theta.shape[0], np.nan), np.ones(lib.theta.shape[0]))


def test_a_delayed_reading_reads_as_a_lag_in_ms():
    """p_m = p + a (p(t - 100 ms) - p(t)) with a = 0.3 ~ p - 30 ms dp/dt: located as the
    100 ms copy or as dp/dt, and said as a lag of about 30 ms either way."""
    rng = np.random.default_rng(11)
    bd = _disturbance(rng, {"p_delay_100ms": 0.3}, noise_sd=300.0)
    bd.balance, bd.unit = "pressure_measurement", "Pa"
    entry, reg, lib = locate(bd)
    assert reg.support, entry["terms"]
    lead = entry["terms"][0]
    assert lead["key"] in ("p_delay_100ms", "dp_dt"), entry["terms"]
    lag_ms = 100 * lead["coefficient"] if lead["key"] == "p_delay_100ms" else -1e3 * lead["coefficient"]
    assert lag_ms == pytest.approx(30.0, rel=0.2)
    assert "lag" in entry["words"] and " ms" in entry["words"]


def test_a_law_shared_by_the_runs_explains_as_much_on_held_out_runs():
    """d = 20 N sign(v) + 300 N s/m v in every run: predicting each run from the
    coefficients fitted on the others explains as much as the fit on all (within 2 %)."""
    rng = np.random.default_rng(16)
    bd = _disturbance(rng, {"sign_v": 20.0, "v": 300.0}, noise_sd=2.0)
    entry, reg, _ = locate(bd)
    assert reg.explained_fraction_held_out == pytest.approx(reg.explained_fraction, abs=0.02)
    assert entry["explained_fraction_held_out"] == pytest.approx(0.6 * reg.explained_fraction_held_out)


def test_a_term_that_describes_one_run_explains_nothing_held_out():
    """y = X b in one run of four, zero in the others: in-sample the term explains a
    quarter-weighted share; each run predicted from the others explains nothing
    (the held-out share is at most zero)."""
    from hafo_id.diagnose.locate import _held_out_fraction

    rng = np.random.default_rng(3)
    n = 400
    run_index = np.repeat(np.arange(4), n)
    X = rng.normal(size=(4 * n, 1))
    y = np.where(run_index == 0, 2.0 * X[:, 0], 0.0) + rng.normal(0, 0.1, 4 * n)
    xi = np.linalg.lstsq(X, y, rcond=None)[0]
    in_sample = 1 - np.sum((y - X @ xi) ** 2) / np.sum(y**2)
    held = _held_out_fraction(X, y, run_index, [0, 1, 2, 3], float(np.sum(y**2)))
    assert in_sample > 0.2
    assert held <= 0.0
    assert _held_out_fraction(X[:n], y[:n], run_index[:n], [0], float(np.sum(y[:n] ** 2))) is None


def test_a_located_term_below_the_registry_bar_is_not_reported_as_missing():
    """The bar: a share of the residual that lowers its RMS by the registry's
    min_improvement (10 % -> 0.19); an entry under it, or with no term, is not material
    and its words say why."""
    from hafo_id.diagnose.locate import mark_material, material_share

    assert material_share({"settings": {"min_improvement": 0.10}}) == pytest.approx(0.19)
    assert material_share(None) == pytest.approx(0.19)
    assert material_share({"settings": {"min_improvement": 0.2}}) == pytest.approx(0.36)
    above = {"terms": [{"key": "v"}], "explained_fraction": 0.5, "explained_fraction_held_out": 0.25,
             "words": "Something is missing."}
    below = {"terms": [{"key": "v"}], "explained_fraction": 0.5, "explained_fraction_held_out": 0.1,
             "words": "Something is missing."}
    none = {"terms": [], "explained_fraction": 0.0, "explained_fraction_held_out": None, "words": "x"}
    assert mark_material(above, 0.19)["material"] is True
    assert mark_material(below, 0.19)["material"] is False
    assert below["words"].startswith("Not reported as missing: its terms explain 10 % of the residual on runs")
    assert mark_material(none, 0.19)["material"] is False
    assert "no term of the library describes it" in none["words"]
