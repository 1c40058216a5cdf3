"""Validation and diagnosis figures of a lift-test dataset (thesis Figs 3.15-3.20).

The figures are drawn from the files the closing-the-loop stage wrote
(:mod:`hafo_id.diagnose.jobs`), never from a new simulation or fit:

* ``<processed_dir>/identified/transient/<id>_traces.parquet`` -- measured and
  simulated (baseline = thesis model, final = with the selected effects) piston
  velocity and rod pressure of every run;
* ``<processed_dir>/identified/transient/<id>_metrics.csv`` -- per-run metrics;
* ``<reports_dir>/diagnosis/<id>.json`` -- the diagnosis document.

Figures (``<reports_dir>/figures/``, PDF + PNG + a ``<stem>.caption.txt`` sidecar
that :func:`hafo_id.report.build.figure_caption` reads):

* ``validation-velocity-<id>-<speed>rpm`` and ``validation-pressure-<id>-<speed>rpm``:
  one figure per commanded speed, one column per load, record vs baseline and
  final model with the residual (record - model) below (Figs 3.15-3.20), and the
  final model's 95 % prediction band shaded where the traces have it
  (:mod:`hafo_id.diagnose.prediction`), the fraction of held-out samples inside it
  in the legend and caption;
* ``diagnosis-acf-<id>``: normalised residual autocorrelation, baseline and final,
  with the 99 % band of a white sequence;
* ``diagnosis-features-<id>``: per-run residual features against load and speed;
* ``diagnosis-before-after-<id>``: held-out NRMSE before and after each
  forward-selection step, with the measurement noise floor.

The residual autocorrelation of the final model is computed here from the stored
traces with :func:`hafo_id.diagnose.residuals.acf`, the way the stage computes the
baseline's (``residual_tests.acf_mean``): a statistic of stored residuals, not a
refit.  Numbers in captions are formatted by :func:`hafo_id.report.build.fmt`
(NRMSE as a percentage: :func:`pct`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from hafo_id.diagnose.residuals import BAND_Z, acf
from hafo_id.io.units import LBF_N
from hafo_id.report import style
from hafo_id.report.build import fmt

#: lags of the residual autocorrelation (as the stage's ``acf_mean``).
ACF_LAGS = 20
#: most data markers drawn per panel (the record is thinned for drawing only).
MAX_MARKERS = 70

QUANTITIES = {
    # quantity: (measured column, baseline column, final column, SI -> axis factor, axis label, unit, NRMSE column)
    "velocity": ("velocity_m_s", "velocity_baseline_m_s", "velocity_final_m_s", 1e3,
                 "piston velocity", "mm/s", "velocity_nrmse"),
    "pressure": ("pressure_rod_Pa", "pressure_baseline_Pa", "pressure_final_Pa", 1e-6,
                 "rod pressure", "MPa", "pressure_nrmse"),
}
DIAGNOSIS_FIGURES = ("acf", "features", "before-after")
#: the final model's 95 % prediction band in the traces (``diagnose.prediction``), per quantity
BAND_COLUMNS = {"velocity": ("velocity_band_lo_m_s", "velocity_band_hi_m_s"),
                "pressure": ("pressure_band_lo_Pa", "pressure_band_hi_Pa")}


# ---------------------------------------------------------------- helpers
def pct(x) -> str | None:
    """A fraction as the captions quote it, in percent (``fmt(100 x)``)."""
    return None if x is None else fmt(100.0 * float(x))


def _pct_or_dash(x) -> str:
    s = pct(x)
    return "—" if s is None else f"{s} %"


def speed_label(speed_rpm: float) -> str:
    """The commanded speed as it appears in file names (``800`` for 800.0 rpm)."""
    return str(int(round(float(speed_rpm))))


def validation_stem(quantity: str, dataset: str, speed_rpm: float) -> str:
    return f"validation-{quantity}-{dataset}-{speed_label(speed_rpm)}rpm"


def diagnosis_stem(figure: str, dataset: str) -> str:
    return f"diagnosis-{figure}-{dataset}"


def _effects_text(effects: Iterable[str]) -> str:
    effects = list(effects or [])
    return ", ".join(e.replace("_", " ") for e in effects) if effects else "no added effect"


def _load_lbf(load_n: float) -> float:
    return float(load_n) / LBF_N


def _lbf_text(load_n: float) -> str:
    return f"{_load_lbf(load_n):.0f} lbf"


def read_inputs(traces_path, metrics_path, diagnosis_path) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """The stage's three files of one dataset (traces, metrics, diagnosis)."""
    traces = pd.read_parquet(traces_path)
    metrics = pd.read_csv(metrics_path)
    diagnosis = json.loads(Path(diagnosis_path).read_text())
    return traces, metrics, diagnosis


def _dataset_id(traces: pd.DataFrame, diagnosis: dict) -> str:
    if diagnosis.get("dataset"):
        return str(diagnosis["dataset"])
    return str(traces["dataset"].iloc[0])


def _run_table(traces: pd.DataFrame) -> pd.DataFrame:
    """One row per run: run, split, speed, load (in the traces' order)."""
    cols = ["run", "split", "speed_command_rpm", "load_N"]
    return traces[cols].drop_duplicates("run").reset_index(drop=True)


def _write_caption(stem: Path, text: str) -> Path:
    path = stem.with_name(stem.name + ".caption.txt")
    path.write_text(" ".join(text.split()) + "\n")
    return path


def _save(fig, out_dir: Path, stem: str, caption: str) -> list[Path]:
    target = Path(out_dir) / stem
    paths = style.save(fig, target)
    paths.append(_write_caption(target, caption))
    return paths


#: the ``split`` of runs held out of the fit (``test``: in no choice; ``validation``: a
#: diagnosis written before the test split, whose held-out runs were the middle load)
HELD_OUT = ("test", "validation")


def _split_words(diagnosis: dict) -> str:
    """How the diagnosis used the runs, in words (its ``split``)."""
    split = diagnosis.get("split") or {}
    if "selection" in split:
        test = split.get("test") or []
        return (f"effects chosen by {split['selection']}; test: {', '.join(test)}" if test else
                f"effects chosen by {split['selection']}; no test run")
    return f"split by {split.get('by', 'load')}"


def _test_words(diagnosis: dict) -> str:
    """The error before and after on the test runs (in no choice), in words; '' without."""
    test = (diagnosis.get("split") or {}).get("test") or []
    if not test:
        return ""
    b = (diagnosis.get("baseline") or {}).get("metrics") or {}
    f = (diagnosis.get("final") or {}).get("metrics") or {}
    n = (diagnosis.get("noise_floor") or {}).get("metrics") or {}
    return (f"On the test run{'s' if len(test) > 1 else ''} {', '.join(test)}, which took part in no choice: "
            f"velocity {_pct_or_dash(b.get('velocity_nrmse'))} → {_pct_or_dash(f.get('velocity_nrmse'))}, "
            f"pressure {_pct_or_dash(b.get('pressure_nrmse'))} → {_pct_or_dash(f.get('pressure_nrmse'))} "
            f"(noise floor {_pct_or_dash(n.get('velocity_nrmse'))} and {_pct_or_dash(n.get('pressure_nrmse'))}). ")


def _metric(metrics: pd.DataFrame, run: str, model: str, column: str):
    rows = metrics[(metrics["run"] == run) & (metrics["model"] == model)]
    if rows.empty or column not in rows:
        return None
    v = rows[column].iloc[0]
    return None if pd.isna(v) else float(v)


def _thin(n: int, most: int = MAX_MARKERS) -> slice:
    return slice(None, None, max(1, math.ceil(n / most)))


# ---------------------------------------------------------------- a, b: overlays
def plot_validation_speed(traces: pd.DataFrame, metrics: pd.DataFrame, diagnosis: dict,
                          quantity: str, speed_rpm: float):
    """Figure of one quantity (``"velocity"`` or ``"pressure"``) at one commanded
    speed: one column per load (record, baseline, final) with the residual below.
    Returns ``(figure, caption)``."""
    if quantity not in QUANTITIES:
        raise ValueError(f"quantity must be one of {sorted(QUANTITIES)}, not {quantity!r}")
    meas, base, final, k, label, unit, nrmse_col = QUANTITIES[quantity]
    ds = _dataset_id(traces, diagnosis)
    runs = _run_table(traces)
    runs = runs[np.isclose(runs["speed_command_rpm"].astype(float), float(speed_rpm))]
    runs = runs.sort_values("load_N")
    final_effects = (diagnosis.get("final") or {}).get("effects") or []
    n = max(len(runs), 1)
    fig, axes = style.figure(2, n, figsize=(3.0 * n + 0.6, 4.9), sharex="col", sharey="row",
                             squeeze=False, gridspec_kw={"height_ratios": [2.2, 1.0]})
    per_run = []
    band_cols = BAND_COLUMNS[quantity]
    has_band = all(c in traces for c in band_cols)
    inside = [0, 0]  # held-out samples of this figure inside the band, of all its held-out samples
    half_widths: list[np.ndarray] = []
    for j, (_, row) in enumerate(runs.iterrows()):
        tr = traces[traces["run"] == row["run"]].sort_values("time_s")
        t = tr["time_s"].to_numpy(float)
        y = tr[meas].to_numpy(float) * k
        yb = tr[base].to_numpy(float) * k
        yf = tr[final].to_numpy(float) * k
        held = row["split"] in HELD_OUT
        ax, axr = axes[0, j], axes[1, j]
        sl = _thin(t.size)
        if has_band:
            lo, hi = (tr[c].to_numpy(float) * k for c in band_cols)
            if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)):
                shade = {"color": style.MODEL_AFTER, "alpha": 0.18, "linewidth": 0, "zorder": 1}
                ax.fill_between(t, lo, hi, **shade)
                # the same band about the final model, where the residual shows it at scale
                axr.fill_between(t, lo - yf, hi - yf, **shade)
                half_widths.append(0.5 * (hi - lo))
                if held:
                    inside[0] += int(np.sum((y >= lo) & (y <= hi)))
                    inside[1] += int(y.size)
        ax.plot(t[sl], y[sl], linestyle="none", marker=style.MARKER_DATA, markersize=3.2,
                markerfacecolor="none" if held else style.DATA, markeredgecolor=style.DATA,
                markeredgewidth=0.7, zorder=3)
        ax.plot(t, yb, color=style.MODEL_BEFORE, linestyle=style.LINESTYLE_MODEL_BEFORE)
        ax.plot(t, yf, color=style.MODEL_AFTER, linestyle=style.LINESTYLE_MODEL_AFTER)
        ax.set_title(f"{_lbf_text(row['load_N'])}" + (" — held out" if held else " — training"))
        axr.axhline(0.0, color=style.DATA, linewidth=0.6)
        axr.plot(t, y - yb, color=style.MODEL_BEFORE, linestyle=style.LINESTYLE_MODEL_BEFORE, linewidth=1.0)
        axr.plot(t, y - yf, color=style.MODEL_AFTER, linestyle=style.LINESTYLE_MODEL_AFTER, linewidth=1.0)
        axr.set_xlabel("time (s)")
        if j == 0:
            ax.set_ylabel(f"{label} ({unit})")
            axr.set_ylabel(f"record − model ({unit})")
        per_run.append((row, held, _metric(metrics, row["run"], "baseline", nrmse_col),
                        _metric(metrics, row["run"], "final", nrmse_col)))
    if runs.empty:
        axes[0, 0].text(0.5, 0.5, f"no run at {speed_label(speed_rpm)} rpm in the traces",
                        ha="center", va="center", transform=axes[0, 0].transAxes)
    handles = _overlay_handles(per_run, final_effects)
    band_words = _band_words(diagnosis, quantity, inside) if has_band else ""
    if half_widths:
        band_words += (f"The band's median half-width in this figure: "
                       f"{fmt(float(np.median(np.concatenate(half_widths))))} {unit}. ")
    if has_band:
        from matplotlib.patches import Patch

        frac = (inside[0] / inside[1] if inside[1]
                else _held_out_band_fraction(diagnosis, quantity))
        label_band = "final model, 95 % prediction band"
        if frac is not None:
            label_band += f" ({_pct_or_dash(frac)} of held-out samples inside)"
        handles.append(Patch(color=style.MODEL_AFTER, alpha=0.18, linewidth=0, label=label_band))
    # two columns when the labels are long (several effects in the final model): the
    # legend must not be wider than the figure
    ncol = 4 if sum(len(h.get_label()) for h in handles) <= 110 else 2
    fig.legend(handles=handles, loc="lower center", ncol=ncol, fontsize=7)
    fig.suptitle(f"{ds}: {label} at {speed_label(speed_rpm)} rpm commanded")
    fig.set_layout_engine("tight", rect=(0, 0.07 if ncol == 4 else 0.11, 1, 1))  # laid out again when fitted

    held_runs = [_lbf_text(r["load_N"]) for r, h, _, _ in per_run if h]
    run_words = "; ".join(f"{_lbf_text(r['load_N'])}{' (held out)' if h else ''} "
                          f"{_pct_or_dash(b)} → {_pct_or_dash(f)}" for r, h, b, f in per_run)
    bm = (diagnosis.get("baseline") or {}).get("metrics") or {}
    fm = (diagnosis.get("final") or {}).get("metrics") or {}
    split_by = _split_words(diagnosis)
    caption = (
        f"{label.capitalize()} ({unit}) against time at {speed_label(speed_rpm)} rpm commanded speed, "
        f"dataset {ds}, one column per load "
        f"({', '.join(_lbf_text(r['load_N']) for r, *_ in per_run) or 'none'}): record (grey markers; "
        f"hollow = held out from the fit), baseline model of the thesis (dashed) and final model "
        f"with {_effects_text(final_effects)} (solid); lower panels the residual record − model "
        f"(compare thesis Figs {'3.15–3.17' if quantity == 'velocity' else '3.18–3.20'}). "
        + (f"Held out ({split_by}): {', '.join(held_runs)}. " if held_runs else
           f"No run at this speed is held out ({split_by}). ")
        + f"{label.capitalize()} NRMSE per run, baseline → final: {run_words or '—'}. "
        f"Mean {'test' if (diagnosis.get('split') or {}).get('test') else 'held-out'} {label} NRMSE "
        f"(diagnosis/{ds}.json): "
        f"{_pct_or_dash(bm.get(nrmse_col))} baseline, {_pct_or_dash(fm.get(nrmse_col))} final. "
        + band_words
        + "Drawn from the stored traces; nothing is re-simulated."
    )
    return fig, caption


def _held_out_band_fraction(diagnosis: dict, quantity: str) -> float | None:
    """Fraction of the diagnosis's held-out samples (test and validation) inside the
    95 % prediction band (``final.prediction_band.held_out_fraction``)."""
    pb = (diagnosis.get("final") or {}).get("prediction_band") or {}
    return (pb.get("held_out_fraction") or {}).get(quantity)


def _band_words(diagnosis: dict, quantity: str, inside: list[int]) -> str:
    """The caption's sentence on the shaded prediction band."""
    pb = (diagnosis.get("final") or {}).get("prediction_band") or {}
    cov = pb.get("coverage") or {}
    here = (f"{_pct_or_dash(inside[0] / inside[1])} of the held-out samples in this figure "
            f"({inside[1]}) inside the 95 % band" if inside[1]
            else "no held-out run in this figure")
    pooled = [f"{_pct_or_dash((cov[s].get(quantity) or {}).get('fraction'))} of the {words} "
              f"({(cov[s].get(quantity) or {}).get('n_samples')} samples)"
              for s, words in (("held_out", "held-out samples of the dataset (test and the folds' "
                                             "validation runs)"), ("train", "training samples"))
              if s in cov and quantity in cov[s]]
    draws = f"{pb['n_draws']} parameter draws" if pb.get("n_draws") else "parameter draws"
    return (f"Shaded: the final model's 95 % prediction band of the record ({draws} from "
            "the fit's Laplace approximation, each prior at its own standard deviation, plus the "
            "run's measurement noise; pointwise; in the lower panels about the final model, to "
            "compare with its residual); "
            f"{here}" + (f"; {'; '.join(pooled)} inside" if pooled else "") + ". ")


def _overlay_handles(per_run, final_effects):
    from matplotlib.lines import Line2D

    held = [_lbf_text(r["load_N"]) for r, h, _, _ in per_run if h]
    trained = [_lbf_text(r["load_N"]) for r, h, _, _ in per_run if not h]
    handles = []
    if trained:
        handles.append(Line2D([], [], linestyle="none", marker=style.MARKER_DATA, color=style.DATA,
                              markersize=4, label=f"record, training run ({', '.join(trained)})"))
    if held:
        handles.append(Line2D([], [], linestyle="none", marker=style.MARKER_DATA, color=style.DATA,
                              markerfacecolor="none", markersize=4,
                              label=f"record, held-out run ({', '.join(held)})"))
    handles.append(Line2D([], [], color=style.MODEL_BEFORE, linestyle=style.LINESTYLE_MODEL_BEFORE,
                          label="baseline model (thesis)"))
    handles.append(Line2D([], [], color=style.MODEL_AFTER, linestyle=style.LINESTYLE_MODEL_AFTER,
                          label=f"final model (+ {_effects_text(final_effects)})" if final_effects
                          else "final model (no effect added)"))
    return handles


def speeds_in(traces: pd.DataFrame) -> list[float]:
    """The commanded speeds of the runs in the traces, ascending."""
    return sorted({float(s) for s in _run_table(traces)["speed_command_rpm"]})


# ---------------------------------------------------------------- c: ACF
def _pooled_acf(traces: pd.DataFrame, model: str, lags: int = ACF_LAGS) -> tuple[np.ndarray | None, list[int]]:
    """Mean normalised ACF over runs and channels of record - ``model`` (as
    :func:`hafo_id.diagnose.residuals.whiteness` pools it) and the run lengths."""
    acfs, sizes = [], []
    for _run, tr in traces.groupby("run", sort=False):
        tr = tr.sort_values("time_s")
        for meas, b, f, *_ in QUANTITIES.values():
            sim = tr[b if model == "baseline" else f].to_numpy(float)
            if not np.all(np.isfinite(sim)):
                continue
            r = tr[meas].to_numpy(float) - sim
            if r.size <= lags + 5:
                continue
            acfs.append(acf(r, lags))
            sizes.append(r.size)
    if not acfs:
        return None, sizes
    return np.mean(acfs, axis=0), sizes


def plot_acf(traces: pd.DataFrame, diagnosis: dict):
    """Normalised residual autocorrelation of baseline and final model; returns
    ``(figure, caption)``."""
    ds = _dataset_id(traces, diagnosis)
    rt = diagnosis.get("residual_tests") or {}
    un = diagnosis.get("unexplained") or {}
    base_stored = np.asarray(rt.get("acf_mean") or [], float)
    base_calc, sizes = _pooled_acf(traces, "baseline")
    final_calc, _ = _pooled_acf(traces, "final")
    base = base_stored if base_stored.size else base_calc
    n = float(np.median(sizes)) if sizes else float("nan")
    band = BAND_Z / math.sqrt(n) if sizes else None
    fig, ax = style.figure(figsize=(6.0, 3.4))
    width = 0.38
    if base is not None:
        lags = np.arange(base.size)
        ax.bar(lags - width / 2, base, width, color=style.MODEL_BEFORE, alpha=0.85, label="baseline model")
    if final_calc is not None:
        lags = np.arange(final_calc.size)
        ax.bar(lags + width / 2, final_calc, width, color=style.MODEL_AFTER, alpha=0.85, label="final model")
    if band is not None:
        ax.axhspan(-band, band, color=style.DATA, alpha=0.12, linewidth=0,
                   label=f"99 % band ±{BAND_Z}/√N (N = {n:.0f})")
    ax.axhline(0.0, color=style.DATA, linewidth=0.6)
    ax.set_xlabel("lag (samples)")
    ax.set_ylabel("normalised autocorrelation (–)")
    ax.set_xlim(-0.7, ACF_LAGS + 0.7)
    ax.set_xticks(np.arange(0, ACF_LAGS + 1, 2))
    ax.legend(loc="upper right")
    ax.set_title(f"{ds}: residual autocorrelation (record − model, velocity and pressure, all runs)")
    fig.tight_layout()
    fe = (diagnosis.get("final") or {}).get("effects") or []
    p_b, p_f = rt.get("whiteness_p"), un.get("whiteness_p")
    caption = (
        f"Normalised autocorrelation of the residual record − model of dataset {ds} for lags "
        f"0–{ACF_LAGS}, averaged over the velocity and pressure residuals of every run: baseline "
        f"model (residual_tests.acf_mean of diagnosis/{ds}.json) and final model with "
        f"{_effects_text(fe)} (computed from the stored traces, no refit). Shaded: the 99 % band "
        f"±{BAND_Z}/√N of a white sequence"
        + (f" (N = {n:.0f} samples per run, band ±{fmt(band)})" if band is not None else "")
        + f". Lags outside the band: {_pct_or_dash(rt.get('fraction_outside_band'))} baseline, "
        f"{_pct_or_dash(un.get('fraction_outside_band'))} final; pooled Ljung–Box p = "
        f"{fmt(p_b) if p_b is not None else '—'} baseline, {fmt(p_f) if p_f is not None else '—'} final "
        "(p < 0.01: the residual is not white, structure remains)."
    )
    return fig, caption


# ---------------------------------------------------------------- d: features
FEATURES = [
    # column, axis label, unit, factor
    ("velocity_ss_error_rel", "steady velocity error (model − record)", "%", 100.0),
    ("pressure_ss_error_rel", "steady pressure error (model − record)", "%", 100.0),
    ("pressure_rise_time_error_s", "pressure rise-time error (model − record)", "s", 1.0),
]


def _features_frame(metrics: pd.DataFrame, traces: pd.DataFrame) -> pd.DataFrame:
    runs = _run_table(traces)[["run", "speed_command_rpm", "load_N"]]
    m = metrics.drop(columns=[c for c in ("speed_command_rpm", "load_N") if c in metrics], errors="ignore")
    out = m.merge(runs, on="run", how="inner")
    out["load_lbf"] = out["load_N"].astype(float) / LBF_N
    return out


def _r(x, y) -> float | None:
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or np.std(x[ok]) == 0 or np.std(y[ok]) == 0:
        return None
    return float(np.corrcoef(x[ok], y[ok])[0, 1])


def _rtext(r: float | None) -> str:
    return "—" if r is None else f"{r:+.2f}"


def plot_features(traces: pd.DataFrame, metrics: pd.DataFrame, diagnosis: dict):
    """Per-run residual features against load and commanded speed, baseline vs
    final; returns ``(figure, caption)``."""
    ds = _dataset_id(traces, diagnosis)
    f = _features_frame(metrics, traces)
    detail = (diagnosis.get("residual_tests") or {}).get("signature_detail") or {}
    fig, axes = style.figure(len(FEATURES), 2, figsize=(7.0, 7.2), squeeze=False)
    rs: dict[tuple[str, str, str], float | None] = {}
    for i, (col, lab, unit, k) in enumerate(FEATURES):
        for j, (setting, xcol, xlab) in enumerate((("load", "load_lbf", "load (lbf)"),
                                                   ("speed", "speed_command_rpm", "commanded speed (rpm)"))):
            ax = axes[i, j]
            ax.axhline(0.0, color=style.DATA, linewidth=0.6)
            span = float(np.ptp(f[xcol])) if len(f) else 0.0
            for model, color, ls, dx in (("baseline", style.MODEL_BEFORE, style.LINESTYLE_MODEL_BEFORE, -0.012),
                                         ("final", style.MODEL_AFTER, style.LINESTYLE_MODEL_AFTER, 0.012)):
                sub = f[f["model"] == model]
                if sub.empty or col not in sub:
                    continue
                # one point per run: the model fitted on the selection runs (the
                # cross-validated rows, split "validation", are the diagnosis's own score)
                sub = sub[sub["split"] != "validation"] if (sub["split"] == "test").any() else sub
                x = sub[xcol].to_numpy(float) + dx * span
                y = sub[col].to_numpy(float) * k
                held = sub["split"].isin(HELD_OUT).to_numpy()
                ax.plot(x[~held], y[~held], linestyle="none", marker="o", color=color,
                        label=f"{model} (training runs)")
                ax.plot(x[held], y[held], linestyle="none", marker="o", markerfacecolor="none",
                        color=color, label=f"{model} (held-out runs)")
                means = sub.groupby(xcol)[col].mean() * k
                ax.plot(means.index.to_numpy(float) + dx * span, means.to_numpy(float), color=color,
                        linestyle=ls, linewidth=1.0, label=f"{model}, mean per load or speed")
                rs[(col, setting, model)] = _r(sub[xcol], sub[col])
            rb = detail.get(f"{col}~{setting}", rs.get((col, setting, "baseline")))
            rf = rs.get((col, setting, "final"))
            ax.set_title(f"r: baseline {_rtext(rb)}, final {_rtext(rf)}", fontsize=7.5)
            ax.set_xlabel(xlab)
            if j == 0:
                ax.set_ylabel(f"{lab.split(' (')[0]}\n({unit})", fontsize=8)
            speeds = sorted(f["speed_command_rpm"].unique()) if setting == "speed" else None
            if speeds is not None and len(speeds):
                ax.set_xticks(speeds)
            elif len(f):
                ax.set_xticks(sorted(np.round(f["load_lbf"].unique(), 0)))
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=7)
    fig.suptitle(f"{ds}: residual features per run (model − record) against load and speed")
    fig.set_layout_engine("tight", rect=(0, 0.07, 1, 0.97))  # laid out again when fitted for print

    def rtxt(col, setting, model):
        v = detail.get(f"{col}~{setting}") if model == "baseline" else None
        return _rtext(v if v is not None else rs.get((col, setting, model)))

    caption = (
        f"Residual features of every lift run of dataset {ds} (identified/transient/{ds}_metrics.csv), "
        "model − record: steady velocity error and steady pressure error relative to the record (%), "
        "and the pressure rise-time error (s), against load (left) and commanded speed (right), for the "
        "baseline model (orange) and the final model (green); hollow markers are held-out runs, lines "
        "join the means per setting, r is Pearson's correlation over the runs. The thesis's two "
        "patterns: the apparent leakage grows with speed — the baseline's steady velocity error against "
        f"speed has r = {rtxt('velocity_ss_error_rel', 'speed', 'baseline')} "
        f"(final {rtxt('velocity_ss_error_rel', 'speed', 'final')}); light loads rise later in the "
        "records than in the model — the baseline's rise-time error against load has "
        f"r = {rtxt('pressure_rise_time_error_s', 'load', 'baseline')} "
        f"(final {rtxt('pressure_rise_time_error_s', 'load', 'final')}). "
        f"Diagnosis: {(diagnosis.get('residual_tests') or {}).get('description', '—')}."
    )
    return fig, caption


# ---------------------------------------------------------------- e: before / after
def selection_bars(diagnosis: dict) -> list[dict]:
    """The bars of the before/after figure: baseline, then the model after each
    accepted forward-selection step, then the best rejected candidate of the last
    step (if any), each with its held-out metrics."""
    base = diagnosis.get("baseline") or {}
    # the steps' metrics are cross-validated: the baseline's bar is too (a diagnosis
    # with a test split keeps the test runs' in ``metrics``)
    bars = [{"label": "baseline", "metrics": base.get("validation_metrics") or base.get("metrics") or {},
             "kind": "baseline"}]
    added = []
    steps = diagnosis.get("steps") or []
    for st in steps:
        if st.get("added"):
            added.append(st["added"])
            bars.append({"label": f"step {st.get('step')}: + " + st["added"].replace("_", " "),
                         "metrics": st.get("after") or {},
                         "kind": "accepted", "step": st.get("step")})
    if steps and not steps[-1].get("added"):
        rejected = [c for c in steps[-1].get("candidates", []) if c.get("metrics")
                    and c.get("validation_improvement") is not None]
        if rejected:
            best = max(rejected, key=lambda c: c["validation_improvement"])
            bars.append({"label": f"step {steps[-1].get('step')}, best rejected: + "
                                  f"{best['effect'].replace('_', ' ')}", "metrics": best["metrics"],
                         "kind": "rejected", "step": steps[-1].get("step"),
                         "validation_improvement": best["validation_improvement"],
                         "delta_bic": best.get("delta_bic")})
    return bars


def plot_before_after(diagnosis: dict, dataset: str | None = None):
    """Held-out NRMSE (velocity, pressure) of the baseline and after each selection
    step, with the noise floor; returns ``(figure, caption)``."""
    ds = dataset or str(diagnosis.get("dataset", ""))
    bars = selection_bars(diagnosis)
    nf = diagnosis.get("noise_floor") or {}
    floor = nf.get("validation_metrics") or nf.get("metrics") or {}
    fig, axes = style.figure(1, 2, figsize=(7.0, 3.6), squeeze=False)
    colors = {"baseline": style.MODEL_BEFORE, "accepted": style.MODEL_AFTER, "rejected": "#bbbbbb"}
    x = np.arange(len(bars))
    for ax, (col, name) in zip(axes[0], (("velocity_nrmse", "velocity"), ("pressure_nrmse", "pressure")),
                               strict=True):
        vals = [b["metrics"].get(col) for b in bars]
        heights = [100.0 * v if v is not None else 0.0 for v in vals]
        rects = ax.bar(x, heights, color=[colors[b["kind"]] for b in bars],
                       hatch=None, edgecolor=style.DATA, linewidth=0.5)
        for rect, b in zip(rects, bars, strict=True):
            if b["kind"] == "rejected":
                rect.set_hatch("///")
        for xi, h, v in zip(x, heights, vals, strict=True):
            ax.annotate(_pct_or_dash(v), (xi, h), ha="center", va="bottom", fontsize=7,
                        xytext=(0, 2), textcoords="offset points")
        if floor.get(col) is not None:
            ax.axhline(100.0 * floor[col], color=style.DATA, linestyle=":", linewidth=1.2,
                       label=f"noise floor {_pct_or_dash(floor[col])}")
            ef = (diagnosis.get("noise_floor") or {}).get("explained_factor")
            if ef:
                ax.axhline(100.0 * floor[col] * ef, color=style.DATA, linestyle="-.", linewidth=0.8,
                           label=f"{float(ef):g} × noise floor (explained)")
            ax.legend(loc="upper right")
        ax.set_xticks(x)
        ax.set_xticklabels([b["label"] for b in bars], rotation=25, ha="right", fontsize=7)
        ax.set_ylabel(f"held-out {name} NRMSE (%)")
        ax.set_ylim(0, max(heights + [1e-9]) * 1.45)
        ax.set_title(name)
    fig.suptitle(f"{ds}: held-out error before and after forward selection")
    fig.tight_layout()

    steps_txt = "; ".join(
        f"{b['label']}: velocity {_pct_or_dash(b['metrics'].get('velocity_nrmse'))}, "
        f"pressure {_pct_or_dash(b['metrics'].get('pressure_nrmse'))}"
        + (f" (held-out error {_pct_or_dash(b['validation_improvement'])} lower, "
           f"ΔBIC {fmt(b['delta_bic']) or '—'}, not accepted)" if b["kind"] == "rejected" else "")
        for b in bars)
    split = diagnosis.get("split") or {}
    un = diagnosis.get("unexplained") or {}
    caption = (
        f"Held-out NRMSE (velocity and pressure, mean over the {len(split.get('folds') or [])} "
        f"cross-validation folds, {_split_words(diagnosis)}, of the selection runs) of dataset {ds}: "
        "the baseline model of the "
        "thesis and the model after each accepted step of the forward selection "
        f"(diagnosis/{ds}.json, steps): {steps_txt}. Dotted: the measurement noise floor "
        f"(velocity {_pct_or_dash(floor.get('velocity_nrmse'))}, pressure "
        f"{_pct_or_dash(floor.get('pressure_nrmse'))}). "
        + _test_words(diagnosis)
        + ("Error remains above the explained level: " if un.get("remaining") else "")
        + f"{un.get('description', '')}."
    )
    return fig, caption


# ---------------------------------------------------------------- writing
def save_validation_figure(traces, metrics, diagnosis, out_dir, quantity: str, speed_rpm: float) -> list[Path]:
    """Write ``validation-<quantity>-<id>-<speed>rpm.{pdf,png,caption.txt}``."""
    fig, cap = plot_validation_speed(traces, metrics, diagnosis, quantity, speed_rpm)
    return _save(fig, Path(out_dir), validation_stem(quantity, _dataset_id(traces, diagnosis), speed_rpm), cap)


def save_diagnosis_figure(traces, metrics, diagnosis, out_dir, figure: str) -> list[Path]:
    """Write ``diagnosis-<figure>-<id>.{pdf,png,caption.txt}`` (figure: acf,
    features or before-after)."""
    ds = _dataset_id(traces, diagnosis)
    if figure == "acf":
        fig, cap = plot_acf(traces, diagnosis)
    elif figure == "features":
        fig, cap = plot_features(traces, metrics, diagnosis)
    elif figure == "before-after":
        fig, cap = plot_before_after(diagnosis, ds)
    else:
        raise ValueError(f"figure must be one of {DIAGNOSIS_FIGURES}, not {figure!r}")
    return _save(fig, Path(out_dir), diagnosis_stem(figure, ds), cap)


def save_lift_figures(traces_path, metrics_path, diagnosis_path, out_dir,
                      speeds: Iterable[float] | None = None,
                      figures: Iterable[str] | None = None) -> list[Path]:
    """All validation and diagnosis figures of one lift dataset into ``out_dir``.

    ``speeds``: the commanded speeds to draw (default: those in the traces; a speed
    without runs still gets a figure that says so, so declared workflow outputs
    always exist).  ``figures``: the stems' kinds to write, any of ``velocity``,
    ``pressure``, ``acf``, ``features``, ``before-after`` (default all).
    Returns the written paths.
    """
    traces, metrics, diagnosis = read_inputs(traces_path, metrics_path, diagnosis_path)
    wanted = list(figures) if figures is not None else [*QUANTITIES, *DIAGNOSIS_FIGURES]
    unknown = [w for w in wanted if w not in QUANTITIES and w not in DIAGNOSIS_FIGURES]
    if unknown:
        raise ValueError(f"unknown figure kinds {unknown}")
    speeds = sorted(float(s) for s in speeds) if speeds is not None else speeds_in(traces)
    out: list[Path] = []
    for q in QUANTITIES:
        if q in wanted:
            for s in speeds:
                out += save_validation_figure(traces, metrics, diagnosis, out_dir, q, s)
    for name in DIAGNOSIS_FIGURES:
        if name in wanted:
            out += save_diagnosis_figure(traces, metrics, diagnosis, out_dir, name)
    return out


def figure_stems(dataset: str, speeds: Iterable[float]) -> list[str]:
    """The stems :func:`save_lift_figures` writes for ``dataset`` and ``speeds``."""
    return ([validation_stem(q, dataset, s) for q in QUANTITIES for s in sorted(speeds)]
            + [diagnosis_stem(f, dataset) for f in DIAGNOSIS_FIGURES])

