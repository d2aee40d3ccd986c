"""Meshes of the horizon and the Lagrange polynomials of one interval.

The horizon ``[0, T]`` is cut into ``N`` intervals (fractions
``0 = s_0 < ... < s_N = 1`` of ``T``); each interval carries the local points
``tau_0 = 0 < tau_1 < ... < tau_d = 1`` of its scheme.
"""

from __future__ import annotations

import numpy as np


def lagrange_basis(points: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Lagrange basis polynomials through ``points`` evaluated at ``s``: (len(s), len(points))."""
    s = np.atleast_1d(np.asarray(s, dtype=float))
    out = np.ones((s.size, points.size))
    for j, pj in enumerate(points):
        for r, pr in enumerate(points):
            if r != j:
                out[:, j] *= (s - pr) / (pj - pr)
    return out


def differentiation_matrix(points: np.ndarray) -> np.ndarray:
    """``D[j, r] = L_r'(tau_j)`` for the Lagrange basis through ``points``."""
    d = points.size
    out = np.zeros((d, d))
    for r in range(d):
        coeffs = np.poly1d([1.0])
        for i in range(d):
            if i != r:
                coeffs *= np.poly1d([1.0, -points[i]]) / (points[r] - points[i])
        out[:, r] = np.polyder(coeffs)(points)
    return out


class Mesh:
    """Interval fractions and the absolute point fractions of a transcription."""

    def __init__(self, fractions: np.ndarray, local: np.ndarray):
        self.fractions = np.asarray(fractions, dtype=float)
        self.local = local
        self.N = self.fractions.size - 1
        self.d = local.size - 1
        widths = np.diff(self.fractions)
        s = self.fractions[:-1, None] + widths[:, None] * local[None, 1:]
        self.points = np.concatenate([[0.0], s.ravel()])
        self.widths = widths

    @property
    def P(self) -> int:
        """Number of points."""
        return self.points.size

    def interval_indices(self) -> np.ndarray:
        """Point indices of each interval, (N, d + 1)."""
        return np.arange(self.N)[:, None] * self.d + np.arange(self.d + 1)[None, :]


def refine_fractions(mesh: Mesh, local_error: np.ndarray, violation_ratio: np.ndarray) -> np.ndarray:
    """Split the intervals that violate after re-integration (and their neighbours)
    and those whose local re-integration error is largest."""
    violating = violation_ratio > 1.0
    near = violating.copy()
    near[1:] |= violating[:-1]
    near[:-1] |= violating[1:]
    threshold = max(0.1 * local_error.max(), np.quantile(local_error, 0.6))
    split = near | (local_error >= threshold)
    fractions = [mesh.fractions[0]]
    for k in range(mesh.N):
        a, b = mesh.fractions[k], mesh.fractions[k + 1]
        if split[k]:
            fractions.append(0.5 * (a + b))
        fractions.append(b)
    return np.array(fractions)
