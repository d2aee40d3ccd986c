"""The drive ratings (DESIGN section 12) as rows of a state transcription (Hermite-Simpson, Radau).

:class:`RatingRows` is one block of constraint rows appended to the NLP of
:class:`~dlcc.solvers.collocation.transcription.Transcription`, after its own rows:

* the instant rules at every point and halfway between consecutive points (where the
  envelope is checked): ``tau_out_j / peak_j`` and ``w_j / speed_j`` in ``[-1, 1]``, with
  the gear output torque ``tau_out = u - J_r w' - B w`` (the motor acceleration ``w'`` is
  ``q''`` or ``theta_e''``, the motor speed ``w`` is ``q'`` or ``theta_e'``); between the
  points the control and the accelerations are the Lagrange polynomials through the
  interval's points and the velocities the scheme's own interpolant;
* one row per joint and cycle rule, the mean over the cycle by the mesh's quadrature
  (on every interval the integral of the polynomial through its points:
  :func:`dlcc.model.drives.mesh_weights`, Simpson's rule for Hermite-Simpson), with the
  goal pose held from ``T`` to ``T_c``:
  ``(sum_p W_p u_jp^2 + (T_c - T) g_j(q_goal; m)^2) / (T_c rated_j^2) <= 1`` (thermal) and
  ``(sum_p W_p |tau_out,jp|^3 + (T_c - T) |g_j(q_goal; m)|^3) / (T_c rated_j^3) <= 1``
  (gear average). ``W_p`` scales with the duration ``T`` (an NLP parameter), and ``T_c``
  is ``T`` itself when ``trajectory.cycle_time`` is not given.

The rows are one SX function of the whole decision vector with the model's constants
``J_r``, ``B`` and the holding torque's ``g_0``, ``g_1`` (``g = g_0 + m g_1``) as inputs,
so that the sensitivity report can evaluate them with a moved model; its Jacobian and
Hessian are CasADi's, sparse (each point's variables meet only their own, plus ``m``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from dlcc.model.drives import CYCLE_KINDS, INSTANT_KINDS, mesh_weights
from dlcc.solvers.collocation.mesh import lagrange_basis


class RatingRows:
    """The rating rows of one state transcription.

    Parameters
    ----------
    model : dlcc.model.Model
    mesh : dlcc.solvers.collocation.mesh.Mesh
    scheme
        The scheme object (``local``, ``velocity``).
    sizes : tuple of int
        ``(nx, n, na)`` of the transcription's points.
    v_scale : numpy.ndarray (nv,)
        Scales of a point's variables ``(m, x, u, a)``.
    cycle_time : float or None
        ``trajectory.cycle_time``, s (None: the cycle is the motion).

    Attributes
    ----------
    layout : list of tuple
        Per row ``(kind, joint, point, s)``: the rule, the joint, the point (None for a
        cycle row; for a row between points the interval) and the local time ``s``
        between points (None at a point).
    size : int
        Number of rows.
    """

    def __init__(self, model, mesh, scheme, sizes, v_scale, cycle_time):
        self.model = model
        self.mesh = mesh
        self.cycle_time = None if cycle_time is None else float(cycle_time)
        nx, n, na = sizes
        nv = 1 + nx + n + na
        P, N = mesh.P, mesh.N
        ratings = model.ratings
        self.ratings = ratings
        iu, ia = 1 + nx, 1 + nx + n
        ne = model.ne
        # the motor speed and acceleration of every joint among a point's (physical) variables
        speed_row = np.array([1 + n + ne + j for j in range(n)])
        accel_row = np.array([ia + j for j in range(n)])
        for e, j in enumerate(model.elastic_index):
            speed_row[j] = 1 + 2 * n + ne + e
            accel_row[j] = ia + n + e
        self.speed_row, self.accel_row = speed_row, accel_row

        w = ca.SX.sym("w", nv * P)
        duration = ca.SX.sym("T")
        jr, fr = ca.SX.sym("jr", n), ca.SX.sym("b", n)
        g0, g1 = ca.SX.sym("g0", n), ca.SX.sym("g1", n)
        values = ca.reshape(w, nv, P) * ca.repmat(ca.DM(v_scale), 1, P)
        m = values[0, 0]
        u = values[iu:ia, :]
        speed = values[speed_row.tolist(), :]
        accel = values[accel_row.tolist(), :]
        tau = u - ca.repmat(jr, 1, P) * accel - ca.repmat(fr, 1, P) * speed

        rows, layout = [], []
        instant = [(kind, j) for kind in INSTANT_KINDS for j in ratings.joints(kind)]
        for p in range(P):
            for kind, j in instant:
                value = tau[j, p] if kind == "gear-peak" else speed[j, p]
                rows.append(value / float(ratings.limits(kind)[j]))
                layout.append((kind, j, p, None))
        idx = mesh.interval_indices()
        local = scheme.local
        velocity_rows = list(range(1 + n + ne, 1 + nx))
        for k in range(N):
            h = duration * float(mesh.widths[k])
            cols = [int(c) for c in idx[k]]
            for s in 0.5 * (local[:-1] + local[1:]):
                basis = ca.DM(lagrange_basis(local, s)[0])
                u_s = u[:, cols] @ basis
                a_s = values[ia:, cols] @ basis
                v_s = scheme.velocity(values[velocity_rows, cols], values[ia:, cols], h, s)
                state = ca.vertcat(ca.SX.zeros(n + ne), v_s)
                w_s = ca.vertcat(*[state[int(r) - 1] for r in speed_row])
                wd_s = ca.vertcat(*[a_s[int(r) - ia] for r in accel_row])
                tau_s = u_s - jr * wd_s - fr * w_s
                for kind, j in instant:
                    value = tau_s[j] if kind == "gear-peak" else w_s[j]
                    rows.append(value / float(ratings.limits(kind)[j]))
                    layout.append((kind, j, k, float(s)))
        self.instant_rows = len(rows)
        weights = ca.DM(mesh_weights(mesh.fractions, local, 1.0)).T * duration  # (1, P), s
        cycle = duration if self.cycle_time is None else self.cycle_time
        dwell = cycle - duration
        hold = g0 + m * g1
        for kind in CYCLE_KINDS:
            power = 2 if kind == "thermal" else 3
            for j in ratings.joints(kind):
                series = u[j, :] if kind == "thermal" else tau[j, :]
                magnitude = series**2 if power == 2 else ca.fabs(series) ** 3
                held = hold[j] ** 2 if power == 2 else ca.fabs(hold[j]) ** 3
                total = ca.mtimes(weights, magnitude.T) + dwell * held
                rows.append(total / cycle / float(ratings.limits(kind)[j]) ** power)
                layout.append((kind, j, None, None))
        self.layout = layout
        self.size = len(rows)
        expr = ca.vertcat(*rows) if rows else ca.SX(0, 1)
        inputs = [w, duration, jr, fr, g0, g1]
        lam = ca.SX.sym("lam", self.size)
        self.function = ca.Function("rating_rows", inputs, [expr])
        self.jacobian = ca.Function("rating_rows_jac", inputs, [ca.jacobian(expr, w)])
        self.hessian = ca.Function("rating_rows_hess", inputs + [lam], [ca.triu(ca.hessian(ca.dot(lam, expr), w)[0])])
        self.lbg = np.concatenate([-np.ones(self.instant_rows), np.full(self.size - self.instant_rows, -np.inf)])
        self.ubg = np.ones(self.size)

    def constants(self, model, q_goal):
        """The model constants the rows take: ``J_r``, ``B`` (n,) and the holding torque's
        ``g_0`` (N m), ``g_1`` (N m/kg) at ``q_goal`` (numbers, or CasADi expressions of it)."""
        g0 = model.gravity_torque(q_goal, 0.0)
        g1 = model.gravity_torque(q_goal, 1.0) - g0
        return ca.DM(model.rotor_inertia), ca.DM(model.friction), g0, g1

    def rows(self, w, duration, q_goal):
        """The rows, their Jacobian and (a function of the rows' multipliers) the upper
        triangle of their Lagrangian's Hessian, as CasADi expressions of the NLP's ``w``,
        the duration ``T`` and the goal pose ``q_goal``."""
        args = [w, duration, *self.constants(self.model, q_goal)]
        return (self.function(*args), self.jacobian(*args), lambda lam: self.hessian(*args, lam))

    def values(self, model, w, duration: float, q_goal) -> np.ndarray:
        """The rows at a decision vector ``w`` with ``model``'s constants (numbers)."""
        constants = [np.asarray(c, dtype=float).ravel() for c in self.constants(model, np.asarray(q_goal, dtype=float))]
        return np.asarray(self.function(w, duration, *constants)).ravel()

    def indices(self, kind: str, joint: int) -> np.ndarray:
        """The rows of one rule and joint (indices into this block)."""
        return np.array([r for r, (k, j, _, _) in enumerate(self.layout) if k == kind and j == joint], dtype=int)

    def limit_sensitivity(self, lam, g, kind: str, joint: int, m_ref: float) -> float:
        """dm*/d(limit) of one rule and joint from its rows' multipliers ``lam`` and values ``g``
        (this block's), kg per unit of the limit: a row ``v / L^p <= 1`` moves by
        ``-p g / L`` per unit of ``L``, so ``dm*/dL = m_ref p sum(lam g) / L``."""
        rows = self.indices(kind, joint)
        power = {"thermal": 2, "gear-average": 3}.get(kind, 1)
        limit = float(self.ratings.limits(kind)[joint])
        if kind == "gear-input-speed":
            limit = float(self.ratings.max_input_speed[joint])  # the row is N w / max_input_speed
        return float(m_ref * power * np.dot(lam[rows], g[rows]) / limit)

    def cycle_time_sensitivity(self, lam, g, hold, m_ref: float) -> float:
        """dm*/dT_c (kg/s) for a given ``trajectory.cycle_time``: a cycle row ``(S + (T_c - T)
        |h|^p) / (T_c L^p)`` moves by ``(|h|^p / L^p - row) / T_c`` per second of ``T_c``
        (``hold``: the holding torques at the solution, N m, (n,))."""
        if self.cycle_time is None:
            return 0.0
        total = 0.0
        for r in range(self.instant_rows, self.size):
            kind, j, _, _ = self.layout[r]
            power = 2 if kind == "thermal" else 3
            slope = (abs(hold[j]) ** power / float(self.ratings.limits(kind)[j]) ** power - g[r]) / self.cycle_time
            total -= lam[r] * slope
        return float(m_ref * total)
