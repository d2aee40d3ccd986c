"""The DC-motor torque-speed envelope (DESIGN section 2), written once.

Per driven joint, with the motor-side speed ``w`` (rad/s, m/s prismatic)::

    -tau_s - (tau_s / w_0) w  <=  u  <=  tau_s - (tau_s / w_0) w,     |u| <= u_max

i.e. ``|u / tau_s + w / w_0| <= 1`` and the optional cap. As rows
``a_u u + a_w w <= b`` (:func:`envelope_rows`) the envelope is affine in
``(u, w)``, which the pointwise algorithm and exact tracking use in closed form;
:func:`envelope_bounds` gives the torque bounds at given speeds and
:func:`torque_speed_line` the normalised line value the NLPs constrain.
"""

from __future__ import annotations

import numpy as np

CONSTRAINT_KINDS = ("torque-speed", "torque-speed", "torque-limit", "torque-limit")


def torque_speed_line(u, w, stall_torque, no_load_speed):
    """``u / tau_s + w / w_0`` (dimensionless); the line is kept when it lies in [-1, 1].

    Works on numbers, NumPy arrays and CasADi expressions alike (u in N m or N,
    w in rad/s or m/s, tau_s in N m or N, w_0 in rad/s or m/s).
    """
    return u / stall_torque + w / no_load_speed


def envelope_rows(stall_torque, no_load_speed, torque_limit):
    """The envelope as rows ``a_u u + a_w w <= b`` per joint.

    Rows (in the order of ``CONSTRAINT_KINDS``): DC line upper
    ``u + (tau_s / w_0) w <= tau_s``, DC line lower ``-u - (tau_s / w_0) w <= tau_s``,
    cap ``u <= u_max`` and ``-u <= u_max``.

    Parameters
    ----------
    stall_torque, no_load_speed, torque_limit : numpy.ndarray (n,)
        tau_s (N m or N), w_0 (rad/s or m/s), u_max (N m or N); ``nan`` where a
        joint has none.

    Returns
    -------
    a_u, a_w, b : numpy.ndarray (4, n)
        ``a_u`` (-), ``a_w`` (N m s/rad), ``b`` (N m); a row is ``nan`` where
        the joint has no such constraint.
    """
    ts = np.asarray(stall_torque, dtype=float)
    cap = np.asarray(torque_limit, dtype=float)
    slope = ts / np.asarray(no_load_speed, dtype=float)
    line = np.where(np.isnan(slope), np.nan, 1.0)
    capped = np.where(np.isnan(cap), np.nan, 1.0)
    a_u = np.array([line, -line, capped, -capped])
    a_w = np.array([slope, -slope, 0.0 * capped, 0.0 * capped])
    b = np.array([ts, ts, cap, cap])
    return a_u, a_w, b


def envelope_bounds(rows, w):
    """Torque bounds of the envelope ``rows`` at motor speeds ``w``, shapes (..., n).

    Each row ``a_u u + a_w w <= b`` with ``a_u = +1`` bounds ``u`` from above by
    ``b - a_w w``, with ``a_u = -1`` from below by ``a_w w - b``.

    Returns
    -------
    lower, upper : numpy.ndarray (..., n)
        N m (N for prismatic joints); ``-inf`` / ``inf`` where unbounded.
    """
    a_u, a_w, b = rows
    w = np.asarray(w, dtype=float)
    upper = np.full(np.broadcast_shapes(w.shape, b.shape[1:]), np.inf)
    lower = -upper
    for r in range(b.shape[0]):
        given = ~np.isnan(b[r])
        limit = np.where(given, b[r] - np.nan_to_num(a_w[r]) * w, np.nan)
        if np.all(np.nan_to_num(a_u[r]) >= 0):
            upper = np.where(given, np.minimum(upper, limit), upper)
        else:
            lower = np.where(given, np.maximum(lower, -limit), lower)
    return lower, upper


def torque_speed_share(u, w, stall_torque, no_load_speed):
    """The share of the DC line's torque at the motor speed that ``u`` uses, - (1 on the line).

    At motor speed ``w`` the line gives ``U(w) = tau_s - (tau_s / w_0) w`` for a
    positive torque and ``L(w) = -tau_s - (tau_s / w_0) w`` for a negative one, so
    the share is ``u / U(w)`` for ``u > 0``, ``u / L(w)`` for ``u < 0`` and 0 for
    ``u = 0``: 1 on the line, more than 1 beyond it. A point outside ``[L(w),
    U(w)]`` whose ratio is not above 1 (the motor past its no-load speed, where
    the line's torque has the other sign) has the share ``inf``.

    Parameters
    ----------
    u, w : numpy.ndarray (..., n)
        Motor torques (N m or N) and motor speeds (rad/s or m/s).
    stall_torque, no_load_speed : numpy.ndarray (n,)
        tau_s (N m or N) and w_0 (rad/s or m/s); ``nan`` where a joint has no line.

    Returns
    -------
    numpy.ndarray (..., n)
        The share, - (``nan`` where the joint has no line).
    """
    u, w = np.asarray(u, dtype=float), np.asarray(w, dtype=float)
    ts = np.asarray(stall_torque, dtype=float)
    slope = ts / np.asarray(no_load_speed, dtype=float)
    upper = ts - slope * w
    lower = -ts - slope * w
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(u > 0, u / upper, np.where(u < 0, u / lower, 0.0))
    outside = (u > upper) | (u < lower)
    share = np.where(outside & ~(share > 1.0), np.inf, share)
    return np.where(np.isnan(slope), np.nan, share)


def worst_violation(stall_torque, no_load_speed, torque_limit, u, w, t) -> dict | None:
    """The envelope row left furthest, relative to its bound, along a motion.

    Each row ``a_u u + a_w w <= b`` of :func:`envelope_rows` is measured by
    ``(a_u u + a_w w - b) / b``: for the DC line ``u / tau_s + w / w_0 - 1``,
    for the cap ``|u| / u_max - 1``.

    Parameters
    ----------
    stall_torque, no_load_speed, torque_limit : numpy.ndarray (n,)
        tau_s (N m or N), w_0 (rad/s or m/s), u_max (N m or N); ``nan`` where a
        joint has none.
    u, w : numpy.ndarray (K, n)
        Motor torques (N m or N) and motor speeds (rad/s or m/s) at the times ``t``.
    t : numpy.ndarray (K,)
        Times, s.

    Returns
    -------
    dict or None
        ``None`` when every row holds; else ``kind`` (``"torque-speed"`` or
        ``"torque-limit"``), ``joint`` (0-based), ``time_s``, ``torque`` and
        ``speed`` there, ``allowed`` (the torque bound of that row at that
        speed: ``tau_s (1 - w / w_0)``, ``-tau_s (1 + w / w_0)``, ``u_max`` or
        ``-u_max``), ``no_load_speed`` and ``torque_limit`` (``None`` where the
        joint has none) and ``excess`` (the relative measure above, > 0).
    """
    a_u, a_w, b = envelope_rows(stall_torque, no_load_speed, torque_limit)
    u = np.atleast_2d(np.asarray(u, dtype=float))
    w = np.atleast_2d(np.asarray(w, dtype=float))
    with np.errstate(invalid="ignore"):
        excess = (a_u * u[:, None, :] + np.nan_to_num(a_w) * w[:, None, :] - b) / b
    excess = np.where(np.isnan(excess), -np.inf, excess)
    k, r, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
    if not excess[k, r, j] > 0:
        return None
    bound = b[r, j] - np.nan_to_num(a_w[r, j]) * w[k, j]
    w0, cap = float(np.asarray(no_load_speed, dtype=float)[j]), float(np.asarray(torque_limit, dtype=float)[j])
    return {
        "kind": CONSTRAINT_KINDS[r],
        "joint": int(j),
        "time_s": float(np.asarray(t)[k]),
        "torque": float(u[k, j]),
        "speed": float(w[k, j]),
        "allowed": float(bound if a_u[r, j] > 0 else -bound),
        "no_load_speed": w0 if np.isfinite(w0) else None,
        "torque_limit": cap if np.isfinite(cap) else None,
        "excess": float(excess[k, r, j]),
    }
