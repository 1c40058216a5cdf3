"""Thin wrapper: Pareto front and thesis-constrained optima (hafo_id.design.jobs.run_pareto)
and their figure (hafo_id.report.figures_design.pareto_figure)."""

from hafo_id.design.jobs import run_pareto
from hafo_id.pipeline import run_logged
from hafo_id.report.figures_design import pareto_figure, save_figure

smk = globals()["snakemake"]


def _job(gait_dir, sweep_csv, settings, front_csv, summary_json, fig_stem):
    r = run_pareto(gait_dir, sweep_csv, settings, front_csv, summary_json)
    fig = pareto_figure(r["sample"], r["sweep"], r["front"], r["optima"], r["prototype"])
    save_figure(fig, fig_stem)
    return r["summary"]


run_logged(
    smk.log[0],
    _job,
    smk.params.gait_dir,
    smk.input.sweep,
    dict(smk.params.settings),
    smk.output.front,
    smk.output.summary,
    smk.params.fig_stem,
)
