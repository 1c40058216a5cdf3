"""Thin wrapper: identify one motor or pump dataset (hafo_id.identify.jobs)."""

from pathlib import Path

from hafo_id.identify.jobs import run_component_stage
from hafo_id.pipeline import run_logged

smk = globals()["snakemake"]
run_logged(
    smk.log[0],
    run_component_stage,
    smk.wildcards.stage,
    Path(smk.input[0]).parent,
    smk.output.json,
    smk.output.points,
    dict(smk.params.config),
)
