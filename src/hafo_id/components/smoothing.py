"""C1 regularisations shared by the component equations.

The thesis's component laws have corners: an orifice flow ``Q ~ sqrt(|dp|)`` has an
infinite slope at ``dp = 0``, a check valve opens at a kink, a saturation clips, an
end stop switches on.  A Rosenbrock integrator uses the analytic Jacobian, so every
law used in the right-hand side must be at least C1.  The helpers here are the only
regularisations in the model; each returns ``(value, derivative)``.

They are written as plain scalar Python (``math`` only) decorated with
``hafo_id._jit.kernel`` (numba njit, cached): the same source is the compiled model and, with
``NUMBA_DISABLE_JIT=1``, the plain-Python reference.
"""

from __future__ import annotations

import math

from hafo_id._jit import kernel


@kernel
def soft_ramp(u, width):
    """C1 ramp ``max(0, u)`` with a quadratic corner of ``width``.

    ``0`` for ``u <= 0``; ``u**2 / (2 width)`` for ``0 < u < width``; ``u - width/2``
    beyond.  Exactly zero for ``u <= 0`` (so a closed valve or a free end stop
    contributes exactly nothing).  Returns (value, d value / d u).
    """
    if u <= 0.0:
        return 0.0, 0.0
    if u < width:
        return 0.5 * u * u / width, u / width
    return u - 0.5 * width, 1.0


@kernel
def soft_unit_clip(s, width):
    """C1 clip of ``s`` to [0, 1]: ``soft_ramp(s) - soft_ramp(s - 1)``.

    Zero for ``s <= 0``, one for ``s >= 1 + width``.  Returns (value, derivative).
    """
    a, da = soft_ramp(s, width)
    b, db = soft_ramp(s - 1.0, width)
    return a - b, da - db


@kernel
def soft_saturation(u, lower, upper, width):
    """C1 saturation of ``u`` to [lower, upper] with quadratic corners of ``width``.

    Exactly the identity for ``lower + width/2 <= u <= upper - width/2``, exactly
    ``upper`` (``lower``) for ``u >= upper + width/2`` (``u <= lower - width/2``).
    Returns (value, d value / d u).
    """
    a, da = soft_ramp(u - (upper - 0.5 * width), width)
    b, db = soft_ramp((lower + 0.5 * width) - u, width)
    return u - a + b, 1.0 - da - db


@kernel
def smoothstep(s):
    """C1 cubic step ``3 s^2 - 2 s^3`` on [0, 1], 0 below, 1 above. (value, derivative)."""
    if s <= 0.0:
        return 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0
    return s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s)


@kernel
def smooth_abs(x, scale):
    """C-infinity ``|x|``: ``sqrt(x^2 + scale^2) - scale`` (zero at zero). (value, derivative)."""
    r = math.sqrt(x * x + scale * scale)
    return r - scale, x / r


@kernel
def signed_sqrt(x, transition):
    """C-infinity ``sign(x) sqrt(|x|)``: ``x / (x^2 + transition^2)^(1/4)``.

    Linear (laminar-like) for ``|x| << transition``, the square-root law for
    ``|x| >> transition`` with relative deviation ``(transition/x)^2 / 4``.
    Returns (value, derivative).
    """
    s = x * x + transition * transition
    q = math.sqrt(math.sqrt(s))
    value = x / q
    deriv = (0.5 * x * x + transition * transition) / (s * q)
    return value, deriv
