"""The diagnosis's error model (hafo_id.diagnose.error_model): a residual variance per
run, output and phase, never below the output's noise."""

from __future__ import annotations

import numpy as np
import pytest


def _run(rng, name="s1400_l080"):
    """A lift run's measured signals: rest, a 0.2 s rise, a plateau (100 Hz)."""
    from hafo_id.circuit import LiftExperiment
    from hafo_id.identify.transient import RunData

    t = np.arange(0.25, 3.0, 0.01)
    start = 0.5
    ramp = np.clip((t - start) / 0.2, 0.0, 1.0)
    v = 0.05 * ramp + rng.normal(0, 1e-5, t.size)
    p = 1.2e6 * ramp + rng.normal(0, 2e3, t.size)
    x = np.cumsum(0.05 * ramp) * 0.01 + rng.normal(0, 1e-6, t.size)
    exp = LiftExperiment.from_rpm(1400.0, 356.0, duration_s=3.0)
    assert exp.command_start_s == pytest.approx(start)
    return RunData("synthetic", name, exp, t, v, p, 1400.0, 356.0, 0.25, 1e-6, t, {"position_m": x})


def _phase_masks(run):
    from hafo_id.diagnose.residual_tests import run_phases

    return {k: (run.t_s >= lo) & (run.t_s < hi) for k, (lo, hi) in run_phases(run).items()}


def test_each_block_is_weighed_by_its_own_spread_and_the_sum_of_squares_is_kept():
    from hafo_id.diagnose.error_model import noise_in_residual_units, phase_weights

    rng = np.random.default_rng(1)
    run = _run(rng)
    masks = _phase_masks(run)
    assert all(m.sum() >= 12 for m in masks.values())
    noise = noise_in_residual_units(run)
    # residual spreads per phase, far above the noise (a model error), in residual units
    sd = {"velocity": {"start": 3.0, "rise": 40.0, "plateau": 5.0},
          "pressure_rod": {"start": 2.0, "rise": 60.0, "plateau": 8.0}}
    blocks = []
    for out in ("velocity", "pressure_rod"):
        e = np.zeros(run.t_s.size)
        for ph, m in masks.items():
            e[m] = rng.normal(0, sd[out][ph] * noise[out], m.sum())
        blocks.append(e)
    r = np.concatenate(blocks)
    (w,) = phase_weights(r, [run])
    for k, out in enumerate(("velocity", "pressure_rod")):
        e = blocks[k]
        for m in masks.values():
            rms = float(np.sqrt(np.mean(e[m] ** 2)))
            assert np.allclose(w[out][m], w[out][m][0])  # one weight per block
            # weight times the block's rms is one constant over all blocks
            assert w[out][m][0] * rms == pytest.approx(w["pressure_rod"][masks["plateau"]][0]
                                                       * np.sqrt(np.mean(blocks[1][masks["plateau"]] ** 2)), rel=1e-9)
    weighted = np.concatenate([blocks[0] * w["velocity"], blocks[1] * w["pressure_rod"]])
    assert float(weighted @ weighted) == pytest.approx(float(r @ r), rel=1e-12)


def test_a_block_at_the_noise_is_weighed_by_the_noise_not_by_its_chance_spread():
    from hafo_id.diagnose.error_model import noise_in_residual_units, phase_weights

    rng = np.random.default_rng(2)
    run = _run(rng)
    masks = _phase_masks(run)
    noise = noise_in_residual_units(run)
    e_v = np.where(masks["rise"], rng.normal(0, 30 * noise["velocity"], run.t_s.size), 0.0)
    e_v[masks["plateau"]] = 0.1 * noise["velocity"]  # far below the noise: a perfect fit
    e_p = rng.normal(0, noise["pressure_rod"], run.t_s.size)
    (w,) = phase_weights(np.concatenate([e_v, e_p]), [run])
    ratio = w["velocity"][masks["plateau"]][0] / w["velocity"][masks["rise"]][0]
    rise_rms = float(np.sqrt(np.mean(e_v[masks["rise"]] ** 2)))
    assert ratio == pytest.approx(rise_rms / noise["velocity"], rel=1e-9)


def test_censored_samples_take_no_part_and_the_rows_must_match():
    from hafo_id.diagnose.error_model import phase_weights

    rng = np.random.default_rng(3)
    run = _run(rng)
    masks = _phase_masks(run)
    e = rng.normal(0, 1e-3, 2 * run.t_s.size)
    cut = run.t_s > 2.5
    run.valid = {"pressure_rod": ~cut}
    spoiled = e.copy()
    spoiled[run.t_s.size:][cut] = 1e3  # a censored reading must not move the plateau's weight
    (a,) = phase_weights(e, [run])
    (b,) = phase_weights(spoiled, [run])
    m = masks["plateau"] & ~cut
    assert b["pressure_rod"][m][0] / b["velocity"][m][0] == pytest.approx(
        a["pressure_rod"][m][0] / a["velocity"][m][0], rel=1e-9)
    with pytest.raises(ValueError, match="residual rows"):
        phase_weights(e[:-1], [run])


def test_reweighted_rows_are_the_weighted_runs_residual_vector():
    from hafo_id.diagnose.error_model import reweighted, weighted_runs
    from hafo_id.identify.transient import SimulatedRun, residual_vector

    rng = np.random.default_rng(4)
    runs = [_run(rng, "a"), _run(rng, "b")]
    sims = [SimulatedRun(r.velocity_m_s + rng.normal(0, 1e-3, r.t_s.size),
                         r.pressure_Pa + rng.normal(0, 5e3, r.t_s.size), {}) for r in runs]
    r0 = residual_vector(sims, runs)
    heavy = weighted_runs(r0, runs)
    np.testing.assert_allclose(reweighted(r0, heavy), residual_vector(sims, heavy), rtol=1e-12, atol=0)


def test_weights_carried_to_another_record_of_the_same_runs_give_the_same_objective():
    """The advice check refits on a new record of the same protocol: carried by run name
    and instant, its rows weigh as the fit's did (the same weighted sum of squares for
    the same residuals), also on a grid shifted by a fraction of a sample."""
    from dataclasses import replace

    from hafo_id.diagnose.error_model import carried_weights, weighted_runs

    rng = np.random.default_rng(4)
    a, b = _run(rng, "s1400_l080"), _run(rng, "s0800_l080")
    r = rng.normal(0, 1, 2 * (a.t_s.size + b.t_s.size)) * np.r_[np.full(a.t_s.size, 1.0), np.full(a.t_s.size, 9.0),
                                                                 np.full(b.t_s.size, 2.0), np.full(b.t_s.size, 0.5)]
    weighted = weighted_runs(r, [a, b])
    fresh = [_run(np.random.default_rng(9), "s0800_l080"), _run(np.random.default_rng(8), "s1400_l080")]
    carried = carried_weights(weighted, fresh)
    by_name = {w.name: w for w in weighted}
    for run in carried:
        for o in ("velocity", "pressure_rod"):
            assert np.array_equal(run.weight(o), by_name[run.name].weight(o))
    # a grid 3 ms later: each instant takes the phase weight of the latest earlier instant
    late = replace(fresh[1], t_s=fresh[1].t_s + 0.003)
    (moved,) = carried_weights(weighted, [late])
    w0 = by_name["s1400_l080"].weight("pressure_rod")
    assert np.array_equal(moved.weight("pressure_rod"), w0)
    with pytest.raises(ValueError, match="s2000_l080"):
        carried_weights(weighted, [replace(late, name="s2000_l080")])
