"""Symbolic (CasADi SX) kinematics and dynamics of the elastic-joint arm.

Rigid part ``M(q; m) q'' + h(q, q'; m) = tau_link`` comes from the recursive
Newton-Euler algorithm (RNEA), not from Lagrange's equations: RNEA is O(n) in
expression size, so a 6-joint arm builds in milliseconds and the same graph
gives the inverse dynamics, ``M`` (its Jacobian in ``q''``) and ``h`` (``q'' =
0``). Every body's inertia enters linearly through (mass, first moment,
inertia about the body origin), so all quantities are exactly affine in the
payload mass ``m``.

Elastic joints follow Spong's reduced model (DESIGN.md section 1)::

    M q'' + h + S_e (K (q_e - theta) + D (q_e' - theta')) + S_r (J_r q_r'' + B q_r' - u_r) = 0
    J_r theta'' + B theta' + K (theta - q_e) + D (theta' - q_e') = u_e

State ``x = (q, theta_e, q', theta_e')``, control ``u`` (one torque per joint,
N m or N), payload mass ``m`` (kg).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from dlcc.model import numeric
from dlcc.model.chain import Body, Chain, chain_from_dh
from dlcc.model.drives import ratings_of
from dlcc.model.envelope import envelope_bounds, envelope_rows
from dlcc.errors import ProblemError
from dlcc.model.load import TipLoad, point_load, tip_load


def _axis_rotation(axis: np.ndarray, angle):
    """Symbolic rotation about a constant unit ``axis`` by ``angle`` (Rodrigues)."""
    k = ca.DM(axis)
    kx = ca.skew(k)
    return ca.DM.eye(3) + ca.sin(angle) * kx + (1 - ca.cos(angle)) * (kx @ kx)


def time_derivative(expr, variables, derivatives):
    """d expr / dt where each ``variables[i]`` has time derivative ``derivatives[i]``.

    One forward sweep over all variables at once: per-variable sweeps copy the
    expression once per variable (2.5x the instructions for ``tau''`` of a
    six-joint arm).
    """
    return ca.jtimes(expr, ca.vertcat(*variables), ca.vertcat(*derivatives))


def _spd_solve(a, b):
    """``a^-1 b`` for a symmetric positive definite SX matrix, by Cholesky.

    Cheaper than CasADi's symbolic QR (the mass matrix plus rotor inertias is
    SPD), and structural zeros (the motor block is diagonal) stay zeros.
    """
    size = a.shape[0]
    low = [[None] * size for _ in range(size)]
    for i in range(size):
        for j in range(i + 1):
            total = a[i, j] - sum(low[i][k] * low[j][k] for k in range(j))
            low[i][j] = ca.sqrt(total) if i == j else total / low[j][j]
    y = [None] * size
    for i in range(size):
        y[i] = (b[i] - sum(low[i][k] * y[k] for k in range(i))) / low[i][i]
    x = [None] * size
    for i in reversed(range(size)):
        x[i] = (y[i] - sum(low[k][i] * x[k] for k in range(i + 1, size))) / low[i][i]
    return ca.vertcat(*x)


class Model:
    """Elastic-joint arm model: CasADi functions shared by every solver.

    Parameters
    ----------
    chain : dlcc.model.Chain
        Joints base to tip (fixed transform, axis, type, body) from a front
        end: :func:`dlcc.model.chain_from_dh` (DH tables) or a URDF reader.
    drives : sequence of dlcc.problem.Drive
        One drive per chain joint, base to tip.
    tool : sequence of 3 float
        The tool point (TCP) in frame n (the chain's tip frame), m: the point
        the path and the cube refer to.
    gravity : sequence of 3 float
        Gravity in the base (world) frame, m/s^2.
    radius_of_gyration : float
        Without ``load``: the payload is a point mass at ``tool`` with the
        inertia ``m * radius_of_gyration**2 * eye(3)``, m.
    source : str, optional
        File name that starts error messages.
    drive_keys : sequence of str, optional
        Key path of each joint's drive table, for error messages (default
        ``robot.joints[i].drive``).
    load : dlcc.model.load.TipLoad, optional
        The fixed tool (a constant body of the last link) and the payload as
        a rigid body (centre of mass and inertia per kg, tip frame); its
        ``tcp`` replaces ``tool``.

    Attributes
    ----------
    n : int
        Number of joints.
    elastic : numpy.ndarray of bool (n,)
        Which joints are elastic.
    ne : int
        Number of elastic joints.
    nx : int
        State dimension ``2 (n + ne)``.
    stiffness, damping : numpy.ndarray (ne,)
        ``k`` (N m/rad) and ``D`` (N m s/rad) of the elastic joints.
    rotor_inertia, friction : numpy.ndarray (n,)
        ``J_r`` (kg m^2) and ``B`` (N m s/rad) of every joint.
    stall_torque, no_load_speed, torque_limit : numpy.ndarray (n,)
        Drive data, ``nan`` where not given (N m, rad/s, N m).
    ratings : dlcc.model.drives.Ratings
        The thermal and gear ratings on the joint side (DESIGN section 12).

    CasADi functions (all SX): ``inverse_dynamics(q, qd, qdd, m) -> tau_link``,
    ``mass_matrix(q, m)``, ``bias(q, qd, m)``, ``gravity_torque(q, m)``,
    ``frames(q) -> (T_1, ..., T_n)``, ``tool_position(q)``, ``tool_jacobian(q)``,
    ``tool_rotation(q) -> R`` (3x3: the tool frame, axes of the tip frame, in the world),
    ``residual(x, xdot, u, m)`` (implicit dynamics), ``f(x, u, m) -> xdot``,
    ``energy(x, m)``, ``rigid_inverse(q, qd, qdd, m) -> u``,
    ``elastic_inverse(q, q1, q2, q3, q4, m) -> (theta, thetad, u)``.
    """

    def __init__(
        self,
        chain: Chain,
        drives,
        tool,
        gravity,
        radius_of_gyration: float = 0.0,
        source: str | None = None,
        drive_keys=None,
        load: TipLoad | None = None,
    ):
        self.chain = chain
        self.load = point_load(tool, radius_of_gyration) if load is None else load
        self.gravity = np.asarray(gravity, dtype=float)
        self.radius_of_gyration = float(radius_of_gyration)
        n = self.n = self.chain.n
        drives = list(drives)
        if len(drives) != n:
            raise ValueError(f"Model: {len(drives)} drives for a chain of {n} joints")
        self.drive_keys = list(drive_keys) if drive_keys is not None else [f"robot.joints[{i}].drive" for i in range(n)]
        self.elastic = np.array([d.elastic for d in drives], dtype=bool)
        self.elastic_index = np.flatnonzero(self.elastic)
        self.rigid_index = np.flatnonzero(~self.elastic)
        ne = self.ne = int(self.elastic.sum())
        self.nx = 2 * (n + ne)
        self.stiffness = np.array([drives[i].stiffness for i in self.elastic_index], dtype=float)
        self.damping = np.array([drives[i].damping for i in self.elastic_index], dtype=float)
        self.rotor_inertia = np.array([d.rotor_inertia for d in drives], dtype=float)
        self.friction = np.array([d.friction for d in drives], dtype=float)

        def opt(values):
            return np.array([np.nan if v is None else float(v) for v in values])

        self.stall_torque = opt(d.stall_torque for d in drives)
        self.no_load_speed = opt(d.no_load_speed for d in drives)
        self.torque_limit = opt(d.torque_limit for d in drives)
        self.envelope_rows = envelope_rows(self.stall_torque, self.no_load_speed, self.torque_limit)
        self.ratings = ratings_of(drives)
        for i in self.elastic_index:
            if self.rotor_inertia[i] <= 0:
                where = f"{source}: " if source else ""
                raise ProblemError(
                    f"{where}{self.drive_keys[i]}.rotor_inertia: an elastic joint needs a "
                    f"positive rotor inertia, kg m^2 (got {self.rotor_inertia[i]!r})"
                )
        self.tool = np.asarray(self.load.tcp, dtype=float)
        self.tool_body = (self.chain.tip @ np.append(self.tool, 1.0))[:3]
        self._build()

    # ------------------------------------------------------------------ build
    def _kinematics(self, q, qd):
        """Body rotations/positions in the world and body velocities (body frame)."""
        rot = ca.DM.eye(3)
        pos = ca.DM.zeros(3)
        omega = ca.SX.zeros(3)
        vel = ca.SX.zeros(3)
        world, velocities, relative = [], [], []
        for i, joint in enumerate(self.chain.joints):
            r_f = ca.DM(joint.fixed[:3, :3])
            p_f = ca.DM(joint.fixed[:3, 3])
            axis = ca.DM(joint.axis)
            if joint.kind == "revolute":
                r_rel = r_f @ _axis_rotation(joint.axis, q[i] + joint.offset)
                p_rel = p_f
            else:
                r_rel = r_f
                p_rel = p_f + r_f @ axis * (q[i] + joint.offset)
            omega_parent, vel_parent = omega, vel
            vel = r_rel.T @ (vel_parent + ca.cross(omega_parent, p_rel))
            omega = r_rel.T @ omega_parent
            if joint.kind == "revolute":
                omega = omega + axis * qd[i]
            else:
                vel = vel + axis * qd[i]
            pos = pos + rot @ p_rel
            rot = rot @ r_rel
            world.append((rot, pos))
            velocities.append((omega, vel))
            relative.append((r_rel, p_rel))
        return world, velocities, relative

    def _bodies(self, m):
        """(mass, first moment, inertia about origin) per body; the tool and ``m`` kg of
        payload on the last (:class:`dlcc.model.load.TipLoad`)."""
        chain_bodies = [joint.body for joint in self.chain.joints]
        if self.load.has_tool:
            last, tool = chain_bodies[-1], self.load.tool_body(self.chain.tip)
            chain_bodies[-1] = Body(
                last.mass + tool.mass, last.first_moment + tool.first_moment, last.inertia_origin + tool.inertia_origin
            )
        bodies = [[ca.SX(b.mass), ca.SX(ca.DM(b.first_moment)), ca.SX(ca.DM(b.inertia_origin))] for b in chain_bodies]
        unit = self.load.payload_body(self.chain.tip)
        last = bodies[-1]
        bodies[-1] = [last[0] + m, last[1] + m * ca.DM(unit.first_moment), last[2] + m * ca.DM(unit.inertia_origin)]
        return bodies

    def _rnea(self, q, qd, qdd, m, relative):
        n = self.n
        omega = ca.SX.zeros(3)
        domega = ca.SX.zeros(3)
        acc = ca.SX(ca.DM(-self.gravity))
        bodies = self._bodies(m)
        forces, moments = [], []
        for i, joint in enumerate(self.chain.joints):
            r_rel, p_rel = relative[i]
            axis = ca.DM(joint.axis)
            acc = r_rel.T @ (acc + ca.cross(domega, p_rel) + ca.cross(omega, ca.cross(omega, p_rel)))
            omega_in = r_rel.T @ omega
            domega = r_rel.T @ domega
            if joint.kind == "revolute":
                omega = omega_in + axis * qd[i]
                domega = domega + axis * qdd[i] + ca.cross(omega_in, axis * qd[i])
            else:
                omega = omega_in
                acc = acc + axis * qdd[i] + 2 * ca.cross(omega, axis * qd[i])
            mass, first, inertia = bodies[i]
            force = mass * acc + ca.cross(domega, first) + ca.cross(omega, ca.cross(omega, first))
            moment = inertia @ domega + ca.cross(omega, inertia @ omega) + ca.cross(first, acc)
            forces.append(force)
            moments.append(moment)
        tau = [None] * n
        f_next = ca.SX.zeros(3)
        n_next = ca.SX.zeros(3)
        for i in reversed(range(n)):
            if i + 1 < n:
                r_next, p_next = relative[i + 1]
                f_child = r_next @ f_next
                n_child = r_next @ n_next + ca.cross(p_next, f_child)
            else:
                f_child = ca.SX.zeros(3)
                n_child = ca.SX.zeros(3)
            f_next = forces[i] + f_child
            n_next = moments[i] + n_child
            axis = ca.DM(self.chain.joints[i].axis)
            tau[i] = ca.dot(axis, n_next if self.chain.joints[i].kind == "revolute" else f_next)
        return ca.vertcat(*tau)

    def _build(self):
        n, ne = self.n, self.ne
        q = ca.SX.sym("q", n)
        qd = ca.SX.sym("qd", n)
        qdd = ca.SX.sym("qdd", n)
        m = ca.SX.sym("m")
        world, velocities, relative = self._kinematics(q, qd)
        tau = self._rnea(q, qd, qdd, m, relative)
        self.inverse_dynamics = ca.Function(
            "inverse_dynamics", [q, qd, qdd, m], [tau], ["q", "qd", "qdd", "m"], ["tau"]
        )
        mass = ca.jacobian(tau, qdd)
        zero = ca.SX.zeros(n)
        bias = ca.substitute(tau, qdd, zero)
        grav = ca.substitute(bias, qd, zero)
        self.mass_matrix = ca.Function("mass_matrix", [q, m], [ca.substitute(mass, qd, zero)], ["q", "m"], ["M"])
        self.bias = ca.Function("bias", [q, qd, m], [bias], ["q", "qd", "m"], ["h"])
        self.gravity_torque = ca.Function("gravity_torque", [q, m], [grav], ["q", "m"], ["g"])

        frames = []
        for (rot, pos), g in zip(world, self.chain.frame_offsets):
            t_body = ca.vertcat(ca.horzcat(rot, pos), ca.DM([[0, 0, 0, 1]]))
            frames.append(t_body @ ca.DM(g))
        self.frames = ca.Function("frames", [q], frames)
        rot_n, pos_n = world[-1]
        tool = pos_n + rot_n @ ca.DM(self.tool_body)
        self.tool_position = ca.Function("tool_position", [q], [tool], ["q"], ["p"])
        self.tool_jacobian = ca.Function("tool_jacobian", [q], [ca.jacobian(tool, q)], ["q"], ["J"])
        self.tool_rotation = ca.Function("tool_rotation", [q], [rot_n @ ca.DM(self.chain.tip[:3, :3])], ["q"], ["R"])

        # elastic model
        theta = ca.SX.sym("theta", ne)
        thetad = ca.SX.sym("thetad", ne)
        thetadd = ca.SX.sym("thetadd", ne)
        u = ca.SX.sym("u", n)
        x = ca.vertcat(q, theta, qd, thetad)
        xdot = ca.vertcat(qd, thetad, qdd, thetadd)
        xdot_sym = ca.SX.sym("xdot", self.nx)
        e_sel = np.zeros((n, ne))
        e_sel[self.elastic_index, np.arange(ne)] = 1.0
        self._elastic_selector = e_sel
        rigid = (~self.elastic).astype(float)
        k = ca.DM(self.stiffness)
        k_sym = ca.SX.sym("k", ne)
        d = ca.DM(self.damping)
        jr = ca.DM(self.rotor_inertia)
        b = ca.DM(self.friction)
        qe = ca.DM(e_sel.T) @ q
        qde = ca.DM(e_sel.T) @ qd
        spring_k = k_sym * (qe - theta) + d * (qde - thetad)
        r_link = tau + ca.DM(rigid) * (jr * qdd + b * qd - u) + ca.DM(e_sel) @ spring_k
        r_motor = (
            ca.DM(self.rotor_inertia[self.elastic_index]) * thetadd
            + ca.DM(self.friction[self.elastic_index]) * thetad
            - spring_k
            - ca.DM(e_sel.T) @ u
        )
        residual_k = ca.substitute(ca.vertcat(r_link, r_motor), xdot, xdot_sym)
        self.residual_stiffness = ca.Function(
            "residual_stiffness", [x, xdot_sym, u, m, k_sym], [residual_k], ["x", "xdot", "u", "m", "k"], ["r"]
        )
        residual = ca.substitute(ca.vertcat(r_link, r_motor), k_sym, k)
        self.residual = ca.Function(
            "residual", [x, xdot_sym, u, m], [ca.substitute(residual, xdot, xdot_sym)], ["x", "xdot", "u", "m"], ["r"]
        )
        self._residual_expr = (x, xdot, u, m, residual)

        motor_speed = ca.SX(qd)
        motor_position = ca.SX(q)
        for j, i in enumerate(self.elastic_index):
            motor_speed[int(i)] = thetad[j]
            motor_position[int(i)] = theta[j]
        self.motor_speed = ca.Function("motor_speed", [x], [motor_speed], ["x"], ["w"])
        self.motor_position = ca.Function("motor_position", [x], [motor_position], ["x"], ["theta"])

        # energy from body velocities (independent of M)
        kinetic = 0
        potential = 0
        bodies = self._bodies(m)
        g = ca.DM(self.gravity)
        for (rot, pos), (omega, vel), (mass_i, first, inertia) in zip(world, velocities, bodies):
            kinetic += 0.5 * (
                mass_i * ca.dot(vel, vel) + 2 * ca.dot(vel, ca.cross(omega, first)) + ca.dot(omega, inertia @ omega)
            )
            potential -= ca.dot(g, mass_i * pos + rot @ first)
        kinetic += 0.5 * ca.sum1(ca.DM(self.rotor_inertia * rigid) * qd**2)
        kinetic += 0.5 * ca.sum1(ca.DM(self.rotor_inertia[self.elastic_index]) * thetad**2)
        potential += 0.5 * ca.sum1(k * (qe - theta) ** 2)
        self.energy = ca.Function("energy", [x, m], [kinetic + potential], ["x", "m"], ["E"])

        # rigid-model inverse: every joint as if rigid, rotor inertia and friction included
        u_rigid = tau + jr * qdd + b * qd
        self.rigid_inverse = ca.Function("rigid_inverse", [q, qd, qdd, m], [u_rigid], ["q", "qd", "qdd", "m"], ["u"])

        # elastic (flatness) inverse, spring damping assumed zero on elastic joints
        q3 = ca.SX.sym("q3", n)
        q4 = ca.SX.sym("q4", n)
        tau_e = ca.DM(e_sel.T) @ tau
        dtau_e = time_derivative(tau_e, [q, qd, qdd], [qd, qdd, q3])
        ddtau_e = time_derivative(dtau_e, [q, qd, qdd, q3], [qd, qdd, q3, q4])
        th = qe + tau_e / k
        thd = qde + dtau_e / k
        thdd = ca.DM(e_sel.T) @ qdd + ddtau_e / k
        u_el = tau + ca.DM(rigid) * (jr * qdd + b * qd)
        u_el = u_el + ca.DM(e_sel) @ (
            ca.DM(self.rotor_inertia[self.elastic_index]) * thdd + ca.DM(self.friction[self.elastic_index]) * thd
        )
        self.elastic_inverse = ca.Function(
            "elastic_inverse",
            [q, qd, qdd, q3, q4, m],
            [th, thd, u_el],
            ["q", "q1", "q2", "q3", "q4", "m"],
            ["theta", "thetad", "u"],
        )
        self.elastic_inverse_full = ca.Function(
            "elastic_inverse_full",
            [q, qd, qdd, q3, q4, m],
            [th, thd, thdd, u_el],
            ["q", "q1", "q2", "q3", "q4", "m"],
            ["theta", "thetad", "thetadd", "u"],
        )

        self._f = None
        self._symbols = dict(q=q, qd=qd, qdd=qdd, m=m, theta=theta, thetad=thetad, thetadd=thetadd, u=u, x=x, tau=tau)

    # ---------------------------------------------------------------- forward
    @property
    def f(self) -> ca.Function:
        """State equation ``xdot = f(x, u, m)`` (built on first use)."""
        if self._f is None:
            s = self._symbols
            x, u, m = s["x"], s["u"], s["m"]
            _, xdot, _, _, residual = self._residual_expr
            acc = ca.vertcat(s["qdd"], s["thetadd"])
            # residual is affine in the accelerations: A acc + r0 = 0
            a_mat = ca.jacobian(residual, acc)
            r0 = ca.substitute(residual, acc, ca.SX.zeros(acc.shape[0]))
            sol = -_spd_solve(a_mat, r0)
            self._f = ca.Function("f", [x, u, m], [ca.vertcat(s["qd"], s["thetad"], sol)], ["x", "u", "m"], ["xdot"])
        return self._f

    # ----------------------------------------------------------------- helpers
    def split(self, x):
        """``(q, theta_e, qd, thetad_e)`` from states ``x`` of shape (nx,) or (K, nx)."""
        x = np.asarray(x, dtype=float)
        n, ne = self.n, self.ne
        return (x[..., :n], x[..., n : n + ne], x[..., n + ne : 2 * n + ne], x[..., 2 * n + ne :])

    def state(self, q, theta_e=None, qd=None, thetad_e=None) -> np.ndarray:
        """Assemble ``x`` from its parts (missing velocities are zero)."""
        q = np.asarray(q, dtype=float)
        theta_e = q[..., self.elastic_index] if theta_e is None else np.asarray(theta_e, float)
        qd = np.zeros_like(q) if qd is None else np.asarray(qd, float)
        thetad_e = qd[..., self.elastic_index] if thetad_e is None else np.asarray(thetad_e, float)
        return np.concatenate([q, theta_e, qd, thetad_e], axis=-1)

    def full_motor(self, q, theta_e):
        """Motor positions of every joint (``theta = q`` on rigid joints), (..., n)."""
        out = np.array(q, dtype=float, copy=True)
        out[..., self.elastic_index] = theta_e
        return out

    def static_equilibrium(self, q, m: float = 0.0):
        """Motor positions and torques that hold pose ``q`` (rad or m) with payload ``m`` (kg).

        Returns
        -------
        x : numpy.ndarray (nx,)
            Rest state with ``theta_e = q_e + g_e / k``.
        u : numpy.ndarray (n,)
            Holding torques ``u = g(q; m)``, N m.
        """
        q = np.asarray(q, dtype=float)
        g = np.asarray(self.gravity_torque(q, m)).ravel()
        theta_e = q[self.elastic_index] + g[self.elastic_index] / self.stiffness
        return self.state(q, theta_e), g

    def map(self, function: ca.Function, *args):
        """Evaluate ``function`` on K points in one call; time along axis 0.

        A 2-D argument is one row per point, (K, rows). A 1-D argument is per
        point when the input is scalar (K,), otherwise a constant (rows,). A
        scalar is a constant. Returns numpy arrays of shape (K, rows_out).
        """
        arrays = [np.asarray(a, dtype=float) for a in args]
        count = 1
        for k, a in enumerate(arrays):
            if a.ndim == 2 or (a.ndim == 1 and function.size1_in(k) == 1):
                count = a.shape[0]
        rows_of_points = []
        for k, a in enumerate(arrays):
            rows = function.size1_in(k)
            if a.ndim == 2 or (a.ndim == 1 and rows == 1):
                rows_of_points.append(a.reshape(count, rows))
            else:
                rows_of_points.append(np.broadcast_to(a.reshape(1, rows), (count, rows)))
        result = numeric.call(self.mapped(function, count), rows_of_points)
        return result[0] if len(result) == 1 else tuple(result)

    def mapped(self, function: ca.Function, count: int) -> ca.Function:
        """``function.map(count)``, kept with this model: building a map costs about 0.15 ms,
        a solve asks for ~50 (:meth:`map`, and functions whose inputs it cannot lay out)."""
        maps = self.__dict__.setdefault("_maps", {})
        key = (id(function), count)
        found = maps.get(key)
        if found is None or found[0] is not function:
            if len(maps) >= 256:
                maps.clear()
            found = maps[key] = (function, function.map(count))
        return found[1]

    def envelope(self, w):
        """Torque bounds at motor speeds ``w`` (rad/s), shapes (..., n).

        Returns ``(lower, upper)`` in N m: the DC-motor line
        ``-tau_s - tau_s w / w_0 <= u <= tau_s - tau_s w / w_0`` intersected with
        ``|u| <= torque_limit`` (:mod:`dlcc.model.envelope`).
        """
        return envelope_bounds(self.envelope_rows, w)

    def natural_frequency(self) -> np.ndarray:
        """``sqrt(k / J_r)`` of the elastic joints, rad/s (ne,)."""
        return np.sqrt(self.stiffness / self.rotor_inertia[self.elastic_index])


_CACHE: dict = {}


def model_from_robot(robot, gravity, payload, source: str | None = None, tool=None) -> Model:
    """The :class:`Model` of a :class:`dlcc.problem.Robot` carrying ``tool`` and ``payload``.

    The front end follows the robot: its URDF chain (``robot.urdf``, drives
    named ``robot.drives.NAME`` in messages) or its DH table. ``tool`` is a
    :class:`dlcc.problem.Tool` (``None``: no tool, the tool point is
    ``payload.tool``); the load enters through :func:`dlcc.model.load.tip_load`.
    """
    if robot.urdf is not None:
        chain = robot.description.chain
    else:
        chain = chain_from_dh(robot)
    load = tip_load(payload, tool)
    return Model(
        chain,
        [j.drive for j in robot.joints],
        load.tcp,
        gravity,
        payload.radius_of_gyration,
        source=source,
        drive_keys=[robot.drive_key(i) for i in range(robot.n)],
        load=load,
    )


def build_model(problem) -> Model:
    """The :class:`Model` of a problem (cached per robot, gravity, tool and payload)."""
    key = (repr(problem.robot), tuple(problem.gravity), repr(problem.tool), repr(problem.payload))
    model = _CACHE.get(key)
    if model is None:
        model = model_from_robot(problem.robot, problem.gravity, problem.payload, problem.source, problem.tool)
        if len(_CACHE) > 64:
            _CACHE.clear()
        _CACHE[key] = model
    return model
