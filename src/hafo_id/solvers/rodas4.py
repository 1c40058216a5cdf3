"""Compiled RODAS4: adaptive, L-stable, stiffly accurate Rosenbrock method of order 4(3).

Hairer & Wanner, *Solving ODEs II* (2nd ed., 1996) §IV.7, coefficients of their code
``rodas.f`` (method 1), with its continuous output of order 3 and the Gustafsson
predictive step-size controller.  Each step uses the exact (analytic) Jacobian,
one structured LU of the 7x7 iteration matrix ``I/(h gamma) - J``
(:mod:`hafo_id.solvers.linalg`) and six right-hand-side evaluations.  Stiff accuracy (the last two stages end on the solution) makes the
error estimate the last stage increment.

The integration is split at the command's corners (segments), so that a step never
straddles a discontinuity of the right-hand side's time derivative.  Output is by
dense interpolation at the requested sample times.  Everything is
``hafo_id._jit.kernel`` (numba njit, cached); a new process loads the machine code from the cache.
"""

from __future__ import annotations

import math

import numpy as np
from numba import prange

from hafo_id._jit import kernel, parallel_kernel
from hafo_id.circuit.layout import N_STATES
from hafo_id.circuit.rhs import evaluate
from hafo_id.solvers.linalg import factor, solve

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


@kernel
def integrate(p, y0, t_eval, breaks, rtol, atol, h_init, max_steps, out, info, fail_y):
    """Integrate the lift-test circuit from t = 0 to ``t_eval[-1]``.

    ``breaks``: interior corner times (sorted); ``out[k]`` receives y(t_eval[k]);
    ``atol`` is a vector.  ``info`` (int64[5]) receives status, steps, accepted,
    rejected, RHS evaluations; on failure ``fail_y`` holds the last state and the
    failure time is returned.  Returns the final time reached.
    """
    n = N_STATES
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
    jac = np.empty((n, n))
    emat = np.empty((n, n))
    core = np.empty((4, 4))
    piv = np.empty(4, dtype=np.int64)
    scratch = np.empty(4)
    ft = np.zeros(n)
    aux = np.empty(1)
    n_eval = t_eval.shape[0]
    t_end = t_eval[n_eval - 1]
    nseg = breaks.shape[0] + 1
    steps = 0
    accepted = 0
    rejected = 0
    nfev = 0
    kout = 0
    t = 0.0
    h = h_init
    fac1 = 5.0
    fac2 = 1.0 / 6.0
    safe = 0.9
    # samples at t = 0
    while kout < n_eval and t_eval[kout] <= 0.0:
        for c in range(n):
            out[kout, c] = y[c]
        kout += 1
    for seg in range(nseg):
        a = 0.0 if seg == 0 else breaks[seg - 1]
        b = t_end if seg == nseg - 1 else breaks[seg]
        if b <= a:
            continue
        t = a
        t_region = 0.5 * (a + b)
        if seg > 0:
            h = min(h, h_init)
        h = min(h, b - a)
        hacc = 0.0
        erracc = 0.0
        first = True
        reject = False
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
            dfi, dfz = evaluate(t, t_region, y, p, f0, jac, True, aux, False)
            nfev += 1
            ft[0] = dfi
            ft[2] = dfz
            # iteration matrix E = I/(h gamma) - J
            fac = 1.0 / (h * GAMMA)
            for r in range(n):
                for c in range(n):
                    emat[r, c] = -jac[r, c]
                emat[r, r] += fac
            ok = factor(emat, core, piv)
            finite = ok
            if ok:
                hd1 = h * D1
                hd2 = h * D2
                hd3 = h * D3
                hd4 = h * D4
                ih = 1.0 / h
                for c in range(n):
                    k1[c] = f0[c] + hd1 * ft[c]
                solve(emat, core, piv, k1, scratch)
                for c in range(n):
                    ys[c] = y[c] + A21 * k1[c]
                evaluate(t + C2 * h, t_region, ys, p, fs, jac, False, aux, False)
                for c in range(n):
                    k2[c] = fs[c] + hd2 * ft[c] + CC21 * ih * k1[c]
                solve(emat, core, piv, k2, scratch)
                for c in range(n):
                    ys[c] = y[c] + A31 * k1[c] + A32 * k2[c]
                evaluate(t + C3 * h, t_region, ys, p, fs, jac, False, aux, False)
                for c in range(n):
                    k3[c] = fs[c] + hd3 * ft[c] + ih * (CC31 * k1[c] + CC32 * k2[c])
                solve(emat, core, piv, k3, scratch)
                for c in range(n):
                    ys[c] = y[c] + A41 * k1[c] + A42 * k2[c] + A43 * k3[c]
                evaluate(t + C4 * h, t_region, ys, p, fs, jac, False, aux, False)
                for c in range(n):
                    k4[c] = fs[c] + hd4 * ft[c] + ih * (CC41 * k1[c] + CC42 * k2[c] + CC43 * k3[c])
                solve(emat, core, piv, k4, scratch)
                for c in range(n):
                    ys[c] = y[c] + A51 * k1[c] + A52 * k2[c] + A53 * k3[c] + A54 * k4[c]
                evaluate(t + h, t_region, ys, p, fs, jac, False, aux, False)
                for c in range(n):
                    k5[c] = fs[c] + ih * (CC51 * k1[c] + CC52 * k2[c] + CC53 * k3[c] + CC54 * k4[c])
                solve(emat, core, piv, k5, scratch)
                for c in range(n):
                    ys[c] += k5[c]
                evaluate(t + h, t_region, ys, p, fs, jac, False, aux, False)
                for c in range(n):
                    k6[c] = fs[c] + ih * (CC61 * k1[c] + CC62 * k2[c] + CC63 * k3[c] + CC64 * k4[c]
                                          + CC65 * k5[c])
                solve(emat, core, piv, k6, scratch)
                nfev += 5
                err = 0.0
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
                t_last = tnew + 1e-13 * max(1.0, tnew)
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


@parallel_kernel
def integrate_batch(P, Y0, T, n_eval, B, n_breaks, rtol, ATOL, h_init, max_steps, OUT, INFO, FAIL_Y, T_FAIL):
    """:func:`integrate` for each row (parameter vector) in parallel threads."""
    m = P.shape[0]
    for j in prange(m):
        T_FAIL[j] = integrate(P[j], Y0[j], T[j, :n_eval[j]], B[j, :n_breaks[j]], rtol, ATOL[j], h_init,
                              max_steps, OUT[j], INFO[j], FAIL_Y[j])


@kernel
def derived_signals(t_eval, states, p, breaks, out_aux, out_dy):
    """Derived signals (flows, forces, powers) and state derivatives at the samples."""
    n = N_STATES
    dy = np.empty(n)
    jac = np.empty((n, n))
    aux = np.empty(out_aux.shape[1])
    nb = breaks.shape[0]
    for k in range(t_eval.shape[0]):
        t = t_eval[k]
        # the region a sample belongs to: samples on a corner take the later branch
        t_region = t
        for j in range(nb):
            if abs(t - breaks[j]) <= 1e-12 * max(1.0, t):
                t_region = breaks[j] + 1e-9
        evaluate(t, t_region, states[k], p, dy, jac, False, aux, True)
        for c in range(aux.shape[0]):
            out_aux[k, c] = aux[c]
        for c in range(n):
            out_dy[k, c] = dy[c]
