"""Thin wrapper: the peak table (hafo_id.design.jobs.run_requirements) and Figs 3.2-3.7
drawn from its comparisons (hafo_id.report.figures_design.thesis_figures)."""

from hafo_id.design.jobs import run_requirements
from hafo_id.pipeline import run_logged
from hafo_id.report.figures_design import thesis_figures

smk = globals()["snakemake"]


def _job(gait_dir, peaks_csv, fig_dir):
    return thesis_figures(run_requirements(gait_dir, peaks_csv), fig_dir)


run_logged(smk.log[0], _job, smk.params.gait_dir, smk.output.peaks, smk.params.fig_dir)
