"""Hermite-Simpson collocation (separated form, linear control per interval).

::

    x_c = (x_k + x_{k+1}) / 2 + h / 8 (F_k - F_{k+1})
    x_{k+1} = x_k + h / 6 (F_k + 4 F_c + F_{k+1})

with the control linear on each interval, ``u_c = (u_k + u_{k+1}) / 2``
(Betts' variant): a quadratic control overshoots the torque-speed line
between the points wherever the optimal torque has a corner, which the
verification then reports as an envelope violation. Between the points the
velocities follow the Hermite cubic of the interval's end velocities and
accelerations.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

NAME = "hermite-simpson"


class HermiteSimpson:
    """The Hermite-Simpson scheme: local points ``0, 1/2, 1`` of an interval."""

    name = NAME

    def __init__(self, degree: int | None = None):
        self.local = np.array([0.0, 0.5, 1.0])
        self.degree = 0

    def defects(self, x, f, u, h, x_scale, u_scale):
        """Interval rows (scaled): midpoint, Simpson and linear-control conditions.

        Parameters
        ----------
        x, f, u : casadi.SX (rows, 3)
            States, their time derivatives and the controls at the three points.
        h : casadi.SX
            Interval length, s.
        x_scale, u_scale : numpy.ndarray
            Row scales of the state and control conditions.
        """
        mid = (x[:, 0] + x[:, 2]) / 2 + h / 8 * (f[:, 0] - f[:, 2]) - x[:, 1]
        simpson = x[:, 0] + h / 6 * (f[:, 0] + 4 * f[:, 1] + f[:, 2]) - x[:, 2]
        linear_u = (u[:, 1] - (u[:, 0] + u[:, 2]) / 2) / ca.DM(u_scale)
        return ca.vertcat(mid / ca.DM(x_scale), simpson / ca.DM(x_scale), linear_u)

    def velocity(self, v, a, h, s: float):
        """Velocities at local time ``s`` in [0, 1]: the Hermite cubic of the end values."""
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        return h00 * v[:, 0] + h10 * h * a[:, 0] + h01 * v[:, -1] + h11 * h * a[:, -1]
