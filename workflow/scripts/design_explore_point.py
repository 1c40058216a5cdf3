"""Thin wrapper: one model-exploration simulation (hafo_id.design.jobs.run_explore_point)."""

from hafo_id.design.jobs import run_explore_point
from hafo_id.pipeline import run_logged

smk = globals()["snakemake"]
point = dict(smk.params.point)
run_logged(
    smk.log[0], run_explore_point, point["study"], float(point["value"]),
    smk.output.point, smk.output.trace,
)
