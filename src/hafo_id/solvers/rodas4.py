"""Compiled RODAS4: adaptive, L-stable, stiffly accurate Rosenbrock method of order 4(3).

Hairer & Wanner, *Solving ODEs II* (2nd ed., 1996) §IV.7, coefficients of their code
``rodas.f`` (method 1), with its continuous output of order 3 and the Gustafsson
predictive step-size controller.  Each step uses the exact Jacobian, one LU of the
iteration matrix ``I/(h gamma) - J`` and six right-hand-side evaluations (the first
with the Jacobian); a rejected step's retry starts from the same point and reuses
``f``, ``df/dy`` and ``df/dt`` there (as ``rodas.f`` does), so it costs five.  Stiff
accuracy (the last two stages end on the solution) makes the error estimate the last
stage increment.

The integrator knows no model.  :func:`make_rodas4` takes the problem's compiled
right-hand side and Jacobian (and optionally a linear solver that exploits the
Jacobian's pattern) and returns a :class:`Rodas4` whose compiled integrators are
closures over them (numba inlines the calls; see :func:`hafo_id._jit.closure_kernel`
for their on-disk cache).  The problem's functions are numba-compiled with

``fun(t, t_seg, y, p, dy)``
    ``dy[:] = f(t, y; p)``;
``jac(t, t_seg, y, p, dy, dfdy, dfdt)``
    ``dy = f``, ``dfdy = df/dy`` and ``dfdt = df/dt`` (every entry written),

where ``p`` is a float64 parameter vector and ``t_seg`` a time inside the current
segment: the integration is split at given interior break times (corners of a
piecewise input), a step never straddles one, and a piecewise right-hand side picks
its branch by ``t_seg`` so that a stage evaluated exactly on a corner stays on the
segment's side.  Output is by dense interpolation at the requested sample times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import prange

from hafo_id._jit import closure_kernel
from hafo_id.solvers.linalg import dense_factor, dense_solve
from hafo_id.solvers.result import Solution

# ---- RODAS4 coefficients (Hairer's rodas.f, RODAS method 1)
GAMMA = 0.25
C2, C3, C4 = 0.386, 0.21, 0.63
D1, D2, D3, D4 = 0.25, -0.1043, 0.1035, -0.03620000000000023
A21 = 1.544
A31, A32 = 0.9466785280815826, 0.2557011698983284
A41, A42, A43 = 3.314825187068521, 2.896124015972201, 0.9986419139977817
A51, A52, A53, A54 = 1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950
CC21 = -5.6688
CC31, CC32 = -2.430093356833875, -0.2063599157091915
CC41, CC42, CC43 = -0.1073529058151375, -9.594562251023355, -20.47028614809616
CC51, CC52, CC53, CC54 = 7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160
CC61, CC62, CC63, CC64, CC65 = (8.083246795921522, -7.981132988064893, -31.52159432874371,
                                16.31930543123136, -6.058818238834054)
H21, H22, H23, H24, H25 = (10.12623508344586, -7.487995877610167, -34.80091861555747,
                           -7.992771707568823, 1.025137723295662)
H31, H32, H33, H34, H35 = (-0.6762803392801253, 6.087714651680015, 16.43084320892478,
                           24.76722511418386, -6.594389125716872)

# status codes
OK = 0
MAX_STEPS = 1
STEP_TOO_SMALL = 2
NOT_FINITE = 3
STATUS_TEXT = {MAX_STEPS: "maximum number of steps exceeded", STEP_TOO_SMALL: "step size underflow",
               NOT_FINITE: "non-finite state"}
#: number of counters in ``info``: status, steps, accepted, rejected, RHS evaluations
N_INFO = 5


@dataclass(frozen=True)
class Rodas4:
    """A RODAS4 integrator compiled for one problem (built by :func:`make_rodas4`).

    Attributes
    ----------
    n : int
        Number of states.
    integrate : numba dispatcher
        ``integrate(p, y0, t_eval, breaks, rtol, atol, h_init, max_steps, out, info,
        fail_y) -> t``: integrates from ``t_eval[0]`` to ``t_eval[-1]`` with interior
        break times ``breaks`` (sorted); ``out[k]`` receives ``y(t_eval[k])``;
        ``atol`` is an n-vector; ``info`` (int64[5]) receives status, steps,
        accepted, rejected and RHS evaluations; ``fail_y`` the last state.  Returns
        the time reached (the failure time when the status is not 0).
    integrate_batch : numba dispatcher
        The same for each row of stacked inputs, in parallel threads (``prange``):
        ``integrate_batch(P, Y0, T, n_eval, B, n_breaks, rtol, ATOL, h_init,
        max_steps, OUT, INFO, FAIL_Y, T_FAIL)``.
    """

    n: int
    integrate: object
    integrate_batch: object

    def solve(self, y0, t_eval, p=None, breaks=(), rtol: float = 1e-6, atol=1e-6, h_init: float = 1e-6,
              max_steps: int = 200_000) -> Solution:
        """Integrate once and return the samples.

        Parameters
        ----------
        y0 : array_like
            Initial state (n,) at ``t_eval[0]``.
        t_eval : array_like
            Increasing sample times; the integration runs from the first to the last.
        p : array_like, optional
            Parameter vector handed to the problem's functions (default: empty).
        breaks : sequence of float
            Interior times where the right-hand side has a corner.
        rtol : float
            Relative tolerance.
        atol : float or array_like
            Absolute tolerance, scalar or per state.
        h_init : float
            First step size tried (also after each break).
        max_steps : int
            Step budget (accepted and rejected).

        Returns
        -------
        Solution
            Samples, status and counters (no exception on failure: check ``status``).
        """
        y0 = np.ascontiguousarray(y0, dtype=float)
        t_eval = np.ascontiguousarray(t_eval, dtype=float)
        if y0.shape != (self.n,):
            raise ValueError(f"y0 must have shape ({self.n},), got {y0.shape}")
        if t_eval.ndim != 1 or t_eval.size < 2 or np.any(np.diff(t_eval) <= 0):
            raise ValueError("t_eval must be an increasing sequence of at least two times")
        if not 0.0 < rtol < 1.0:
            raise ValueError(f"rtol must be in (0, 1), got {rtol!r}")
        a = np.ascontiguousarray(np.broadcast_to(np.asarray(atol, dtype=float), (self.n,)))
        if np.any(~(a > 0)):
            raise ValueError("atol must be positive")
        pv = np.zeros(0) if p is None else np.ascontiguousarray(p, dtype=float)
        br = np.asarray(breaks, dtype=float)
        out = np.empty((t_eval.size, self.n))
        info = np.zeros(N_INFO, dtype=np.int64)
        fail_y = np.empty(self.n)
        t_end = self.integrate(pv, y0, t_eval, br, float(rtol), a, float(h_init), int(max_steps), out, info, fail_y)
        stats = {"steps": int(info[1]), "accepted": int(info[2]), "rejected": int(info[3]),
                 "rhs_evaluations": int(info[4])}
        return Solution(t_eval, out, int(info[0]), float(t_end), fail_y, stats)


def make_rodas4(fun, jac, n: int, factor=dense_factor, solve=dense_solve, cache: bool = True) -> Rodas4:
    """Build the RODAS4 integrator of one problem.

    Parameters
    ----------
    fun : numba dispatcher
        ``fun(t, t_seg, y, p, dy)`` writes ``f(t, y; p)`` into ``dy``.
    jac : numba dispatcher
        ``jac(t, t_seg, y, p, dy, dfdy, dfdt)`` writes ``f``, ``df/dy`` (n x n) and
        ``df/dt`` (every entry of the three).
    n : int
        Number of states (a compile-time constant of the integrator).
    factor, solve : numba dispatchers
        Linear solver of the iteration matrix ``E = I/(h gamma) - J``:
        ``factor(e, piv, work) -> bool`` overwrites ``e`` (n x n) with its factors
        (``piv`` int64[n], ``work`` float64[n, n] scratch; False on a zero pivot, the
        step is then rejected) and ``solve(e, piv, work, b)`` overwrites ``b`` with
        ``E^-1 b``.  Default: dense LU with partial pivoting
        (:mod:`hafo_id.solvers.linalg`).
    cache : bool
        Keep the compiled integrator on disk (keyed on the source of ``fun``,
        ``jac``, ``factor`` and ``solve``; see :func:`hafo_id._jit.closure_kernel`).

    Returns
    -------
    Rodas4
        The compiled integrators (``integrate``, ``integrate_batch``; compiled on
        first call) and :meth:`Rodas4.solve`.
    """
    n = int(n)
    if n < 1:
        raise ValueError(f"n must be positive, got {n}")

    def integrate(p, y0, t_eval, breaks, rtol, atol, h_init, max_steps, out, info, fail_y):
        y = y0.copy()
        ynew = np.empty(n)
        ys = np.empty(n)
        f0 = np.empty(n)
        fs = np.empty(n)
        k1 = np.empty(n)
        k2 = np.empty(n)
        k3 = np.empty(n)
        k4 = np.empty(n)
        k5 = np.empty(n)
        k6 = np.empty(n)
        d2 = np.empty(n)
        d3 = np.empty(n)
        ft = np.zeros(n)
        dfdy = np.empty((n, n))
        emat = np.empty((n, n))
        work = np.empty((n, n))
        piv = np.empty(n, dtype=np.int64)
        n_eval = t_eval.shape[0]
        t_start = t_eval[0]
        t_end = t_eval[n_eval - 1]
        nseg = breaks.shape[0] + 1
        steps = 0
        accepted = 0
        rejected = 0
        nfev = 0
        kout = 0
        t = t_start
        h = h_init
        fac1 = 5.0
        fac2 = 1.0 / 6.0
        safe = 0.9
        # samples at the start
        while kout < n_eval and t_eval[kout] <= t_start:
            for c in range(n):
                out[kout, c] = y[c]
            kout += 1
        for seg in range(nseg):
            a = t_start if seg == 0 else breaks[seg - 1]
            b = t_end if seg == nseg - 1 else breaks[seg]
            if b <= a:
                continue
            t = a
            t_seg = 0.5 * (a + b)
            if seg > 0:
                h = min(h, h_init)
            h = min(h, b - a)
            hacc = 0.0
            erracc = 0.0
            first = True
            reject = False
            # f, df/dy and df/dt at (t, y): a rejected step retries from the same point
            # with a smaller h, and reuses them (only the iteration matrix changes)
            fresh = False
            while t < b:
                if steps >= max_steps:
                    info[0] = MAX_STEPS
                    for c in range(n):
                        fail_y[c] = y[c]
                    info[1] = steps
                    return t
                hmin = 1e-14 * max(1.0, abs(t))
                if h < hmin:
                    info[0] = STEP_TOO_SMALL
                    for c in range(n):
                        fail_y[c] = y[c]
                    info[1] = steps
                    return t
                if t + h >= b - 1e-12 * max(1.0, b) or t + 1.05 * h > b:
                    h = b - t
                steps += 1
                if not fresh:
                    jac(t, t_seg, y, p, f0, dfdy, ft)
                    nfev += 1
                    fresh = True
                # iteration matrix E = I/(h gamma) - J
                fac = 1.0 / (h * GAMMA)
                for r in range(n):
                    for c in range(n):
                        emat[r, c] = -dfdy[r, c]
                    emat[r, r] += fac
                ok = factor(emat, piv, work)
                finite = ok
                err = 0.0
                if ok:
                    hd1 = h * D1
                    hd2 = h * D2
                    hd3 = h * D3
                    hd4 = h * D4
                    ih = 1.0 / h
                    for c in range(n):
                        k1[c] = f0[c] + hd1 * ft[c]
                    solve(emat, piv, work, k1)
                    for c in range(n):
                        ys[c] = y[c] + A21 * k1[c]
                    fun(t + C2 * h, t_seg, ys, p, fs)
                    for c in range(n):
                        k2[c] = fs[c] + hd2 * ft[c] + CC21 * ih * k1[c]
                    solve(emat, piv, work, k2)
                    for c in range(n):
                        ys[c] = y[c] + A31 * k1[c] + A32 * k2[c]
                    fun(t + C3 * h, t_seg, ys, p, fs)
                    for c in range(n):
                        k3[c] = fs[c] + hd3 * ft[c] + ih * (CC31 * k1[c] + CC32 * k2[c])
                    solve(emat, piv, work, k3)
                    for c in range(n):
                        ys[c] = y[c] + A41 * k1[c] + A42 * k2[c] + A43 * k3[c]
                    fun(t + C4 * h, t_seg, ys, p, fs)
                    for c in range(n):
                        k4[c] = fs[c] + hd4 * ft[c] + ih * (CC41 * k1[c] + CC42 * k2[c] + CC43 * k3[c])
                    solve(emat, piv, work, k4)
                    for c in range(n):
                        ys[c] = y[c] + A51 * k1[c] + A52 * k2[c] + A53 * k3[c] + A54 * k4[c]
                    fun(t + h, t_seg, ys, p, fs)
                    for c in range(n):
                        k5[c] = fs[c] + ih * (CC51 * k1[c] + CC52 * k2[c] + CC53 * k3[c] + CC54 * k4[c])
                    solve(emat, piv, work, k5)
                    for c in range(n):
                        ys[c] += k5[c]
                    fun(t + h, t_seg, ys, p, fs)
                    for c in range(n):
                        k6[c] = fs[c] + ih * (CC61 * k1[c] + CC62 * k2[c] + CC63 * k3[c] + CC64 * k4[c]
                                              + CC65 * k5[c])
                    solve(emat, piv, work, k6)
                    nfev += 5
                    for c in range(n):
                        ynew[c] = ys[c] + k6[c]
                        sc = atol[c] + rtol * max(abs(y[c]), abs(ynew[c]))
                        err += (k6[c] / sc) ** 2
                    err = math.sqrt(err / n)
                    finite = math.isfinite(err)
                if not finite:
                    rejected += 1
                    h *= 0.2
                    reject = True
                    continue
                fac = max(fac2, min(fac1, err**0.25 / safe))
                hnew = h / fac
                if err <= 1.0:
                    accepted += 1
                    if not first:
                        facgus = (hacc / h) * (err * err / erracc) ** 0.25 / safe
                        facgus = max(fac2, min(fac1, facgus))
                        fac = max(fac, facgus)
                        hnew = h / fac
                    first = False
                    hacc = h
                    erracc = max(1e-2, err)
                    tnew = t + h
                    # dense output at samples in (t, tnew]; the interpolant's coefficients
                    # are formed once per step, only if a sample falls in it
                    t_last = tnew + 1e-13 * max(1.0, abs(tnew))
                    if kout < n_eval and t_eval[kout] <= t_last:
                        for c in range(n):
                            d2[c] = H21 * k1[c] + H22 * k2[c] + H23 * k3[c] + H24 * k4[c] + H25 * k5[c]
                            d3[c] = H31 * k1[c] + H32 * k2[c] + H33 * k3[c] + H34 * k4[c] + H35 * k5[c]
                        ih = 1.0 / h
                        while kout < n_eval and t_eval[kout] <= t_last:
                            th = min(1.0, (t_eval[kout] - t) * ih)
                            th1 = 1.0 - th
                            for c in range(n):
                                out[kout, c] = th1 * y[c] + th * (ynew[c] + th1 * (d2[c] + th * d3[c]))
                            kout += 1
                    for c in range(n):
                        y[c] = ynew[c]
                    t = tnew
                    fresh = False
                    if reject:
                        hnew = min(hnew, h)
                    reject = False
                    h = hnew
                else:
                    rejected += 1
                    reject = True
                    h = hnew
        info[0] = OK
        info[1] = steps
        info[2] = accepted
        info[3] = rejected
        info[4] = nfev
        for c in range(n):
            fail_y[c] = y[c]
        return t

    integrate_c = closure_kernel(integrate, cache=cache)

    def integrate_batch(P, Y0, T, n_eval, B, n_breaks, rtol, ATOL, h_init, max_steps, OUT, INFO, FAIL_Y, T_FAIL):
        m = P.shape[0]
        for j in prange(m):
            T_FAIL[j] = integrate_c(P[j], Y0[j], T[j, :n_eval[j]], B[j, :n_breaks[j]], rtol, ATOL[j], h_init,
                                    max_steps, OUT[j], INFO[j], FAIL_Y[j])

    return Rodas4(n, integrate_c, closure_kernel(integrate_batch, parallel=True, cache=cache))
