"""Build the corpus of malformed datasets (run once; the output is committed).

Each case is ``tests/corpus/<case>/raw/<dataset>/...`` plus ``expected.txt``: the
exact problems ``hafo-id validate`` must report for the dataset named on the
first line of ``expected.txt``, one per line, in order.  The expectations are
written here by hand, not produced by the validator.

    python tests/corpus/make_corpus.py
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from examples import CALIBRATION, write_dataset  # noqa: E402

CASES: dict[str, tuple[str, list[str]]] = {}


def case(name: str, target: str, *expected: str):
    def deco(fn):
        CASES[name] = (target, list(expected), fn)
        return fn

    return deco


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new, 1))


def _support(raw: Path) -> None:
    write_dataset(raw, "dynamometer")
    write_dataset(raw, "pump_stand")


@case("yaml_does_not_parse", "pump-example",
      "dataset pump-example, file dataset.yaml, line 6: the YAML does not parse at column 6: expected ',' or '}', but "
      "got ':' (parsing a flow mapping that starts on line 5)")
def _(raw):
    d = write_dataset(raw, "pump_stand")
    _edit(d / "dataset.yaml", 'displacement_cc_rev: 0.40}', 'displacement_cc_rev: 0.40')


@case("missing_required_keys", "pump-example",
      "dataset pump-example, file dataset.yaml, line 1: dataset.yaml has no description (every dataset needs id, kind, "
      "description, date and runs)",
      "dataset pump-example, file dataset.yaml, line 1: dataset.yaml has no date (every dataset needs id, kind, "
      "description, date and runs)")
def _(raw):
    d = write_dataset(raw, "pump_stand")
    _edit(d / "dataset.yaml", "description: small example pump-stand record\ndate: 2012-05-14\n", "")


@case("id_not_folder_name", "pump-example",
      "dataset pump-example, file dataset.yaml, line 1: the id 'pump-tfh040' is not the folder name 'pump-example'; "
      "they must be equal")
def _(raw):
    d = write_dataset(raw, "pump_stand")
    _edit(d / "dataset.yaml", "id: pump-example", "id: pump-tfh040")


@case("unknown_kind", "pump-example",
      "dataset pump-example, file dataset.yaml, line 2: the kind 'pump_test' is unknown; it must be one of "
      "dynamometer, pump_stand, lift_test, gait")
def _(raw):
    d = write_dataset(raw, "pump_stand")
    _edit(d / "dataset.yaml", "kind: pump_stand", "kind: pump_test")


@case("missing_csv", "pump-example",
      "dataset pump-example, file speed_0804.csv: the run file speed_0804.csv listed in dataset.yaml is missing from "
      "the folder")
def _(raw):
    d = write_dataset(raw, "pump_stand")
    (d / "dataset.yaml").write_text((d / "dataset.yaml").read_text()
                                    + "  - file: speed_0804.csv\n    speed_command_rpm: 804\n")


@case("unknown_unit", "pump-example",
      "dataset pump-example, file speed_0459.csv, column speed_rps: the unit 'rps' of column speed_rps is not in the "
      "contract's vocabulary (speed: rpm, rad_s)",
      "dataset pump-example, file speed_0459.csv: the required column speed_<unit> (e.g. speed_rpm) is missing; the "
      "header is: time_s, speed_rps, torque_Nm, flow_cc_min, pressure_psi, temperature_degC")
def _(raw):
    d = write_dataset(raw, "pump_stand")
    _edit(d / "speed_0459.csv", "speed_rpm", "speed_rps")


@case("wrong_unit_for_quantity", "pump-example",
      "dataset pump-example, file speed_0459.csv, column torque_psi: column torque_psi: psi is a unit of pressure, but "
      "torque in a pump_stand record is measured in torque",
      "dataset pump-example, file speed_0459.csv: the required column torque_<unit> (e.g. torque_Nm) is missing; the "
      "header is: time_s, speed_rpm, torque_psi, flow_cc_min, pressure_psi, temperature_degC")
def _(raw):
    d = write_dataset(raw, "pump_stand")
    _edit(d / "speed_0459.csv", "torque_Nm", "torque_psi")


@case("missing_column", "dyno-example",
      "dataset dyno-example, file cw_0900.csv: the required column current_<unit> (e.g. current_A) is missing; the "
      "header is: time_s, speed_rpm, torque_ozin, voltage_V")
def _(raw):
    d = write_dataset(raw, "dynamometer")
    lines = (d / "cw_0900.csv").read_text().splitlines()
    (d / "cw_0900.csv").write_text("\n".join(",".join(ln.split(",")[:4]) for ln in lines) + "\n")


@case("non_numeric_cell", "pump-example",
      "dataset pump-example, file speed_0459.csv, line 12, column flow_cc_min: '18O.9' is not a number")
def _(raw):
    d = write_dataset(raw, "pump_stand")
    lines = (d / "speed_0459.csv").read_text().splitlines()
    cells = lines[11].split(",")
    cells[3] = "18O.9"
    lines[11] = ",".join(cells)
    (d / "speed_0459.csv").write_text("\n".join(lines) + "\n")


@case("nan_and_infinite", "pump-example",
      "dataset pump-example, file speed_0459.csv, line 3, column torque_Nm: the value is NaN (not a number): a gap in "
      "the record?",
      "dataset pump-example, file speed_0459.csv, line 4, column pressure_psi: the value is infinite")
def _(raw):
    d = write_dataset(raw, "pump_stand")
    lines = (d / "speed_0459.csv").read_text().splitlines()
    c = lines[2].split(",")
    c[2] = "nan"
    lines[2] = ",".join(c)
    c = lines[3].split(",")
    c[4] = "inf"
    lines[3] = ",".join(c)
    (d / "speed_0459.csv").write_text("\n".join(lines) + "\n")


@case("empty_file", "dyno-example",
      "dataset dyno-example, file cw_0900.csv: the file is empty")
def _(raw):
    d = write_dataset(raw, "dynamometer")
    (d / "cw_0900.csv").write_text("")


@case("header_only", "dyno-example",
      "dataset dyno-example, file cw_0900.csv, line 1: the file has a header but no data rows")
def _(raw):
    d = write_dataset(raw, "dynamometer")
    (d / "cw_0900.csv").write_text("time_s,speed_rpm,torque_ozin,voltage_V,current_A\n")


@case("truncated_last_line", "lift-example",
      "dataset lift-example, file s0800_l105.csv, line 301: the last line is cut short (2 of 3 values): the file looks "
      "truncated, perhaps it was copied before the recording ended")
def _(raw):
    _support(raw)
    d = write_dataset(raw, "lift_test")
    text = (d / "s0800_l105.csv").read_text().rstrip("\n")
    (d / "s0800_l105.csv").write_text(text.rsplit(",", 1)[0])


@case("time_goes_backwards", "lift-example",
      "dataset lift-example, file s0800_l105.csv, line 122, column time_s: time_s goes backwards (1.19 s after 1.2 s)")
def _(raw):
    _support(raw)
    d = write_dataset(raw, "lift_test")
    lines = (d / "s0800_l105.csv").read_text().splitlines()
    lines[121] = lines[121].replace("1.20000", "1.19000", 1)
    lines[120], lines[121] = lines[121], lines[120]
    lines[120] = lines[120].replace("1.19000", "1.20000", 1)
    lines[121] = lines[121].replace("1.20000", "1.19000", 1)
    (d / "s0800_l105.csv").write_text("\n".join(lines) + "\n")


@case("time_repeats", "lift-example",
      "dataset lift-example, file s0800_l105.csv, line 53, column time_s: time_s repeats 0.5 s (the line before has "
      "the same time)")
def _(raw):
    _support(raw)
    d = write_dataset(raw, "lift_test")
    lines = (d / "s0800_l105.csv").read_text().splitlines()
    lines[52] = lines[52].replace("0.51000", "0.50000", 1)
    (d / "s0800_l105.csv").write_text("\n".join(lines) + "\n")


@case("sample_rate_contradicted", "lift-example",
      "dataset lift-example, file s0800_l105.csv, column time_s: the timestamps say 100 Hz (median step 10 ms) but "
      "dataset.yaml declares sample_rate_Hz: 200")
def _(raw):
    _support(raw)
    write_dataset(raw, "lift_test", rate=200)


@case("pressure_below_vacuum", "pump-example",
      "dataset pump-example, file speed_0459.csv, line 22, column pressure_psi: gauge pressure -20 psi is below -1 "
      "atm, which is physically impossible (a transducer fault or a wrong unit?)")
def _(raw):
    d = write_dataset(raw, "pump_stand")
    lines = (d / "speed_0459.csv").read_text().splitlines()
    c = lines[21].split(",")
    c[4] = "-20"
    lines[21] = ",".join(c)
    (d / "speed_0459.csv").write_text("\n".join(lines) + "\n")


@case("transducer_voltage_out_of_range", "lift-example",
      "dataset lift-example, file s0800_l105.csv, line 202, column position_V: potentiometer voltage 7.5 V is outside "
      "its calibrated range (-0.25 to 5.25 V covers the 50.8 mm stroke): check the calibration or the wiring",
      "dataset lift-example, file s0800_l105.csv, line 203, column pressure_V: pressure-transducer voltage 0.1 V gives "
      "-50.0 psi gauge, below -1 atm: outside the transducer's calibrated range (volts_at_zero 0.5 V); check the "
      "calibration")
def _(raw):
    _support(raw)
    d = write_dataset(raw, "lift_test")
    lines = (d / "s0800_l105.csv").read_text().splitlines()
    c = lines[201].split(",")
    c[1] = "7.50000"
    lines[201] = ",".join(c)
    c = lines[202].split(",")
    c[2] = "0.10000"
    lines[202] = ",".join(c)
    (d / "s0800_l105.csv").write_text("\n".join(lines) + "\n")


@case("non_positive_area", "lift-example",
      "dataset lift-example, file dataset.yaml, line 9: dataset.yaml key cylinder.area_cap_m2: 0 is not physically "
      "possible (it must be positive)",
      "dataset lift-example, file dataset.yaml, line 8: cylinder: the rod-side area must be smaller than the cap area "
      "(the rod takes up part of the piston)")
def _(raw):
    _support(raw)
    write_dataset(raw, "lift_test", area_cap=0)


@case("non_positive_displacement", "pump-example",
      "dataset pump-example, file dataset.yaml, line 5: dataset.yaml key pump.displacement_cc_rev: -0.4 is not "
      "physically possible (it must be positive)")
def _(raw):
    d = write_dataset(raw, "pump_stand")
    _edit(d / "dataset.yaml", "displacement_cc_rev: 0.40", "displacement_cc_rev: -0.40")


@case("missing_calibration", "lift-example",
      "dataset lift-example, file dataset.yaml, line 1: dataset.yaml has no calibration: the potentiometer and "
      "pressure-transducer voltages cannot be turned into position and pressure without it")
def _(raw):
    _support(raw)
    write_dataset(raw, "lift_test", calibration="")


@case("characterization_names_missing_dataset", "lift-example",
      "dataset lift-example, file dataset.yaml, line 7: characterization.pump names the dataset 'pump-tfh040-2012-05', "
      "which is not in the raw directory (there are: dyno-example, pump-example)")
def _(raw):
    _support(raw)
    write_dataset(raw, "lift_test", characterization=("dyno-example", "pump-tfh040-2012-05"))


@case("characterization_ambiguous", "lift-example",
      "dataset lift-example, file dataset.yaml, line 1: characterization.pump is left out, so it must be the only "
      "pump_stand dataset in the raw directory, but there are 2 (pump-example, pump-second): name one")
def _(raw):
    _support(raw)
    write_dataset(raw, "pump_stand", "pump-second")
    write_dataset(raw, "lift_test")


@case("several_problems_at_once", "dyno-example",
      "dataset dyno-example, file dataset.yaml, line 11: runs[0] (cw_0900.csv) direction must be cw or ccw, not "
      "'clockwise'",
      "dataset dyno-example, file cw_0900.csv, line 7, column torque_ozin: 'n/a' is not a number",
      "dataset dyno-example, file cw_0900.csv, line 9, column time_s: time_s repeats 0.06 s (the line before has the "
      "same time)")
def _(raw):
    d = write_dataset(raw, "dynamometer")
    _edit(d / "dataset.yaml", "direction: cw", "direction: clockwise")
    lines = (d / "cw_0900.csv").read_text().splitlines()
    c = lines[6].split(",")
    c[2] = "n/a"
    lines[6] = ",".join(c)
    lines[8] = "0.06" + lines[8][4:]
    (d / "cw_0900.csv").write_text("\n".join(lines) + "\n")


@case("unknown_keys", "lift-example",
      "dataset lift-example, file dataset.yaml, line 13: dataset.yaml key dead_volume_ml is not in the raw-data "
      "contract; did you mean dead_volume_mL?",
      "dataset lift-example, file dataset.yaml, line 14: dataset.yaml key pipe.lenght_m is not in the raw-data "
      "contract; did you mean length_m?",
      "dataset lift-example, file dataset.yaml, line 15: dataset.yaml key check_valve.rod_cracking_ps is not in the "
      "raw-data contract; did you mean rod_cracking_psi?")
def _(raw):
    _support(raw)
    d = write_dataset(raw, "lift_test")
    _edit(d / "dataset.yaml", "dead_volume_mL", "dead_volume_ml")
    _edit(d / "dataset.yaml", "length_m", "lenght_m")
    _edit(d / "dataset.yaml", "rod_cracking_psi", "rod_cracking_ps")


@case("unknown_key_and_unit", "dyno-example",
      "dataset dyno-example, file dataset.yaml, line 5: dataset.yaml key operator is not in the raw-data contract; the "
      "top-level keys in a dynamometer dataset are id, kind, description, date, source, generator, motor, "
      "supply_voltage_<V>, torque_program_<Nm|mNm|ozin|lbfin>, dwell_<s>, sample_rate_<Hz>, runs",
      "dataset dyno-example, file dataset.yaml, line 7: dataset.yaml key supply_voltage_A: A is not a unit of "
      "supply_voltage (it takes V)")
def _(raw):
    d = write_dataset(raw, "dynamometer")
    _edit(d / "dataset.yaml", "date: 2012-06-01\n", "date: 2012-06-01\noperator: J. Smith\n")
    _edit(d / "dataset.yaml", "supply_voltage_V", "supply_voltage_A")


@case("physically_impossible_values", "lift-example",
      "dataset lift-example, file dataset.yaml, line 13: dataset.yaml key dead_volume_mL: -100 is not physically "
      "possible (it must be positive)",
      "dataset lift-example, file dataset.yaml, line 23: dataset.yaml key runs[0].speed_command_rpm: -800 is not "
      "physically possible (it must be positive)",
      "dataset lift-example, file dataset.yaml, line 24: dataset.yaml key runs[0].load_lbf: 0 is not physically "
      "possible (it must be positive)",
      "dataset lift-example, file dataset.yaml, line 25: runs[0] (s0800_l105.csv) command_start_s: 5 s is at or after "
      "the end of the record (2.99 s), so the motor is never commanded in it")
def _(raw):
    _support(raw)
    d = write_dataset(raw, "lift_test")
    _edit(d / "dataset.yaml", "{cap: 100, rod: 100}", "{cap: -100, rod: 100}")
    _edit(d / "dataset.yaml", "speed_command_rpm: 800", "speed_command_rpm: -800")
    _edit(d / "dataset.yaml", "load_lbf: 105", "load_lbf: 0")
    _edit(d / "dataset.yaml", "command_start_s: 0.5", "command_start_s: 5")


@case("stroke_shorter_than_travel", "lift-example",
      "dataset lift-example, file s0800_l105.csv, column position_V: the piston travels 34.4 mm in this record "
      "(position 0.0 to 34.4 mm after calibration), more than the cylinder's stroke of 33.5 mm (cylinder.stroke_mm in "
      "dataset.yaml): the stroke or the position calibration is wrong")
def _(raw):
    _support(raw)
    d = write_dataset(raw, "lift_test")
    _edit(d / "dataset.yaml", "stroke_mm: 50.8", "stroke_mm: 33.5")


@case("cap_pressure_without_calibration", "lift-example",
      "dataset lift-example, file s0800_l105.csv, column pressure_cap_V: the file has a cap-side pressure column "
      "pressure_cap_V but dataset.yaml has no calibration.pressure_cap (volts_at_zero and psi_per_volt) to turn its "
      "voltage into pressure")
def _(raw):
    _support(raw)
    d = write_dataset(raw, "lift_test")
    lines = (d / "s0800_l105.csv").read_text().splitlines()
    lines = [lines[0] + ",pressure_cap_V"] + [ln + ",0.52000" for ln in lines[1:]]
    (d / "s0800_l105.csv").write_text("\n".join(lines) + "\n")


@case("optional_values_out_of_range", "lift-example",
      "dataset lift-example, file dataset.yaml, line 18: dataset.yaml key calibration.position.accuracy_rel: 0.7 is "
      "not possible: the relative accuracy (one standard deviation) of the position calibration (potentiometer) must "
      "satisfy 0 < accuracy_rel < 0.5",
      "dataset lift-example, file dataset.yaml, line 15: dataset.yaml key check_valve.cracking_tolerance_rel: 1.5 is "
      "not possible: the relative tolerance (one standard deviation) of the stated cracking pressures must satisfy 0 "
      "<= cracking_tolerance_rel < 1",
      "dataset lift-example, file dataset.yaml, line 16: dataset.yaml key fluid.reference_temperature_degC: 200 is not "
      "possible: the temperature T_ref at which the stated viscosity holds must satisfy -40 <= "
      "reference_temperature_degC <= 150",
      "dataset lift-example, file dataset.yaml, line 16: dataset.yaml key fluid.viscosity_temperature_coeff_per_K: "
      "-0.01 is not possible: the coefficient c of nu(T) = nu_ref exp(-c (T - T_ref)) must satisfy 0 <= "
      "viscosity_temperature_coeff_per_K < 0.2")
def _(raw):
    _support(raw)
    d = write_dataset(raw, "lift_test")
    _edit(d / "dataset.yaml", "mm_per_volt: 10.16}", "mm_per_volt: 10.16, accuracy_rel: 0.7}")
    _edit(d / "dataset.yaml", "rod_cracking_psi: 1}", "rod_cracking_psi: 1, cracking_tolerance_rel: 1.5}")
    _edit(d / "dataset.yaml", "bulk_modulus_Pa: 1.8e9}\ncalibration",
          "bulk_modulus_Pa: 1.8e9, reference_temperature_degC: 200, "
          "viscosity_temperature_coeff_per_K: -0.01}\ncalibration")


@case("generator_malformed", "pump-example",
      "dataset pump-example, file dataset.yaml, line 5: generator.version must be text, not 0.3 (put it in quotes)",
      "dataset pump-example, file dataset.yaml, line 5: generator.source_sha256 'abc123' is not a SHA-256 (64 "
      "lowercase hexadecimal digits)")
def _(raw):
    d = write_dataset(raw, "pump_stand")
    _edit(d / "dataset.yaml", "date: 2012-05-14\n",
          "date: 2012-05-14\ngenerator: {name: my-rig-emulator, version: 0.3, source_sha256: abc123}\n")


def _spreadsheet(text: str) -> str:
    """The example CSV as a spreadsheet in a European locale saves it: ';' and ','."""
    return "\n".join(ln.replace(",", ";").replace(".", ",") for ln in text.splitlines()) + "\n"


@case("spreadsheet_ambiguous_decimal_mark", "pump-example",
      "dataset pump-example, file speed_0459.csv, line 2: the file uses ';' as separator and both ',' (line 2) and '.' "
      "(line 5) in its numbers, so its decimal mark is ambiguous (a spreadsheet export that groups thousands?); "
      "re-export it with ',' separators and '.' decimals")
def _(raw):
    d = write_dataset(raw, "pump_stand")
    lines = _spreadsheet((d / "speed_0459.csv").read_text()).splitlines()
    assert "182,8" in lines[4]
    lines[4] = lines[4].replace("182,8", "1.182,8", 1)  # a thousands separator
    (d / "speed_0459.csv").write_text("\n".join(lines) + "\n")


@case("spreadsheet_decimal_comma", "dyno-example",
      "dataset dyno-example, file cw_0900.csv, line 1: no data line has as many values as the header has columns (5; "
      "line 2 has 6): if the numbers use ',' as decimal mark (a spreadsheet export in a European locale), re-export "
      "the file with '.' as decimal mark")
def _(raw):
    d = write_dataset(raw, "dynamometer")
    text = (d / "cw_0900.csv").read_text().splitlines()
    rows = [text[0]] + [ln.replace(".", ",") for ln in text[1:]]
    (d / "cw_0900.csv").write_text("\n".join(rows) + "\n")


def main() -> None:
    for name, (target, expected, fn) in CASES.items():
        root = HERE / name
        shutil.rmtree(root, ignore_errors=True)
        raw = root / "raw"
        raw.mkdir(parents=True)
        fn(raw)
        (root / "expected.txt").write_text(target + "\n" + "\n".join(expected) + "\n")
    print(f"wrote {len(CASES)} cases under {HERE}")


if __name__ == "__main__":
    _ = CALIBRATION
    main()
