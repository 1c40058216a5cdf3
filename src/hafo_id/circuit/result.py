"""The result of one simulated lift test."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hafo_id.circuit import layout as L

#: the table's columns: time, the states, the derived signals
COLUMNS = ("time_s", *L.STATE_NAMES, *L.AUX_NAMES)
_STATE_COL = {n: 1 + k for k, n in enumerate(L.STATE_NAMES)}
_AUX_COL = {n: 1 + L.N_STATES + k for k, n in enumerate(L.AUX_NAMES)}
#: the columns as a pandas Index, built once (pandas turns a list of 53 names into an
#: Index on every DataFrame call: 0.1 ms, more than the rest of the conversion)
_COLUMN_INDEX = None


def _column_index():
    global _COLUMN_INDEX
    if _COLUMN_INDEX is None:
        import pandas as pd

        _COLUMN_INDEX = pd.Index(COLUMNS)
    return _COLUMN_INDEX


@dataclass
class SimulationResult:
    """Time series of one lift test.

    The simulation returns the states only; nothing else is computed until it is asked
    for.  ``result["pressure_rod_Pa"]`` returns a numpy column without pandas (states at
    no cost; the derived signals - flows, forces, powers - are computed together, in
    one compiled pass over the samples, on the first request of any of them and kept);
    ``result.frame`` is the whole table as a pandas DataFrame with SI-named columns,
    built on first access around that one float64 block (no copy) and kept.  On the
    5-s lift test at 500 Hz (2501 samples) the pass costs about 0.16 ms and the
    DataFrame 0.01 ms (``benchmarks/bench_simulator.py``).
    """

    time_s: np.ndarray
    states: np.ndarray
    pvec: np.ndarray
    experiment: Any
    params: Any
    effects: dict
    stats: dict = field(default_factory=dict)
    method: str = "rodas4"
    #: the parameter vector's layout (:func:`hafo_id.circuit.packing.current_layout` at
    #: simulation time): the derived signals are computed by that layout's circuit even
    #: if effects are registered or unregistered in between
    layout: Any = field(default=None, repr=False)
    _table: np.ndarray | None = field(default=None, repr=False)
    _dy: np.ndarray | None = field(default=None, repr=False)
    _frame: Any = field(default=None, repr=False)

    @property
    def columns(self) -> list[str]:
        """Names of the signals (time, states, derived signals)."""
        return list(COLUMNS)

    def _signal_pass(self, with_derivatives: bool) -> None:
        """The compiled pass over the samples: the table (time, states, derived signals)
        and, if asked for, the state derivatives."""
        from hafo_id.circuit.packing import check_vector
        from hafo_id.circuit.rhs import circuit, circuit_for

        c = circuit() if self.layout is None else circuit_for(self.layout)
        check_vector(self.pvec, c.layout)
        n = self.time_s.size
        table = np.empty((n, len(COLUMNS)))
        dy = np.empty((n if with_derivatives else 0, L.N_STATES))
        breaks = np.asarray(self.experiment.breakpoints_s(), dtype=float)
        c.signal_table(self.time_s, np.ascontiguousarray(self.states), self.pvec, breaks, table, dy)
        if self._table is None:
            self._table = table
        if with_derivatives:
            self._dy = dy

    def _derived(self) -> np.ndarray:
        if self._table is None:
            self._signal_pass(with_derivatives=False)
        return self._table

    def derivatives(self) -> np.ndarray:
        """State derivatives dy/dt at the samples (n x 7; computed on first request)."""
        if self._dy is None:
            self._signal_pass(with_derivatives=True)
        return self._dy

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time_s":
            return self.time_s
        if name in _STATE_COL:
            return self.states[:, _STATE_COL[name] - 1]
        if name in _AUX_COL:
            return self._derived()[:, _AUX_COL[name]]
        raise KeyError(f"no signal {name!r}; available: {self.columns}")

    @property
    def frame(self):
        """All signals as a pandas DataFrame (computed on first access, then kept)."""
        if self._frame is None:
            import pandas as pd

            self._frame = pd.DataFrame(self._derived(), columns=_column_index(), copy=False)
        return self._frame
