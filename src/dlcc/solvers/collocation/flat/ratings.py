"""The cycle ratings (thermal, gear average; DESIGN section 12) as rows of the flat NLP.

The flat transcription (:mod:`dlcc.solvers.collocation.flat`) carries the instant
ratings (gear peak torque, input speed) as check-point rows. The rules on the whole
cycle are one row per joint and rule, a quadrature of the spline's exact motion:
:data:`GAUSS_POINTS` Gauss-Legendre points in every knot interval (the motion is smooth
within a knot interval, so the rule converges as the knots are refined), the goal pose
held from ``T`` to ``T_c``::

    (T sum_p w_p u_j(s_p)^2 + (T_c - T) g_j(q_goal; m)^2) / (T_c rated_j^2) <= 1
    (T sum_p w_p |tau_out,j(s_p)|^3 + (T_c - T) |g_j(q_goal; m)|^3) / (T_c rated_j^3) <= 1

with ``w_p`` the quadrature weights as fractions of ``T`` and ``T_c = T`` when no
``trajectory.cycle_time`` is given. Each quadrature point's contributions
(:func:`~dlcc.solvers.collocation.flat.cycle_functions`) depend on its knot interval's
variables only, so the rows' Jacobian and Hessian are assembled as the check points'
are (:func:`~dlcc.solvers.collocation.flat.assembly.assembled`), weighted and summed.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp

from dlcc.solvers.collocation.flat.assembly import assembled, sparse_dm

GAUSS_POINTS = 3
"""Quadrature points per knot interval (exact for a quintic integrand)."""


def quadrature(breakpoints) -> tuple:
    """The quadrature points of the cycle rows: ``(points, intervals, weights)`` as fractions
    of T, the knot interval of each and the weights (fractions of T, summing to 1)."""
    b = np.asarray(breakpoints, dtype=float)
    widths = np.diff(b)
    nodes, weights = np.polynomial.legendre.leggauss(GAUSS_POINTS)
    intervals = np.repeat(np.arange(widths.size), GAUSS_POINTS)
    points = b[intervals] + widths[intervals] * np.tile(0.5 * (nodes + 1.0), widths.size)
    return points, intervals, widths[intervals] * np.tile(0.5 * weights, widths.size)


class FlatCycleRows:
    """The cycle rows of one flat NLP, their Jacobian and Hessian (CasADi MX).

    Parameters
    ----------
    model : dlcc.model.Model
    functions : tuple
        :func:`~dlcc.solvers.collocation.flat.cycle_functions` of the model.
    weights : numpy.ndarray (Q,)
        Quadrature weights, fractions of T.
    offsets : numpy.ndarray (Q,)
        Each point's offset from its knot interval's left knot, fraction of T.
    local : numpy.ndarray (Q, width)
        The columns of ``w`` of each point's interval variables.
    scales : numpy.ndarray (Q, width)
        Their scales.
    columns : tuple
        ``(column_block, column_local)`` of the transcription's columns.
    nw : int
        Length of ``w``.
    m_ref : float
        kg per unit of ``w[0]`` (the first knot interval's payload copy).
    cycle_time : float or None
        ``trajectory.cycle_time``, s.
    symbols : tuple
        ``(w, T, k, q_goal)``: the NLP's decision vector and parameters (MX).
    """

    def __init__(self, model, functions, weights, offsets, local, scales, columns, nw, m_ref, cycle_time, symbols):
        fn, jac, hess, plain, layout, _ = functions
        self.model = model
        self.layout = layout
        self.size = len(layout)
        self.weights = np.asarray(weights, dtype=float)
        self.cycle_time = None if cycle_time is None else float(cycle_time)
        self.m_ref = float(m_ref)
        w, duration, stiff, q_goal = symbols
        count = self.weights.size
        self.powers = np.array([2.0 if kind == "thermal" else 3.0 for kind, _ in layout])
        self.joints = [j for _, j in layout]
        self.scale = np.array([float(model.ratings.limits(kind)[j]) for kind, j in layout]) ** self.powers
        inputs = [
            ca.reshape(w[local.ravel().tolist()], local.shape[1], count),
            ca.DM(offsets).T,
            ca.DM(scales.T),
            duration,
            stiff,
        ]
        cycle = duration if self.cycle_time is None else self.cycle_time
        factor = duration / cycle
        dwell = (cycle - duration) / cycle
        m0 = w[0] * self.m_ref
        g0 = model.gravity_torque(q_goal, 0.0)
        g1 = model.gravity_torque(q_goal, 1.0) - g0
        hold = g0[self.joints] + m0 * g1[self.joints]
        g1 = g1[self.joints]
        powers, inv_scale = ca.DM(self.powers), ca.DM(1.0 / self.scale)
        held = ca.fabs(hold) ** powers
        weights_dm = ca.DM(self.weights)
        self.g = (factor * ca.mtimes(fn.map(count, "serial")(*inputs), weights_dm) + dwell * held) * inv_scale
        self.g_plain = (factor * ca.mtimes(plain.map(count, "serial")(*inputs), weights_dm) + dwell * held) * inv_scale
        # Jacobian: the points' (R rows each, point-major) weighted and summed, and the held pose's m
        jp = jac.map(count, "serial")(*inputs)
        rows_all = assembled(jac.sparsity_out(0), local, nw, jp.nz[:], *columns, False)
        r = np.arange(self.size)
        summing = sp.csr_matrix(
            (
                (self.weights[:, None] / self.scale[None, :]).ravel(),
                (np.tile(r, count), (np.arange(count)[:, None] * self.size + r[None, :]).ravel()),
            ),
            shape=(self.size, count * self.size),
        )
        slope = dwell * powers * ca.fabs(hold) ** (powers - 2) * hold * g1 * self.m_ref * inv_scale
        self.jacobian = factor * ca.mtimes(sparse_dm(summing), rows_all) + ca.horzcat(slope, ca.MX(self.size, nw - 1))
        self._hess = (hess, inputs, local, nw, columns, factor, dwell, powers, inv_scale, hold, g1, count)

    def hessian(self, lam):
        """The upper triangle of ``lam . g``'s Hessian in ``w`` (``lam`` the rows' multipliers, MX)."""
        hess, inputs, local, nw, columns, factor, dwell, powers, inv_scale, hold, g1, count = self._hess
        lam_points = ca.mtimes(lam * inv_scale, factor * ca.DM(self.weights).T)
        hp = hess.map(count, "serial")(*inputs, lam_points)
        total = assembled(hess.sparsity_out(0), local, nw, hp.nz[:], *columns, True)
        curvature = (
            ca.dot(lam, dwell * powers * (powers - 1) * ca.fabs(hold) ** (powers - 2) * g1**2 * inv_scale)
            * self.m_ref**2
        )
        return total + ca.MX(ca.Sparsity.triplet(nw, nw, [0], [0]), curvature)

    def values(self, u, tau, m: float, duration: float, hold) -> np.ndarray:
        """The rows from the motor torques ``u`` and gear torques ``tau`` (Q, n) at the
        quadrature points (N m), the payload ``m`` (kg) and the holding torques ``hold``
        (n,, N m): what :meth:`g` is, evaluated with any model's motion."""
        cycle = duration if self.cycle_time is None else self.cycle_time
        out = []
        for (kind, j), power, scale in zip(self.layout, self.powers, self.scale):
            series = u[:, j] if kind == "thermal" else tau[:, j]
            total = duration * (self.weights @ np.abs(series) ** power) + (cycle - duration) * abs(hold[j]) ** power
            out.append(total / cycle / scale)
        return np.array(out)

    def limit_sensitivity(self, lam, g, kind: str, joint: int) -> float:
        """dm*/d(rating) of one cycle row (kg per N m): ``p m_ref lam g / L``."""
        rows = [r for r, (k, j) in enumerate(self.layout) if k == kind and j == joint]
        if not rows:
            return 0.0
        limit = float(self.model.ratings.limits(kind)[joint])
        return float(sum(self.powers[r] * self.m_ref * lam[r] * g[r] / limit for r in rows))

    def cycle_time_sensitivity(self, lam, g, hold) -> float:
        """dm*/dT_c (kg/s) of a given ``trajectory.cycle_time`` (``hold``: the holding
        torques at the solution, N m): a row moves by ``(|h|^p / L^p - row) / T_c``."""
        if self.cycle_time is None:
            return 0.0
        total = 0.0
        for r, (_, j) in enumerate(self.layout):
            total -= lam[r] * (abs(hold[j]) ** self.powers[r] / self.scale[r] - g[r]) / self.cycle_time
        return float(self.m_ref * total)
