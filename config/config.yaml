# hafo-id workflow configuration.  Every key is described (with its default) in
# workflow/schemas/config.schema.yaml; override any of them on the command line,
# e.g.  snakemake --cores 2 --config raw_dir=/lab/records processed_dir=/tmp/p
raw_dir: data/raw
processed_dir: data/processed
reports_dir: reports
max_file_mb: 64
# the lift test whose results are diagnosis.json and transient.json ("" = the first by name)
primary_lift_test: ""
# the committed Monte-Carlo benchmark of the diagnosis, shown by the validation report
benchmark_results: benchmarks/results/diagnosis_mc.json
ingest:
  velocity_window_s: 0.25
leakage:
  discharge_coefficient: 0.7
  calibration_uncertainty_rel: 0.005
diagnosis:
  split: load+speed
  speed_input: true
  fold_max_nfev: 0
  fold_gn_steps: 1
  min_improvement: 0.10
  min_improvement_to_keep: 0.05
  held_out_test: paired
  paired_alpha: 0.01
  paired_alpha_to_keep: 0.05
  max_delta_bic: -10.0
  max_effects: 3
  drive_architecture: voltage
  force_in: []
  force_out: []
  max_nfev: 40
report:
  thresholds:
    velocity_nrmse: 0.2
    pressure_nrmse: 0.2
    velocity_ss_error_rel: 0.05
    pressure_ss_error_rel: 0.05
    pressure_rise_time_error_s: 0.25
design:
  gait_dataset: gait-falisse2019-s1
  sweep:
    bore_in: [0.5, 0.75, 1.0625]
    displacement_cc_rev: [0.21, 0.4, 0.8]
    motor_speed_rpm: [6000, 10000]
    cracking_psi: [50, 125]
  moment_arm_cm: {min: 2, max: 16, n: 57}
  motor_torque_Nm: {min: 0.1, max: 3.0, n: 40}
  pressure_rating_psi: 2000
  supply_voltage_V: 24
  include_rotor_inertia: false
  pareto: {n_samples: 20000, n_levels: 10, seed: 0}
  explore:
    cracking: [10, 25, 50, 75, 100, 125, 150]
    bore: [0.5, 0.625, 0.75, 0.875, 1.0625, 1.25, 1.5]
    displacement: [0.1, 0.21, 0.4, 0.6, 0.8]
    bulk_modulus: [0.5, 1.0, 1.8, 3.0]
    density: [700, 870, 1000]
    viscosity: [10, 20, 40, 80]
    gait_demand: [14]
