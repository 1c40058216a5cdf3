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
source text, plain values by ``repr``; and it gives each closure a qualified name unique
to its content, so that different closures of one factory never share cache files or
machine-code symbols.
"""

from __future__ import annotations

import hashlib
import inspect
from pathlib import Path

from numba import config, njit
from numba.core.caching import FunctionCache
from numba.core.registry import CPUDispatcher

from hafo_id import _numba_cache  # noqa: F401  (cache directory keyed on the model's source)

kernel = njit(cache=True, error_model="numpy")
parallel_kernel = njit(cache=True, error_model="numpy", parallel=True)
#: a small function whose numba IR is inlined into its compiled callers
inline_kernel = njit(cache=True, error_model="numpy", inline="always")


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
        ``module.qualname:sha256(source)`` for functions -- followed by the keys of the
        function's own closure cells, recursively (a chain of closures built by a
        factory is keyed on every function in it), and by the hash of the whole source
        file of a function that lives outside the package's compiled layers (its
        helpers and constants are then covered too, e.g. an effect registered from a
        test) -- and ``repr(obj)`` otherwise.
    """
    fn = obj.py_func if isinstance(obj, CPUDispatcher) else obj
    if inspect.isfunction(fn):
        try:
            src = inspect.getsource(fn)
        except (OSError, TypeError):
            src = fn.__code__.co_code.hex()
        key = f"{fn.__module__}.{fn.__qualname__}:{hashlib.sha256(src.encode()).hexdigest()}"
        file = _outside_layers(fn)
        if file is not None:
            key += f"@{hashlib.sha256(file.read_bytes()).hexdigest()}"
        cells = fn.__closure__ or ()
        if cells:
            key += "(" + ",".join(stable_key(c.cell_contents) for c in cells) + ")"
        return key
    return repr(obj)


def _outside_layers(fn) -> Path | None:
    """The source file of ``fn`` if it is not one of the files whose hash names the
    cache directory (:func:`hafo_id._numba_cache.source_hash`), else None."""
    try:
        file = Path(inspect.getsourcefile(fn) or "").resolve()
    except TypeError:
        return None
    if not file.is_file():
        return None
    root = Path(_numba_cache.__file__).resolve().parent
    inside = file.parent.parent == root and file.parent.name in _numba_cache.LAYERS
    return None if inside or file == root / "_jit.py" else file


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


def closure_kernel(py_func, parallel: bool = False, cache: bool = True, inline: bool = False):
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
    inline : bool
        Inline the function's numba IR into every caller (``inline="always"``): for
        small links that a compiled caller would otherwise call (numba's calls between
        compiled functions are not inlined by LLVM).

    Returns
    -------
    numba dispatcher
        Compiled lazily on the first call, or loaded from the cache.
    """
    if config.DISABLE_JIT:  # NUMBA_DISABLE_JIT=1: the plain-Python baseline
        return py_func
    # A factory makes many closures of one qualified name (one per problem, per set of
    # effects).  numba names a function's cache files after it (one index per name,
    # data files numbered in it: two processes saving different closures at once can
    # write the same numbered file, and one then loads the other's machine code) and
    # its symbols after it and a per-process counter (two loaded into one process could
    # share a symbol).  The name is made unique to the closure's content (its code and
    # the keys of its cells), so different closures never share a file or a symbol.
    cells = "|".join(stable_key(c.cell_contents) for c in py_func.__closure__ or ())
    content = hashlib.sha256(py_func.__code__.co_code + cells.encode()).hexdigest()[:16]
    py_func.__qualname__ = f"{py_func.__qualname__}_{content}"
    disp = njit(error_model="numpy", parallel=parallel, inline="always" if inline else "never")(py_func)
    if cache:
        disp._cache = _KeyedFunctionCache(py_func)
    return disp
