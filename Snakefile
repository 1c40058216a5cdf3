# hafo-id: identification and validation of the HAFO hydraulic power transmission.
# This file is a table of contents; the rules are in workflow/rules/, the science
# in src/hafo_id/.  Default target: reproduce_all; `snakemake reproduce-all` also
# writes the summary file reproduce-all (workflow/rules/summary.smk).
from snakemake.utils import min_version, validate

min_version("9.0")


configfile: "config/config.yaml"


report: "workflow/report/reports/workflow.rst"


validate(config, "workflow/schemas/config.schema.yaml")


include: "workflow/rules/common.smk"
include: "workflow/rules/figures_common.smk"


rule reproduce_all:
    default_target: True
    input:
        all_outputs,


rule ingest_all:
    input:
        ingest_outputs,


include: "workflow/rules/ingest.smk"
include: "workflow/rules/identify.smk"
include: "workflow/rules/diagnose.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/design.smk"
include: "workflow/rules/summary.smk"
