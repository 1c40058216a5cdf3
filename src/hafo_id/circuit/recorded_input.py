"""A recorded signal as a smooth input of the compiled model.

A record's speed monitor samples the pump's speed at 100 Hz in quantised steps.
Driving the hydraulic model with those raw samples would put a corner at every
sample and force the stiff integrator to restart there.  Instead the record is
smoothed once (:func:`hafo_id.identify.speed_input.smoothed_speed_input`) into a
cubic spline, and the spline is handed to the model as a *table* of values and
slopes on the record's uniform sample grid.  On each interval the cubic Hermite
polynomial through the two end values and slopes reproduces the cubic spline
exactly (a cubic is fixed by its end values and slopes), so the model sees a C²
input with no corners except where the table says so (the command instant).

Table layout (float64, appended to the parameter vector by the caller)::

    [t_first_s, dt_s, n, v_0 .. v_{n-1}, s_0 .. s_{n-1}]

``v`` are values and ``s`` slopes (d/dt) at ``t_first_s + k dt_s``.  Before the
first point the input is ``v_0`` with zero slope, after the last ``v_{n-1}``
(held); an empty table (``n = 0``) is the constant 0.
"""

from __future__ import annotations

import math

import numpy as np

from hafo_id._jit import inline_kernel

#: entries before the values in a table
TABLE_HEADER = 3


@inline_kernel
def table_input(t, table, offset):
    """Value, slope and curvature of the tabulated input at ``t``.

    Parameters
    ----------
    t : float
        Time [s].
    table : ndarray
        The array holding the table (the model's parameter vector).
    offset : int
        Index of ``t_first_s`` in ``table``.

    Returns
    -------
    (float, float, float)
        The cubic Hermite interpolant's value, first and second time derivative.
    """
    t0 = table[offset]
    h = table[offset + 1]
    n = int(table[offset + 2])
    if n <= 0:
        return 0.0, 0.0, 0.0
    vals = offset + TABLE_HEADER
    slopes = vals + n
    if t <= t0:
        return table[vals], 0.0, 0.0
    u = (t - t0) / h
    k = int(math.floor(u))
    if k >= n - 1:
        return table[vals + n - 1], 0.0, 0.0
    s = u - k
    y0 = table[vals + k]
    y1 = table[vals + k + 1]
    m0 = table[slopes + k] * h
    m1 = table[slopes + k + 1] * h
    s2 = s * s
    s3 = s2 * s
    # cubic Hermite basis on [0, 1] and its derivatives
    value = (2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * y1 + (s3 - s2) * m1
    d1 = (6 * s2 - 6 * s) * y0 + (3 * s2 - 4 * s + 1) * m0 + (-6 * s2 + 6 * s) * y1 + (3 * s2 - 2 * s) * m1
    d2 = (12 * s - 6) * y0 + (6 * s - 4) * m0 + (-12 * s + 6) * y1 + (6 * s - 2) * m1
    return value, d1 / h, d2 / (h * h)


def make_table(t_first_s: float, dt_s: float, values: np.ndarray, slopes: np.ndarray) -> np.ndarray:
    """Pack values and slopes on a uniform grid into the table layout above."""
    values = np.asarray(values, dtype=float)
    slopes = np.asarray(slopes, dtype=float)
    if values.shape != slopes.shape or values.ndim != 1:
        raise ValueError("recorded input: values and slopes must be 1-D arrays of one length")
    if not (math.isfinite(t_first_s) and dt_s > 0):
        raise ValueError(f"recorded input: need a finite start and a positive step, got {t_first_s}, {dt_s}")
    if not (np.all(np.isfinite(values)) and np.all(np.isfinite(slopes))):
        raise ValueError("recorded input: values and slopes must be finite")
    return np.concatenate([[float(t_first_s), float(dt_s), float(values.size)], values, slopes])


#: the empty table (input identically 0)
EMPTY_TABLE = np.array([0.0, 1.0, 0.0])

__all__ = ["EMPTY_TABLE", "TABLE_HEADER", "make_table", "table_input"]
