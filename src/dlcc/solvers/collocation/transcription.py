"""The state transcription: states, controls and accelerations at every point.

Every point of the mesh carries the state ``x = (q, theta_e, q', theta_e')``,
the control ``u`` and the accelerations ``a = (q'', theta_e'')``; ``F = (q',
theta_e', a)`` and the dynamics are imposed implicitly,
``M(q; m) q'' + h + K (q_e - theta) + ... = 0`` (no inverse of ``M``). Also at
every point: the torque-speed line ``|u / tau_s + w / w_0| <= 1`` on the motor
speed ``w``, the torque cap as bounds on ``u``, the cube
``|p_k(q) - p_dk(t)| <= R_p``, the tool's orientation (with
``constraints.orientation``: :func:`dlcc.model.orientation.orientation_point_rows`)
and the joint limits. The scheme (Hermite-Simpson
or Radau, :mod:`.hermite_simpson`, :mod:`.radau`) supplies the interval
conditions and the interpolants between the points. The start is the static
equilibrium at the path's start (``theta_e = q_e + g_e(q; m) / k``, motors
not accelerating, so they hold the payload) and ``settle`` (or point-to-point
mode) adds rest at ``T``. The objective is ``-m / m_ref`` plus a tiny
control-rate penalty that makes the optimal controls unique.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from dlcc.budget import UNLIMITED

from dlcc.model.envelope import torque_speed_line
from dlcc.model.orientation import orientation_point_rows
from dlcc.solvers.collocation.layout import ParameterLayout
from dlcc.solvers.collocation.mesh import Mesh, lagrange_basis
from dlcc.solvers.collocation.nlp import NlpSolver
from dlcc.solvers.collocation.ratings import RatingRows
from dlcc.solvers.collocation.setup import PAYLOAD_UPPER_BOUND

PATH_WEIGHT = 1e3  # path-spread term relative to the control-rate term


class Transcription:
    """The collocation NLP of one problem structure, built once and re-solved.

    Every point ``p`` carries ``v_p = (m, x, u, a) / v_scale``; the payload is
    copied to every point and tied by ``m_{p+1} = m_p``, which keeps the KKT
    matrix banded (one shared ``m`` would couple every point). Parameter
    vector: :class:`ParameterLayout` (R_p, tau_s, w_0, k, T, q_start, q_goal,
    p_d, q_ref, theta_p, R_d). Point rows: dynamics, cube, orientation, envelope.

    Only the point constraints (implicit dynamics, cube, orientation) are nonlinear: the
    defects, the envelope and the boundary conditions are linear in the
    variables. So the constraint Jacobian and the Hessian of the Lagrangian
    are assembled from the derivatives of one point (and one interval),
    computed symbolically once and mapped over the mesh: the build stays cheap
    (no differentiation of the whole graph) and the evaluation is as fast as a
    fully expanded SX graph.
    """

    def __init__(
        self,
        model,
        mesh: Mesh,
        scheme,
        mode: str,
        settle: bool,
        cube_axes: tuple,
        line_joints: tuple,
        scales: dict,
        limits: tuple,
        cap: np.ndarray,
        regularization: float,
        ipopt: dict,
        orientation: str | None = None,
        cycle_time: float | None = None,
    ):
        self.model = model
        self.mesh = mesh
        self.scheme = scheme
        self.mode = mode
        self.settle = settle
        self.cube_axes = cube_axes
        self.line_joints = line_joints
        self.orientation = orientation
        n, ne, nx = model.n, model.ne, model.nx
        na = n + ne
        self.nz = nx + n + na
        self.nv = nv = 1 + self.nz
        self.sizes = (nx, n, na)
        P, N, d = mesh.P, mesh.N, mesh.d
        self.m_ref = scales["m"]
        self.z_scale = np.concatenate([scales["x"], scales["u"], scales["a"]])
        self.v_scale = v_scale = np.concatenate([[self.m_ref], self.z_scale])
        self.u_scale = scales["u"]
        iu = 1 + nx
        ia = 1 + nx + n

        self.layout = ParameterLayout(n, ne, P)
        p = ca.MX.sym("p", self.layout.size)
        part = self.layout.split(p)
        r_p, stall, speed, stiff = part["deflection"], part["stall_torque"], part["no_load_speed"], part["stiffness"]
        duration, q_start, q_goal = part["duration"], part["q_start"], part["q_goal"]
        p_des = ca.reshape(part["tool_desired"], 3, P)
        q_ref = ca.reshape(part["q_reference"], n, P)
        r_des = ca.reshape(part["orientation_desired"], 9, P)

        w = ca.MX.sym("w", nv * P)
        vs = ca.reshape(w, nv, P)

        # ---- one point, in scaled variables
        v = ca.SX.sym("v", nv)
        ks = ca.SX.sym("k", ne)
        ts = ca.SX.sym("ts", n)
        w0 = ca.SX.sym("w0", n)
        pd = ca.SX.sym("pd", 3)
        rps = ca.SX.sym("rp")
        rd = ca.SX.sym("rd", 9)
        thp = ca.SX.sym("thp")
        v_phys = v * ca.DM(v_scale)
        m_sx, xs, us, as_ = v_phys[0], v_phys[1:iu], v_phys[iu:ia], v_phys[ia:]
        xdot = ca.vertcat(xs[n + ne :], as_)
        residual = model.residual_stiffness(xs, xdot, us, m_sx, ks)
        row_scale = np.concatenate([self.u_scale, self.u_scale[model.elastic_index]])
        self.row_scale = row_scale
        self.x_scale = scales["x"]
        rows = [residual / ca.DM(row_scale)]
        tool = model.tool_position(xs[:n])
        rows += [(tool[axis] - pd[axis]) / rps for axis in cube_axes]
        if orientation is not None:
            rows.append(orientation_point_rows(model, xs[:n], rd, thp))
        motor = model.motor_speed(xs)
        rows += [torque_speed_line(us[j], motor[j], ts[j], w0[j]) for j in line_joints]
        rows = ca.vertcat(*rows)
        point_args = [v, ks, ts, w0, pd, rps, rd, thp]
        lam = ca.SX.sym("lam", rows.numel())
        point_fn = ca.Function("point", point_args, [rows])
        point_jac = ca.Function("point_jac", point_args, [ca.jacobian(rows, v)])
        point_hess = ca.Function("point_hess", point_args + [lam], [ca.triu(ca.hessian(ca.dot(lam, rows), v)[0])])

        n_res, n_env, n_ori = na, len(line_joints), int(orientation is not None)
        n_cube = rows.numel() - n_res - n_env - n_ori
        self.point_rows = (n_res, n_env, n_cube)
        self.n_orientation_rows = n_ori
        self.n_point_rows = nr = rows.numel()
        point_lb = np.concatenate([np.zeros(n_res), -np.ones(n_cube + n_ori + n_env)])
        point_ub = np.concatenate([np.zeros(n_res), np.ones(n_cube + n_ori + n_env)])
        point_in = [vs, stiff, stall, speed, p_des, r_p, r_des, part["orientation"]]
        g_point = point_fn.map(P, "serial")(*point_in)

        # ---- one interval (linear in its points' variables)
        vk = ca.SX.sym("vk", nv, d + 1)
        hk = ca.SX.sym("h")
        zk = ca.diag(ca.DM(v_scale)) @ vk
        xk, uk, ak = zk[1:iu, :], zk[iu:ia, :], zk[ia:, :]
        big_f = ca.vertcat(xk[n + ne :, :], ak)
        x_sc = ca.DM(scales["x"])
        defects = scheme.defects(xk, big_f, uk, hk, scales["x"], self.u_scale)
        payload_tie = vk[0, 1:] - vk[0, :-1]
        between, self.between_layout = self._between_points(
            model, scheme, xk[n + ne :, :], ak, uk, hk, ts, w0, line_joints, cap
        )
        interval_rows = ca.vertcat(defects, payload_tie.T, between)
        interval_args = [ca.vec(vk), hk, ts, w0]
        interval_fn = ca.Function("interval", interval_args, [interval_rows])
        interval_jac = ca.Function("interval_jac", interval_args, [ca.jacobian(interval_rows, ca.vec(vk))])
        idx = mesh.interval_indices()
        columns = [int(i) for i in idx.ravel()]
        v_blocks = ca.reshape(vs[:, columns], nv * (d + 1), N)
        h_all = duration * ca.DM(mesh.widths).T
        interval_in = [v_blocks, h_all, stall, speed]
        g_interval = interval_fn.map(N, "serial")(*interval_in)
        self.interval_rows = ni = interval_rows.numel()
        self.interval_equalities = n_eq = defects.numel() + d
        self.cap = np.asarray(cap, dtype=float)
        interval_lb = np.concatenate([np.zeros(n_eq), -np.ones(between.numel())])
        interval_ub = np.concatenate([np.zeros(n_eq), np.ones(between.numel())])

        # ---- boundary conditions (linear)
        first = vs[:, 0] * ca.DM(v_scale)
        last = vs[:, P - 1] * ca.DM(v_scale)
        x0 = first[1:iu]
        g0 = model.gravity_torque(q_start, first[0])
        e_idx = [int(i) for i in model.elastic_index]
        theta_eq = q_start[e_idx] + g0[e_idx] / stiff if ne else ca.MX(0, 1)
        # static equilibrium: at rest with the motors not accelerating, so they hold the
        # payload (u = g); the elastic links' accelerations then vanish by themselves
        held = [int(j) for j in model.rigid_index] + [n + e for e in range(ne)]
        bounds = [
            ca.vertcat(x0[:n] - q_start, x0[n : n + ne] - theta_eq, x0[n + ne :]) / x_sc,
            first[ia:][held] / ca.DM(scales["a"][held]),
        ]
        if settle or mode == "point-to-point":
            bounds.append(last[1 + n + ne : iu] / ca.DM(scales["x"][n + ne :]))
            bounds.append(last[ia:] / ca.DM(scales["a"]))
        if mode == "point-to-point":
            bounds.append((last[1 : 1 + n] - q_goal) / ca.DM(scales["x"][:n]))
        g_bound = ca.vertcat(*bounds)

        g = ca.vertcat(ca.vec(g_point), ca.vec(g_interval), g_bound)
        self.lbg = np.concatenate([np.tile(point_lb, P), np.tile(interval_lb, N), np.zeros(g_bound.numel())])
        self.ubg = np.concatenate([np.tile(point_ub, P), np.tile(interval_ub, N), np.zeros(g_bound.numel())])
        # ---- the drive ratings (DESIGN section 12): a block of their own after every other row
        self.rating_rows, self.rating_offset, rating_derivatives = None, g.numel(), None
        if model.ratings.any:
            self.rating_rows = RatingRows(model, mesh, scheme, self.sizes, v_scale, cycle_time)
            g_rating, jac_rating, hess_rating = self.rating_rows.rows(w, duration, q_goal)
            g = ca.vertcat(g, g_rating)
            self.lbg = np.concatenate([self.lbg, self.rating_rows.lbg])
            self.ubg = np.concatenate([self.ubg, self.rating_rows.ubg])
            rating_derivatives = (jac_rating, hess_rating)

        # ---- objective: payload plus tiny control-rate and path-spread terms
        dt = np.diff(mesh.points)
        weights = np.zeros(P)
        weights[:-1] += 0.5 * dt
        weights[1:] += 0.5 * dt
        vq = ca.SX.sym("vq", nv, P)
        qr = ca.SX.sym("qr", n, P)
        du = ca.diff(vq[iu:ia, :], 1, 1)
        rate = ca.sum2(ca.sum1(du**2) / ca.DM(dt).T)
        spread = ca.sum2(
            ca.sum1(((vq[1 : 1 + n, :] * ca.DM(v_scale[1 : 1 + n]) - qr) / ca.DM(scales["x"][:n])) ** 2)
            * ca.DM(weights).T
        )
        penalty = -vq[0, 0] + regularization * (rate + PATH_WEIGHT * spread)
        objective_fn = ca.Function("objective", [ca.vec(vq), ca.vec(qr)], [penalty])
        hess_objective = ca.evalf(ca.substitute(ca.hessian(penalty, ca.vec(vq))[0], ca.vec(qr), ca.DM.zeros(n * P)))
        objective = objective_fn(w, ca.vec(q_ref))

        nlp = {"x": w, "p": p, "f": objective, "g": g}
        cache = assembled_derivatives(
            w,
            p,
            g,
            g_bound,
            point_jac,
            point_hess,
            point_in,
            interval_jac,
            interval_in,
            hess_objective,
            (nv, d, P, N, nr, ni),
            rating_derivatives,
        )
        self.nlp = nlp
        self.derivatives = cache
        self.nlp_solver = NlpSolver(nlp, cache, ipopt, payload_scale=self.m_ref)

        # variable bounds
        lbv = np.full((nv, P), -np.inf)
        ubv = np.full((nv, P), np.inf)
        lbv[0, :] = 0.0
        ubv[0, :] = PAYLOAD_UPPER_BOUND / self.m_ref
        for i, lim in enumerate(limits):
            if lim is not None:
                lbv[1 + i, :] = lim[0] / v_scale[1 + i]
                ubv[1 + i, :] = lim[1] / v_scale[1 + i]
        for j in range(n):
            if np.isfinite(cap[j]):
                lbv[iu + j, :] = -cap[j] / v_scale[iu + j]
                ubv[iu + j, :] = cap[j] / v_scale[iu + j]
        self.lbx = lbv.ravel(order="F")
        self.ubx = ubv.ravel(order="F")

    @staticmethod
    def _between_points(model, scheme, v, a, u, h, ts, w0, line_joints, cap):
        """Envelope rows between the points, on the scheme's own interpolants.

        The control is the Lagrange polynomial through the interval's points;
        the velocities are the Hermite cubic (Hermite-Simpson) or the Lagrange
        polynomial (Radau). Checked halfway between consecutive points.
        Returns the rows and, per row, ``(local time, kind, joint)``.
        """
        n = model.n
        local = scheme.local
        rows, layout = [], []
        for s in 0.5 * (local[:-1] + local[1:]):
            u_s = u @ ca.DM(lagrange_basis(local, s)[0])
            v_s = scheme.velocity(v, a, h, s)
            w_s = model.motor_speed(ca.vertcat(ca.SX.zeros(model.nx - v_s.numel()), v_s))
            for j in line_joints:
                rows.append(torque_speed_line(u_s[j], w_s[j], ts[j], w0[j]))
                layout.append((s, "torque-speed", j))
            for j in range(n):
                if np.isfinite(cap[j]):
                    rows.append(u_s[j] / cap[j])
                    layout.append((s, "torque-limit", j))
        return (ca.vertcat(*rows) if rows else ca.SX(0, 1)), layout

    def model_rows(self, model, w: np.ndarray, p: np.ndarray):
        """The constraint rows that hold the model's constants, evaluated with ``model``.

        At the decision vector ``w`` and NLP parameters ``p``, with ``model``
        (this structure with other inertias, drives or tool, e.g. one
        parameter moved): the implicit dynamics and the cube rows at every
        point and the initial equilibrium ``theta_e = q_e + g_e(q; m) / k``.
        With drive ratings, their rows too (:class:`RatingRows`: the gear torque holds
        ``J_r`` and ``B``, the holding torque the masses). The other rows hold no model
        constant (the torque caps are handled by the sensitivities on their own).
        Returns ``(index into g (R,), values (R,))``.
        """
        n, ne = model.n, model.ne
        nx = self.sizes[0]
        P, N = self.mesh.P, self.mesh.N
        values = np.asarray(w, dtype=float).reshape(self.nv, P, order="F") * self.v_scale[:, None]
        m, x, u, a = values[0], values[1 : 1 + nx], values[1 + nx : 1 + nx + n], values[1 + nx + n :]
        part = self.layout.split(np.asarray(p, dtype=float))
        k = np.asarray(part["stiffness"], dtype=float)
        xdot = np.vstack([x[n + ne :], a])
        residual = model.map(model.residual_stiffness, x.T, xdot.T, u.T, m, np.tile(k, (P, 1))) / self.row_scale
        desired = np.asarray(part["tool_desired"]).reshape(3, P, order="F").T
        tool = model.map(model.tool_position, x[:n].T)
        cube = (tool[:, list(self.cube_axes)] - desired[:, list(self.cube_axes)]) / part["deflection"]
        rows = np.hstack([residual, cube])
        index = (np.arange(P)[:, None] * self.n_point_rows + np.arange(rows.shape[1])[None, :]).ravel()
        values_out = [rows.ravel()]
        if ne:
            e = model.elastic_index
            g0 = np.asarray(model.gravity_torque(part["q_start"], m[0])).ravel()[e]
            theta_eq = np.asarray(part["q_start"])[e] + g0 / k
            index = np.concatenate([index, P * self.n_point_rows + N * self.interval_rows + n + np.arange(ne)])
            values_out.append((x[n : n + ne, 0] - theta_eq) / self.x_scale[n : n + ne])
        if self.rating_rows is not None:
            index = np.concatenate([index, self.rating_offset + np.arange(self.rating_rows.size)])
            values_out.append(self.rating_rows.values(model, w, float(part["duration"]), part["q_goal"]))
        return index, np.concatenate(values_out)

    def rating_sensitivity(self, sol, kind: str, joint: int) -> float:
        """dm*/d(rating) of one joint's rule, kg per unit (:meth:`RatingRows.limit_sensitivity`)."""
        rows = slice(self.rating_offset, self.rating_offset + self.rating_rows.size)
        return self.rating_rows.limit_sensitivity(
            np.asarray(sol["lam_g"])[rows], np.asarray(sol["g"])[rows], kind, joint, self.m_ref
        )

    def cycle_time_sensitivity(self, sol, model, p) -> float:
        """dm*/dT_c (kg/s) of a given ``trajectory.cycle_time`` (:meth:`RatingRows.cycle_time_sensitivity`)."""
        part = self.layout.split(np.asarray(p, dtype=float))
        m = self.unpack(sol["x"])[1]
        hold = np.asarray(model.gravity_torque(part["q_goal"], m)).ravel()
        rows = slice(self.rating_offset, self.rating_offset + self.rating_rows.size)
        return self.rating_rows.cycle_time_sensitivity(
            np.asarray(sol["lam_g"])[rows], np.asarray(sol["g"])[rows], hold, self.m_ref
        )

    def pack(self, z: np.ndarray, m: float) -> np.ndarray:
        """Decision vector from physical ``z = (x, u, a)`` (nz, P) and ``m`` (kg)."""
        values = np.vstack([np.full((1, z.shape[1]), m), z])
        return (values / self.v_scale[:, None]).ravel(order="F")

    def unpack(self, w: np.ndarray):
        """Physical ``z`` (nz, P) and ``m`` (kg, at the first point) from the decision vector."""
        values = np.asarray(w, dtype=float).reshape(self.nv, self.mesh.P, order="F") * self.v_scale[:, None]
        return values[1:], float(values[0, 0])

    def parameters(self, model, problem, path, duration: float, t_points: np.ndarray) -> np.ndarray:
        """The parameter vector ``p`` of :class:`ParameterLayout` for this problem."""
        return self.layout.of_problem(model, problem, path, duration, t_points)

    def solve(
        self,
        params: np.ndarray,
        w0: np.ndarray,
        lam_x0=None,
        lam_g0=None,
        budget=UNLIMITED,
        allowance: int | None = None,
    ):
        """Run the NLP solver from ``w0`` within ``budget``; returns (solution dict, stats dict).
        ``allowance`` guards a warm start (:meth:`dlcc.solvers.collocation.nlp.NlpSolver.solve`)."""
        args = dict(x0=w0, p=params, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        return self.nlp_solver.solve(args, lam_x0, lam_g0, budget, allowance=allowance)


def assembled_derivatives(
    w, p, g, g_bound, point_jac, point_hess, point_in, interval_jac, interval_in, hess_objective, sizes, ratings=None
):
    """IPOPT's ``cache`` of a state transcription: the constraint Jacobian and the
    Lagrangian Hessian assembled from one point's and one interval's derivatives.

    Parameters
    ----------
    w, p : casadi.MX
        Decision and parameter vectors.
    g, g_bound : casadi.MX
        All constraints (point rows, interval rows, boundary rows in that order) and
        the boundary rows alone (linear, differentiated whole).
    point_jac, point_hess, interval_jac : casadi.Function
        One point's Jacobian and upper-triangular Lagrangian Hessian, one interval's
        Jacobian, each in that block's scaled variables.
    point_in, interval_in : list
        Their mapped inputs over the ``P`` points and ``N`` intervals.
    hess_objective : casadi.DM
        The objective's constant Hessian.
    sizes : tuple of int
        ``(nv, d, P, N, n_point_rows, n_interval_rows)``.
    ratings : tuple, optional
        The rating rows' Jacobian (MX) and a function of their multipliers giving their
        Hessian's upper triangle (:meth:`RatingRows.rows`); the rows come last in ``g``.
    """
    nv, d, P, N, nr, ni = sizes
    jp = point_jac.map(P, "serial")(*point_in)
    jac_point = ca.diagcat(*ca.horzsplit(jp, nv))
    ji = interval_jac.map(N, "serial")(*interval_in)
    ji_blocks = ca.horzsplit(ji, nv * (d + 1))
    left = ca.diagcat(*[b[:, : nv * d] for b in ji_blocks])
    right = ca.diagcat(*[ca.horzcat(ca.MX(ni, nv * (d - 1)), b[:, nv * d :]) for b in ji_blocks])
    jac_interval = ca.horzcat(left, ca.MX(N * ni, nv)) + ca.horzcat(ca.MX(N * ni, nv), right)
    jac_g = ca.vertcat(jac_point, jac_interval, ca.jacobian(g_bound, w))
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", g.numel())
    hp = point_hess.map(P, "serial")(*point_in, ca.reshape(lam_g[: P * nr], nr, P))
    hess = ca.diagcat(*ca.horzsplit(hp, nv)) + lam_f * ca.triu(ca.DM(hess_objective))
    if ratings is not None:
        jac_rating, hess_rating = ratings
        jac_g = ca.vertcat(jac_g, jac_rating)
        hess = hess + hess_rating(lam_g[jac_g.size1() - jac_rating.size1() :])
    return {
        "nlp_jac_g": ca.Function("nlp_jac_g", [w, p], [g, jac_g], ["x", "p"], ["g", "jac_g_x"]),
        "nlp_hess_l": ca.Function(
            "nlp_hess_l", [w, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]
        ),
    }
