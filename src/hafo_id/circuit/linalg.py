"""The circuit's linear solver of the Rosenbrock step: ``E = I/(h gamma) - J``.

Half of a RODAS4 step's cost on this small system was a dense 7x7 LU with partial
pivoting and its six solves.  The circuit's Jacobian has a fixed pattern
(:data:`JACOBIAN_PATTERN`; ``tests/test_solver.py`` checks that the right-hand side
never writes outside it, with every effect on), and three states can be eliminated
exactly first, on pivots that are never small:

* the position ``x`` (row: ``dx/dt = v``), pivot ``E[x,x] = c = 1/(h gamma)``;
* the motor current ``i``, pivot ``c + (R - dV/di)/L >= c`` (the drive's current
  limit only lowers ``dV/di``);
* the PI integrator ``z``, pivot ``c + k_aw (1 - dV/du) + ...  >= c`` after the
  current's elimination (``dV/du`` lies in [0, 1]; the fill term has the same sign).

What remains couples speed, both pressures and velocity: a 4x4 Schur complement,
factored with partial pivoting like any dense matrix.  A zero pivot returns False;
the integrator then rejects the step and shrinks ``h``, which raises ``c``.
The result equals the dense LU solve to rounding (tested).  The pair follows the
integrator's linear-solver protocol (:mod:`hafo_id.solvers.linalg`): the 4x4 core's
factors are kept in ``work[:4, :4]``, its pivots in ``piv[:4]``, and ``work[4, :4]``
is the solve's scratch.
"""

from __future__ import annotations

from hafo_id._jit import kernel
from hafo_id.circuit.layout import (
    N_STATES,
    X_CURRENT,
    X_INTEGRATOR,
    X_POSITION,
    X_PRESSURE_CAP,
    X_PRESSURE_ROD,
    X_SPEED,
    X_VELOCITY,
)

I0, W1, Z2, PR3, PC4, X5, V6 = (X_CURRENT, X_SPEED, X_INTEGRATOR, X_PRESSURE_ROD, X_PRESSURE_CAP,
                                X_POSITION, X_VELOCITY)

#: (row, column) entries of df/dy that the circuit may fill; all others are zero
JACOBIAN_PATTERN = frozenset(
    [(I0, c) for c in (I0, W1, Z2)]
    + [(W1, c) for c in (I0, W1, PR3, PC4)]
    + [(Z2, c) for c in (I0, W1, Z2)]
    + [(PR3, c) for c in (W1, PR3, PC4, X5, V6)]
    + [(PC4, c) for c in (W1, PR3, PC4, X5, V6)]
    + [(X5, V6)]
    + [(V6, c) for c in (PR3, PC4, X5, V6)])

#: the states of the 4x4 Schur complement, in its row order
CORE = (W1, PR3, PC4, V6)


@kernel
def factor(e, piv, work):
    """Factor the iteration matrix ``e`` (7x7, overwritten with the multipliers of the
    structured elimination) and its 4x4 core (LU with partial pivoting into
    ``work[:4, :4]``, pivot rows in ``piv[:4]``).  Returns False on a zero pivot."""
    s = work
    # 1. position: row x is [.. e_xx .. e_xv]; column x has rows pr, pc, v
    pxx = e[X5, X5]
    if pxx == 0.0:
        return False
    e[PR3, X5] /= pxx
    e[PC4, X5] /= pxx
    e[V6, X5] /= pxx
    e[PR3, V6] -= e[PR3, X5] * e[X5, V6]
    e[PC4, V6] -= e[PC4, X5] * e[X5, V6]
    e[V6, V6] -= e[V6, X5] * e[X5, V6]
    # 2. current: row i is [e_ii e_iw e_iz]; column i has rows w, z
    pii = e[I0, I0]
    if pii == 0.0:
        return False
    e[W1, I0] /= pii
    e[Z2, I0] /= pii
    e[W1, W1] -= e[W1, I0] * e[I0, W1]
    e[W1, Z2] = -e[W1, I0] * e[I0, Z2]          # fill-in (E[w, z] is zero)
    e[Z2, W1] -= e[Z2, I0] * e[I0, W1]
    e[Z2, Z2] -= e[Z2, I0] * e[I0, Z2]
    # 3. integrator: row z is now [e_zw e_zz]; column z has row w (the fill)
    pzz = e[Z2, Z2]
    if pzz == 0.0:
        return False
    e[W1, Z2] /= pzz
    e[W1, W1] -= e[W1, Z2] * e[Z2, W1]
    # 4. the 4x4 core on (w, pr, pc, v), dense LU with partial pivoting
    for r in range(4):
        for c in range(4):
            s[r, c] = e[CORE[r], CORE[c]]
    for k in range(4):
        m = k
        big = abs(s[k, k])
        for r in range(k + 1, 4):
            if abs(s[r, k]) > big:
                big = abs(s[r, k])
                m = r
        piv[k] = m
        if big == 0.0:
            return False
        if m != k:
            for c in range(4):
                tmp = s[k, c]
                s[k, c] = s[m, c]
                s[m, c] = tmp
        inv = 1.0 / s[k, k]
        for r in range(k + 1, 4):
            s[r, k] *= inv
            f = s[r, k]
            for c in range(k + 1, 4):
                s[r, c] -= f * s[k, c]
    return True


@kernel
def solve(e, piv, work, b):
    """Solve ``E x = b`` in place with the factors of :func:`factor` (``work[4, :4]``
    is scratch)."""
    s = work
    # forward elimination of x, i, z
    b[PR3] -= e[PR3, X5] * b[X5]
    b[PC4] -= e[PC4, X5] * b[X5]
    b[V6] -= e[V6, X5] * b[X5]
    b[W1] -= e[W1, I0] * b[I0]
    b[Z2] -= e[Z2, I0] * b[I0]
    b[W1] -= e[W1, Z2] * b[Z2]
    # the core: permute, forward, back
    for r in range(4):
        work[4, r] = b[CORE[r]]
    for k in range(4):
        m = piv[k]
        if m != k:
            tmp = work[4, k]
            work[4, k] = work[4, m]
            work[4, m] = tmp
    for r in range(1, 4):
        acc = work[4, r]
        for c in range(r):
            acc -= s[r, c] * work[4, c]
        work[4, r] = acc
    for r in range(3, -1, -1):
        acc = work[4, r]
        for c in range(r + 1, 4):
            acc -= s[r, c] * work[4, c]
        work[4, r] = acc / s[r, r]
    for r in range(4):
        b[CORE[r]] = work[4, r]
    # back substitution of z, i, x
    b[Z2] = (b[Z2] - e[Z2, W1] * b[W1]) / e[Z2, Z2]
    b[I0] = (b[I0] - e[I0, W1] * b[W1] - e[I0, Z2] * b[Z2]) / e[I0, I0]
    b[X5] = (b[X5] - e[X5, V6] * b[V6]) / e[X5, X5]


assert N_STATES == 7, "linalg.factor is written for the 7-state circuit"
