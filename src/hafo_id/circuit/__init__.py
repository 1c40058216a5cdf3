"""The assembled lift-test circuit (thesis Fig. 2.5): state layout, right-hand side
with analytic Jacobian (:mod:`~hafo_id.circuit.rhs`), its structured linear solver
(:mod:`~hafo_id.circuit.linalg`), the experiment (:class:`LiftExperiment`), the
parameter-vector packing, the simulation entry points
(:mod:`~hafo_id.circuit.simulation`: ``simulate``, ``simulate_batch``,
``simulate_scipy``) and the CLI ``hafo-id simulate``.

Only the light modules are imported eagerly; the simulation names are loaded on
first access (``from hafo_id.circuit import simulate``).
"""

from hafo_id.circuit.experiment import CAP_RELIEFS, LiftExperiment

_SIMULATION = ("simulate", "simulate_batch", "simulate_scipy", "lift_integrator", "STATE_SCALE",
               "SimulationResult", "SimulationError")

__all__ = ["LiftExperiment", "CAP_RELIEFS", *_SIMULATION]


def __getattr__(name):
    if name in _SIMULATION:
        from hafo_id.circuit import simulation

        return getattr(simulation, name)
    raise AttributeError(f"module 'hafo_id.circuit' has no attribute {name!r}")
