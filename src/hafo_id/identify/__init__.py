"""identify layer: parameters of components and circuit from test records.

``identify_motor`` and ``identify_pump`` take ingested ``Dataset`` objects and return
``(document, points)``: the JSON document of ``identified/<stage>.json`` and the
per-plateau table.  A dataset that cannot support a stage raises
``IdentificationError``.
"""


class IdentificationError(ValueError):
    """A dataset cannot support an identification stage (says what is missing)."""


class NonPhysicalEstimate(IdentificationError):
    """An estimate outside its physical range by more than noise explains."""


__all__ = ["IdentificationError", "NonPhysicalEstimate", "DEFAULT_GAIN_ACCURACY", "physical_entry", "gain_source", "offset_source", "correlations", "fit_entry", "fit_flags", "param_entry", "systematic_covariance"]


def _num(x):
    """A JSON-safe float or None (NaN/inf/None -> None)."""
    import math

    if x is None:
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def param_entry(value, stderr, unit: str, **extra) -> dict:
    """``{"value", "stderr", "unit"}`` with ``stderr`` None where not estimated."""
    out = {"value": _num(value), "stderr": _num(stderr), "unit": unit}
    out.update(extra)
    return out


#: accuracy of an instrument's gain (bound of its calibration error, fraction of the
#: reading) where no better number is known: +-0.5 %, the documented default
#: (docs/identification-components.md, "Estimates outside their physical range").
DEFAULT_GAIN_ACCURACY = 0.005


def physical_entry(entry: dict, spec, *, name: str, stage: str, dataset: str,
                   allowance: float = 0.0, allowance_note: str = "", check: str = "",
                   flags: list[str] | None = None) -> dict:
    """Judge a stage's parameter entry against its physical range, in place.

    ``spec`` is a :class:`~hafo_id.parameters.spec.ParameterSpec` or the name of one
    (the lift model's vocabulary of physical ranges).  Inside the range nothing
    changes.  Outside it by no more than ``max(3 stderr, allowance)`` (``allowance``:
    how far the instruments' calibration accuracy can move the estimate, in its unit;
    ``allowance_note`` says which instruments) the entry keeps the estimate as
    ``raw_value``, its ``value`` becomes the bound (what downstream models use),
    ``clipped`` is true and the flag goes into the entry's ``flags`` and ``flags``
    (the document's list, as for a parameter on its bound).  Farther out, the
    estimate is one no noise explains: ``NonPhysicalEstimate`` (an
    ``IdentificationError``) naming the stage, the
    dataset, the value with its uncertainty, and ``check`` (what to look at).
    """
    from hafo_id.parameters.spec import clip_message, clip_to_range, outside_message

    value, stderr = entry.get("value"), entry.get("stderr")
    if value is None:
        return entry
    c = clip_to_range(spec, value, stderr, allowance)
    if not c.explained:
        msg = f"{stage} stage, dataset {dataset}: " + outside_message(name, spec, c, stderr, allowance_note)
        raise NonPhysicalEstimate(msg + (f"; check {check}" if check else ""))
    if c.clipped:
        msg = clip_message(name, spec, c, stderr, allowance_note)
        entry.update(value=c.value, raw_value=c.raw_value, clipped=True, noise_tolerance=c.tolerance)
        entry.setdefault("flags", []).append(msg)
        if flags is not None:
            flags.append(msg)
    return entry


def fit_entry(result, method: str) -> dict:
    """The results contract's ``fit`` block from an lmfit ``MinimizerResult``."""
    return {
        "method": method,
        "success": bool(result.success),
        "nfev": int(result.nfev),
        "chisqr": _num(result.chisqr),
        "redchi": _num(result.redchi),
        "aic": _num(result.aic),
        "bic": _num(result.bic),
        "ndata": int(result.ndata),
        "nvarys": int(result.nvarys),
        "message": str(result.message),
    }


def fit_flags(result, rel: float = 1e-6) -> list[str]:
    """Flags for a fit that did not converge, a parameter on its bound, or
    uncertainties that could not be estimated."""
    import math

    flags: list[str] = []
    if not result.success:
        flags.append(f"fit did not converge: {result.message}")
    if not getattr(result, "errorbars", False):
        flags.append("covariance not available: standard errors could not be estimated")
    for name, p in result.params.items():
        if not p.vary:
            continue
        span = max(abs(p.value), 1e-12)
        # a bound of 0 has no relative scale: within 1 % of the standard error is on it too
        se = p.stderr if p.stderr is not None and math.isfinite(p.stderr) else 0.0
        for bound, label in ((p.min, "lower"), (p.max, "upper")):
            tol = max(rel * max(span, abs(bound)), 0.01 * se) if bound is not None else 0.0
            if bound is not None and math.isfinite(bound) and abs(p.value - bound) <= tol:
                flags.append(f"parameter {name} on its {label} bound ({bound})")
    return flags


def correlations(result, threshold: float = 0.0) -> dict:
    """Pairwise correlations of the varied parameters (upper triangle)."""
    out: dict = {}
    names = [n for n, p in result.params.items() if p.vary]
    for i, a in enumerate(names):
        cor = result.params[a].correl or {}
        for b in names[i + 1 :]:
            if b in cor and abs(cor[b]) >= threshold:
                out[f"{a}:{b}"] = _num(cor[b])
    return out


def systematic_covariance(resid, theta, data, sources: dict):
    """Covariance of the parameter estimates due to systematic (calibration) errors.

    ``resid(theta, data)`` is the weighted residual vector of the fit; ``sources``
    maps a name to ``(apply, sigma)`` where ``apply(data, sigma)`` returns the data
    with that systematic error added (a gain or zero offset of one channel, for one
    run or the whole dataset).  Linear propagation through the least-squares
    solution: ``d_theta_j = -pinv(J) (r(theta, apply_j(data)) - r(theta, data))``,
    ``cov = sum_j d_theta_j d_theta_j^T``.  Each source is shared by many plateaus,
    so it is correlated across points, which per-point weights cannot express.
    """
    import numpy as np

    theta = np.asarray(theta, dtype=float)
    r0 = resid(theta, data)
    J = np.empty((len(r0), len(theta)))
    for j in range(len(theta)):
        h = 1e-6 * max(abs(theta[j]), 1e-9)
        tp, tm = theta.copy(), theta.copy()
        tp[j] += h
        tm[j] -= h
        J[:, j] = (resid(tp, data) - resid(tm, data)) / (2 * h)
    # column-scaled pseudo-inverse: parameters differ by many orders of magnitude
    scale = np.linalg.norm(J, axis=0)
    scale[scale == 0] = 1.0
    pinv = np.linalg.pinv(J / scale) / scale[:, None]
    cov = np.zeros((len(theta), len(theta)))
    for _name, (apply, sigma) in sorted(sources.items()):
        if not sigma:
            continue
        d = -pinv @ (resid(theta, apply(data, sigma)) - r0)
        cov += np.outer(d, d)
    return cov


def gain_source(col: str):
    """A calibration gain error on column ``col`` of the plateau arrays: ``x (1 + s)``."""
    return lambda d, s: d | {col: d[col] * (1.0 + s)}


def offset_source(col: str, run: str):
    """A zero offset on column ``col`` of one run (tared per run): ``x + s``."""
    return lambda d, s: d | {col: d[col] + s * (d["run"] == run)}
