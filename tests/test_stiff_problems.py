"""The model-free RODAS4 on standard stiff problems against published references.

Robertson (t = 1e11), van der Pol (eps = 1e-6, i.e. mu = 1e3 in scaled time, t = 2)
and HIRES (t = 321.8122) from the Test Set for IVP Solvers (Bari / CWI), with their
published reference end states (``tests/stiff_problems.py``), integrated with the
default dense LU.  The error must fall as the tolerance tightens and stay within a
small multiple of it.
"""

import ast
from pathlib import Path

import numpy as np
import pytest
from stiff_problems import PROBLEMS, solve

from hafo_id._jit import _KeyedFunctionCache, stable_key
from hafo_id.solvers import make_rodas4

SRC = Path(__file__).resolve().parents[1] / "src" / "hafo_id"


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_error_falls_with_tolerance_against_published_reference(name):
    problem = PROBLEMS[name]
    integ = make_rodas4(problem.fun, problem.jac, problem.n)
    errs = {}
    for rtol in (1e-4, 1e-7, 1e-9):
        sol = solve(problem, rtol, integ)
        # six evaluations per step; a rejected step's retry reuses the Jacobian's
        st = sol.stats
        assert sol.success and st["rhs_evaluations"] == 6 * st["steps"] - st["rejected"]
        errs[rtol] = problem.error(sol.y[-1])
        # measured: error / rtol in 0.06 ... 2.4 for the three problems
        assert errs[rtol] <= 10.0 * rtol, (name, rtol, errs[rtol])
    assert errs[1e-4] > errs[1e-7] > errs[1e-9]


def test_failure_is_reported_not_raised():
    problem = PROBLEMS["van_der_pol"]
    integ = make_rodas4(problem.fun, problem.jac, problem.n)
    sol = integ.solve(np.array(problem.y0), np.array([0.0, 2.0]), np.array(problem.p), rtol=1e-6, atol=1e-6,
                      max_steps=10)
    assert sol.status == 1 and not sol.success and 0.0 < sol.t_fail < 2.0 and np.all(np.isfinite(sol.y_fail))
    with pytest.raises(ValueError, match="y0"):
        integ.solve(np.zeros(3), np.array([0.0, 1.0]))


def test_cache_key_is_stable_and_names_the_problem():
    """Two integrators built for the same functions share the on-disk cache entry;
    another right-hand side gets its own (the key holds the functions' source)."""
    a = PROBLEMS["hires"]
    b = PROBLEMS["robertson"]
    k1 = _KeyedFunctionCache(make_rodas4(a.fun, a.jac, a.n).integrate.py_func)._cells_key
    k2 = _KeyedFunctionCache(make_rodas4(a.fun, a.jac, a.n).integrate.py_func)._cells_key
    k3 = _KeyedFunctionCache(make_rodas4(b.fun, b.jac, b.n).integrate.py_func)._cells_key
    assert k1 == k2 != k3
    assert "hires_fun" in k1 and stable_key(a.fun) in k1


def test_no_solvers_module_imports_circuit():
    for path in (SRC / "solvers").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            assert not any(n.startswith("hafo_id.circuit") for n in names), (path.name, names)
