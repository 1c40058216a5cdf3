"""``hafo-id bench``: record datasets on the virtual test bench.

    hafo-id bench dynamometer --out DIR [--seed N] [--id ID] [--truth-out FILE] [--truth JSON]
    hafo-id bench pump_stand  --out DIR [--seed N] [--id ID] [--truth-out FILE] [--truth JSON]
    hafo-id bench lift_test   --out DIR [--seed N] [--id ID] [--truth-out FILE] [--truth JSON]
    hafo-id bench reference   [--out data/raw] [--truth-dir tests/truth]

``--truth`` overrides truth parameters (a JSON object, e.g. '{"current_limit": 3.5}'
or '@file.json'; for the lift test the plant's parts ``motor`` (MotorTruth), ``pump``
(PumpTruth), ``rig`` (LiftRigTruth) and ``protocol`` (LiftProtocol), e.g.
'{"rig": {"friction_preload_N": 40}, "protocol": {"channels": ["position", "pressure_rod"]},
"characterization": {"motor": "dyno-bench", "pump": "pump-bench"}}'); ``--no-effect NAME``
switches an effect off (noise, drift, ...).
Benches register in ``BENCHES`` (name -> recorder), so a ``lift_test`` bench is
added by one entry.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

from hafo_id.bench.truth import Effects, write_truth


def _truth(cls, truth: dict, what: str):
    """``cls(**truth)``, refusing a key ``cls`` does not have with the keys it has."""
    known = [f.name for f in fields(cls)]
    unknown = sorted(set(truth) - set(known))
    if unknown:
        raise SystemExit(f"--truth: unknown key(s) {unknown}; {what} takes {known}")
    try:
        return cls(**truth)
    except (TypeError, ValueError) as exc:
        raise SystemExit(f"--truth: {exc}") from None


def _dyno(seed: int, dataset_id: str, truth: dict, effects: Effects):
    from hafo_id.bench.dynamometer import record_dynamometer
    from hafo_id.bench.truth import MotorTruth

    motor = _truth(MotorTruth, truth, "the dynamometer's motor (MotorTruth)")
    return record_dynamometer(motor, seed=seed, dataset_id=dataset_id, effects=effects)


def _pump(seed: int, dataset_id: str, truth: dict, effects: Effects):
    from hafo_id.bench.pump_stand import record_pump_stand
    from hafo_id.bench.truth import PumpTruth

    pump = _truth(PumpTruth, truth, "the pump stand's pump (PumpTruth)")
    return record_pump_stand(pump, seed=seed, dataset_id=dataset_id, effects=effects)


def _lift(seed: int, dataset_id: str, truth: dict, effects: Effects):
    from hafo_id.bench.lift_rig import Hardware, LiftRigTruth
    from hafo_id.bench.lift_test import LiftProtocol, record_lift_test
    from hafo_id.bench.truth import MotorTruth, PumpTruth

    parts = {"motor": MotorTruth, "pump": PumpTruth, "rig": LiftRigTruth, "protocol": LiftProtocol}
    unknown = set(truth) - set(parts) - {"characterization"}
    if unknown:
        raise SystemExit(f"--truth: unknown key(s) {sorted(unknown)}; a lift test takes "
                         f"{sorted(parts)} and 'characterization'")
    built = {}
    for key, cls in parts.items():
        try:
            built[key] = cls(**truth.get(key, {}))
        except TypeError as exc:
            raise SystemExit(f"--truth {key}: {exc}") from None
    hw = Hardware(motor=built["motor"], pump=built["pump"], rig=built["rig"])
    return record_lift_test(dataset_id, hw, seed=seed, protocol=built["protocol"],
                            characterization=truth.get("characterization"), effects=effects)


#: bench name -> (recorder(seed, id, truth overrides, effects) -> BenchRecord, default id)
BENCHES: dict[str, tuple[Callable, str]] = {
    "dynamometer": (_dyno, "dyno-bench"),
    "pump_stand": (_pump, "pump-bench"),
    "lift_test": (_lift, "lift-bench"),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bench", metavar="BENCH", required=True)
    effect_names = [f.name for f in fields(Effects)]
    for name, (_fn, default_id) in BENCHES.items():
        p = sub.add_parser(name, help=f"record a {name} dataset")
        p.add_argument("--out", required=True, help="raw-data directory; the dataset is written to OUT/ID/")
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--id", default=default_id, help=f"dataset id (default {default_id})")
        p.add_argument("--truth", default=None, help="truth overrides: a JSON object or @file.json")
        p.add_argument("--truth-out", default=None, help="write the truth document here (JSON)")
        p.add_argument("--no-effect", action="append", default=[], choices=effect_names,
                       help="switch an effect off (repeatable)")
        p.add_argument("--force", action="store_true",
                       help="overwrite the dataset folder OUT/ID if it exists")
    r = sub.add_parser("reference", help="write the bundled reference datasets and their truth")
    r.add_argument("--out", default="data/raw")
    r.add_argument("--truth-dir", default="tests/truth")


def _overrides(text: str | None) -> dict:
    if not text:
        return {}
    where = "--truth"
    if text.startswith("@"):
        where = f"--truth file {text[1:]}"
        try:
            text = Path(text[1:]).read_text(encoding="utf-8")
        except OSError as exc:
            raise SystemExit(f"{where}: cannot read it ({exc.strerror})") from None
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise SystemExit(f"{where} is not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno} "
                         """(write an object such as '{"current_limit": 3.5}')""") from None
    if not isinstance(value, dict):
        raise SystemExit("--truth must be a JSON object")
    return value


def run(args: argparse.Namespace) -> int:
    import re

    if args.bench == "reference":
        from hafo_id.bench import write_reference

        for folder in write_reference(args.out, args.truth_dir):
            print(folder)
        return 0
    if not re.fullmatch(r"[a-z0-9_-]+", args.id):
        raise SystemExit(f"dataset id {args.id!r}: use lowercase letters, digits, - and _")
    target = Path(args.out) / args.id
    if target.exists() and not args.force:
        raise SystemExit(f"{target} already exists; hafo-id bench does not overwrite a recorded "
                         "dataset (give another --id, remove the folder, or add --force)")
    fn, _ = BENCHES[args.bench]
    effects = Effects(**{n: False for n in args.no_effect})
    rec = fn(args.seed, args.id, _overrides(args.truth), effects)
    folder = rec.write(args.out)
    if args.truth_out:
        write_truth(rec.truth, args.truth_out)
    print(folder)
    return 0
