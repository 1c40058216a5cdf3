# The user's command, `snakemake reproduce-all`: a file target (a rule name cannot
# hold a hyphen) written by a last step after everything reproduce_all builds.  The
# file `reproduce-all` in the working directory says when the run finished, the
# datasets, the verdict line of the validation report and where the reports are
# (hafo_id.report.summary).


rule reproduce_all_summary:
    input:
        outputs=all_outputs,
        ingest=ingest_outputs,
        reports=report_outputs(),
    output:
        summary="reproduce-all",
    log:
        LOGS / "reproduce-all.log",
    localrule: True
    conda:
        "../envs/hafo-id.yaml"
    params:
        raw_dir=str(RAW),
        report=config["report"],
    script:
        "../scripts/reproduce_all_summary.py"
