"""Segment a staircase time series into steady plateaus, from the data alone.

Method (see ``docs/identification-components.md``):

1. For each checked column, a local step statistic ``d(t) = mean(x[t, t+h)) -
   mean(x[t-h, t))`` (two adjacent windows of ``window_s / 2``; cumulative sums,
   so O(n)).  In steady state ``d`` is noise; at a step or ramp it is large.
2. Its noise scale is estimated robustly from the whole record
   (``1.4826 * MAD(d)``, so transients do not inflate it); a sample is stationary
   when ``|d| < z * scale + floor`` for every checked column, with ``floor`` a small
   fraction of the column's robust range (tolerates slow drift).
3. Contiguous stationary stretches are trimmed by ``guard_s`` at both ends;
   stretches shorter than ``min_dwell_s`` are dropped; neighbours separated by a
   short gap at the same level (within ``merge_tol`` of the key column's range)
   are merged (a glitch does not split a plateau).
4. Per plateau: start, end, duration, number of samples, and for every column its
   mean, standard deviation and the standard error of the mean corrected for
   autocorrelation (``sem = std / sqrt(n_eff)``, ``n_eff = n / tau_int`` with the
   integrated autocorrelation time from Sokal's adaptive window).

The programmed staircase (``hint``) is used only to label plateaus with the
nearest programmed level; a missing or extra step changes nothing else.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd


@dataclass
class Plateau:
    start_s: float
    end_s: float
    i0: int  # first sample (inclusive)
    i1: int  # last sample (exclusive)
    mean: dict[str, float] = field(default_factory=dict)
    std: dict[str, float] = field(default_factory=dict)
    sem: dict[str, float] = field(default_factory=dict)
    n_eff: dict[str, float] = field(default_factory=dict)
    nominal: float | None = None  # nearest level of the hint, if given

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    @property
    def n(self) -> int:
        """Samples spanned (a few rejected glitch samples inside are not averaged)."""
        return self.i1 - self.i0


def integrated_autocorr_time(x: np.ndarray) -> float:
    """Integrated autocorrelation time (in samples), Geyer's initial monotone
    sequence estimator: tau = -1 + 2 sum_k (rho_2k + rho_2k+1), summed while the
    pair sums stay positive and decreasing."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n < 8:
        return 1.0
    y = x - x.mean()
    var = float(np.dot(y, y)) / n
    if var <= 0:
        return 1.0
    m = 1 << int(np.ceil(np.log2(2 * n)))
    f = np.fft.rfft(y, m)
    acf = np.fft.irfft(f * np.conj(f), m)[:n] / (var * n)
    tau = -1.0
    prev = np.inf
    for k in range(0, n // 2 - 1):
        g = acf[2 * k] + acf[2 * k + 1]
        if g <= 0:
            break
        g = min(g, prev)
        tau += 2.0 * g
        prev = g
    return float(min(max(tau, 1.0), n / 2.0))


def sem_autocorrelated(x: np.ndarray) -> tuple[float, float]:
    """(standard error of the mean, effective sample size) of a correlated series,
    after removing a linear trend from the variance estimate."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n < 3:
        return float("nan"), float(n)
    tt = np.arange(n)
    resid = x - np.polyval(np.polyfit(tt, x, 1), tt)
    tau = integrated_autocorr_time(resid)
    n_eff = n / tau
    return float(np.std(resid, ddof=1) / np.sqrt(n_eff)), float(n_eff)


def _step_statistic(x: np.ndarray, h: int) -> np.ndarray:
    n = len(x)
    cs = np.concatenate([[0.0], np.cumsum(x)])
    d = np.full(n, np.nan)
    idx = np.arange(h, n - h + 1)
    right = (cs[idx + h] - cs[idx]) / h
    left = (cs[idx] - cs[idx - h]) / h
    d[idx[idx < n]] = (right - left)[idx < n]
    return d


def stationary_mask(
    frame: pd.DataFrame,
    columns: list[str],
    window_s: float = 0.3,
    z: float = 6.0,
    floor_rel: float = 0.002,
    noise: list[float] | None = None,
) -> np.ndarray:
    """Samples where every column in ``columns`` is locally steady.  ``noise``, if
    given (a one-element list), receives the per-sample noise scale of the first
    column (autocorrelation included)."""
    noise = noise if noise is not None else [0.0]
    t = frame["time_s"].to_numpy(dtype=float)
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    h = max(int(round(window_s / 2 / dt)), 2)
    mask = np.ones(len(t), dtype=bool)
    for col in columns:
        x = frame[col].to_numpy(dtype=float)
        d = _step_statistic(x, h)
        ok = np.isfinite(d)
        if ok.sum() < 10:
            return np.zeros(len(t), dtype=bool)
        med = np.median(d[ok])
        scale = 1.4826 * np.median(np.abs(d[ok] - med))
        lo, hi = np.percentile(x, [1, 99])
        thr = z * scale + floor_rel * (hi - lo)
        mask &= ok & (np.abs(d) <= thr)
        if col == columns[0]:
            noise[0] = scale * np.sqrt(h / 2.0)
    return mask


def _refine(x: np.ndarray, t: np.ndarray, a: int, b: int, sigma: float, z: float, rel_tol: float, min_dwell_s: float,
            min_piece: int) -> list[tuple[int, int]]:
    """Binary segmentation of a steady stretch: split where the means of the two
    sides differ significantly (slow ramps and small steps the local test missed)."""
    if t[b - 1] - t[a] < min_dwell_s:
        return []
    n = b - a
    if n < 2 * min_piece:
        return [(a, b)]
    cs = np.concatenate([[0.0], np.cumsum(x[a:b])])
    k = np.arange(min_piece, n - min_piece + 1)
    ml = cs[k] / k
    mr = (cs[n] - cs[k]) / (n - k)
    diff = np.abs(ml - mr)
    thr = np.maximum(z * sigma * np.sqrt(1.0 / k + 1.0 / (n - k)), rel_tol * abs(cs[n] / n))
    j = int(np.argmax(diff - thr))
    if diff[j] <= thr[j]:
        return [(a, b)]
    s = a + int(k[j])
    return (_refine(x, t, a, s, sigma, z, rel_tol, min_dwell_s, min_piece)
            + _refine(x, t, s, b, sigma, z, rel_tol, min_dwell_s, min_piece))


def find_plateaus(
    frame: pd.DataFrame,
    key: str,
    check: tuple[str, ...] | list[str] = (),
    min_dwell_s: float = 0.8,
    guard_s: float = 0.15,
    window_s: float = 0.3,
    z: float = 6.0,
    floor_rel: float = 0.002,
    merge_tol: float = 0.02,
    max_gap_s: float = 0.6,
    split_rel_tol: float = 0.005,
    hint: list[float] | None = None,
) -> list[Plateau]:
    """Steady plateaus of ``frame[key]`` (also requiring ``check`` columns steady).

    Returns the plateaus in time order with per-column statistics of all numeric
    columns of ``frame``.
    """
    t = frame["time_s"].to_numpy(dtype=float)
    if len(t) < 10:
        return []
    cols = [key, *[c for c in check if c != key]]
    noise = [0.0]
    mask = stationary_mask(frame, cols, window_s=window_s, z=z, floor_rel=floor_rel, noise=noise)
    # contiguous stretches
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    kx = frame[key].to_numpy(dtype=float)
    dt = float(np.median(np.diff(t)))
    lo, hi = np.percentile(kx, [1, 99])
    tol = merge_tol * max(hi - lo, 1e-300)
    # merge neighbours across short gaps at the same level (a glitch does not split a plateau)
    merged: list[list[int]] = []
    min_piece = max(int(0.25 / dt), 3)
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        a, b = int(a), int(b)
        if b - a < min_piece:  # a few "steady" samples at the centre of a spike or step
            mask[a:b] = False
            continue
        if merged:
            pa, pb = merged[-1]
            if t[a] - t[pb - 1] <= max_gap_s and abs(np.median(kx[a:b]) - np.median(kx[pa:pb][mask[pa:pb]])) <= tol:
                merged[-1][1] = b
                continue
        merged.append([a, b])
    # split stretches that still hold a level change (slow ramps, small steps); samples
    # the local test rejected inside a merged stretch are filled with its median
    filled = kx.copy()
    pieces: list[tuple[int, int]] = []
    for a, b in merged:
        inner = ~mask[a:b]
        if inner.any():
            filled[a:b][inner] = np.median(kx[a:b][~inner])
        pieces.extend(_refine(filled, t, a, b, noise[0], z=z, rel_tol=split_rel_tol, min_dwell_s=min_dwell_s,
                              min_piece=min_piece))
    out: list[Plateau] = []
    numeric = [c for c in frame.columns if c != "time_s" and pd.api.types.is_numeric_dtype(frame[c])]
    for a, b in pieces:
        ta, tb = t[a] + guard_s, t[b - 1] - guard_s
        i0 = int(np.searchsorted(t, ta, side="left"))
        i1 = int(np.searchsorted(t, tb, side="right"))
        if i1 - i0 < 5 or t[i1 - 1] - t[i0] < min_dwell_s:
            continue
        sel = np.flatnonzero(mask[i0:i1]) + i0
        p = Plateau(start_s=float(t[i0]), end_s=float(t[i1 - 1]), i0=i0, i1=i1)
        for c in numeric:
            x = frame[c].to_numpy(dtype=float)[sel]
            p.mean[c] = float(np.mean(x))
            p.std[c] = float(np.std(x, ddof=1))
            p.sem[c], p.n_eff[c] = sem_autocorrelated(x)
        if hint:
            levels = np.asarray(hint, dtype=float)
            p.nominal = float(levels[np.argmin(np.abs(levels - p.mean[key]))])
        out.append(p)
    return out


def plateau_table(plateaus: list[Plateau]) -> pd.DataFrame:
    """One row per plateau: start_s, end_s, duration_s, n, then <col>_mean,
    <col>_std, <col>_sem for every column."""
    rows = []
    for p in plateaus:
        row = {"start_s": p.start_s, "end_s": p.end_s, "duration_s": p.duration_s, "n": p.n, "nominal": p.nominal}
        for c in p.mean:
            row[f"{c}_mean"] = p.mean[c]
            row[f"{c}_std"] = p.std[c]
            row[f"{c}_sem"] = p.sem[c]
        rows.append(row)
    return pd.DataFrame(rows)
