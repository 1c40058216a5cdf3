"""The Examples of the public entry points run and print what their docstrings say.

Only the named objects' docstrings are collected (``doctest.DocTestFinder`` with
``recurse=False``), never a whole package: the entry points' modules import the
compiled integrator and the fits, and a package-wide ``--doctest-modules`` would
import every heavy module.  Each entry point must have an Examples section.
"""

from __future__ import annotations

import doctest
import importlib

import pytest

#: ``module:object`` of the entry points whose Examples are run
ENTRY_POINTS = [
    "hafo_id.circuit.simulation:simulate",
    "hafo_id.identify.transient:fit",
    "hafo_id.parameters.loader:load_parameters",
    "hafo_id.diagnose.selection:diagnose",
    "hafo_id.identify:lmfit_name",
    "hafo_id.identify:split_correlation_key",
    "hafo_id.identify:bound_flag",
    "hafo_id.identify:param_entry",
]

OPTIONS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _examples(target: str) -> list[doctest.DocTest]:
    module_name, name = target.split(":")
    module = importlib.import_module(module_name)
    obj = getattr(module, name)
    finder = doctest.DocTestFinder(recurse=False)
    return [t for t in finder.find(obj, target, module=module, globs=vars(module).copy()) if t.examples]


@pytest.mark.parametrize("target", ENTRY_POINTS)
def test_docstring_examples_run(target):
    tests = _examples(target)
    assert tests, f"{target} has no Examples in its docstring"
    report: list[str] = []
    runner = doctest.DocTestRunner(optionflags=OPTIONS)
    for t in tests:
        runner.run(t, out=report.append)
    assert runner.failures == 0, "".join(report)


def test_a_wrong_example_fails():
    """The harness reports a docstring whose printed output is not what runs."""
    parser = doctest.DocTestParser()
    bad = parser.get_doctest(">>> 1 + 1\n3\n", {}, "bad", None, 0)
    runner = doctest.DocTestRunner(optionflags=OPTIONS)
    runner.run(bad, out=lambda s: None)
    assert runner.failures == 1
