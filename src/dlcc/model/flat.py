"""Flat-output physics: the motion of the motors when the links follow ``q(t)``.

Spong's model without spring damping is differentially flat in the link
coordinates ``q`` (DESIGN sections 3 and 7): given ``q`` and its derivatives up
to ``q''''``, the elastic joints' motors follow
``theta_e = q_e + K^-1 tau_e(q, q', q''; m)`` and need
``u_e = J_r theta_e'' + B theta_e' + K (theta_e - q_e)``, all affine in the
payload ``m``. The rigid inverse model instead takes ``theta = q``. The
pointwise algorithm, exact tracking and the collocation transcriptions all use
these functions, and the closed-form payload limit of an affine motion
(:func:`actuator_coefficients`).
"""

from __future__ import annotations

from collections import OrderedDict

import casadi as ca
import numpy as np

from dlcc.model.dynamics import time_derivative
from dlcc.model.envelope import CONSTRAINT_KINDS
from dlcc.errors import ProblemError

__all__ = ["CONSTRAINT_KINDS", "actuator_coefficients", "flat_inverse", "is_flat", "motor_motion", "require_flat"]


def is_flat(model) -> bool:
    """True when no elastic joint has spring damping (the arm is flat in ``q``)."""
    return not (model.ne and np.any(model.damping > 0))


def require_flat(model, what: str, source: str | None = None) -> None:
    """Reject spring damping on elastic joints: with it the arm is not flat, so
    ``theta_e = q_e + tau_e / k`` no longer holds (one-line ProblemError).

    Parameters
    ----------
    model : dlcc.model.Model
    what : str
        The method that needs flatness, for the message.
    source : str, optional
        File name that starts the message.
    """
    where = f"{source}: " if source else ""
    for j, i in enumerate(model.elastic_index):
        if model.damping[j] != 0:
            raise ProblemError(
                f"{where}{model.drive_keys[i]}.damping: {what} assumes zero spring damping "
                f"(got {float(model.damping[j])!r})"
            )


def motor_motion(model, samples, masses, inverse_model: str = "rigid") -> dict:
    """Motor torques, speeds and positions along the path for several payloads.

    All payloads and samples are evaluated in one mapped CasADi call.

    Parameters
    ----------
    model : dlcc.model.Model
    samples : tuple of numpy.ndarray (K, n)
        ``(q, q', q'', q''', q'''')`` of the path, rad and rad/s^k (m for
        prismatic joints).
    masses : sequence of float
        Payloads, kg (P of them).
    inverse_model : {"rigid", "elastic"}
        ``"rigid"``: ``u = tau(q, q', q''; m) + J_r q'' + B q'`` and
        ``theta = q``, ``w = theta' = q'``. ``"elastic"``: flatness inverse,
        ``theta_e = q_e + tau_e / k``, ``u_e = J_r theta_e'' + B theta_e'``,
        ``w_e = theta_e'`` on the elastic joints.

    Returns
    -------
    dict of numpy.ndarray (P, K, n)
        ``u`` (N m or N), ``w`` = ``thetad`` (rad/s or m/s), ``theta``
        (rad or m).
    """
    q, q1, q2, q3, q4 = (np.asarray(s, dtype=float) for s in samples)
    count, n = q.shape
    p = len(masses)
    stack = [np.tile(s, (p, 1)) for s in (q, q1, q2, q3, q4)]
    mass = np.repeat(np.asarray(masses, dtype=float), count)
    if inverse_model == "elastic":
        theta_e, thetad_e, u = model.map(model.elastic_inverse, *stack, mass)
        theta = model.full_motor(stack[0], theta_e)
        thetad = model.full_motor(stack[1], thetad_e)
    else:
        u = model.map(model.rigid_inverse, stack[0], stack[1], stack[2], mass)
        theta, thetad = stack[0], stack[1]
    shape = (p, count, n)
    return {
        "u": u.reshape(shape),
        "w": thetad.reshape(shape),
        "thetad": thetad.reshape(shape),
        "theta": theta.reshape(shape),
    }


def actuator_coefficients(model, u_n, u_e, w_n, w_e):
    """Largest load coefficient per sample that keeps the envelope (seed eq. 26), closed form.

    With ``u(c) = u_n + c (u_e - u_n)`` and ``w(c) = w_n + c (w_e - w_n)``
    each envelope row (:func:`dlcc.model.envelope.envelope_rows`) reads
    ``g(c) = g_0 + c g_1 <= 0`` with ``g_0 = a_u u_n + a_w w_n - b`` and
    ``g_1 = a_u (u_e - u_n) + a_w (w_e - w_n)``. Its largest admissible
    ``c >= 0`` is ``-g_0 / g_1`` if ``g_1 > 0``, ``inf`` if ``g_1 <= 0``, and 0
    if ``g_0 > 0`` (violated with no load).

    Parameters
    ----------
    model : dlcc.model.Model
    u_n, u_e : numpy.ndarray (K, n)
        Motor torques with no load and with the reference load, N m.
    w_n, w_e : numpy.ndarray (K, n)
        Motor speeds with no load and with the reference load, rad/s.

    Returns
    -------
    c_a : numpy.ndarray (K,)
        Largest load coefficient per sample (inf: unbounded).
    kind : numpy.ndarray of int (K,)
        Binding row (index into ``CONSTRAINT_KINDS``) per sample.
    joint : numpy.ndarray of int (K,)
        Binding joint (0-based) per sample.
    violated : numpy.ndarray of bool (K,)
        A constraint is violated with no load at the sample.
    """
    a_u, a_w, b = model.envelope_rows
    g0 = a_u * u_n[:, None, :] + a_w * w_n[:, None, :] - b
    g1 = a_u * (u_e - u_n)[:, None, :] + a_w * (w_e - w_n)[:, None, :]
    violated = g0 > 1e-12 * b
    with np.errstate(divide="ignore", invalid="ignore"):
        # a load effect below rounding (e.g. the payload's torque on a hanging arm) does not bind
        limit = np.where(g1 > 1e-12 * np.abs(b), np.maximum(-g0, 0.0) / g1, np.inf)
    limit = np.where(violated, 0.0, limit)
    limit = np.where(np.isnan(b), np.inf, limit)
    flat = limit.reshape(limit.shape[0], -1)
    best = np.argmin(flat, axis=1)
    kind, joint = np.unravel_index(best, limit.shape[1:])
    c_a = flat[np.arange(flat.shape[0]), best]
    return c_a, kind, joint, violated.reshape(violated.shape[0], -1).any(axis=1)


_INVERSES: OrderedDict = OrderedDict()  # least recently used first
_INVERSES_KEPT = 64  # a sensitivity report asks for one per model variant (25 on the PUMA 560)


def flat_inverse(model) -> ca.Function:
    """``(q, q1, q2, q3, q4, m, k) -> (theta_e, w, u, wd)`` with the stiffness ``k`` symbolic.

    The pointwise elastic inverse of :class:`dlcc.model.Model` with ``k``
    (N m/rad, (ne,)) an input, so that ``dm*/dk`` comes from the multipliers.
    ``w`` is the motor speed of every joint (rad/s; ``q'`` on rigid joints),
    ``u`` the motor torques (N m), ``wd`` the motor accelerations (rad/s^2;
    ``q''`` on rigid joints). ``u`` is affine in the rotor inertias and the
    frictions: ``du_j / dJ_rj = wd_j`` and ``du_j / dB_j = w_j``. Assumes zero
    spring damping.
    """
    found = _INVERSES.get(id(model))
    if found is not None and found[0] is model:
        _INVERSES.move_to_end(id(model))
        return found[1]
    n, ne = model.n, model.ne
    q, q1, q2, q3, q4 = (ca.SX.sym(name, n) for name in ("q", "q1", "q2", "q3", "q4"))
    m = ca.SX.sym("m")
    k = ca.SX.sym("k", ne)
    tau = model.inverse_dynamics(q, q1, q2, m)
    e_sel = np.zeros((n, ne))
    e_sel[model.elastic_index, np.arange(ne)] = 1.0
    sel = ca.DM(e_sel.T)
    tau_e = sel @ tau
    dtau_e = time_derivative(tau_e, [q, q1, q2], [q1, q2, q3])
    ddtau_e = time_derivative(dtau_e, [q, q1, q2, q3], [q1, q2, q3, q4])
    theta_e = sel @ q + tau_e / k
    thetad_e = sel @ q1 + dtau_e / k
    thetadd_e = sel @ q2 + ddtau_e / k
    rigid = ca.DM((~model.elastic).astype(float))
    jr, b = ca.DM(model.rotor_inertia), ca.DM(model.friction)
    e = model.elastic_index
    u = (
        tau
        + rigid * (jr * q2 + b * q1)
        + ca.DM(e_sel) @ (ca.DM(model.rotor_inertia[e]) * thetadd_e + ca.DM(model.friction[e]) * thetad_e)
    )
    w = q1 + ca.DM(e_sel) @ (thetad_e - sel @ q1)
    wd = q2 + ca.DM(e_sel) @ (thetadd_e - sel @ q2)
    fn = ca.Function(
        "flat_inverse",
        [q, q1, q2, q3, q4, m, k],
        [theta_e, w, u, wd],
        ["q", "q1", "q2", "q3", "q4", "m", "k"],
        ["theta_e", "w", "u", "wd"],
    )
    _INVERSES[id(model)] = (model, fn)
    while len(_INVERSES) > _INVERSES_KEPT:
        _INVERSES.popitem(last=False)
    return fn
