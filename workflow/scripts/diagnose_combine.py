"""Thin wrapper: the primary lift dataset's transient and diagnosis documents."""

from hafo_id.diagnose.jobs import combine_diagnosis
from hafo_id.pipeline import run_logged

smk = globals()["snakemake"]
run_logged(
    smk.log[0],
    combine_diagnosis,
    list(smk.input.transient),
    list(smk.input.diagnosis),
    list(smk.input.metrics),
    smk.params.primary or None,
    smk.output.transient,
    smk.output.diagnosis,
    smk.output.metrics,
)
