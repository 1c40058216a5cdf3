"""The located missing term of a lift-test diagnosis (issue #16): the disturbance of
the balance that explains the residual best, per run against time with its 95 %
band, and the sum of the located terms over it.

Drawn from what the diagnosis stage wrote (the traces file's ``disturbance*``
columns, ``diagnosis.json`` ``unexplained.located``): nothing is re-estimated.
Writes ``diagnosis-located-<dataset>.{pdf,png,caption.txt}``; when nothing is
located the figure says so (declared workflow outputs always exist).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from hafo_id.report import style

#: at most this many runs get a panel (the rest are in the traces file)
MAX_PANELS = 9


def located_stem(dataset: str) -> str:
    return f"diagnosis-located-{dataset}"


def _terms_words(entry: dict) -> str:
    terms = entry.get("terms") or []
    if not terms:
        return "no term of the library describes it"
    return " + ".join(f"{t['coefficient']:.3g} {t['unit']} × {t['expression']}" for t in terms)


def plot_located(traces: pd.DataFrame, diagnosis: dict):
    """The figure and its caption (see the module docstring)."""
    un = diagnosis.get("unexplained") or {}
    located = un.get("located") or []
    ds = diagnosis.get("dataset") or "the dataset"
    has = "disturbance" in traces.columns and traces["disturbance"].notna().any()
    if not located or not has:
        fig, ax = style.figure(figsize=(6.0, 1.8))
        ax.axis("off")
        why = (un.get("locate_error") or
               ("no located term explains enough of the residual on held-out runs: nothing is located"
                if un.get("located") == [] and un.get("below_bar") else
                "no balance's disturbance is significant: nothing is located" if un.get("located") == []
                else "the diagnosis records no located term (written before issue #16)"))
        ax.text(0.5, 0.5, why, ha="center", va="center", wrap=True)
        return fig, f"Located missing term of {ds}: {why}."
    entry = located[0]
    balance, unit = entry["balance"], entry.get("unit") or ""
    rows = traces[traces["disturbance"].notna()]
    runs = list(dict.fromkeys(rows["run"]))[:MAX_PANELS]
    ncol = 3 if len(runs) > 4 else max(1, len(runs))
    nrow = int(np.ceil(len(runs) / ncol))
    fig, axes = style.figure(nrow, ncol, figsize=(2.4 * ncol, 1.9 * nrow + 0.4), sharex=False,
                             squeeze=False)
    c_d, c_fit = style.series_colors(2)
    for ax, run in zip(axes.flat, runs, strict=False):
        r = rows[rows["run"] == run]
        t = r["time_s"].to_numpy(float)
        d = r["disturbance"].to_numpy(float)
        sd = r["disturbance_sd"].to_numpy(float)
        used = (np.array([u is True or u is np.True_ for u in r["disturbance_used"]], bool)
                if "disturbance_used" in r else np.ones(t.size, bool))
        shown = np.where(used, d, np.nan)
        ax.fill_between(t, shown - 1.96 * sd, shown + 1.96 * sd, color=c_d, alpha=0.2, lw=0,
                        label="95 % band")
        ax.plot(t, shown, color=c_d, lw=1.0, label=f"disturbance d ({unit})")
        fit = np.where(used, r["disturbance_fitted"].to_numpy(float), np.nan)
        if entry.get("terms") and np.isfinite(fit).any():
            ax.plot(t, fit, color=c_fit, lw=1.0, ls="--", label="located terms")
        if not used.all():  # where the regression does not look (a stop, a censored reading)
            ax.plot(t[~used], np.zeros((~used).sum()), "|", color="0.6", ms=3,
                    label="not used (at rest / censored)")
        ax.set_title(str(run))
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"d ({unit})")
    spare = list(axes.flat)[len(runs):]
    for ax in spare:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    if spare:  # the legend in the first empty panel, else under the title
        spare[0].legend(handles, labels, loc="center")
    else:
        fig.legend(handles, labels, loc="upper center", ncol=3, bbox_to_anchor=(0.5, 0.95))
    fig.suptitle(f"Located disturbance: {balance} ({len(entry.get('terms') or [])} term(s), see caption)")
    frac = entry.get("explained_fraction")
    cap = (f"Located missing term of {ds}: the disturbance of {balance} [{unit}] estimated per run "
           "(Kalman/RTS smoother on a random walk, solid, with its 95 % band) and the located terms "
           "(dashed), on the samples the regression used (grey ticks: not used, the piston at rest "
           f"or a reading censored): {_terms_words(entry)}"
           + (f", explaining about {100 * frac:.0f} % of the residual" if frac is not None else "")
           + f". {entry.get('words', '')}")
    if len(located) > 1:
        cap += " Also located, each with the ones before it carried: " + "; ".join(
            f"{e['balance']} ({_terms_words(e)})" for e in located[1:]) + "."
    if len(set(traces.loc[traces['disturbance'].notna(), 'run'])) > len(runs):
        cap += f" The first {len(runs)} runs are shown."
    return fig, cap


def save_located_figure(traces_path, diagnosis_path, out_dir) -> list[Path]:
    """Write ``diagnosis-located-<dataset>.{pdf,png,caption.txt}`` into ``out_dir``.

    Parameters
    ----------
    traces_path : path
        The diagnosis stage's traces file (parquet).
    diagnosis_path : path
        The dataset's ``diagnosis.json``.
    out_dir : path
        The figures folder.

    Returns
    -------
    list of Path
        The written files.
    """
    traces = pd.read_parquet(traces_path)
    diagnosis = json.loads(Path(diagnosis_path).read_text())
    ds = str(diagnosis.get("dataset") or traces["dataset"].iloc[0])
    fig, cap = plot_located(traces, diagnosis)
    target = Path(out_dir) / located_stem(ds)
    paths = style.save(fig, target, caption=cap)
    side = target.with_name(target.name + ".caption.txt")
    side.write_text(" ".join(cap.split()) + "\n")
    return [*paths, side]
