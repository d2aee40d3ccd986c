"""Clamped B-splines on ``[0, 1]``: knots, basis rows and their derivatives.

A spline of degree ``p`` on the breakpoints ``0 = s_0 < ... < s_N = 1`` has
the clamped knot vector ``(0 x p, s_0, ..., s_N, 1 x p)`` and ``N + p``
control points; with simple interior knots it is ``C^(p-1)``. Derivatives
are with respect to the normalised time ``s = t / T``.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline


def clamped_knots(breakpoints: np.ndarray, degree: int) -> np.ndarray:
    """Knot vector of the clamped spline on ``breakpoints`` (fractions of T, from 0 to 1)."""
    breakpoints = np.asarray(breakpoints, dtype=float)
    return np.concatenate([np.full(degree, breakpoints[0]), breakpoints, np.full(degree, breakpoints[-1])])


def control_count(knots: np.ndarray, degree: int) -> int:
    """Number of control points of a spline with these knots."""
    return knots.size - degree - 1


def basis_rows(knots: np.ndarray, degree: int, s: np.ndarray, order: int) -> np.ndarray:
    """Values of the ``order``-th derivative of every basis function at ``s``.

    Returns
    -------
    numpy.ndarray (len(s), control points)
        ``d^r B_i / ds^r (s_j)``; row ``j`` has at most ``degree + 1`` non-zeros.
    """
    count = control_count(knots, degree)
    spline = BSpline(knots, np.eye(count), degree, extrapolate=False)
    s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), knots[0], knots[-1])
    return np.nan_to_num(spline(s, nu=order))


def evaluate(knots: np.ndarray, degree: int, control: np.ndarray, s: np.ndarray, order: int) -> np.ndarray:
    """``d^r q / ds^r`` at ``s`` of the spline with control points ``control`` (points, n)."""
    spline = BSpline(knots, np.asarray(control, dtype=float), degree, extrapolate=False)
    s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), knots[0], knots[-1])
    return np.nan_to_num(spline(s, nu=order))


def derivative_splines(knots: np.ndarray, degree: int, control: np.ndarray, order: int) -> list:
    """The spline and its derivatives up to ``order`` (in s) as callables of ``s`` in [0, 1]."""
    spline = BSpline(knots, np.asarray(control, dtype=float), degree)
    return [spline] + [spline.derivative(r) for r in range(1, order + 1)]


def interval_coefficients(knots: np.ndarray, degree: int, control: np.ndarray,
                          breakpoints: np.ndarray) -> np.ndarray:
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
        out.append(spline(left, nu=r) * (widths ** r / factorial)[:, None])
    return np.stack(out, axis=1)


def fit(knots: np.ndarray, degree: int, s: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Least-squares control points (points, n) of the spline through ``values`` (K, n) at ``s``."""
    rows = basis_rows(knots, degree, s, 0)
    control, *_ = np.linalg.lstsq(rows, np.asarray(values, dtype=float), rcond=None)
    return control
