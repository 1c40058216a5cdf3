id: pump-example
kind: pump_stand
description: small example pump-stand record
date: 2012-05-14
pump: {model: "Takako TFH-040", displacement_cc_rev: 0.40}
fluid: {name: mineral oil, density_kg_m3: 870, viscosity_cSt: 40, bulk_modulus_Pa: 1.8e9}
pressure_program_psi: [100, 500]
runs:
  - file: speed_0459.csv
    speed_command_rpm: 459
