"""Thin wrapper: leakage orifice areas of one lift-test dataset (hafo_id.identify.jobs)."""

from pathlib import Path

from hafo_id.identify.jobs import run_leakage_stage
from hafo_id.pipeline import run_logged

smk = globals()["snakemake"]
run_logged(
    smk.log[0],
    run_leakage_stage,
    Path(smk.input.ingest).parent,
    smk.input.pump,
    smk.output.json,
    smk.output.runs,
    smk.output.by_speed,
    dict(smk.params.config),
)
