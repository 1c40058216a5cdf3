# Validation and diagnosis figures of each lift-test dataset (thesis Figs 3.15-3.20
# and the closing-the-loop diagnosis), drawn from what rule diagnose_dataset wrote
# (traces, per-run metrics, diagnosis document) by hafo_id.report.figures_validation:
# nothing is re-simulated.  One job per commanded speed (velocity and pressure)
# and one for the diagnosis figures; the speeds come from the dataset's runs
# (lift_figure_files in figures_common.smk).


rule figures_validation:
    input:
        traces=PROCESSED / "identified" / "transient" / "{dataset}_traces.parquet",
        metrics=PROCESSED / "identified" / "transient" / "{dataset}_metrics.csv",
        diagnosis=REPORTS / "diagnosis" / "{dataset}.json",
    output:
        velocity_pdf=REPORTS
        / "figures"
        / "validation-velocity-{dataset}-{speed}rpm.pdf",
        velocity_png=report(
            REPORTS / "figures" / "validation-velocity-{dataset}-{speed}rpm.png",
            caption="../report/figures/validation.rst",
            category="Validation",
            subcategory="{dataset}",
        ),
        velocity_caption=REPORTS
        / "figures"
        / "validation-velocity-{dataset}-{speed}rpm.caption.txt",
        pressure_pdf=REPORTS
        / "figures"
        / "validation-pressure-{dataset}-{speed}rpm.pdf",
        pressure_png=report(
            REPORTS / "figures" / "validation-pressure-{dataset}-{speed}rpm.png",
            caption="../report/figures/validation.rst",
            category="Validation",
            subcategory="{dataset}",
        ),
        pressure_caption=REPORTS
        / "figures"
        / "validation-pressure-{dataset}-{speed}rpm.caption.txt",
    log:
        LOGS / "figures" / "validation-{dataset}-{speed}rpm.log",
    wildcard_constraints:
        speed="[0-9]+",
    conda:
        "../envs/hafo-id.yaml"
    script:
        "../scripts/figures_validation.py"


rule figures_diagnosis:
    input:
        traces=PROCESSED / "identified" / "transient" / "{dataset}_traces.parquet",
        metrics=PROCESSED / "identified" / "transient" / "{dataset}_metrics.csv",
        diagnosis=REPORTS / "diagnosis" / "{dataset}.json",
    output:
        acf_pdf=REPORTS / "figures" / "diagnosis-acf-{dataset}.pdf",
        acf_png=report(
            REPORTS / "figures" / "diagnosis-acf-{dataset}.png",
            caption="../report/figures/diagnosis.rst",
            category="Diagnosis",
            subcategory="{dataset}",
        ),
        acf_caption=REPORTS / "figures" / "diagnosis-acf-{dataset}.caption.txt",
        features_pdf=REPORTS / "figures" / "diagnosis-features-{dataset}.pdf",
        features_png=report(
            REPORTS / "figures" / "diagnosis-features-{dataset}.png",
            caption="../report/figures/diagnosis.rst",
            category="Diagnosis",
            subcategory="{dataset}",
        ),
        features_caption=REPORTS
        / "figures"
        / "diagnosis-features-{dataset}.caption.txt",
        before_after_pdf=REPORTS / "figures" / "diagnosis-before-after-{dataset}.pdf",
        before_after_png=report(
            REPORTS / "figures" / "diagnosis-before-after-{dataset}.png",
            caption="../report/figures/diagnosis.rst",
            category="Diagnosis",
            subcategory="{dataset}",
        ),
        before_after_caption=REPORTS
        / "figures"
        / "diagnosis-before-after-{dataset}.caption.txt",
    log:
        LOGS / "figures" / "diagnosis-{dataset}.log",
    conda:
        "../envs/hafo-id.yaml"
    script:
        "../scripts/figures_validation.py"


rule figures_pump:
    input:
        doc=PROCESSED / "identified" / "pump.json",
        points=REPORTS / "tables" / "pump_points.csv",
    output:
        torque=report(
            REPORTS / "figures" / "fig_pump_torque_pressure.png",
            caption="../report/figures/components.rst",
            category="Components",
            subcategory="Pump",
        ),
        flow=report(
            REPORTS / "figures" / "fig_pump_flow_speed.png",
            caption="../report/figures/components.rst",
            category="Components",
            subcategory="Pump",
        ),
        efficiency=report(
            REPORTS / "figures" / "fig_pump_efficiency_power.png",
            caption="../report/figures/components.rst",
            category="Components",
            subcategory="Pump",
        ),
    log:
        LOGS / "figures" / "pump.log",
    conda:
        "../envs/hafo-id.yaml"
    params:
        stage="pump",
    script:
        "../scripts/figures_components.py"


rule figures_motor:
    input:
        doc=PROCESSED / "identified" / "motor.json",
        points=REPORTS / "tables" / "motor_points.csv",
    output:
        torque=report(
            REPORTS / "figures" / "fig_motor_torque_speed.png",
            caption="../report/figures/components.rst",
            category="Components",
            subcategory="Motor",
        ),
        efficiency=report(
            REPORTS / "figures" / "fig_motor_efficiency.png",
            caption="../report/figures/components.rst",
            category="Components",
            subcategory="Motor",
        ),
    log:
        LOGS / "figures" / "motor.log",
    conda:
        "../envs/hafo-id.yaml"
    params:
        stage="motor",
    script:
        "../scripts/figures_components.py"


rule figures_located:
    input:
        traces=PROCESSED / "identified" / "transient" / "{dataset}_traces.parquet",
        diagnosis=REPORTS / "diagnosis" / "{dataset}.json",
    output:
        pdf=REPORTS / "figures" / "diagnosis-located-{dataset}.pdf",
        png=report(
            REPORTS / "figures" / "diagnosis-located-{dataset}.png",
            caption="../report/figures/diagnosis.rst",
            category="Diagnosis",
            subcategory="{dataset}",
        ),
        caption=REPORTS / "figures" / "diagnosis-located-{dataset}.caption.txt",
    log:
        LOGS / "figures" / "diagnosis-located-{dataset}.log",
    conda:
        "../envs/hafo-id.yaml"
    script:
        "../scripts/figures_locate.py"
