"""The flat transcription (DESIGN section 7): a quintic spline of ``q(t)`` and ``m``, nothing else.

Spong's model without spring damping is flat in the link coordinates: given
``q`` and its derivatives up to ``q''''`` the motors follow
``theta_e = q_e + tau_e(q, q', q''; m) / k`` and need
``u = tau + J_r theta'' + B theta'`` (rigid joints: ``theta = q``). So the NLP
is written over a quintic spline of ``q`` on the knot intervals of
``solver.nodes`` and the payload ``m``; ``theta``, the motor speed
``w = theta'`` and ``u`` are algebraic. No ODE is discretised: every spline
is a motion the elastic arm performs exactly under its own ``u(t)``.

The spline has degree 5 (:data:`DEGREE`): ``u`` contains ``q''''`` (through
``theta''``), and degree 5 with simple knots is the lowest whose ``q''''`` is
continuous, so ``u`` is continuous (piecewise quintic ``q``, piecewise linear
``q''''``). A higher degree would smooth ``u`` further but is not needed by
the envelope, which only has to hold pointwise. The NLP carries each piece
by its derivatives at its left knot, tied by linear C4 rows
(:class:`FlatTranscription`); results are handed on as the equivalent
clamped B-spline (:class:`~dlcc.solvers.collocation.flat.bspline.Spline`).

Constraints at check points (:data:`CHECKS` per knot interval plus the
end, and any point the dense check adds): the torque-speed line in
``[-1, 1]``, the torque caps, the cube ``|p(q) - p_d| <= R_p`` and the joint
limits of the joints the solve asks for
(:func:`~dlcc.solvers.collocation.flat.refine.limit_joints_near`). Start:
static equilibrium with motors at rest, ``q(0) = q_start`` and
``q'..q''''(0) = 0``; ``settle`` and point-to-point: the same derivatives
vanish at ``T`` (and ``q(T) = q_goal`` in point-to-point). The first knot
interval (and the last, at rest) is graded (:func:`~dlcc.solvers.collocation.flat.refine.initial_breakpoints`).
Objective: ``-m / m_ref``, no regulariser.

The Jacobian and the Hessian of the Lagrangian are assembled from one check
point's symbolic derivatives in the variables of its knot interval
``z = (m_k, D_k)`` (``y = (q, q', .., q'''', m)`` is linear in them, the
point's offset an input), mapped over the check points and scattered into the
columns of ``w``: a constant sparse map of nonzeros, each point's Hessian
added into its interval's block. (Derivatives in ``y`` times the constant
basis rows ``S``, ``y = S w``, needed six times the constants and built the
NLP about twice as slowly.)

This module is the NLP of one structure (knots, check points); the solve
that dense-checks, refines the knots and verifies is
:mod:`dlcc.solvers.collocation.flat.refine`.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import scipy.sparse as sp
from scipy.interpolate import make_lsq_spline

from dlcc.budget import UNLIMITED
from dlcc.model import numeric
from dlcc.model.drives import CYCLE_KINDS, INSTANT_KINDS
from dlcc.model.flat import require_flat
from dlcc.model.orientation import ORIENTATION_WEIGHT
from dlcc.solvers.collocation.flat import bspline, points
from dlcc.solvers.collocation.flat.assembly import assembled, sparse_dm
from dlcc.solvers.collocation.flat.bspline import DEGREE
from dlcc.solvers.collocation.flat.points import cycle_functions, point_functions
from dlcc.solvers.collocation.flat.ratings import FlatCycleRows, quadrature
from dlcc.solvers.collocation.flat.sensitivity import ModelRows
from dlcc.solvers.collocation.layout import ParameterLayout, orientation_kind
from dlcc.solvers.collocation.nlp import NlpSolver, ipopt_options
from dlcc.solvers.collocation.setup import PAYLOAD_UPPER_BOUND, line_joints

NAME = "flat"
CHECKS = np.array([0.0, 0.25, 0.5, 0.75])  # check points per knot interval (fractions of it)

# IPOPT defaults of this scheme (before [solver.ipopt]). fast_step_computation trusts MUMPS' solution of
# the KKT system and skips the residual check and iterative refinement of each step: on the shipped and
# benchmark problems the same m* (within 3e-4 relative) in as many or fewer iterations, and faster. Not used
# by Hermite-Simpson, whose point-to-point refinement it sent to a much finer mesh.
IPOPT_DEFAULTS = {"fast_step_computation": "yes"}


class Flat:
    """The flat scheme (``solver.scheme = "flat"``); ``local`` are its check points with the end."""

    name = NAME

    def __init__(self, degree: int | None = None):
        self.degree = DEGREE
        self.local = np.append(CHECKS, 1.0)


# ------------------------------------------------------------------ the NLP


class FlatTranscription(ModelRows):
    """The flat NLP of one structure (breakpoints, check points), built once and re-solved.

    The spline is carried as its pieces: on knot interval ``k`` (width
    ``h_k``, a fraction of T) the decision variables are the derivatives
    ``D_ki = d^i q / ds^i (s_k+)``, ``i = 0..5`` (normalised time), so
    ``d^r q / ds^r (s_k + sigma h_k) = sum_{i >= r} D_ki (sigma h_k)^(i-r) / (i-r)!``
    and linear rows make ``q..q''''`` continuous at every knot (a quintic
    B-spline with simple knots, exactly). Unlike B-spline control points,
    whose differences move ``q''''`` by ``1/h^4``, these variables have a
    physical scale that does not depend on the knot width (:func:`derivative_scales`),
    which keeps the KKT matrix of fine splines conditioned.

    Decision vector ``w = (m_0, .., m_{N-1}) / m_ref, D_0 / D_scale, ..)``
    (``D_k`` ordered ``(i, joint)``): the payload is copied to every knot
    interval and tied by ``m_{k+1} = m_k``, which keeps the KKT matrix banded.
    Parameter vector: :class:`ParameterLayout` with one "point" per check point
    (``p_d`` and ``q_ref`` there).

    Parameters
    ----------
    model : dlcc.model.Model
    breakpoints : numpy.ndarray (N + 1,)
        Knot fractions of T.
    checks : numpy.ndarray (P,)
        Check-point fractions of T (sorted, in [0, 1]).
    mode : str
    settle : bool
    cube_axes, line_joints : tuple of int
    scales : dict
        ``x`` (positions first, rad) and ``m`` (kg) of :func:`scales_of`.
    limits : tuple
        Joint limits per joint or None, rad (rows at the check points).
    cap : numpy.ndarray (n,)
        Torque caps, N m (nan where none).
    ipopt : dict
    duration : float
        T, s (sets the derivative scales with the spring frequencies).
    budget : dlcc.budget.Budget
        Its deadline stops gcc (:class:`dlcc.budget.TimeLimit`) on a model's first build.
    """

    def __init__(
        self,
        model,
        breakpoints,
        checks,
        mode,
        settle,
        cube_axes,
        line_joints,
        scales,
        limits,
        cap,
        ipopt,
        duration: float = 1.0,
        budget=UNLIMITED,
        orientation=None,
        cycle_time: float | None = None,
    ):
        require_flat(model, 'solver.scheme = "flat"', None)
        self.model = model
        self.breakpoints = np.asarray(breakpoints, dtype=float)
        self.checks = np.asarray(checks, dtype=float)
        self.mode, self.settle = mode, settle
        self.cube_axes, self.line_joints = cube_axes, line_joints
        self.orientation = orientation
        self.cap = np.asarray(cap, dtype=float)
        self.limit_joints = tuple(j for j, lim in enumerate(limits) if lim is not None)
        n, ne = model.n, model.ne
        P = self.P = self.checks.size
        self.m_ref = float(scales["m"])
        c_scale = np.asarray(scales["x"][:n], dtype=float)
        self.N = N = self.breakpoints.size - 1
        self.widths = widths = np.diff(self.breakpoints)
        self.interval_of = np.clip(np.searchsorted(self.breakpoints, self.checks, side="right") - 1, 0, N - 1)
        self.d_scale = derivative_scales(model, c_scale, widths, duration)  # (N, 6, n)
        self.v_scale = np.concatenate([np.full(N, self.m_ref), self.d_scale.ravel()])
        nw = self.v_scale.size

        self.layout = ParameterLayout(n, ne, P)
        p = ca.MX.sym("p", self.layout.size)
        part = self.layout.split(p)
        r_p, stall, speed, stiff = part["deflection"], part["stall_torque"], part["no_load_speed"], part["stiffness"]
        duration_p, q_start, q_goal = part["duration"], part["q_start"], part["q_goal"]
        p_des = ca.reshape(part["tool_desired"], 3, P)
        r_des = ca.reshape(part["orientation_desired"], 9, P)

        # ---- one check point
        point_fn, point_jac, point_hess, self.row_layout, point_plain, knot = point_functions(
            model, mode, cube_axes, line_joints, self.cap, limits, budget, orientation
        )
        self.n_point_rows = nr = point_fn.size1_out(0)
        self.point_fn = point_fn
        self.limits = limits

        # ---- at every check point: its interval's variables z = w[columns], offset and scales
        self.basis = self._basis_matrix()
        local = self._local_columns()
        offsets = self.checks - self.breakpoints[self.interval_of]
        w = ca.MX.sym("w", nw)
        inputs = [
            ca.reshape(w[local.ravel().tolist()], local.shape[1], P),
            ca.DM(offsets).T,
            ca.DM(self.v_scale[local].T),
            duration_p,
            stiff,
            stall,
            speed,
            p_des,
            r_p,
            r_des,
            part["orientation"],
        ]
        g_point = point_fn.map(P, "serial")(*inputs)
        g_plain = point_plain.map(P, "serial")(*inputs)

        # ---- linear rows: continuity at the knots, rest at the start (and end), goal
        g_lin = ca.mtimes(sparse_dm(self._linear_rows()), w)
        start_scale = ca.DM(self.d_scale[0, 0])
        g_lin_rows = [g_lin, w[1:N] - w[: N - 1], w[N : N + n] - q_start / start_scale]
        if mode == "point-to-point":
            end = self._end_rows(0)
            g_lin_rows.append(ca.mtimes(sparse_dm(end), w) - q_goal / start_scale)
        g_bound = ca.vertcat(*g_lin_rows)

        g = ca.vertcat(ca.vec(g_point), g_bound)
        g_differentiated = ca.vertcat(ca.vec(g_plain), g_bound)
        self.lbg = np.concatenate([-np.ones(P * nr), np.zeros(g_bound.numel())])
        self.ubg = np.concatenate([np.ones(P * nr), np.zeros(g_bound.numel())])
        objective = -w[0]
        columns = (self._column_block(), self._column_local())

        # ---- the cycle ratings (thermal, gear average): one row per joint and rule, after the rest
        self.cycle_rows, self.cycle_offset = None, g.numel()
        if model.ratings.cycle:
            q_points, q_intervals, q_weights = quadrature(self.breakpoints)
            q_local = self._columns_of(q_intervals)
            self.quadrature_basis = self._basis_matrix(q_points, q_intervals)
            self.cycle_rows = FlatCycleRows(
                model,
                cycle_functions(model, budget),
                q_weights,
                q_points - self.breakpoints[q_intervals],
                q_local,
                self.v_scale[q_local],
                columns,
                nw,
                self.m_ref,
                cycle_time,
                (w, duration_p, stiff, q_goal),
            )
            g = ca.vertcat(g, self.cycle_rows.g)
            g_differentiated = ca.vertcat(g_differentiated, self.cycle_rows.g_plain)
            self.lbg = np.concatenate([self.lbg, np.full(self.cycle_rows.size, -np.inf)])
            self.ubg = np.concatenate([self.ubg, np.ones(self.cycle_rows.size)])

        # ---- derivatives: one point's in its z, mapped, scattered into w's columns
        jp = point_jac.map(P, "serial")(*inputs)
        rows_j, cols_j = point_jac.sparsity_out(0).get_triplet()
        zero_at_knot = np.array([not knot.has_nz(r, c) for r, c in zip(rows_j, cols_j)], dtype=bool)
        dropped = np.outer(offsets == 0.0, zero_at_knot).ravel()  # the structural zeros at knots
        linear_jacobian = ca.Function("flat_linear_jacobian", [w, p], [ca.jacobian(g_bound, w)])
        linear = linear_jacobian(np.zeros(nw), np.zeros(p.numel()))  # constant: the rows are affine
        jac_g = assembled(point_jac.sparsity_out(0), local, nw, jp.nz[:], *columns, False, dropped, linear)
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", g.numel())
        hp = point_hess.map(P, "serial")(*inputs, ca.reshape(lam_g[: P * nr], nr, P))
        hess = assembled(point_hess.sparsity_out(0), local, nw, hp.nz[:], *columns, True)
        if self.cycle_rows is not None:
            jac_g = ca.vertcat(jac_g, self.cycle_rows.jacobian)
            hess = hess + self.cycle_rows.hessian(lam_g[self.cycle_offset :])

        # IPOPT evaluates the compiled rows (nlp_g); CasADi differentiates the plain ones for
        # lam_p (parameter_multipliers) instead of compiling the reverse of the compiled rows
        self.nlp = {"x": w, "p": p, "f": objective, "g": g_differentiated}
        self.derivatives = {
            "nlp_g": ca.Function("nlp_g", [w, p], [g], ["x", "p"], ["g"]),
            "nlp_jac_g": ca.Function("nlp_jac_g", [w, p], [g, jac_g], ["x", "p"], ["g", "jac_g_x"]),
            "nlp_hess_l": ca.Function(
                "nlp_hess_l", [w, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]
            ),
        }
        self.nlp_solver = NlpSolver(self.nlp, self.derivatives, ipopt, parameter_multipliers=False)
        self._lam_p = None
        self._dense = {}  # dense_rows' mapped point functions, per samples per interval
        self.lbx = np.concatenate([np.zeros(N), np.full(nw - N, -np.inf)])
        self.ubx = np.concatenate([np.full(N, PAYLOAD_UPPER_BOUND / self.m_ref), np.full(nw - N, np.inf)])

    def _column_block(self) -> np.ndarray:
        """The knot interval of every column of ``w``: ``m_k`` and ``D_k`` belong to interval ``k``."""
        n, N = self.model.n, self.N
        return np.concatenate([np.arange(N), np.repeat(np.arange(N), 6 * n)])

    def _column_local(self) -> np.ndarray:
        """Every column's number among its interval's ``6 n + 1`` (``m_k`` first, then ``D_k`` in
        the order of ``w``)."""
        n, N = self.model.n, self.N
        return np.concatenate([np.zeros(N, dtype=np.int64), np.tile(1 + np.arange(6 * n), N)])

    def _local_columns(self) -> np.ndarray:
        """The columns of ``w`` of every check point's interval variables ``z``: array
        (P, 6 n + 1), ``m_k`` first, then ``D_k`` in the order of ``w``."""
        return self._columns_of(self.interval_of)

    def _columns_of(self, k) -> np.ndarray:
        """The columns of ``w`` of the variables ``z`` of knot intervals ``k`` (array (K,)):
        array (K, 6 n + 1)."""
        n = self.model.n
        return np.concatenate([k[:, None], self._index(k, 0, 0)[:, None] + np.arange(6 * n)[None, :]], axis=1)

    def _index(self, k, i, a):
        """Position in ``w`` of ``D_ki`` of joint ``a``."""
        n = self.model.n
        return self.N + (np.asarray(k) * 6 + np.asarray(i)) * n + np.asarray(a)

    def _taylor(self, k, x, r):
        """Entries of ``d^r q / ds^r`` at ``x`` (fractions of T) past the left knot of pieces ``k``
        (arrays (K,)): columns into ``w`` and weights, arrays (K, n, 6 - r), so that the
        derivative of joint ``a`` is ``sum(weights[j, a] * w[columns[j, a]])``."""
        k = np.atleast_1d(np.asarray(k))[:, None, None]
        x = np.atleast_1d(np.asarray(x, dtype=float))[:, None, None]
        i = np.arange(r, 6)[None, None, :]
        a = np.arange(self.model.n)[None, :, None]
        powers = np.concatenate([x**j / math.factorial(j) for j in range(6 - r)], axis=2)
        weights = powers * self.d_scale[k, i, a]
        return np.broadcast_to(self._index(k, i, a), weights.shape), weights

    def _basis_matrix(self, points=None, intervals=None) -> sp.csc_matrix:
        """``S`` with ``y_j = S_j w``: rows ``(d^r q / ds^r (s_j), m)`` per check point (or per
        point of ``points``, fractions of T, in knot ``intervals``)."""
        n = self.model.n
        ny = 5 * n + 1
        k = self.interval_of if intervals is None else np.asarray(intervals)
        points = self.checks if points is None else np.asarray(points, dtype=float)
        P = points.size
        local = points - self.breakpoints[k]  # sigma h_k, a fraction of T
        rows, cols, vals = [], [], []
        for r in range(5):
            c, v = self._taylor(k, local, r)
            rows.append(
                np.broadcast_to(
                    (np.arange(P) * ny)[:, None, None] + r * n + np.arange(n)[None, :, None], c.shape
                ).ravel()
            )
            cols.append(c.ravel())
            vals.append(v.ravel())
        rows.append(np.arange(P) * ny + 5 * n)
        cols.append(k)
        vals.append(np.full(P, self.m_ref))
        out = sp.csc_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(P * ny, self.v_scale.size)
        )
        out.eliminate_zeros()
        return out

    def _end_rows(self, r) -> sp.csr_matrix:
        """Rows giving ``d^r q / ds^r (s = 1)`` in units of the first interval's ``D_scale`` of order ``r``."""
        n = self.model.n
        c, v = self._taylor(self.N - 1, self.widths[-1], r)
        v = v / self.d_scale[0, r][None, :, None]
        rows = np.broadcast_to(np.arange(n)[None, :, None], c.shape)
        return sp.csr_matrix((v.ravel(), (rows.ravel(), c.ravel())), shape=(n, self.v_scale.size))

    def _linear_rows(self) -> sp.csc_matrix:
        """Rows (equal to zero) of C4 continuity at the interior knots and rest at the start (and end).

        Continuity row ``(k, r, a)`` (number ``(5 k + r) n + a``): ``D_{k+1,r}`` equals the
        order-``r`` derivative of piece ``k`` at its right end, in units of ``D_{k+1,r}``'s scale.
        """
        n, N = self.model.n, self.N
        k = np.arange(N - 1)
        rows, cols, vals = [], [], []
        for r in range(5):
            row = (5 * k[:, None] + r) * n + np.arange(n)[None, :]  # (N - 1, n)
            scale = self.d_scale[k + 1, r]  # (N - 1, n)
            rows += [row.ravel(), np.broadcast_to(row[:, :, None], (N - 1, n, 6 - r)).ravel()]
            c, v = self._taylor(k, self.widths[:-1], r)
            cols += [self._index(k[:, None] + 1, r, np.arange(n)[None, :]).ravel(), c.ravel()]
            vals += [np.ones(row.size), (-v / scale[:, :, None]).ravel()]
        count = 5 * n * (N - 1)
        rest = count + np.arange(4 * n)
        rows.append(rest)
        cols.append(self._index(0, 1 + np.arange(4)[:, None], np.arange(n)[None, :]).ravel())
        vals.append(np.ones(4 * n))
        blocks = [
            sp.csr_matrix(
                (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                shape=(count + 4 * n, self.v_scale.size),
            )
        ]
        if self.settle or self.mode == "point-to-point":
            blocks += [self._end_rows(r) for r in range(1, 5)]
        return sp.vstack(blocks).tocsc()

    def pack(self, control: np.ndarray, m: float) -> np.ndarray:
        """Decision vector from B-spline control points (N + 5, n) on these knots and ``m`` (kg)."""
        d = bspline.Spline(self.breakpoints, control, 1.0).taylor_pieces()
        return np.concatenate([np.full(self.N, m), d.ravel()]) / self.v_scale

    def unpack(self, w: np.ndarray):
        """B-spline control points (N + 5, n), ``m`` (kg) and the pieces (N, 6, n) from ``w``.

        The pieces are continuous to the solver's tolerance; the spline through
        them (least squares on ``DEGREE + 3`` samples per piece) is the same curve.
        """
        values = np.asarray(w, dtype=float) * self.v_scale
        d = values[self.N :].reshape(self.N, 6, self.model.n)
        sigma = np.linspace(0.0, 1.0, DEGREE + 3)[:-1]
        s = np.append((self.breakpoints[:-1, None] + self.widths[:, None] * sigma[None, :]).ravel(), 1.0)
        q = bspline.piece_values(self.breakpoints, d, s, 0)
        knots = bspline.clamped_knots(self.breakpoints, DEGREE)
        return make_lsq_spline(s, q, knots, DEGREE).c, float(values[0]), d

    def parameters(self, model, problem, path, duration: float, t=None) -> np.ndarray:
        """The parameter vector ``p`` of :class:`ParameterLayout` at the check points
        (``t``, s, is accepted for the shared interface and must be those points)."""
        return self.layout.of_problem(model, problem, path, duration, self.checks * duration)

    def dense_rows(
        self, params: np.ndarray, spline, m: float, count: int, tool_desired, rotation_desired=None
    ) -> np.ndarray:
        """The check-point rows (each within ``[-1, 1]`` when it holds) between the check points.

        On ``spline`` (on this transcription's knots) with payload ``m``
        (kg), at ``count`` evenly spaced samples of every knot interval and
        the end (:func:`~dlcc.solvers.collocation.flat.bspline.interval_samples`
        with ``count + 1``), with the NLP parameters ``params`` (R_p, tau_s,
        w_0, k, T, theta_p), the desired tool points there, ``tool_desired``
        (N count + 1, 3), m (unused without cube rows), and the desired tool
        frames, ``rotation_desired`` (N count + 1, 3, 3; unused without
        orientation rows). The same (compiled)
        function as at the check points, given each piece's derivatives at its
        left knot (unit scales) and each sample's offset from it
        (:func:`point_functions`), mapped over the samples of an interval and
        over the intervals. Returns an array (N count + 1, rows) in
        :attr:`row_layout`'s order.
        """
        if spline.breakpoints.shape != self.breakpoints.shape or not np.array_equal(
            spline.breakpoints, self.breakpoints
        ):
            raise ValueError("dense_rows: the spline is on other knots than the transcription")
        part = self.layout.split(np.asarray(params, dtype=float))
        n, N = self.model.n, self.N
        z = np.concatenate([np.full((N, 1), float(m)), spline.taylor_pieces().reshape(N, 6 * n)], axis=1)
        offsets = self.widths[:, None] * np.linspace(0.0, 1.0, count + 1)[None, :-1]
        desired = np.asarray(tool_desired, dtype=float)
        if rotation_desired is None:
            frames = np.tile(np.eye(3).ravel(), (desired.shape[0], 1))
        else:
            frames = np.asarray(rotation_desired, dtype=float).transpose(0, 2, 1).reshape(-1, 9)
        constants = [
            np.ones(6 * n + 1),
            part["duration"],
            part["stiffness"],
            part["stall_torque"],
            part["no_load_speed"],
        ]
        inside = numeric.call(
            self._dense_map(count),
            [z, offsets, *constants, desired[:-1], part["deflection"], frames[:-1], part["orientation"]],
        )[0]
        end = numeric.call(
            self.point_fn,
            [z[-1], self.widths[-1], *constants, desired[-1], part["deflection"], frames[-1], part["orientation"]],
        )[0]
        return np.vstack([inside, end])

    def _dense_map(self, count: int) -> ca.Function:
        """The point function mapped over ``count`` offsets of one interval (its variables
        and the constants shared), then over the intervals (kept per ``count``)."""
        if count not in self._dense:
            fn = self.point_fn  # inputs z x c T k tau_s w_0 p_d R_p R_d theta_p
            inner = fn.map(f"{fn.name()}_interval", "serial", count, [0, 2, 3, 4, 5, 6, 8, 10], [])
            self._dense[count] = inner.map(f"{fn.name()}_dense", "serial", self.N, [2, 3, 4, 5, 6, 8, 10], [])
        return self._dense[count]

    def row_units(self, params: np.ndarray) -> np.ndarray:
        """What one unit of each row is: R_p (m) for the cube, tau_s (N m) for a torque-speed
        line, u_max (N m) for a torque cap, the rating (N m, rad/s) for a gear peak or input
        speed row, half the range (rad or m) for a joint limit, theta_p (rad) for the
        orientation (whose excess is not linear in the row:
        :func:`~dlcc.solvers.collocation.flat.verify.orientation_excess`): (rows,)."""
        part = self.layout.split(np.asarray(params, dtype=float))
        out = []
        for kind, j in self.row_layout:
            if kind == "cube":
                out.append(float(part["deflection"]))
            elif kind == "torque-speed":
                out.append(float(part["stall_torque"][j]))
            elif kind == "torque-limit":
                out.append(float(self.cap[j]))
            elif kind == "orientation":
                out.append(float(part["orientation"]))
            elif kind in INSTANT_KINDS:
                out.append(float(self.model.ratings.limits(kind)[j]))
            else:
                out.append(0.5 * (self.limits[j][1] - self.limits[j][0]))
        return np.array(out)

    def rating_sensitivity(self, sol, kind: str, joint: int) -> float:
        """dm*/d(rating) of one joint's rule (kg per N m or per rad/s): from its check-point
        rows ``v / L`` (``m_ref sum(lam g) / L``, L the gear's ``max_input_speed`` for the
        speed rows ``N w / max_input_speed``) or its cycle row."""
        if kind in CYCLE_KINDS:
            rows = slice(self.cycle_offset, self.cycle_offset + self.cycle_rows.size)
            return self.cycle_rows.limit_sensitivity(sol["lam_g"][rows], sol["g"][rows], kind, joint)
        rows = [r for r, (k, j) in enumerate(self.row_layout) if k == kind and j == joint]
        index = (np.arange(self.P)[:, None] * self.n_point_rows + np.asarray(rows, dtype=int)[None, :]).ravel()
        ratings = self.model.ratings
        limit = ratings.max_input_speed[joint] if kind == "gear-input-speed" else ratings.limits(kind)[joint]
        return float(self.m_ref * np.dot(sol["lam_g"][index], sol["g"][index]) / float(limit))

    def cycle_time_sensitivity(self, sol, model, p) -> float:
        """dm*/dT_c (kg/s) of a given ``trajectory.cycle_time``, from the cycle rows."""
        if self.cycle_rows is None:
            return 0.0
        part = self.layout.split(np.asarray(p, dtype=float))
        m = float(np.asarray(sol["x"])[0] * self.m_ref)
        hold = np.asarray(model.gravity_torque(part["q_goal"], m)).ravel()
        rows = slice(self.cycle_offset, self.cycle_offset + self.cycle_rows.size)
        return self.cycle_rows.cycle_time_sensitivity(sol["lam_g"][rows], sol["g"][rows], hold)

    def parameter_multipliers(self, w, params, lam_g) -> np.ndarray:
        """``lam_p`` at a solution ``(w, lam_g)`` of this NLP with parameters ``params``.

        CasADi's convention, ``lam_p = -(dg/dp)^T lam_g`` (the objective holds no
        parameter), from the reverse derivative of the plain rows, built on first
        use. :meth:`solve` leaves it out (NaN): a flat solve needs it for its last
        NLP only (its sensitivities), and in CasADi's virtual machine it costs
        1.9 ms on the two-link arm at 195 check points, 51-54 ms on the PUMA 560 at 300.
        """
        if self._lam_p is None:
            lam = ca.MX.sym("lam_g", self.nlp["g"].numel())
            self._lam_p = ca.Function(
                "flat_lam_p", [self.nlp["x"], self.nlp["p"], lam], [-ca.jtimes(self.nlp["g"], self.nlp["p"], lam, True)]
            )
        return np.asarray(self._lam_p(w, params, lam_g)).ravel()

    def solve(
        self,
        params,
        w0,
        lam_x0=None,
        lam_g0=None,
        budget=UNLIMITED,
        resolve: bool = False,
        allowance: int | None = None,
    ):
        """Run IPOPT from ``w0`` within ``budget``; returns (solution dict, stats dict), without
        ``lam_p`` (:meth:`parameter_multipliers`).
        ``resolve``: the multipliers are the previous NLP's on the same knots, with zeros
        at the check points added since; ``allowance`` guards a warm start
        (:meth:`NlpSolver.solve`)."""
        args = dict(x0=w0, p=params, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        return self.nlp_solver.solve(args, lam_x0, lam_g0, budget=budget, resolve=resolve, allowance=allowance)


def derivative_scales(model, position_scale, widths, duration: float) -> np.ndarray:
    """Scales of the variables ``D_ki`` (normalised time): array (N, 6, n).

    With ``Omega = T omega_max`` (the fastest spring in normalised time; 1 for
    a rigid arm) the scale of ``d^i q / ds^i`` is ``x_scale Omega^((i-2)/2)``
    for ``i >= 3`` and ``x_scale`` below. The fifth derivative is scaled by
    ``1 / h_k`` more, so that ``D_k5 h_k`` moves the fourth derivative across
    the interval as much as ``D_k4`` does. The scales shape IPOPT's path, and
    the NLP has local optima: on the three-link arm of the tests the scale
    ``Omega^(i-2)`` (the motor moving the fourth derivative by ``omega^2``
    times the accelerations) converged to 1.2204 kg and ``Omega^((i-2)/2)`` to
    1.2833 kg (88 intervals; Hermite-Simpson 1.2842 kg); on the two-link arm
    both give the same payloads.
    """
    freq = model.natural_frequency() if model.ne else np.array([])
    omega = max(1.0, float(duration) * float(np.max(freq))) if freq.size else 1.0
    orders = np.array([omega ** (0.5 * max(0, i - 2)) for i in range(5)])
    base = np.asarray(position_scale, dtype=float)[None, :] * orders[:, None]  # (5, n)
    widths = np.asarray(widths, dtype=float)
    fifth = base[4][None, :] / widths[:, None]
    return np.concatenate([np.broadcast_to(base, (widths.size, 5, base.shape[1])), fifth[:, None, :]], axis=1)


def flat_binding(tr: FlatTranscription, sol, duration: float) -> dict:
    """The check-point row with the largest multiplier (rows are normalised): kind, joint, time;
    or a cycle rating's row (its multiplier counted ``p`` times for a row ``v / L^p``, no time)."""
    nr = tr.n_point_rows
    weights = np.array([ORIENTATION_WEIGHT if kind == "orientation" else 1.0 for kind, _ in tr.row_layout])
    lam = np.abs(sol["lam_g"][: tr.P * nr].reshape(tr.P, nr)) * weights
    cycle = tr.cycle_rows
    if cycle is not None:
        lam_c = np.abs(sol["lam_g"][tr.cycle_offset : tr.cycle_offset + cycle.size]) * cycle.powers
        if lam_c.max(initial=0.0) > lam.max(initial=0.0):
            kind, joint = cycle.layout[int(np.argmax(lam_c))]
            return {"kind": kind, "joint": int(joint), "time_s": None}
    if nr == 0:
        return {"kind": None, "joint": None, "time_s": None}
    k, r = np.unravel_index(int(np.argmax(lam)), lam.shape)
    kind, joint = tr.row_layout[r]
    return {"kind": kind, "joint": None if joint is None else int(joint), "time_s": float(tr.checks[k] * duration)}


# ------------------------------------------------------------------ one NLP per structure, cached

_CACHE: dict = {}


def flat_transcription(
    model, problem, breakpoints, checks, cube_axes, scales, limit_joints=None, budget=UNLIMITED
) -> FlatTranscription:
    """The cached flat NLP of this structure, built on first use.

    ``limit_joints`` (joint indices) are the joints whose limits get rows at
    the check points; None: every joint with limits. Raises
    :class:`dlcc.budget.TimeLimit` when ``budget``'s deadline passes while
    gcc compiles the model's check-point functions.
    """
    s = problem.solver
    limits = tuple(
        j.limits if limit_joints is None or i in limit_joints else None for i, j in enumerate(problem.robot.joints)
    )
    line = line_joints(model)
    ipopt = ipopt_options(s.mode, s.max_iter, s.tolerance, s.ipopt, IPOPT_DEFAULTS)
    duration = float(problem.trajectory.duration)
    key = (
        id(model),
        points.JIT,
        duration,
        tuple(np.round(breakpoints, 14)),
        tuple(np.round(checks, 14)),
        s.mode,
        problem.constraints.settle,
        cube_axes,
        line,
        tuple(scales["x"][: model.n]),
        scales["m"],
        limits,
        tuple(np.nan_to_num(model.torque_limit, nan=-1.0)),
        tuple(sorted(ipopt.items())),
        orientation_kind(problem),
        problem.trajectory.cycle_time,
    )
    tr = _CACHE.get(key)
    if tr is None or tr.model is not model:
        tr = FlatTranscription(
            model,
            breakpoints,
            checks,
            s.mode,
            problem.constraints.settle,
            cube_axes,
            line,
            scales,
            limits,
            model.torque_limit,
            ipopt,
            duration,
            budget,
            orientation_kind(problem),
            problem.trajectory.cycle_time,
        )
        if len(_CACHE) > 32:
            _CACHE.clear()
        _CACHE[key] = tr
    return tr


def uniform_checks(breakpoints) -> np.ndarray:
    """The regular check points: :data:`CHECKS` of every knot interval and ``s = 1``."""
    b = np.asarray(breakpoints, dtype=float)
    inner = b[:-1, None] + np.diff(b)[:, None] * CHECKS[None, :]
    return np.concatenate([inner.ravel(), [1.0]])
