"""Thin wrapper: write the summary file of a `snakemake reproduce-all` run
(the work is in hafo_id.report.summary); it is also printed and logged.

The reports directory is that of the job's input reports; the job logs are beside its own log.
"""

from pathlib import Path

from hafo_id.pipeline import run_logged
from hafo_id.report.summary import write_summary

smk = globals()["snakemake"]
run_logged(
    smk.log[0],
    write_summary,
    smk.output.summary,
    ingest_files=list(smk.input.ingest),
    reports=list(smk.input.reports),
    raw_dir=smk.params.raw_dir,
    logs_dir=Path(smk.log[0]).parent,
    config={"report": dict(smk.params.report)},
)
