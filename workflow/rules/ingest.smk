# Ingestion: one job per dataset; validates against the raw-data contract,
# converts to SI and writes <processed_dir>/<id>/ingest.json and runs/<run>.parquet
# (a directory: the runs are those the dataset has).


rule ingest:
    input:
        ingest_inputs,
    output:
        json=PROCESSED / "{dataset}" / "ingest.json",
        runs=directory(PROCESSED / "{dataset}" / "runs"),
    log:
        LOGS / "ingest" / "{dataset}.log",
    conda:
        "../envs/hafo-id.yaml"
    params:
        dataset_dir=raw_dataset_dir,
        max_file_mb=config["max_file_mb"],
        settings=config["ingest"],
    script:
        "../scripts/ingest.py"
