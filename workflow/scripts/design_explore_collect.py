"""Thin wrapper: the exploration table (hafo_id.design.jobs.run_explore_collect) and the
Figs 3.21-3.26 panel (hafo_id.report.figures_design.exploration_figure)."""

from hafo_id.design.jobs import run_explore_collect
from hafo_id.pipeline import run_logged
from hafo_id.report.figures_design import exploration_figure, save_figure

smk = globals()["snakemake"]


def _job(points, traces, table_csv, fig_stem):
    table, by_point = run_explore_collect(points, traces, table_csv)
    save_figure(exploration_figure(table, by_point), fig_stem)
    return table


run_logged(
    smk.log[0], _job, list(smk.input.points), list(smk.input.traces),
    smk.output.table, smk.params.fig_stem,
)
