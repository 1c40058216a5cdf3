"""Readings on a DAQ rail are censored: found by rule, left out of the fit and its metrics."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hafo_id.io.censoring import MIN_STRETCH, depends_on, rail_mask
from hafo_id.io.ingest import derivative_operator, differentiate


def _lift_volts(rng, rail_V=10.0, n=400, lsb=10.0 / 4096):
    """A potentiometer voltage: rest, a ramp past the rail, quantised with noise."""
    t = np.arange(n) * 0.01
    v = np.clip(5.5 * (t - 0.5), 0.0, None) + rng.normal(0, 0.002, n)
    v = np.round(v / lsb) * lsb
    return t, np.clip(v, 0.0, rail_V)


def test_a_rail_is_found_where_the_reading_holds_full_scale():
    t, v = _lift_volts(np.random.default_rng(1))
    m = rail_mask(v)
    first = int(np.flatnonzero(v >= 10.0)[0])
    assert m[first:].all() and not m[:first].any()


@pytest.mark.parametrize("top", [4.0, 7.3, 9.5])
def test_a_plateau_below_full_scale_is_not_a_rail(top):
    # a steady reading that happens to be the record's maximum, held exactly (no noise)
    v = np.r_[np.linspace(0.0, top, 60), np.full(40, top)]
    assert not rail_mask(v).any()


def test_a_short_touch_of_full_scale_is_not_a_rail():
    v = np.r_[np.linspace(0.0, 9.99, 60), np.full(MIN_STRETCH - 1, 10.0), np.linspace(9.99, 9.0, 20)]
    assert not rail_mask(v).any()


def test_the_negative_rail_of_a_bipolar_input_and_not_the_zero_floor():
    v = np.r_[np.zeros(30), np.linspace(0.0, -4.99, 40), np.full(20, -5.0)]
    m = rail_mask(v)
    assert m.sum() == 20 and m[-20:].all()


def test_the_velocity_near_a_rail_is_censored_exactly_where_the_filter_reaches_it():
    t, v = _lift_volts(np.random.default_rng(2))
    cens = rail_mask(v)
    bad = depends_on(derivative_operator(t, 0.25), cens)
    # the derivative of the record and of the record with the rail replaced by anything
    # else agree exactly where the velocity is not censored
    other = v.copy()
    other[cens] = np.random.default_rng(0).normal(50.0, 10.0, cens.sum())
    same = np.isclose(differentiate(t, v, 0.25), differentiate(t, other, 0.25), rtol=0, atol=1e-9)
    assert np.array_equal(~bad, same)
    assert bad.sum() > cens.sum()  # the half window before the rail


def test_censored_outputs_of_a_run_frame():
    from hafo_id.identify.transient import censored_outputs

    t, v = _lift_volts(np.random.default_rng(3))
    frame = pd.DataFrame({"time_s": t, "position_V": v, "pressure_V": np.full(t.size, 2.5)})
    keep = t >= 0.4
    valid, onset = censored_outputs(frame, keep, 0.25, ("velocity", "pressure_rod"))
    assert onset is None  # no rod pressure here: no end stop to find
    assert set(valid) == {"velocity"}  # the pressure is never on a rail here
    assert valid["velocity"].size == keep.sum()
    assert valid["velocity"][:20].all() and not valid["velocity"][-20:].any()


# ----------------------------------------------------------------------------- the fit
TRUTH = {"cylinder_leak_area_m2": 8e-8, "fluid_bulk_modulus_Pa": 1.2e9}
WINDOW_S = 0.25


def _noisy_run(exp, r, x, rng, rpm, lbf):
    """A ``RunData`` of a simulated lift ``r``: measured position ``x``, the rod pressure
    with 3 kPa of noise (its full record in ``measured``), fitted from 0.1 s before the
    command; returns the run and the fitted window's mask."""
    from hafo_id.identify.transient import RunData

    t = r.time_s
    pr = r["pressure_rod_Pa"] + rng.normal(0, 3e3, t.size)
    keep = t >= exp.command_start_s - 0.1
    run = RunData("synthetic", f"s{rpm}_l{lbf}", exp, t[keep], differentiate(t, x, WINDOW_S)[keep],
                  pr[keep], float(rpm), exp.load_N, WINDOW_S, 2e-6, t, {"pressure_rod_Pa": pr})
    return run, keep


def _railed_runs(seed: int, rail_m: float, mask: bool):
    """Model-made lift runs whose potentiometer reads at most ``rail_m`` (a 10 V rail)."""
    from hafo_id.circuit import LiftExperiment
    from hafo_id.circuit.simulation import simulate
    from hafo_id.identify.transient import censored_outputs
    from hafo_id.parameters import load_parameters

    p = load_parameters("prototype", {"cylinder_stroke_m": 0.0508, **TRUTH})
    rng = np.random.default_rng(seed)
    m_per_V = rail_m / 10.0
    lsb_V = 10.0 / 4096
    out = []
    for rpm, lbf in ((800, 55), (1400, 105), (2000, 80)):
        exp = LiftExperiment.from_test_point(rpm, lbf, duration_s=1.6, sample_rate_Hz=100.0)
        r = simulate(p, exp)
        t = r.time_s
        volts = np.round((r["position_m"] + rng.normal(0, 2e-6, t.size)) / m_per_V / lsb_V) * lsb_V
        volts = np.clip(volts, 0.0, 10.0)
        run, keep = _noisy_run(exp, r, volts * m_per_V, rng, rpm, lbf)
        if mask:
            frame = pd.DataFrame({"time_s": t, "position_V": volts})
            run.valid, _ = censored_outputs(frame, keep, WINDOW_S, run.outputs)
        out.append(run)
    return out


def _spec():
    from hafo_id.identify.transient import BASELINE_FREE, ModelSpec
    from hafo_id.parameters import load_parameters

    free = tuple(fp for fp in BASELINE_FREE if fp.key in TRUTH)
    return ModelSpec(load_parameters("prototype", {"cylinder_stroke_m": 0.0508}), {}, free)


@pytest.mark.slow
def test_a_rail_left_out_of_the_fit_leaves_it_unbiased_and_fitted_as_readings_it_biases_it():
    from hafo_id.identify.transient import fit, run_metrics, simulate_runs

    probe = _railed_runs(5, rail_m=1.0, mask=True)
    travel = [float(np.ptp(r.velocity_m_s)) for r in probe]
    assert all(v > 0 for v in travel)
    # a rail at ~60 % of the slowest run's travel: every run reaches it
    from hafo_id.circuit.simulation import simulate
    from hafo_id.parameters import load_parameters

    p = load_parameters("prototype", {"cylinder_stroke_m": 0.0508, **TRUTH})
    strokes = [float(simulate(p, r.experiment)["position_m"][-1]) for r in probe]
    rail_m = 0.6 * min(strokes)
    masked = _railed_runs(5, rail_m, mask=True)
    assert all((~r.valid["velocity"]).sum() > 10 for r in masked)
    res = fit(_spec(), masked, max_nfev=40)
    assert res.success, res.message
    assert res.n_data < sum(r.n_residuals for r in masked)  # censored rows carry no information
    for key, truth in TRUTH.items():
        got, sd = res.values[key], res.stderr[key]
        assert sd is not None and abs(got - truth) <= 3 * sd, (key, got, sd, truth)
    # the metrics leave the rail out too: at the truth the velocity error is noise only
    sims = simulate_runs(_spec().with_values(TRUTH), [_spec().with_values(TRUTH).u0()], masked, 1)[0]
    assert max(run_metrics(s, r)["velocity_nrmse"] for s, r in zip(sims, masked, strict=True)) < 0.1
    # the same records fitted as if the rail were readings: the model pays for the instrument
    naive = _railed_runs(5, rail_m, mask=False)
    bad = fit(_spec(), naive, max_nfev=40)
    worst = max(abs(bad.values[k] - t) / max(bad.stderr[k] or 0.0, 1e-300) for k, t in TRUTH.items())
    assert worst > 3.0, bad.values


# ----------------------------------------------------------------------------- end stop
def _lift_pressure(rng, stop_s=None, drift_rel=0.0, n=300, noise_Pa=2e3):
    """A rod pressure: rest, a rise with an overshoot that rings down, a plateau with
    a slow drift, and (at ``stop_s``) the jump of a piston on its end stop."""
    t = np.arange(n) * 0.01
    rise = np.clip((t - 0.5) / 0.1, 0.0, 1.0)
    ring = np.where(t > 0.6, 0.25 * np.exp(-(t - 0.6) / 0.05) * np.cos(2 * np.pi * 20 * (t - 0.6)), 0.0)
    p = 12e5 * (rise + ring) * (1.0 + drift_rel * np.clip(t - 0.6, 0, None) / t[-1])
    if stop_s is not None:
        p = p + np.where(t >= stop_s, 30e5 * np.clip((t - stop_s) / 0.02 + 0.5, 0, 1), 0.0)
    return t, p + rng.normal(0, noise_Pa, n)


def test_an_end_stop_is_found_where_the_pressure_jumps_and_stays():
    from hafo_id.io.censoring import end_stop_onset_s

    for stop in (2.0, 2.5, 2.95):
        t, p = _lift_pressure(np.random.default_rng(4), stop_s=stop)
        assert end_stop_onset_s(t, p, 0.5) == pytest.approx(stop, abs=0.011), stop
    # the documented limit: a stop that holds more than half of the record after the
    # start transient sets the plateau's median, and is not found
    t, p = _lift_pressure(np.random.default_rng(4), stop_s=1.5)
    assert end_stop_onset_s(t, p, 0.5) is None


@pytest.mark.parametrize("drift", [0.0, 0.05, -0.05])
def test_no_end_stop_in_a_lift_that_overshoots_rings_and_drifts(drift):
    from hafo_id.io.censoring import end_stop_onset_s

    t, p = _lift_pressure(np.random.default_rng(5), drift_rel=drift)
    assert end_stop_onset_s(t, p, 0.5) is None


def test_every_output_is_censored_from_the_margin_before_an_end_stop():
    from hafo_id.identify.transient import censored_outputs
    from hafo_id.io.censoring import END_STOP_MARGIN_S

    t, p = _lift_pressure(np.random.default_rng(6), stop_s=2.5)
    x = np.clip(0.02 * (t - 0.5), 0.0, 0.04)
    frame = pd.DataFrame({"time_s": t, "position_V": x / 0.01016, "pressure_V": 0.5 + p / 862e3,
                          "pressure_rod_Pa": p, "pressure_cap_V": np.full(t.size, 1.0)})
    keep = t >= 0.25
    outputs = ("velocity", "pressure_rod", "current", "pressure_cap")
    valid, onset = censored_outputs(frame, keep, 0.25, outputs, command_start_s=0.5)
    assert onset == pytest.approx(2.5, abs=0.011)
    tk = t[keep]
    cut = tk >= onset - END_STOP_MARGIN_S
    for o in ("pressure_rod", "current", "pressure_cap"):
        assert np.array_equal(valid[o], ~cut), o
    # the velocity's window reaches the censored positions half a window earlier
    assert not valid["velocity"][cut].any() and valid["velocity"][tk < onset - END_STOP_MARGIN_S - 0.14].all()
    assert (~valid["velocity"]).sum() > cut.sum()


def test_a_stop_the_model_may_reach_before_the_record_shows_it_is_censored_from_the_position():
    """The plant's piston reaches the stroke end in the record's last sample (the
    pressure shows no stop), its potentiometer on the 10 V rail for the last second:
    the position's extrapolation censors the span a model with 5 % more flow would
    spend on the stop; a lift 40 % slower is left whole."""
    from hafo_id.identify.transient import censored_outputs
    from hafo_id.io.censoring import END_STOP_MARGIN_S, STROKE_FLOW_UNCERTAINTY_REL, end_stop_onset_s

    rng = np.random.default_rng(7)
    t, p = _lift_pressure(rng, stop_s=None)
    stroke, v = 0.2032, 0.2032 / 2.49  # at the stroke end at 2.99 s, the last sample
    x = np.clip(v * (t - 0.5), 0.0, None) + rng.normal(0, 2e-6, t.size)
    volts = np.minimum(x / 0.01016, 10.0)
    frame = pd.DataFrame({"time_s": t, "position_V": volts, "position_m": volts * 0.01016,
                          "pressure_V": 0.5 + p / 862e3, "pressure_rod_Pa": p})
    keep = t >= 0.25
    assert end_stop_onset_s(t, p, 0.5) is None
    valid, onset = censored_outputs(frame, keep, 0.25, ("velocity", "pressure_rod"), 0.5, stroke)
    expected = 2.99 - STROKE_FLOW_UNCERTAINTY_REL * 2.49
    assert onset == pytest.approx(expected, abs=0.02)
    tk = t[keep]
    assert np.array_equal(valid["pressure_rod"], tk < onset - END_STOP_MARGIN_S)
    # slower: the stroke end is 1.7 s past the record's end; only the rail is censored
    x_slow = np.clip(0.6 * v * (t - 0.5), 0.0, None) + rng.normal(0, 2e-6, t.size)
    volts = np.minimum(x_slow / 0.01016, 10.0)
    frame = frame.assign(position_V=volts, position_m=volts * 0.01016)
    valid, onset = censored_outputs(frame, keep, 0.25, ("velocity", "pressure_rod"), 0.5, stroke)
    assert onset is None and "pressure_rod" not in valid


def _stopped_runs(seed: int, stroke_m: float, censor: bool):
    """Model-made lift runs of a cylinder with stroke ``stroke_m`` whose last ~0.35 s
    is the piston on its end stop; ``censor``: the end stop left out (as prepared)."""
    from hafo_id.circuit import LiftExperiment
    from hafo_id.circuit.simulation import simulate
    from hafo_id.identify.transient import censored_outputs
    from hafo_id.parameters import load_parameters

    p = load_parameters("prototype", {"cylinder_stroke_m": stroke_m, **TRUTH})
    rng = np.random.default_rng(seed)
    out = []
    for rpm, lbf in ((1400, 55), (1400, 105), (2000, 80)):  # (800 rpm leaks too much to get there)
        probe = simulate(p, LiftExperiment.from_test_point(rpm, lbf, duration_s=8.0, sample_rate_Hz=100.0))
        reached = probe["position_m"] >= stroke_m - 1e-4
        assert reached.any(), (rpm, lbf)
        t_stop = float(probe.time_s[np.argmax(reached)])
        exp = LiftExperiment.from_test_point(rpm, lbf, duration_s=t_stop + 0.35, sample_rate_Hz=100.0)
        r = simulate(p, exp)
        t = r.time_s
        run, keep = _noisy_run(exp, r, r["position_m"] + rng.normal(0, 2e-6, t.size), rng, rpm, lbf)
        if censor:
            frame = pd.DataFrame({"time_s": t, "pressure_rod_Pa": run.measured["pressure_rod_Pa"]})
            run.valid, run.end_stop_s = censored_outputs(frame, keep, WINDOW_S, run.outputs, exp.command_start_s)
            assert run.end_stop_s == pytest.approx(t_stop, abs=0.03)
        out.append(run)
    return out


@pytest.mark.slow
def test_an_end_stop_left_out_of_the_fit_leaves_it_unbiased_when_the_stroke_is_a_little_off():
    """The lab's stroke is nominal: a model 1.5 mm short of the cylinder's reaches the
    stop a few tens of ms early.  With the stop censored the fit is unbiased; fitted
    as readings, the stop's tens of bar over that offset pull the parameters off."""
    from hafo_id.identify.transient import BASELINE_FREE, ModelSpec, fit
    from hafo_id.parameters import load_parameters

    true_stroke, model_stroke = 0.0508, 0.0493
    spec = ModelSpec(load_parameters("prototype", {"cylinder_stroke_m": model_stroke}), {},
                     tuple(fp for fp in BASELINE_FREE if fp.key in TRUTH))
    good = fit(spec, _stopped_runs(7, true_stroke, censor=True), max_nfev=40)
    assert good.success, good.message
    for key, truth in TRUTH.items():
        got, sd = good.values[key], good.stderr[key]
        assert sd is not None and abs(got - truth) <= 3 * sd, (key, got, sd, truth)
    bad = fit(spec, _stopped_runs(7, true_stroke, censor=False), max_nfev=40)
    worst = max(abs(bad.values[k] - t) / max(bad.stderr[k] or 0.0, 1e-300) for k, t in TRUTH.items())
    assert worst > 3.0, bad.values
