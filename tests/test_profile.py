"""Profile-likelihood intervals (identify.profile) against known answers: the exact
interval of a linear-Gaussian problem, coverage of a log-scaled decay
time (asymmetric in value space), the closed-form one-sided interval of an optimum
on its bound, the autocorrelation correction on AR(1) noise, and the transient fit's
own objective."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from hafo_id.identify.plateaus import integrated_autocorr_time
from hafo_id.identify.profile import (
    CHI2_1_95,
    fit_intervals,
    profile_intervals,
    scaled_deviance_unit,
)

Z = math.sqrt(CHI2_1_95)  # 1.95996...
INF = np.inf


def _linear(A, y):
    def residuals(us):
        return [A @ u - y for u in us]

    return residuals


def test_linear_gaussian_profile_equals_the_exact_interval():
    rng = np.random.default_rng(1)
    n, sigma = 60, 0.3
    x = np.linspace(0, 2, n)
    A = np.column_stack([np.ones(n), x, x**2])
    y = A @ np.array([1.0, -0.5, 0.25]) + rng.normal(0, sigma, n)
    u_hat = np.linalg.lstsq(A, y, rcond=None)[0]
    r = A @ u_hat - y
    s2 = float(r @ r) / (n - 3)
    sd = np.sqrt(s2 * np.diag(np.linalg.inv(A.T @ A)))
    profs = profile_intervals(
        _linear(A, y),
        u_hat,
        np.full(3, -INF),
        np.full(3, INF),
        [0, 1, 2],
        scaled_deviance_unit(r, 3, 1.0),
    )
    for k, p in enumerate(profs):
        assert p.low_u == pytest.approx(u_hat[k] - Z * sd[k], rel=1e-6, abs=1e-9)
        assert p.high_u == pytest.approx(u_hat[k] + Z * sd[k], rel=1e-6, abs=1e-9)
        assert p.notes == []


def test_a_bound_inside_the_interval_makes_that_side_none():
    # the same linear problem with the slope's lower bound half a standard error below
    # its optimum: the profile reaches the bound below 3.84, the upper side is exact
    rng = np.random.default_rng(2)
    n = 40
    x = np.linspace(-1, 1, n)
    A = np.column_stack([np.ones(n), x])
    y = A @ np.array([0.2, 1.0]) + rng.normal(0, 0.2, n)
    u_hat = np.linalg.lstsq(A, y, rcond=None)[0]
    r = A @ u_hat - y
    sd = math.sqrt(float(r @ r) / (n - 2) * np.linalg.inv(A.T @ A)[1, 1])
    lo, hi = np.array([-INF, u_hat[1] - 0.5 * sd]), np.array([INF, 10.0])
    (p,) = profile_intervals(_linear(A, y), u_hat, lo, hi, [1], scaled_deviance_unit(r, 2, 1.0))
    assert p.low_u is None
    assert p.high_u == pytest.approx(u_hat[1] + Z * sd, rel=1e-6)


@pytest.mark.parametrize("side", [-1.0, 1.0])
def test_an_optimum_on_its_bound_gives_a_one_sided_interval_with_the_closed_form_end(side):
    """y = a x + b with a >= 0 (side -1) or a <= 0 (side +1), data made with a on the
    wrong side: the optimum is a = 0 on the bound.  The unconstrained profile is
    S_min + (a - a_u)² / c with c = [(AᵀA)⁻¹]_aa, so the interval's free end solves
    (a - a_u)² = a_u² + 3.84 s² c: a = a_u - side * sqrt(a_u² + 3.84 s² c)."""
    rng = np.random.default_rng(3)
    n = 50
    x = np.linspace(0, 1, n)
    A = np.column_stack([x, np.ones(n)])
    y = A @ np.array([0.3 * side, 1.0]) + rng.normal(0, 0.1, n)
    a_u = np.linalg.lstsq(A, y, rcond=None)[0][0]
    assert a_u * side > 0  # the unconstrained optimum is outside the bound
    u_hat = np.array([0.0, float(np.mean(y))])  # the constrained optimum: a on its bound
    r = A @ u_hat - y
    unit = scaled_deviance_unit(r, 2, 1.0)
    lo = np.array([0.0, -INF]) if side < 0 else np.array([-5.0, -INF])
    hi = np.array([5.0, INF]) if side < 0 else np.array([0.0, INF])
    (p,) = profile_intervals(_linear(A, y), u_hat, lo, hi, [0], unit)
    c = np.linalg.inv(A.T @ A)[0, 0]
    end = a_u - side * math.sqrt(a_u**2 + CHI2_1_95 * unit * c)
    if side < 0:
        assert p.low_u is None and p.high_u == pytest.approx(end, rel=1e-4)
    else:
        assert p.high_u is None and p.low_u == pytest.approx(end, rel=1e-4)


def test_a_jump_in_the_objective_gives_no_interval_rather_than_a_narrow_one():
    """A switching effect can make the objective jump: here the residuals gain a step
    just above the optimum of the slope.  The first profile step (one local standard
    error) then raises D far past what a smooth objective allows, and the parameter
    gets no interval (rough, with a note) instead of a spuriously narrow one."""
    rng = np.random.default_rng(6)
    n = 40
    x = np.linspace(-1, 1, n)
    A = np.column_stack([np.ones(n), x])
    y = A @ np.array([0.2, 1.0]) + rng.normal(0, 0.2, n)
    u_hat = np.linalg.lstsq(A, y, rcond=None)[0]
    r = A @ u_hat - y
    sd = math.sqrt(float(r @ r) / (n - 2) * np.linalg.inv(A.T @ A)[1, 1])

    step = np.where(np.arange(n) % 2 == 0, 1.0, -1.0)  # no other parameter absorbs it

    def jumpy(us):
        return [A @ u - y + (step if u[1] > u_hat[1] + 0.1 * sd else 0.0) for u in us]

    lo, hi = np.full(2, -INF), np.full(2, INF)
    (p,) = profile_intervals(jumpy, u_hat, lo, hi, [1], scaled_deviance_unit(r, 2, 1.0))
    assert p.rough and any("not smooth" in note for note in p.notes)
    (q,) = profile_intervals(_linear(A, y), u_hat, lo, hi, [1], scaled_deviance_unit(r, 2, 1.0))
    assert not q.rough


def _decay_fit(rng, t, amp, tau_s, sigma):
    y = amp * np.exp(-t / tau_s) + rng.normal(0, sigma, t.size)

    def residuals(us):
        return [np.exp(u[0]) * np.exp(-t / np.exp(u[1])) - y for u in us]

    lo, hi = np.log([1e-3, 1e-3]), np.log([1e3, 1e3])
    fit = least_squares(
        lambda u: residuals([u])[0],
        np.log([1.0, 1.0]),
        bounds=(lo, hi),
        xtol=1e-12,
        ftol=1e-12,
        gtol=1e-12,
    )
    r = fit.fun
    return residuals, fit.x, lo, hi, fit.jac, r


def test_log_scaled_decay_time_interval_is_asymmetric_and_covers_about_95_percent():
    """y = A exp(-t/T) + noise, fitted in (log A, log T): the interval of T is
    asymmetric in value space and contains the truth in about 95 % of 100 draws."""
    rng = np.random.default_rng(4)
    t = np.linspace(0, 1.0, 30)
    amp, tau_s, sigma = 2.0, 0.4, 0.15
    covered, ratios, width_vs_wald = 0, [], []
    for _ in range(100):
        residuals, u_hat, lo, hi, J, r = _decay_fit(rng, t, amp, tau_s, sigma)
        unit = scaled_deviance_unit(r, 2, 1.0)
        (p,) = profile_intervals(residuals, u_hat, lo, hi, [1], unit)
        low, high = math.exp(p.low_u), math.exp(p.high_u)
        T = math.exp(u_hat[1])
        covered += low <= tau_s <= high
        ratios.append((high - T) / (T - low))
        sd_u = math.sqrt(unit * np.linalg.inv(J.T @ J)[1, 1])
        width_vs_wald.append((p.high_u - p.low_u) / (2 * Z * sd_u))
    assert 0.89 <= covered / 100 <= 1.0, covered
    assert np.median(ratios) > 1.1 and min(ratios) > 1.0  # longer towards long decay times
    assert 0.8 < np.median(width_vs_wald) < 1.4  # a likelihood interval, not a blown-up one


def test_autocorrelated_noise_naive_interval_undercovers_tau_corrected_covers():
    """AR(1) noise (phi = 0.9, tau = 19): treating the residuals as independent makes
    the intercept's and slope's intervals sqrt(tau) too narrow; dividing the rise by
    s² tau (tau from the residuals) restores the coverage."""
    rng = np.random.default_rng(5)
    n, phi = 2000, 0.9
    x = np.linspace(0, 1, n)
    A = np.column_stack([np.ones(n), x])
    naive = corrected = total = 0
    for _ in range(60):
        e = np.empty(n)
        e[0] = rng.normal(0, 1 / math.sqrt(1 - phi**2))
        for i in range(1, n):
            e[i] = phi * e[i - 1] + rng.normal()
        y = A @ np.array([1.0, 2.0]) + 0.1 * e
        u_hat = np.linalg.lstsq(A, y, rcond=None)[0]
        r = A @ u_hat - y
        tau = integrated_autocorr_time(r)
        lo, hi = np.full(2, -INF), np.full(2, INF)
        for kind, unit in (
            ("naive", scaled_deviance_unit(r, 2, 1.0)),
            ("tau", scaled_deviance_unit(r, 2, tau)),
        ):
            for p, truth in zip(
                profile_intervals(_linear(A, y), u_hat, lo, hi, [0, 1], unit),
                (1.0, 2.0),
                strict=True,
            ):
                hit = p.low_u <= truth <= p.high_u
                if kind == "naive":
                    naive += hit
                    total += 1
                else:
                    corrected += hit
    assert naive / total < 0.6, naive / total
    assert corrected / total >= 0.85, corrected / total


# ------------------------------------------------------------------ the transient fit


def _lift_runs(seed: int, points=((800, 55), (2000, 105)), effects=None):
    from hafo_id.circuit import LiftExperiment
    from hafo_id.circuit.simulation import simulate
    from hafo_id.identify.transient import RunData
    from hafo_id.io.ingest import differentiate
    from hafo_id.parameters import load_parameters

    p = load_parameters(
        "prototype",
        {
            "cylinder_stroke_m": 0.0508,
            "cylinder_leak_area_m2": 8e-8,
            "fluid_bulk_modulus_Pa": 1.2e9,
        },
    )
    rng = np.random.default_rng(seed)
    out = []
    for rpm, lbf in points:
        exp = LiftExperiment.from_test_point(rpm, lbf, duration_s=1.6, sample_rate_Hz=100.0)
        res = simulate(p, exp, effects)
        t = res.time_s
        x = res["position_m"] + rng.normal(0, 2e-6, t.size)
        pr = res["pressure_rod_Pa"] + rng.normal(0, 3e3, t.size)
        keep = t >= exp.command_start_s - 0.1
        out.append(
            RunData(
                "synthetic",
                f"s{rpm}_l{lbf}",
                exp,
                t[keep],
                differentiate(t, x, 0.25)[keep],
                pr[keep],
                float(rpm),
                exp.load_N,
                0.25,
                2e-6,
                t,
            )
        )
    return out


@pytest.mark.slow
def test_transient_fit_profile_reuses_the_fit_objective_and_covers_the_truth():
    from hafo_id.identify.transient import (
        SENSOR_PARAMETERS,
        ModelSpec,
        SimulationCounter,
        fit,
        penalised_residuals,
    )
    from hafo_id.parameters import SPEC_BY_NAME, load_parameters

    free = (
        SPEC_BY_NAME["cylinder_leak_area_m2"].varied(start=1.5e-7),
        SPEC_BY_NAME["fluid_bulk_modulus_Pa"].varied(start=0.7e9),
        SENSOR_PARAMETERS["pressure_gain_error"].varied(),
    )
    spec = ModelSpec(load_parameters("prototype", {"cylinder_stroke_m": 0.0508}), {}, free)
    spec = spec.with_priors({"sensor.pressure_gain_error": (0.0, 0.005)})
    runs = _lift_runs(7)
    res = fit(spec, runs, max_nfev=40)
    assert res.success and res.prior_weight > 0
    r = penalised_residuals(res.spec, runs, [res.u], res.prior_weight)[0]
    assert float(r @ r) == pytest.approx(res.chisqr, rel=1e-9)  # the same objective
    counter = SimulationCounter()
    keys = ["cylinder_leak_area_m2", "fluid_bulk_modulus_Pa", "sensor.pressure_gain_error"]
    ivs = fit_intervals(res, runs, keys, counter=counter)
    assert counter.n > 0
    truth = {
        "cylinder_leak_area_m2": 8e-8,
        "fluid_bulk_modulus_Pa": 1.2e9,
        "sensor.pressure_gain_error": 0.0,
    }
    for key in keys:
        low, high = ivs[key]["interval95"]
        value, sd = res.values[key], res.stderr[key]
        assert low < value < high, (key, low, value, high)
        assert low <= truth[key] <= high, (key, low, high)
        # near-linear here: the profile is close to the Gauss-Newton interval
        assert (high - low) == pytest.approx(2 * Z * sd, rel=0.35), (key, high - low, 2 * Z * sd)


@pytest.mark.slow
def test_the_diagnosis_gives_intervals_to_the_selected_effect_and_the_nuisances_with_priors():
    """Records with 0.3 % of gas the baseline lacks, the gas forced in: the final
    parameters of the effect and of the prior-carrying pressure gain get interval95
    around their values and covering the truth; a nuisance without a prior gets none."""
    from hafo_id.diagnose.selection import Settings, diagnose
    from hafo_id.identify.transient import SENSOR_PARAMETERS, ModelSpec
    from hafo_id.parameters import SPEC_BY_NAME, load_parameters

    grid = ((800, 55), (800, 105), (2000, 55), (2000, 105))
    runs = _lift_runs(11, grid, {"entrained_air": {"alpha": 0.003}})
    free = (
        SPEC_BY_NAME["cylinder_leak_area_m2"].varied(start=1.5e-7),
        SPEC_BY_NAME["fluid_bulk_modulus_Pa"].varied(start=0.7e9),
        SENSOR_PARAMETERS["pressure_gain_error"].varied(),
    )
    base = ModelSpec(load_parameters("prototype", {"cylinder_stroke_m": 0.0508}), {}, free)
    doc = diagnose(
        base,
        runs,
        Settings(force_in=("entrained_air",), max_effects=1, max_nfev=20),
        priors={"sensor.pressure_gain_error": (0.0, 0.005)},
    )
    params = doc["final"]["parameters"]
    for key, truth in (("entrained_air.alpha", 0.003), ("sensor.pressure_gain_error", 0.0)):
        low, high = params[key]["interval95"]
        assert low < params[key]["value"] < high, (key, params[key])
        assert low <= truth <= high, (key, params[key])
    assert "interval95" not in params["cylinder_leak_area_m2"]


def test_benchmark_scores_a_one_sided_interval_as_open_on_its_bound_side():
    from hafo_id.diagnose.benchmark import interval95

    iv, source = interval95({"value": 1e-10, "stderr": 8.6e-10, "interval95": [None, 3e-10]})
    assert source == "interval95" and iv == [None, 3e-10]
    iv, source = interval95({"value": 2.0, "stderr": 0.1})
    assert source == "stderr" and iv == pytest.approx(
        [2.0 - 1.96 * 0.1, 2.0 + 1.96 * 0.1], rel=1e-3
    )


def _runs_with_scattered_slopes(rng, n_runs, m, slope_sd, sigma):
    """y = a + (b + β_run) x + e: the model y = a + b x is right on average but each
    run has its own slope (β_run ~ N(0, slope_sd)), x random about 0 within each run
    (the misfit β_run x is white and of mean 0 in a run: τ does not see it)."""
    x = rng.uniform(-0.5, 0.5, (n_runs, m))
    beta = rng.normal(0, slope_sd, n_runs)
    y = 0.5 + (1.0 + beta[:, None]) * x + rng.normal(0, sigma, (n_runs, m))
    A = np.column_stack([np.ones(n_runs * m), x.ravel()])
    clusters = [slice(i * m, (i + 1) * m) for i in range(n_runs)]
    return A, y.ravel(), clusters


@pytest.mark.parametrize("slope_sd, naive_max, robust_range", [
    (0.15, 0.6, (0.9, 1.0)),    # runs disagree: the model-based interval misses, the robust covers
    (0.0, 1.0, (0.93, 1.0)),    # the model is right: the robust interval is not narrower
])
def test_cluster_robust_interval_covers_when_the_runs_disagree(slope_sd, naive_max, robust_range):
    """Eight runs whose slopes scatter about the model's (a model right only on
    average, as a plant is never the model): the τ-corrected profile interval of the
    slope measures the noise only and under-covers; the cluster-robust threshold
    (runs as clusters, F(1, 7) reference) covers about 95 %.  Where every run has the
    same slope, the robust interval is the model-based one or wider, and still a 95 %
    interval (not blown up: at most 1.6 times as wide in the median)."""
    rng = np.random.default_rng(11)
    n_rep, naive_hit, robust_hit, width_ratio = 150, 0, 0, []
    for _ in range(n_rep):
        A, y, clusters = _runs_with_scattered_slopes(rng, 8, 40, slope_sd, 0.05)
        u_hat = np.linalg.lstsq(A, y, rcond=None)[0]
        r = A @ u_hat - y
        tau = integrated_autocorr_time(r)
        unit = scaled_deviance_unit(r, 2, tau)
        lo, hi = np.full(2, -INF), np.full(2, INF)
        (p,) = profile_intervals(_linear(A, y), u_hat, lo, hi, [1], unit)
        (q,) = profile_intervals(_linear(A, y), u_hat, lo, hi, [1], unit, clusters=clusters)
        naive_hit += p.low_u <= 1.0 <= p.high_u
        robust_hit += q.low_u <= 1.0 <= q.high_u
        assert q.low_u <= p.low_u + 1e-9 and q.high_u >= p.high_u - 1e-9  # never narrower
        assert q.threshold >= CHI2_1_95
        width_ratio.append((q.high_u - q.low_u) / (p.high_u - p.low_u))
    assert naive_hit / n_rep <= naive_max, naive_hit
    assert robust_range[0] <= robust_hit / n_rep <= robust_range[1], robust_hit
    if slope_sd == 0.0:
        assert np.median(width_ratio) < 1.6, np.median(width_ratio)


def test_robust_threshold_matches_the_closed_form_sandwich():
    """For a linear model the adjusted threshold is c_k F(1, G-1) with c_k the ratio of
    the cluster sandwich's variance to the model-based one, computed here directly."""
    from scipy.stats import f as f_dist

    from hafo_id.identify.profile import robust_thresholds

    rng = np.random.default_rng(12)
    A, y, clusters = _runs_with_scattered_slopes(rng, 6, 30, 0.2, 0.05)
    u_hat = np.linalg.lstsq(A, y, rcond=None)[0]
    r = A @ u_hat - y
    unit = scaled_deviance_unit(r, 2, 1.0)
    th, notes = robust_thresholds(A, r, clusters, unit, [0, 1], [0, 1])
    Hi = np.linalg.inv(A.T @ A)
    meat = sum(np.outer(A[c].T @ r[c], A[c].T @ r[c]) for c in clusters) * 6 / 5
    v = Hi @ meat @ Hi
    c1 = v[1, 1] / (unit * Hi[1, 1])
    assert c1 > 5  # the slopes scatter far more than the noise allows
    assert th[1] == pytest.approx(c1 * f_dist.ppf(0.95, 1, 5), rel=1e-10)
    assert any("cluster-robust" in n for n in notes[1])


def _off_optimum():
    """A quadratic fit and a point off its optimum along a correlated direction (a fit
    stopped early): ``(A, y, u_best, u_off, unit, lo, hi)``."""
    rng = np.random.default_rng(13)
    n = 80
    x = np.linspace(0, 1, n)
    A = np.column_stack([np.ones(n), x, x**2])
    y = A @ np.array([0.3, -1.0, 2.0]) + rng.normal(0, 0.05, n)
    u_best = np.linalg.lstsq(A, y, rcond=None)[0]
    u_off = u_best + np.array([0.0, 0.3, -0.3])  # the two are strongly correlated
    unit = scaled_deviance_unit(A @ u_best - y, 3, 1.0)
    return A, y, u_best, u_off, unit, np.full(3, -INF), np.full(3, INF)


def test_a_lower_point_found_by_a_profile_is_returned_for_a_restart():
    """Profiled about a point far from the optimum (a fit stopped early), with a
    re-optimisation too short to get there: the profile finds the objective lower by
    more than its threshold, gives no interval, and hands back the lowest point."""
    A, y, _, u_off, unit, lo, hi = _off_optimum()
    (p,) = profile_intervals(_linear(A, y), u_off, lo, hi, [0], unit, max_nfev=1)
    s_off = float((A @ u_off - y) @ (A @ u_off - y))
    assert p.rough and p.lowest_u is not None
    s_low = float((A @ p.lowest_u - y) @ (A @ p.lowest_u - y))
    assert (s_off - s_low) / unit > CHI2_1_95
    # restarted from it, the profile is about the optimum again and gives an interval
    (q,) = profile_intervals(_linear(A, y), np.linalg.lstsq(A, y, rcond=None)[0], lo, hi, [0], unit)
    assert not q.rough and q.lowest_u is None


def test_broyden_profile_is_exact_for_a_linear_model_and_cheaper():
    """A linear model's Jacobian is constant, so the walk's Broyden updates keep it
    exactly: the same closed-form interval as forward differences at every point, for
    fewer evaluations (``p - 1`` saved at each point)."""
    rng = np.random.default_rng(1)
    n, sigma = 60, 0.3
    x = np.linspace(0, 2, n)
    A = np.column_stack([np.ones(n), x, x**2, np.sin(3 * x)])
    y = A @ np.array([1.0, -0.5, 0.25, 0.1]) + rng.normal(0, sigma, n)
    u_hat = np.linalg.lstsq(A, y, rcond=None)[0]
    r = A @ u_hat - y
    unit = scaled_deviance_unit(r, 4, 1.0)
    sd = np.sqrt(unit * np.diag(np.linalg.inv(A.T @ A)))
    lo, hi = np.full(4, -INF), np.full(4, INF)
    fd = profile_intervals(_linear(A, y), u_hat, lo, hi, [0, 1, 2, 3], unit)
    br = profile_intervals(_linear(A, y), u_hat, lo, hi, [0, 1, 2, 3], unit, broyden=True)
    for k, (p, q) in enumerate(zip(fd, br, strict=True)):
        for prof in (p, q):
            assert prof.low_u == pytest.approx(u_hat[k] - Z * sd[k], rel=1e-6, abs=1e-9)
            assert prof.high_u == pytest.approx(u_hat[k] + Z * sd[k], rel=1e-6, abs=1e-9)
    assert sum(q.n_evaluations for q in br) < 0.75 * sum(p.n_evaluations for p in fd)


def test_broyden_profile_of_a_nonlinear_model_matches_forward_differences():
    """y = A exp(-t/T) + noise in (log A, log T): with the Jacobian carried along the
    walk by secant updates the interval ends are those of forward differences at
    every point within 1 % of the interval's width."""
    rng = np.random.default_rng(4)
    t = np.linspace(0, 1.0, 30)
    for _ in range(5):
        residuals, u_hat, lo, hi, _, r = _decay_fit(rng, t, 2.0, 0.4, 0.15)
        unit = scaled_deviance_unit(r, 2, 1.0)
        fd = profile_intervals(residuals, u_hat, lo, hi, [0, 1], unit)
        br = profile_intervals(residuals, u_hat, lo, hi, [0, 1], unit, broyden=True)
        for p, q in zip(fd, br, strict=True):
            width = p.high_u - p.low_u
            assert abs(q.low_u - p.low_u) < 0.01 * width
            assert abs(q.high_u - p.high_u) < 0.01 * width


def test_profiling_stops_once_the_centre_is_beaten():
    """Once a point lower than the centre by more than the threshold is found, no
    profile is an interval of the centre: the remaining parameters are not walked
    (each is marked rough and carries the lowest point), so a restart costs less."""
    A, y, _, u_off, unit, lo, hi = _off_optimum()
    profs = profile_intervals(_linear(A, y), u_off, lo, hi, [0, 1, 2], unit, max_nfev=1)
    assert all(p.rough and p.lowest_u is not None for p in profs)
    assert profs[-1].n_evaluations == 0  # never walked: the first profile beat the centre


def test_grouped_jackknife_of_a_mean_is_the_standard_error_of_the_group_means():
    """Closed form: leaving out one of ``g`` groups of equal size from a mean, the
    delete-a-group jackknife variance is exactly ``s²/g`` of the group means; two
    families add, with ``Σ(g_f − 1)`` degrees of freedom; a family of one fold gives
    nothing."""
    from scipy.stats import t as t_dist

    from hafo_id.identify.profile import grouped_jackknife

    means = np.array([1.0, 1.6, 2.9, 2.1])
    theta = means.mean()
    folds = {f"load {i} N": np.delete(means, i).mean() for i in range(4)}
    jk = grouped_jackknife(theta, folds)
    se = means.std(ddof=1) / math.sqrt(4)
    assert jk["se_u"] == pytest.approx(se, rel=1e-12) and jk["df"] == 3
    assert jk["interval95"] == pytest.approx([theta - t_dist.ppf(0.975, 3) * se, theta + t_dist.ppf(0.975, 3) * se])
    speeds = np.array([0.5, 2.5])
    both = grouped_jackknife(theta, {**folds, **{f"speed {j} rpm": speeds[1 - j] for j in range(2)}})
    assert both["df"] == 4 and both["se_u"] ** 2 == pytest.approx(se**2 + speeds.std(ddof=1) ** 2 / 2)
    assert grouped_jackknife(theta, {"load 1 N": 1.0, "speed 2 rpm": 2.0}) is None


def test_grouped_jackknife_covers_a_crossed_load_and_speed_design():
    """Estimates that move with which loads and speeds were run (a crossed random-
    effects design, 3 x 3, plus noise), leave-one-load/-speed-out: the t interval on 4
    degrees of freedom covers at about 95 % (measured 0.95-0.96 over noise levels); a
    log-scaled parameter's interval is symmetric in log; the union keeps an open side."""
    from hafo_id.identify.profile import grouped_jackknife

    rng = np.random.default_rng(3)
    hits, n = 0, 1500
    for _ in range(n):
        y = rng.normal(0, 1, 3)[:, None] + rng.normal(0, 1, 3)[None, :] + rng.normal(0, 0.3, (3, 3))
        folds = {f"load {i} N": np.delete(y, i, 0).mean() for i in range(3)}
        folds |= {f"speed {j} rpm": np.delete(y, j, 1).mean() for j in range(3)}
        lo, hi = grouped_jackknife(y.mean(), folds)["interval95"]
        hits += lo <= 0.0 <= hi
    assert 0.93 <= hits / n <= 0.97, hits / n
    jk = grouped_jackknife(2.0, {"load 1 N": 1.0, "load 2 N": 4.0, "load 3 N": 2.0}, log_scale=True,
                           profile95=[None, 2.5])
    lo, hi = jk["interval95"]
    assert jk["scale"] == "log" and math.log(hi / 2.0) == pytest.approx(-math.log(lo / 2.0))
    assert jk["union95"][0] is None and jk["union95"][1] == max(2.5, hi)
