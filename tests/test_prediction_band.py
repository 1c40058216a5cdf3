"""The final model's 95 % prediction band (issue #15 item 3; hafo_id.diagnose.prediction).

Closed forms (the mixture quantiles, the limit of no uncertainty), and coverage on
records the model makes itself (tests/model_bench.py: the model's own structure,
known parameters, the bench's instruments)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from benchdata import ingest_record
from model_bench import LiftTruth, record_lift_test

from hafo_id.diagnose import prediction
from hafo_id.diagnose.prediction import (
    draw_parameters,
    mixture_quantiles,
    prediction_bands,
    run_bands,
    trace_columns,
)
from hafo_id.diagnose.selection import plan_split
from hafo_id.identify import IdentificationError
from hafo_id.identify.transient import (
    BASELINE_FREE,
    ModelSpec,
    SimulatedRun,
    fit,
    prepare_runs,
    simulate_runs,
)

Z975 = 1.959963984540054
TRUTH = LiftTruth(duration_s=2.3)


def _bench(seed: int, truth: LiftTruth = TRUTH):
    with tempfile.TemporaryDirectory() as tmp:
        rec = record_lift_test(f"lift-pb{seed}", truth, seed=seed)
        return prepare_runs([ingest_record(rec, Path(tmp))])


@pytest.fixture(scope="module")
def runs():
    return _bench(1)


def test_mixture_quantiles_closed_form():
    rng = np.random.default_rng(0)
    centre = rng.normal(size=50)
    sigma = np.abs(rng.normal(size=50)) + 0.1
    # every draw the same: the normal's quantiles, centre -+ z sigma
    lo, hi = mixture_quantiles(np.tile(centre, (7, 1)), sigma)
    np.testing.assert_allclose(lo, centre - Z975 * sigma, atol=1e-9)
    np.testing.assert_allclose(hi, centre + Z975 * sigma, atol=1e-9)
    # no noise: the draws' empirical quantiles
    c = rng.normal(size=(200, 30))
    lo, hi = mixture_quantiles(c, 0.0)
    np.testing.assert_allclose(lo, np.quantile(c, 0.025, axis=0))
    np.testing.assert_allclose(hi, np.quantile(c, 0.975, axis=0))
    # two equal normals at -+a (sigma 1): F(q) = (Phi(q + a) + Phi(q - a)) / 2 = 0.975
    from scipy.stats import norm

    a = 1.5
    _, hi = mixture_quantiles(np.array([[-a], [a]]), np.array([1.0]))
    assert 0.5 * (norm.cdf(hi[0] + a) + norm.cdf(hi[0] - a)) == pytest.approx(0.975, abs=1e-9)


def test_draws_have_the_fits_covariance(runs):
    """The draws' spread is the fit's: sqrt(diag C_u) are the fit's standard errors in
    u (stderr / value for log-scaled parameters), and the draws' sample covariance
    converges to C_u away from the bounds."""
    res = fit(ModelSpec(TRUTH.parameter_set(), {}, BASELINE_FREE), runs[:6], 40, n_jobs=1)
    cov, live = prediction.laplace_covariance(res)
    assert live.all()
    for j, fp in enumerate(res.spec.free):
        se_u = res.stderr[fp.key] / res.values[fp.key] if fp.hint.log else res.stderr[fp.key]
        assert np.sqrt(cov[j, j]) == pytest.approx(se_u, rel=1e-9)
    pts = draw_parameters(res.spec, res.u, cov, n_draws=4000, seed=3)
    inner = [
        j
        for j, fp in enumerate(res.spec.free)
        if min(res.u[j] - fp.bounds_u()[0], fp.bounds_u()[1] - res.u[j]) > 5 * np.sqrt(cov[j, j])
    ]
    assert inner
    sd = np.std(pts[:, inner], axis=0)
    np.testing.assert_allclose(sd, np.sqrt(np.diag(cov)[inner]), rtol=0.06)  # 4000 draws: ~1.1 % sd


def test_laplace_covariance_closed_form_with_a_prior():
    """Linear Gaussian case: parameter a seen by the data only, b by its prior only.
    var(a) = s^2 tau / sum(J_a^2); var(b) = sd_b^2 whatever the prior's penalty weight
    w (the fit may weigh its priors with another fit's w); a zero (censored) data row
    counts in neither the information nor the degrees of freedom."""
    from types import SimpleNamespace as NS

    rng = np.random.default_rng(1)
    n, sd_b, tau = 200, 0.004, 3.0
    ja = rng.normal(size=n)
    r_data = rng.normal(scale=0.1, size=n)
    ja[:20], r_data[:20] = 0.0, 0.0  # censored rows
    free = (NS(key="a", hint=NS(prior=None)), NS(key="b", hint=NS(prior=(0.0, sd_b))))
    for w in (0.05, 7.0):
        J = np.zeros((n + 1, 2))
        J[:n, 0] = ja
        J[n, 1] = w / sd_b  # d/du of the penalty row w (x - mu) / sd
        res = NS(
            residuals=np.concatenate([r_data, [0.3]]),
            jacobian=J,
            n_data=n - 20,
            tau_int=tau,
            prior_weight=w,
            spec=NS(free=free),
        )
        cov, live = prediction.laplace_covariance(res)
        s2 = float(r_data @ r_data) / (n - 20 - 2)
        assert live.all()
        assert cov[0, 0] == pytest.approx(s2 * tau / float(ja @ ja), rel=1e-12)
        assert cov[1, 1] == pytest.approx(sd_b**2, rel=1e-12) and cov[0, 1] == 0.0


def test_band_collapses_to_the_nominal_simulation(runs):
    """Zero parameter uncertainty and zero noise: the band is the nominal simulation."""
    spec = ModelSpec(TRUTH.parameter_set(), {}, BASELINE_FREE)
    u = spec.u0()
    points = draw_parameters(spec, u, np.zeros((u.size, u.size)), n_draws=5)
    np.testing.assert_array_equal(points, np.tile(u, (5, 1)))
    nominal = simulate_runs(spec, [u], runs[:2], n_jobs=1)[0]
    for band, sim in zip(
        run_bands(spec, points, runs[:2], n_jobs=1, with_noise=False), nominal, strict=True
    ):
        assert band["n_failed"] == 0
        for name, k in (("velocity", 0), ("pressure", 1)):
            lo, hi = band["bands"][name]
            np.testing.assert_allclose(
                lo, sim[k], rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(sim[k])))
            )
            np.testing.assert_allclose(
                hi, sim[k], rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(sim[k])))
            )
        cols = trace_columns(band["bands"])
        assert sorted(cols) == [
            "pressure_band_hi_Pa",
            "pressure_band_lo_Pa",
            "velocity_band_hi_m_s",
            "velocity_band_lo_m_s",
        ]


def test_non_finite_simulation_raises_and_failed_draws_are_counted(runs, monkeypatch):
    spec = ModelSpec(TRUTH.parameter_set(), {}, BASELINE_FREE)
    u = spec.u0()
    real = simulate_runs(spec, [u], runs[:1], n_jobs=1)[0][0]

    def failing(
        spec, points, rr, n_jobs=2, counter=None
    ):  # draw 0 fails to integrate, the others work
        return [[None if k == 0 else real for _ in rr] for k in range(len(points))]

    monkeypatch.setattr(prediction, "simulate_runs", failing)
    out = run_bands(spec, np.tile(u, (4, 1)), runs[:1], n_jobs=1)
    assert out[0]["n_failed"] == 1

    def nan(spec, points, rr, n_jobs=2, counter=None):
        v = real[0].copy()
        v[10] = np.nan
        return [[SimulatedRun(v, real[1]) for _ in rr] for _ in points]

    monkeypatch.setattr(prediction, "simulate_runs", nan)
    with pytest.raises(IdentificationError, match="not finite at parameter draw 0"):
        run_bands(spec, np.tile(u, (3, 1)), runs[:1], n_jobs=1)
    monkeypatch.setattr(
        prediction,
        "simulate_runs",
        lambda s, p, rr, n_jobs=2, counter=None: [[None for _ in rr] for _ in p],
    )
    with pytest.raises(IdentificationError, match="every one of the 3 parameter draws failed"):
        run_bands(spec, np.tile(u, (3, 1)), runs[:1], n_jobs=1)


def _held_out_coverage(runs, spec):
    plan = plan_split(runs)
    res = fit(spec, plan.selection, 40, n_jobs=1)
    doc = prediction_bands(
        res, plan.selection, plan.selection + plan.test, plan.role, plan.folds, n_jobs=1
    )["doc"]
    assert doc["n_failed"] == 0 and doc["n_draws"] == prediction.N_DRAWS
    assert set(doc["coverage"]) == {"train", "test", "validation", "held_out"}
    return doc["coverage"]["held_out"]


def test_band_covers_95_percent_of_held_out_samples_of_the_exact_structure(runs):
    """Four model-bench records (seeds 1-4, the first four; 3 speeds x 3 loads), the
    exact structure fitted on the selection runs: the held-out samples (the test run
    and the folds' validation runs) inside the 95 % band, pooled over the records.

    Tolerance: the samples are far from independent -- within a run the velocity is a
    25-sample Savitzky-Golay derivative and a record's own calibration offsets and
    drift (which the band does not contain) shift whole runs -- so the spread is the
    records': over seeds 3-8 the per-record coverage had a standard deviation of about
    0.045, about 0.023 for the mean of four; 0.85-0.995 is 4 standard deviations below
    0.95 and excludes a band that contains everything."""
    hits = {"velocity": [0, 0], "pressure": [0, 0]}
    for rr in (runs, *(_bench(s) for s in (2, 3, 4))):
        cov = _held_out_coverage(rr, ModelSpec(TRUTH.parameter_set(), {}, BASELINE_FREE))
        for k in hits:
            hits[k][0] += cov[k]["inside"]
            hits[k][1] += cov[k]["n_samples"]
    for k, (inside, n) in hits.items():
        assert 0.85 <= inside / n <= 0.995, (k, inside / n)


def test_band_of_a_model_missing_a_mechanism_does_not_cover():
    """The band can fail: records with 40 N seal friction, the model without it (its
    baseline parameters refitted) leaves far more held-out samples outside."""
    truth = LiftTruth(effects={"seal_friction": {"F_coulomb_N": 40.0}}, duration_s=2.3)
    cov = _held_out_coverage(
        _bench(3000, truth), ModelSpec(truth.parameter_set(), {}, BASELINE_FREE)
    )
    assert min(cov["velocity"]["fraction"], cov["pressure"]["fraction"]) < 0.8
