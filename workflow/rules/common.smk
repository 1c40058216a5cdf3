# Helpers shared by the rules: dataset discovery and input functions.
# Datasets are discovered, not listed: every folder of raw_dir with a dataset.yaml.
from pathlib import Path

from hafo_id.pipeline import Discovery

RAW = Path(config["raw_dir"])
PROCESSED = Path(config["processed_dir"])
REPORTS = Path(config["reports_dir"])
LOGS = PROCESSED / "logs"

DISCOVERY = Discovery(RAW)
DATASETS = DISCOVERY.ids


wildcard_constraints:
    dataset=DISCOVERY.wildcard_pattern(),


def ingest_inputs(wildcards):
    """The raw files an ingestion job reads (its dataset's files, and for a lift
    test the metadata of the datasets its characterization may refer to)."""
    return DISCOVERY.ingest_inputs(wildcards.dataset)


def raw_dataset_dir(wildcards):
    """The raw folder of a dataset."""
    return str(RAW / wildcards.dataset)


def ingest_outputs(wildcards):
    """The ingested form of every dataset found in raw_dir."""
    return [PROCESSED / ds / "ingest.json" for ds in DATASETS]


def all_outputs(wildcards):
    """Everything reproduce_all builds from the datasets found in raw_dir."""
    return (
        ingest_outputs(wildcards)
        + identification_outputs()
        + report_outputs()
        + design_outputs_if_available(wildcards)
        + lift_figure_outputs(wildcards)
    )


# ----------------------------------------------------------------- identification
COMPONENT_KIND = {"motor": "dynamometer", "pump": "pump_stand"}


def stage_config(wildcards):
    """The configuration a component stage records in its provenance."""
    return {"stage": wildcards.stage, "max_file_mb": config["max_file_mb"]}


def leakage_config(wildcards):
    return dict(config["leakage"])


def component_docs(wildcards):
    """Per-dataset documents of a component stage (every dataset of its kind)."""
    kind = COMPONENT_KIND[wildcards.stage]
    return [
        PROCESSED / "identified" / wildcards.stage / f"{ds}.json"
        for ds in DISCOVERY.of_kind(kind)
    ]


def component_points(wildcards):
    kind = COMPONENT_KIND[wildcards.stage]
    return [
        PROCESSED / "identified" / wildcards.stage / f"{ds}_points.csv"
        for ds in DISCOVERY.of_kind(kind)
    ]


def primary_dataset(wildcards):
    """The component dataset the primary lift test (config primary_lift_test) was
    characterised with; else that of the first lift test that names one."""
    lifts = DISCOVERY.of_kind("lift_test")
    primary = primary_lift_dataset(wildcards)
    for lift in ([primary] if primary else []) + lifts:
        ref = DISCOVERY.characterization(lift).get(wildcards.stage)
        if ref:
            return ref
    return ""


def characterizing_pump_doc(wildcards):
    """The identified pump of the pump-stand dataset that characterised a lift test."""
    ref = DISCOVERY.characterization(wildcards.dataset).get("pump")
    if not ref:
        raise ValueError(
            f"lift test {wildcards.dataset}: no pump_stand dataset characterises it "
            "(name one under characterization.pump in its dataset.yaml)"
        )
    return PROCESSED / "identified" / "pump" / f"{ref}.json"


def characterizing_motor_doc(wildcards):
    """The identified motor of the dynamometer dataset that characterised a lift test."""
    ref = DISCOVERY.characterization(wildcards.dataset).get("motor")
    if not ref:
        raise ValueError(
            f"lift test {wildcards.dataset}: no dynamometer dataset characterises it "
            "(name one under characterization.motor in its dataset.yaml)"
        )
    return PROCESSED / "identified" / "motor" / f"{ref}.json"


def diagnosis_config(wildcards):
    return {
        **dict(config["diagnosis"]),
        "velocity_window_s": config["ingest"]["velocity_window_s"],
    }


def transient_docs(wildcards):
    return [
        PROCESSED / "identified" / "transient" / f"{ds}.json"
        for ds in DISCOVERY.of_kind("lift_test")
    ]


def diagnosis_docs(wildcards):
    return [
        REPORTS / "diagnosis" / f"{ds}.json" for ds in DISCOVERY.of_kind("lift_test")
    ]


def transient_metric_tables(wildcards):
    return [
        PROCESSED / "identified" / "transient" / f"{ds}_metrics.csv"
        for ds in DISCOVERY.of_kind("lift_test")
    ]


def leakage_docs(wildcards):
    return [
        PROCESSED / "identified" / "leakage" / f"{ds}.json"
        for ds in DISCOVERY.of_kind("lift_test")
    ]


def leakage_run_tables(wildcards):
    return [
        PROCESSED / "identified" / "leakage" / f"{ds}_areas.csv"
        for ds in DISCOVERY.of_kind("lift_test")
    ]


def primary_lift_dataset(wildcards):
    """The lift test whose results become diagnosis.json, identified/transient.json and
    identified/leakage.json: config primary_lift_test, else the first one found."""
    lifts = DISCOVERY.of_kind("lift_test")
    wanted = config.get("primary_lift_test") or ""
    if wanted and wanted not in lifts:
        raise ValueError(
            f"primary_lift_test = {wanted!r} is not a lift-test dataset in raw_dir {RAW} "
            f"(lift tests found: {', '.join(lifts) or 'none'}); name one of them or leave "
            "the key empty for the first one"
        )
    return wanted or (lifts[0] if lifts else "")


def identification_outputs():
    """The identification results that exist for the datasets found."""
    out = []
    figures = {
        "pump": ["torque_pressure", "flow_speed", "efficiency_power"],
        "motor": ["torque_speed", "efficiency"],
    }
    for stage, kind in COMPONENT_KIND.items():
        if DISCOVERY.of_kind(kind):
            out += [
                PROCESSED / "identified" / f"{stage}.json",
                REPORTS / "tables" / f"{stage}_points.csv",
            ] + [REPORTS / "figures" / f"fig_{stage}_{f}.png" for f in figures[stage]]
    if DISCOVERY.of_kind("lift_test") and DISCOVERY.of_kind("pump_stand"):
        out += [
            PROCESSED / "identified" / "leakage.json",
            REPORTS / "tables" / "leakage_areas.csv",
            REPORTS / "tables" / "leakage_areas_by_speed.csv",
        ] + leakage_docs(None)
        if DISCOVERY.of_kind("dynamometer"):
            out += (
                [
                    PROCESSED / "identified" / "transient.json",
                    REPORTS / "diagnosis.json",
                    REPORTS / "tables" / "validation_metrics.csv",
                ]
                + transient_docs(None)
                + diagnosis_docs(None)
            )
    return out


# ----------------------------------------------------------------- reports
#: results files a dataset's report reads, by dataset kind (results contract).
REPORT_RESULTS = {
    "dynamometer": [
        PROCESSED / "identified" / "motor.json",
        REPORTS / "tables" / "motor_points.csv",
    ],
    "pump_stand": [
        PROCESSED / "identified" / "pump.json",
        REPORTS / "tables" / "pump_points.csv",
    ],
    "lift_test": [
        PROCESSED / "identified" / "leakage" / "{dataset}.json",
        PROCESSED / "identified" / "transient" / "{dataset}.json",
        REPORTS / "diagnosis" / "{dataset}.json",
        PROCESSED / "identified" / "leakage.json",
        REPORTS / "tables" / "leakage_areas.csv",
        REPORTS / "tables" / "leakage_areas_by_speed.csv",
        PROCESSED / "identified" / "transient.json",
        REPORTS / "tables" / "validation_metrics.csv",
        REPORTS / "diagnosis.json",
    ],
    "gait": [],
}


def _report_files(wildcards, candidates):
    """The candidates that exist or that reproduce_all builds in this run."""
    planned = {str(p) for p in all_outputs(wildcards)}
    return [str(p) for p in candidates if Path(p).exists() or str(p) in planned]


def report_inputs(wildcards):
    """What a dataset's report reads: its ingest.json and overview figure, and the
    stage results of its kind that exist or will be produced."""
    kind = DISCOVERY.kinds.get(wildcards.dataset)
    files = [
        str(PROCESSED / wildcards.dataset / "ingest.json"),
        str(REPORTS / "figures" / f"data-{wildcards.dataset}.png"),
    ] + _report_files(
        wildcards,
        [
            str(p).replace("{dataset}", wildcards.dataset)
            for p in REPORT_RESULTS.get(kind, [])
        ],
    )
    if kind == "lift_test":
        files += _report_files(wildcards, lift_figure_files(wildcards.dataset))
    return files


def validation_report_inputs(wildcards):
    """What the validation report reads: every dataset's ingest.json and overview
    figure, and every stage result that exists or will be produced."""
    files = []
    for ds in DATASETS:
        files += [
            str(PROCESSED / ds / "ingest.json"),
            str(REPORTS / "figures" / f"data-{ds}.png"),
        ]
    candidates = [
        str(p).replace("{dataset}", ds)
        for kind, paths in REPORT_RESULTS.items()
        for p in paths
        for ds in (DISCOVERY.of_kind(kind) if "{dataset}" in str(p) else [""])
    ]
    design = [str(p) for p in design_outputs_if_available(wildcards)]
    return (
        files
        + _report_files(wildcards, candidates + lift_figure_outputs())
        + design
        + benchmark_results_input()
    )


def benchmark_results_input():
    """The committed benchmark of the diagnosis (config benchmark_results) and its
    figure, when they exist: the validation report shows them, and reproduce_all
    never waits on the benchmark (docs/benchmark-diagnosis.md)."""
    path = Path(
        config.get("benchmark_results") or "benchmarks/results/diagnosis_mc.json"
    )
    figure = path.with_name(f"{path.stem}_confusion.png")
    return [str(p) for p in (path, figure) if p.is_file()]


def report_outputs():
    """The reports reproduce_all builds (for all_outputs in common.smk)."""
    if not DATASETS:
        return []
    return [REPORTS / "validation-report.pdf"] + [
        REPORTS / "datasets" / f"{ds}.pdf" for ds in DATASETS
    ]


# ----------------------------------------------------------------- design
from snakemake.utils import Paramspace

from hafo_id.design.explore import study_frame
from hafo_id.design.optimise import sweep_grid

DESIGN = config["design"]
DESIGN_GAIT = DESIGN["gait_dataset"]
DESIGN_FIGURES = REPORTS / "figures" / "design"
DESIGN_TABLES = REPORTS / "tables"
DESIGN_SWEEP = Paramspace(sweep_grid(DESIGN["sweep"]))
DESIGN_NUMBER = r"[0-9]+(\.[0-9]+)?"
DESIGN_EXPLORE = Paramspace(study_frame(DESIGN["explore"]))
THESIS_FIGURE_STEMS = [
    "fig3_2_piston",
    "fig3_3_pump",
    "fig3_4_motor",
    "fig3_5_battery",
    "fig3_6_motor_pump_displacement",
    "fig3_7_battery_motor",
]


def design_gait_ingest(wildcards):
    """ingest.json of the gait dataset the design rules use (config design.gait_dataset)."""
    if DESIGN_GAIT not in DISCOVERY.of_kind("gait"):
        raise ValueError(
            f"design.gait_dataset = {DESIGN_GAIT!r} is not a gait dataset in raw_dir "
            f"{RAW} (gait datasets found: {DISCOVERY.of_kind('gait') or 'none'})"
        )
    return str(PROCESSED / DESIGN_GAIT / "ingest.json")


def design_gait_dir(wildcards):
    """The processed folder of the design gait dataset."""
    return str(PROCESSED / DESIGN_GAIT)


def design_sweep_jsons(wildcards):
    """Every sweep point's result file (one job per Paramspace row)."""
    return [
        str(PROCESSED / "design" / "sweep" / f"{p}.json")
        for p in DESIGN_SWEEP.instance_patterns
    ]


def design_explore_jsons(wildcards):
    """Every exploration point's summary (one simulation job per Paramspace row)."""
    return [
        str(PROCESSED / "design" / "explore" / f"{p}.json")
        for p in DESIGN_EXPLORE.instance_patterns
    ]


def design_explore_traces(wildcards):
    """Every exploration point's time series, in the order of design_explore_jsons."""
    return [
        str(PROCESSED / "design" / "explore" / f"{p}.csv")
        for p in DESIGN_EXPLORE.instance_patterns
    ]


def design_all_outputs(wildcards):
    """What design_all builds; a clear error when the gait dataset is missing."""
    design_gait_ingest(wildcards)
    return [
        DESIGN_TABLES / "design_peak_requirements.csv",
        DESIGN_TABLES / "design_sweep.csv",
        DESIGN_TABLES / "design_pareto.csv",
        DESIGN_TABLES / "design_exploration.csv",
    ]


def design_outputs_if_available(wildcards):
    """design_all's outputs for reproduce_all, or nothing when raw_dir has no design gait."""
    if DESIGN_GAIT not in DISCOVERY.of_kind("gait"):
        return []
    return design_all_outputs(wildcards)
