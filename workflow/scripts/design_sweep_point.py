"""Thin wrapper: one design sweep point (hafo_id.design.jobs.run_sweep_point)."""

from hafo_id.design.jobs import run_sweep_point
from hafo_id.pipeline import run_logged

smk = globals()["snakemake"]
run_logged(
    smk.log[0],
    run_sweep_point,
    smk.params.gait_dir,
    dict(smk.params.point),
    dict(smk.params.settings),
    smk.output.point,
)
