"""The report's located missing term (issue #16): the words of what is missing and
where, the located terms' table, and the figure of the disturbance against time
with its fitted terms, from ``diagnosis.json`` ``unexplained.located`` and the
traces file (fixtures in the results contract's layout, as tests/test_report.py)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pandas as pd
import pytest
from test_report import CONFIG, DIAGNOSIS, pdf_text, populate, squash

from hafo_id.report.build import build_validation_report, fmt, fmt_text
from hafo_id.report.figures_locate import plot_located, save_located_figure

LOCATED = {
    "balance": "pressure_measurement", "unit": "Pa",
    "terms": [{"expression": "dp_rod/dt", "key": "dp_dt", "coefficient": -0.0213, "unit": "Pa/(Pa/s)",
               "interval95": [-0.0231, -0.0195], "p_value": 1e-12}],
    "explained_fraction": 0.62,
    "words": "Something is missing in the rod-pressure measurement: the reading lags the pressure by "
             "about 21.3 ms (coefficient -0.0213 Pa/(Pa/s)): a transducer or amplifier time constant.",
    "matches_registry_effect": [],
}


def _traces(n: int = 200) -> pd.DataFrame:
    t = np.linspace(0.0, 2.0, n)
    frames = []
    for run in ("s0800_l080", "s1400_l080"):
        d = -0.0213 * 3e6 * np.exp(-t / 0.1)
        frames.append(pd.DataFrame({"dataset": "lift-example", "run": run, "time_s": t,
                                    "disturbance": d, "disturbance_sd": np.full(n, 5e3),
                                    "disturbance_fitted": d * 0.98, "disturbance_balance": "pressure_measurement",
                                    "disturbance_unit": "Pa"}))
    return pd.concat(frames, ignore_index=True)


def test_the_figure_says_nothing_is_located_when_nothing_is():
    doc = {"dataset": "lift-example", "unexplained": {"remaining": False, "located": []}}
    fig, cap = plot_located(_traces(), doc)
    assert "nothing is located" in cap
    doc_old = {"dataset": "lift-example", "unexplained": {"remaining": True}}
    _, cap = plot_located(pd.DataFrame({"run": ["a"], "time_s": [0.0]}), doc_old)
    assert "records no located term" in cap


def test_the_words_say_why_a_significant_disturbance_below_the_bar_is_not_located():
    """Disturbances significant against the noise whose terms explain less than the bar
    on held-out runs: the figure and the report's paragraph say nothing is located and
    name them, with the bar."""
    from hafo_id.report.sections_diagnosis import _located_paragraphs

    below = [{**LOCATED, "balance": "rod_flow", "material": False, "explained_fraction_held_out": 0.07}]
    un = {"remaining": True, "located": [], "below_bar": below, "material_share": 0.19}
    _, cap = plot_located(_traces(), {"dataset": "lift-example", "unexplained": un})
    assert "no located term explains enough of the residual on held-out runs: nothing is located" in cap
    words = "".join(x if isinstance(x, str) else json.dumps(x) for x in _located_paragraphs(un)[0])
    assert "nothing is located" in words and "rod_flow" in words and "19 %" in words


@pytest.mark.slow
def test_the_report_says_what_is_missing_and_where(tmp_path):
    processed, reports = populate(tmp_path)
    diag = copy.deepcopy(DIAGNOSIS)
    diag["dataset"] = "lift-example"
    diag["unexplained"]["located"] = [LOCATED]
    (reports / "diagnosis.json").write_text(json.dumps(diag))
    traces = tmp_path / "traces.parquet"
    _traces().to_parquet(traces)
    written = save_located_figure(traces, reports / "diagnosis.json", reports / "figures")
    assert {p.suffix for p in written} == {".pdf", ".png", ".txt"}
    pdf = build_validation_report(processed, reports, CONFIG, reports / "validation-report.pdf")
    text = squash(pdf_text(pdf))
    assert squash("the reading lags the pressure by about 21.3 ms") in text
    assert "pressure_measurement" in text
    assert fmt_text(fmt(-0.0213)) in text and fmt_text(fmt(-0.0231)) in text  # the table
    assert squash("Located missing term of lift-example") in text  # the figure's caption
