"""Solver failures and the plain result of one integration."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np


class SimulationError(RuntimeError):
    """A solver failure: carries the time reached, the state there and the parameters.

    Parameters
    ----------
    message : str
        What failed.
    time_s : float
        Time reached.
    state : array_like
        State at that time.
    parameters : dict
        The parameter values (by name) of the failed run.
    params, experiment : optional
        The caller's parameter set and experiment objects, kept for inspection.
    state_names : sequence of str, optional
        Names of the states, for the message (default ``y0, y1, ...``).
    """

    def __init__(self, message: str, time_s: float, state: np.ndarray, parameters: dict[str, float],
                 params: Any = None, experiment: Any = None, state_names=None):
        self.time_s = float(time_s)
        self.state = np.asarray(state, dtype=float).copy()
        self.parameters = dict(parameters)
        self.params = params
        self.experiment = experiment
        names = list(state_names) if state_names is not None else [f"y{k}" for k in range(self.state.size)]
        self.state_names = names
        named = ", ".join(f"{n}={v:.6g}" for n, v in zip(names, self.state, strict=True))
        super().__init__(f"{message} at t = {self.time_s:.9g} s; state: {named}; "
                         f"parameters: {self.parameters}")


@dataclass
class Solution:
    """One integration by :meth:`hafo_id.solvers.Rodas4.solve`.

    ``y[k]`` is the state at ``t[k]``; ``status`` is 0 on success (1: maximum number
    of steps, 2: step-size underflow, 3: non-finite state), then ``t_fail`` and
    ``y_fail`` say where it stopped; ``stats`` counts steps, accepted and rejected
    steps and right-hand-side evaluations.
    """

    t: np.ndarray
    y: np.ndarray
    status: int
    t_fail: float
    y_fail: np.ndarray
    stats: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        """True if the integration reached the last sample with finite states."""
        return self.status == 0
