"""Thin job: the whole chain on one scenario, one thread (hafo_id.diagnose.benchmark_chain)."""

import os
import tempfile

# before numba is imported: one thread per job, so two jobs share two cores
os.environ["NUMBA_NUM_THREADS"] = "1"
smk = globals()["snakemake"]
if smk.params.numba_cache == "fresh":  # measure compilation: an empty cache of this job's own
    os.environ["HAFO_ID_NUMBA_CACHE_ROOT"] = tempfile.mkdtemp(prefix="hafo-numba-")

from hafo_id.diagnose.benchmark_chain import run_chain  # noqa: E402
from hafo_id.pipeline import run_logged  # noqa: E402

run_logged(smk.log[0], run_chain, smk.input.raw, smk.params.work, smk.output.result,
           dict(smk.params.settings), n_jobs=1)
