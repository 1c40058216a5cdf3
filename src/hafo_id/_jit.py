"""The one numba configuration of the compiled model layers (components, effects,
circuit, solvers).

``kernel`` is ``numba.njit(cache=True, error_model="numpy")``.  With numba's default
("python") error model every floating-point division carries a zero check that
raises ``ZeroDivisionError``; with the numpy model a division by zero gives inf/nan
like numpy does.  That is cheaper in the integrator's inner loop, and it is the
behaviour the integrator is built for: a non-finite stage rejects the step, and a
persistent one ends in a :class:`~hafo_id.solvers.SimulationError` that carries the
time, the state and the parameters.  Arithmetic is unchanged (no fast-math).

:func:`closure_kernel` compiles a function built inside a factory (a closure over
other compiled functions, e.g. an integrator over a problem's right-hand side) with
the same options and an on-disk cache that works across processes.  numba keys a
cached closure on the pickle of its closure cells, and a pickled dispatcher carries
a per-process uuid, so numba's own ``cache=True`` never hits for such a closure; the
key here names each cell instead: compiled functions by module, qualified name and
source text, plain values by ``repr``.
"""

from __future__ import annotations

import hashlib
import inspect

from numba import njit
from numba.core.caching import FunctionCache
from numba.core.registry import CPUDispatcher

from hafo_id import _numba_cache  # noqa: F401  (cache directory keyed on the model's source)

kernel = njit(cache=True, error_model="numpy")
parallel_kernel = njit(cache=True, error_model="numpy", parallel=True)


def stable_key(obj) -> str:
    """A process-independent description of a closure cell (see :func:`closure_kernel`).

    Parameters
    ----------
    obj
        A compiled function (numba dispatcher), a plain Python function, or a value
        whose ``repr`` identifies it (numbers, strings, tuples of them).

    Returns
    -------
    str
        ``module.qualname:sha256(source)`` for functions, ``repr(obj)`` otherwise.
    """
    fn = obj.py_func if isinstance(obj, CPUDispatcher) else obj
    if inspect.isfunction(fn):
        try:
            src = inspect.getsource(fn)
        except (OSError, TypeError):
            src = fn.__code__.co_code.hex()
        return f"{fn.__module__}.{fn.__qualname__}:{hashlib.sha256(src.encode()).hexdigest()}"
    return repr(obj)


class _KeyedFunctionCache(FunctionCache):
    """numba's file cache with the closure cells' part of the index key replaced by
    :func:`stable_key` of each cell."""

    def __init__(self, py_func):
        cells = py_func.__closure__ or ()
        self._cells_key = "|".join(stable_key(c.cell_contents) for c in cells)
        super().__init__(py_func)

    def _index_key(self, sig, codegen):
        code = hashlib.sha256(self._py_func.__code__.co_code).hexdigest()
        cells = hashlib.sha256(self._cells_key.encode()).hexdigest()
        return (sig, codegen.magic_tuple(), (code, cells))


def closure_kernel(py_func, parallel: bool = False, cache: bool = True):
    """Compile a closure built by a factory like :data:`kernel` does a module function.

    Parameters
    ----------
    py_func : function
        The closure (its cells may hold other compiled functions and constants).
    parallel : bool
        Compile with ``parallel=True`` (for ``prange``).
    cache : bool
        Keep the machine code on disk, keyed on the closure's code and
        :func:`stable_key` of its cells (which covers the source text of every
        compiled function it closes over).

    Returns
    -------
    numba dispatcher
        Compiled lazily on the first call, or loaded from the cache.
    """
    disp = njit(error_model="numpy", parallel=parallel)(py_func)
    if cache:
        disp._cache = _KeyedFunctionCache(py_func)
    return disp
