"""Checking a raw dataset folder against the raw-data contract.

``check_dataset`` reads a dataset folder once, collects *every* problem (not only
the first), and returns the parsed metadata and tables so that ingestion does not
read the files again.  Each ``Problem`` names the dataset, the file, the line and
the column where they apply and says what is wrong in a lab engineer's words.

Nothing here writes anything; raw data are only ever read.
"""

from __future__ import annotations

import csv
import datetime as _dt
import difflib
import math
import re
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hafo_id.io import contract
from hafo_id.io.dataset import METADATA_UNITS, split_metadata_key
from hafo_id.io.units import ATM_PA, PSI_PA, UNITS, split_name
from hafo_id.io.yamlio import LineDict, YamlError, load_yaml

#: at most this many problems of one sort are listed per file; the rest are counted.
MAX_REPEATS = 10
#: the recorded travel may exceed the stated stroke by this fraction (noise, calibration).
TRAVEL_TOLERANCE = 0.01
#: oil temperatures a lift test can see (degC); the same range bounds T_ref.
OIL_TEMPERATURE_DEGC = (-40.0, 150.0)


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a dataset, located as precisely as possible."""

    dataset: str
    message: str
    file: str | None = None
    line: int | None = None
    column: str | None = None

    def __str__(self) -> str:
        where = [f"dataset {self.dataset}"]
        if self.file:
            where.append(f"file {self.file}")
        if self.line is not None:
            where.append(f"line {self.line}")
        if self.column:
            where.append(f"column {self.column}")
        return ", ".join(where) + ": " + self.message


class DatasetError(Exception):
    """A dataset does not meet the raw-data contract; ``problems`` lists why."""

    def __init__(self, dataset: str, problems: list[Problem]):
        self.dataset = dataset
        self.problems = list(problems)
        n = len(self.problems)
        head = f"dataset {dataset} does not meet the raw-data contract ({n} problem{'s' * (n != 1)}):"
        super().__init__("\n".join([head, *("  - " + str(p) for p in self.problems)]))


@dataclass
class Table:
    """A parsed CSV: header, values (rows x columns, float) and each row's line number."""

    file: str
    header: list[str]
    values: np.ndarray
    lines: np.ndarray

    def column(self, name: str) -> np.ndarray:
        return self.values[:, self.header.index(name)]


@dataclass
class Checked:
    """What ``check_dataset`` found: problems, warnings, and what it parsed."""

    dataset: str
    folder: Path
    problems: list[Problem] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    metadata: dict[str, Any] | None = None
    tables: dict[str, Table] = field(default_factory=dict)
    #: run file -> {contract quantity -> column name in that file}
    columns: dict[str, dict[str, str]] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.problems

    def raise_if_bad(self) -> None:
        if self.problems:
            raise DatasetError(self.dataset, self.problems)


class _Reporter:
    """Collects problems, folding long runs of the same complaint in one file."""

    def __init__(self, checked: Checked):
        self.checked = checked
        self._counts: dict[tuple, int] = defaultdict(int)

    def add(self, message, file=None, line=None, column=None, sort=None):
        key = (file, column, sort)
        if sort is not None:
            self._counts[key] += 1
            if self._counts[key] > MAX_REPEATS:
                return
        self.checked.problems.append(Problem(self.checked.dataset, message, file, line, column))

    def finish(self):
        for (file, column, sort), n in self._counts.items():
            if n > MAX_REPEATS:
                self.checked.problems.append(
                    Problem(
                        self.checked.dataset,
                        f"... and {n - MAX_REPEATS} more lines with the same problem ({sort})",
                        file,
                        None,
                        column,
                    )
                )


# --------------------------------------------------------------------------- discovery


def discover(raw_dir: str | Path) -> list[Path]:
    """Every folder directly in ``raw_dir`` that holds a ``dataset.yaml``, sorted."""
    raw_dir = Path(raw_dir)
    if not raw_dir.is_dir():
        return []
    return sorted(p for p in raw_dir.iterdir() if p.is_dir() and (p / "dataset.yaml").is_file())


def dataset_kinds(raw_dir: str | Path) -> dict[str, str | None]:
    """Folder name -> declared kind (``None`` where ``dataset.yaml`` does not parse)."""
    out: dict[str, str | None] = {}
    for folder in discover(raw_dir):
        try:
            meta = load_yaml(folder / "dataset.yaml")
        except (YamlError, OSError, UnicodeDecodeError):
            out[folder.name] = None
            continue
        out[folder.name] = meta.get("kind") if isinstance(meta, dict) else None
    return out


# --------------------------------------------------------------------------- CSV


def read_table(
    path: Path, rep: _Reporter, max_file_mb: float = contract.DEFAULT_MAX_FILE_MB
) -> Table | None:
    """Parse one CSV of the contract, reporting every problem it has.

    The file size is checked before anything is read, so a file far larger than
    any test record is refused without exhausting memory.
    """
    name = path.name
    size = path.stat().st_size
    if size > max_file_mb * 2**20:
        rep.add(
            f"the file is {size / 2**20:.0f} MiB, far larger than any test record "
            f"(the limit is {max_file_mb:g} MiB, set by max_file_mb in the configuration); "
            "it was not read",
            name,
        )
        return None
    if size == 0:
        rep.add("the file is empty", name)
        return None
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        line = path.read_bytes()[: exc.start].count(b"\n") + 1
        rep.add(f"the file is not UTF-8 text (byte {exc.start} cannot be decoded)", name, line)
        return None
    if text.startswith("\ufeff"):
        # spreadsheets write a byte-order mark; it is not part of the first column's name
        text = text[1:]
        rep.checked.warnings.append(
            f"{name}: the file starts with a UTF-8 byte-order mark (as spreadsheets write "
            "it); it was ignored"
        )
    lines = text.split("\n")
    ends_with_newline = text.endswith("\n")
    if ends_with_newline:
        lines.pop()
    header: list[str] | None = None
    header_line = 0
    sep = ","
    rows: list[list[str]] = []
    row_lines: list[int] = []
    for i, raw in enumerate(lines, start=1):
        s = raw.strip().rstrip("\r")
        if not s or s.startswith("#"):
            continue
        if header is None:
            sep = _separator(s)
            if sep == "\t":
                rep.add(
                    "the file is separated by tabs; the contract's CSV files are separated by "
                    "',' (re-export it as comma-separated values with '.' as decimal mark)",
                    name,
                    i,
                )
                return None
            header = [c.strip() for c in _cells(s, sep)]
            header_line = i
            continue
        rows.append(_cells(s, sep))
        row_lines.append(i)
    if header is None:
        rep.add("the file has no header row (only comments or blank lines)", name)
        return None
    if sep == ";" and not _semicolon_rows(rows, row_lines, name, rep):
        return None
    seen: set[str] = set()
    for col in header:
        if col == "":
            rep.add("the header has an empty column name", name, header_line)
        elif col in seen:
            rep.add(f"the column {col} appears twice in the header", name, header_line, col)
        seen.add(col)
    if not rows:
        rep.add("the file has a header but no data rows", name, header_line)
        return None
    ncol = len(header)
    if sep == "," and all(len(cells) > ncol for cells in rows):
        rep.add(
            f"no data line has as many values as the header has columns ({ncol}; line "
            f"{row_lines[0]} has {len(rows[0])}): if the numbers use ',' as decimal mark "
            "(a spreadsheet export in a European locale), re-export the file with '.' as "
            "decimal mark",
            name,
            header_line,
        )
        return None
    values = np.full((len(rows), ncol), np.nan)
    keep = np.ones(len(rows), dtype=bool)
    last = len(rows) - 1
    for r, (cells, line) in enumerate(zip(rows, row_lines, strict=True)):
        if len(cells) != ncol:
            keep[r] = False
            if r == last and not ends_with_newline and len(cells) < ncol:
                rep.add(
                    f"the last line is cut short ({len(cells)} of {ncol} values): "
                    "the file looks truncated, perhaps it was copied before the recording ended",
                    name,
                    line,
                )
            else:
                rep.add(
                    f"the line has {len(cells)} values but the header has {ncol} columns",
                    name,
                    line,
                    sort="wrong number of values",
                )
            continue
        for c, cell in enumerate(cells):
            cell = cell.strip()
            col = header[c]
            if cell == "":
                rep.add("the cell is empty", name, line, col, sort="empty cell")
                continue
            try:
                v = float(cell)
            except ValueError:
                rep.add(f"{cell!r} is not a number", name, line, col, sort="not a number")
                continue
            if math.isnan(v):
                rep.add(
                    "the value is NaN (not a number): a gap in the record?",
                    name,
                    line,
                    col,
                    sort="NaN",
                )
            elif math.isinf(v):
                rep.add("the value is infinite", name, line, col, sort="infinite")
            values[r, c] = v
    return Table(name, header, values[keep], np.asarray(row_lines)[keep])


def _cells(line: str, sep: str) -> list[str]:
    """The fields of one line.  A field may be quoted as RFC 4180 allows (R's
    ``write.csv``, pandas with ``quoting=csv.QUOTE_ALL`` and many loggers quote the
    header's names): ``"time_s","position_V"`` reads as ``time_s``, ``position_V``."""
    if '"' not in line:
        return line.split(sep)
    return next(csv.reader([line], delimiter=sep, quotechar='"', skipinitialspace=True))


def _separator(header: str) -> str:
    """The separator a header line uses: ',' (the contract), or ';' / tab (spreadsheets)."""
    if "," in header:
        return ","
    if ";" in header:
        return ";"
    if "\t" in header:
        return "\t"
    return ","


_EUROPEAN = "';' as separator and ',' as decimal mark (a spreadsheet export in a European locale)"


def _semicolon_rows(rows: list[list[str]], row_lines: list[int], name: str, rep: _Reporter) -> bool:
    """Read a ';'-separated file in place: decimal commas become points where that is
    unambiguous.  Returns False (after one clear problem) where it is not."""
    comma = next((k for k, cells in enumerate(rows) if any("," in c for c in cells)), None)
    point = next((k for k, cells in enumerate(rows) if any("." in c for c in cells)), None)
    if comma is not None and point is not None:
        rep.add(
            f"the file uses ';' as separator and both ',' (line {row_lines[comma]}) and '.' "
            f"(line {row_lines[point]}) in its numbers, so its decimal mark is ambiguous "
            "(a spreadsheet export that groups thousands?); re-export it with ',' separators "
            "and '.' decimals",
            name,
            row_lines[comma],
        )
        return False
    if comma is not None:
        for cells in rows:
            cells[:] = [c.replace(",", ".") for c in cells]
        rep.checked.warnings.append(
            f"{name}: the file uses {_EUROPEAN}; it was read as such (the contract asks for "
            "',' separators and '.' decimals)"
        )
    else:
        rep.checked.warnings.append(
            f"{name}: the file uses ';' as separator (a spreadsheet export); it was read as "
            "such (the contract asks for ',' separators)"
        )
    return True


def _check_time(table: Table, rep: _Reporter, first: str) -> None:
    t = table.column(first)
    lines = table.lines
    ok = np.isfinite(t)
    t_ok, lines_ok = t[ok], lines[ok]
    if t_ok.size < 2:
        return
    dt = np.diff(t_ok)
    unit = first.rsplit("_", 1)[-1]
    unit = "%" if unit == "percent" else unit
    problems = {  # sort -> (where, what the line says)
        "time goes backwards": (dt < 0, lambda k: f"{first} goes backwards ({t_ok[k + 1]:g} {unit} "
                                                  f"after {t_ok[k]:g} {unit})"),
        "time repeats": (dt == 0, lambda k: f"{first} repeats {t_ok[k]:g} {unit} "
                                            "(the line before has the same time)"),
    }
    for sort, (where, text) in problems.items():
        for k in np.flatnonzero(where):
            rep.add(text(k), table.file, int(lines_ok[k + 1]), first, sort=sort)


# --------------------------------------------------------------------------- metadata


def _number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _line(node, key=None) -> int | None:
    if isinstance(node, LineDict):
        return node.line_of(key) if key is not None else node.line
    return None


def _check_numbers(node, path: str, rep: _Reporter, parent=None, key=None) -> None:
    """Every unit-suffixed key must hold numbers; areas, volumes ... must be positive."""
    if isinstance(node, dict):
        for k, v in node.items():
            sub = f"{path}.{k}" if path else str(k)
            parts = split_metadata_key(k) if isinstance(k, str) else None
            if parts is not None:
                _check_quantity(v, sub, parts[0], rep, _line(node, k))
            _check_numbers(v, sub, rep, node, k)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _check_numbers(v, f"{path}[{i}]", rep, parent, key)


_POSITIVE = ("area", "displacement", "density", "viscosity", "bulk_modulus", "volume",
             "stroke", "mass", "diameter", "length", "sample_rate", "stride_time", "cadence",
             "speed_command", "load", "supply_voltage", "nominal_voltage", "dwell")
#: quantities that may be zero but not negative.
_NON_NEGATIVE = ("cracking", "command_start")


def _check_quantity(value, path, quantity, rep, line) -> None:
    vals = value if isinstance(value, list) else list(value.values()) if isinstance(value, dict) else [value]
    for v in vals:
        if isinstance(v, dict | list):
            continue
        if not _number(v):
            rep.add(f"dataset.yaml key {path}: {v!r} is not a number", "dataset.yaml", line)
            return
        if not math.isfinite(v):
            rep.add(f"dataset.yaml key {path}: {v!r} is not a finite number", "dataset.yaml", line)
            return
        leaf = quantity.rsplit(".", 1)[-1]

        def named(words, leaf=leaf):
            return any(leaf.startswith(p) or leaf.endswith(p) or f"_{p}" in leaf for p in words)

        if named(_POSITIVE) and v <= 0:
            rep.add(
                f"dataset.yaml key {path}: {v:g} is not physically possible (it must be positive)",
                "dataset.yaml",
                line,
            )
        elif named(_NON_NEGATIVE) and v < 0:
            rep.add(
                f"dataset.yaml key {path}: {v:g} is not physically possible (it must be zero or "
                "positive)",
                "dataset.yaml",
                line,
            )


def _require(node, key, where, rep, kind_text="") -> Any:
    if not isinstance(node, dict) or key not in node:
        what = f"{where}.{key}" if where else key
        rep.add(
            f"dataset.yaml has no {what}{kind_text}",
            "dataset.yaml",
            _line(node),
        )
        return None
    return node[key]


def _find_key(node, prefix: str, category: str | None = None):
    """The key of ``node`` that is ``<prefix>_<unit>``: (key, value, SI factor) or None."""
    if not isinstance(node, dict):
        return None
    for k, v in node.items():
        if not isinstance(k, str):
            continue
        parts = split_name(k)
        if parts and parts[0] == prefix and (category is None or parts[1].quantity == category):
            return k, v, parts[1].factor
        mparts = split_metadata_key(k)
        if mparts and mparts[0] == prefix and category is None:
            return k, v, mparts[2]
    return None


def _schema_entry(schema: dict, key) -> tuple[Any, Any] | None:
    """The (schema key, sub-schema) that a ``dataset.yaml`` key matches, or ``None``."""
    if isinstance(key, str) and key in schema:
        return key, schema[key]
    if isinstance(key, str):
        for sk, sub in schema.items():
            if isinstance(sk, contract.UnitKey | contract.SlopeKey) and key in sk.names():
                return sk, sub
    return None


def _key_names(schema: dict) -> list[str]:
    return [n for sk in schema for n in (sk.names() if not isinstance(sk, str) else [sk])]


def _keys_text(schema: dict) -> str:
    return ", ".join(sk if isinstance(sk, str) else sk.text() for sk in schema)


def _unknown_key(key, path: str, parent: str, schema: dict, kind: str) -> str:
    text = str(key)
    for sk in schema:
        if isinstance(sk, contract.UnitKey) and text.startswith(sk.prefix + "_"):
            unit = text[len(sk.prefix) + 1 :]
            if unit in UNITS or unit in METADATA_UNITS:
                return (f"dataset.yaml key {path}: {unit} is not a unit of {sk.prefix} "
                        f"(it takes {', '.join(sk.units)})")
    close = difflib.get_close_matches(text, _key_names(schema), n=1, cutoff=0.75)
    head = f"dataset.yaml key {path} is not in the raw-data contract"
    if close:
        return f"{head}; did you mean {close[0]}?"
    where = f"the keys of {parent}" if parent else "the top-level keys"
    return f"{head}; {where} in a {kind} dataset are {_keys_text(schema)}"


def _check_keys(node: dict, schema: dict, path: str, rep: _Reporter, kind: str) -> None:
    """Every key of ``node`` must be one of ``schema`` (contract.SCHEMA), recursively."""
    seen: dict[Any, str] = {}
    for key, value in node.items():
        sub_path = f"{path}.{key}" if path else str(key)
        line = _line(node, key)
        entry = _schema_entry(schema, key)
        if entry is None:
            rep.add(_unknown_key(key, sub_path, path, schema, kind), "dataset.yaml", line)
            continue
        sk, sub = entry
        if sk in seen:
            rep.add(f"dataset.yaml keys {seen[sk]} and {sub_path} state the same quantity "
                    "twice; keep one", "dataset.yaml", line)
        seen[sk] = sub_path
        if sub is contract.LEAF:
            continue
        if isinstance(sub, list):
            if isinstance(value, list):  # the runs; other shapes are reported with the runs
                for i, item in enumerate(value):
                    if isinstance(item, dict):
                        _check_keys(item, sub[0], f"{sub_path}[{i}]", rep, kind)
            continue
        if not isinstance(value, dict):
            what = "is empty" if value is None else f"is {value!r}"
            rep.add(f"dataset.yaml key {sub_path} {what}, but it must be a mapping of keys "
                    f"({_keys_text(sub)})", "dataset.yaml", line)
            continue
        _check_keys(value, sub, sub_path, rep, kind)


def _check_generator(meta, rep: _Reporter) -> None:
    gen = meta.get("generator")
    if not isinstance(gen, dict):
        return
    for key in ("name", "version", "source_sha256"):
        if key not in gen:
            rep.add(f"generator has no {key} (generator: {{name, version, source_sha256}} "
                    "records the program that wrote the dataset)", "dataset.yaml", _line(gen))
        elif not isinstance(gen[key], str):
            rep.add(f"generator.{key} must be text, not {gen[key]!r} (put it in quotes)",
                    "dataset.yaml", _line(gen, key))
    sha = gen.get("source_sha256")
    if isinstance(sha, str) and not re.fullmatch(r"[0-9a-f]{64}", sha):
        rep.add(f"generator.source_sha256 {sha!r} is not a SHA-256 (64 lowercase hexadecimal "
                "digits)", "dataset.yaml", _line(gen, "source_sha256"))


def _check_optional_values(meta, rep: _Reporter) -> None:
    """The optional lift-test numbers of contract.LIFT_OPTIONAL: numbers in their range."""
    for spec in contract.LIFT_OPTIONAL:
        parent = meta
        for part in spec.path[:-1]:
            parent = parent.get(part) if isinstance(parent, dict) else None
        if not isinstance(parent, dict) or spec.path[-1] not in parent:
            continue
        v = parent[spec.path[-1]]
        line = _line(parent, spec.path[-1])
        if not _number(v) or not math.isfinite(v):
            if split_metadata_key(spec.path[-1]) is None:  # else _check_numbers says it
                rep.add(f"dataset.yaml key {spec.key}: {v!r} is not a number", "dataset.yaml",
                        line)
        elif not spec.possible(v):
            rep.add(f"dataset.yaml key {spec.key}: {v:g} is not possible: {spec.description} "
                    f"must satisfy {spec.range_text()}", "dataset.yaml", line)


def _check_metadata(meta, folder: Path, rep: _Reporter, known: dict[str, str | None]) -> None:
    for key in contract.COMMON_KEYS:
        _require(meta, key, "", rep, " (every dataset needs id, kind, description, date and runs)")
    ds_id = meta.get("id")
    if ds_id is not None:
        if not isinstance(ds_id, str) or not contract.DATASET_ID.match(ds_id):
            rep.add(
                f"the id {ds_id!r} may hold only lowercase letters, digits, - and _",
                "dataset.yaml",
                _line(meta, "id"),
            )
        if ds_id != folder.name:
            rep.add(
                f"the id {ds_id!r} is not the folder name {folder.name!r}; they must be equal",
                "dataset.yaml",
                _line(meta, "id"),
            )
    date = meta.get("date")
    if date is not None and not isinstance(date, _dt.date):
        try:
            _dt.date.fromisoformat(str(date))
        except ValueError:
            rep.add(
                f"the date {date!r} is not an ISO date (YYYY-MM-DD)",
                "dataset.yaml",
                _line(meta, "date"),
            )
    kind = meta.get("kind")
    if kind is not None and kind not in contract.KINDS:
        rep.add(
            f"the kind {kind!r} is unknown; it must be one of {', '.join(contract.KINDS)}",
            "dataset.yaml",
            _line(meta, "kind"),
        )
    if kind in contract.SCHEMA:
        _check_keys(meta, contract.SCHEMA[kind], "", rep, kind)
    _check_generator(meta, rep)
    _check_numbers(meta, "", rep)
    runs = meta.get("runs")
    if runs is not None:
        if not isinstance(runs, list) or not runs:
            rep.add("runs must be a list with one entry per CSV file", "dataset.yaml", _line(meta, "runs"))
        else:
            files: set[str] = set()
            for i, run in enumerate(runs):
                if not isinstance(run, dict) or "file" not in run:
                    rep.add(f"runs[{i}] has no file", "dataset.yaml", _line(run) or _line(meta, "runs"))
                    continue
                f = run["file"]
                if not isinstance(f, str) or not f.endswith(".csv") or "/" in f or "\\" in f:
                    rep.add(f"runs[{i}].file {f!r} must name a .csv file in the dataset folder",
                            "dataset.yaml", _line(run, "file"))
                    continue
                if f in files:
                    rep.add(f"runs[{i}].file {f} is listed twice", "dataset.yaml", _line(run, "file"))
                files.add(f)
                if kind in contract.RUN_KEYS:
                    for prefix, category in contract.RUN_KEYS[kind]:
                        found = _find_key(run, prefix, category)
                        if found is None:
                            rep.add(
                                f"runs[{i}] ({f}) has no {prefix}_<unit> (e.g. {prefix}_"
                                f"{_example_unit(category)}), which a {kind} run needs",
                                "dataset.yaml",
                                _line(run),
                            )
                if kind == "dynamometer" and run.get("direction") not in ("cw", "ccw"):
                    rep.add(
                        f"runs[{i}] ({f}) direction must be cw or ccw, not {run.get('direction')!r}",
                        "dataset.yaml",
                        _line(run, "direction") if "direction" in run else _line(run),
                    )
    if kind == "pump_stand":
        pump = _require(meta, "pump", "", rep, " (the pump tested, with its displacement)")
        if isinstance(pump, dict) and _find_key(pump, "displacement") is None:
            rep.add("dataset.yaml has no pump.displacement_<unit> (e.g. displacement_cc_rev)",
                    "dataset.yaml", _line(pump))
    if kind == "lift_test":
        _check_lift_metadata(meta, rep, known, folder.name)
    if kind == "gait":
        subject = _require(meta, "subject", "", rep, " (with mass_kg)")
        if isinstance(subject, dict) and _find_key(subject, "mass") is None:
            rep.add("dataset.yaml has no subject.mass_kg", "dataset.yaml", _line(subject))


def _example_unit(category: str) -> str:
    return {"speed": "rpm", "force": "lbf", "time": "s"}.get(category, "SI")


#: the lift test's voltage channels: calibration entry, quantity it turns the voltage into.
_VOLTAGE_SENSORS = (("position", "position"), ("pressure", "pressure"), ("pressure_cap", "pressure"))


def _check_lift_metadata(meta, rep, known, own_id) -> None:
    _check_optional_values(meta, rep)
    cyl = _require(meta, "cylinder", "", rep, " (areas and stroke of the cylinder)")
    if isinstance(cyl, dict):
        for key in ("area_cap", "area_rod", "stroke"):
            if _find_key(cyl, key) is None:
                rep.add(f"dataset.yaml has no cylinder.{key}_<unit>", "dataset.yaml", _line(cyl))
        cap, rod = _find_key(cyl, "area_cap"), _find_key(cyl, "area_rod")
        if cap and rod and _number(cap[1]) and _number(rod[1]) and cap[1] * cap[2] <= rod[1] * rod[2]:
            rep.add("cylinder: the rod-side area must be smaller than the cap area "
                    "(the rod takes up part of the piston)", "dataset.yaml", _line(cyl))
    fluid = _require(meta, "fluid", "", rep, " (density, viscosity and bulk modulus of the oil)")
    if isinstance(fluid, dict) and _find_key(fluid, "density") is None:
        rep.add("dataset.yaml has no fluid.density_kg_m3", "dataset.yaml", _line(fluid))
    cv = _require(meta, "check_valve", "", rep, " (cracking pressures)")
    if isinstance(cv, dict) and _find_key(cv, "cap_cracking") is None:
        rep.add("dataset.yaml has no check_valve.cap_cracking_<unit>", "dataset.yaml", _line(cv))
    cal = meta.get("calibration")
    if not isinstance(cal, dict):
        rep.add(
            "dataset.yaml has no calibration: the potentiometer and pressure-transducer "
            "voltages cannot be turned into position and pressure without it",
            "dataset.yaml",
            _line(meta, "calibration") if "calibration" in meta else _line(meta),
        )
    else:
        for sensor, qty in _VOLTAGE_SENSORS:
            c = cal.get(sensor)
            if sensor == "pressure_cap" and c is None:
                continue  # optional: needed only by a file with a pressure_cap_V column
            if not isinstance(c, dict):
                rep.add(f"dataset.yaml has no calibration.{sensor}", "dataset.yaml", _line(cal))
                continue
            if not _number(c.get("volts_at_zero")):
                rep.add(f"calibration.{sensor} has no numeric volts_at_zero", "dataset.yaml", _line(c))
            slope = calibration_slope(c, qty)
            if slope is None:
                rep.add(
                    f"calibration.{sensor} has no <unit>_per_volt slope "
                    f"({'mm_per_volt' if qty == 'position' else 'psi_per_volt'})",
                    "dataset.yaml",
                    _line(c),
                )
            elif slope == 0:
                rep.add(f"calibration.{sensor}: the slope is zero", "dataset.yaml", _line(c))
    char = meta.get("characterization")
    others = {k: v for k, v in known.items() if k != own_id}
    for part, kind in (("motor", "dynamometer"), ("pump", "pump_stand")):
        if isinstance(char, dict) and part in char:
            ref = char[part]
            if ref not in others:
                rep.add(
                    f"characterization.{part} names the dataset {ref!r}, which is not in the raw "
                    f"directory (there are: {', '.join(sorted(others)) or 'none'})",
                    "dataset.yaml",
                    _line(char, part),
                )
            elif others[ref] != kind:
                rep.add(
                    f"characterization.{part} names {ref!r}, a {others[ref]} dataset; "
                    f"it must be a {kind} dataset",
                    "dataset.yaml",
                    _line(char, part),
                )
        else:
            candidates = sorted(k for k, v in others.items() if v == kind)
            if len(candidates) != 1:
                rep.add(
                    f"characterization.{part} is left out, so it must be the only {kind} "
                    f"dataset in the raw directory, but there are {len(candidates)}"
                    + (f" ({', '.join(candidates)}): name one" if candidates else ""),
                    "dataset.yaml",
                    _line(char) if isinstance(char, dict) else _line(meta),
                )


def resolve_characterization(meta: dict, known: dict[str, str | None]) -> dict[str, str]:
    """The motor and pump dataset ids a lift test refers to (after validation)."""
    char = meta.get("characterization") or {}
    out = {}
    for part, kind in (("motor", "dynamometer"), ("pump", "pump_stand")):
        if part in char:
            out[part] = char[part]
        else:
            candidates = sorted(k for k, v in known.items() if v == kind and k != meta.get("id"))
            if len(candidates) == 1:
                out[part] = candidates[0]
    return out


def calibration_slope(cal: dict, quantity: str) -> float | None:
    """The SI slope (SI unit per volt) of a ``<unit>_per_volt`` calibration entry."""
    for key, value in cal.items():
        if isinstance(key, str) and key.endswith("_per_volt") and _number(value):
            unit = UNITS.get(key[: -len("_per_volt")])
            if unit is not None and unit.quantity == quantity:
                return float(value) * unit.factor
    return None


# --------------------------------------------------------------------------- columns


def _match_columns(table: Table, kind: str, rep: _Reporter) -> dict[str, str]:
    """Map each contract quantity of ``kind`` to the file's column; report what is off."""
    found: dict[str, str] = {}
    for col in table.header:
        parts = split_name(col)
        if parts is None:
            base = col.split("_")[0]
            known_q = max((q for q in contract.QUANTITY_CATEGORY if col.startswith(q + "_")),
                          key=len, default=None)
            if known_q is not None or base in contract.QUANTITY_CATEGORY:
                q = known_q or base
                cat = contract.QUANTITY_CATEGORY[q]
                allowed = [u.suffix for u in UNITS.values() if u.quantity == cat]
                unit = col[len(q) + 1 :] if col.startswith(q + "_") else ""
                rep.add(
                    f"the unit {unit!r} of column {col} is not in the contract's vocabulary "
                    f"({cat}: {', '.join(allowed)})",
                    table.file,
                    None,
                    col,
                )
            else:
                rep.checked.warnings.append(
                    f"{table.file}: column {col} ends in no unit of the contract; it is ignored"
                )
            continue
        quantity, unit = parts
        spec_q = quantity
        for spec in contract.COLUMNS.get(kind, ()):
            if quantity == spec.quantity:
                if unit.quantity not in spec.categories:
                    rep.add(
                        f"column {col}: {unit.suffix} is a unit of {unit.quantity}, but "
                        f"{spec.quantity} in a {kind} record is measured in "
                        + " or ".join(spec.categories),
                        table.file,
                        None,
                        col,
                    )
                elif spec_q in found:
                    rep.add(
                        f"two columns hold {spec_q}: {found[spec_q]} and {col}",
                        table.file,
                        None,
                        col,
                    )
                else:
                    found[spec_q] = col
    for spec in contract.COLUMNS.get(kind, ()):
        if spec.required and spec.quantity not in found:
            example = next(u.suffix for u in UNITS.values() if u.quantity == spec.categories[0])
            rep.add(
                f"the required column {spec.quantity}_<unit> (e.g. {spec.quantity}_{example}) "
                f"is missing; the header is: {', '.join(table.header)}",
                table.file,
                None,
                None,
            )
    return found


# --------------------------------------------------------------------------- physics


def _check_values(table: Table, kind: str, cols: dict[str, str], meta: dict, rep: _Reporter) -> None:
    def each(mask, message, col, sort):
        for k in np.flatnonzero(mask):
            rep.add(message(k), table.file, int(table.lines[k]), col, sort=sort)

    if kind == "pump_stand" and "pressure" in cols:
        col = cols["pressure"]
        p = table.column(col) * split_name(col)[1].factor
        each(
            p < -ATM_PA,
            lambda k: f"gauge pressure {table.column(col)[k]:g} {split_name(col)[1].suffix} is "
            "below -1 atm, which is "
            "physically impossible (a transducer fault or a wrong unit?)",
            col,
            "pressure below -1 atm",
        )
    if kind == "lift_test":
        cal = meta.get("calibration") if isinstance(meta.get("calibration"), dict) else {}
        cyl = meta.get("cylinder") if isinstance(meta.get("cylinder"), dict) else {}
        pos_cal = cal.get("position")
        stroke = _find_key(cyl, "stroke")
        if "position" in cols and isinstance(pos_cal, dict) and stroke and _number(stroke[1]):
            slope = calibration_slope(pos_cal, "position")
            v0 = pos_cal.get("volts_at_zero")
            if slope and _number(v0):
                col = cols["position"]
                v = table.column(col)
                x = (v - v0) * slope
                stroke_m = stroke[1] * stroke[2]
                margin = 0.05 * stroke_m
                lo_v = v0 + min(-margin / slope, (stroke_m + margin) / slope)
                hi_v = v0 + max(-margin / slope, (stroke_m + margin) / slope)
                outside = (x < -margin) | (x > stroke_m + margin)
                each(
                    outside,
                    lambda k: f"potentiometer voltage {v[k]:g} V is outside its calibrated range "
                    f"({lo_v:.3g} to {hi_v:.3g} V covers the {stroke_m * 1e3:g} mm stroke): "
                    "check the calibration or the wiring",
                    col,
                    "position voltage out of range",
                )
                xs = x[np.isfinite(x)]
                travel = float(xs.max() - xs.min()) if xs.size else 0.0
                # (samples beyond the stroke are listed above; this catches the rest)
                if not outside.any() and travel > (1.0 + TRAVEL_TOLERANCE) * stroke_m:
                    rep.add(
                        f"the piston travels {travel * 1e3:.1f} mm in this record (position "
                        f"{xs.min() * 1e3:.1f} to {xs.max() * 1e3:.1f} mm after calibration), "
                        f"more than the cylinder's stroke of {stroke_m * 1e3:g} mm "
                        f"(cylinder.{stroke[0]} in dataset.yaml): the stroke or the position "
                        "calibration is wrong",
                        table.file,
                        None,
                        col,
                    )
        for sensor, what in (("pressure", "pressure-transducer"),
                             ("pressure_cap", "cap-side pressure-transducer")):
            p_cal = cal.get(sensor)
            if sensor in cols and not isinstance(p_cal, dict):
                if sensor == "pressure_cap":
                    rep.add(
                        f"the file has a cap-side pressure column {cols[sensor]} but dataset.yaml "
                        "has no calibration.pressure_cap (volts_at_zero and psi_per_volt) to turn "
                        "its voltage into pressure",
                        table.file,
                        None,
                        cols[sensor],
                    )
                continue
            if sensor not in cols:
                continue
            slope = calibration_slope(p_cal, "pressure")
            v0 = p_cal.get("volts_at_zero")
            if slope and _number(v0):
                col = cols[sensor]
                v = table.column(col)
                p = (v - v0) * slope
                each(
                    p < -ATM_PA,
                    lambda k, v=v, p=p, v0=v0, what=what: f"{what} voltage {v[k]:g} V gives "
                    f"{p[k] / PSI_PA:.1f} psi gauge, below -1 atm: outside the transducer's "
                    f"calibrated range (volts_at_zero {v0:g} V); check the calibration",
                    col,
                    f"{sensor} voltage out of range",
                )
        if "temperature" in cols:
            col = cols["temperature"]
            temp = table.column(col)
            each(
                (temp < OIL_TEMPERATURE_DEGC[0]) | (temp > OIL_TEMPERATURE_DEGC[1]),
                lambda k: f"oil temperature {temp[k]:g} degC is outside what a hydraulic test "
                f"can see ({OIL_TEMPERATURE_DEGC[0]:g} to {OIL_TEMPERATURE_DEGC[1]:g} degC): "
                "a thermocouple fault?",
                col,
                "temperature out of range",
            )
        for sensor, _qty in _VOLTAGE_SENSORS:
            c = cal.get(sensor)
            rng = c.get("range_V") if isinstance(c, dict) else None
            if sensor in cols and isinstance(rng, list) and len(rng) == 2 and all(map(_number, rng)):
                col = cols[sensor]
                v = table.column(col)
                each(
                    (v < rng[0]) | (v > rng[1]),
                    lambda k, v=v, rng=rng: f"transducer voltage {v[k]:g} V is outside its "
                    f"calibrated range {rng[0]:g} to {rng[1]:g} V",
                    col,
                    "voltage outside range_V",
                )
    rate = meta.get("sample_rate_Hz")
    first = table.header[0] if table.header else None
    if _number(rate) and rate > 0 and first == "time_s" and table.values.shape[0] > 10:
        dt = np.diff(table.column("time_s"))
        dt = dt[np.isfinite(dt) & (dt > 0)]
        if dt.size:
            measured = 1.0 / float(np.median(dt))
            if abs(measured - rate) > 0.05 * rate:
                rep.add(
                    f"the timestamps say {measured:.4g} Hz (median step {np.median(dt) * 1e3:.4g} ms) "
                    f"but dataset.yaml declares sample_rate_Hz: {rate:g}",
                    table.file,
                    None,
                    "time_s",
                )


def _check_command_start(run: dict, i: int, table: Table, rep: _Reporter) -> None:
    """The motor must be commanded inside the record."""
    found = _find_key(run, "command_start", "time")
    t = table.column("time_s")
    t = t[np.isfinite(t)]
    if found is None or not _number(found[1]) or not t.size:
        return
    key, value, factor = found
    start_s, end_s = float(value) * factor, float(t.max())
    if start_s >= end_s:
        rep.add(
            f"runs[{i}] ({run['file']}) {key}: {value:g} s is at or after the end of the record "
            f"({end_s:g} s), so the motor is never commanded in it",
            "dataset.yaml",
            _line(run, key),
        )


# --------------------------------------------------------------------------- entry


def check_dataset(
    folder: str | Path,
    known: dict[str, str | None] | None = None,
    max_file_mb: float = contract.DEFAULT_MAX_FILE_MB,
) -> Checked:
    """Check one dataset folder against the contract and parse it.

    ``known`` maps the ids of the datasets in the same raw directory to their kinds
    (for lift tests' ``characterization``); by default it is read from the folder's
    parent.  Every problem found is in ``Checked.problems``.
    """
    folder = Path(folder)
    checked = Checked(dataset=folder.name, folder=folder)
    rep = _Reporter(checked)
    if known is None:
        known = dataset_kinds(folder.parent)
    yaml_path = folder / "dataset.yaml"
    if not yaml_path.is_file():
        rep.add("the folder has no dataset.yaml", None)
        rep.finish()
        return checked
    try:
        meta = load_yaml(yaml_path)
    except YamlError as exc:
        rep.add(str(exc), "dataset.yaml", exc.line)
        rep.finish()
        return checked
    except UnicodeDecodeError:
        rep.add("dataset.yaml is not UTF-8 text", "dataset.yaml")
        rep.finish()
        return checked
    if not isinstance(meta, dict):
        rep.add("dataset.yaml must be a mapping of keys (id, kind, ...), not a "
                f"{type(meta).__name__}", "dataset.yaml", 1)
        rep.finish()
        return checked
    checked.metadata = meta
    _check_metadata(meta, folder, rep, known)
    kind = meta.get("kind")
    runs = meta.get("runs") if isinstance(meta.get("runs"), list) else []
    for i, run in enumerate(runs):
        if not isinstance(run, dict) or not isinstance(run.get("file"), str):
            continue
        fname = run["file"]
        path = folder / fname
        if not path.is_file():
            rep.add(
                f"the run file {fname} listed in dataset.yaml is missing from the folder",
                fname,
            )
            continue
        table = read_table(path, rep, max_file_mb)
        if table is None:
            continue
        first = table.header[0]
        allowed_first = ("time_s", "gait_percent") if kind == "gait" else ("time_s",)
        if first not in allowed_first:
            index_hint = ""
            if first in ("", "index", "Unnamed: 0") and len(table.header) > 1 \
                    and table.header[1] in allowed_first:
                index_hint = (
                    f" (the first column is a row number ahead of {table.header[1]}: pandas' "
                    "to_csv writes one unless told index=False, R's write.csv unless told "
                    "row.names=FALSE; write the file without it)"
                )
            rep.add(
                f"the first column must be {' or '.join(allowed_first)}, not {first or 'an unnamed column'}"
                + index_hint,
                fname,
                None,
                first,
            )
        else:
            _check_time(table, rep, first)
            if kind == "lift_test":
                _check_command_start(run, i, table, rep)
            if first == "gait_percent" and not (
                _find_key(meta, "stride_time") or _find_key(meta, "cadence")
            ):
                rep.add(
                    "the record is over gait_percent, so dataset.yaml needs stride_time_s or "
                    "cadence_steps_min to give it a time base",
                    "dataset.yaml",
                    _line(meta),
                )
        if kind in contract.COLUMNS:
            cols = _match_columns(table, kind, rep)
            checked.columns[fname] = cols
            _check_values(table, kind, cols, meta, rep)
        checked.tables[fname] = table
    extra = sorted(
        p.name for p in folder.glob("*.csv") if p.name not in {r.get("file") for r in runs if isinstance(r, dict)}
    )
    for name in extra:
        checked.warnings.append(f"{name} is in the folder but not listed in dataset.yaml; it is ignored")
    rep.finish()
    return checked


def check_path(path: str | Path, max_file_mb: float = contract.DEFAULT_MAX_FILE_MB) -> list[Checked]:
    """Check a dataset folder, or every dataset folder of a raw directory."""
    path = Path(path)
    if (path / "dataset.yaml").is_file():
        return [check_dataset(path, max_file_mb=max_file_mb)]
    folders = discover(path)
    known = dataset_kinds(path)
    return [check_dataset(f, known, max_file_mb) for f in folders]


def sha256_of(path: Path) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


__all__ = [
    "Checked",
    "DatasetError",
    "Problem",
    "Table",
    "check_dataset",
    "check_path",
    "discover",
    "dataset_kinds",
    "resolve_characterization",
    "calibration_slope",
    "sha256_of",
]
