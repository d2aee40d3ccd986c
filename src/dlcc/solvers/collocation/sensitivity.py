"""dm*/dp of a collocation NLP for the parameters baked into the model.

By the envelope theorem, at a KKT point of ``min f = -m / m_ref`` subject to
``g(w; p, model)`` and bounds on ``w``,

    dm*/dtheta = m_ref (lam_p . dp/dtheta  -  lam_g . dg/dtheta  +  bound terms)

(CasADi's signs: ``lam_p = -dL/dp``). The NLP parameters ``p`` (R_p, tau_s,
w_0, k, T, desired tool points, start and goal poses) already carry their
multipliers ``lam_p`` (theta_p too); for a constant of the model (rotor inertia, friction,
damping, link mass, tool point) the rows that hold it
(``transcription.model_rows``) are evaluated at the fixed optimal primal point
with the parameter moved (:func:`dlcc.sensitivity.variant`): a difference of
constraint residuals, not a re-solve. The rows are affine in the inertias,
frictions and dampings, so their forward difference is exact; the tool point
takes a central difference (it also moves the desired path, through ``p``).
A transcription with ``drive_slopes(model, w, p)`` gives the rows' derivatives
in the rotor inertias and frictions in closed form instead (no variant model);
one with ``models_rows(models, w, p)`` evaluates the rows of all moved models
at once.
The torque caps ``|u| <= u_max`` are variable bounds (and rows ``u / u_max``
between the points): their multipliers give ``dm*/du_max`` directly.

A transcription serves this module when it has ``layout`` (a
:class:`ParameterLayout`), ``parameters(model, problem, path, T, t)``,
``model_rows(model, w, p)``, ``m_ref``, and for torque caps either
``cap_sensitivity(sol, joint)`` or ``cap``, ``v_scale``, ``sizes``, ``nv``,
``between_layout``, ``interval_rows``, ``interval_equalities``,
``n_point_rows``; ``undefined_fields`` (field -> reason), when present,
names constants it cannot differentiate.
"""

from __future__ import annotations

import numpy as np

from dlcc.labels import RATING_FIELDS, rating_of_key
from dlcc.problem import ProblemError
from dlcc.sensitivity import field_of, invalid_variant, parameters, step_of, variant

NLP_PARAMETER_FIELDS = ("deflection", "orientation", "stall_torque", "no_load_speed", "stiffness", "duration")
CAP_ATTRIBUTES = (
    "cap",
    "v_scale",
    "sizes",
    "nv",
    "between_layout",
    "interval_rows",
    "interval_equalities",
    "n_point_rows",
)


def model_sensitivities(tr, sol, problem, model, path, duration, t_points, p0=None):
    """dm*/dp (kg per unit) of the model constants and torque caps; ``(values, notes)``.
    ``p0``: the NLP's parameter vector (``tr.parameters`` of the problem when None)."""
    values, notes = {}, {}
    params = parameters(problem, model, report=False)
    m_ref = tr.m_ref
    w = sol["x"]
    if p0 is None:
        p0 = tr.parameters(model, problem, path, duration, t_points)
    lam_g, lam_p = sol["lam_g"], sol["lam_p"]
    has_rows = hasattr(tr, "model_rows")
    base = tr.model_rows(model, w, p0) if has_rows else None
    slopes = tr.drive_slopes(model, w, p0) if hasattr(tr, "drive_slopes") else {}
    undefined_fields = getattr(tr, "undefined_fields", {})
    moved = []  # (key, step, central, moved models, their NLP parameters)
    for key, (value, _) in params.items():
        name = field_of(key)
        if name in NLP_PARAMETER_FIELDS:
            continue
        if name in undefined_fields:
            values[key], notes[key] = None, undefined_fields[name]
            continue
        kind = rating_of_key(key)
        if kind is not None:
            joint = model.drive_keys.index(key[: -len(RATING_FIELDS[kind]) - 1])
            values[key] = tr.rating_sensitivity(sol, kind, joint) if hasattr(tr, "rating_sensitivity") else None
            if values[key] is None:
                notes[key] = "this transcription does not expose its rating rows"
            continue
        if key == "trajectory.cycle_time" and hasattr(tr, "cycle_time_sensitivity"):
            values[key] = tr.cycle_time_sensitivity(sol, model, p0)
            continue
        if name == "torque_limit":
            joint = model.drive_keys.index(key.rsplit(".", 1)[0])
            if hasattr(tr, "cap_sensitivity"):
                values[key] = tr.cap_sensitivity(sol, joint)
            elif all(hasattr(tr, a) for a in CAP_ATTRIBUTES):
                values[key] = torque_limit_sensitivity(tr, sol, joint)
            else:
                values[key] = None
                notes[key] = "this transcription does not expose its torque-cap rows"
            continue
        if name in ("rotor_inertia", "friction") and slopes:
            index, d_rows = slopes[(name, model.drive_keys.index(key.rsplit(".", 1)[0]))]
            values[key] = float(-m_ref * np.dot(lam_g[index], d_rows))
            continue
        if not has_rows:
            values[key] = None
            notes[key] = "this transcription does not expose its model rows"
            continue
        h, central = step_of(key, value)
        points = (value + h, value - h) if central else (value + h,)
        models, p_nlp = [], []
        try:
            for point in points:
                other, other_model, other_path = variant(problem, key, point)
                models.append(other_model)
                p_nlp.append(
                    p0 if other_path is None else tr.parameters(other_model, other, other_path, duration, t_points)
                )
        except ProblemError as exc:
            values[key], notes[key] = None, invalid_variant(key, exc)
            continue
        values[key] = None  # in the report's order; the moved rows come below
        moved.append((key, h, central, models, p_nlp))
    # every moved model's rows in one evaluation where the transcription offers it
    models = [model for *_, variants, _ in moved for model in variants]
    if hasattr(tr, "models_rows"):
        all_rows = iter(tr.models_rows(models, w, p0))
    else:
        all_rows = iter([tr.model_rows(model, w, p0) for model in models])
    for key, h, central, variants, p_nlp in moved:
        rows = [next(all_rows)[1] for _ in variants]
        if central:
            d_rows = (rows[0] - rows[1]) / (2 * h)
            d_p = (p_nlp[0] - p_nlp[1]) / (2 * h)
        else:
            d_rows = (rows[0] - base[1]) / h
            d_p = (p_nlp[0] - p0) / h
        values[key] = float(m_ref * (np.dot(lam_p, d_p) - np.dot(lam_g[base[0]], d_rows)))
    return values, notes


def torque_limit_sensitivity(tr, sol, joint: int) -> float:
    """dm*/du_max of one joint's cap (kg per N m): the bounds ``|u| <= u_max`` on the
    (scaled) controls and the rows ``u / u_max`` between the points."""
    cap = float(tr.cap[joint])
    nx = tr.sizes[0]
    P = tr.mesh.P
    row = 1 + nx + joint
    lam_x = np.asarray(sol["lam_x"]).reshape(tr.nv, P, order="F")[row]
    total = np.sum(np.abs(lam_x)) / tr.v_scale[row]
    start = P * tr.n_point_rows
    for r, (_, kind, j) in enumerate(tr.between_layout):
        if kind != "torque-limit" or j != joint:
            continue
        index = start + np.arange(tr.mesh.N) * tr.interval_rows + tr.interval_equalities + r
        total += np.dot(sol["lam_g"][index], sol["g"][index]) / cap
    return float(tr.m_ref * total)
