"""Thin wrapper: the located-missing-term figure of a lift-test dataset
(hafo_id.report.figures_locate, issue #16), from the diagnosis stage's files."""

import logging
from pathlib import Path

from hafo_id.pipeline import run_logged
from hafo_id.report.figures_locate import save_located_figure

logging.getLogger("fontTools").setLevel(logging.WARNING)

smk = globals()["snakemake"]
run_logged(
    smk.log[0],
    save_located_figure,
    smk.input.traces,
    smk.input.diagnosis,
    Path(smk.output[0]).parent,
)
