"""Identifiability (Fisher information at the optimum) and computed experiment advice.

Closed forms on linear toy problems, then the plant: a lift test with rod pressure only,
seal preload and a cracking pressure above the datasheet's, leaves the preload traded
against the cap area times the cracking pressure; the advised channel (cap-side
pressure) is recorded, the model refitted with it, and the combination's sd shrinks by
the factor the information matrix predicted (within a factor of 2)."""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from hafo_id.diagnose.identifiability import (
    fisher_information,
    loose_combinations,
    shrink_factor,
)

ROOT = Path(__file__).resolve().parents[1]


def _sum_problem(n=400, sigma=0.01, prior_sd=10.0):
    """Residuals r_i = (a + b - y_i) / sigma: a and b enter only as their sum; weak
    Gaussian priors (sd ``prior_sd``) on both as penalty rows.  Returns the information."""
    J = np.column_stack([np.ones(n), np.ones(n)]) / sigma
    P = np.eye(2) / prior_sd
    return fisher_information(np.vstack([J, P]), s2=1.0, tau=1.0)


def test_fisher_information_matches_the_fits_covariance_scaling():
    rng = np.random.default_rng(1)
    J = rng.normal(size=(50, 3))
    info = fisher_information(J, s2=0.04, tau=3.0)
    # the fit's covariance is s^2 tau (J^T J)^-1: the information is its inverse
    np.testing.assert_allclose(np.linalg.inv(info), 0.04 * 3.0 * np.linalg.inv(J.T @ J), rtol=1e-10)
    from hafo_id.identify import IdentificationError

    with pytest.raises(IdentificationError, match="s2 > 0"):
        fisher_information(J, s2=0.0, tau=1.0)


def test_two_parameters_entering_as_their_sum():
    prior_sd = 10.0
    info = _sum_problem(prior_sd=prior_sd)
    loose = loose_combinations(info, ["a", "b"], [1.0, 2.0], [False, False], ["m", "m"])
    assert len(loose) == 1
    (c,) = loose
    # the data fix a + b; along a - b only the priors inform: sd of (a - b)/sqrt(2) = prior sd
    assert c["relative_sd"] == pytest.approx(prior_sd, rel=1e-6)
    assert sorted(c["members"]) == ["a", "b"]
    m = re.fullmatch(r"([ab]) \+ ([0-9.e+-]+) \* ([ab])", c["combination"])
    assert m, c["combination"]
    assert float(m.group(2)) == pytest.approx(1.0, rel=1e-3)
    # the direction trades them: equal and opposite relative changes
    d = c["direction"]
    assert d["a"] == pytest.approx(-d["b"], rel=1e-6)


def test_adding_a_channel_that_measures_one_of_them():
    """A channel y = a with noise sigma_m (n_m samples): the loose sd shrinks by
    sqrt(1 + p^2 n_m / (2 sigma_m^2)) once a + b is fixed exactly (closed form)."""
    p, sigma_m, n_m = 10.0, 0.5, 8
    info = _sum_problem(n=10**4, sigma=1e-2, prior_sd=p)  # a + b practically exact (1e8)
    (c,) = loose_combinations(info, ["a", "b"], [1.0, 2.0], [False, False], ["m", "m"])
    Jm = np.column_stack([np.ones(n_m), np.zeros(n_m)]) / sigma_m
    f = shrink_factor(info, c["_v"], Jm.T @ Jm)
    assert f == pytest.approx(math.sqrt(1 + p**2 * n_m / (2 * sigma_m**2)), rel=1e-4)


def test_a_new_channels_gain_error_is_marginalised():
    """The channel y = (1 + g) a, g ~ N(0, s_g^2): at a = a0 it measures a with the extra
    error a0 s_g (eq. 2 of the module), the factor sqrt(1 + p^2 / (2 (sigma_m^2 / n_m +
    a0^2 s_g^2)))."""
    p, sigma_m, n_m, a0, s_g = 10.0, 0.5, 8, 3.0, 0.02
    info = _sum_problem(n=10**4, sigma=1e-2, prior_sd=p)
    (c,) = loose_combinations(info, ["a", "b"], [a0, 2.0], [False, False], ["m", "m"])
    Jm = np.column_stack([np.ones(n_m), np.zeros(n_m), np.full(n_m, a0)]) / sigma_m
    f = shrink_factor(info, c["_v"], Jm.T @ Jm, n_extra=1, extra_prior=[1 / s_g**2])
    var_eff = sigma_m**2 / n_m + (a0 * s_g) ** 2
    assert f == pytest.approx(math.sqrt(1 + p**2 / (2 * var_eff)), rel=1e-4)


def test_preload_and_cracking_pressure_named_in_physical_units():
    """Log coordinates: the rod pressure sees F + A_C p_crack only; the cracking pressure
    has its datasheet prior (10 %).  The combination is named with the cap area."""
    F, p_crack, A_C = 40.0, 8.6e5, 5.7e-4
    n, sigma = 300, 2.0  # rows (F + A_C p - y) / sigma, in N
    J = np.column_stack([np.full(n, F), np.full(n, A_C * p_crack)]) / sigma  # d/du = x d/dx
    prior = np.diag([1 / 10.0, 1 / 0.10])  # F: vague (1000 %); p_crack: 10 %
    info = fisher_information(np.vstack([J, prior]), 1.0, 1.0)
    keys = ["seal_friction.F_coulomb_N", "check_valve_cracking.cracking_pressure_Pa"]
    loose = loose_combinations(info, keys, [F, p_crack], [True, True], ["N", "Pa"])
    c = loose[0]
    assert c["members"][0] == keys[0] and set(c["members"]) == set(keys)
    m = re.fullmatch(r"seal_friction\.F_coulomb_N \+ ([0-9.e+-]+) m2 \* check_valve_cracking\.cracking_pressure_Pa",
                     c["combination"])
    assert m, c["combination"]
    assert float(m.group(1)) == pytest.approx(A_C, rel=0.02)
    # along the trade the preload is known only through the prior on p_crack:
    # sd(F) = A_C p_crack 0.10 -> relative (A_C p_crack / F) 0.10 = 1.2
    assert c["relative_sd"] == pytest.approx(A_C * p_crack * 0.10 / F, rel=0.05)


def test_a_member_on_its_bound_caveats_the_combination_and_its_factors():
    """The local analysis at a bound: the combination says which member is on which
    bound, and every computed factor on it says it is a local estimate; advice on other
    combinations and the uncomputed protocol remark are left as they are."""
    from hafo_id.diagnose.identifiability import mark_bound_members

    leak, kp = "cylinder_leak_area_m2", "controller_kp_V_s_rad"
    loose = [{"combination": "A", "members": [leak, kp], "words": "the leak area and the gain trade"},
             {"combination": "B", "members": ["seal_friction.F_coulomb_N"], "words": "the preload"}]
    advice = [{"shrinks": "A", "factor": 22.7, "words": "record the motor speed: 22.7-fold"},
              {"shrinks": "A", "factor": None, "words": "lower the weight"},
              {"shrinks": "B", "factor": 3.0, "words": "record the supply current: 3.0-fold"}]
    mark_bound_members(loose, advice, {kp: "upper"})
    assert loose[0]["on_bound"] == {kp: "upper"} and "upper bound" in loose[0]["words"]
    assert "on_bound" not in loose[1] and loose[1]["words"] == "the preload"
    assert advice[0]["on_bound"] == {kp: "upper"} and "local estimate" in advice[0]["words"]
    assert advice[0]["words"].startswith("record the motor speed: 22.7-fold")
    assert advice[1]["words"] == "lower the weight" and "on_bound" not in advice[1]
    assert advice[2]["words"] == "record the supply current: 3.0-fold"


# ----------------------------------------------------------------------------- plant


def _record(tmp: Path, name: str, channels: tuple[str, ...]):
    from hafo_id.bench.lift_rig import Hardware, LiftRigTruth
    from hafo_id.bench.lift_test import LiftProtocol, record_lift_test
    from hafo_id.io.ingest import ingest
    from hafo_id.io.units import PSI_PA

    # a seal preload of 40 N and a cap-side check valve cracking at 145 psi where the
    # datasheet (dataset.yaml) says 125 psi; no free gas (an effect of its own)
    rig = LiftRigTruth(friction_preload_N=40.0, cap_valve_cracking_Pa=145 * PSI_PA, free_gas_fraction=0.0)
    proto = LiftProtocol(speeds_rpm=(800, 2000), loads_lbf=(55, 105), duration_s=2.3, channels=channels)
    rec = record_lift_test(name, Hardware(rig=rig), seed=5, protocol=proto)
    raw = tmp / "raw"
    for other in ("dyno-maxon-370426-bench", "pump-tfh040-bench"):
        if not (raw / other).exists():
            shutil.copytree(ROOT / "data" / "raw" / other, raw / other)
    rec.write(raw)
    return ingest(raw / name, tmp / "p" / name)


@pytest.mark.slow
def test_plant_advised_channel_shrinks_the_loose_combination_as_predicted(tmp_path):
    from hafo_id.diagnose import identifiability as idf
    from hafo_id.diagnose.candidates import candidate_parameters, nuisance_priors
    from hafo_id.diagnose.jobs import baseline_spec, lift_parameters
    from hafo_id.identify.transient import ModelSpec, fit, prepare_runs
    from hafo_id.io.units import PSI_PA

    ds = _record(tmp_path, "lift-rod", ("position", "pressure_rod"))
    params = lift_parameters(ds.metadata_si)
    runs = prepare_runs([ds])
    cand = candidate_parameters()
    free = baseline_spec(params, None).free + (cand["seal_friction"][0], cand["check_valve_cracking"][0])
    spec = ModelSpec(params, {}, free).with_priors(nuisance_priors(ds.metadata_si, params))
    res = fit(spec, runs, max_nfev=60, n_jobs=2)
    # the information is the fit's own: its inverse gives back the fit's standard errors
    sens = idf.sensitivities(res, runs)
    sd_u = np.sqrt(np.diag(np.linalg.inv(idf.fisher_information(sens.jac, sens.s2, sens.tau))))
    for fp, sdu, x in zip(res.spec.free, sd_u, res.u, strict=True):
        expected = fp.from_u(float(x)) * sdu if fp.hint.log else sdu
        assert res.stderr[fp.key] == pytest.approx(expected, rel=0.02), fp.key
    out = idf.analyse(res, runs, ds.metadata_si, recorded=["position", "pressure_rod"])
    crack = "check_valve_cracking.cracking_pressure_Pa"
    pre = "seal_friction.F_coulomb_N"
    (comb,) = [c for c in out["_loose"] if c["relative_sd"] and {pre, crack} <= set(c["members"])]
    # named as the sum the rod pressure sees: preload + cap area x cracking pressure
    a = float(re.search(r"\+ ([0-9.e+-]+) m2 \*", comb["combination"]).group(1))
    assert a == pytest.approx(ds.metadata_si["cylinder"]["area_cap_m2"], rel=0.25), comb["combination"]
    advice = [x for x in out["advice"] if x["shrinks"] == comb["combination"]]
    best = max((x for x in advice if x["factor"] is not None), key=lambda x: x["factor"])
    assert best["record"] == "cap-side pressure", advice
    assert any(x["kind"] == "protocol" and "lower" in x["words"] for x in advice)
    predicted = best["factor"]
    assert predicted > 1.2

    # record what was advised: the same rig with the cap-side transducer, refit with it
    ds2 = _record(tmp_path, "lift-cap", ("position", "pressure_rod", "pressure_cap"))
    runs2 = prepare_runs([ds2])
    meas = {"pressure_cap": idf.channel_measurements([ds2], runs2, "pressure_cap")}
    refit = idf.refit_with_channels(res, runs2, meas, ds2.metadata_si, max_nfev=20)
    measured = comb["relative_sd"] / refit.sd_of(comb, res)
    assert predicted / 2 <= measured <= predicted * 2, (predicted, measured)
    assert measured > 1.2
    # and the channel does what it is for: the cracking pressure moves towards the truth
    truth = 145 * PSI_PA
    after = refit.spec.values(refit.u)[crack]
    assert abs(after - truth) < abs(res.values[crack] - truth), (res.values[crack], after)


# ----------------------------------------------------------------------------- report


def _doc():
    comb = "seal_friction.F_coulomb_N + 5.4e-04 m2 * check_valve_cracking.cracking_pressure_Pa"
    return {
        "identifiability": [{"combination": comb, "relative_sd": 0.48, "members": [],
                             "words": "the records do not tell the seal preload friction and the cracking "
                                      "pressure apart"}],
        "advice": [
            {"record": "supply current", "shrinks": comb, "factor": 1.37,
             "words": "record the supply current: the uncertainty would shrink 1.4-fold"},
            {"record": "cap-side pressure", "shrinks": comb, "factor": 6.0,
             "words": "record the cap-side pressure: the uncertainty would shrink 6.0-fold"},
            {"record": "lowering the weight", "shrinks": comb, "factor": None,
             "words": "lower the weight under control as well as lifting it: friction reverses"},
        ],
    }


def test_what_to_record_next_in_a_labs_words():
    from hafo_id.report.sections_advice import record_next_section
    from hafo_id.report.sections_diagnosis import _record_next

    paras = record_next_section(_doc())
    text = [" ".join(x if isinstance(x, str) else next(iter(x.values())) for x in p) for p in paras]
    assert text[0].startswith("Loose:") and "relative sd 0.48" in text[0]
    assert any(isinstance(x, dict) and x.get("code", "").startswith("seal_friction.F_coulomb_N")
               for x in paras[0])
    # computed advice best first, then the remark that has no computed factor
    assert text[1].startswith("Record the cap-side pressure") and "6.0-fold" in text[1]
    assert text[2].startswith("Record the supply current")
    assert text[3].startswith("Lower the weight")
    assert _record_next(_doc()) == paras  # the report's section is this builder's
    assert record_next_section({}) == []
    failed = record_next_section({"identifiability": None, "advice": None,
                                  "identifiability_error": "dataset x: solver failed"})
    assert "did not run" in failed[0][0]


@pytest.mark.slow
def test_the_report_says_what_to_record_next(tmp_path):
    import json

    import pypdf
    from test_report import CONFIG, DIAGNOSIS, populate, squash

    from hafo_id.report.build import build_dataset_report

    processed, reports = populate(tmp_path)
    (reports / "diagnosis.json").write_text(json.dumps({**DIAGNOSIS, **_doc()}))
    pdf = build_dataset_report(processed, reports, "lift-example", CONFIG, reports / "lift-example.pdf")
    first = squash(pypdf.PdfReader(pdf).pages[0].extract_text())
    start = first.index("Whattorecordnext")
    assert "Loose:" in first[start:]
    assert "Recordthecap-sidepressure" in first[start:] and "6.0-fold" in first[start:]
    # the best advice comes before the weaker one, and the lowering remark follows
    assert first.index("Recordthecap-sidepressure") < first.index("Recordthesupplycurrent") \
        < first.index("Lowertheweight")
