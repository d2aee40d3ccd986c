"""Clamped B-splines on ``[0, 1]``: knots, values, derivatives, least-squares fits, pieces.

A spline of degree ``p`` on the breakpoints ``0 = s_0 < ... < s_N = 1`` has
the clamped knot vector ``(0 x p, s_0, ..., s_N, 1 x p)`` and ``N + p``
control points; with simple interior knots it is ``C^(p-1)``. Derivatives
are with respect to the normalised time ``s = t / T``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import BSpline, make_lsq_spline


def clamped_knots(breakpoints: np.ndarray, degree: int) -> np.ndarray:
    """Knot vector of the clamped spline on ``breakpoints`` (fractions of T, from 0 to 1)."""
    breakpoints = np.asarray(breakpoints, dtype=float)
    return np.concatenate([np.full(degree, breakpoints[0]), breakpoints, np.full(degree, breakpoints[-1])])


def evaluate(knots: np.ndarray, degree: int, control: np.ndarray, s: np.ndarray, order: int) -> np.ndarray:
    """``d^r q / ds^r`` at ``s`` of the spline with control points ``control`` (points, n)."""
    spline = BSpline(knots, np.asarray(control, dtype=float), degree, extrapolate=False)
    s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), knots[0], knots[-1])
    return np.nan_to_num(spline(s, nu=order))


def derivative_splines(knots: np.ndarray, degree: int, control: np.ndarray, order: int) -> list:
    """The spline and its derivatives up to ``order`` (in s) as callables of ``s`` in [0, 1]."""
    spline = BSpline(knots, np.asarray(control, dtype=float), degree)
    return [spline] + [spline.derivative(r) for r in range(1, order + 1)]


def interval_coefficients(knots: np.ndarray, degree: int, control: np.ndarray, breakpoints: np.ndarray) -> np.ndarray:
    """Taylor coefficients of each polynomial piece in its local time ``sigma`` in [0, 1].

    Piece ``k`` on ``[s_k, s_{k+1}]`` is ``sum_r a_kr sigma^r`` with
    ``a_kr = q^(r)(s_k+) h_k^r / r!`` (``h_k = s_{k+1} - s_k``).

    Returns
    -------
    numpy.ndarray (pieces, degree + 1, n)
    """
    left = np.asarray(breakpoints[:-1], dtype=float)
    widths = np.diff(breakpoints)
    spline = BSpline(knots, np.asarray(control, dtype=float), degree)
    out = []
    factorial = 1.0
    for r in range(degree + 1):
        if r:
            factorial *= r
        out.append(spline(left, nu=r) * (widths**r / factorial)[:, None])
    return np.stack(out, axis=1)


def fit(knots: np.ndarray, degree: int, s: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Least-squares control points (points, n) of the spline through ``values`` (K, n) at ``s``."""
    return make_lsq_spline(np.asarray(s, dtype=float), np.asarray(values, dtype=float), knots, degree).c


def interval_samples(breakpoints, count: int) -> np.ndarray:
    """``count`` evenly spaced points on every interval of ``breakpoints``, ends shared
    (``count - 1`` steps per interval; the same units as ``breakpoints``)."""
    b = np.asarray(breakpoints, dtype=float)
    return np.append(np.linspace(b[:-1], b[1:], count, axis=1)[:, :-1].ravel(), b[-1])


def piece_values(breakpoints, pieces, s, order: int) -> np.ndarray:
    """``d^r q / ds^r`` at ``s`` (fractions of T) of the piecewise quintic whose piece ``k``
    has the derivatives ``pieces[k] = (q, q', .., q^(5))(s_k)`` (N, 6, n): array (K, n)."""
    breakpoints = np.asarray(breakpoints, dtype=float)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    k = np.clip(np.searchsorted(breakpoints, s, side="right") - 1, 0, breakpoints.size - 2)
    local = (s - breakpoints[k])[:, None]
    d = np.asarray(pieces, dtype=float)[k]
    return sum(d[:, i] * local ** (i - order) / math.factorial(i - order) for i in range(order, d.shape[1]))


DEGREE = 5  # quintic: q'''' (and so u) continuous at simple knots


class Spline:
    """A clamped quintic B-spline of ``q`` on ``[0, T]``: breakpoints (fractions of T) and control points.

    Parameters
    ----------
    breakpoints : numpy.ndarray (N + 1,)
        Knot fractions ``0 = s_0 < ... < s_N = 1``.
    control : numpy.ndarray (N + 5, n)
        Control points, rad (m for prismatic joints).
    duration : float
        T, s.
    pieces : numpy.ndarray (N, 6, n), optional
        ``d^i q / ds^i`` at the left knot of every piece (normalised time,
        ``i = 0..5``). When given, values and derivatives come from the pieces
        (what the flat NLP solved for: on fine knots control points lose digits
        of the fourth derivative, which they hold as differences over ``h^4``),
        and ``control`` is only the B-spline through them (for warm starts).
    """

    def __init__(self, breakpoints, control, duration: float, pieces=None):
        self.breakpoints = np.asarray(breakpoints, dtype=float)
        self.knots = clamped_knots(self.breakpoints, DEGREE)
        self.control = np.asarray(control, dtype=float)
        self.duration = float(duration)
        self.pieces = None if pieces is None else np.asarray(pieces, dtype=float)
        self._splines = None
        self._motion = None  # the last motion: (model, times bytes, m, result)

    def derivatives(self, t, orders: int = 5):
        """``(q, q', q'', q''', q'''')`` at times ``t`` (s): arrays (K, n), rad/s^r or m/s^r (the
        first ``orders`` of the five)."""
        s = np.clip(np.atleast_1d(np.asarray(t, dtype=float)) / self.duration, 0.0, 1.0)
        if self.pieces is not None:
            return tuple(piece_values(self.breakpoints, self.pieces, s, r) / self.duration**r for r in range(orders))
        if self._splines is None:
            self._splines = derivative_splines(self.knots, DEGREE, self.control, 4)
        return tuple(piece(s) / self.duration**r for r, piece in enumerate(self._splines[:orders]))

    def positions(self, t) -> np.ndarray:
        """``q`` at times ``t`` (s): array (K, n), rad (m for prismatic joints)."""
        return self.derivatives(t, 1)[0]

    def coefficients(self) -> np.ndarray:
        """Taylor coefficients of every piece in its local time ``sigma`` in [0, 1], (N, 6, n)
        (as :func:`interval_coefficients`)."""
        if self.pieces is None:
            return interval_coefficients(self.knots, DEGREE, self.control, self.breakpoints)
        widths = np.diff(self.breakpoints)
        scale = np.array([[w**i / math.factorial(i) for i in range(DEGREE + 1)] for w in widths])
        return self.pieces * scale[:, :, None]

    def taylor_pieces(self) -> np.ndarray:
        """``d^i q / ds^i`` at the left knot of every piece, ``i = 0..5`` (normalised time
        ``s = t / T``, rad): array (N, 6, n), the pieces when given."""
        if self.pieces is not None:
            return self.pieces
        left = self.breakpoints[:-1]
        return np.stack([evaluate(self.knots, DEGREE, self.control, left, i) for i in range(DEGREE + 1)], axis=1)

    def motion(self, model, t, m: float) -> dict:
        """The exact motion at ``t`` (s) with payload ``m`` (kg): q, qd, qdd (rad, /s, /s^2),
        theta, thetad (motor positions and speeds, every joint), thetadd_e (elastic
        motors, rad/s^2) and u (N m); arrays (K, n). The last call's result is kept (the
        verification and the result ask for the same samples); copies are returned."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        key = t.tobytes()
        if self._motion is None or self._motion[0] is not model or self._motion[1] != key or self._motion[2] != m:
            self._motion = (model, key, m, self._motion_at(model, t, m))
        return {name: value.copy() for name, value in self._motion[3].items()}

    def _motion_at(self, model, t, m):
        d = self.derivatives(t)
        if d[0].shape[0] == 1:
            theta_e, thetad_e, thetadd_e, u = (
                np.asarray(v).reshape(1, -1) for v in model.elastic_inverse_full(*(x[0] for x in d), m)
            )
        else:
            theta_e, thetad_e, thetadd_e, u = model.map(model.elastic_inverse_full, *d, m)
        return {
            "q": d[0],
            "qd": d[1],
            "qdd": d[2],
            "theta": model.full_motor(d[0], theta_e),
            "thetad": model.full_motor(d[1], thetad_e),
            "theta_e": theta_e,
            "thetad_e": thetad_e,
            "thetadd_e": thetadd_e,
            "u": u,
        }

    def refined(self, breakpoints) -> "Spline":
        """The same curve on finer breakpoints (knot insertion: exact when they contain ours)."""
        knots = clamped_knots(breakpoints, DEGREE)
        s = interval_samples(breakpoints, DEGREE + 3)
        values = evaluate(self.knots, DEGREE, self.control, s, 0)
        return Spline(breakpoints, fit(knots, DEGREE, s, values), self.duration)
