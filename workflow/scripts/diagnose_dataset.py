"""Thin wrapper: transient fit and diagnosis of one lift-test dataset."""

from pathlib import Path

from hafo_id.diagnose.jobs import run_diagnosis_stage
from hafo_id.pipeline import run_logged

smk = globals()["snakemake"]
run_logged(
    smk.log[0],
    run_diagnosis_stage,
    Path(smk.input.ingest).parent,
    smk.input.pump,
    smk.input.motor,
    smk.input.leakage,
    smk.output.transient,
    smk.output.diagnosis,
    smk.output.metrics,
    {**dict(smk.params.config), "n_jobs": smk.threads},
    smk.output.traces,
)
