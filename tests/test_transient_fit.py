"""The transient fit (lmfit on simulated lift runs) recovers the parameters that made
the data, within its stated uncertainty; a parameter the data cannot see is flagged (flat profile)."""

from __future__ import annotations

import numpy as np
import pytest

from hafo_id.circuit import LiftExperiment
from hafo_id.circuit.simulation import simulate
from hafo_id.identify.transient import SENSOR_PARAMETERS, ModelSpec, RunData, fit
from hafo_id.io.ingest import differentiate
from hafo_id.parameters import SPEC_BY_NAME, load_parameters

TRUTH = {"cylinder_leak_area_m2": 8e-8, "fluid_bulk_modulus_Pa": 1.2e9}
NOISE_PA = 3e3        # pressure noise (std)
NOISE_M = 2e-6        # position noise (std)
WINDOW_S = 0.25


def _runs(seed: int, noise_scale: float = 1.0) -> list[RunData]:
    p = load_parameters("prototype", {"cylinder_stroke_m": 0.0508, **TRUTH})
    rng = np.random.default_rng(seed)
    out = []
    for rpm, lbf in ((800, 55), (1400, 105), (2000, 80)):
        exp = LiftExperiment.from_test_point(rpm, lbf, duration_s=1.6, sample_rate_Hz=100.0)
        r = simulate(p, exp)
        t = r.time_s
        x = r["position_m"] + rng.normal(0, NOISE_M * noise_scale, t.size)
        pr = r["pressure_rod_Pa"] + rng.normal(0, NOISE_PA * noise_scale, t.size)
        keep = t >= exp.command_start_s - 0.1
        out.append(RunData("synthetic", f"s{rpm}_l{lbf}", exp, t[keep], differentiate(t, x, WINDOW_S)[keep],
                           pr[keep], float(rpm), exp.load_N, WINDOW_S, NOISE_M * noise_scale, t))
    return out


def _spec(extra: tuple = ()) -> ModelSpec:
    free = (SPEC_BY_NAME["cylinder_leak_area_m2"].varied(start=1.5e-7),
            SPEC_BY_NAME["fluid_bulk_modulus_Pa"].varied(start=0.7e9), *extra)
    return ModelSpec(load_parameters("prototype", {"cylinder_stroke_m": 0.0508}), {}, free)


@pytest.mark.parametrize("seed", [1, 2])
def test_fit_recovers_the_truth_within_its_stated_uncertainty(seed):
    res = fit(_spec(), _runs(seed), max_nfev=40)
    assert res.success, res.message
    for key, truth in TRUTH.items():
        got, sd = res.values[key], res.stderr[key]
        assert sd is not None and 0 < sd < 0.2 * truth
        assert abs(got - truth) <= 3 * sd, (key, got, sd, truth)
    assert "cylinder_leak_area_m2~fluid_bulk_modulus_Pa" in res.correlations
    assert res.tau_int >= 1.0 and res.n_eff <= res.n_data
    assert "lmfit" in res.fit_doc()["method"]


def test_the_integrator_tolerance_follows_the_records_precision():
    """The integrator's error is part of the objective: negligible against the
    noise of ordinary records (the loosest tolerance is kept), not against records a
    thousand times more precise (a tighter one is chosen, and at it the integrator's
    part is within the bar).  The integrator's part shrinks as the tolerance does."""
    from hafo_id.identify.transient import MAX_SOLVER_ERROR_S2TAU, solver_tolerance

    runs = _runs(1)
    rtol, doc = solver_tolerance(fit(_spec(), runs, max_nfev=40), runs, n_jobs=1)
    assert rtol == 1e-6, doc
    runs = _runs(1, noise_scale=1e-3)
    rtol, doc = solver_tolerance(fit(_spec(), runs, max_nfev=40), runs, n_jobs=1)
    noise = doc["noise_s2tau"]
    assert rtol < 1e-6 and noise["1e-06"] > MAX_SOLVER_ERROR_S2TAU, doc
    assert noise[f"{rtol:g}"] <= MAX_SOLVER_ERROR_S2TAU or rtol == 1e-8
    assert noise["1e-06"] > noise["1e-07"] > noise["1e-08"] == 0.0


def test_a_parameter_the_data_cannot_see_is_flagged():
    # the drive's set-value scale is informational: the simulated lift does not depend
    # on it, so its profile is flat, it gets no standard error, and the others still do
    blind = SPEC_BY_NAME["motor_setpoint_scale_rad_s_V"].varied(start=60.0, lower=1.0, upper=1e3)
    res = fit(_spec((blind,)), _runs(3), max_nfev=20)
    assert any(f.startswith("motor_setpoint_scale_rad_s_V: flat profile") for f in res.flags), res.flags
    assert res.stderr["motor_setpoint_scale_rad_s_V"] is None
    for key, truth in TRUTH.items():
        assert abs(res.values[key] - truth) <= 3 * res.stderr[key]


def test_a_prior_is_a_penalty_the_data_can_outweigh_only_with_evidence():
    """MAP: a nuisance with a prior.  The records carry no gain error; a prior centred
    on a 2 % pressure-gain error pulls the fit there when it is tight (the lab says it
    knows) and leaves the data's answer when it is loose; the posterior standard error
    never exceeds the prior's."""
    gain = SENSOR_PARAMETERS["pressure_gain_error"].varied(lower=-0.05, upper=0.05)
    runs = _runs(4)
    key = "sensor.pressure_gain_error"
    tight = fit(_spec((gain,)).with_priors({key: (0.02, 1e-4)}), runs, max_nfev=30)
    loose = fit(_spec((gain,)).with_priors({key: (0.02, 1.0)}), runs, max_nfev=30)
    assert tight.values[key] == pytest.approx(0.02, abs=5e-4)
    assert tight.stderr[key] <= 1e-4 * 1.01
    assert abs(loose.values[key]) <= 3 * loose.stderr[key]  # the truth (0) within its interval
    # the penalty is part of the objective the information criteria see
    assert tight.chisqr > loose.chisqr
