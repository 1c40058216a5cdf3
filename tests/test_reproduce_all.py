"""`snakemake reproduce-all`, the user's spelling: the file target, its summary and
the default profile that lets it run without flags (issue #19)."""

from __future__ import annotations

import datetime as dt
import os
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from test_workflow import ROOT, snakemake

from hafo_id.report.build import plain_text, validation_verdict
from hafo_id.report.summary import summary_text, write_summary

SUMMARY_RULE = "reproduce_all_summary"

_JOB = re.compile(r"^(?:local)?rule (\w+):$")


def planned_jobs(dry_run_output: str) -> Counter:
    """The jobs a dry run plans, as (rule, output, wildcards); job ids and reasons left out."""
    jobs: Counter = Counter()
    rule = None
    fields: dict[str, str] = {}
    for line in [*dry_run_output.splitlines(), ""]:
        m = _JOB.match(line)
        if m or (rule is not None and not line.startswith("    ")):
            if rule is not None:
                jobs[(rule, fields.get("output", ""), fields.get("wildcards", ""))] += 1
            rule, fields = (m.group(1), {}) if m else (None, {})
            continue
        if rule is not None:
            key, _, value = line.strip().partition(": ")
            fields[key] = value
    return jobs


@pytest.mark.workflow
def test_both_spellings_plan_the_same_jobs_plus_the_summary(raw_examples, tmp_path):
    hyphen = snakemake(tmp_path, "--dry-run", "reproduce-all")
    rule = snakemake(tmp_path, "--dry-run", "reproduce_all")
    a, b = planned_jobs(hyphen.stdout), planned_jobs(rule.stdout)
    summary = [j for j in a if j[0] == SUMMARY_RULE]
    assert summary == [(SUMMARY_RULE, "reproduce-all", "")] and a[summary[0]] == 1
    assert not any(j[0] == SUMMARY_RULE for j in b)
    # the aggregate rule has no output, so a file target cannot pull it in; it runs nothing
    assert [j for j in b if j[0] == "reproduce_all"] == [("reproduce_all", "", "")]
    a.pop(summary[0])
    b.pop(("reproduce_all", "", ""))
    assert a == b
    # the examples hold one dataset of each kind: every stage is planned, not a trivial DAG
    rules = {j[0] for j in a}
    assert {"ingest", "identify_leakage", "diagnose", "report_validation", "report_dataset"} <= rules
    assert sum(a.values()) >= 15


@pytest.mark.workflow
@pytest.mark.slow
def test_default_profile_gives_the_cores(raw_examples, tmp_path):
    """No --cores: Snakemake 9 refuses a local run without one unless a profile sets it."""
    cmd = [sys.executable, "-m", "snakemake", "ingest_all", "--config",
           f"raw_dir={tmp_path / 'raw'}", f"processed_dir={tmp_path / 'p'}", f"reports_dir={tmp_path / 'r'}"]
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, env=env)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    assert "workflow specific profile profiles/default" in out
    assert (tmp_path / "p" / "lift-example" / "ingest.json").is_file()
    # and without the profile the same command is refused, so the profile is what made it run
    refused = subprocess.run([*cmd, "--workflow-profile", "none", "--forcerun", "ingest"],
                             capture_output=True, text=True, cwd=ROOT, env=env)
    assert refused.returncode != 0
    assert "cores have to be specified" in refused.stdout + refused.stderr


# ---------------------------------------------------------------- the summary itself
@pytest.fixture(scope="module")
def results(tmp_path_factory):
    from test_report import populate

    root = tmp_path_factory.mktemp("summary")
    processed, reports = populate(root)
    return root, processed, reports


def _kwargs(root: Path, processed: Path, reports: Path, config: dict) -> dict:
    ids = ("dyno-example", "gait-example", "lift-example", "pump-example")
    return {
        "ingest_files": [processed / ds / "ingest.json" for ds in ids],
        "reports": [reports / "validation-report.pdf"] + [reports / "datasets" / f"{ds}.pdf" for ds in ids],
        "raw_dir": root / "raw",
        "logs_dir": processed / "logs",
        "config": config,
    }


def test_summary_says_when_what_verdict_and_where(results, tmp_path, capsys):
    from test_report import CONFIG

    root, processed, reports = results
    out = tmp_path / "reproduce-all"
    text = write_summary(out, **_kwargs(root, processed, reports, CONFIG))
    assert out.read_text() == text
    assert capsys.readouterr().out == text
    assert not list(tmp_path.glob(".reproduce-all.*"))  # the atomic write left no temporary
    first = text.splitlines()[0]
    when = dt.datetime.fromisoformat(first.split("finished ")[1])
    assert abs((dt.datetime.now().astimezone() - when).total_seconds()) < 60
    assert "Datasets (4, " in text
    assert re.search(r"lift-example\s+lift_test, \d+ runs?", text)
    assert re.search(r"gait-example\s+gait, \d+ runs?", text)
    # the verdict line is the validation report's sentence: 3 thresholds, the fixture's
    # final model within all three on its held-out runs
    verdict = "Final model on the held-out (validation) runs: 3 of 3 mean metrics within their thresholds."
    assert plain_text(validation_verdict(reports, CONFIG)) == verdict
    assert f"  {verdict}\n" in text
    assert str(reports / "validation-report.pdf") in text
    assert str(reports / "datasets" / "lift-example.pdf") in text
    assert str(processed / "logs") in text


def test_summary_verdict_follows_the_thresholds_and_missing_metrics(results, tmp_path):
    root, processed, reports = results
    strict = {"report": {"thresholds": {"velocity_nrmse": 0.01, "pressure_nrmse": 0.2}}}
    text = summary_text(**_kwargs(root, processed, reports, strict))
    assert "held-out (validation) runs: 1 of 2 mean metrics within their thresholds." in text
    none = summary_text(**_kwargs(root, processed, reports, {"report": {}}))
    assert "No threshold is set in the configuration (report.thresholds)" in none
    # a reports directory without validation metrics: the report's not-run line
    empty = tmp_path / "r"
    (empty / "tables").mkdir(parents=True)
    kw = _kwargs(root, processed, empty, strict)
    assert "The transient validation has not run" in summary_text(**kw)
    kw["reports"] = []
    assert "no validation report was built" in summary_text(**kw)


@pytest.mark.slow
def test_summary_verdict_is_the_one_in_the_pdf(results):
    pypdf = pytest.importorskip("pypdf")
    pytest.importorskip("typst")
    from test_report import CONFIG

    from hafo_id.report.build import build_validation_report

    _root, processed, reports = results
    pdf = build_validation_report(processed, reports, CONFIG, reports / "validation-report.pdf")
    flat = re.sub(r"\s+", "", "".join(p.extract_text() for p in pypdf.PdfReader(pdf).pages))
    verdict = plain_text(validation_verdict(reports, CONFIG))
    assert re.sub(r"\s+", "", verdict) in flat
