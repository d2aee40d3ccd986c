"""Legendre-Gauss-Radau collocation of degree ``d``.

The interval carries ``tau_0 = 0`` and the ``d`` Radau points (``tau_d = 1``);
the state is the Lagrange polynomial through them and satisfies the dynamics
at the Radau points::

    sum_r D_jr x_r = h F_j,   j = 1..d.

The control is the degree-``d`` Lagrange polynomial through the same points.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from dlcc.solvers.collocation.mesh import differentiation_matrix, lagrange_basis

NAME = "radau"


class Radau:
    """The Radau scheme of ``degree`` (1..9) collocation points per interval."""

    name = NAME

    def __init__(self, degree: int):
        self.degree = int(degree)
        self.local = np.append(0.0, np.array(ca.collocation_points(self.degree, "radau")))
        self._dmat = ca.DM(differentiation_matrix(self.local))

    def defects(self, x, f, u, h, x_scale, u_scale):
        """Interval rows (scaled): the collocation conditions at the Radau points."""
        return ca.vertcat(*[(x @ self._dmat[j, :].T - h * f[:, j]) / ca.DM(x_scale) for j in range(1, self.degree + 1)])

    def velocity(self, v, a, h, s: float):
        """Velocities at local time ``s`` in [0, 1]: the interval's Lagrange polynomial."""
        return v @ ca.DM(lagrange_basis(self.local, s)[0])
