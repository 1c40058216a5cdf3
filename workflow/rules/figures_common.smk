# Helpers of workflow/rules/figures.smk (validation and diagnosis figures of the
# lift tests); kept apart from the rules for snakemake --lint, to move to common.smk.
from hafo_id.io.dataset import metadata_to_si
from hafo_id.io.units import RPM_RAD_S

#: the per-dataset diagnosis figures (diagnosis-<figure>-<dataset>.*).
DIAGNOSIS_FIGURES = ["acf", "features", "before-after"]
#: the quantities of the per-speed validation figures (Figs 3.15-3.20).
VALIDATION_QUANTITIES = ["velocity", "pressure"]
#: what every figure is written as (PDF, PNG and the caption sidecar).
FIGURE_SUFFIXES = [".pdf", ".png", ".caption.txt"]


def lift_speeds(dataset):
    """The commanded speeds (rpm, integers) of a lift test's runs in its dataset.yaml."""
    speeds = set()
    for run in DISCOVERY.metadata(dataset).get("runs") or []:
        if not isinstance(run, dict):
            continue
        si = metadata_to_si(run)
        if "speed_command_rad_s" in si:
            speeds.add(int(round(float(si["speed_command_rad_s"]) / RPM_RAD_S)))
    return sorted(speeds)


def diagnosable_lift_datasets():
    """Lift tests with the pump and motor datasets the diagnosis stage needs."""
    return [
        ds
        for ds in DISCOVERY.of_kind("lift_test")
        if {"pump", "motor"} <= set(DISCOVERY.characterization(ds))
    ]


def lift_figure_files(dataset):
    """Every figure file (PDF, PNG, caption) rules figures_validation and
    figures_diagnosis write for one lift-test dataset."""
    stems = [
        f"validation-{q}-{dataset}-{s}rpm"
        for q in VALIDATION_QUANTITIES
        for s in lift_speeds(dataset)
    ] + [f"diagnosis-{f}-{dataset}" for f in DIAGNOSIS_FIGURES]
    stems.append(f"diagnosis-located-{dataset}")  # rule figures_located (issue #16)
    return [
        str(REPORTS / "figures" / f"{stem}{suf}")
        for stem in stems
        for suf in FIGURE_SUFFIXES
    ]


def lift_figure_outputs(wildcards=None):
    """The validation and diagnosis figures of every lift test that can be diagnosed
    (for all_outputs and the reports' inputs)."""
    return [f for ds in diagnosable_lift_datasets() for f in lift_figure_files(ds)]
