"""Component equations of the transmission (thesis §2.2, Figs 2.3 and 2.5).

One module per component; equations only (no solver calls), SI units, the unit in
every name.  Each function is a scalar ``hafo_id._jit.kernel`` (numba njit, cached) function returning
its value and the partial derivatives the analytic Jacobian needs, so the same
source is the compiled model and (with ``NUMBA_DISABLE_JIT=1``) the plain-Python one.

- :mod:`~hafo_id.components.fluid`    eq. (2.22)
- :mod:`~hafo_id.components.supply`   battery as a voltage source
- :mod:`~hafo_id.components.motor`    eqs. (2.11), (2.12), PI speed loop
- :mod:`~hafo_id.components.pump`     eqs. (2.13)-(2.16)
- :mod:`~hafo_id.components.pipe`     eq. (2.17)
- :mod:`~hafo_id.components.valves`   eq. (2.21), check valves
- :mod:`~hafo_id.components.cylinder` eqs. (2.9), (2.10), (2.18), (2.20)
- :mod:`~hafo_id.components.smoothing` the C1 regularisations
"""


