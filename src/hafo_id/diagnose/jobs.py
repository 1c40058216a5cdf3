"""The diagnosis jobs of the workflow (rules ``diagnose_*``): transient validation and
closing the loop.

Per lift-test dataset: build the baseline model from the dataset's metadata (the
rig's geometry, fluid, valves), the identified pump and motor, and the leakage
stage's orifice area as the starting value; run ``selection.diagnose``; write
``identified/transient/<id>.json``, ``diagnosis/<id>.json`` and the per-run
metrics.  The combining step copies the primary dataset's documents to the
results contract's ``identified/transient.json`` and ``diagnosis.json`` and
concatenates ``validation_metrics.csv``.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
from pathlib import Path

import pandas as pd

from hafo_id import __version__
from hafo_id.identify.pump import TORQUE_LAW_ENTRIES
from hafo_id.io.atomic import atomic_path
from hafo_id.io.contract import LIFT_PARAMETERS
from hafo_id.io.dataset import load_processed
from hafo_id.io.results import finite_json, provenance, write_csv, write_json

log = logging.getLogger(__name__)

METRIC_COLUMNS = ["dataset", "run", "model", "split", "velocity_nrmse", "pressure_nrmse",
                  "velocity_ss_error_rel", "pressure_ss_error_rel", "pressure_rise_time_error_s"]


def lift_parameters(meta_si: dict, pump_doc: dict | None = None, motor_doc: dict | None = None):
    """The prototype parameter set specialised to a lift rig and its characterised parts.

    Geometry, fluid and valves come from the lift test's ``dataset.yaml``; the parts
    the dataset's ``characterization`` names come from their stages (issue #14 item 2,
    :func:`characterised_parts`): the motor's resistance, torque constant, Coulomb and
    viscous drag (eqs 2.11-2.12) from the motor stage, the pump's volumetric efficiency
    at nominal conditions and its torque law (eqs 2.13-2.16: drag terms and pressure
    friction, else the mechanical efficiency at nominal conditions) from the pump
    stage; the rest from the datasheets (Table 2.3, Appendix C).  An efficiency above 1
    (or a drag below 0) that noise explains is clipped and flagged
    (``Parameters.flags``); farther out it is refused.
    """
    from hafo_id.parameters import load_parameters

    o: dict[str, float | dict] = {}
    for section, key, dst, factor in LIFT_PARAMETERS:  # ingest.json "fallbacks" lists the rest
        if key in meta_si.get(section, {}):
            o[dst] = meta_si[section][key] * factor
    parts = characterised_parts(pump_doc, motor_doc)
    o.update({k: {f: v[f] for f in ("value", "stderr", "allowance", "flags", "source")}
              for k, v in parts["parameters"].items()})
    return load_parameters("prototype", o)


#: motor stage entry -> lift-model parameter (eqs 2.11-2.12, plus the viscous drag); the
#: motor stage's quiescent current has no parameter in the lift model: the current
#: output equation of the transient fit takes it (``identify.transient.CurrentOutput``)
MOTOR_PARTS = (("resistance", "motor_resistance_ohm"),
               ("torque_constant", "motor_torque_constant_Nm_A"),
               ("friction_coulomb", "motor_friction_torque_Nm"),
               ("friction_viscous", "motor_friction_viscous_Nm_s_rad"))
#: the pump stage's torque law (``identify/pump.py``: ``T = T_c + b w + D p (1 + f_inf +
#: f_s exp(-w/w_s))``) -> the lift model's drag terms; its ``f_inf`` enters as the
#: mechanical efficiency at high speed, ``1/(1 + f_inf)`` (eq. 2.16's ``eta_mech``)
PUMP_TORQUE_PARTS = tuple(zip((e for e in TORQUE_LAW_ENTRIES if e != "friction_pressure_inf"),
                             ("pump_torque_coulomb_Nm", "pump_torque_viscous_Nm_s_rad",
                              "pump_pressure_friction_stribeck", "pump_friction_stribeck_speed_rad_s"), strict=True))
#: pump stage entries, preferred first: the efficiencies at nominal speed and pressure
#: (eq. 2.15), else the thesis's slope estimates (an older pump document)
PUMP_PARTS = (("pump_volumetric_efficiency", ("eta_vol_nominal", "eta_vol")),
              ("pump_mechanical_efficiency", ("eta_mech_nominal", "eta_mech")))


def _stage_source(doc: dict, stage: str) -> str:
    return f"the {stage} stage (dataset {', '.join(doc.get('datasets') or []) or 'unknown'})"


def characterised_parts(pump_doc: dict | None, motor_doc: dict | None,
                        characterization: dict | None = None) -> dict:
    """What the lift model takes from the characterised motor and pump (issue #14 item 2).

    Parameters
    ----------
    pump_doc, motor_doc : dict or None
        The pump and motor stages' documents (``identified/pump/<id>.json``,
        ``identified/motor/<id>.json``) of the datasets the lift test's
        ``characterization`` names; ``None`` when there is none (datasheet values).
    characterization : dict, optional
        The lift test's ``characterization`` (part -> dataset id), to check that each
        document is of the dataset it names.

    Returns
    -------
    dict
        ``parameters``: lift-model parameter -> loader entry ``{value, stderr,
        allowance, flags, source}`` plus ``stage``, ``entry``, ``dataset`` and
        ``unit``; ``not_taken``: parameter or stage entry -> why the lift model does
        not take it; ``flags``: a document of another dataset than the one named.
        The pump's mechanical efficiency enters as ``pump_total_efficiency`` =
        eta_vol eta_mech (eq. 2.16), its stderr propagated.  Where the pump stage
        gives its whole torque law, its drag terms and low-speed pressure friction are
        parameters of the lift model (:data:`PUMP_TORQUE_PARTS`) and eta_mech is the
        law's high-speed pressure part ``1/(1 + f_inf)``; else eta_mech is the stage's
        efficiency at nominal conditions.
    """
    from hafo_id.identify import DEFAULT_GAIN_ACCURACY

    out: dict = {"parameters": {}, "not_taken": {}, "flags": []}
    for part, doc in (("motor", motor_doc), ("pump", pump_doc)):
        named = (characterization or {}).get(part)
        have = list((doc or {}).get("datasets") or [])
        if doc is not None and named and named not in have:
            out["flags"].append(f"the lift test's characterization names {part} dataset {named!r}, "
                                f"but the {part} document given is of {have}")
    if motor_doc:
        mp = motor_doc.get("parameters", {})
        src = _stage_source(motor_doc, "motor")
        for entry, name in MOTOR_PARTS:
            e = mp.get(entry)
            if not isinstance(e, dict) or e.get("value") is None:
                out["not_taken"][name] = f"the motor stage gives no {entry}; the datasheet value is used"
                continue
            if e.get("fixed"):
                # no datasheet copies: a value the stage held at the datasheet is not a characterisation
                out["not_taken"][name] = (f"the motor stage fixed {entry} to the {e['fixed']} value "
                                          "(not identified from its data); the datasheet value is used")
                continue
            out["parameters"][name] = _part(e, src, "motor", entry, motor_doc, 0.0)
        if "motor_resistance_ohm" in out["parameters"]:
            # the stage's R was fitted with back-EMF constant = torque constant (SI): the
            # lift model's speed constant is 1/k of the same k
            k = (out["parameters"].get("motor_torque_constant_Nm_A")
                 or {"value": (mp.get("torque_constant") or {}).get("value")})["value"]
            if k:
                se_k = (out["parameters"].get("motor_torque_constant_Nm_A") or {}).get("stderr")
                out["parameters"]["motor_speed_constant_rad_s_V"] = {
                    "value": 1.0 / k, "stderr": se_k / k**2 if se_k is not None else None,
                    "allowance": 0.0, "flags": [], "unit": "rad/s/V", "stage": "motor",
                    "entry": "1/torque_constant", "dataset": (motor_doc.get("datasets") or [None])[0],
                    "source": f"{src}: 1/k, the back-EMF constant its resistance was fitted with"}
        if isinstance(mp.get("quiescent_current"), dict):
            out["not_taken"]["motor stage quiescent_current"] = (
                "no lift-model parameter: used by the transient fit's current output equation")
    if pump_doc:
        pp = pump_doc.get("parameters", {})
        src = _stage_source(pump_doc, "pump")
        acc = pump_doc.get("instrument_accuracy_rel") or {}  # an older document does not record it
        acc = {k: acc.get(k, DEFAULT_GAIN_ACCURACY) for k in ("eta_vol", "eta_mech", "eta_total")}
        got = {}
        for name, entries in PUMP_PARTS:
            for entry in entries:
                e = pp.get(entry)
                if isinstance(e, dict) and e.get("value") is not None:
                    got[name] = (entry, e)
                    break
        law = {name: pp.get(entry) for entry, name in PUMP_TORQUE_PARTS}
        f_inf = pp.get("friction_pressure_inf")
        has_law = all(isinstance(e, dict) and e.get("value") is not None for e in [*law.values(), f_inf])
        if has_law:
            for entry, name in PUMP_TORQUE_PARTS:
                out["parameters"][name] = _part(law[name], src, "pump", entry, pump_doc, acc["eta_mech"])
            # eq. 2.16's eta_mech: the pressure friction's high-speed part (the drag terms
            # and the low-speed rise are the parameters above)
            f, se_f = float(f_inf["value"]), f_inf.get("stderr")
            got["pump_mechanical_efficiency"] = ("1/(1 + friction_pressure_inf)", {
                "value": 1.0 / (1.0 + f), "stderr": se_f / (1.0 + f) ** 2 if se_f is not None else None,
                "flags": f_inf.get("flags")})
        elif pump_doc.get("stage") == "pump" or any(isinstance(e, dict) for e in law.values()):
            out["not_taken"]["pump stage torque law"] = (
                "the pump stage gives no complete torque law (torque_coulomb, torque_viscous, "
                "friction_pressure_inf, friction_pressure_stribeck, friction_stribeck_speed): "
                "eq. 2.16 with its nominal mechanical efficiency")
        if "pump_volumetric_efficiency" in got:
            entry, vol = got["pump_volumetric_efficiency"]
            out["parameters"]["pump_volumetric_efficiency"] = _part(
                vol, src, "pump", entry, pump_doc, acc["eta_vol"])
            if "pump_mechanical_efficiency" in got:
                m_entry, mech = got["pump_mechanical_efficiency"]
                v, m = vol["value"], mech["value"]
                se_v, se_m = vol.get("stderr"), mech.get("stderr")
                se = (abs(v * m) * math.hypot(se_v / v, se_m / m)
                      if se_v is not None and se_m is not None and v and m else None)
                tot = _part({"value": v * m, "stderr": se, "flags": mech.get("flags")}, src, "pump",
                            f"{entry} x {m_entry}", pump_doc, acc["eta_total"])
                tot["eta_mech"] = {"value": m, "stderr": se_m, "entry": m_entry}
                out["parameters"]["pump_total_efficiency"] = tot
    return out


def _part(e: dict, src: str, stage: str, entry: str, doc: dict, rel_allowance: float) -> dict:
    """A loader entry (value, stderr, allowance from the instruments' accuracy, the
    stage's flags, source) with where it comes from."""
    v = float(e["value"])
    return {"value": v, "stderr": e.get("stderr"), "allowance": abs(v) * float(rel_allowance),
            "flags": list(e.get("flags") or []), "source": f"{src}, {entry}", "unit": e.get("unit"),
            "stage": stage, "entry": entry, "dataset": (doc.get("datasets") or [None])[0]}


def characterization_block(params, parts: dict, ds) -> dict:
    """Provenance of the characterised parts in the transient document's ``model`` block:
    per lift-model parameter taken from a stage, the value used (after any clipping),
    the stage's estimate and stderr, which entry of which dataset; what was not taken
    and why; the datasets the lift test's ``characterization`` names."""
    used = {}
    for name, e in parts["parameters"].items():
        used[name] = {"value": getattr(params, name), "estimate": e["value"], "stderr": e.get("stderr"),
                      "unit": params.unit(name), "stage": e["stage"], "entry": e["entry"],
                      "dataset": e["dataset"], "clipped": getattr(params, name) != e["value"]}
        if "eta_mech" in e:
            used[name]["eta_mech"] = e["eta_mech"]
    return {"named": dict(ds.metadata.get("characterization") or {}), "parameters": used,
            "not_taken": parts["not_taken"], "flags": parts["flags"]}


def flagged_inputs(params) -> dict[str, dict]:
    """The lift model's parameters that loading flagged (clipped to their physical
    range): the value the model used, its source and the flags, for the reports."""
    from hafo_id.parameters import NAMES

    out = {}
    for name in NAMES:
        mine = [f for f in params.flags if f.startswith((f"{name} (from ", f"parameter {name} "))]
        if mine:
            out[name] = {"value": getattr(params, name), "unit": params.unit(name),
                         "source": params.sources.get(name, ""), "clipped": any("clipped" in f for f in mine),
                         "flags": mine}
    return out


def baseline_spec(params, leakage_doc: dict | None, speed_input: bool = False):
    """Baseline free parameters (a ``ModelSpec``), starting from the leakage stage's
    mean orifice area.  With ``speed_input`` (the recorded speed drives the pump) the
    drive's PI gains do not act on the hydraulics and are not fitted here; the speed
    monitor's gain error is (the drive is identified on its own, ``identify.drive``;
    its prior: the monitor's accuracy)."""
    from hafo_id.identify.transient import BASELINE_FREE, SENSOR_PARAMETERS, ModelSpec

    free = list(BASELINE_FREE)
    areas = [v["value"] for k, v in (leakage_doc or {}).get("parameters", {}).items()
             if k.startswith("orifice_area_") and k.endswith("rpm_m2") and v.get("value")]
    if areas:
        # a starting value: inside the fit's bounds (an area the leakage stage clipped to 0 is no start)
        a0 = min(max(sum(areas) / len(areas), free[0].lower), free[0].upper)
        free[0] = free[0].varied(start=a0)
    bulk = params.fluid_bulk_modulus_Pa
    free[1] = free[1].varied(start=min(bulk, free[1].upper))
    if speed_input:
        free = [fp for fp in free if not fp.name.startswith("controller_")]
        free.append(SENSOR_PARAMETERS["speed_gain_error"].varied())
    return ModelSpec(params, {}, tuple(free))


#: the channels every diagnosis compares the model with (``diagnosis.json`` ``channels_used``
#: lists these and the optional ones it used: ``channels_report``)
CHANNELS_USED = ("position", "pressure_rod")
#: the raw-data contract's optional lift-test channels and what the diagnosis does without them
_WITHOUT = {
    "pressure_cap": "the cap side is not compared (the model's cap pressure is unchecked)",
    "current": ("the supply current is not compared: friction and a cracking-pressure shift are told "
                "apart by the rod pressure alone"),
    "temperature": "every run's oil is at the dataset's stated viscosity",
    "motor_speed": "",
}


def channels_report(ds, runs) -> dict:
    """``channels_used``, ``channels_recorded`` and ``channels_note`` of a diagnosis.

    Used: position and rod pressure always; ``temperature`` when it set a run's
    viscosity, ``pressure_cap`` and ``current`` when they are outputs of the fit
    (``RunData.outputs``).  Per optional channel of the raw-data contract:
    ``channels_note`` says what is recorded but not used, and why;
    ``channels_missing`` what is not recorded and what the diagnosis does instead
    (what it did before the channel existed).

    Parameters
    ----------
    ds : Dataset
        The lift-test dataset (its runs' ``channels``).
    runs : list of RunData
        Its runs as prepared for the fit (``identify.transient.prepare_runs``).

    Returns
    -------
    dict
        ``channels_used``, ``channels_recorded`` and, when there is something to say,
        ``channels_note`` (one string) and ``channels_missing`` (a list).
    """
    from hafo_id.io.contract import COLUMNS, channel_name

    recorded = sorted({c for r in ds.runs for c in (getattr(r, "channels", None) or [])})
    used = list(CHANNELS_USED)
    if any(r.temperature_degC is not None and r.experiment.fluid_viscosity_m2_s is not None for r in runs):
        used.append("temperature")
    if any(r.experiment.speed_input is not None for r in runs):
        used.append("motor_speed")  # the recorded speed drives the pump; the drive is fitted to it
    for ch in ("pressure_cap", "current"):
        if any(ch in r.outputs for r in runs):
            used.append(ch)
    notes, missing = [], []
    for spec in COLUMNS["lift_test"]:
        ch = channel_name("lift_test", spec.quantity)
        if ch in used or spec.required:
            continue
        if ch not in recorded:
            why = _WITHOUT.get(ch)
            missing.append(f"{ch} not recorded" + (f": {why}" if why else ""))
        elif ch == "motor_speed":
            notes.append("motor_speed recorded but not used: the diagnosis is configured to drive the model by "
                         "the commanded speed (diagnosis.speed_input: false), or not every run has it")
        elif ch == "current":
            notes.append("current recorded but not used: no characterised motor or pump (their drag and the "
                         "drive's quiescent current make the current's output equation)")
        else:
            notes.append(f"{ch} recorded but not used")
    partial = [ch for ch in ("pressure_cap", "current", "temperature") if ch in used
               and not all((ch in r.outputs) if ch != "temperature" else r.temperature_degC is not None
                           for r in runs)]
    if partial:
        notes.append(f"used where a run has it: {', '.join(partial)} (other runs as before)")
    out = {"channels_used": used, "channels_recorded": recorded}
    if notes:
        out["channels_note"] = "; ".join(notes)
    if missing:
        out["channels_missing"] = missing
    return out


def drive_identification(final, runs, doc: dict) -> dict:
    """The drive identified on its own against the recorded speed (``identify.drive``),
    loaded by the final hydraulic model's pump pressure difference through the lift
    model's shaft load (the characterised pump's torque law where the pump stage has
    one, :func:`hafo_id.identify.drive.load_torque_terms`); a current limit it selects joins
    ``selected_effects`` with its parameter, marked as found from the speed.

    Returns
    -------
    dict
        ``diagnosis.json`` ``drive``: the selection, ΔBIC, both fits and a summary.
    """
    from hafo_id.identify.drive import (
        MIN_DELTA_BIC,
        DriveIdentificationError,
        drive_runs_from_fit,
        identify_drive,
        reported_limit,
    )

    params, _ = final.spec.realise(final.u)
    try:
        drive_runs = drive_runs_from_fit(final.spec, final.u, runs)
        found = identify_drive(params, drive_runs)
    except (DriveIdentificationError, ValueError) as err:
        return {"selected": [], "error": str(err), "summary": f"not identified ({err})"}
    found["channel"] = "motor_speed"
    found["load"] = ("the pump stage's torque law (Coulomb and viscous drag, pressure friction rising towards low "
                     "speed) at the fitted pump pressure difference" if drive_runs[0].load_torque_terms is not None
                     else "eq. (2.16) with the nominal mechanical efficiency at the fitted pump pressure difference")
    found["method"] = ("two drive architectures loaded by the fitted pump pressure difference and fitted to "
                       "the recorded speed: the thesis's PI commanding the voltage (eqs 2.11-2.12, supply "
                       "saturation) and a PI commanding a clamped current (a speed loop cascaded on a current "
                       "loop); the one of the lower BIC is kept, and its current limit when it lowers the BIC "
                       "by 10 or more (effective samples) and the fitted drive reaches it; each fit also starts "
                       "from the other's gains (nested models)")
    if "motor_torque_limit" in found["selected"]:
        fit_with = found["fits"]["with"]
        doc.setdefault("selected_effects", []).append("motor_torque_limit")
        params_doc = doc.setdefault("final", {}).setdefault("parameters", {})
        entry = {**reported_limit(found), "unit": "A", "source": "drive fit against the recorded speed"}
        params_doc["motor_torque_limit.current_limit_A"] = entry
        found["summary"] = (f"current limit {fit_with['values']['current_limit_A']:.2f} A "
                            f"(ΔBIC {found['delta_bic']:.0f}; {found['architecture']}-mode drive)")
    elif found["delta_bic"] >= MIN_DELTA_BIC and not found.get("limit_reached", True):
        fit_with = found["fits"]["with"]
        found["summary"] = (f"no current limit: the fitted limit ({fit_with['values']['current_limit_A']:.2f} A) "
                            f"is above every current the drive draws ({fit_with['peak_current_A']:.2f} A)")
    else:
        found["summary"] = f"no current limit (ΔBIC {found['delta_bic']:.0f}; {found['architecture']}-mode drive)"
    return found


def run_diagnosis_stage(processed_dataset_dir, pump_json, motor_json, leakage_json, out_transient,
                        out_diagnosis, out_metrics, config: dict | None = None,
                        out_traces=None) -> dict:
    from hafo_id.diagnose.selection import Settings, diagnose
    from hafo_id.identify.transient import CurrentOutput, prepare_runs

    cfg = dict(config or {})
    ds = load_processed(processed_dataset_dir)
    pump_doc = json.loads(Path(pump_json).read_text()) if pump_json else None
    motor_doc = json.loads(Path(motor_json).read_text()) if motor_json else None
    leak_doc = json.loads(Path(leakage_json).read_text()) if leakage_json else None
    params = lift_parameters(ds.metadata_si, pump_doc, motor_doc)
    parts = characterised_parts(pump_doc, motor_doc, ds.metadata.get("characterization"))
    current_output = CurrentOutput.from_stages(pump_doc, motor_doc)
    runs = prepare_runs([ds], cfg.get("velocity_window_s", 0.25), current_output=current_output,
                        speed_input=bool(cfg.get("speed_input", True)))
    driven = [r for r in runs if r.experiment.speed_input is not None]
    if driven and len(driven) < len(runs):  # one model for all runs: drive them alike
        runs = prepare_runs([ds], cfg.get("velocity_window_s", 0.25), current_output=current_output)
        driven = []
    settings = Settings.from_config(cfg)
    if driven:  # the drive's limit acts on the speed only, which is now given: judged on its own
        settings.force_out = tuple(dict.fromkeys((*settings.force_out, "motor_torque_limit")))
    t0 = time.perf_counter()

    def progress(msg):
        print(f"[diagnosis {ds.id}] {msg} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)

    from hafo_id.diagnose.candidates import nuisance_priors

    doc = diagnose(baseline_spec(params, leak_doc, speed_input=bool(driven)), runs, settings, progress,
                   priors=nuisance_priors(ds.metadata_si, params))
    final_fit = doc.get("_final_fit")
    if driven and final_fit is not None:
        # on the selection runs the final model was fitted on: the test runs take part in
        # no choice, and adding the drive's limit is one
        doc["drive"] = drive_identification(final_fit[0], final_fit[1], doc)
        progress(f"drive identified against the recorded speed: {doc['drive']['summary']}")
    doc.update(channels_report(ds, runs))
    per_run = pd.DataFrame(doc.pop("per_run"))
    traces = doc.pop("traces")
    from hafo_id.diagnose.identifiability import analysis_block

    final_fit = doc.pop("_final_fit", None)
    doc.update(analysis_block(final_fit, ds, settings.n_jobs))
    from hafo_id.diagnose.locate import locate_block, merge_traces

    located = locate_block(final_fit, doc, ds, settings.n_jobs)  # issue #16: the missing term
    merge_traces(traces, located.pop("_traces", []))
    doc["unexplained"].update(located)
    progress(f"missing term located: {[e['balance'] for e in located.get('located') or []] or 'none'}")
    metrics = per_run.reindex(columns=METRIC_COLUMNS + [c for c in per_run.columns if c not in METRIC_COLUMNS])
    prov = provenance([ds], cfg)
    diagnosis = {"dataset": ds.id, **doc, "input_flags": list(params.flags), "provenance": prov}
    from hafo_id.circuit.model_file import (
        model_block,  # the model for `hafo-id simulate --parameters`
    )

    transient = {
        "stage": "transient",
        "datasets": [ds.id],
        "model": {**model_block(params, doc["final"], doc.get("candidates")),
                  "characterization": characterization_block(params, parts, ds)},
        "effects": doc["final"]["effects"],
        "parameters": doc["final"]["parameters"],
        "fit": doc["final"]["fit"],
        "flags": (list(doc["final"]["flags"]) + [f"lift model input: {f}" for f in params.flags]
                  + [f"characterization: {f}" for f in parts["flags"]]),
        "inputs": flagged_inputs(params),
        "baseline": {"parameters": doc["baseline"]["parameters"], "fit": doc["baseline"]["fit"]},
        "split": doc["split"],
        "provenance": prov,
        "package_version": __version__,
    }
    write_csv(out_metrics, metrics)
    if out_traces:
        write_traces(out_traces, traces)
    write_json(out_diagnosis, finite_json(diagnosis))
    write_json(out_transient, finite_json(transient))
    return diagnosis


def combine_diagnosis(transients: list, diagnoses: list, metrics: list, primary: str | None,
                      out_transient, out_diagnosis, out_metrics) -> None:
    """Copy the primary lift dataset's documents into the results contract's places."""
    by_id = {Path(p).stem: p for p in diagnoses}
    main = primary if primary in by_id else sorted(by_id)[0]
    diag = json.loads(Path(by_id[main]).read_text())
    diag["all_datasets"] = sorted(by_id)
    write_json(out_diagnosis, diag)
    tr_by_id = {Path(p).stem: p for p in transients}
    tr = json.loads(Path(tr_by_id[main]).read_text())
    tr["by_dataset"] = {k: json.loads(Path(v).read_text()) for k, v in tr_by_id.items()}
    write_json(out_transient, tr)
    frames = [pd.read_csv(p) for p in metrics]
    write_csv(out_metrics, pd.concat(frames, ignore_index=True))


def write_traces(path, traces: list[dict]) -> None:
    """Measured and simulated (baseline, final) signals of every run, long format."""
    import numpy as np

    frames = []
    for tr in traces:
        n = len(tr["time_s"])
        frames.append(pd.DataFrame({k: (np.asarray(v) if np.ndim(v) else np.repeat(v, n))
                                    for k, v in tr.items()}))
    with atomic_path(path) as tmp:
        pd.concat(frames, ignore_index=True).to_parquet(tmp, index=False)
