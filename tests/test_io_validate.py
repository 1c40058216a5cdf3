"""The malformed-dataset corpus: each case must give exactly its expected problems."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from hafo_id.cli import main
from hafo_id.io.validate import check_dataset, check_path

CORPUS = Path(__file__).parent / "corpus"
CASES = sorted(p.name for p in CORPUS.iterdir() if (p / "expected.txt").is_file())


def _tree_hash(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def test_corpus_is_complete():
    assert len(CASES) >= 24


@pytest.mark.parametrize("case", CASES)
def test_corpus_case_reports_exact_problems(case):
    root = CORPUS / case
    target, *expected = (root / "expected.txt").read_text().splitlines()
    before = _tree_hash(root / "raw")
    results = {c.dataset: c for c in check_path(root / "raw")}
    assert [str(p) for p in results[target].problems] == expected
    # the datasets beside it (the lift tests' motor and pump records) stay valid
    for other, checked in results.items():
        if other != target:
            assert checked.ok, [str(p) for p in checked.problems]
    assert _tree_hash(root / "raw") == before, "validation must never modify raw data"


def test_examples_are_valid(raw_examples):
    results = check_path(raw_examples)
    assert [c.dataset for c in results] == ["dyno-example", "gait-example", "lift-example", "pump-example"]
    assert all(c.ok for c in results), [str(p) for c in results for p in c.problems]


def test_oversized_file_is_refused_without_reading(raw_examples):
    checked = check_dataset(raw_examples / "pump-example", max_file_mb=0.001)
    assert len(checked.problems) == 1
    message = str(checked.problems[0])
    assert message.startswith("dataset pump-example, file speed_0459.csv: the file is 0 MiB, far larger")
    assert "the limit is 0.001 MiB" in message and "it was not read" in message
    assert "speed_0459.csv" not in checked.tables


def test_repeated_problems_are_folded(raw_examples):
    csv = raw_examples / "pump-example" / "speed_0459.csv"
    lines = csv.read_text().splitlines()
    for i in range(2, 40):
        cells = lines[i].split(",")
        cells[2] = "x"
        lines[i] = ",".join(cells)
    csv.write_text("\n".join(lines) + "\n")
    problems = [str(p) for p in check_dataset(raw_examples / "pump-example").problems]
    assert len(problems) == 11
    assert problems[0].endswith("line 3, column torque_Nm: 'x' is not a number")
    assert problems[-1] == (
        "dataset pump-example, file speed_0459.csv, column torque_Nm: ... and 28 more lines "
        "with the same problem (not a number)"
    )


def test_exponent_without_dot_is_a_number(raw_examples):
    # bulk_modulus_Pa: 1.8e9 is typed in every example; YAML 1.1 would read it as text
    checked = check_dataset(raw_examples / "pump-example")
    assert checked.metadata["fluid"]["bulk_modulus_Pa"] == pytest.approx(1.8e9)
    yaml_path = raw_examples / "pump-example" / "dataset.yaml"
    yaml_path.write_text(yaml_path.read_text().replace("1.8e9", "18e8"))
    assert check_dataset(raw_examples / "pump-example").metadata["fluid"]["bulk_modulus_Pa"] == 1.8e9


def test_cli_validate_exit_status_and_listing(raw_examples, capsys):
    assert main(["validate", str(raw_examples)]) == 0
    assert "4 of 4 dataset(s) meet the raw-data contract" in capsys.readouterr().out
    case = CORPUS / "several_problems_at_once" / "raw"
    assert main(["validate", str(case / "dyno-example")]) == 1
    out = capsys.readouterr().out
    assert "dyno-example: 3 problems" in out
    assert "'n/a' is not a number" in out and "direction must be cw or ccw" in out
    assert main(["validate", str(raw_examples / "nowhere")]) == 2


# --------------------------------------------------------------------------- strict metadata


def _lift_yaml(raw_examples):
    return raw_examples / "lift-example" / "dataset.yaml"


def test_cli_names_misspelled_key_path_line_and_closest_key(raw_examples, capsys):
    y = _lift_yaml(raw_examples)
    y.write_text(y.read_text().replace("length_m: 2.0", "lenght_m: 2.0"))
    assert main(["validate", str(raw_examples / "lift-example")]) == 1
    out = capsys.readouterr().out
    assert ("dataset lift-example, file dataset.yaml, line 14: dataset.yaml key pipe.lenght_m is "
            "not in the raw-data contract; did you mean length_m?") in out


def test_section_that_is_not_a_mapping_and_twice_stated_quantity(raw_examples):
    y = _lift_yaml(raw_examples)
    text = y.read_text().replace("pipe: {inner_diameter_mm: 2.4, length_m: 2.0}", "pipe: 2.4")
    text = text.replace("stroke_mm: 50.8", "stroke_mm: 50.8\n  stroke_in: 2.0")
    y.write_text(text)
    problems = [str(p) for p in check_dataset(raw_examples / "lift-example").problems]
    assert problems == [
        "dataset lift-example, file dataset.yaml, line 12: dataset.yaml keys cylinder.stroke_mm "
        "and cylinder.stroke_in state the same quantity twice; keep one",
        "dataset lift-example, file dataset.yaml, line 15: dataset.yaml key pipe is 2.4, but it "
        "must be a mapping of keys (inner_diameter_<m|mm|in>, length_<m|mm|in>)",
    ]


def test_every_key_the_contract_documents_is_accepted(raw_examples):
    """A lift test with every optional key of the contract, and a generator, is valid."""
    y = _lift_yaml(raw_examples)
    text = y.read_text()
    for old, new in (
        ("mm_per_volt: 10.16}", "mm_per_volt: 10.16, accuracy_rel: 0.004, range_V: [-0.1, 5.1]}"),
        ("psi_per_volt: 125.0}", "psi_per_volt: 125.0, accuracy_rel: 0.006}\n"
         "  pressure_cap: {volts_at_zero: 0.5, psi_per_volt: 125.0, accuracy_rel: 0.005}\n"
         "  motor_speed: {accuracy_rel: 0.002}\n  current: {accuracy_rel: 0.01}"),
        ("rod_cracking_psi: 1}", "rod_cracking_psi: 1, cracking_tolerance_rel: 0.1}"),
        ("bulk_modulus_Pa: 1.8e9}\ncalibration", "bulk_modulus_Pa: 1.8e9, "
         "reference_temperature_degC: 40, viscosity_temperature_coeff_per_K: 0.03}\ncalibration"),
        ("date: 2012-07-02\n", "date: 2012-07-02\nsource: the lab\ngenerator: {name: rig-x, "
         f"version: '1.2', source_sha256: {'ab' * 32}}}\n"),
    ):
        assert old in text, old
        text = text.replace(old, new)
    y.write_text(text)
    checked = check_dataset(raw_examples / "lift-example")
    assert checked.ok, [str(p) for p in checked.problems]


def test_optional_value_reads_the_dataset_or_the_documented_default():
    from hafo_id.io.contract import LIFT_OPTIONAL, lift_option

    meta = {"calibration": {"position": {"accuracy_rel": 0.02}}}
    assert lift_option(meta, "calibration.position.accuracy_rel") == 0.02
    assert lift_option(meta, "calibration.pressure.accuracy_rel") == 0.005
    assert lift_option(meta, "fluid.viscosity_temperature_coeff_per_K") == 0.03
    assert {o.key: o.default for o in LIFT_OPTIONAL} == {
        "calibration.position.accuracy_rel": 0.005,
        "calibration.pressure.accuracy_rel": 0.005,
        "calibration.pressure_cap.accuracy_rel": 0.005,
        "calibration.motor_speed.accuracy_rel": 0.002,
        "calibration.current.accuracy_rel": 0.01,
        "check_valve.cracking_tolerance_rel": 0.10,
        "fluid.reference_temperature_degC": 40.0,
        "fluid.viscosity_temperature_coeff_per_K": 0.03,
    }


def test_bundled_datasets_meet_the_strict_contract(capsys):
    raw = Path(__file__).resolve().parents[1] / "data" / "raw"
    assert main(["validate", str(raw)]) == 0
    assert "4 of 4 dataset(s) meet the raw-data contract" in capsys.readouterr().out


# --------------------------------------------------------------------------- spreadsheet CSVs


def test_byte_order_mark_is_read_with_a_warning(raw_examples, capsys):
    csv = raw_examples / "pump-example" / "speed_0459.csv"
    csv.write_bytes(b"\xef\xbb\xbf" + csv.read_bytes())
    checked = check_dataset(raw_examples / "pump-example")
    assert checked.ok, [str(p) for p in checked.problems]
    assert checked.tables["speed_0459.csv"].header[0] == "time_s"
    assert checked.warnings == ["speed_0459.csv: the file starts with a UTF-8 byte-order mark (as "
                                "spreadsheets write it); it was ignored"]
    assert main(["validate", str(raw_examples / "pump-example")]) == 0
    assert "warning: speed_0459.csv: the file starts with a UTF-8 byte-order mark" in (
        capsys.readouterr().out)


def test_semicolons_and_decimal_commas_are_read_with_a_warning(raw_examples):
    csv = raw_examples / "pump-example" / "speed_0459.csv"
    plain = check_dataset(raw_examples / "pump-example").tables["speed_0459.csv"]
    lines = csv.read_text().splitlines()
    csv.write_text("\n".join(ln.replace(",", ";").replace(".", ",") for ln in lines) + "\n")
    checked = check_dataset(raw_examples / "pump-example")
    assert checked.ok, [str(p) for p in checked.problems]
    table = checked.tables["speed_0459.csv"]
    assert table.header == plain.header
    np.testing.assert_array_equal(table.values, plain.values)
    assert checked.warnings == [
        "speed_0459.csv: the file uses ';' as separator and ',' as decimal mark (a spreadsheet "
        "export in a European locale); it was read as such (the contract asks for ',' separators "
        "and '.' decimals)"]


def test_tab_separated_file_is_refused_with_one_message(raw_examples):
    csv = raw_examples / "pump-example" / "speed_0459.csv"
    csv.write_text(csv.read_text().replace(",", "\t"))
    problems = [str(p) for p in check_dataset(raw_examples / "pump-example").problems]
    assert problems == [
        "dataset pump-example, file speed_0459.csv, line 1: the file is separated by tabs; the "
        "contract's CSV files are separated by ',' (re-export it as comma-separated values with "
        "'.' as decimal mark)"]


def test_quoted_names_and_values_read_as_plain_ones(raw_examples):
    """RFC 4180 quoting, as R's write.csv (quoted names) and pandas' QUOTE_ALL (quoted
    numbers too) write it, reads as the same table, without a warning."""
    csv = raw_examples / "pump-example" / "speed_0459.csv"
    plain = check_dataset(raw_examples / "pump-example").tables["speed_0459.csv"]
    lines = csv.read_text().splitlines()
    head = ",".join(f'"{c}"' for c in lines[0].split(","))
    rows = [",".join(f'"{c}"' for c in ln.split(",")) if k % 2 else ln for k, ln in enumerate(lines[1:])]
    csv.write_text("\n".join([head, *rows]) + "\n")
    checked = check_dataset(raw_examples / "pump-example")
    assert checked.ok, [str(p) for p in checked.problems]
    table = checked.tables["speed_0459.csv"]
    assert table.header == plain.header
    np.testing.assert_array_equal(table.values, plain.values)
    assert checked.warnings == []


def test_a_leading_row_number_column_is_named_as_such(raw_examples):
    """pandas' to_csv without index=False writes an unnamed row-number column first:
    the problem says so and how to write the file without it."""
    csv = raw_examples / "pump-example" / "speed_0459.csv"
    lines = csv.read_text().splitlines()
    csv.write_text("\n".join([f",{lines[0]}", *(f"{k},{ln}" for k, ln in enumerate(lines[1:]))]) + "\n")
    problems = [str(p) for p in check_dataset(raw_examples / "pump-example").problems]
    assert any("the first column must be time_s, not an unnamed column (the first column is a row "
               "number ahead of time_s: pandas' to_csv writes one unless told index=False" in p
               for p in problems), problems
