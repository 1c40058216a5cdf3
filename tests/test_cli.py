"""The hafo-id command as a lab engineer meets it (issue #17, item 5): no traceback for
a closed pipe, an unwritable output or bad --truth JSON; parameter and effect lists;
defaults in --help; the bench does not overwrite a recorded dataset."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

HAFO_ID = [sys.executable, "-c", "import sys; from hafo_id.cli import main; sys.exit(main())"]


def hafo_id(*args, cwd=None):
    return subprocess.run([*HAFO_ID, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})


@pytest.mark.slow
def test_closed_pipe_is_not_an_error():
    cmd = " ".join(f"'{a}'" for a in HAFO_ID) + " simulate --duration-s 2 | head -n 2"
    proc = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], capture_output=True, text=True)
    assert "Traceback" not in proc.stderr and "Error" not in proc.stderr, proc.stderr
    assert proc.stdout.startswith("time_s,")
    assert proc.returncode == 0


@pytest.mark.slow
def test_unwritable_output_is_one_line(tmp_path):
    proc = hafo_id("simulate", "--duration-s", "1", "-o", tmp_path / "no-such-folder" / "run.csv")
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hafo-id simulate: "), proc.stderr
    assert "non-existent directory" in lines[0] and str(tmp_path / "no-such-folder") in lines[0]
    (tmp_path / "locked").mkdir()
    proc = hafo_id("simulate", "--duration-s", "1", "-o", tmp_path / "locked")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == f"hafo-id simulate: {tmp_path / 'locked'}: Is a directory"


@pytest.mark.parametrize("bench", ["dynamometer", "pump_stand", "lift_test"])
def test_bad_truth_json_is_one_line(tmp_path, bench):
    proc = hafo_id("bench", bench, "--out", tmp_path, "--truth", "{current_limit: 3}")
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("--truth is not valid JSON: Expecting property name"), proc.stderr
    proc = hafo_id("bench", bench, "--out", tmp_path, "--truth", f"@{tmp_path / 'missing.json'}")
    assert "Traceback" not in proc.stderr and "cannot read it" in proc.stderr


@pytest.mark.parametrize("bench, cls", [("dynamometer", "MotorTruth"), ("pump_stand", "PumpTruth")])
def test_unknown_truth_keys_are_refused_for_every_bench(tmp_path, bench, cls):
    proc = hafo_id("bench", bench, "--out", tmp_path, "--truth", '{"no_such_key": 1}')
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert "unknown key(s) ['no_such_key']" in proc.stderr and cls in proc.stderr
    assert not any(tmp_path.iterdir())


def test_bench_does_not_overwrite_a_dataset_without_force(tmp_path):
    folder = tmp_path / "dyno-bench"
    folder.mkdir()
    (folder / "dataset.yaml").write_text("id: dyno-bench\n")
    proc = hafo_id("bench", "dynamometer", "--out", tmp_path)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr
    assert "already exists" in proc.stderr and "--force" in proc.stderr
    assert (folder / "dataset.yaml").read_text() == "id: dyno-bench\n"


def test_params_lists_names_units_defaults_and_ranges():
    proc = hafo_id("params", "--csv")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0] == "name,unit,default,range,meaning"
    from hafo_id.parameters import NAMES

    assert [line.split(",")[0] for line in lines[1:]] == list(NAMES)
    row = next(line for line in lines if line.startswith("pump_volumetric_efficiency,"))
    assert row.split(",")[1] == "1" and "(0, 1]" in row


def test_effects_lists_parameters_with_defaults_and_bounds():
    proc = hafo_id("effects", "--csv")
    assert proc.returncode == 0, proc.stderr
    from hafo_id.effects import get_effect, list_effects

    for name in list_effects():
        for p in get_effect(name).parameters:
            assert f"{name},{p.name},{p.unit},{p.value:.6g},\"[{p.lower:g}, {p.upper:g}]\"" in proc.stdout
    bad = hafo_id("effects", "no_such_effect")
    assert bad.returncode == 2 and "unknown effect 'no_such_effect'" in bad.stderr


@pytest.mark.parametrize("args", [["--help"], ["simulate", "--help"], ["bench", "lift_test", "--help"]])
def test_help_shows_defaults_and_no_markup(args):
    proc = hafo_id(*args)
    assert proc.returncode == 0
    assert "``" not in proc.stdout and ":mod:" not in proc.stdout
    if args[0] == "simulate":
        assert "--duration-s DURATION_S\n                        (default: 5.0)" in proc.stdout
    if args[0] == "bench":
        assert "(default: 0)" in proc.stdout  # --seed


def test_readme_directory_tip_works_as_written(tmp_path):
    """The README's --directory command, as written (a dry run, directories in tmp)."""
    root = Path(__file__).resolve().parents[1]
    text = (root / "README.md").read_text()
    block = next(b for b in text.split("```bash")[1:] if "--directory" in b.split("```")[0])
    cmd = block.split("```")[0].replace("\\\n", " ").split()
    where = {"/tmp/run": tmp_path / "run", "/tmp/p": tmp_path / "p", "/tmp/r": tmp_path / "r",
             "/lab/records": root / "data" / "raw", '"$PWD': root}
    pattern = re.compile("|".join(re.escape(k) + r"\b" for k in where))
    cmd = [pattern.sub(lambda m: str(where[m.group(0)]), a).rstrip('"') for a in cmd]
    assert cmd[0] == ".venv/bin/snakemake"
    proc = subprocess.run([sys.executable, "-m", "snakemake", *cmd[1:], "--dry-run"], cwd=root,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert (tmp_path / "run" / ".snakemake").is_dir()


@pytest.mark.parametrize("kind", ["dynamometer", "pump_stand", "lift_test", "gait"])
def test_new_dataset_template_has_every_key_and_validates_once_filled(tmp_path, kind):
    """Issue #17 item 5: a commented dataset.yaml with every key of the contract and a
    header-only CSV; with samples in the CSV it meets the contract."""
    from hafo_id.io.contract import LEAF, SCHEMA

    folder = tmp_path / f"my-{kind.replace('_', '-')}"
    proc = hafo_id("new-dataset", "--kind", kind, folder)
    assert proc.returncode == 0, proc.stderr
    text = (folder / "dataset.yaml").read_text()

    def keys(schema):
        for k, sub in schema.items():
            names = k.names() if hasattr(k, "names") else [str(k)]
            yield names
            if isinstance(sub, dict):
                yield from keys(sub)
            elif isinstance(sub, list):
                yield from keys(sub[0])
            else:
                assert sub is LEAF

    for names in keys(SCHEMA[kind]):
        assert any(re.search(rf"\b{re.escape(n)}:", text) for n in names), (kind, names)
    header = (folder / "run_01.csv").read_text().strip().split(",")
    assert header[0] == "time_s" and len((folder / "run_01.csv").read_text().splitlines()) == 1
    # a lift test names (or is the only one beside) its motor and pump datasets: make them too
    folders = [folder]
    if kind == "lift_test":
        for other in ("dynamometer", "pump_stand"):
            folders.append(tmp_path / f"my-{other.replace('_', '-')}")
            assert hafo_id("new-dataset", "--kind", other, folders[-1]).returncode == 0
    for f in folders:  # fill the CSV: small values inside any calibrated range
        head = (f / "run_01.csv").read_text().strip().split(",")
        rows = [",".join(head)] + [",".join([f"{i / 100:.2f}"] + [f"{0.05 + 0.001 * (i % 7):.4f}"] * (len(head) - 1))
                                   for i in range(200)]
        (f / "run_01.csv").write_text("\n".join(rows) + "\n")
    check = hafo_id("validate", tmp_path)
    assert check.returncode == 0, check.stdout + check.stderr
    assert f"{folder.name}: ok" in check.stdout
    again = hafo_id("new-dataset", "--kind", kind, folder)
    assert again.returncode == 1 and "already exists" in again.stderr


def _model_file(path: Path, with_model: bool = True) -> Path:
    import json

    from hafo_id.circuit.model_file import model_block
    from hafo_id.parameters import load_parameters

    final = {"effects": ["seal_friction"],
             "parameters": {"cylinder_leak_area_m2": {"value": 6.0e-8, "stderr": 1e-8, "unit": "m2"},
                            "sensor.pressure_gain_error": {"value": 0.02, "stderr": 0.01, "unit": "1"},
                            "seal_friction.F_coulomb_N": {"value": 15.0, "stderr": 2.0, "unit": "N"}}}
    doc = {"stage": "transient", "parameters": final["parameters"], "effects": final["effects"]}
    if with_model:
        doc["model"] = model_block(load_parameters("prototype"), final, [])
        assert doc["model"]["parameters"]["cylinder_leak_area_m2"] == 6.0e-8
        assert doc["model"]["effects"]["seal_friction"]["F_coulomb_N"] == 15.0
        assert doc["model"]["nuisances"] == {"sensor.pressure_gain_error": 0.02}
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.slow
def test_simulate_reads_an_identified_transient_json(tmp_path):
    """`simulate --parameters transient.json` simulates the identified model with its effects
    (the sensor.* nuisances are measurement and ignored); today's file without a model block
    is refused in one line saying what to do."""
    import pandas as pd

    ident = _model_file(tmp_path / "transient.json")
    out = tmp_path / "run.csv"
    proc = hafo_id("simulate", "--parameters", ident, "--duration-s", "2", "-o", out)
    assert proc.returncode == 0, proc.stderr
    plain = tmp_path / "plain.csv"
    assert hafo_id("simulate", "--duration-s", "2", "-o", plain).returncode == 0
    a, b = pd.read_csv(out), pd.read_csv(plain)
    assert len(a) == len(b) and not a["velocity_m_s"].equals(b["velocity_m_s"])  # leak and friction act
    old = _model_file(tmp_path / "old.json", with_model=False)
    proc = hafo_id("simulate", "--parameters", old, "--duration-s", "1")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr
    assert "no 'model' block" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    helptext = hafo_id("simulate", "--help").stdout
    assert "transient.json" in helptext and "sensor.*" in helptext and "ignored" in helptext
