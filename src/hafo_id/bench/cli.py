"""``hafo-id bench``: record datasets on the virtual test bench.

    hafo-id bench dynamometer --out DIR [--seed N] [--id ID] [--truth-out FILE] [--truth JSON]
    hafo-id bench pump_stand  --out DIR [--seed N] [--id ID] [--truth-out FILE] [--truth JSON]
    hafo-id bench lift_test   --out DIR [--seed N] [--id ID] [--truth-out FILE] [--truth JSON]
    hafo-id bench reference   [--out data/raw] [--truth-dir tests/truth]

``--truth`` overrides truth parameters (a JSON object, e.g. '{"current_limit": 3.5}'
or '@file.json'; for the lift test the plant's parts ``motor`` (MotorTruth), ``pump``
(PumpTruth), ``rig`` (LiftRigTruth) and ``protocol`` (LiftProtocol), e.g.
'{"rig": {"friction_preload_N": 40}, "protocol": {"channels": ["position", "pressure_rod"]},
"characterization": {"motor": "dyno-bench", "pump": "pump-bench"}}'); ``--no-effect NAME`` switches an effect off (noise, drift, ...).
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


def _dyno(seed: int, dataset_id: str, truth: dict, effects: Effects):
    from hafo_id.bench.dynamometer import record_dynamometer
    from hafo_id.bench.truth import MotorTruth

    return record_dynamometer(MotorTruth(**truth), seed=seed, dataset_id=dataset_id, effects=effects)


def _pump(seed: int, dataset_id: str, truth: dict, effects: Effects):
    from hafo_id.bench.pump_stand import record_pump_stand
    from hafo_id.bench.truth import PumpTruth

    return record_pump_stand(PumpTruth(**truth), seed=seed, dataset_id=dataset_id, effects=effects)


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
        p.add_argument("--no-effect", action="append", default=[], choices=effect_names, help="switch an effect off (repeatable)")
    r = sub.add_parser("reference", help="write the bundled reference datasets and their truth")
    r.add_argument("--out", default="data/raw")
    r.add_argument("--truth-dir", default="tests/truth")


def _overrides(text: str | None) -> dict:
    if not text:
        return {}
    if text.startswith("@"):
        text = Path(text[1:]).read_text(encoding="utf-8")
    value = json.loads(text)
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
    fn, _ = BENCHES[args.bench]
    effects = Effects(**{n: False for n in args.no_effect})
    rec = fn(args.seed, args.id, _overrides(args.truth), effects)
    folder = rec.write(args.out)
    if args.truth_out:
        write_truth(rec.truth, args.truth_out)
    print(folder)
    return 0
