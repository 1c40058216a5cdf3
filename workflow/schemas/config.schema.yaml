$schema: "https://json-schema.org/draft/2020-12/schema"
description: Configuration of the hafo-id workflow (config/config.yaml).
type: object
properties:
  raw_dir:
    type: string
    default: data/raw
    description: >-
      Directory of raw datasets, one folder per dataset holding a dataset.yaml
      (the raw-data contract, docs/raw-data-format.md). Read-only to the pipeline.
  processed_dir:
    type: string
    default: data/processed
    description: Where ingested runs (parquet), ingest.json and identified parameters go.
  reports_dir:
    type: string
    default: reports
    description: Where tables, figures, diagnosis.json and the PDF reports go.
  primary_lift_test:
    type: string
    default: ""
    description: >-
      Id of the lift-test dataset whose results are the prototype's: reports/diagnosis.json
      (its "dataset" key names it), identified/transient.json and the parameters of
      identified/leakage.json, and whose characterization picks the primary motor and
      pump datasets. Empty: the first lift test in raw_dir by name. Every lift test still
      gets its own reports/diagnosis/<id>.json and identified/<stage>/<id>.json.
  max_file_mb:
    type: number
    exclusiveMinimum: 0
    default: 64
    description: >-
      Raw CSV files larger than this (MiB) are refused with a message instead of
      being read; a test record is a few MiB at most.
  benchmark_results:
    type: string
    default: benchmarks/results/diagnosis_mc.json
    description: >-
      The committed results file of the Monte-Carlo benchmark of the diagnosis
      (docs/benchmark-diagnosis.md). The validation report shows it (date, plant
      hash, recall, false claims, coverage, figure) and declares it as an input
      when it exists; when it is absent the report says the benchmark has not
      been run. reproduce_all never runs the benchmark.
  ingest:
    type: object
    default: {}
    description: Settings of the ingestion stage.
    properties:
      velocity_window_s:
        type: number
        exclusiveMinimum: 0
        default: 0.25
        description: >-
          Window of the Savitzky-Golay differentiator that turns lift-test piston
          position into velocity (s).
    additionalProperties: false
  leakage:
    type: object
    default: {}
    description: Settings of the cylinder-leakage stage (Table 2.4).
    properties:
      discharge_coefficient:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.7
        description: Orifice discharge coefficient C_d of eq. 2.24 (the thesis uses 0.7).
      calibration_uncertainty_rel:
        type: number
        minimum: 0
        default: 0.005
        description: >-
          Relative 1-sigma gain uncertainty of the potentiometer and pressure-transducer
          calibrations; it is common to every run of a dataset and enters the
          standard errors of the orifice areas.
    additionalProperties: false
  diagnosis:
    type: object
    default: {}
    description: >-
      Transient validation and closing the loop (docs/closing-the-loop.md): the
      held-out split, the bar an effect must pass to be added, forced choices.
    properties:
      split:
        type: string
        enum: [load+speed, load, speed]
        default: load+speed
        description: >-
          Cross-validation folds that choose the effects: leave-one-load-out and
          leave-one-speed-out (load+speed), or one family; a test run near the
          centre of the (load, speed) grid takes part in no choice and gives the
          reported error before and after.
      speed_input:
        type: boolean
        default: true
        description: >-
          Where every run of a lift test records the motor speed, drive the hydraulic
          model by that speed (smoothed) and identify the drive on its own against it;
          false: the drive's model follows the command as in the thesis.
      fold_max_nfev:
        type: integer
        minimum: 0
        default: 0
        description: >-
          Fold refits: 0 = one Gauss-Newton step from the fit on all selection runs;
          n > 0 = a warm-started least-squares refit with n residual evaluations.
      fold_gn_steps:
        type: integer
        minimum: 1
        default: 1
        description: >-
          With fold_max_nfev 0: Gauss-Newton steps of each fold's refit from the fit on
          all selection runs, every step with that fit's Jacobian (a chord iteration:
          one simulation of the fold's runs per step); 1 = the single step.
      min_improvement:
        type: number
        minimum: 0
        maximum: 1
        default: 0.10
        description: >-
          Smallest relative fall of the mean held-out NRMSE (velocity and pressure)
          for an effect to be added.
      min_improvement_to_keep:
        type: number
        minimum: 0
        maximum: 1
        default: 0.05
        description: >-
          The backward step's bar: an effect already selected is dropped when, added
          last, it would lower the held-out NRMSE by less than this. At most
          min_improvement (stepwise regression's F-to-remove below its F-to-enter).
      held_out_test:
        type: string
        enum: [bar, paired, paired_runs]
        default: paired
        description: >-
          The held-out criterion: bar (the held-out error falls by min_improvement,
          to stay by min_improvement_to_keep), paired (a one-sided paired t test
          over the folds' log held-out objectives at paired_alpha, to stay at
          paired_alpha_to_keep) or paired_runs (the same test over the selection
          runs' log held-out objectives, each the mean over the folds that held
          it out). ΔBIC <= max_delta_bic either way. Both paired p-values are
          recorded with every candidate (paired_p, paired_run_p).
      paired_alpha:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.01
        description: >-
          Level of the paired fold test for an effect to be added (held_out_test: paired).
      paired_alpha_to_keep:
        type: number
        exclusiveMinimum: 0
        maximum: 1
        default: 0.05
        description: >-
          Level of the paired fold test for an effect to stay (backward step); at
          least paired_alpha.
      max_delta_bic:
        type: number
        default: -10.0
        description: >-
          Largest BIC change (training runs, effective sample size) for an effect to
          be added; -10 is "very strong" evidence.
      max_effects:
        type: integer
        minimum: 0
        default: 3
        description: Most effects forward selection may add.
      drive_architecture:
        type: string
        enum: [choose, voltage, current]
        default: voltage
        description: >-
          The drive in the hydraulic fit when the recorded speed does not drive the
          pump: voltage (the thesis's PI commanding the motor voltage), current (a
          speed PI cascaded on a current loop, a servo amplifier's drive; the thesis
          states its gains without units) or choose (the baseline fitted with both,
          the cascade kept when its ΔBIC against the thesis's is at most
          max_delta_bic, and the drive's limit fitted with either). Recorded in
          diagnosis.json drive_architecture.
      force_in:
        type: array
        items: {type: string}
        default: []
        description: Effects added before the search, whatever the data say.
      force_out:
        type: array
        items: {type: string}
        default: []
        description: Effects never tried.
      max_nfev:
        type: integer
        minimum: 5
        default: 40
        description: Most residual evaluations per fit (each one simulates every training run).
    additionalProperties: false
  report:
    type: object
    default: {}
    description: Settings of the PDF reports.
    properties:
      thresholds:
        type: object
        default: {}
        description: >-
          Pass/fail limits for validation metrics (a run passes a metric when
          |value| <= threshold); a metric left out gets no verdict.
        additionalProperties: {type: number, exclusiveMinimum: 0}
        propertyNames:
          enum: [velocity_nrmse, pressure_nrmse, velocity_ss_error_rel, pressure_ss_error_rel, pressure_rise_time_error_s]
    additionalProperties: false
  design:
    type: object
    default: {}
    description: Settings of the design stage (inverse method, optimisation sweep, model exploration).
    additionalProperties: false
    properties:
      gait_dataset: {type: string, default: gait-falisse2019-s1, description: Id of the gait dataset in raw_dir the design rules use (must be of kind gait).}
      sweep:
        type: object
        description: Paramspace grid of the optimisation sweep (full factorial); one job per combination.
        default: {bore_in: [0.5, 0.75, 1.0625], displacement_cc_rev: [0.21, 0.4, 0.8], motor_speed_rpm: [6000, 10000], cracking_psi: [50, 125]}
        additionalProperties: false
        required: [bore_in, displacement_cc_rev, motor_speed_rpm, cracking_psi]
        properties:
          bore_in: {type: array, items: {type: number, exclusiveMinimum: 0}, minItems: 1, default: [0.5, 0.75, 1.0625], description: Cylinder bore diameters (in).}
          displacement_cc_rev: {type: array, items: {type: number, exclusiveMinimum: 0}, minItems: 1, default: [0.21, 0.4, 0.8], description: Pump displacements (cc/rev).}
          motor_speed_rpm: {type: array, items: {type: number, exclusiveMinimum: 0}, minItems: 1, default: [6000, 10000], description: Motor no-load speeds at the supply voltage (rpm); also the pump speed rating.}
          cracking_psi: {type: array, items: {type: number, exclusiveMinimum: 0}, minItems: 1, default: [50, 125], description: Cap-side check-valve cracking pressures (psi).}
      moment_arm_cm:
        type: object
        default: {min: 2, max: 16, n: 57}
        description: Moment-arm grid evaluated in every sweep job (cm, linear).
        properties: {min: {type: number, exclusiveMinimum: 0, default: 2, description: Smallest arm (cm).}, max: {type: number, exclusiveMinimum: 0, default: 16, description: Largest arm (cm).}, n: {type: integer, minimum: 2, default: 57, description: Number of arms.}}
        additionalProperties: false
      motor_torque_Nm:
        type: object
        default: {min: 0.1, max: 3.0, n: 40}
        description: Motor peak-torque-rating grid of every sweep job (N m, log-spaced).
        properties: {min: {type: number, exclusiveMinimum: 0, default: 0.1, description: Smallest rating (N m).}, max: {type: number, exclusiveMinimum: 0, default: 3.0, description: Largest rating (N m).}, n: {type: integer, minimum: 2, default: 40, description: Number of ratings.}}
        additionalProperties: false
      pressure_rating_psi: {type: number, exclusiveMinimum: 0, default: 2000, description: Pressure rating of cylinder and pump (psi); constraint on the peak chamber pressure.}
      supply_voltage_V: {type: number, exclusiveMinimum: 0, default: 24, description: Motor supply voltage (V); constraint on |U| and sets the winding K = U_s / w_max.}
      include_rotor_inertia: {type: boolean, default: false, description: Add the scaled rotor inertia J dw/dt to the motor torque (the thesis's method is quasi-static).}
      pareto:
        type: object
        default: {n_samples: 20000, n_levels: 10, seed: 0}
        description: Continuous Pareto search (Latin hypercube + epsilon-constraint differential evolution).
        properties: {n_samples: {type: integer, minimum: 100, default: 20000, description: Latin-hypercube sample size.}, n_levels: {type: integer, minimum: 1, default: 10, description: Number of epsilon-constraint mass levels.}, seed: {type: integer, default: 0, description: Random seed.}}
        additionalProperties: false
      explore:
        type: object
        description: Model-exploration studies (thesis §3.5), study -> values; one simulation job per value.
        default: {cracking: [10, 25, 50, 75, 100, 125, 150], bore: [0.5, 0.625, 0.75, 0.875, 1.0625, 1.25, 1.5], displacement: [0.1, 0.21, 0.4, 0.6, 0.8], bulk_modulus: [0.5, 1.0, 1.8, 3.0], density: [700, 870, 1000], viscosity: [10, 20, 40, 80], gait_demand: [14]}
        additionalProperties: false
        properties:
          cracking: {type: array, items: {type: number, exclusiveMinimum: 0}, default: [10, 25, 50, 75, 100, 125, 150], description: Cap-side cracking pressures (psi), Fig 3.22.}
          bore: {type: array, items: {type: number, exclusiveMinimum: 0}, default: [0.5, 0.625, 0.75, 0.875, 1.0625, 1.25, 1.5], description: Bore diameters (in), Fig 3.23.}
          displacement: {type: array, items: {type: number, exclusiveMinimum: 0}, default: [0.1, 0.21, 0.4, 0.6, 0.8], description: Pump displacements (cc/rev), Fig 3.24.}
          bulk_modulus: {type: array, items: {type: number, exclusiveMinimum: 0}, default: [0.5, 1.0, 1.8, 3.0], description: Oil bulk moduli (GPa), Fig 3.25.}
          density: {type: array, items: {type: number, exclusiveMinimum: 0}, default: [700, 870, 1000], description: Oil densities (kg/m3), Fig 3.26.}
          viscosity: {type: array, items: {type: number, exclusiveMinimum: 0}, default: [10, 20, 40, 80], description: Oil viscosities (cSt), Fig 3.26.}
          gait_demand: {type: array, items: {type: number, exclusiveMinimum: 0}, default: [14], description: Moment arms (cm) for the gait's maximum demand, Fig 3.21.}
additionalProperties: false
