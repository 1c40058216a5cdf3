"""identify layer: parameters of components and circuit from test records.

``identify_motor`` and ``identify_pump`` take ingested ``Dataset`` objects and return
``(document, points)``: the JSON document of ``identified/<stage>.json`` and the
per-plateau table.  A dataset that cannot support a stage raises
``IdentificationError``.

Every stage, and the transient fit of the diagnosis, writes its fit in one dialect
(docs/outputs.md, "The fit block and parameter entries"), through the helpers here:
:func:`fit_block` (the ``fit`` block: ``n_data``, ``n_varys``, ``correlations`` keyed
by :func:`correlation_key`, ``on_bound``), :func:`param_entry` (``value``, ``stderr``,
``unit``, ``interval95``), :func:`bound_flag` (the flag's one wording) and
:func:`lmfit_name` (model key -> lmfit parameter name).
"""


class IdentificationError(ValueError):
    """A dataset cannot support an identification stage (says what is missing)."""


class NonPhysicalEstimate(IdentificationError):
    """An estimate outside its physical range by more than noise explains."""


__all__ = [
    "DEFAULT_GAIN_ACCURACY",
    "IdentificationError",
    "NonPhysicalEstimate",
    "bound_flag",
    "calibration_sources",
    "correlation_key",
    "correlations",
    "delta_method_entry",
    "fit_block",
    "fit_entry",
    "fit_flags",
    "fit_systematic_covariance",
    "gain_source",
    "lmfit_name",
    "offset_source",
    "on_bound",
    "param_entry",
    "physical_entry",
    "reweighted_fit",
    "split_correlation_key",
    "systematic_covariance",
]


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


def _int(x):
    """A JSON-safe int or None (a stage that counts nothing, e.g. no evaluations)."""
    return None if x is None else int(x)


def param_entry(value, stderr, unit: str, *, interval95=None, **extra) -> dict:
    """A parameter entry of the results contract: ``{"value", "stderr", "unit"}``.

    ``stderr`` is ``None`` where it was not estimated (never a made-up number);
    ``interval95`` (``(low, high)``, one side ``None`` on a bound) is written where the
    stage knows one; ``extra`` keys follow (``fixed``, ``method``, ...).

    >>> param_entry(0.7, float("nan"), "1", fixed="datasheet")
    {'value': 0.7, 'stderr': None, 'unit': '1', 'fixed': 'datasheet'}
    """
    out = {"value": _num(value), "stderr": _num(stderr), "unit": unit}
    if interval95 is not None:
        out["interval95"] = [_num(interval95[0]), _num(interval95[1])]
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

    ``spec`` is a :class:`~hafo_id.parameters.vocabulary.Parameter` or the name of one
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
        msg = f"{stage} stage, dataset {dataset}: " + outside_message(name, spec, c, stderr,
                                                                      allowance_note)
        raise NonPhysicalEstimate(msg + (f"; check {check}" if check else ""))
    if c.clipped:
        msg = clip_message(name, spec, c, stderr, allowance_note)
        entry.update(value=c.value, raw_value=c.raw_value, clipped=True,
                     noise_tolerance=c.tolerance)
        entry.setdefault("flags", []).append(msg)
        if flags is not None:
            flags.append(msg)
    return entry


# ------------------------------------------------------------------ the fit dialect
# Every stage writes its fit in one dialect (docs/outputs.md, "The fit block"): the
# ``fit`` block from :func:`fit_block`, parameter entries from :func:`param_entry`,
# correlation keys from :func:`correlation_key`, a parameter on its bound in
# ``fit["on_bound"]`` and as the flag :func:`bound_flag` words.

#: separator of the two parameter names in a correlation key (``"a~b"``); the
#: diagnosis's ``signature_detail`` pairs its keys the same way
CORRELATION_SEP = "~"


def lmfit_name(key: str) -> str:
    """The lmfit parameter name of a model key (lmfit names are Python identifiers).

    The one mapping of the package: the dot between an effect and its parameter
    becomes a double underscore.

    Examples
    --------
    >>> lmfit_name("seal_friction.F_coulomb_N")
    'seal_friction__F_coulomb_N'
    >>> lmfit_name("fluid_bulk_modulus_Pa")
    'fluid_bulk_modulus_Pa'
    """
    if "__" in key:
        raise ValueError(f"parameter key {key!r} contains '__', which lmfit_name reserves for '.'")
    return key.replace(".", "__")


def correlation_key(a: str, b: str) -> str:
    """The key of the correlation between parameters ``a`` and ``b`` (``"a~b"``)."""
    return f"{a}{CORRELATION_SEP}{b}"


def split_correlation_key(key: str) -> tuple[str, str]:
    """The two parameter names of a :func:`correlation_key`.

    >>> split_correlation_key("seal_friction.F_coulomb_N~fluid_bulk_modulus_Pa")
    ('seal_friction.F_coulomb_N', 'fluid_bulk_modulus_Pa')
    """
    a, sep, b = key.partition(CORRELATION_SEP)
    if not sep or not a or not b:
        raise ValueError(f"{key!r} is not a correlation key 'a{CORRELATION_SEP}b'")
    return a, b


def bound_flag(name: str, side: str, bound: float, unit: str = "") -> str:
    """The flag of a parameter that ended on its ``side`` ("lower"/"upper") bound.

    >>> bound_flag("controller_ki_V_rad", "lower", 0.02, "V/rad")
    'controller_ki_V_rad on its lower bound (0.02 V/rad)'
    """
    if side not in ("lower", "upper"):
        raise ValueError(f"bound side must be 'lower' or 'upper', got {side!r}")
    return f"{name} on its {side} bound ({float(bound):.4g}{' ' + unit if unit else ''})"


def fit_block(method: str, *, success: bool, nfev: int, chisqr, redchi, aic, bic, n_data: int,
              n_varys: int, message: str, correlations: dict | None = None,
              on_bound: dict[str, str] | None = None, **extra) -> dict:
    """The results contract's ``fit`` block, the same for every stage.

    Parameters
    ----------
    method : str
        What was minimised and how (optimizer, weighting, covariance).
    success, nfev, chisqr, redchi, aic, bic
        The contract's required keys (docs/outputs.md); non-finite numbers become
        ``None``, as does ``nfev`` of a stage that does not iterate.
    n_data : int
        Number of data residuals the fit used (penalty rows of priors excluded).
    n_varys : int
        Number of varied parameters.
    message : str
        The optimizer's closing message.
    correlations : dict, optional
        ``{correlation_key(a, b): r}`` of the varied parameters.
    on_bound : dict, optional
        ``{name: "lower" | "upper"}``: the parameters that ended on a bound.
    **extra
        Stage-specific statistics (``n_eff``, ``tau_int``, ``elapsed_s``, ...).

    Returns
    -------
    dict
        JSON-safe ``fit`` block.
    """
    out = {"method": method, "success": bool(success), "nfev": _int(nfev), "chisqr": _num(chisqr),
           "redchi": _num(redchi), "aic": _num(aic), "bic": _num(bic), "n_data": _int(n_data),
           "n_varys": _int(n_varys), "message": str(message),
           "correlations": {k: _num(v) for k, v in (correlations or {}).items()},
           "on_bound": dict(on_bound or {})}
    out.update(extra)
    return out


def fit_entry(result, method: str) -> dict:
    """The ``fit`` block (:func:`fit_block`) of an lmfit ``MinimizerResult``."""
    return fit_block(method, success=result.success, nfev=result.nfev, chisqr=result.chisqr,
                     redchi=result.redchi, aic=result.aic, bic=result.bic, n_data=result.ndata,
                     n_varys=result.nvarys, message=result.message,
                     correlations=correlations(result), on_bound=on_bound(result))


def on_bound(result, rel: float = 1e-6) -> dict[str, str]:
    """``{name: "lower" | "upper"}`` of the varied lmfit parameters that ended on a bound.

    On it means within ``rel`` of the bound's scale, or within 1 % of the standard
    error (a bound of 0 has no relative scale)."""
    import math

    out: dict[str, str] = {}
    for name, p in result.params.items():
        if not p.vary:
            continue
        span = max(abs(p.value), 1e-12)
        se = p.stderr if p.stderr is not None and math.isfinite(p.stderr) else 0.0
        for bound, side in ((p.min, "lower"), (p.max, "upper")):
            if bound is None or not math.isfinite(bound):
                continue
            if abs(p.value - bound) <= max(rel * max(span, abs(bound)), 0.01 * se):
                out[name] = side
    return out


def fit_flags(result, rel: float = 1e-6) -> list[str]:
    """Flags for a fit that did not converge, a parameter on its bound
    (:func:`bound_flag`), or uncertainties that could not be estimated."""
    flags: list[str] = []
    if not result.success:
        flags.append(f"fit did not converge: {result.message}")
    if not getattr(result, "errorbars", False):
        flags.append("covariance not available: standard errors could not be estimated")
    for name, side in on_bound(result, rel).items():
        p = result.params[name]
        flags.append(bound_flag(name, side, p.min if side == "lower" else p.max))
    return flags


def correlations(result, threshold: float = 0.0) -> dict:
    """Pairwise correlations of the varied parameters (upper triangle), keyed by
    :func:`correlation_key`."""
    out: dict = {}
    names = [n for n, p in result.params.items() if p.vary]
    for i, a in enumerate(names):
        cor = result.params[a].correl or {}
        for b in names[i + 1 :]:
            if b in cor and abs(cor[b]) >= threshold:
                out[correlation_key(a, b)] = _num(cor[b])
    return out


def delta_method_entry(fun, values: dict[str, float], names: list[str], cov, unit: str,
                       min_step: float, **extra) -> dict:
    """Parameter entry of a quantity derived from fitted parameters, with its standard
    error by the delta method: ``se = sqrt(g^T C g)``, ``g`` the forward-difference
    gradient of ``fun(values)`` over ``names`` (step ``max(1e-6 |x|, min_step)``).

    ``cov`` is the covariance of ``names`` (``None``: stderr not estimated)."""
    import math

    import numpy as np

    val = float(fun(values))
    if cov is None:
        return param_entry(val, None, unit, **extra)
    g = []
    for n in names:
        h = max(abs(values[n]) * 1e-6, min_step)
        q = dict(values)
        q[n] += h
        g.append((float(fun(q)) - val) / h)
    g = np.asarray(g)
    return param_entry(val, math.sqrt(max(float(g @ cov @ g), 0.0)), unit, **extra)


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


def reweighted_fit(params, sigmas, minimize, passes: int = 2):
    """Least squares with effective-variance weights re-estimated at the fit.

    ``sigmas(values)`` gives the residuals' standard deviations at parameter values
    ``values`` (errors in both variables propagated through the model's slope);
    ``minimize(start, sig)`` fits from the lmfit ``Parameters`` ``start`` with those
    weights.  The first pass weighs at the starting values, each further pass at the
    previous fit.  Returns ``(result, sig)``: the last fit and the weights it used.
    """
    result, sig = None, None
    for _ in range(passes):
        start = result.params if result is not None else params
        sig = sigmas(start.valuesdict())
        result = minimize(start, sig)
    return result, sig


def fit_systematic_covariance(result, residual, data, sources: dict):
    """:func:`systematic_covariance` of an lmfit fit's varied parameters
    (``result.var_names``), the others held at their fitted values;
    ``residual(values, data)`` is the fit's weighted residual at a dict of values."""
    import numpy as np

    names = list(result.var_names)
    fixed = result.params.valuesdict()

    def resid(theta, d):
        return residual(dict(fixed) | dict(zip(names, theta, strict=True)), d)

    base = np.array([result.params[n].value for n in names])
    return systematic_covariance(resid, base, data, sources)


def gain_source(col: str):
    """A calibration gain error on column ``col`` of the plateau arrays: ``x (1 + s)``."""
    return lambda d, s: d | {col: d[col] * (1.0 + s)}


def offset_source(col: str, run: str):
    """A zero offset on column ``col`` of one run (tared per run): ``x + s``."""
    return lambda d, s: d | {col: d[col] + s * (d["run"] == run)}


def calibration_sources(a: dict, cal: dict[str, float], gains: dict[str, str],
                        offsets: dict[str, tuple[str, str]]) -> dict:
    """The systematic sources of :func:`systematic_covariance` for plateau arrays ``a``.

    ``gains`` maps a source name to the column its gain error scales (sigma
    ``cal[name]``, a fraction of the reading); ``offsets`` maps a source name to
    ``(column, calibration key)``: a zero offset of that column, one source per run
    (``"<name>:<run>"``, tared per run), sigma ``cal[key]`` in the column's unit.
    A calibration entry that is missing counts as 0 (the source is then skipped).
    """
    src = {name: (gain_source(col), cal.get(name, 0.0)) for name, col in gains.items()}
    for run in sorted(set(a["run"])):
        for name, (col, key) in offsets.items():
            src[f"{name}:{run}"] = (offset_source(col, run), cal.get(key, 0.0))
    return src

