"""Thin job: the advice check of one scenario, one thread (hafo_id.diagnose.benchmark_advice)."""

import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported: two jobs share two cores
smk = globals()["snakemake"]

from hafo_id.diagnose.benchmark_advice import check_scenario  # noqa: E402
from hafo_id.pipeline import run_logged  # noqa: E402

run_logged(smk.log[0], check_scenario, smk.params.scenario_id, smk.input.chain, smk.output.result,
           dict(smk.params.settings), n_jobs=1)
