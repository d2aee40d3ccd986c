"""Affine (pointwise and exact tracking) sensitivities from the binding point.

Where torque and motor speed are affine in the payload (the pointwise algorithm,
exact tracking), the payload limit is ``m* = N / D`` on its binding piece (an
envelope row or a drive rating's rule at a sample, or a cycle rule):
:func:`affine_binding` finds the binding pieces, :func:`affine_sensitivities`
differentiates ``N`` and ``D`` on problem variants with one parameter moved
(:func:`dlcc.sensitivity.variants.variant`), and :func:`agree` and
:func:`describe` state a kink where tied pieces disagree.
"""

from __future__ import annotations

import math

import numpy as np

from dlcc.labels import binding_text
from dlcc.model.drives import RATING_KINDS, rating_limits, sample_weights
from dlcc.model.envelope import CONSTRAINT_KINDS, envelope_rows
from dlcc.model.flat import motor_motion
from dlcc.problem import ProblemError
from dlcc.sensitivity.parameters import field_of, parameters
from dlcc.sensitivity.variants import invalid_variant, step_of, variant

TIE_TOLERANCE = 1e-6  # relative: two binding pieces closer than this are a kink
# these change only the envelope rows, not the motion
ENVELOPE_FIELDS = ("stall_torque", "no_load_speed", "torque_limit")


def envelope_pieces(model, u_n, u_1, w_n, w_1):
    """Every envelope row's payload limit ``m = N / D`` at every sample.

    With ``u(m) = u_n + m u_1`` and ``w(m) = w_n + m w_1`` (``u_1``, ``w_1``
    per kg), row ``a_u u + a_w w <= b`` holds up to ``m = N / D`` with
    ``N = b - a_u u_n - a_w w_n`` (N m) and ``D = a_u u_1 + a_w w_1`` (N m/kg).

    Returns
    -------
    numer, denom : numpy.ndarray (K, 4, n)
        ``N`` and ``D``; a row that does not tighten with the load
        (``D <= 1e-12 |b|``, as :func:`dlcc.model.flat.actuator_coefficients`)
        or does not exist has ``D = nan``.
    """
    a_u, a_w, b = model.envelope_rows
    numer = b - a_u * u_n[:, None, :] - a_w * w_n[:, None, :]
    denom = a_u * u_1[:, None, :] + a_w * w_1[:, None, :]
    denom = np.where((denom > 1e-12 * np.abs(b)) & ~np.isnan(b), denom, np.nan)
    return numer, denom


def _motion_per_kg(model, samples, inverse_model):
    motion = motor_motion(model, samples, (0.0, 1.0), inverse_model)
    u_n, w_n = motion["u"][0], motion["w"][0]
    return u_n, motion["u"][1] - u_n, w_n, motion["w"][1] - w_n


def affine_binding(model, path, times, inverse_model, extra=None, cycle_time=None, weights=None):
    """The binding pieces of an affine payload limit (pointwise actuator limit, exact tracking).

    With drive ratings (DESIGN section 12) their rules are pieces too
    (:func:`rating_pieces`): ``cycle_time`` (s, default the path's duration) and the
    quadrature ``weights`` of the samples (s, default
    :func:`dlcc.model.drives.sample_weights`) define the cycle means.

    Parameters
    ----------
    model : dlcc.model.Model
    path : the prescribed path
    times : numpy.ndarray (K,)
        Sample times, s.
    inverse_model : {"rigid", "elastic"}
    extra : numpy.ndarray (K,), optional
        Another limit per sample, kg (the pointwise accuracy limit
        ``c_p m_e``); ties with it are reported as kind ``"cube"``.

    Returns
    -------
    m : float
        The smallest limit, kg.
    pieces : list of dict
        The pieces within ``TIE_TOLERANCE`` of it, one per distinct
        constraint (a tie of the same row at neighbouring samples is one
        sampled minimum): ``sample``, ``row`` (index into
        ``CONSTRAINT_KINDS``, or None for ``extra``), ``joint``, ``kind``,
        ``time_s``.
    """
    samples = path.evaluate(times)
    u_n, u_1, w_n, w_1 = _motion_per_kg(model, samples, inverse_model)
    numer, denom = envelope_pieces(model, u_n, u_1, w_n, w_1)
    with np.errstate(invalid="ignore", divide="ignore"):
        limit = np.where(np.isnan(denom), np.inf, np.maximum(numer, 0.0) / denom)
    best = float(np.min(limit)) if limit.size else math.inf
    if extra is not None:
        best = min(best, float(np.min(extra)))
    rated = rating_pieces(model, path, times, inverse_model, cycle_time, weights) if model.ratings.any else []
    best = min([best] + [value for value, _ in rated])
    if not math.isfinite(best):
        return best, []
    tied = np.argwhere(limit <= best * (1 + TIE_TOLERANCE) + 1e-300)
    pieces = []
    for j, r, i in sorted(tied.tolist(), key=lambda c: limit[tuple(c)]):
        if any(p["row"] == r and p["joint"] == i and abs(p["sample"] - j) <= 1 for p in pieces):
            continue
        pieces.append(
            {"sample": int(j), "row": int(r), "joint": int(i), "kind": CONSTRAINT_KINDS[r], "time_s": float(times[j])}
        )
    if extra is not None:
        for j in np.flatnonzero(extra <= best * (1 + TIE_TOLERANCE) + 1e-300):
            if not any(p["row"] is None and abs(p["sample"] - j) <= 1 for p in pieces):
                pieces.append({"sample": int(j), "row": None, "joint": None, "kind": "cube", "time_s": float(times[j])})
    for value, piece in sorted(rated, key=lambda item: item[0]):
        if value > best * (1 + TIE_TOLERANCE) + 1e-300:
            continue
        if any(
            p["row"] == piece["row"]
            and p["joint"] == piece["joint"]
            and p.get("sign") == piece.get("sign")
            and (piece["sample"] is None or abs(p["sample"] - piece["sample"]) <= 1)
            for p in pieces
        ):
            continue
        pieces.append({**piece, "m": best})
    return best, pieces


def rating_pieces(model, path, times, inverse_model, cycle_time=None, weights=None) -> list:
    """The rating rules' payload limits as pieces: ``(limit kg, piece)`` per rule, joint (and
    sample and sign, for the instant rules).

    A piece has ``row`` = its rule (``"thermal"``, ``"gear-peak"``, ...), ``joint``,
    ``kind`` (the rule), ``sample`` and ``time_s`` (``None`` for the cycle rules) and
    ``sign`` (+1 or -1, which side of an instant rule), and the quadrature ``weights``
    (per second of the duration) and ``cycle_time`` (s) of the means.
    """
    samples = path.evaluate(times)
    duration = float(path.duration)
    cycle_time = duration if cycle_time is None else float(cycle_time)
    weights = sample_weights(times) if weights is None else np.asarray(weights, dtype=float)
    motion = motor_motion(model, samples, (0.0, 1.0), inverse_model)
    (c_i, kinds, joints, _), cycle = rating_limits(
        model, samples, weights, motion, (0.0, 1.0), path.evaluate(duration)[0], duration, cycle_time
    )
    common = {"weights": weights / duration, "cycle_time": cycle_time}  # weights per second of T
    out = []
    for j in np.flatnonzero(np.isfinite(c_i)):
        kind, joint = kinds[j], int(joints[j])
        values = (
            motion["w"]
            if kind == "gear-input-speed"
            else [model.map(model.inverse_dynamics, *samples[:3], m) for m in (0.0, 1.0)]
        )
        sign = 1.0 if values[1][j, joint] - values[0][j, joint] >= 0 else -1.0
        out.append(
            (
                float(c_i[j]),
                {
                    "sample": int(j),
                    "row": kind,
                    "joint": joint,
                    "kind": kind,
                    "time_s": float(times[j]),
                    "sign": sign,
                    **common,
                },
            )
        )
    for entry in cycle:
        if math.isfinite(entry["c"]):
            out.append(
                (
                    float(entry["c"]),
                    {
                        "sample": None,
                        "row": entry["kind"],
                        "joint": int(entry["joint"]),
                        "kind": entry["kind"],
                        "time_s": None,
                        **common,
                    },
                )
            )
    return out


def _rating_value(model, path, times, inverse_model, piece, cycle_time=None):
    """``(N, D)`` of a rating piece on a (perturbed) model and path: the rule's residual
    ``F(m)`` (``sign v - limit`` of an instant rule, the cycle mean minus the rating's
    square or cube) linearised at the piece's payload ``m``, ``N = F_m m - F`` and
    ``D = F_m`` (N m, N m/kg; for the cycle rules N^p m^p), so that ``dm/dp = (dN - m dD) / D
    = -(dF/dp) / F_m`` as for an envelope row."""
    kind, i = piece["kind"], piece["joint"]
    limit = float(model.ratings.limits(kind)[i])
    if piece["sample"] is not None:
        j = piece["sample"]
        local = path.evaluate(times[j : j + 1])
        if kind == "gear-input-speed":
            motion = motor_motion(model, local, (0.0, 1.0), inverse_model)
            v_n, v_1 = motion["w"][0][0, i], motion["w"][1][0, i] - motion["w"][0][0, i]
        else:
            tau = [model.map(model.inverse_dynamics, *local[:3], m) for m in (0.0, 1.0)]
            v_n, v_1 = tau[0][0, i], tau[1][0, i] - tau[0][0, i]
        return float(limit - piece["sign"] * v_n), float(piece["sign"] * v_1)
    m = float(piece["m"])
    cycle_time = float(piece["cycle_time"] if cycle_time is None else cycle_time)
    duration = float(path.duration)
    samples = path.evaluate(times)
    weights = np.asarray(piece["weights"]) * duration
    hold = [np.asarray(model.gravity_torque(path.evaluate(duration)[0], mass)).ravel()[i] for mass in (0.0, 1.0)]
    h0, h1 = hold[0], hold[1] - hold[0]
    dwell = cycle_time - duration
    if kind == "thermal":
        motion = motor_motion(model, samples, (0.0, 1.0), inverse_model)
        a, b = motion["u"][0][:, i], motion["u"][1][:, i] - motion["u"][0][:, i]
        value = a + m * b
        residual = (weights @ value**2 + dwell * (h0 + m * h1) ** 2) / cycle_time - limit**2
        slope = 2.0 * (weights @ (value * b) + dwell * (h0 + m * h1) * h1) / cycle_time
    else:
        tau = [model.map(model.inverse_dynamics, *samples[:3], mass) for mass in (0.0, 1.0)]
        a, b = tau[0][:, i], tau[1][:, i] - tau[0][:, i]
        value, held = a + m * b, h0 + m * h1
        residual = (weights @ np.abs(value) ** 3 + dwell * abs(held) ** 3) / cycle_time - limit**3
        slope = 3.0 * (weights @ (np.abs(value) * value * b) + dwell * abs(held) * held * h1) / cycle_time
    return float(slope * m - residual), float(slope)


def _piece_value(model, path, times, inverse_model, piece, rows=None, motion=None, cycle_time=None):
    """``(N, D)`` of one envelope piece (N m, N m/kg) on a (perturbed) model and path,
    or on other envelope ``rows`` with a known ``motion`` (u_n, u_1, w_n, w_1); of a rating
    piece, :func:`_rating_value` (``cycle_time``, s: the perturbed problem's)."""
    if piece["kind"] in RATING_KINDS:
        return _rating_value(model, path, times, inverse_model, piece, cycle_time)
    j = piece["sample"]
    if motion is None:
        motion = _motion_per_kg(model, path.evaluate(times[j : j + 1]), inverse_model)
    u_n, u_1, w_n, w_1 = motion
    a_u, a_w, b = model.envelope_rows if rows is None else rows
    r, i = piece["row"], piece["joint"]
    numer = b[r, i] - a_u[r, i] * u_n[0, i] - a_w[r, i] * w_n[0, i]
    denom = a_u[r, i] * u_1[0, i] + a_w[r, i] * w_1[0, i]
    return float(numer), float(denom)


def affine_sensitivities(problem, model, path, times, inverse_model, pieces, m, skip=()):
    """dm*/dp of an affine payload limit from its binding piece(s), kg per unit.

    ``m* = N / D`` on the binding piece, so ``dm*/dp = (dN/dp - m* dD/dp) / D``,
    with ``dN/dp`` and ``dD/dp`` from the inverse dynamics at the binding sample
    of a problem with ``p`` moved (:func:`dlcc.sensitivity.variants.variant`,
    :func:`dlcc.sensitivity.variants.step_of`): a
    derivative of that one sample, not a re-solve. Where several pieces tie
    (a kink) the derivative is defined only if all pieces agree.

    Parameters
    ----------
    problem, model, path
        The solved problem, its model and path.
    times : numpy.ndarray (K,)
        The sample times, s (they scale with the duration).
    inverse_model : {"rigid", "elastic"}
    pieces : list of dict
        From :func:`affine_binding` (envelope pieces only).
    m : float
        m*, kg.
    skip : sequence of str
        Keys the caller handles itself.

    Returns
    -------
    values : dict
        key -> dm*/dp or None.
    notes : dict
        key -> reason, for the None values.
    """
    values, notes = {}, {}
    duration = float(problem.trajectory.duration)
    fractions = np.asarray(times, dtype=float) / duration
    motions = [
        None
        if p["kind"] in RATING_KINDS
        else _motion_per_kg(model, path.evaluate(times[p["sample"] : p["sample"] + 1]), inverse_model)
        for p in pieces
    ]
    base = [_piece_value(model, path, times, inverse_model, p, motion=mo) for p, mo in zip(pieces, motions)]
    flat = inverse_model == "elastic"
    drive_of = {key: j for j, key in enumerate(model.drive_keys)}
    for key, (value, _) in parameters(problem, model, report=False).items():
        if key in skip:
            continue
        if flat and field_of(key) == "damping":
            values[key] = None
            notes[key] = "the flat (elastic) inverse assumes zero spring damping: not defined"
            continue
        h, central = step_of(key, value)
        if not central and value > h and any(p["kind"] in RATING_KINDS and p["sample"] is None for p in pieces):
            central = True  # a cycle mean is not affine in the dynamics' constants
        name = field_of(key)
        try:
            slopes = _piece_slopes(
                problem,
                model,
                path,
                times,
                fractions,
                inverse_model,
                pieces,
                motions,
                base,
                key,
                name,
                value,
                h,
                central,
                drive_of,
                m,
            )
        except ProblemError as exc:
            values[key], notes[key] = None, invalid_variant(key, exc)
            continue
        values[key], note = agree(slopes, pieces)
        if note:
            notes[key] = note
    return values, notes


def _piece_slopes(
    problem,
    model,
    path,
    times,
    fractions,
    inverse_model,
    pieces,
    motions,
    base,
    key,
    name,
    value,
    h,
    central,
    drive_of,
    m,
):
    """dm/dp of every tied piece for one parameter (differences of N and D)."""
    slopes = []
    for piece, motion, (numer, denom) in zip(pieces, motions, base):
        ends = []
        for point in (value + h, value - h) if central else (value + h,):
            if name in ENVELOPE_FIELDS and piece["kind"] in RATING_KINDS:
                ends.append((numer, denom))  # the envelope's fields are in no rating rule
                continue
            if name in ENVELOPE_FIELDS:
                drive = {f: getattr(model, f).copy() for f in ENVELOPE_FIELDS}
                drive[name][drive_of[key.rsplit(".", 1)[0]]] = point
                rows = envelope_rows(drive["stall_torque"], drive["no_load_speed"], drive["torque_limit"])
                ends.append(_piece_value(model, path, times, inverse_model, piece, rows, motion))
                continue
            other, other_model, other_path = variant(problem, key, point)
            other_times = fractions * float(other.trajectory.duration)
            ends.append(
                _piece_value(
                    other_model,
                    other_path or path,
                    other_times,
                    inverse_model,
                    piece,
                    cycle_time=other.trajectory.cycle,
                )
            )
        if central:
            d_numer = (ends[0][0] - ends[1][0]) / (2 * h)
            d_denom = (ends[0][1] - ends[1][1]) / (2 * h)
        else:
            d_numer = (ends[0][0] - numer) / h
            d_denom = (ends[0][1] - denom) / h
        slopes.append((d_numer - m * d_denom) / denom)
    return slopes


def agree(slopes, pieces):
    """One derivative from the tied pieces' derivatives: ``(value, None)`` when they
    agree (to 1e-6 relative, or all below 1e-12), else ``(None, reason)``."""
    if not slopes:
        return 0.0, None
    scale = max(abs(s) for s in slopes)
    if scale <= 1e-12 or (max(slopes) - min(slopes)) <= 1e-6 * scale:
        return float(np.mean(slopes)), None
    where = " and ".join(describe(p) for p in pieces)
    return None, f"kink: {where} bind together, with different derivatives"


def describe(piece, labels=None) -> str:
    """``"torque-speed envelope of joints[1] at t = 0.42 s"`` (:func:`dlcc.labels.binding_text`;
    ``labels``: joint labels, default ``joints[i]``)."""
    text = binding_text(piece["kind"], piece.get("joint"), labels)
    time_s = piece.get("time_s")
    if time_s is not None and math.isfinite(float(time_s)):
        text += f" at t = {float(time_s):.4g} s"
    return text
