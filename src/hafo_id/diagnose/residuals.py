"""Residual analysis of a fitted transient model.

* Whiteness, described: the normalised autocorrelation of each run's output-error
  residual (velocity and rod pressure) against the 99 % band ``±2.58/sqrt(N)`` of a
  white sequence, averaged (``acf_mean``, ``fraction_outside_band``: for the
  figures).  No test on it: the velocity is a Savitzky-Golay derivative and the
  pressure noise is coloured, so this residual is not white even for the exact model
  (a Ljung-Box test on it rejected every model).  The tests, with a measured size,
  are :mod:`hafo_id.diagnose.residual_tests` (prewhitened measured channels, per
  phase, Holm-controlled); :func:`describe` says "structure remains" only when they
  reject.
* Cross-correlation of the residuals with the inputs (commanded speed, load: per
  run, as residual *features* against the run's settings) and with the states
  (velocity, its sign, pressure, its rate of change: pooled over samples).
* Patterns across runs: per-run features (steady velocity error, steady pressure
  error, pressure rise-time error) regressed on load and speed; the signature of a
  missing effect is which features move with which setting (the thesis's two
  patterns: the apparent leakage grows with speed, Table 2.4; light loads rise
  later in the records than in the model, §4.3).
"""

from __future__ import annotations

import math

import numpy as np

BAND_Z = 2.58  # 99 % band of a white sequence's autocorrelation


def acf(x: np.ndarray, max_lag: int) -> np.ndarray:
    """Normalised autocorrelation for lags 0..max_lag."""
    x = np.asarray(x, float) - np.mean(x)
    den = float(x @ x)
    if den == 0:
        return np.zeros(max_lag + 1)
    return np.array([1.0] + [float(x[:-k] @ x[k:]) / den for k in range(1, max_lag + 1)])


def whiteness(residuals: list[np.ndarray], lags: int = 20) -> dict:
    """Mean normalised autocorrelation of per-run output-error residual sequences and
    the fraction of lags outside the 99 % band (descriptive: see the module's note;
    the whiteness *test* is :func:`hafo_id.diagnose.residual_tests.residual_tests`)."""
    outside, total = 0, 0
    acfs = []
    for r in residuals:
        if r.size <= lags + 5:
            continue
        a = acf(r, lags)
        band = BAND_Z / math.sqrt(r.size)
        outside += int(np.sum(np.abs(a[1:]) > band))
        total += lags
        acfs.append(a)
    if not acfs:
        return {"fraction_outside_band": None, "acf_mean": []}
    return {"fraction_outside_band": outside / total, "acf_mean": np.mean(acfs, axis=0).tolist(),
            "band_z": BAND_Z}


def _corr(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.size < 3 or np.std(a) == 0 or np.std(b) == 0:
        return 0.0
    return float(np.corrcoef(a, b)[0, 1])


def run_features(metrics: list[dict]) -> dict[str, np.ndarray]:
    keys = ("velocity_ss_error_rel", "pressure_ss_error_rel", "pressure_rise_time_error_s")
    return {k: np.array([m.get(k) if m.get(k) is not None else np.nan for m in metrics]) for k in keys}


def signatures(runs, sims, metrics: list[dict]) -> dict:
    """Correlations of residual features with the settings and the states.

    ``load`` and ``speed``: the largest |Pearson r| between a per-run feature and
    the run's load / commanded speed (with the feature named); the state entries:
    |r| between the pooled residual and the state.
    """
    feats = run_features(metrics)
    loads = np.array([r.load_N for r in runs])
    speeds = np.array([r.speed_command_rpm for r in runs])
    out: dict = {}
    detail: dict = {}
    for setting, x in (("load", loads), ("speed", speeds)):
        best, name = 0.0, None
        for k, f in feats.items():
            ok = np.isfinite(f)
            if ok.sum() >= 3:
                c = _corr(f[ok], x[ok])
                detail[f"{k}~{setting}"] = c
                if abs(c) > abs(best):
                    best, name = c, k
        out[setting] = abs(best)
        detail[f"{setting}_feature"] = name
    rv, rp, vel, sgn, pres, rate = [], [], [], [], [], []
    for run, sim in zip(runs, sims, strict=True):
        if sim is None:
            continue
        v, p = sim
        rv.append((run.velocity_m_s - v) / run.v_scale * run.uncensored("velocity"))  # censored samples: 0
        rp.append((run.pressure_Pa - p) / run.p_scale * run.uncensored("pressure_rod"))
        vel.append(run.velocity_m_s)
        sgn.append(np.sign(np.round(run.velocity_m_s, 4)))
        pres.append(run.pressure_Pa)
        rate.append(np.gradient(run.pressure_Pa, run.t_s))
    if rv:
        r_all = np.concatenate([np.concatenate(rv), np.concatenate(rp)])
        two = lambda parts: np.concatenate([np.concatenate(parts), np.concatenate(parts)])  # noqa: E731
        out["velocity"] = abs(_corr(r_all, two(vel)))
        out["velocity_sign"] = abs(_corr(r_all, two(sgn)))
        out["pressure"] = abs(_corr(r_all, two(pres)))
        out["pressure_rate"] = abs(_corr(r_all, two(rate)))
    out["detail"] = detail
    return out


def describe(sig: dict, white: dict) -> str:
    """Words for what a residual looks like (for the report and diagnosis.json).

    ``white``: the residual tests' entries (``structure_remains``, ``rejected``,
    ``whiteness_p``, ``cross_correlation_p`` of
    :func:`hafo_id.diagnose.residual_tests.residual_block`); "structure remains" is
    said only when a Holm-controlled test rejects."""
    parts = []
    d = sig.get("detail", {})
    words = {"velocity_ss_error_rel": "steady velocity error (model - record, relative)",
             "pressure_ss_error_rel": "steady pressure error (model - record, relative)",
             "pressure_rise_time_error_s": "pressure rise-time error (model - record)"}
    for setting in ("load", "speed"):
        for feat, label in words.items():
            c = d.get(f"{feat}~{setting}")
            if c is not None and abs(c) >= 0.6:
                trend = "grows" if c > 0 else "falls"
                parts.append(f"the {label} {trend} with {setting} (r = {c:+.2f})")
    if white.get("structure_remains") is not None:
        if white["structure_remains"]:
            rejected = white.get("rejected") or []
            kinds = sorted({r.split("/")[1] + " " + r.split("/")[2] for r in rejected})
            p_values = [f"{name} p = {white[key]:.2g}" for name, key in
                        (("whiteness", "whiteness_p"), ("input cross-correlation", "cross_correlation_p"))
                        if white.get(key) is not None and white[key] < 0.05]
            parts.append(f"structure remains: {len(rejected)} of the prewhitened residual tests reject "
                         f"after Holm's correction ({', '.join(kinds[:6])}"
                         f"{', ...' if len(kinds) > 6 else ''}; family-wise {'; '.join(p_values)})")
        else:
            parts.append("the prewhitened residuals of the measured channels are consistent with the "
                         "instruments' noise (no test rejects after Holm's correction)")
    return "; ".join(parts) if parts else "no pattern against load or speed"
