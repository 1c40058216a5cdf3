"""Thin wrapper: collect the sweep points (hafo_id.design.jobs.run_sweep_collect)."""

from hafo_id.design.jobs import run_sweep_collect
from hafo_id.pipeline import run_logged

smk = globals()["snakemake"]
run_logged(smk.log[0], run_sweep_collect, list(smk.input.points), smk.output.table)
