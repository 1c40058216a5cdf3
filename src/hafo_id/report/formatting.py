"""How the reports print numbers, units and rich text.

Every number in a report is formatted once, here: :func:`fmt` (3 significant digits;
scientific outside [1e-3, 1e3)), :func:`fmt_int` for counts and set-points, and
:func:`unit_text` for the contract's unit strings.  Rich text is a list of strings and
cells (``{"b"}``, ``{"em"}``, ``{"code"}``, number cells ``{"num", "pm", "unit"}``)
that the Typst template typesets and :func:`plain_text` flattens.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from typing import Any

_UNIT_MAP = [
    (re.compile(r"\bohm\b"), "Ω"),
    (re.compile(r"\bdegC\b"), "°C"),
]


_SUPERS = str.maketrans("0123456789-.", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻·")


def fmt(x: Any, sig: int = 3) -> str | None:
    """A number as the reports print it: ``sig`` significant digits, fixed-point for
    1e-3 <= |x| < 1e3, else scientific as ``"1.39e-7"`` (no '+', no leading zeros);
    ``None`` for a missing or non-finite value (printed as an em dash)."""
    if x is None or isinstance(x, bool):
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(v):
        return None
    if v == 0:
        return "0"
    mant, exp_s = f"{v:.{sig - 1}e}".split("e")  # correctly rounded decimal mantissa
    exp = int(exp_s)
    if -3 <= exp < 3:
        return f"{v:.{max(sig - 1 - exp, 0)}f}"
    return f"{mant}e{exp}"


def fmt_int(x: Any) -> str | None:
    """An integer count or a commanded set-point (rpm, lbf) as written, no rounding."""
    if x is None:
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    if not math.isfinite(v):
        return None
    return str(int(v)) if v == int(v) else fmt(v)


def fmt_text(s: str | None) -> str:
    """What a :func:`fmt` string reads as in the PDF's text layer (true minus sign,
    ``x 10`` and the exponent digits): for tests that look numbers up in the PDF.
    Compare with whitespace removed."""
    if s is None:
        return "—"
    s = s.replace("-", "−")
    if "e" in s:
        m, e = s.split("e")
        return f"{m}×10{e}"
    return s


def unit_text(u: str | None) -> str:
    """A contract unit string (``"m3/s"``, ``"N m/A"``, ``"ohm"``) typeset in Unicode:
    ``m³/s``, ``N·m/A``, ``Ω``; ``"1"`` (dimensionless) becomes empty."""
    if u is None or u in ("", "1", "-"):
        return ""
    out = str(u)
    for pat, rep in _UNIT_MAP:
        out = pat.sub(rep, out)
    out = re.sub(r"(?<=[A-Za-zΩ])\^?(-?\d+(?:\.\d+)?)", lambda m: m.group(1).translate(_SUPERS),
                 out)
    out = re.sub(r"(?<=\S) (?=\S)", "·", out)
    return out


def _n(x: Any, unit: str | None = None, pm: Any = None) -> dict:
    cell: dict[str, Any] = {"num": fmt(x)}
    if pm is not None:
        cell["pm"] = fmt(pm)
    if unit:
        cell["unit"] = unit_text(unit)
    return cell


def _code(s: str) -> dict:
    return {"code": str(s)}


def _float(s: Any) -> float | None:
    try:
        v = float(s)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _sentence(s: Any) -> str:
    s = str(s).strip()
    return s if not s or s[-1] in ".!?" else s + "."


def _pct(x: Any) -> float | None:
    v = _float(x)
    return None if v is None else 100.0 * v


#: a relative difference below this is rounding in the stored numbers, printed as 0
DIFFERENCE_NOISE = 1e-9


def _difference_pct(rel: Any) -> float | None:
    """A relative difference in percent; 0 when it is floating-point noise (|rel| < 1e-9:
    two stored values that are the same number up to their last bits)."""
    v = _float(rel)
    if v is None:
        return None
    return 0.0 if abs(v) < DIFFERENCE_NOISE else 100.0 * v


#: SI unit symbols a column name may end in (``<quantity>_<unit>``, ``velocity_m_s``:
#: the first symbol over the rest, ``m/s``); ``Nm`` is the contract's N m.
_SI_SYMBOLS = {"m", "m2", "m3", "s", "s2", "rad", "kg", "N", "Nm", "Pa", "V", "A", "W", "Hz", "J",
               "K", "degC", "ohm", "rev", "percent"}


def _column_unit(col: str) -> str:
    """The SI unit of a column ``<quantity>_<unit>`` as a contract unit string
    (``velocity_m_s`` -> ``m/s``, ``flow_m3_s`` -> ``m3/s``, ``torque_Nm`` -> ``N m``):
    the longest run of unit symbols at the end of the name, the first over the rest."""
    tokens = col.split("_")
    k = len(tokens)
    while k > 1 and tokens[k - 1] in _SI_SYMBOLS:
        k -= 1
    units = [{"Nm": "N m", "percent": "%"}.get(t, t) for t in tokens[k:]]
    if not units:
        return ""
    return units[0] + "".join(f"/{u}" for u in units[1:])


def plain_text(segments: Iterable[Any]) -> str:
    """Rich text as the reports' data files hold it (strings, ``{"b"}``, ``{"em"}``,
    ``{"code"}`` and number cells) as one plain string."""
    out = []
    for s in segments:
        if isinstance(s, str):
            out.append(s)
        elif isinstance(s, dict):
            for key in ("b", "em", "code"):
                if key in s:
                    out.append(str(s[key]))
                    break
            else:
                cell = s.get("num") or "—"
                if s.get("pm"):
                    cell += f" ± {s['pm']}"
                if s.get("unit"):
                    cell += f" {s['unit']}"
                out.append(cell)
        elif s is not None:
            out.append(str(s))
    return "".join(out)
