"""The one numba configuration of the compiled model layers (components, effects,
circuit, solvers).

``kernel`` is ``numba.njit(cache=True, error_model="numpy")``.  With numba's default
("python") error model every floating-point division carries a zero check that
raises ``ZeroDivisionError``; with the numpy model a division by zero gives inf/nan
like numpy does.  That is cheaper in the integrator's inner loop, and it is the
behaviour the integrator is built for: a non-finite stage rejects the step, and a
persistent one ends in a :class:`~hafo_id.solvers.SimulationError` that carries the
time, the state and the parameters.  Arithmetic is unchanged (no fast-math).
"""

from __future__ import annotations

from numba import njit

from hafo_id import _numba_cache  # noqa: F401  (cache directory keyed on the model's source)

kernel = njit(cache=True, error_model="numpy")
parallel_kernel = njit(cache=True, error_model="numpy", parallel=True)
