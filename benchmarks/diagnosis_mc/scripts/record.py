"""Thin job: draw one scenario and record its plant (hafo_id.bench.scenarios)."""

from hafo_id.diagnose.benchmark_chain import record_scenario
from hafo_id.pipeline import run_logged

smk = globals()["snakemake"]
run_logged(smk.log[0], record_scenario, smk.params.scenario_id, smk.output.raw, smk.output.truth,
           smk.output.timing)
