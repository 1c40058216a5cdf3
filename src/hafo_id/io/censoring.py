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

The piston on its end stop
--------------------------
A lift that outlasts the stroke ends with the piston on its end stop: the pump goes
on delivering into a chamber that can no longer grow, and the rod pressure jumps
from the load's plateau to whatever stalls the drive or opens a relief (tens of
bar within a few milliseconds).  When that happens is the integral of the whole
lift's flow, so a 1 % flow error moves it by 1 % of the lift's duration; an
output-error fit then pays for tens of bar over that offset, far more than for
the whole lift, and the diagnosis "explains" the timing with whatever effect
shifts the flow a little.  What the stop does is the contact and the drive's stall,
not what a lift test identifies.  :func:`end_stop_onset_s` finds the instant in the
record; every output is censored from ``END_STOP_MARGIN_S`` before it to the end
of the run (the derived velocity from where its window reaches that span).  A model
with a few per cent more flow reaches the stop earlier than the plant, even when the
plant's piston gets there only in the record's last samples or just after:
:func:`stroke_end_s` extrapolates the recorded position to the stroke's end and the
censoring starts at the earlier of the two instants.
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


#: the rod pressure must rise this far above its plateau (relative to the plateau's
#: rise above the pressure at rest) to be a piston on its end stop ...
END_STOP_RISE_REL = 0.25
#: ... and at least this far [Pa] ...
END_STOP_RISE_MIN_PA = 2.0e5
#: ... and at least this many white-noise deviations
END_STOP_RISE_NOISE = 10.0
#: the start transient after the command, not part of the plateau [s]
END_STOP_SETTLE_S = 0.3
#: the samples censored before the onset [s]: the approach to the stop (a model's
#: piston that reaches it a little earlier, a soft end-stop seat)
END_STOP_MARGIN_S = 0.15


def end_stop_onset_s(t_s: np.ndarray, pressure_Pa: np.ndarray, command_start_s: float) -> float | None:
    """The instant the piston of a lift reaches its end stop, from the rod pressure;
    ``None`` when the record shows no such event.

    The plateau is the median rod pressure from ``END_STOP_SETTLE_S`` after the
    command to the end of the record.  The onset is the first instant from which
    the pressure stays above the plateau by more than the largest of
    ``END_STOP_RISE_REL`` times the plateau's rise above rest (the median before
    the command), ``END_STOP_RISE_MIN_PA`` and ``END_STOP_RISE_NOISE`` white-noise
    deviations, to the end of the record, for at least 3 samples.  The start
    transient's overshoot decays back to the plateau, and drift of a few per cent
    stays below the bar; a stop reached before half of the post-command record has
    passed moves the median to the stop's level and is not detected.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 3.0, 0.01)
    >>> p = np.where(t < 0.5, 0.0, 12e5) + np.where(t >= 2.9, 30e5, 0.0)
    >>> round(end_stop_onset_s(t, p, 0.5), 2)
    2.9
    >>> end_stop_onset_s(t, np.where(t < 0.5, 0.0, 12e5), 0.5) is None
    True
    """
    t = np.asarray(t_s, dtype=float)
    p = np.asarray(pressure_Pa, dtype=float)
    ok = np.isfinite(p)
    rest, after = ok & (t < command_start_s), ok & (t >= command_start_s + END_STOP_SETTLE_S)
    if after.sum() < 20:
        return None
    pa, ta = p[after], t[after]
    plateau = float(np.median(pa))
    p_rest = float(np.median(p[rest])) if rest.any() else float(np.min(pa))
    d2 = np.diff(pa, 2)
    noise = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / np.sqrt(6.0) if d2.size else 0.0
    bar = plateau + max(END_STOP_RISE_REL * abs(plateau - p_rest), END_STOP_RISE_MIN_PA,
                        END_STOP_RISE_NOISE * noise)
    stays = np.minimum.accumulate(pa[::-1])[::-1] > bar
    if not stays.any():
        return None
    k = int(np.argmax(stays))
    return float(ta[k]) if pa.size - k >= 3 else None


#: a model whose flow is this much higher than the plant's reaches the end stop this
#: fraction of the lift's duration earlier (``stroke_end_s``): the baseline's pump and
#: leakage models are known to a few per cent, and the effects the diagnosis weighs
#: move the flow by a few per cent more
STROKE_FLOW_UNCERTAINTY_REL = 0.05
#: the plateau velocity is the slope of the last this-long stretch of valid position
STROKE_SLOPE_WINDOW_S = 0.5


def stroke_end_s(t_s: np.ndarray, position_m: np.ndarray, valid: np.ndarray, stroke_m: float,
                 command_start_s: float) -> float | None:
    """The earliest instant at which a model of the lift may put its piston on the end
    stop, from the recorded position: ``None`` when the lift does not get there within
    the record.

    The pressure shows the stop only once the plant's piston is on it
    (``end_stop_onset_s``, which needs three samples); a model with a few per cent
    more flow gets there earlier, and its tens of bar then face the plant's plateau
    in the record's last samples (plant mc-029: the stop in the last sample of a
    2000 rpm lift, the model's 0.02 s earlier; those samples held most of the held-out
    objective of every fold with that run).  The position of a long lift is often on
    the DAQ rail long before (``rail_mask``), so the stop is extrapolated: from the
    last valid position sample at the slope of the last ``STROKE_SLOPE_WINDOW_S`` of
    valid samples, to the stroke's end, counting the travel from the position at
    rest (a piston that starts mid-stroke gets there later, never earlier).  The
    instant returned is ``STROKE_FLOW_UNCERTAINTY_REL`` of the lift's duration before
    that.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0.0, 3.0, 0.01)
    >>> x = np.clip(0.1 * (t - 0.5), 0.0, None)        # 100 mm/s from 0.5 s
    >>> valid = x < 0.1                                   # the potentiometer rails at 100 mm
    >>> round(stroke_end_s(t, x, valid, 0.2032, 0.5), 3)  # at the stroke end at 2.532 s
    2.43
    >>> stroke_end_s(t, x, valid, 0.5, 0.5) is None        # a longer stroke: not reached
    True
    """
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(position_m, dtype=float)
    ok = np.asarray(valid, dtype=bool) & np.isfinite(x)
    rest = ok & (t < command_start_s)
    moving = ok & (t >= command_start_s + END_STOP_SETTLE_S)
    if not (stroke_m > 0) or moving.sum() < 20:
        return None
    t_last = float(t[moving][-1])
    window = moving & (t >= t_last - STROKE_SLOPE_WINDOW_S)
    if window.sum() < 10:
        return None
    v = float(np.polyfit(t[window], x[window], 1)[0])
    if not v > 0:
        return None
    x_rest = float(np.median(x[rest])) if rest.any() else float(x[moving][0])
    travel_left = stroke_m - (float(x[moving][-1]) - x_rest)
    reach = t_last + max(travel_left, 0.0) / v
    earliest = reach - STROKE_FLOW_UNCERTAINTY_REL * (reach - command_start_s)
    return earliest if earliest - END_STOP_MARGIN_S <= float(t[-1]) else None


def after_end_stop(t_s: np.ndarray, onset_s: float | None) -> np.ndarray:
    """Samples censored by an end stop reached at ``onset_s`` (``END_STOP_MARGIN_S``
    before it on)."""
    t = np.asarray(t_s, dtype=float)
    if onset_s is None:
        return np.zeros(t.size, dtype=bool)
    return t >= onset_s - END_STOP_MARGIN_S


def depends_on(operator: np.ndarray, censored: np.ndarray) -> np.ndarray:
    """Rows of a linear filter (``y = operator @ x``) that use a censored sample of
    ``x``: the derived samples the censoring reaches."""
    if not censored.any():
        return np.zeros(operator.shape[0], dtype=bool)
    return np.any(operator[:, censored] != 0.0, axis=1)
