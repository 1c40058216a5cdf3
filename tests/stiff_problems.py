"""Stiff test problems of the Test Set for IVP Solvers (Bari / CWI; Hairer & Wanner,
*Solving ODEs II*, §IV.10) in the integrator's protocol, with the published
reference solutions at the end of the interval.

Used by ``tests/test_stiff_problems.py`` and by ``benchmarks/bench_stiff_problems.py``
(the error-against-tolerance table in ``docs/solver.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hafo_id._jit import kernel

# ---- ROBER (Robertson's chemical kinetics), t in [0, 1e11]


@kernel
def rober_fun(t, t_seg, y, p, dy):
    dy[0] = -0.04 * y[0] + 1e4 * y[1] * y[2]
    dy[2] = 3e7 * y[1] * y[1]
    dy[1] = -dy[0] - dy[2]


@kernel
def rober_jac(t, t_seg, y, p, dy, dfdy, dfdt):
    rober_fun(t, t_seg, y, p, dy)
    dfdy[0, 0] = -0.04
    dfdy[0, 1] = 1e4 * y[2]
    dfdy[0, 2] = 1e4 * y[1]
    dfdy[2, 0] = 0.0
    dfdy[2, 1] = 6e7 * y[1]
    dfdy[2, 2] = 0.0
    for c in range(3):
        dfdy[1, c] = -dfdy[0, c] - dfdy[2, c]
        dfdt[c] = 0.0


# ---- VDPOL (van der Pol, eps = 1e-6, i.e. mu = 1e3 in the scaled time), t in [0, 2]


@kernel
def vdpol_fun(t, t_seg, y, p, dy):
    dy[0] = y[1]
    dy[1] = ((1.0 - y[0] * y[0]) * y[1] - y[0]) / p[0]


@kernel
def vdpol_jac(t, t_seg, y, p, dy, dfdy, dfdt):
    vdpol_fun(t, t_seg, y, p, dy)
    dfdy[0, 0] = 0.0
    dfdy[0, 1] = 1.0
    dfdy[1, 0] = (-2.0 * y[0] * y[1] - 1.0) / p[0]
    dfdy[1, 1] = (1.0 - y[0] * y[0]) / p[0]
    dfdt[0] = 0.0
    dfdt[1] = 0.0


# ---- HIRES (plant physiology, 8 reactions), t in [0, 321.8122]


@kernel
def hires_fun(t, t_seg, y, p, dy):
    dy[0] = -1.71 * y[0] + 0.43 * y[1] + 8.32 * y[2] + 0.0007
    dy[1] = 1.71 * y[0] - 8.75 * y[1]
    dy[2] = -10.03 * y[2] + 0.43 * y[3] + 0.035 * y[4]
    dy[3] = 8.32 * y[1] + 1.71 * y[2] - 1.12 * y[3]
    dy[4] = -1.745 * y[4] + 0.43 * y[5] + 0.43 * y[6]
    dy[5] = -280.0 * y[5] * y[7] + 0.69 * y[3] + 1.71 * y[4] - 0.43 * y[5] + 0.69 * y[6]
    dy[6] = 280.0 * y[5] * y[7] - 1.81 * y[6]
    dy[7] = -dy[6]


@kernel
def hires_jac(t, t_seg, y, p, dy, dfdy, dfdt):
    hires_fun(t, t_seg, y, p, dy)
    for r in range(8):
        dfdt[r] = 0.0
        for c in range(8):
            dfdy[r, c] = 0.0
    dfdy[0, 0] = -1.71
    dfdy[0, 1] = 0.43
    dfdy[0, 2] = 8.32
    dfdy[1, 0] = 1.71
    dfdy[1, 1] = -8.75
    dfdy[2, 2] = -10.03
    dfdy[2, 3] = 0.43
    dfdy[2, 4] = 0.035
    dfdy[3, 1] = 8.32
    dfdy[3, 2] = 1.71
    dfdy[3, 3] = -1.12
    dfdy[4, 4] = -1.745
    dfdy[4, 5] = 0.43
    dfdy[4, 6] = 0.43
    dfdy[5, 3] = 0.69
    dfdy[5, 4] = 1.71
    dfdy[5, 5] = -280.0 * y[7] - 0.43
    dfdy[5, 6] = 0.69
    dfdy[5, 7] = -280.0 * y[5]
    dfdy[6, 5] = 280.0 * y[7]
    dfdy[6, 6] = -1.81
    dfdy[6, 7] = 280.0 * y[5]
    for c in range(8):
        dfdy[7, c] = -dfdy[6, c]


@dataclass(frozen=True)
class Problem:
    """A test problem: functions, interval, initial state, parameters, reference."""

    name: str
    fun: object
    jac: object
    y0: tuple
    t_end: float
    reference: tuple
    p: tuple = ()
    #: absolute tolerance relative to rtol (per state), as in the Test Set's runs
    atol_factor: tuple | float = 1.0

    @property
    def n(self) -> int:
        return len(self.y0)

    def error(self, y_end: np.ndarray) -> float:
        """Maximum relative error of the end state (the Test Set's ``mescd`` is
        -log10 of a mixed version of this)."""
        ref = np.asarray(self.reference)
        return float(np.max(np.abs(y_end - ref) / np.abs(ref)))


#: published reference values at t_end (Test Set for IVP Solvers, release 2.4:
#: rober.pdf, vdpol.pdf, hires.pdf)
PROBLEMS = {
    "robertson": Problem("robertson", rober_fun, rober_jac, (1.0, 0.0, 0.0), 1e11,
                         (0.2083340149701255e-07, 0.8333360770334713e-13, 0.9999999791665050),
                         atol_factor=(1e-6, 1e-10, 1e-6)),
    "van_der_pol": Problem("van_der_pol", vdpol_fun, vdpol_jac, (2.0, 0.0), 2.0,
                           (0.1706167732170483e+01, -0.8928097010247975e+00), p=(1e-6,)),
    "hires": Problem("hires", hires_fun, hires_jac, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0057), 321.8122,
                     (0.7371312573325668e-3, 0.1442485726316185e-3, 0.5888729740967575e-4,
                      0.1175651343283149e-2, 0.2386356198831331e-2, 0.6238968252742796e-2,
                      0.2849998395185769e-2, 0.2850001604814231e-2), atol_factor=1e-4),
}


def solve(problem: Problem, rtol: float, integrator=None):
    """Integrate ``problem`` with RODAS4 (dense LU) at ``rtol``; returns the Solution."""
    from hafo_id.solvers import make_rodas4

    integ = integrator or make_rodas4(problem.fun, problem.jac, problem.n)
    atol = rtol * np.broadcast_to(np.asarray(problem.atol_factor, dtype=float), (problem.n,))
    return integ.solve(np.array(problem.y0), np.array([0.0, problem.t_end]), np.array(problem.p, dtype=float),
                       rtol=rtol, atol=atol, h_init=1e-6 * max(1.0, problem.t_end) if problem.t_end < 1e3 else 1e-6)
