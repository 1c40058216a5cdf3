"""The report's "what to record next" from the diagnosis's computed identifiability and advice.

``diagnosis.json`` ``identifiability`` names the parameter combinations the records
leave loose (eigen-analysis of the final fit's penalised Fisher information) and
``advice`` the extra channel or run that would shrink each, by a factor computed from
the information matrix (``hafo_id.diagnose.identifiability``).  This builder puts them
in a lab's words, as paragraphs of the report's inline format (strings, ``{"b": ...}``,
``{"code": ...}``); every number comes from the document.
"""

from __future__ import annotations

from hafo_id.report.formatting import _float, _sentence, fmt

#: advice entries shown per loose combination (the document has them all)
MAX_PER_COMBINATION = 3


def _capital(s: str) -> str:
    return s[:1].upper() + s[1:]


def _advice_paragraph(a) -> list:
    if not isinstance(a, dict):
        return [_sentence(a)]
    words = a.get("words") or a.get("text") or a.get("advice") or a.get("record") or ""
    head, sep, rest = str(words).partition(": ")
    factor = _float(a.get("factor"))
    if a.get("factor") is not None and factor is not None and not words:
        return [_sentence(f"{a.get('record')}: shrinks {a.get('shrinks')} {fmt(factor)}-fold")]
    if sep:
        return [{"b": _capital(head)}, ": ", _sentence(rest)]
    return [_sentence(_capital(str(words)))]


def record_next_section(doc: dict) -> list[list]:
    """Paragraphs of "what to record next" from ``identifiability`` and ``advice``.

    Parameters
    ----------
    doc : dict
        A diagnosis document (``diagnosis.json``).

    Returns
    -------
    list of list
        One paragraph per loose combination, each followed by its advice (best first,
        at most ``MAX_PER_COMBINATION``); a note when the analysis failed; empty when
        the document has neither key (the report then says what it can from rivals
        and unused channels).
    """
    ident = doc.get("identifiability")
    advice = doc.get("advice")
    out: list[list] = []
    if doc.get("identifiability_error"):
        out.append(["The identifiability analysis did not run: ", _sentence(doc["identifiability_error"])])
    if ident is None and not advice:
        return out
    if isinstance(ident, list) and not ident:
        out.append(["The records leave no combination of the final model's parameters loose (every "
                    "combination is known to better than its threshold; diagnosis.json identifiability)."])
    items = advice if isinstance(advice, list) else ([advice] if advice else [])
    by_comb: dict[str, list] = {}
    loose_items = [x for x in items if isinstance(x, dict) and x.get("shrinks") is not None]
    for a in loose_items:
        by_comb.setdefault(str(a["shrinks"]), []).append(a)
    for c in ident or []:
        if not isinstance(c, dict):
            continue
        comb = str(c.get("combination", "?"))
        sd = _float(c.get("relative_sd"))
        words = c.get("words") or "the records leave this combination loose"
        para = [{"b": "Loose: "}, _capital(str(words)), " (", {"code": comb}]
        para += [f", relative sd {fmt(sd)})."] if sd is not None else [")."]
        out.append(para)
        mine = by_comb.pop(comb, [])
        computed = sorted((a for a in mine if _float(a.get("factor")) is not None),
                          key=lambda a: -(_float(a.get("factor")) or 0.0))
        for a in computed[:MAX_PER_COMBINATION]:
            out.append(_advice_paragraph(a))
        for a in mine:
            if _float(a.get("factor")) is None:
                out.append(_advice_paragraph(a))
    # advice on a combination the identifiability list does not name, and free-form advice
    for rest in by_comb.values():
        out += [_advice_paragraph(a) for a in rest]
    out += [_advice_paragraph(a) for a in items if not (isinstance(a, dict) and a.get("shrinks") is not None)]
    if any(isinstance(a, dict) and _float(a.get("factor")) is not None for a in items):
        out.append(["Computed from the final fit's information matrix: each factor is by how much the "
                    "standard deviation of the combination would shrink with the added channel or run, "
                    "assuming the model explains it as well, relative to its noise, as it explains the "
                    "rod pressure (diagnosis.json advice)."])
    return out
