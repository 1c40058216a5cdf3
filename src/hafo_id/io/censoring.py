"""Readings on the data-acquisition system's rail: censored samples.

A lab's DAQ input has a full-scale range (0-5 V, 0-10 V, +-5 V, +-10 V are the
usual ones).  A transducer driven past it reads the rail: the record then holds the
full-scale voltage, exactly, sample after sample, while the quantity goes on
changing.  Such a sample says only "at least this much".  On the lift rig this is
common: a 10.16 mm/V potentiometer on a 0-10 V input reads at most 101.6 mm of a
203 mm stroke, so a long lift spends its last second on the rail, and the velocity
differentiated from it falls to zero while the piston still moves.

Fitting a model to censored samples as if they were readings makes the model pay
for the instrument: the diagnosis then "explains" the rail by whatever effect slows
the piston.  The transient fit therefore leaves them out (``RunData.valid``,
:mod:`hafo_id.identify.transient`), with every sample of a derived signal that
depends on one (the Savitzky-Golay velocity near the rail).

The rule (:func:`rail_mask`): a sample is on a rail when its voltage equals the
record's extreme value, that extreme is a standard full scale (within
``FULL_SCALE_TOLERANCE_REL``), and the record holds it unchanged for at least
``MIN_STRETCH`` consecutive samples.  A noisy reading never repeats one value that
long, and a plateau that happens to be the record's maximum is not at a full scale.
The 0 V floor of a unipolar input is not treated as a rail: a potentiometer at rest
reads it as the piston's true zero.
"""

from __future__ import annotations

import numpy as np

#: the usual full-scale voltages of lab DAQ inputs [V] (magnitudes; both signs)
FULL_SCALES_V = (5.0, 10.0)
#: how close an extreme must be to a full scale to count as one (relative)
FULL_SCALE_TOLERANCE_REL = 2e-3
#: shortest stretch of identical samples at the extreme that is a rail
MIN_STRETCH = 10


def _at_full_scale(v: float) -> bool:
    return any(abs(abs(v) - fs) <= FULL_SCALE_TOLERANCE_REL * fs for fs in FULL_SCALES_V)


def rail_mask(volts: np.ndarray, min_stretch: int = MIN_STRETCH) -> np.ndarray:
    """Boolean mask of the samples of one channel's record that sit on a DAQ rail.

    Parameters
    ----------
    volts : array
        The channel's raw voltages [V], in time order (non-finite samples are never
        on a rail).
    min_stretch : int
        Shortest run of identical samples at the extreme that counts as a rail.

    Returns
    -------
    numpy.ndarray
        ``True`` where the sample is censored by the rail.

    Examples
    --------
    >>> import numpy as np
    >>> v = np.r_[np.linspace(0.0, 9.99, 50), np.full(20, 10.0)]
    >>> int(rail_mask(v).sum())
    20
    >>> int(rail_mask(np.r_[np.linspace(0.0, 4.0, 50), np.full(20, 4.0)]).sum())  # not a full scale
    0
    """
    v = np.asarray(volts, dtype=float)
    out = np.zeros(v.size, dtype=bool)
    finite = np.isfinite(v)
    if not finite.any():
        return out
    for extreme in {float(np.max(v[finite])), float(np.min(v[finite]))}:
        if extreme == 0.0 or not _at_full_scale(extreme):
            continue
        at = finite & (v == extreme)
        edges = np.flatnonzero(np.diff(np.r_[0, at.astype(np.int8), 0]))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            if stop - start >= min_stretch:
                out[start:stop] = True
    return out


def depends_on(operator: np.ndarray, censored: np.ndarray) -> np.ndarray:
    """Rows of a linear filter (``y = operator @ x``) that use a censored sample of
    ``x``: the derived samples the censoring reaches."""
    if not censored.any():
        return np.zeros(operator.shape[0], dtype=bool)
    return np.any(operator[:, censored] != 0.0, axis=1)
