"""Generic linear solver of the Rosenbrock step: dense LU with partial pivoting.

The integrator factory (:func:`hafo_id.solvers.make_rodas4`) takes the pair
``factor(e, piv, work) -> bool`` / ``solve(e, piv, work, b)``: ``e`` is the n x n
iteration matrix ``I/(h gamma) - J`` (overwritten with its factors), ``piv`` an
int64[n] and ``work`` a float64[n, n] scratch the integrator owns; ``solve``
overwrites ``b`` with ``E^-1 b``.  A problem with a known Jacobian pattern passes its
own pair (the lift-test circuit: :mod:`hafo_id.circuit.linalg`).
"""

from __future__ import annotations

from hafo_id._jit import kernel


@kernel
def dense_factor(e, piv, work):
    """LU factorisation with partial pivoting of ``e`` in place (``work`` unused).

    Returns False on a zero pivot (the integrator then rejects the step)."""
    n = e.shape[0]
    for k in range(n):
        m = k
        big = abs(e[k, k])
        for r in range(k + 1, n):
            if abs(e[r, k]) > big:
                big = abs(e[r, k])
                m = r
        piv[k] = m
        if big == 0.0:
            return False
        if m != k:
            for c in range(n):
                tmp = e[k, c]
                e[k, c] = e[m, c]
                e[m, c] = tmp
        inv = 1.0 / e[k, k]
        for r in range(k + 1, n):
            e[r, k] *= inv
            f = e[r, k]
            if f != 0.0:
                for c in range(k + 1, n):
                    e[r, c] -= f * e[k, c]
    return True


@kernel
def dense_solve(e, piv, work, b):
    """Solve ``E x = b`` in place with the factors of :func:`dense_factor`."""
    n = e.shape[0]
    for k in range(n):
        m = piv[k]
        if m != k:
            tmp = b[k]
            b[k] = b[m]
            b[m] = tmp
    for r in range(1, n):
        acc = b[r]
        for c in range(r):
            acc -= e[r, c] * b[c]
        b[r] = acc
    for r in range(n - 1, -1, -1):
        acc = b[r]
        for c in range(r + 1, n):
            acc -= e[r, c] * b[c]
        b[r] = acc / e[r, r]
