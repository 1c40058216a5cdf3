"""Benchmark: are ``speed_dependent_seal_leakage`` and ``entrained_air_by_load`` earned
on plant records they were not written against?  (issue #14, item 4)

    python benchmarks/registry_effects.py WORK_DIR OUT.json [--arms seal_film gas_trapped gas_dissolving]
                                          [--n 10] [--jobs 2] [--mc-plant-dir WORK/<plant hash>]

Both effects were written against the project's first (same-code) bench.  This runs
the whole chain (ingest, motor, pump, leakage, diagnosis: ``benchmark_chain.run_chain``)
on plant records (``hafo_id.bench``: a plant in its own terms) made for the question,
over the Monte-Carlo design's hardware (``draw_scenario(id, mechanisms, channel_set)``:
the same drawn motor, pump and rig):

* ``seal_film``: a worn piston seal, ``seal_film_leakage`` drawn at 1.5-4 x its floor
  (the plant's film: plane Poiseuille through a gap ``h ~ (mu u)^0.3``, so the leak is
  ``~ |v|^0.9 mu^-0.1 dp``, where the registry's term is ``k_v |v| dp``), the first
  ``n`` quick ids, two thirds with every channel.  The registry effect is earned if it
  is selected (or reported as a rival of what is) and not replaced by the by-pass leak.
* ``gas_dissolving`` / ``gas_trapped``: the quick design's free-gas scenarios with every
  channel, once as drawn (the plant's gas dissolves along the session, Henry's law, and
  the loads are run in increasing order, so the gas trends with the load) and once with
  the same gas trapped (``gas_floor_fraction = free_gas_fraction``: one content in every
  run).  ``entrained_air_by_load`` is earned if it is chosen where the gas trends and
  not where it does not, and if its per-load content follows the plant's.

Each arm's scenario is cached in ``WORK_DIR/<arm>/<id>/`` (records, chain.json): a
re-run scores what is there.  Written to ``OUT.json``: every scenario's scored entry
(``benchmark.score_scenario``) and, per arm, the counts.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import yaml  # noqa: E402

from hafo_id.bench.scenarios import draw_scenario, scenario_ids  # noqa: E402
from hafo_id.diagnose.benchmark import proportion  # noqa: E402

FILM = "speed_dependent_seal_leakage"
GAS = ("entrained_air", "entrained_air_by_load")


def _scenarios(arm: str, n: int) -> list:
    ids = scenario_ids("quick")
    if arm == "seal_film":
        return [draw_scenario(sid, ("seal_film_leakage",), "thesis" if i % 3 == 2 else "all")
                for i, sid in enumerate(ids[:n])]
    out = []
    for sid in ids:
        sc = draw_scenario(sid)
        if "free_gas" not in sc.mechanisms or sc.channel_set != "all":
            continue
        if arm == "gas_trapped":
            rig = dataclasses.replace(sc.hardware.rig, gas_floor_fraction=sc.hardware.rig.free_gas_fraction)
            sc = dataclasses.replace(sc, hardware=dataclasses.replace(sc.hardware, rig=rig))
        out.append(sc)
    return out[:n]


def _one(arm: str, sc, work: Path, settings: dict, mc_plant_dir: Path | None = None) -> dict:
    from hafo_id.bench.scenarios import write_scenario
    from hafo_id.diagnose.benchmark_chain import run_chain, scenario_entry

    d = work / arm / sc.id
    if arm == "gas_dissolving" and mc_plant_dir is not None:  # the benchmark's own chain of it
        found = sorted(mc_plant_dir.glob(f"{sc.id}-*/chain.json"))
        if not found:
            raise FileNotFoundError(f"{mc_plant_dir}: no chain.json of {sc.id}")
        d = found[0].parent
    truth_f, chain_f = d / "truth.json", d / "chain.json"
    if not chain_f.exists():
        d.mkdir(parents=True, exist_ok=True)
        truth = write_scenario(sc, d / "raw")
        truth_f.write_text(json.dumps(truth, default=float))
        run_chain(d / "raw", d, chain_f, settings, n_jobs=1)
    truth, chain = json.loads(truth_f.read_text()), json.loads(chain_f.read_text())
    entry = scenario_entry(truth, None, chain)
    entry["arm"] = arm
    entry["gas_by_load"] = _gas_by_load(truth, chain)
    return entry


def _gas_by_load(truth: dict, chain: dict) -> dict | None:
    """The plant's free gas per load (mean over the load's runs) beside the selected
    model's: ``alpha`` (one content) or ``a_ref exp(kappa (F / F_ref - 1))``."""
    runs = (truth.get("lift_truth") or {}).get("runs") or []
    if not runs or not chain.get("diagnosis_json"):
        return None
    from hafo_id.io.units import LBF_N

    loads = truth["scenario"]["protocol"]["loads_lbf"]
    by: dict[float, list[float]] = {}
    for r in runs:  # run names s<rpm>_l<lbf, rounded>: the drawn load nearest
        named = float(r["run"].split("_l")[1])
        load = min(loads, key=lambda x: abs(x - named))
        by.setdefault(float(load), []).append(float(r["free_gas_fraction"]))
    diag = json.loads(Path(chain["diagnosis_json"]).read_text())
    p = {k: v.get("value") for k, v in diag["final"]["parameters"].items()}
    out = {"loads_lbf": sorted(by), "plant": [sum(by[k]) / len(by[k]) for k in sorted(by)], "model": None}
    if "entrained_air_by_load.alpha_ref" in p:
        a, kap = p["entrained_air_by_load.alpha_ref"], p["entrained_air_by_load.load_slope"]
        f_ref = p.get("entrained_air_by_load.reference_load_N")
        for step in diag.get("steps") or []:  # set from the runs, not fitted: in the candidates' rows
            for row in step.get("candidates") or []:
                if f_ref is None and row.get("effect") == "entrained_air_by_load":
                    f_ref = ((row.get("parameters") or {}).get("reference_load_N") or {}).get("value")
        if f_ref:
            out["model"] = [a * math.exp(kap * (ld * LBF_N / f_ref - 1.0)) for ld in out["loads_lbf"]]
    elif "entrained_air.alpha" in p:
        out["model"] = [p["entrained_air.alpha"]] * len(by)
    return out


def _summary(entries: list[dict]) -> dict:
    done = [e for e in entries if e["completed"]]
    out: dict = {"n": len(entries), "completed": len(done)}
    sel = [set(e["selected_effects"] or []) for e in done]
    riv = [{x for r in (e.get("rivals") or []) for x in (r.get("effects") or [])} for e in done]
    out["film_selected"] = proportion(sum(FILM in s for s in sel), len(done))
    film_or_rival = sum(FILM in s or FILM in r for s, r in zip(sel, riv, strict=True))
    out["film_selected_or_rival"] = proportion(film_or_rival, len(done))
    out["by_pass_selected"] = proportion(sum("laminar_leakage" in s for s in sel), len(done))
    out["gas_by_load_selected"] = proportion(sum("entrained_air_by_load" in s for s in sel), len(done))
    out["gas_plain_selected"] = proportion(sum("entrained_air" in s for s in sel), len(done))
    out["no_gas_selected"] = proportion(sum(not (set(GAS) & s) for s in sel), len(done))
    out["false_claims"] = proportion(sum(bool(e["false_claims"]) for e in done), len(done))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("work_dir", type=Path)
    ap.add_argument("out_json", type=Path)
    ap.add_argument("--arms", nargs="+", default=["seal_film", "gas_trapped", "gas_dissolving"],
                    choices=["seal_film", "gas_trapped", "gas_dissolving"])
    ap.add_argument("--n", type=int, default=10, help="scenarios per arm (at most)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--config", type=Path, default=ROOT / "config" / "config.yaml")
    ap.add_argument("--mc-plant-dir", type=Path, default=None,
                    help="score gas_dissolving from a quick benchmark's work/<plant hash> (its scenarios as drawn) "
                         "instead of running them again")
    a = ap.parse_args(argv)
    settings = yaml.safe_load(a.config.read_text())
    todo = [(arm, sc) for arm in a.arms for sc in _scenarios(arm, a.n)]
    with ProcessPoolExecutor(a.jobs) as ex:
        futures = [ex.submit(_one, arm, sc, a.work_dir, settings, a.mc_plant_dir) for arm, sc in todo]
        entries = [f.result() for f in futures]
    doc = {"arms": {arm: _summary([e for e in entries if e["arm"] == arm]) for arm in a.arms},
           "scenarios": entries}
    a.out_json.parent.mkdir(parents=True, exist_ok=True)
    a.out_json.write_text(json.dumps(doc, indent=1, default=float))
    for arm, s in doc["arms"].items():
        print(arm, json.dumps(s))
    for e in entries:
        g = e["gas_by_load"] or {}
        print(e["arm"], e["id"], e["channel_set"], "truth", e["truth_mechanisms"], "selected", e["selected_effects"],
              "rivals", e.get("rivals"), "false", e["false_claims"],
              "gas plant/model", [round(x * 1e4, 2) for x in g.get("plant") or []],
              [round(x * 1e4, 2) for x in g.get("model") or []])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
