"""One parameter vocabulary (issue #18 item 2): the prototype set, an effect's parameters
and a fit's free parameters are one type, and a free parameter is a declared parameter
with its hint resolved."""

from __future__ import annotations

import doctest
import math

import pytest

import hafo_id.parameters.vocabulary as vocabulary
from hafo_id.diagnose.candidates import candidate_parameters, candidate_starts, nuisance_priors
from hafo_id.effects import EFFECTS, get_effect
from hafo_id.identify.transient import BASELINE_FREE, SENSOR, SENSOR_PARAMETERS
from hafo_id.parameters import SPEC_BY_NAME, SPECS, load_parameters
from hafo_id.parameters.vocabulary import Hint, LabPrior, Parameter


def test_the_prototype_set_the_effects_and_the_fits_share_one_type():
    effect_parameters = [p for eff in EFFECTS.values() for p in eff.parameters]
    free = [*BASELINE_FREE, *(fp for fps in candidate_parameters().values() for fp in fps)]
    assert {type(p) for p in (*SPECS, *effect_parameters, *free)} == {Parameter}
    # an effect owns its parameters: their keys are the outputs' "<effect>.<name>"
    assert all(p.key == f"{name}.{p.name}" for name, eff in EFFECTS.items() for p in eff.parameters)
    assert all(fp.vary and fp.hint is not None for fp in free)
    assert not any(p.vary for p in (*SPECS, *effect_parameters))


def test_a_free_parameter_is_the_declaration_with_its_hint_resolved():
    # the hint's fit bounds are intersected with the physical range
    p = Parameter("k", "N", "a coefficient", value=1.0, lower=0.5, upper=10.0, effect="e",
                  hint=Hint(2.0, 0.1, 20.0, starts=(1.0, 5.0)))
    fp = p.varied()
    assert (fp.vary, fp.value, fp.lower, fp.upper, fp.key) == (True, 2.0, 0.5, 10.0, "e.k")
    assert fp.hint.starts == (1.0, 5.0) and fp.hint.log
    # on the log scale, a value at its bound realises inside the bounds (exp(log(x)) may not)
    assert fp.lower <= fp.from_u(fp.to_u(fp.lower)) and fp.from_u(fp.to_u(fp.upper)) <= fp.upper
    assert fp.bounds_u() == (math.log(0.5), math.log(10.0))
    # a fit's own range is taken as given (the drive fit's gains)
    gains = SPEC_BY_NAME["controller_kp_V_s_rad"].varied(lower=1e-3, upper=10.0)
    assert (gains.value, gains.lower, gains.upper) == (0.09, 1e-3, 10.0)
    with pytest.raises(ValueError, match="log scale"):
        SPEC_BY_NAME["pipe_length_m"].varied(start=1.0)  # fit bounds [0, inf) are not positive
    with pytest.raises(ValueError, match="outside its fit bounds"):
        p.varied(start=50.0)
    with pytest.raises(ValueError, match="no fit hint"):
        SPEC_BY_NAME["pipe_length_m"].varied()


def test_the_baseline_starts_from_the_prototype_sets_hints():
    by_key = {fp.key: fp for fp in BASELINE_FREE}
    assert [(k, fp.value, fp.lower, fp.upper, fp.hint.log) for k, fp in by_key.items()] == [
        ("cylinder_leak_area_m2", 1e-7, 1e-10, 2e-6, True),
        ("fluid_bulk_modulus_Pa", 1.0e9, 5e7, 2.5e9, True),
        ("controller_kp_V_s_rad", 0.09, 0.005, 5.0, True),
        ("controller_ki_V_rad", 0.75, 0.02, 50.0, True),
        (f"{SENSOR}.pressure_gain_error", 0.0, -0.03, 0.03, False),
        (f"{SENSOR}.position_gain_error", 0.0, -0.03, 0.03, False)]
    # a lab prior is not part of the resolved hint: it is resolved per dataset
    assert all(fp.hint.prior is None for fp in BASELINE_FREE)


def test_lab_priors_resolve_against_the_rig_and_the_dataset():
    params = load_parameters("prototype")
    meta = {"calibration": {"pressure": {"accuracy_rel": 0.004}},
            "check_valve": {"cracking_tolerance_rel": 0.1}}
    priors = nuisance_priors(meta, params)
    assert priors["sensor.pressure_gain_error"] == (0.0, 0.004)
    nominal = params.check_valve_cap_cracking_Pa
    mean, sd = priors["check_valve_cracking.cracking_pressure_Pa"]
    assert mean == nominal and sd == pytest.approx(0.1 * nominal, rel=1e-12)
    declared = get_effect("check_valve_cracking").parameters[0].hint.prior
    assert declared == LabPrior("check_valve.cracking_tolerance_rel", "check_valve_cap_cracking_Pa")
    assert set(priors) == {p.key for p in SENSOR_PARAMETERS.values()} | {
        "check_valve_cracking.cracking_pressure_Pa"}
    # the threshold's declared starts are the candidate's
    assert candidate_starts("motor_torque_limit") == [
        {"motor_torque_limit.current_limit_A": s} for s in (1.5, 2.5, 3.5, 5.0)]


def test_the_vocabulary_example_runs():
    assert doctest.testmod(vocabulary, optionflags=doctest.NORMALIZE_WHITESPACE).failed == 0
