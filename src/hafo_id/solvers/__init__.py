"""Stiff integrators, independent of any model.

- :func:`make_rodas4`: a compiled adaptive RODAS4 (L-stable Rosenbrock, exact
  Jacobian, dense output) built for one problem's compiled right-hand side and
  Jacobian, with a pluggable linear solver (dense LU by default);
- :class:`SimulationError`: a solver failure with the time, the state and the
  parameters.

The lift-test circuit's entry points (``simulate``, ``simulate_batch``,
``simulate_scipy``) are in :mod:`hafo_id.circuit.simulation`.  See
``docs/solver.md`` for the choice, the test problems and the measured alternatives.
"""

from hafo_id.solvers.linalg import dense_factor, dense_solve
from hafo_id.solvers.result import SimulationError, Solution
from hafo_id.solvers.rodas4 import STATUS_TEXT, Rodas4, make_rodas4

__all__ = ["make_rodas4", "Rodas4", "Solution", "SimulationError", "STATUS_TEXT", "dense_factor", "dense_solve"]
