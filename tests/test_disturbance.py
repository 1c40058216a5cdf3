"""Disturbance estimation per balance (hafo_id.diagnose.disturbance) on records with a
known answer.

Records made by the project's own model (tests/model_bench.py: the model's structure,
with the bench's noise, quantisation, offsets, jitter and drift): a term the model
under test lacks is put in ONE balance of the record's truth -- a Coulomb seal friction
(an extra force in eq. 2.9) or a laminar cross-piston leak (an extra flow out of the
rod chamber, eq. 2.20) -- and the balance that explains the residual must be that one,
with the disturbance recovered within its stated uncertainty once the piston moves.
With the exact model nothing is located, at about the nominal rate.  The plant checks
(slow) run cached or fresh plant scenarios.
"""

from __future__ import annotations

import dataclasses
import math
import types

import numpy as np
import pytest

from hafo_id.diagnose import disturbance as D


def _record(truth, seed, tmp_path, **effects):
    from benchdata import ingest_record
    from model_bench import record_lift_test

    from hafo_id.bench.truth import Effects
    from hafo_id.identify.transient import prepare_runs

    rec = record_lift_test("lift-dist", truth, seed=seed, speeds_rpm=(800, 2000), loads_lbf=(55, 105),
                           effects=Effects(**effects))
    runs = prepare_runs([ingest_record(rec, tmp_path / f"raw{seed}")])
    return rec, runs


def _fitted(rec, base, effects):
    """A fit result at the record's true parameters and calibration gains (the model's
    own structure, ``effects`` switched on): what a converged fit of that model gives."""
    from hafo_id.identify.transient import BASELINE_FREE, ModelSpec

    gains = {"position_gain_error": rec.truth["instruments"]["position"]["gain_error"],
             "pressure_gain_error": rec.truth["instruments"]["pressure"]["gain_error"]}
    sensors = tuple(dataclasses.replace(fp, value=gains[fp.name]) for fp in BASELINE_FREE
                    if fp.effect == "sensor")
    spec = ModelSpec(base, effects, sensors)
    return types.SimpleNamespace(spec=spec, u=spec.u0())


def _moving(r: D.RunDisturbance, after_s: float = 0.8) -> np.ndarray:
    """Samples of the steady lift: the last ``after_s`` seconds (the piston moves)."""
    return r.t_s >= r.t_s[-1] - after_s


def test_balances_and_units_are_the_interface():
    assert D.BALANCES == ("piston_force", "rod_flow", "cap_flow", "motor_torque", "pressure_measurement",
                          "position_measurement", "speed_measurement", "current_measurement")
    assert set(D.UNITS) == set(D.BALANCES)
    assert D.UNITS["piston_force"] == "N" and D.UNITS["rod_flow"] == "m3/s"


def test_pade_matrix_exponential_matches_scipy_on_stiff_matrices():
    """The compiled exponential (scaling and squaring, Padé 6) against scipy's on
    matrices with |A dt| from 1e-2 to 1e4 (the circuit's stiff pressure modes)."""
    from scipy.linalg import expm

    rng = np.random.default_rng(0)
    scale = np.logspace(-2, 4, 40)
    M = rng.normal(size=(40, 8, 8)) * scale[:, None, None] - 3.0 * np.eye(8) * scale[:, None, None]
    ours, ref = D._expm_batch(M), expm(M)
    rel = np.abs(ours - ref).max(axis=(1, 2)) / np.maximum(np.abs(ref).max(axis=(1, 2)), 1e-300)
    assert np.all(rel < 1e-9), rel.max()


def test_a_constant_disturbance_of_a_linear_system_is_recovered_by_the_filter():
    """The filter and smoother alone on a first-order lag ``x' = -a x + d`` read with
    white noise, d a constant 3: the log-likelihood prefers a disturbance, and the
    smoothed d is 3 within its standard deviation at the end (closed form: the system
    is linear and Gaussian, so the posterior is exact)."""
    rng = np.random.default_rng(1)
    n, dt, a = 400, 0.01, 5.0
    phi = math.exp(-a * dt)
    gam = (1.0 - phi) / a
    F = np.zeros((n, 2, 2))
    F[:, 0, 0], F[:, 0, 1], F[:, 1, 1] = phi, gam, 1.0
    Q1 = np.zeros((n, 2, 2))
    Q1[:, 0, 0], Q1[:, 0, 1], Q1[:, 1, 0], Q1[:, 1, 1] = gam**2, gam, gam, 1.0
    Q1 *= dt
    x = np.zeros(n)
    for k in range(1, n):
        x[k] = phi * x[k - 1] + gam * 3.0
    sigma = 0.02
    Y = (x + rng.normal(0, sigma, n))[:, None] / sigma
    H = np.zeros((n, 1, 2))
    H[:, 0, 0] = 1.0 / sigma
    V = np.ones((n, 1), bool)
    R = np.ones(1)
    P0q = np.zeros((2, 2))
    P0q[1, 1] = n * dt

    def ll(q):
        return D._kalman(F, Q1, np.zeros((n, 2, 2)), q, q * P0q, H, Y, V, R, False)[0]

    assert ll(1.0) > ll(0.0) + 100
    _, zs, Ps = D._kalman(F, Q1, np.zeros((n, 2, 2)), 1.0, P0q, H, Y, V, R, True)
    assert abs(zs[-1, 1] - 3.0) < 3 * math.sqrt(Ps[-1, 1, 1])
    assert math.sqrt(Ps[-1, 1, 1]) < 0.3


def test_seal_friction_is_located_in_the_piston_force_balance(tmp_path):
    """A 10 N Coulomb seal friction in the record, none in the model: piston_force wins
    by a clear likelihood margin, is significant after Holm, and on the steady lift the
    smoothed force is -10 N (friction opposes the rise) within three of its standard
    deviations in every run."""
    from model_bench import LiftTruth

    truth = LiftTruth(effects={"seal_friction": {"F_coulomb_N": 10.0}}, duration_s=2.3)
    rec, runs = _record(truth, 4, tmp_path)
    found = D.estimate_disturbances(_fitted(rec, truth.parameter_set(), {}), runs, n_jobs=2)
    best = D.best_balance(found)
    assert best is not None and best.balance == "piston_force", [(f.balance, f.loglik_gain) for f in found]
    assert found[0] is best and best.loglik_gain > found[1].loglik_gain + 20
    assert best.p_value < 1e-10 and best.delta_bic > 0 and best.explained_fraction > 0.5
    assert {s.balance for s in found.skipped} >= {"speed_measurement", "current_measurement"}
    for r in best.runs:
        late = _moving(r)
        err = np.abs(r.value[late] - (-10.0))
        assert np.median(err / r.sd[late]) < 3.0, (r.run, float(np.mean(r.value[late])))
        assert np.all(r.sd[late] < 2.0)
        assert {"x_m", "v_m_s", "p_rod_Pa", "p_cap_Pa", "dp_Pa", "omega_rad_s", "dp_rod_dt_Pa_s",
                "measured_x_m", "measured_p_rod_Pa"} <= set(r.signals)
        assert all(v.shape == r.t_s.shape for v in r.signals.values())


def _truth_run(truth, run):
    """The truth's noise-free simulation of one run at 1 kHz."""
    from hafo_id.circuit import LiftExperiment, simulate

    exp = LiftExperiment(speed_command_rad_s=run.experiment.speed_command_rad_s, load_N=run.load_N,
                         command_start_s=truth.command_start_s, duration_s=truth.duration_s,
                         sample_rate_Hz=1000.0)
    return simulate(truth.parameter_set(), exp, truth.effects or None)


def test_a_cross_piston_leak_is_located_in_the_rod_flow_balance(tmp_path):
    """A laminar cross-piston leak ``k (p_R - p_C)`` in the record (k = 2e-13 m3/(s Pa),
    about 2 % of the pump's flow), none in the model.  The bench records position and
    rod pressure; a speed monitor (0.5 rad/s white noise) is added from the truth's
    trajectory, because without it a leak across the piston and a slower pump (a torque
    on the shaft) move the oil alike and the two balances cannot be told apart.
    rod_flow wins, and the smoothed rod-side disturbance follows the leak of the
    truth's own trajectory, ``-k (p_R - p_C)``, within three standard deviations on
    the steady lift."""
    from model_bench import LiftTruth

    k = 2e-13
    truth = LiftTruth(effects={"laminar_leakage": {"coefficient_m3_s_Pa": k}}, duration_s=2.3)
    rec, runs = _record(truth, 6, tmp_path)
    rng = np.random.default_rng(3)
    sims = [_truth_run(truth, run) for run in runs]
    for run, sim in zip(runs, sims, strict=True):
        w = np.interp(run.t_full_s, sim.time_s, sim["motor_speed_rad_s"])
        run.measured["motor_speed_rad_s"] = w + rng.normal(0.0, 0.5, w.size)
    found = D.estimate_disturbances(_fitted(rec, truth.parameter_set(), {}), runs, n_jobs=2)
    best = D.best_balance(found)
    assert best is not None and best.balance == "rod_flow", [(f.balance, f.loglik_gain) for f in found]
    assert "motor_speed" in best.channels
    for r, sim in zip(best.runs, sims, strict=True):
        leak = -k * np.interp(r.t_s, sim.time_s, sim["pressure_rod_Pa"] - sim["pressure_cap_Pa"])
        late = _moving(r)
        z = (r.value[late] - leak[late]) / r.sd[late]
        assert np.median(np.abs(z)) < 3.0, (r.run, float(np.mean(r.value[late])), float(np.mean(leak[late])))


def test_with_the_exact_model_nothing_is_located(tmp_path):
    """Records of the model itself (no drift: a transducer's drift is a measurement
    disturbance the estimator is right to find), the exact model: over six records at
    most one locates anything at the family-wise 1 % (P(two or more of six) is 0.15 %
    at a 1 % rate, 3 % at a 5 % rate)."""
    from model_bench import LiftTruth

    truth = LiftTruth(effects={"seal_friction": {"F_coulomb_N": 40.0}}, duration_s=2.3)
    located = []
    for seed in range(6):
        rec, runs = _record(truth, seed, tmp_path, drift=False)
        found = D.estimate_disturbances(_fitted(rec, truth.parameter_set(), truth.effects), runs, n_jobs=2)
        best = D.best_balance(found)
        located.append(None if best is None else best.balance)
        assert all(0.0 <= f.p_value <= 1.0 for f in found)
    assert sum(b is not None for b in located) <= 1, located


def test_unreachable_balances_are_skipped_with_a_reason():
    run = types.SimpleNamespace(measured={"position_m": np.zeros(3), "pressure_rod_Pa": np.zeros(3)},
                                experiment=types.SimpleNamespace(speed_input=np.zeros(3)),
                                current_output=None)
    ok, skipped = D.reachable_balances([run])
    assert "motor_torque" not in ok and "current_measurement" not in ok
    # with the recorded speed as the input a speed-reading error is an input error: kept
    assert "speed_measurement" in ok
    reasons = {s.balance: s.reason for s in skipped}
    assert "supply current" in reasons["motor_torque"]
    with pytest.raises(ValueError, match="unknown balance"):
        D.reachable_balances([run], ("piston_force", "valve_flow"))


def test_best_balance_holm_over_the_balances_tried():
    def bd(name, p, dbic):
        return D.BalanceDisturbance(name, D.UNITS[name], [], 0.0, 0.0, dbic, 0.0, p)

    # Holm over two: 0.006 x 2 = 0.012 is not below 0.01, 0.004 x 2 = 0.008 is
    assert D.best_balance([bd("rod_flow", 0.006, 5.0), bd("cap_flow", 0.5, -3.0)]) is None
    assert D.best_balance([bd("rod_flow", 0.004, 5.0), bd("cap_flow", 0.5, -3.0)]).balance == "rod_flow"
    # the largest BIC gain among the significant ones
    found = D.best_balance([bd("rod_flow", 1e-6, 30.0), bd("piston_force", 1e-9, 60.0)])
    assert found.balance == "piston_force"
    # significant but not worth its hyperparameter by BIC: nothing located
    assert D.best_balance([bd("rod_flow", 1e-4, -1.0)]) is None


# ------------------------------------------------------------------ the plant (slow)
def _final_fit_from_chain(rec: dict):
    """The final fit of a chain's diagnosis, rebuilt from its documents, and the
    selection runs it was fitted on (``benchmark_chain.final_fit_of_chain``)."""
    from hafo_id.diagnose.benchmark_chain import final_fit_of_chain

    return final_fit_of_chain(rec["work_dir"], rec["datasets"]["lift"], rec["diagnosis_json"])


def _chain(tmp_path, scenario_id: str, **diagnosis):
    from pathlib import Path

    import yaml

    from hafo_id.bench.scenarios import draw_scenario, write_scenario
    from hafo_id.diagnose.benchmark_chain import run_chain

    sc = draw_scenario(scenario_id)
    truth = write_scenario(sc, tmp_path / "raw")
    cfg = yaml.safe_load((Path(__file__).parents[1] / "config" / "config.yaml").read_text())
    cfg.setdefault("diagnosis", {}).update(diagnosis)
    rec = run_chain(tmp_path / "raw", tmp_path / "work", tmp_path / "chain.json", cfg, n_jobs=2)
    assert rec["completed"], rec["error"]
    return sc, truth, rec


@pytest.mark.slow
@pytest.mark.workflow
def test_plant_pressure_transducer_lag_is_located_in_the_pressure_measurement(tmp_path):
    """Plant scenario mc-001: a 28 ms lag of the rod-pressure transducer, nothing else
    above its floor, every channel recorded: the pressure reading's disturbance is
    located among the balances.  A strict xfail until 36dfd42: with the end stop's
    samples fitted and one variance for every sample, the final model took a flow
    loss and the largest model error decided (piston_force, rod_flow, motor_torque
    were located, not the lag)."""
    sc, truth, rec = _chain(tmp_path, "mc-001")
    assert sc.mechanisms == ("pressure_transducer_lag",)
    result, runs, _ = _final_fit_from_chain(rec)
    located = D.locate_sequentially(result, runs, n_jobs=2)
    names = [f.balance for f in located]
    assert "pressure_measurement" in names, [[(f.balance, round(f.loglik_gain)) for f in s] for s in located.steps]


@pytest.mark.slow
@pytest.mark.workflow
def test_plant_seal_friction_forced_out_is_located_in_the_piston_force(tmp_path):
    """Plant scenario mc-062: seal friction of 21 % of the load force, every channel
    recorded, the registry's seal_friction forced out of the diagnosis: the piston's
    force balance is located."""
    sc, truth, rec = _chain(tmp_path, "mc-062", force_out=["seal_friction"])
    assert sc.mechanisms == ("seal_friction",)
    result, runs, diag = _final_fit_from_chain(rec)
    assert "seal_friction" not in diag["final"]["effects"]
    located = D.locate_sequentially(result, runs, n_jobs=2)
    names = [f.balance for f in located]
    assert names and names[0] == "piston_force", [[(f.balance, round(f.loglik_gain)) for f in s]
                                                  for s in located.steps]
