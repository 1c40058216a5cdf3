"""``hafo-id params`` and ``hafo-id effects``: what a parameter file and ``--effect``
may name, with units, defaults and bounds.

``params`` lists the model's SI parameters (:data:`hafo_id.parameters.spec.SPECS`)
with the prototype value (Table 2.3, ``prototype.yaml``) and the physical range;
``effects`` lists the effect library (:mod:`hafo_id.effects`) and each effect's
parameters with default and bounds, as ``hafo-id simulate --effect NAME:K=V`` takes them.
"""

from __future__ import annotations

import argparse
import csv
import sys


def add_params_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--csv", action="store_true", help="comma-separated, for a spreadsheet")


def add_effects_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", nargs="?", default=None, help="one effect (default: every effect)")
    parser.add_argument("--csv", action="store_true", help="comma-separated, for a spreadsheet")


def _write(rows: list[list[str]], as_csv: bool) -> None:
    if as_csv:
        csv.writer(sys.stdout, lineterminator="\n").writerows(rows)
        return
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())


def run_params(args: argparse.Namespace) -> int:
    from hafo_id.parameters import SPECS, load_parameters

    proto = load_parameters("prototype")
    rows = [["name", "unit", "default", "range", "meaning"]]
    for s in SPECS:
        rows.append([s.name, s.unit, f"{getattr(proto, s.name):.6g}", s.range_text(), s.description])
    _write(rows, args.csv)
    return 0


def run_effects(args: argparse.Namespace) -> int:
    from hafo_id.effects import get_effect, list_effects

    try:
        names = [get_effect(args.name).name] if args.name else list_effects()
    except KeyError as exc:
        print(f"hafo-id effects: {exc.args[0]}", file=sys.stderr)
        return 2
    rows = [["effect", "parameter", "unit", "default", "bounds", "meaning"]]
    for name in names:
        eff = get_effect(name)
        rows.append([name, "", "", "", "", eff.summary])
        for p in eff.parameters:
            rows.append([name, p.name, p.unit, f"{p.value:.6g}", f"[{p.lower:g}, {p.upper:g}]",
                         p.description])
    _write(rows, args.csv)
    return 0
