"""Drives from data sheets (DESIGN section 12): catalogue values to the joint side, and the ratings.

A motor's data sheet gives its stall torque ``tau_s,m`` (N m), no-load speed ``w_0,m``
(rad/s), rotor inertia ``J_m`` (kg m^2), continuous (S1) rated torque ``tau_rated,m``
(N m) and viscous friction ``B_m`` (N m s/rad); a gear's gives its ratio ``N`` (-),
efficiency ``eta`` (-), input-side inertia ``J_g`` (kg m^2), output-side torsional
stiffness ``k`` (N m/rad), rated (average) and repeated-peak output torques (N m) and a
maximum input speed (rad/s). The model works on the joint side, with the equivalents

    tau_s = N eta tau_s,m        w_0 = w_0,m / N          J_r = N^2 (J_m + J_g)
    B     = N^2 B_m              k   = gear stiffness      rated = N eta tau_rated,m

(:func:`joint_side`). The efficiency multiplies the torque whichever way the power
flows: a simplification (a back-driven gear passes ``tau / eta``, not ``eta tau``), on
the safe side for a motor driving its load and documented as such.

The ratings become rules on the joint-side motion (:class:`Ratings`), each with its
binding name (:data:`RATING_KINDS`):

* ``"thermal"``: ``sqrt((1/T_c) (int_0^T u^2 dt + (T_c - T) u_hold^2)) <= rated``, the
  RMS motor torque over the cycle ``T_c`` with the goal pose held after the motion;
* ``"gear-peak"``: ``|tau_out| <= peak_torque`` at every instant;
* ``"gear-average"``: ``((1/T_c) int |tau_out|^3 dt)^(1/3) <= gear rated_torque``
  (the hold included as for the thermal rule);
* ``"gear-input-speed"``: ``|N w| <= max_input_speed``, i.e. ``|w| <= speed_limit``
  with the joint-side ``speed_limit = max_input_speed / N``.

``tau_out`` is the torque the gear passes to the link, ``u - J_r w' - B w`` (motor
torque less what the rotor's inertia and friction take): ``K (theta - q) + D (theta' -
q')`` on an elastic joint, the link torque on a rigid one. ``u_hold`` is the torque that
holds the goal pose at rest, the gravity torque ``g(q_goal; m)`` (motor and gear alike).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

RATING_KINDS = ("thermal", "gear-peak", "gear-average", "gear-input-speed")
"""Binding names of the rating rules."""
CYCLE_KINDS = ("thermal", "gear-average")
"""The rules on integrals over the cycle."""
INSTANT_KINDS = ("gear-peak", "gear-input-speed")
"""The rules at every instant."""
EQUIVALENT_FIELDS = ("stiffness", "rotor_inertia", "friction", "stall_torque", "no_load_speed", "rated_torque")
"""Joint-side drive fields a motor (and gear) table determines."""


def joint_side(motor, gear=None) -> dict:
    """The joint-side equivalents of a motor and an optional gear (none: direct drive).

    Parameters
    ----------
    motor
        Has ``stall_torque`` (N m), ``no_load_speed`` (rad/s), ``rotor_inertia``
        (kg m^2), ``rated_torque`` (N m or None) and ``friction`` (N m s/rad).
    gear, optional
        Has ``ratio`` (-), ``efficiency`` (-), ``rotor_inertia`` (kg m^2, input side)
        and ``stiffness`` (N m/rad or None).

    Returns
    -------
    dict
        ``stall_torque = N eta tau_s,m``, ``no_load_speed = w_0,m / N``,
        ``rotor_inertia = N^2 (J_m + J_g)``, ``friction = N^2 B_m``,
        ``stiffness = k`` (None: rigid) and ``rated_torque = N eta tau_rated,m``
        (None without a motor rating), evaluated exactly in this order of operations
        (``(N * eta) * tau``, ``(N * N) * (J_m + J_g)``), so that a joint-side file
        written with the same expressions gives the same numbers bit for bit.
    """
    ratio = 1.0 if gear is None else float(gear.ratio)
    efficiency = 1.0 if gear is None else float(gear.efficiency)
    gear_inertia = 0.0 if gear is None else float(gear.rotor_inertia)
    rated = motor.rated_torque
    return {
        "stiffness": None if gear is None else gear.stiffness,
        "rotor_inertia": ratio * ratio * (float(motor.rotor_inertia) + gear_inertia),
        "friction": ratio * ratio * float(motor.friction),
        "stall_torque": ratio * efficiency * float(motor.stall_torque),
        "no_load_speed": float(motor.no_load_speed) / ratio,
        "rated_torque": None if rated is None else ratio * efficiency * float(rated),
    }


@dataclass(frozen=True)
class Ratings:
    """The drives' ratings on the joint side, one entry per joint, ``nan`` where none.

    Attributes
    ----------
    thermal : numpy.ndarray (n,)
        Rated (continuous) motor torque, joint side, N m: the RMS limit.
    peak : numpy.ndarray (n,)
        Gear repeated-peak output torque, N m.
    average : numpy.ndarray (n,)
        Gear rated (average) output torque, N m: the cube-mean limit.
    speed : numpy.ndarray (n,)
        Joint-side motor speed limit ``max_input_speed / N``, rad/s.
    ratio : numpy.ndarray (n,)
        Gear ratio N, - (1 without a gear).
    max_input_speed : numpy.ndarray (n,)
        Gear input speed limit, rad/s.
    """

    thermal: np.ndarray
    peak: np.ndarray
    average: np.ndarray
    speed: np.ndarray
    ratio: np.ndarray
    max_input_speed: np.ndarray

    def limits(self, kind: str) -> np.ndarray:
        """The limit array of a rule of :data:`RATING_KINDS` (N m or rad/s)."""
        return {
            "thermal": self.thermal,
            "gear-peak": self.peak,
            "gear-average": self.average,
            "gear-input-speed": self.speed,
        }[kind]

    def joints(self, kind: str) -> tuple:
        """The joints that have the rule ``kind``."""
        return tuple(int(j) for j in np.flatnonzero(np.isfinite(self.limits(kind))))

    @property
    def any(self) -> bool:
        """True when some joint has a rating."""
        return any(self.joints(kind) for kind in RATING_KINDS)

    @property
    def cycle(self) -> bool:
        """True when some joint has a rule over the cycle (thermal or gear average)."""
        return any(self.joints(kind) for kind in CYCLE_KINDS)

    def key(self) -> tuple:
        """The ratings as a hashable tuple (part of a cached NLP's key)."""
        return tuple(tuple(np.nan_to_num(a, nan=-1.0)) for a in (self.thermal, self.peak, self.average, self.speed))


def ratings_of(drives) -> Ratings:
    """The :class:`Ratings` of a list of drives (``rated_torque`` and ``gear`` where they have them)."""

    def opt(values):
        return np.array([math.nan if v is None else float(v) for v in values], dtype=float)

    gears = [getattr(d, "gear", None) for d in drives]
    ratio = np.array([1.0 if g is None else float(g.ratio) for g in gears])
    max_input = opt(None if g is None else g.max_input_speed for g in gears)
    return Ratings(
        thermal=opt(getattr(d, "rated_torque", None) for d in drives),
        peak=opt(None if g is None else g.peak_torque for g in gears),
        average=opt(None if g is None else g.rated_torque for g in gears),
        speed=max_input / ratio,
        ratio=ratio,
        max_input_speed=max_input,
    )


def gear_torque(u, w, wd, rotor_inertia, friction):
    """The torque the gear passes to the link, ``tau_out = u - J_r w' - B w`` (N m or N).

    ``u`` motor torques, ``w`` motor speeds (rad/s), ``wd`` motor accelerations
    (rad/s^2), shapes (..., n); ``rotor_inertia`` (kg m^2) and ``friction``
    (N m s/rad), (n,). Works on NumPy arrays and CasADi expressions.
    """
    return u - rotor_inertia * wd - friction * w


# ------------------------------------------------------------------ quadratures of the cycle rules
def sample_weights(t) -> np.ndarray:
    """Quadrature weights (s) of sorted sample times ``t`` (s) of ``[t_0, t_K]``, any spacing.

    Composite: each pair of intervals by the integral of the parabola through its three
    points (Simpson's rule on uniform samples); an odd number of intervals ends with the
    cubic through the last four points (Simpson's 3/8 rule), one interval alone with
    the trapezoid. Error ``O(h^4)`` on smooth integrands; on uniform samples the same
    rule as composite Simpson with a 3/8 end.
    """
    t = np.asarray(t, dtype=float)
    count = t.size
    if count < 2:
        raise ValueError("sample_weights: at least 2 samples")
    weights = np.zeros(count)
    if count == 2:
        weights[:] = 0.5 * (t[1] - t[0])
        return weights
    end = count if count % 2 == 1 else count - 3
    if end >= 3:
        h1, h2 = t[1:end:2] - t[0 : end - 1 : 2], t[2:end:2] - t[1:end:2]
        span = h1 + h2
        weights[0 : end - 1 : 2] += span / 6.0 * (2.0 - h2 / h1)
        weights[1:end:2] += span**3 / (6.0 * h1 * h2)
        weights[2:end:2] += span / 6.0 * (2.0 - h1 / h2)
    if end != count:
        weights[count - 4 :] += _interpolatory(t[count - 4 :])
    return weights


def _interpolatory(points) -> np.ndarray:
    """Weights (s) of the integral over ``[points[0], points[-1]]`` of the polynomial through
    the points (s)."""
    a, b = float(points[0]), float(points[-1])
    local = (np.asarray(points, dtype=float) - a) / (b - a)
    return (b - a) * interval_weights(local)


def interval_weights(local: np.ndarray) -> np.ndarray:
    """``int_0^1 l_i(s) ds`` of the Lagrange basis through the local points (-): the
    interpolatory quadrature of one interval (Simpson's rule for ``0, 1/2, 1``)."""
    local = np.asarray(local, dtype=float)
    nodes, weights = np.polynomial.legendre.leggauss(local.size + 1)
    s = 0.5 * (nodes + 1.0)
    basis = np.ones((s.size, local.size))
    for j, pj in enumerate(local):
        for r, pr in enumerate(local):
            if r != j:
                basis[:, j] *= (s - pr) / (pj - pr)
    return 0.5 * weights @ basis


def mesh_weights(fractions: np.ndarray, local: np.ndarray, duration: float) -> np.ndarray:
    """Quadrature weights (s) of the points of a mesh (interval ``fractions`` of ``duration``,
    ``local`` points per interval, shared ends counted once): on every interval the integral
    of the polynomial through its points."""
    fractions = np.asarray(fractions, dtype=float)
    local_w = interval_weights(local)
    d = local_w.size - 1
    widths = np.diff(fractions) * float(duration)
    weights = np.zeros(widths.size * d + 1)
    for k, h in enumerate(widths):
        weights[k * d : k * d + d + 1] += h * local_w
    return weights


def cycle_mean(weights, values, hold, dwell: float, cycle_time: float, power: int) -> np.ndarray:
    """``(1/T_c) (sum_k W_k |v_k|^p + (T_c - T) |v_hold|^p)`` per joint.

    Parameters
    ----------
    weights : numpy.ndarray (K,)
        Quadrature weights of the samples, s.
    values : numpy.ndarray (K, n)
        The integrand along the motion (N m).
    hold : numpy.ndarray (n,)
        Its value while the goal pose is held (N m).
    dwell : float
        ``T_c - T``, s.
    cycle_time : float
        T_c, s.
    power : int
        2 (thermal: mean square) or 3 (gear average: mean cube).

    Returns
    -------
    numpy.ndarray (n,)
        N^p m^p (the RMS is its square root, the cube mean its cube root).
    """
    values = np.abs(np.asarray(values, dtype=float)) ** power
    return (np.asarray(weights, dtype=float) @ values + dwell * np.abs(np.asarray(hold, dtype=float)) ** power) / float(
        cycle_time
    )


def instant_coefficients(ratings: Ratings, tau_n, tau_e, w_n, w_e):
    """Largest load coefficient per sample of the gear-peak and input-speed rules (closed form).

    ``tau_out(c) = tau_n + c (tau_e - tau_n)`` and ``w(c) = w_n + c (w_e - w_n)`` are affine
    in the load coefficient, so each rule ``|v(c)| <= limit`` holds up to ``c = (limit -
    sign v_1 v_n) / |v_1|`` (as :func:`dlcc.model.flat.actuator_coefficients` for the
    envelope rows), ``inf`` where the load does not move it, 0 where it is violated
    without load.

    Parameters
    ----------
    ratings : Ratings
    tau_n, tau_e : numpy.ndarray (K, n)
        Gear output torques with no load and with the reference load, N m.
    w_n, w_e : numpy.ndarray (K, n)
        Motor speeds (joint side), rad/s.

    Returns
    -------
    c : numpy.ndarray (K,)
    kind : list of str or None (K,)
        ``"gear-peak"`` or ``"gear-input-speed"`` (None where no rule binds).
    joint : numpy.ndarray of int (K,)
    violated : numpy.ndarray of bool (K,)
    """
    count = np.asarray(tau_n).shape[0]
    best = np.full(count, np.inf)
    kinds: list = [None] * count
    joints = np.zeros(count, dtype=int)
    violated = np.zeros(count, dtype=bool)
    for kind, limit, v_n, v_e in (
        ("gear-peak", ratings.peak, tau_n, tau_e),
        ("gear-input-speed", ratings.speed, w_n, w_e),
    ):
        if not np.isfinite(limit).any():
            continue
        c, bad = _rule_limits(limit, v_n, v_e)
        flat = c.reshape(count, -1)
        index = np.argmin(flat, axis=1)
        value = flat[np.arange(count), index]
        better = value < best
        best = np.where(better, value, best)
        joints = np.where(better, index % c.shape[2], joints)
        for k in np.flatnonzero(better):
            kinds[k] = kind
        violated |= bad.reshape(count, -1).any(axis=1)
    return best, kinds, joints, violated


def _rule_limits(limit, v_n, v_e):
    """``(c, violated)`` (K, 2, n) of the rows ``+v <= L`` and ``-v <= L`` of an instant rule
    with ``v(c) = v_n + c (v_e - v_n)`` (``inf`` where the joint has no such rule)."""
    v_n = np.asarray(v_n, dtype=float)
    v_1 = np.asarray(v_e, dtype=float) - v_n
    limit_rows = np.array([limit, limit])
    g0 = np.stack([v_n, -v_n], axis=1) - limit_rows[None]
    g1 = np.stack([v_1, -v_1], axis=1)
    bad = g0 > 1e-12 * limit_rows[None]
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(g1 > 1e-12 * limit_rows[None], np.maximum(-g0, 0.0) / g1, np.inf)
    c = np.where(bad, 0.0, c)
    c = np.where(np.isnan(limit_rows)[None], np.inf, c)
    return c, bad & ~np.isnan(limit_rows)[None]


def joint_limits(model, samples, weights, motion, masses, q_goal, duration: float, cycle_time: float):
    """Per joint the largest load coefficient its own rules allow on a motion tracked exactly:
    the envelope rows (:func:`dlcc.model.flat.actuator_coefficients`' closed form, per joint)
    and the joint's ratings (:func:`rating_limits`).

    On a prescribed path the joints do not share these rules: a joint's motor torque and
    speed depend on its own drive only (the link torques are the path's), so each joint's
    limit is a function of its own drive (what catalogue sizing uses).

    Parameters
    ----------
    As :func:`rating_limits`.

    Returns
    -------
    numpy.ndarray (n,)
        Load coefficients (units of ``masses[1]``), 0 where the joint breaks a rule without
        load, ``inf`` where the load does not load it.
    """
    a_u, a_w, b = model.envelope_rows
    u_n, u_e, w_n, w_e = motion["u"][0], motion["u"][1], motion["w"][0], motion["w"][1]
    g0 = a_u * u_n[:, None, :] + a_w * w_n[:, None, :] - b
    g1 = a_u * (u_e - u_n)[:, None, :] + a_w * (w_e - w_n)[:, None, :]
    bad = g0 > 1e-12 * b
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(g1 > 1e-12 * np.abs(b), np.maximum(-g0, 0.0) / g1, np.inf)
    c = np.where(np.isnan(b), np.inf, np.where(bad, 0.0, c))
    out = c.min(axis=(0, 1)) if c.size else np.full(model.n, np.inf)
    if model.ratings.any:
        q, q1, q2 = samples[:3]
        tau = [model.map(model.inverse_dynamics, q, q1, q2, float(m)) for m in masses]
        for limit, v_n, v_e in ((model.ratings.peak, tau[0], tau[1]), (model.ratings.speed, w_n, w_e)):
            if np.isfinite(limit).any():
                out = np.minimum(out, _rule_limits(limit, v_n, v_e)[0].min(axis=(0, 1)))
        _, cycle = rating_limits(model, samples, weights, motion, masses, q_goal, duration, cycle_time)
        for entry in cycle:
            out[entry["joint"]] = min(out[entry["joint"]], entry["c"])
    return out


def cycle_coefficients(
    ratings: Ratings, weights, u_n, u_e, tau_n, tau_e, hold_n, hold_e, dwell: float, cycle_time: float
) -> list:
    """Largest load coefficient of each joint's thermal and gear-average rule.

    With ``u(c) = u_n + c u_1`` (and the holding torque likewise) the mean square
    ``MS(c) = (1/T_c) (sum W (u_n + c u_1)^2 + (T_c - T) (h_n + c h_1)^2)`` is a quadratic
    ``A c^2 + B c + C`` with ``A >= 0``: ``MS(c) <= rated^2`` holds on ``[0, c*]`` with
    ``c*`` its largest root (closed form, the stable one of the two formulas). The mean
    cube of ``|tau_out(c)|`` is convex in ``c``: it is bracketed by doubling ``c`` and
    its crossing of ``rated^3`` found by Brent's method to rounding.

    Parameters
    ----------
    ratings : Ratings
    weights : numpy.ndarray (K,)
        Quadrature weights of the samples, s (:func:`uniform_weights`, :func:`mesh_weights`).
    u_n, u_e : numpy.ndarray (K, n)
        Motor torques (joint side) with no load and with the reference load, N m.
    tau_n, tau_e : numpy.ndarray (K, n)
        Gear output torques likewise, N m.
    hold_n, hold_e : numpy.ndarray (n,)
        The torques that hold the goal pose, N m (motor and gear alike).
    dwell, cycle_time : float
        ``T_c - T`` and ``T_c``, s.

    Returns
    -------
    list of dict
        One per joint and rule: ``kind``, ``joint``, ``c`` (``inf``: the load does not
        load it) and ``violated`` (the rule fails without load, ``c = 0``).
    """
    from scipy.optimize import brentq

    weights = np.asarray(weights, dtype=float)
    out = []
    for j in ratings.joints("thermal"):
        rated = float(ratings.thermal[j])
        a, b = (
            np.asarray(u_n, dtype=float)[:, j],
            np.asarray(u_e, dtype=float)[:, j] - np.asarray(u_n, dtype=float)[:, j],
        )
        h0, h1 = float(hold_n[j]), float(hold_e[j]) - float(hold_n[j])
        quad = (weights @ (b * b) + dwell * h1 * h1) / cycle_time
        lin = 2.0 * (weights @ (a * b) + dwell * h0 * h1) / cycle_time
        room = rated * rated - (weights @ (a * a) + dwell * h0 * h0) / cycle_time  # R^2 - MS(0)
        violated = room < -1e-12 * rated * rated
        if violated:
            c = 0.0
        elif quad <= 1e-300:
            c = room / lin if lin > 1e-14 * rated * rated else math.inf
        else:
            root = math.sqrt(max(lin * lin + 4.0 * quad * room, 0.0))
            c = 2.0 * room / (lin + root) if lin >= 0 else (root - lin) / (2.0 * quad)
            c = max(c, 0.0)
        out.append({"kind": "thermal", "joint": j, "c": float(c), "violated": bool(violated)})
    for j in ratings.joints("gear-average"):
        rated = float(ratings.average[j])
        a, b = (
            np.asarray(tau_n, dtype=float)[:, j],
            np.asarray(tau_e, dtype=float)[:, j] - np.asarray(tau_n, dtype=float)[:, j],
        )
        h0, h1 = float(hold_n[j]), float(hold_e[j]) - float(hold_n[j])

        def excess(c, a=a, b=b, h0=h0, h1=h1, rated=rated):
            return (weights @ np.abs(a + c * b) ** 3 + dwell * abs(h0 + c * h1) ** 3) / cycle_time - rated**3

        scale = rated**3
        first = excess(0.0)
        if first > 1e-12 * scale:
            out.append({"kind": "gear-average", "joint": j, "c": 0.0, "violated": True})
            continue
        if np.max(np.abs(b)) <= 1e-14 * rated and abs(h1) <= 1e-14 * rated:
            out.append({"kind": "gear-average", "joint": j, "c": math.inf, "violated": False})
            continue
        low, high = 0.0, 1.0
        while excess(high) <= 0.0 and high < 1e300:
            low, high = high, 2.0 * high
        c = (
            math.inf
            if excess(high) <= 0.0
            else brentq(excess, low, high, xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=500)
        )
        out.append({"kind": "gear-average", "joint": j, "c": float(c), "violated": False})
    return out


def rating_limits(model, samples, weights, motion, masses, q_goal, duration: float, cycle_time: float):
    """The rating rules' load coefficients of a motion tracked exactly, for two payloads.

    Parameters
    ----------
    model : dlcc.model.Model
    samples : tuple of numpy.ndarray (K, n)
        ``(q, q', q'', ...)`` of the path at the samples, rad, rad/s, rad/s^2.
    weights : numpy.ndarray (K,)
        Quadrature weights of the samples, s.
    motion : dict
        :func:`dlcc.model.flat.motor_motion` of ``masses``: ``u`` and ``w`` (2, K, n).
    masses : tuple of 2 float
        No load and the reference load, kg (the coefficient counts in units of the second).
    q_goal : numpy.ndarray (n,)
        The pose held after the motion, rad.
    duration, cycle_time : float
        T and T_c, s.

    Returns
    -------
    instant : tuple
        :func:`instant_coefficients` (the gear output torque is the link torque of the
        path, ``tau(q, q', q''; m)``, on a path followed exactly).
    cycle : list of dict
        :func:`cycle_coefficients`.
    """
    q, q1, q2 = samples[:3]
    tau = [model.map(model.inverse_dynamics, q, q1, q2, float(m)) for m in masses]
    hold = [np.asarray(model.gravity_torque(np.asarray(q_goal, dtype=float), float(m))).ravel() for m in masses]
    instant = instant_coefficients(model.ratings, tau[0], tau[1], motion["w"][0], motion["w"][1])
    cycle = cycle_coefficients(
        model.ratings,
        weights,
        motion["u"][0],
        motion["u"][1],
        tau[0],
        tau[1],
        hold[0],
        hold[1],
        cycle_time - duration,
        cycle_time,
    )
    return instant, cycle


def rating_values(
    model, samples, weights, motion_u, motion_w, mass, q_goal, duration: float, cycle_time: float
) -> dict:
    """Each rating rule's value along a motion tracked exactly, against its limit.

    Returns
    -------
    dict
        Rule name -> array (n,) of the value (``nan`` where the joint lacks the rule): the
        RMS torque (N m), the largest ``|tau_out|`` (N m), the cube mean of ``|tau_out|``
        (N m) and the largest ``|w|`` (rad/s, joint side).
    """
    q, q1, q2 = samples[:3]
    tau = model.map(model.inverse_dynamics, q, q1, q2, float(mass))
    hold = np.asarray(model.gravity_torque(np.asarray(q_goal, dtype=float), float(mass))).ravel()
    return values_of(model.ratings, weights, motion_u, tau, motion_w, hold, cycle_time - duration, cycle_time)


def values_of(ratings: Ratings, weights, u, tau, w, hold, dwell: float, cycle_time: float) -> dict:
    """The rules' values of sampled torques ``u``, gear torques ``tau`` and motor speeds ``w``
    (K, n) with quadrature ``weights`` (K,) and the holding torque ``hold`` (n,):
    :func:`rating_values`'s dict."""
    u, tau, w = (np.asarray(a, dtype=float) for a in (u, tau, w))
    rms = np.sqrt(cycle_mean(weights, u, hold, dwell, cycle_time, 2))
    cube = np.cbrt(cycle_mean(weights, tau, hold, dwell, cycle_time, 3))
    mask = {kind: np.isfinite(ratings.limits(kind)) for kind in RATING_KINDS}
    return {
        "thermal": np.where(mask["thermal"], rms, np.nan),
        "gear-peak": np.where(mask["gear-peak"], np.abs(tau).max(axis=0), np.nan),
        "gear-average": np.where(mask["gear-average"], cube, np.nan),
        "gear-input-speed": np.where(mask["gear-input-speed"], np.abs(w).max(axis=0), np.nan),
    }
