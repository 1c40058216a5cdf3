"""An effect is one file: an effect declared here, in tests/, with no file under src/
touched, is simulated, checked against its closed form and its analytic Jacobian, and
fitted back by the transient fit from candidate hints read off its declaration.

The effect is the worked example of docs/effects.md: a return spring on the rod (a
gas spring or a bellows that the lift has to compress),

``F = -(F_0 + k x)``  on the piston, in the direction of retraction (hook ``piston_force``),

with preload ``F_0`` and stiffness ``k``.  With ``k = 0`` it is a constant force opposing
the lift: in the steady lift eq. (2.9) gives ``p_R = (F_load + F_0 + p_C A_C + D v) / A_R``,
so the rod plateau moves by ``F_0 / A_R`` at the same cap pressure and speed.
"""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest

from hafo_id._jit import kernel, stable_key
from hafo_id.circuit import LiftExperiment
from hafo_id.circuit import layout as L
from hafo_id.circuit.linalg import JACOBIAN_PATTERN
from hafo_id.circuit.packing import current_layout, pack
from hafo_id.circuit.rhs import circuit, evaluate
from hafo_id.circuit.simulation import STATE_SCALE, lift_integrator, simulate
from hafo_id.effects import EFFECTS, Effect, Hint, Parameter, register, registered, unregister
from hafo_id.parameters import load_parameters

NAME = "return_spring_test"


@kernel
def return_spring_force(pressure_rod_Pa, pressure_cap_Pa, position_m, velocity_m_s, p, b):
    """Hook ``piston_force``: ``-(F_0 + k x)`` and its derivatives; ``p[b]`` = F_0,
    ``p[b + 1]`` = k."""
    preload_N = p[b]
    stiffness_N_m = p[b + 1]
    return -(preload_N + stiffness_N_m * position_m), 0.0, 0.0, -stiffness_N_m, 0.0


SPRING = Effect(
    name=NAME,
    summary="a return spring on the rod: preload plus stiffness opposing the lift (test)",
    physics=__doc__,
    parameters=(
        Parameter("preload_N", "N", "spring force at the extended end stop F_0", value=10.0, lower=0.0,
                  upper=500.0, off=0.0, hint=Hint(1.0, 0.01, 400.0)),
        Parameter("stiffness_N_m", "N/m", "spring rate k", value=0.0, lower=0.0, upper=1e5, off=0.0),
    ),
    hook="piston_force",
    kernel=return_spring_force,
)

P = load_parameters()
AR, AC = P.cylinder_area_rod_m2, P.cylinder_area_cap_m2
EXP = LiftExperiment.from_rpm(2000, 467.0)


@pytest.fixture(scope="module")
def spring():
    before = current_layout()
    with registered(SPRING) as eff:
        yield eff
    assert NAME not in EFFECTS and current_layout() is before


def steady(r, name):
    return float(np.mean(r[name][r["time_s"] > 4.0]))


def test_the_declaration_allocates_its_slots_and_switches_off(spring):
    layout = current_layout()
    b, on = layout.first[NAME], layout.on[NAME]
    assert layout.slots[b:on + 1] == (f"{NAME}.preload_N", f"{NAME}.stiffness_N_m", f"{NAME}.on")
    assert layout.n_params == on + 1 and b >= L.N_PARAMS
    off = pack(P, EXP, None)
    assert off[on] == 0.0 and off[b] == 0.0
    v = pack(P, EXP, {NAME: {"preload_N": 25.0}})
    assert v[on] == 1.0 and v[b] == 25.0 and v[b + 1] == 0.0
    # off, the model is the thesis's: same states as without the effect registered
    r_off = simulate(P, EXP.replace(duration_s=1.5))
    with pytest.raises(KeyError):
        pack(P, EXP, {NAME: {"preload": 1.0}})
    unregister(NAME)
    try:
        r_without = simulate(P, EXP.replace(duration_s=1.5))
    finally:
        register(SPRING)
    assert np.array_equal(r_off.states, r_without.states)


def test_a_constant_opposing_force_shifts_the_rod_plateau_by_force_over_area(spring):
    f0 = 40.0
    base = simulate(P, EXP)
    r = simulate(P, EXP, {NAME: {"preload_N": f0}})
    # eq. (2.9) at the steady lift, with the simulated cap pressure and velocity
    v, pc = steady(r, "velocity_m_s"), steady(r, "pressure_cap_Pa")
    balance = (EXP.load_N + f0 + pc * AC + P.cylinder_damping_N_s_m * v) / AR
    assert steady(r, "pressure_rod_Pa") == pytest.approx(balance, rel=1e-6)
    # and the plateau moves by F_0 / A_R (the cap pressure and the speed hardly move)
    shift = steady(r, "pressure_rod_Pa") - steady(base, "pressure_rod_Pa")
    assert shift == pytest.approx(f0 / AR, rel=0.01)
    # the hook's sum is reported as the friction force (opposing the motion)
    assert steady(r, "friction_force_N") == pytest.approx(f0, rel=1e-12)
    assert steady(base, "friction_force_N") == 0.0


def test_a_result_keeps_its_circuit_when_the_registry_changes(spring):
    """Derived signals are computed on first request, by the circuit the run was
    simulated with, not by whatever the registry holds by then."""
    r = simulate(P, EXP.replace(duration_s=2.0), {NAME: {"preload_N": 40.0}})
    unregister(NAME)
    try:
        late = r["friction_force_N"][-1]
    finally:
        register(SPRING)
    assert late == pytest.approx(40.0, rel=1e-12)


def test_the_analytic_jacobian_with_the_spring_matches_finite_differences(spring):
    p = pack(P, EXP, {NAME: {"preload_N": 30.0, "stiffness_N_m": 4e4}, "seal_friction": {}})
    states = [np.array([3.0, 150.0, 5.0, 1.5e6, 0.8e6, 0.05, 0.01]),
              np.array([5.0, 200.0, 10.0, 3e6, 8.62e5 + 2e3, 0.1, 0.0])]
    p_without = pack(P, EXP, {"seal_friction": {}})
    dy, d1, d2, jac, jac_without = np.empty(7), np.empty(7), np.empty(7), np.empty((7, 7)), np.empty((7, 7))
    for y in states:
        evaluate(0.7, 0.7, y, p, dy, jac, None)
        num = np.empty((7, 7))
        for k in range(7):
            h = 1e-7 * STATE_SCALE[k]
            yp, ym = y.copy(), y.copy()
            yp[k] += h
            ym[k] -= h
            evaluate(0.7, 0.7, yp, p, d1, None, None)
            evaluate(0.7, 0.7, ym, p, d2, None, None)
            num[:, k] = (d1 - d2) / (2 * h)
        scale = np.abs(num).max(axis=1, keepdims=True) + 1e-30
        assert np.max(np.abs(jac - num) / scale) < 1e-5
        # the spring's stiffness is in df_v/dx: -k / m on top of the end stop's part
        evaluate(0.7, 0.7, y, p_without, d1, jac_without, None)
        assert jac[6, 5] - jac_without[6, 5] == pytest.approx(-4e4 / p[L.P_MOVING_MASS_KG], rel=1e-9)
        outside = np.ones((7, 7), dtype=bool)
        for r, c in JACOBIAN_PATTERN:
            outside[r, c] = False
        assert np.all(jac[outside] == 0.0)


def test_the_compiled_model_is_keyed_on_the_registered_kernel(spring, tmp_path):
    """The on-disk cache key of the compiled integrator covers the effect's kernel and
    the whole file it lives in (a kernel from outside the package: its helpers and
    constants too), so a stale model never runs after an edit."""
    key_with = stable_key(lift_integrator().integrate)
    assert "return_spring_force" in key_with
    keys = []
    for preload in (10.0, 30.0):  # the same kernel text, a module constant edited
        path = tmp_path / "spring_module.py"
        path.write_text(f"PRELOAD_N = {preload}\n\n\ndef force(x):\n    return PRELOAD_N + x\n")
        spec = importlib.util.spec_from_file_location("spring_module", path)
        module = importlib.util.module_from_spec(spec)
        sys.modules["spring_module"] = module
        try:
            spec.loader.exec_module(module)
            keys.append(stable_key(module.force))
        finally:
            del sys.modules["spring_module"]
    assert keys[0] != keys[1]
    unregister(NAME)
    try:
        assert stable_key(lift_integrator().integrate) != key_with
    finally:
        register(SPRING)
    assert circuit().layout.first[NAME] == current_layout().first[NAME]


def test_the_transient_fit_recovers_the_preload_from_the_declared_candidate(spring):
    from hafo_id.diagnose.candidates import candidate_parameters
    from hafo_id.identify.transient import ModelSpec, RunData, fit
    from hafo_id.io.ingest import differentiate

    free = candidate_parameters()[NAME]  # built from the declaration's fit hints
    assert [(fp.name, fp.value, fp.lower, fp.upper, fp.effect) for fp in free] == [
        ("preload_N", 1.0, 0.01, 400.0, NAME)]
    truth = 35.0
    rng = np.random.default_rng(5)
    runs = []
    for rpm, lbf in ((800, 55), (1400, 105), (2000, 80)):
        exp = LiftExperiment.from_test_point(rpm, lbf, duration_s=1.6, sample_rate_Hz=100.0)
        r = simulate(P, exp, {NAME: {"preload_N": truth}})
        t = r.time_s
        x = r["position_m"] + rng.normal(0, 2e-6, t.size)
        pr = r["pressure_rod_Pa"] + rng.normal(0, 3e3, t.size)
        keep = t >= exp.command_start_s - 0.1
        runs.append(RunData("synthetic", f"s{rpm}_l{lbf}", exp, t[keep], differentiate(t, x, 0.25)[keep],
                            pr[keep], float(rpm), exp.load_N, 0.25, 2e-6, t))
    res = fit(ModelSpec(P, {}, free), runs, max_nfev=25)
    key = f"{NAME}.preload_N"
    got, sd = res.values[key], res.stderr[key]
    assert res.success, res.message
    assert sd is not None and 0 < sd < 0.1 * truth
    assert abs(got - truth) <= 3 * sd, (got, sd)


EDITED = '''"""A throw-away effect whose constant force is a module constant (edited between runs)."""

from hafo_id._jit import kernel
from hafo_id.effects import Effect, Parameter, register

FORCE_N = {force!r}


@kernel
def force(pressure_rod_Pa, pressure_cap_Pa, position_m, velocity_m_s, p, b):
    return -FORCE_N * p[b], 0.0, 0.0, 0.0, 0.0


EFFECT = register(Effect("edited_force", "constant force (test)", __doc__, (
    Parameter("scale", "1", "scale", value=1.0, lower=0.0, upper=2.0, off=0.0),), hook="piston_force",
    kernel=force))
'''

RUN = '''import sys
sys.path.insert(0, {folder!r})
import edited_effect  # noqa: F401
from hafo_id.circuit import LiftExperiment
from hafo_id.circuit.simulation import simulate
from hafo_id.parameters import load_parameters
r = simulate(load_parameters(), LiftExperiment.from_rpm(2000, 467.0, duration_s=1.0), {{"edited_force": {{}}}})
print(r["friction_force_N"][-1])
'''


@pytest.mark.slow
def test_an_edited_effect_is_recompiled_in_the_next_process_not_run_stale(tmp_path):
    """Across processes (the on-disk cache): the kernel's text is unchanged, only a
    constant of its file is edited; the second process must simulate the new force."""
    import subprocess

    for force_N in (10.0, 30.0):
        (tmp_path / "edited_effect.py").write_text(EDITED.format(force=force_N))
        proc = subprocess.run([sys.executable, "-c", RUN.format(folder=str(tmp_path))], capture_output=True,
                              text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr
        assert float(proc.stdout.split()[-1]) == pytest.approx(force_N, rel=1e-12)


def _offset_closure(k):
    def add(x):
        return x + k

    from hafo_id._jit import closure_kernel

    return closure_kernel(add)


def test_closures_of_one_factory_never_share_cache_files():
    """Different closures of one factory (one per set of effects) get their own cache
    index and symbol names (a shared index let two processes write the same numbered
    data file, and one then ran the other's machine code); equal ones share them."""
    a, b, again = _offset_closure(1.0), _offset_closure(2.0), _offset_closure(1.0)
    assert a.py_func.__qualname__ != b.py_func.__qualname__
    assert a.py_func.__qualname__ == again.py_func.__qualname__
    assert a._cache._cache_file._index_name != b._cache._cache_file._index_name
    assert (a(1.0), b(1.0), again(1.0)) == (2.0, 3.0, 2.0)
