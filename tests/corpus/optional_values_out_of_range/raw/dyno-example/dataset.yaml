id: dyno-example
kind: dynamometer
description: small example dynamometer record
date: 2012-06-01
motor: {model: "maxon EC 45 flat 50 W, 370426", nominal_voltage_V: 24}
supply_voltage_V: 24
torque_program_ozin: [5, 10]
dwell_s: 0.5
runs:
  - file: cw_0900.csv
    direction: cw
    speed_command_rpm: 900
