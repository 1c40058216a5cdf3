"""Thin wrapper: combine per-dataset leakage results (hafo_id.identify.jobs)."""

from hafo_id.identify.jobs import combine_leakage
from hafo_id.pipeline import run_logged

smk = globals()["snakemake"]
run_logged(
    smk.log[0],
    combine_leakage,
    list(smk.input.docs),
    list(smk.input.runs),
    smk.params.primary or None,
    smk.output.json,
    smk.output.runs,
    smk.output.by_speed,
)
