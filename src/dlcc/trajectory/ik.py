"""Closed-form inverse kinematics of planar 2R and 3R arms (elbow branch by name)."""

from __future__ import annotations

import numpy as np


def _elbow_sign(elbow) -> float:
    if elbow == "down":
        return 1.0
    if elbow == "up":
        return -1.0
    raise ValueError(f"elbow must be 'up' or 'down' (got {elbow!r})")


def analytic_ik_2r(x, y, l1: float, l2: float, elbow: str = "down"):
    """Closed-form inverse kinematics of the planar 2R arm.

    Tool point ``(x, y) = l1 e(theta_1) + l2 e(theta_1 + theta_2)`` with
    ``e(a) = (cos a, sin a)``. With ``r^2 = x^2 + y^2`` (the second seed's
    eqs. 2.17-2.22, written with ``atan2``)::

        cos theta_2 = (r^2 - l1^2 - l2^2) / (2 l1 l2)
        theta_2 = +-acos(cos theta_2)
        theta_1 = atan2(y, x) - atan2(l2 sin theta_2, l1 + l2 cos theta_2)

    Parameters
    ----------
    x, y : array_like
        Tool point in the arm's plane, m.
    l1, l2 : float
        Link lengths (> 0), m.
    elbow : {"down", "up"}
        ``"down"``: ``theta_2 >= 0`` (``theta_1 = beta - alpha``, eq. 2.20);
        ``"up"``: ``theta_2 <= 0``.

    Returns
    -------
    theta_1, theta_2 : numpy.ndarray
        Joint angles, rad, ``theta_1`` in ``(-2 pi, 2 pi)``, ``theta_2`` in ``[-pi, pi]``.

    Raises
    ------
    ValueError
        A point outside the annulus ``|l1 - l2| <= r <= l1 + l2``.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    cos2 = (x**2 + y**2 - l1**2 - l2**2) / (2.0 * l1 * l2)
    if np.any(np.abs(cos2) > 1.0 + 1e-12):
        raise ValueError("point out of reach of the planar 2R arm")
    theta2 = _elbow_sign(elbow) * np.arccos(np.clip(cos2, -1.0, 1.0))
    theta1 = np.arctan2(y, x) - np.arctan2(l2 * np.sin(theta2), l1 + l2 * np.cos(theta2))
    return theta1, theta2


def analytic_ik_3r(x, y, phi, l1: float, l2: float, l3: float, elbow: str = "down"):
    """Closed-form inverse kinematics of the planar 3R arm for a tool orientation ``phi``.

    The wrist point (end of link 2) is ``x_w = x - l3 cos phi``,
    ``y_w = y - l3 sin phi`` (the second seed's eqs. 2.15-2.16); the first two
    joints solve the 2R problem for it (:func:`analytic_ik_2r`) and
    ``theta_3 = phi - theta_1 - theta_2`` (eq. 2.23).

    Parameters
    ----------
    x, y : array_like
        Tool point, m.
    phi : array_like
        Tool orientation ``theta_1 + theta_2 + theta_3``, rad.
    l1, l2, l3 : float
        Link lengths, m.
    elbow : {"down", "up"}
        Sign of ``theta_2`` (see :func:`analytic_ik_2r`).

    Returns
    -------
    theta_1, theta_2, theta_3 : numpy.ndarray
        Joint angles, rad.

    Raises
    ------
    ValueError
        A wrist point out of reach of the first two links.
    """
    phi = np.asarray(phi, dtype=float)
    x_w = np.asarray(x, dtype=float) - l3 * np.cos(phi)
    y_w = np.asarray(y, dtype=float) - l3 * np.sin(phi)
    theta1, theta2 = analytic_ik_2r(x_w, y_w, l1, l2, elbow)
    return theta1, theta2, phi - theta1 - theta2


# ---------------------------------------------------------------- error texts
