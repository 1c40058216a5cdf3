"""The figure of the Monte-Carlo benchmark of the diagnosis: truth mechanism (rows)
against selected effect (columns), from ``diagnosis_mc.json`` only.

Each cell is the fraction of the row's completed scenarios in which the column's
effect was selected; the rows are the mechanisms with status ``truth`` (annotated
with their strict recall and its Wilson 95 % interval), the outside-registry
mechanisms, and the controls (scenarios with neither).  The last column counts the
scenarios in which nothing was selected.  The title gives the coverage of the 95 %
intervals and the false-claim rate.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hafo_id.report import style


def confusion(doc: dict) -> tuple[list[str], list[str], np.ndarray, np.ndarray]:
    """(row labels, column effects, fractions, row counts) of the confusion table."""
    from hafo_id.diagnose.candidates import candidate_parameters

    done = [e for e in doc["scenarios"] if e["completed"]]
    effects = list(candidate_parameters())
    effects += sorted({s for e in done for s in e["selected_effects"]} - set(effects))
    cols = effects + ["(none)"]
    truth = sorted({m for e in doc["scenarios"] for m in e["truth_mechanisms"]})
    outside = sorted({m for e in doc["scenarios"] for m in e["outside_registry"]})
    rows = ([("truth", m) for m in truth] + [("outside", m) for m in outside] + [("control", "")])
    frac = np.full((len(rows), len(cols)), np.nan)
    counts = np.zeros(len(rows), dtype=int)
    for i, (kind, m) in enumerate(rows):
        if kind == "truth":
            sc = [e for e in done if m in e["truth_mechanisms"]]
        elif kind == "outside":
            sc = [e for e in done if m in e["outside_registry"]]
        else:
            sc = [e for e in done if not e["truth_mechanisms"] and not e["outside_registry"]]
        counts[i] = len(sc)
        if not sc:
            continue
        for j, c in enumerate(cols):
            hit = ((lambda e: not e["selected_effects"]) if c == "(none)"
                   else (lambda e, c=c: c in e["selected_effects"]))
            frac[i, j] = sum(1 for e in sc if hit(e)) / len(sc)
    labels = []
    recall = doc["summary"]["recall"]
    for (kind, m), n in zip(rows, counts, strict=True):
        if kind == "truth":
            r = recall.get(m, {})
            ci = r.get("wilson95")
            txt = (f"{r['value']:.2f} [{ci[0]:.2f}, {ci[1]:.2f}]" if r.get("value") is not None and ci
                   else "n/a")
            labels.append(f"{m} (n={n}) recall {txt}")
        elif kind == "outside":
            labels.append(f"{m}, outside registry (n={n})")
        else:
            labels.append(f"controls (n={n})")
    return labels, cols, frac, counts


def confusion_figure(doc: dict, out_png: str | Path) -> list[Path]:
    """Draw the confusion figure; writes ``<stem>.png`` and ``<stem>.pdf``."""
    labels, cols, frac, _ = confusion(doc)
    fig, ax = style.figure(figsize=(2.4 + 0.62 * len(cols), 1.4 + 0.42 * len(labels)))
    ax.grid(False)
    im = ax.imshow(np.ma.masked_invalid(frac), vmin=0.0, vmax=1.0, cmap="Blues", aspect="auto")
    for i in range(frac.shape[0]):
        for j in range(frac.shape[1]):
            if np.isfinite(frac[i, j]) and frac[i, j] > 0:
                ax.text(j, i, f"{frac[i, j]:.2f}", ha="center", va="center", fontsize=7,
                        color="white" if frac[i, j] > 0.6 else "black")
    ax.set_xticks(range(len(cols)), [c.replace("_", " ") for c in cols], rotation=40, ha="right", fontsize=7)
    ax.set_yticks(range(len(labels)), [s.replace("_", " ") for s in labels], fontsize=7)
    ax.set_xlabel("selected effect")
    ax.set_ylabel("truth mechanism")
    s = doc["summary"]
    cov, fcr = s["coverage95"], s["false_claim_rate"]
    cov_txt = (f"{cov['value']:.2f} of {cov['n']} intervals (median width {cov['median_width_rel']:.2g}×truth)"
               if cov.get("value") is not None and cov.get("median_width_rel") is not None
               else "no interval scored")
    fcr_txt = f"{fcr['value']:.2f}" if fcr.get("value") is not None else "n/a"
    ax.set_title(f"Diagnosis benchmark ({doc['size']}, {s['completed']}/{s['n']} completed, plant "
                 f"{(doc.get('plant_hash') or '')[:12]})\ncoverage95 {cov_txt}; false-claim rate {fcr_txt}",
                 fontsize=8)
    fig.colorbar(im, ax=ax, fraction=0.03, pad=0.02, label="fraction of the row's scenarios")
    fig.tight_layout()
    return style.save(fig, Path(out_png).with_suffix(""))
