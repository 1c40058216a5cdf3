"""``hafo-id simulate``: one lift test from a parameter file, time series as CSV.

``--parameters`` takes the prototype set, a parameter file, or an identified
``transient.json``: then its ``model`` block (``hafo_id.circuit.model_file``) gives
every parameter and the final effects with their values; the fit's ``sensor.*``
nuisances are the transducers' calibration errors, measurement not model, and are
not simulated."""

from __future__ import annotations

import argparse
import json
import sys

from hafo_id.circuit.experiment import CAP_RELIEFS, LiftExperiment


def _effect(text: str) -> tuple[str, dict[str, float]]:
    """``name`` or ``name:key=value,key=value``."""
    name, _, rest = text.partition(":")
    values = {}
    for item in filter(None, rest.split(",")):
        k, _, v = item.partition("=")
        values[k.strip()] = float(v)
    return name.strip(), values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--parameters", default="prototype",
                        help="parameter set: 'prototype', a YAML/JSON parameter file, or an identified "
                             "transient.json (identified/transient.json or identified/transient/<id>.json): "
                             "its model block gives every parameter and the final effects with their "
                             "values; its sensor.* parameters (transducer calibration errors: measurement, "
                             "not model) are ignored. --set and --effect apply on top")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="override one parameter (SI), repeatable")
    parser.add_argument("--effect", action="append", default=[], metavar="NAME[:K=V,...]",
                        help="switch on an effect with optional parameter values, repeatable")
    parser.add_argument("--speed-rpm", type=float, default=2000.0, help="commanded motor speed [rpm]")
    load = parser.add_mutually_exclusive_group()
    load.add_argument("--load-N", type=float, default=None, help="weight on the rod [N]")
    load.add_argument("--load-lbf", type=float, default=None, help="weight on the rod [lbf] (default 105)")
    parser.add_argument("--command-start-s", type=float, default=0.5)
    parser.add_argument("--duration-s", type=float, default=5.0)
    parser.add_argument("--sample-rate-Hz", type=float, default=100.0)
    parser.add_argument("--ramp-rpm-s", type=float, default=None, help="command ramp rate (default: a step)")
    parser.add_argument("--cap-relief", choices=CAP_RELIEFS, default="check_valve")
    parser.add_argument("--rtol", type=float, default=1e-6)
    parser.add_argument("--output", "-o", default="-", help="CSV file (default: standard output)")
    parser.add_argument("--all-columns", action="store_true", help="write every derived signal, not just the main ones")


MAIN_COLUMNS = ["time_s", "motor_speed_command_rad_s", "motor_speed_rad_s", "motor_current_A", "motor_voltage_V",
                "pump_flow_m3_s", "pressure_rod_Pa", "pressure_cap_Pa", "position_m", "velocity_m_s",
                "flow_check_cap_m3_s", "flow_check_rod_m3_s", "flow_leak_m3_s", "power_electrical_W",
                "power_pump_hydraulic_W", "power_load_W"]


def run(args: argparse.Namespace) -> int:
    from hafo_id.circuit.model_file import is_model_file, read_model
    from hafo_id.circuit.simulation import SimulationError, simulate
    from hafo_id.io.units import LBF_N, RPM_RAD_S
    from hafo_id.parameters import load_parameters

    overrides = {}
    for item in args.set:
        k, sep, v = item.partition("=")
        if not sep:
            print(f"hafo-id simulate: --set expects NAME=VALUE, got {item!r}", file=sys.stderr)
            return 2
        overrides[k.strip()] = float(v)
    try:
        effects: dict = {}
        if is_model_file(args.parameters):
            params, effects, _nuisances = read_model(args.parameters, overrides or None)
        else:
            params = load_parameters(args.parameters, overrides or None)
        load_N = args.load_N if args.load_N is not None else (args.load_lbf if args.load_lbf is not None else 105.0) * LBF_N
        exp = LiftExperiment(speed_command_rad_s=args.speed_rpm * RPM_RAD_S, load_N=load_N,
                             command_start_s=args.command_start_s, duration_s=args.duration_s,
                             sample_rate_Hz=args.sample_rate_Hz,
                             command_ramp_rate_rad_s2=None if args.ramp_rpm_s is None else args.ramp_rpm_s * RPM_RAD_S,
                             cap_relief=args.cap_relief)
        for name, values in (_effect(e) for e in args.effect):  # on top of the file's effects
            effects[name] = {**effects.get(name, {}), **values}
        result = simulate(params, exp, effects or None, rtol=args.rtol)
    except (ValueError, KeyError, FileNotFoundError, SimulationError) as err:
        print(f"hafo-id simulate: {err}", file=sys.stderr)
        return 1
    frame = result.frame if args.all_columns else result.frame[MAIN_COLUMNS]
    if args.output == "-":
        frame.to_csv(sys.stdout, index=False)
    else:
        frame.to_csv(args.output, index=False)
        print(json.dumps({"output": args.output, "rows": len(frame), **result.stats}), file=sys.stderr)
    return 0
