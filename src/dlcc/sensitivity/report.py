"""The sensitivity report's assembly: elasticities, values and units, the ranked text table.

:func:`complete` turns a solver's sensitivities into the report (data sheets' keys,
elasticities, notes, values, units), :func:`result_fields` into a result's fields;
:func:`ranked` and :func:`table` are the ranked table of ``dlcc solve``.
"""

from __future__ import annotations

import math
from collections import OrderedDict

from dlcc.sensitivity.parameters import catalogue_form, parameters, sensitivity_unit


def complete(problem, model, payload, sensitivities, notes):
    """Elasticities, values and units for a solver's sensitivities.

    Parameters
    ----------
    problem, model
    payload : float
        m*, kg (the candidate payload when the verification failed).
    sensitivities : dict
        key -> dm*/dp (kg per unit) or None.
    notes : dict
        key -> reason for the None values (completed here).

    Returns
    -------
    dict
        ``sensitivities`` and ``elasticities`` (key -> float or None, in the
        order of :func:`dlcc.sensitivity.parameters.parameters`), ``notes`` (key -> reason),
        ``values`` (key -> value) and ``units`` (key -> unit of the value).
    """
    params = parameters(problem, model)
    sensitivities, notes = catalogue_form(problem, sensitivities, notes)
    ordered = OrderedDict()
    for key in list(params) + [k for k in sensitivities if k not in params]:
        if key in sensitivities:
            value = sensitivities[key]
            ordered[key] = None if value is None or not math.isfinite(value) else float(value)
    elasticities = OrderedDict()
    notes = dict(notes)
    for key, slope in ordered.items():
        value = params[key][0] if key in params else problem.get_value(key)
        if slope is None:
            elasticities[key] = None
            notes.setdefault(key, "not defined")
        elif not (payload > 0 and math.isfinite(payload)):
            elasticities[key] = None
            notes.setdefault(key, "elasticity (p / m*) dm*/dp: not defined for m* = 0")
        else:
            elasticities[key] = float(value) / payload * slope + 0.0
    return {
        "sensitivities": dict(ordered),
        "elasticities": dict(elasticities),
        "notes": {k: v for k, v in notes.items() if k in ordered},
        "values": {k: params[k][0] for k in ordered if k in params},
        "units": {k: params[k][1] for k in ordered if k in params},
    }


def undefined(problem, model, reason: str) -> tuple:
    """``(sensitivities, notes)``: every parameter None with the same reason."""
    keys = parameters(problem, model)
    return {k: None for k in keys}, {k: reason for k in keys}


def ranked(result, top: int | None = None) -> list:
    """Rows ``(key, value, unit, dm*/dp, elasticity, note)``, largest |elasticity| first.

    Undefined elasticities come last (with their reason); ``top`` keeps the
    first ``top`` rows.
    """
    sens = result.get("sensitivities") or {}
    elast = result.get("elasticities") or {}
    extra = result.get("extra") or result
    values = extra.get("parameter_values") or {}
    units = extra.get("parameter_units") or {}
    notes = extra.get("sensitivity_notes") or {}
    rows = [(key, values.get(key), units.get(key, ""), sens.get(key), elast.get(key), notes.get(key)) for key in sens]
    rows.sort(key=lambda r: (r[4] is None, -abs(r[4]) if r[4] is not None else 0.0))
    return rows[:top] if top is not None else rows


def table(result, top: int | None = 8) -> str:
    """The ranked sensitivity table of ``dlcc solve`` (``top=None``: every parameter).

    Columns: parameter (key path), value with unit, dm*/dp with unit
    (kg per unit of the parameter), elasticity ``(p / m*) dm*/dp``.
    """
    rows = ranked(result, top)
    if not rows:
        return "sensitivities: none"
    total = len(result.get("sensitivities") or {})
    head = (
        f"sensitivities ({'all ' + str(total) if top is None or top >= total else f'top {len(rows)} of {total}'}"
        ", largest |elasticity| first; elasticity = (p / m*) dm*/dp)"
    )

    def num(x):
        return "-" if x is None else f"{x:.4g}"

    cells = [("parameter", "value", "dm*/dp", "elasticity")]
    for key, value, unit, slope, elasticity, _note in rows:
        slope_text = "null" if slope is None else f"{slope:.4g} {sensitivity_unit(unit)}"
        elast_text = "null" if elasticity is None else f"{elasticity:+.4f}"
        cells.append((key, f"{num(value)} {unit}".strip(), slope_text, elast_text))
    widths = [max(len(c[k]) for c in cells) for k in range(4)]
    lines = [head]
    for c in cells:
        lines.append("  " + "  ".join(text.ljust(w) for text, w in zip(c, widths)).rstrip())
    reasons = sorted({note for *_, note in rows if note})
    lines += [f"  null: {reason}" for reason in reasons]
    return "\n".join(lines)


def result_fields(report=None) -> tuple:
    """``(sensitivities, elasticities, extra)`` of a result from a :func:`complete` report
    (empty without one); ``extra`` holds ``sensitivity_notes``, ``parameter_values``
    and ``parameter_units``."""
    if report is None:
        return {}, {}, {"sensitivity_notes": {}, "parameter_values": {}, "parameter_units": {}}
    return (
        report["sensitivities"],
        report["elasticities"],
        {
            "sensitivity_notes": report["notes"],
            "parameter_values": report["values"],
            "parameter_units": report["units"],
        },
    )
