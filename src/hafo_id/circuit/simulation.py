"""``simulate``, ``simulate_batch`` and ``simulate_scipy``: the lift test's entry points.

The circuit's right-hand side and Jacobian (``lift_rhs``, ``lift_jacobian`` of
:func:`~hafo_id.circuit.rhs.make_circuit`, built for the registered term effects) and
its structured linear solver (:mod:`hafo_id.circuit.linalg`) are handed to the
model-free RODAS4 factory (:func:`hafo_id.solvers.make_rodas4`); the compiled
integrator is built once per process and set of term effects, on first use, and its
machine code comes from the on-disk cache.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numba
import numpy as np

from hafo_id.circuit import layout as L
from hafo_id.circuit.experiment import LiftExperiment
from hafo_id.circuit.packing import current_layout, initial_state, pack, slot_values
from hafo_id.circuit.result import SimulationResult
from hafo_id.effects.registry import EffectsSpec, resolve_effects
from hafo_id.parameters import Parameters
from hafo_id.solvers import STATUS_TEXT, Rodas4, SimulationError, make_rodas4

__all__ = ["simulate", "simulate_batch", "simulate_scipy", "lift_integrator", "STATE_SCALE",
           "SimulationResult", "SimulationError"]

#: typical magnitude of each state; the default absolute tolerance is ``rtol * scale``
#: (current A, speed rad/s, integrator V, pressures Pa, position m, velocity m/s)
STATE_SCALE = np.array([1.0, 100.0, 10.0, 1e6, 1e6, 1e-2, 1e-2])
H_INIT = 1e-5


def lift_integrator() -> Rodas4:
    """The RODAS4 integrator of the lift-test circuit with the registry's current term
    effects (built once per process and set of term effects).

    Returns
    -------
    Rodas4
        Compiled over the circuit's ``lift_rhs`` and ``lift_jacobian``
        (:func:`hafo_id.circuit.rhs.make_circuit`) and the structured LU of
        :mod:`hafo_id.circuit.linalg`.
    """
    return _integrator(current_layout())


@lru_cache(maxsize=16)
def _integrator(layout: L.ModelLayout) -> Rodas4:
    from hafo_id.circuit.linalg import factor, solve
    from hafo_id.circuit.rhs import circuit_for

    c = circuit_for(layout)
    return make_rodas4(c.lift_rhs, c.lift_jacobian, L.N_STATES, factor, solve)


def _atol(rtol: float, atol) -> np.ndarray:
    if not (isinstance(rtol, float | int) and 0 < rtol < 1):
        raise ValueError(f"rtol must be in (0, 1), got {rtol!r}")
    if atol is None:
        return rtol * STATE_SCALE
    a = np.broadcast_to(np.asarray(atol, dtype=float), (L.N_STATES,)).copy()
    if np.any(~(a > 0)):
        raise ValueError("atol must be positive")
    return a


def _error(message, t_fail, y_fail, pvec, params, experiment) -> SimulationError:
    return SimulationError(message, t_fail, y_fail, slot_values(pvec), params, experiment, L.STATE_NAMES)


def _check_result(status, t_fail, y_fail, out, pvec, params, experiment):
    if status == 0 and not np.all(np.isfinite(out)):
        bad = int(np.argmax(~np.all(np.isfinite(out), axis=1)))
        status, t_fail, y_fail = 3, experiment.sample_times_s()[bad], out[bad]
    if status != 0:
        raise _error(f"lift-test simulation failed ({STATUS_TEXT.get(status, status)})", t_fail, y_fail, pvec,
                     params, experiment)


def simulate(params: Parameters, experiment: LiftExperiment, effects: EffectsSpec = None,
             rtol: float = 1e-6, atol=None, max_steps: int = 200_000) -> SimulationResult:
    """Simulate one lift test with the compiled RODAS4 integrator.

    Parameters
    ----------
    params : Parameters
        The hardware parameter set.
    experiment : LiftExperiment
        Command, load, cap relief and sampling.
    effects : None, list of str or dict
        Switched-on effects: names, or ``{name: {parameter: value}}``.
    rtol : float
        Relative tolerance.
    atol : float or array_like, optional
        Absolute tolerance, scalar or 7-vector; default ``rtol * STATE_SCALE``.
    max_steps : int
        Step budget.

    Returns
    -------
    SimulationResult
        States at the sample times; derived signals and ``.frame`` on request.

    Raises
    ------
    SimulationError
        On solver failure, with the time, the state and the parameters.

    Examples
    --------
    The prototype lifting 55 lbf at 800 rpm: at the end the oil carries the weight
    and the rod-side flow balance holds (pump flow less leakage fills the annulus):

    >>> from hafo_id.circuit import LiftExperiment
    >>> from hafo_id.parameters import load_parameters
    >>> params = load_parameters("prototype")
    >>> lift = LiftExperiment.from_test_point(800, 55, duration_s=1.0, command_start_s=0.1)
    >>> end = simulate(params, lift).frame.iloc[-1]
    >>> float(round(end["hydraulic_force_N"] / lift.load_N, 2))
    1.0
    >>> q_net_m3_s = end["pump_flow_m3_s"] - end["flow_leak_m3_s"]
    >>> bool(abs(q_net_m3_s / params.cylinder_area_rod_m2 - end["velocity_m_s"]) < 1e-6)
    True
    """
    layout = current_layout()
    integrate = _integrator(layout).integrate
    pvec = pack(params, experiment, effects)
    y0 = initial_state(pvec)
    t_eval = experiment.sample_times_s()
    breaks = np.asarray(experiment.breakpoints_s(), dtype=float)
    out = np.empty((t_eval.size, L.N_STATES))
    info = np.zeros(5, dtype=np.int64)
    y_fail = np.empty(L.N_STATES)
    t_fail = integrate(pvec, y0, t_eval, breaks, float(rtol), _atol(rtol, atol), H_INIT, int(max_steps),
                       out, info, y_fail)
    _check_result(int(info[0]), t_fail, y_fail, out, pvec, params, experiment)
    stats = {"steps": int(info[1]), "accepted": int(info[2]), "rejected": int(info[3]), "rhs_evaluations": int(info[4])}
    return SimulationResult(t_eval, out, pvec, experiment, params, resolve_effects(effects), stats, "rodas4",
                            layout)


def simulate_batch(params_list: Sequence[Parameters], experiments: LiftExperiment | Sequence[LiftExperiment],
                   effects: EffectsSpec | Sequence[EffectsSpec] = None, rtol: float = 1e-6, atol=None,
                   n_jobs: int = 2, max_steps: int = 200_000, raise_on_error: bool = True,
                   signals: bool = False) -> list:
    """Simulate many parameter sets (and experiments) in parallel threads (numba prange).

    Parameters
    ----------
    params_list : sequence of Parameters
        One parameter set per simulation.
    experiments : LiftExperiment or sequence of LiftExperiment
        One for all or one per parameter set.
    effects : effects spec or sequence of them
        One for all or one per parameter set.
    rtol, atol, max_steps
        As for :func:`simulate`.
    n_jobs : int
        Threads.
    raise_on_error : bool
        If False, a failed run's entry is its :class:`SimulationError`.
    signals : bool
        Also compute every result's derived signals (flows, forces, currents), in the
        same parallel threads (``Circuit.signal_batch``), rather than one result at a
        time in this thread on first request.

    Returns
    -------
    list
        :class:`SimulationResult` (or :class:`SimulationError`) per parameter set.
    """
    m = len(params_list)
    if m == 0:
        return []
    layout = current_layout()
    integrate_batch = _integrator(layout).integrate_batch
    exps = [experiments] * m if isinstance(experiments, LiftExperiment) else list(experiments)
    if isinstance(effects, Sequence) and not isinstance(effects, str) and len(effects) == m and (
            m > 0 and (effects[0] is None or isinstance(effects[0], dict | list | tuple))):
        effs = list(effects)
    else:
        effs = [effects] * m
    if len(exps) != m or len(effs) != m:
        raise ValueError("experiments/effects must be one for all or one per parameter set")
    packed = [pack(p, e, f) for p, e, f in zip(params_list, exps, effs, strict=True)]
    # vectors with a recorded-speed table are longer; pad to one width (the tail is unread)
    width = max(v.size for v in packed)
    P = np.zeros((m, width))
    for j, v in enumerate(packed):
        P[j, :v.size] = v
    Y0 = np.stack([initial_state(row) for row in P])
    times = [e.sample_times_s() for e in exps]
    nmax = max(t.size for t in times)
    T = np.zeros((m, nmax))
    n_eval = np.array([t.size for t in times], dtype=np.int64)
    for j, t in enumerate(times):
        T[j, :t.size] = t
    brs = [np.asarray(e.breakpoints_s(), dtype=float) for e in exps]
    B = np.zeros((m, max(1, max(b.size for b in brs))))
    n_breaks = np.array([b.size for b in brs], dtype=np.int64)
    for j, b in enumerate(brs):
        B[j, :b.size] = b
    ATOL = np.stack([_atol(rtol, atol)] * m)
    OUT = np.zeros((m, nmax, L.N_STATES))
    INFO = np.zeros((m, 5), dtype=np.int64)
    FAIL_Y = np.zeros((m, L.N_STATES))
    T_FAIL = np.zeros(m)
    threads = max(1, min(int(n_jobs), numba.config.NUMBA_NUM_THREADS))
    old = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        integrate_batch(P, Y0, T, n_eval, B, n_breaks, float(rtol), ATOL, H_INIT, int(max_steps),
                        OUT, INFO, FAIL_Y, T_FAIL)
        if signals:  # a failed member's table is never read (its entry is the error)
            from hafo_id.circuit.result import COLUMNS
            from hafo_id.circuit.rhs import circuit_for

            TABLE = np.zeros((m, nmax, len(COLUMNS)))
            circuit_for(layout).signal_batch(T, OUT, n_eval, P, B, n_breaks, TABLE)
    finally:
        numba.set_num_threads(old)
    results: list = []
    for j in range(m):
        out = OUT[j, :n_eval[j]]
        try:
            _check_result(int(INFO[j, 0]), T_FAIL[j], FAIL_Y[j], out, P[j], params_list[j], exps[j])
        except SimulationError as err:
            if raise_on_error:
                raise SimulationError(f"batch member {j}: {err.args[0]}", err.time_s, err.state,
                                      err.parameters, err.params, err.experiment, L.STATE_NAMES) from None
            results.append(err)
            continue
        stats = {"steps": int(INFO[j, 1]), "accepted": int(INFO[j, 2]), "rejected": int(INFO[j, 3]),
                 "rhs_evaluations": int(INFO[j, 4])}
        results.append(SimulationResult(times[j], out.copy(), packed[j], exps[j], params_list[j],
                                        resolve_effects(effs[j]), stats, "rodas4", layout,
                                        _table=TABLE[j, :n_eval[j]].copy() if signals else None))
    return results


def simulate_scipy(params: Parameters, experiment: LiftExperiment, effects: EffectsSpec = None,
                   method: str = "Radau", rtol: float = 1e-6, atol=None, jacobian: bool = True,
                   t_eval: np.ndarray | None = None) -> SimulationResult:
    """Reference path: ``scipy.integrate.solve_ivp`` on the same right-hand side.

    Segments at the command's corners like the compiled integrator; ``jacobian``
    passes the analytic Jacobian (Radau, BDF, LSODA).  Run with
    ``NUMBA_DISABLE_JIT=1`` this is the plain-Python baseline.

    Parameters
    ----------
    params, experiment, effects, rtol, atol
        As for :func:`simulate`.
    method : str
        ``solve_ivp`` method.
    jacobian : bool
        Pass the analytic Jacobian (else the method's finite differences).
    t_eval : array_like, optional
        Sample times (default: the experiment's); must end at its duration.

    Returns
    -------
    SimulationResult
    """
    from scipy.integrate import solve_ivp

    from hafo_id.circuit.rhs import circuit

    c = circuit()
    evaluate = c.evaluate
    pvec = pack(params, experiment, effects)
    y = initial_state(pvec)
    t_all = experiment.sample_times_s() if t_eval is None else np.asarray(t_eval, dtype=float)
    edges = [0.0, *experiment.breakpoints_s(), float(t_all[-1])]
    dy = np.empty(L.N_STATES)

    def fun(t, yy, tr):
        out = np.empty(L.N_STATES)
        evaluate(t, tr, yy, pvec, out, None, None)
        return out

    def jfun(t, yy, tr):
        j = np.empty((L.N_STATES, L.N_STATES))
        evaluate(t, tr, yy, pvec, dy, j, None)
        return j

    out = np.empty((t_all.size, L.N_STATES))
    nfev = 0
    steps = 0
    a_tol = _atol(rtol, atol)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if b <= a:
            continue
        last = b == edges[-1]
        sel = (t_all >= a) & ((t_all <= b) if last else (t_all < b))
        kw = {"jac": jfun} if (jacobian and method in ("Radau", "BDF", "LSODA")) else {}
        sol = solve_ivp(fun, (a, b), y, method=method, rtol=rtol, atol=a_tol, args=(0.5 * (a + b),),
                        dense_output=True, **kw)
        if sol.status != 0 or not np.all(np.isfinite(sol.y)):
            raise _error(f"scipy {method} failed: {sol.message}", sol.t[-1], sol.y[:, -1], pvec, params,
                         experiment)
        if np.any(sel):
            out[sel] = sol.sol(t_all[sel]).T
        y = sol.y[:, -1].copy()
        nfev += sol.nfev
        steps += sol.t.size - 1
    if not math.isclose(edges[-1], t_all[-1]):
        raise ValueError("t_eval must end at the experiment duration")
    return SimulationResult(t_all, out, pvec, experiment, params, resolve_effects(effects),
                            {"steps": steps, "rhs_evaluations": nfev}, f"scipy-{method}", c.layout)
