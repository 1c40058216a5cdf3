"""Thin wrapper: combine per-dataset motor or pump results (hafo_id.identify.jobs)."""

from hafo_id.identify.jobs import combine
from hafo_id.pipeline import run_logged

smk = globals()["snakemake"]
run_logged(
    smk.log[0],
    combine,
    smk.wildcards.stage,
    list(smk.input.docs),
    smk.params.primary or None,
    smk.output.json,
    {smk.output.points: list(smk.input.points)},
)
