"""Thin wrapper: ingest one dataset (the science is in hafo_id.io.ingest)."""

from pathlib import Path

from hafo_id.io.ingest import ingest
from hafo_id.pipeline import run_logged

smk = globals()["snakemake"]
run_logged(
    smk.log[0],
    ingest,
    smk.params.dataset_dir,
    Path(smk.output.json).parent,
    smk.params.max_file_mb,
    dict(smk.params.settings),
)
