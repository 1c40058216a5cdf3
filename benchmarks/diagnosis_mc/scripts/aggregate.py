"""Thin job: score every scenario and draw the confusion figure (hafo_id.diagnose.benchmark)."""

from hafo_id.diagnose.benchmark_chain import aggregate
from hafo_id.pipeline import run_logged

smk = globals()["snakemake"]
run_logged(smk.log[0], aggregate, list(smk.input.truths), list(smk.input.records),
           list(smk.input.chains), smk.params.size, smk.params.plant_hash, smk.output.results,
           smk.output.png, smk.output.pdf, advice=list(smk.input.advice))
