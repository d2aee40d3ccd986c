"""Task-space paths: the tool path given, joint motion by inverse kinematics."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from dlcc.model.chain import rpy_rotation
from dlcc.model.dynamics import time_derivative
from dlcc.model.orientation import angular_jacobian, rotation_error, tool_angles, turning_directions
from dlcc.problem import ProblemError
from dlcc.problem.plausibility import arm_reach, reach_terms

from dlcc.trajectory.ik import analytic_ik_2r
from dlcc.trajectory.paths import (
    Path,
    REACH_TOLERANCE,
    SINGULAR_TOLERANCE,
    _CHECK_SAMPLES,
    _NEWTON_ITERATIONS,
    _NEWTON_TOLERANCE,
    _UNWRAP_SAMPLES,
    _number,
    _point,
    _reach_suspects,
    _time,
)


def _circle_basis(normal):
    n_hat = np.asarray(normal, dtype=float)
    n_hat = n_hat / np.linalg.norm(n_hat)
    reference = np.array([1.0, 0.0, 0.0])
    e1 = reference - (reference @ n_hat) * n_hat
    if np.linalg.norm(e1) < 1e-9:
        reference = np.array([0.0, 1.0, 0.0])
        e1 = reference - (reference @ n_hat) * n_hat
    e1 = e1 / np.linalg.norm(e1)
    return e1, np.cross(n_hat, e1)


def _desired_function(trajectory, label: str) -> ca.Function:
    """``t -> (p_d, p_d', ..., p_d'''')`` as a CasADi SX Function (m, m/s, ...)."""
    t = ca.SX.sym("t")
    T = float(trajectory.duration)
    if trajectory.timing == "quintic":
        tau = t / T
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
    elif trajectory.timing == "linear":
        s = t / T
    else:
        raise ProblemError(f"{label}: trajectory.timing: must be 'quintic' or 'linear' (got {trajectory.timing!r})")

    def vector(name, value):
        if value is None:
            raise ProblemError(f"{label}: trajectory.{name}: missing for shape = {trajectory.shape!r}")
        value = np.asarray(value, dtype=float).ravel()
        if value.shape != (3,):
            raise ProblemError(f"{label}: trajectory.{name}: must have 3 entries, m (got {list(value)})")
        return ca.DM(value)

    shape = trajectory.shape
    if shape == "polynomial":
        coordinates = []
        for name in ("x", "y", "z"):
            coefficients = getattr(trajectory, name)
            if coefficients is None or len(coefficients) == 0:
                raise ProblemError(f"{label}: trajectory.{name}: missing coefficient list, m")
            coordinates.append(sum(float(c) * t**k for k, c in enumerate(coefficients)))
        p = ca.vertcat(*coordinates)
    elif shape == "line" or shape is None:
        names = ("from", "to") if shape == "line" else ("start", "goal")
        ends = (trajectory.from_, trajectory.to) if shape == "line" else (trajectory.start, trajectory.goal)
        a, b = (vector(name, value) for name, value in zip(names, ends))
        p = a + (b - a) * s
    elif shape == "circle":
        center = vector("center", trajectory.center)
        if trajectory.radius is None or not trajectory.radius > 0:
            raise ProblemError(f"{label}: trajectory.radius: must be > 0, m (got {trajectory.radius!r})")
        normal = np.asarray(vector("normal", trajectory.normal)).ravel()
        if np.linalg.norm(normal) == 0.0:
            raise ProblemError(f"{label}: trajectory.normal: must be a non-zero vector (got {list(normal)})")
        e1, e2 = _circle_basis(normal)
        angle = float(trajectory.start_angle) + 2 * math.pi * float(trajectory.turns) * s
        p = center + float(trajectory.radius) * (ca.cos(angle) * ca.DM(e1) + ca.sin(angle) * ca.DM(e2))
    else:
        raise ProblemError(f"{label}: trajectory.shape: must be 'polynomial', 'line' or 'circle' (got {shape!r})")
    derivatives = [p]
    for _ in range(4):
        derivatives.append(ca.jacobian(derivatives[-1], t))
    return ca.Function("desired", [t], derivatives)


# ---------------------------------------------------------------- task basis
def _sample_poses(robot, seed, count: int = 24) -> np.ndarray:
    rng = np.random.default_rng(0)
    low, high = [], []
    for joint in robot.joints:
        if joint.limits is not None:
            low.append(joint.limits[0])
            high.append(joint.limits[1])
        elif joint.type == "revolute":
            low.append(-math.pi)
            high.append(math.pi)
        else:
            low.append(-1.0)
            high.append(1.0)
    poses = rng.uniform(low, high, size=(count, robot.n))
    return np.vstack([seed, poses])


def _task_basis(model, poses, label: str):
    """Orthonormal bases of the task directions the arm can and cannot move in.

    Returns ``(P, P0)``, (3, r) and (3, 3 - r). Coordinate axes are used when
    the Jacobian rows of the dropped directions vanish at every sampled pose.
    """
    stacked = np.hstack([np.asarray(model.tool_jacobian(q)) for q in poses])
    scale = max(np.abs(stacked).max(), 1e-300)
    row_norm = np.abs(stacked).max(axis=1)
    zero_rows = row_norm <= 1e-12 * scale
    u, sigma, _ = np.linalg.svd(stacked)
    rank = int(np.sum(sigma > 1e-9 * sigma[0]))
    if rank == 0:
        raise ProblemError(f"{label}: trajectory: the tool point cannot move (zero Jacobian)")
    if int(zero_rows.sum()) == 3 - rank:
        eye = np.eye(3)
        return eye[:, ~zero_rows], eye[:, zero_rows]
    return u[:, :rank], u[:, rank:]


# ------------------------------------------------------------------ task path
class TaskPath(Path):
    """Tool path given in task space; ``q(t)`` by inverse kinematics (module docstring)."""

    def __init__(self, problem, model, singular_tolerance: float = SINGULAR_TOLERANCE, ik: str = "auto"):
        if ik not in ("auto", "analytic", "numerical"):
            raise ValueError(f"ik must be 'auto', 'analytic' or 'numerical' (got {ik!r})")
        planar = _planar_2r(problem.robot, problem.payload) if ik != "numerical" else None
        if ik == "analytic" and planar is None:
            raise ValueError("analytic inverse kinematics needs a planar 2R arm")
        trajectory = problem.trajectory
        super().__init__(trajectory.duration, model.n, "task", "numerical" if planar is None else "analytic-2r")
        self.label = problem.source or problem.name
        self.model = model
        self.robot = problem.robot
        self.reach = arm_reach(problem.robot, problem.payload, trajectory)
        self.normalized_time = trajectory.shape != "polynomial"
        self.singular_tolerance = float(singular_tolerance)
        self._desired = _desired_function(trajectory, self.label)
        seed = self._seed(trajectory.ik_seed)
        poses = _sample_poses(problem.robot, seed)
        self.basis, self.dropped = _task_basis(model, poses, self.label)
        self.turning = None
        self._build_functions()

        t_check = np.linspace(0.0, self.duration, _CHECK_SAMPLES)
        p_check = self._tool(t_check)[0]
        q0 = self._solve_point(p_check[0], seed)
        if q0 is None:
            self._raise_reach(0.0, p_check[0])
        rpy = trajectory.orientation if isinstance(trajectory.orientation, tuple) else None
        self.rotation_held = rpy_rotation(rpy) if rpy is not None else np.asarray(model.tool_rotation(q0), dtype=float)
        held = problem.constraints.orientation is not None or trajectory.orientation is not None
        if held and planar is None:
            self.turning = _turning_basis(model, poses, self.basis)
            if self.turning is not None:
                self._build_functions()
                if rpy is not None:
                    q0 = self._solve_point(p_check[0], q0)
                    if q0 is None:
                        raise ProblemError(
                            f"{self.label}: trajectory.orientation: the tool frame rpy = {_point(rpy)} rad "
                            f"is out of reach at the start point {_point(p_check[0])} m from "
                            "trajectory.ik_seed"
                        )
        self._check_dropped(t_check, p_check, q0)
        if planar is None:
            t_check = np.union1d(t_check, self._integrate(q0))
        else:
            self._planar = planar
            self._prepare_planar(seed, trajectory.ik_seed is not None)
            t_check = self._unwrap_t
        self._check(t_check)

    # ---------------------------------------------------------------- set-up
    def _seed(self, ik_seed):
        n = self.model.n
        if ik_seed is None:
            return np.zeros(n)
        seed = np.asarray(ik_seed, dtype=float).ravel()
        if seed.shape != (n,):
            raise ProblemError(f"{self.label}: trajectory.ik_seed: must have {n} entries, rad or m (got {list(seed)})")
        return seed

    def _build_functions(self):
        """The rate law, Newton step and flow of the IK: the task rows are the tool point along
        ``basis``, and with ``turning`` also the held tool frame (angular velocity 0)."""
        model = self.model
        n = model.n
        basis = ca.DM(self.basis)
        q = ca.SX.sym("q", n)
        p_target = ca.SX.sym("p_target", 3)
        p1, p2, p3, p4 = (ca.SX.sym(name, 3) for name in ("p1", "p2", "p3", "p4"))
        jac = basis.T @ model.tool_jacobian(q)
        error = basis.T @ (p_target - model.tool_position(q))
        turned = ca.SX(0, 1)
        if self.turning is not None:
            turning = ca.DM(self.turning)
            jac = ca.vertcat(jac, turning.T @ angular_jacobian(model)(q))
            turned = turning.T @ rotation_error(model.tool_rotation(q), ca.DM(self.rotation_held))
            error = ca.vertcat(error, turned)
        zeros = ca.DM.zeros(turned.numel())
        r = jac.shape[0]
        self._task_rows = r

        def pinv_times(vector):
            if r <= n:
                return jac.T @ ca.solve(jac @ jac.T, vector)
            return ca.solve(jac.T @ jac, jac.T @ vector)

        v = pinv_times(ca.vertcat(basis.T @ p1, zeros))
        v2 = time_derivative(v, [q, p1], [v, p2])
        v3 = time_derivative(v2, [q, p1, p2], [v, p2, p3])
        v4 = time_derivative(v3, [q, p1, p2, p3], [v, p2, p3, p4])
        self._rates = ca.Function("ik_rates", [q, p1, p2, p3, p4], [v, v2, v3, v4])
        self._newton = ca.Function("ik_newton", [q, p_target], [q + pinv_times(error), ca.norm_inf(error)])
        self._residual = ca.Function("ik_residual", [q, p_target], [error, jac])
        self._task_jacobian = ca.Function("task_jacobian", [q], [ca.vec(jac)])

        t = ca.SX.sym("t")
        desired = self._desired(t)
        gain = 20.0 / self.duration
        error_t = basis.T @ (desired[0] - model.tool_position(q))
        qdot = pinv_times(ca.vertcat(basis.T @ desired[1] + gain * error_t, gain * turned))
        self._flow = ca.Function("ik_flow", [t, q], [qdot])

    def _jacobians(self, q):
        """``J_r`` at poses ``q`` (K, n): (K, r, n)."""
        r = self._task_rows
        flat = self.model.map(self._task_jacobian, q)
        return flat.reshape(q.shape[0], self.n, r).transpose(0, 2, 1)

    def _conditioning(self, q):
        sigma = np.linalg.svd(self._jacobians(np.atleast_2d(q)), compute_uv=False)
        return sigma[:, -1] / np.maximum(sigma[:, 0], 1e-300)

    # ------------------------------------------------------------------ errors
    def _raise_reach(self, t, p):
        distance = float(np.linalg.norm(np.asarray(p, dtype=float) - np.asarray(self.robot.base_xyz)))
        reach, unknown = self.reach
        if unknown:
            strokes = ", ".join(f"joints[{i}]" for i in unknown)
            bound = (
                f"the arm reaches {reach:.4g} m (sum of |a|, |d| and |tool|) plus the strokes of {strokes} (no limits)"
            )
        else:
            where = "beyond" if distance > reach else "within"
            bound = f"{where} the arm's reach of {reach:.4g} m ({reach_terms(self.robot)})"
        raise ProblemError(
            f"{self.label}: trajectory: point {_point(p)} m at t = {_time(t)} s is out of reach: "
            f"{distance:.4g} m from the base, {bound}; {_reach_suspects(self.robot)}"
        )

    def _raise_singular(self, t, p, ratio):
        raise ProblemError(
            f"{self.label}: trajectory: point {_point(p)} m at t = {_time(t)} s needs a singular "
            f"pose (sigma_min / sigma_max of the Jacobian = {ratio:.2g} < {self.singular_tolerance:g})"
        )

    def _first_failure(self, reachable, t_good, t_bad, iterations=48):
        """Bisect for the first time in ``(t_good, t_bad]`` where ``reachable(t)`` fails."""
        for _ in range(iterations):
            t_mid = 0.5 * (t_good + t_bad)
            if reachable(t_mid):
                t_good = t_mid
            else:
                t_bad = t_mid
        return t_bad

    def _check_dropped(self, t_check, p_check, q0):
        if self.dropped.shape[1] == 0:
            return
        level = self.dropped.T @ np.asarray(self.model.tool_position(q0)).ravel()
        off = np.abs((p_check @ self.dropped) - level).max(axis=1) > REACH_TOLERANCE
        if not off.any():
            return
        k = int(np.argmax(off))
        t_bad = t_check[k]
        if k > 0:

            def reachable(time):
                p = self._tool(np.array([time]))[0][0]
                return np.abs(p @ self.dropped - level).max() <= REACH_TOLERANCE

            t_bad = self._first_failure(reachable, t_check[k - 1], t_bad)
        self._raise_reach(t_bad, self._tool(np.array([t_bad]))[0][0])

    # ----------------------------------------------------------- point solver
    def _solve_point(self, p_target, q_start, iterations: int = 400):
        """Damped least squares (Levenberg-Marquardt) from ``q_start`` to ``p(q) = p_target``.

        Returns the pose (rad or m), or ``None`` when the point is out of reach.
        """
        basis = self.basis
        model = self.model
        q = np.array(q_start, dtype=float)

        def residual(pose):
            if self.turning is not None:
                return np.asarray(self._residual(pose, p_target)[0]).ravel()
            return basis.T @ (p_target - np.asarray(model.tool_position(pose)).ravel())

        def jacobian(pose):
            if self.turning is not None:
                return np.asarray(self._residual(pose, p_target)[1])
            return basis.T @ np.asarray(model.tool_jacobian(pose))

        error = residual(q)
        damping = 1e-3
        r = self._task_rows
        for _ in range(iterations):
            if np.abs(error).max() <= _NEWTON_TOLERANCE:
                break
            jac = jacobian(q)
            step = jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(r), error)
            trial = q + step
            trial_error = residual(trial)
            if np.linalg.norm(trial_error) < np.linalg.norm(error):
                q, error = trial, trial_error
                damping = max(damping * 0.1, 1e-12)
            else:
                damping *= 10.0
                if damping > 1e8:
                    break
        if np.abs(error).max() > REACH_TOLERANCE:
            return None
        return q

    # ------------------------------------------------------------ numerical
    def _integrate(self, q0):
        T = self.duration
        flow = self._flow
        tolerance = self.singular_tolerance

        def rhs(t, q):
            return np.asarray(flow(t, q)).ravel()

        def singular(t, q):
            return self._conditioning(q)[0] - tolerance

        singular.terminal = True
        ratio = self._conditioning(q0)[0]
        if ratio < tolerance:
            self._raise_singular(0.0, self._tool(np.array([0.0]))[0][0], ratio)
        solution = solve_ivp(
            rhs, (0.0, T), q0, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True, events=singular
        )
        if solution.status != 0 or solution.t[-1] < T:
            self._diagnose(solution.t[-1], solution.y[:, -1])
        self._dense = solution.sol
        return solution.t

    def _diagnose(self, t_stop, q_stop):
        """The integration stopped at ``t_stop``: out of reach, or a singular pose."""
        T = self.duration
        times = np.linspace(t_stop, T, 201)[1:]
        q_good, t_good = np.array(q_stop), t_stop
        for time in times:
            p = self._tool(np.array([time]))[0][0]
            q = self._solve_point(p, q_good)
            if q is None:
                anchor = q_good

                def reachable(t_try):
                    p_try = self._tool(np.array([t_try]))[0][0]
                    return self._solve_point(p_try, anchor) is not None

                t_bad = self._first_failure(reachable, t_good, time, iterations=30)
                self._raise_reach(t_bad, self._tool(np.array([t_bad]))[0][0])
            q_good, t_good = q, time
        p_stop = self._tool(np.array([t_stop]))[0][0]
        self._raise_singular(t_stop, p_stop, self._conditioning(q_stop)[0])

    def _project(self, q, p_target):
        """Minimum-norm Newton steps onto ``p(q) = p_target`` for every row."""
        for _ in range(_NEWTON_ITERATIONS):
            q_next, error = self.model.map(self._newton, q, p_target)
            if error.max() <= _NEWTON_TOLERANCE:
                break
            q = q_next
        return q

    # ------------------------------------------------------------------ 2R
    def _prepare_planar(self, seed, seed_given: bool):
        """Elbow branch from the seed; a 2 pi-continuous reference of ``q(t)`` on a grid."""
        self._elbow = "up" if math.sin(seed[1] + self._planar["offset2"]) < 0.0 else "down"
        samples = _UNWRAP_SAMPLES
        while True:
            t = np.linspace(0.0, self.duration, samples)
            outside = np.abs(self._planar_cos2(t)) > 1.0 + 1e-12
            if outside.any():
                k = int(np.argmax(outside))

                def reachable(time):
                    return abs(self._planar_cos2(np.array([time]))[0]) <= 1.0 + 1e-12

                t_bad = self._first_failure(reachable, t[k - 1], t[k]) if k > 0 else 0.0
                self._raise_reach(t_bad, self._tool(np.array([t_bad]))[0][0])
            raw = self._planar_raw(t)
            ratio = self._conditioning(raw)
            low = ratio < self.singular_tolerance
            if low.any():
                k = int(np.argmax(low))
                self._raise_singular(t[k], self._tool(t[k : k + 1])[0][0], ratio[k])
            unwrapped = np.unwrap(raw, axis=0)
            if np.abs(np.diff(unwrapped, axis=0)).max(initial=0.0) < math.pi / 8 or samples > 64000:
                break
            samples = 2 * samples - 1
        turns = np.round((seed - unwrapped[0]) / (2 * math.pi)) if seed_given else np.zeros(2)
        self._unwrap_t = t
        self._unwrap_q = unwrapped + 2 * math.pi * turns

    def _planar_local(self, tc):
        planar = self._planar
        p = self._tool(tc)[0]
        local = (p - planar["base_xyz"]) @ planar["base_rotation"]
        return p, local[:, 0], local[:, 1]

    def _planar_cos2(self, tc):
        _, x, y = self._planar_local(tc)
        l1, l2 = self._planar["l1"], self._planar["l2"]
        return (x**2 + y**2 - l1**2 - l2**2) / (2.0 * l1 * l2)

    def _planar_raw(self, tc):
        """Closed-form joint values, each in a 2 pi range that may jump along the path."""
        planar = self._planar
        p, x, y = self._planar_local(tc)
        l1, l2 = planar["l1"], planar["l2"]
        cos2 = (x**2 + y**2 - l1**2 - l2**2) / (2.0 * l1 * l2)
        outside = np.abs(cos2) > 1.0 + 1e-12
        if outside.any():
            k = int(np.argmax(outside))
            self._raise_reach(tc[k], p[k])
        theta1, theta2 = analytic_ik_2r(x, y, l1, l2, self._elbow)
        return np.column_stack([theta1 - planar["offset1"], theta2 - planar["offset2"]])

    def _planar_q(self, tc):
        raw = self._planar_raw(tc)
        reference = np.column_stack([np.interp(tc, self._unwrap_t, self._unwrap_q[:, j]) for j in range(2)])
        return raw + 2 * math.pi * np.round((reference - raw) / (2 * math.pi))

    # ---------------------------------------------------------------- checks
    def _check(self, t_check):
        q = self._positions(t_check)
        p_d = self._tool(t_check)[0]
        p = self.model.map(self.model.tool_position, q)
        miss = np.abs(p - p_d).max(axis=1) > REACH_TOLERANCE
        if self.turning is not None:
            turned = tool_angles(self.model, q, self._rotation(t_check))
            if turned.max() > REACH_TOLERANCE:
                k = int(np.argmax(turned))
                raise ProblemError(
                    f"{self.label}: trajectory.orientation: the arm cannot hold the tool frame at point "
                    f"{_point(p_d[k])} m at t = {_time(t_check[k])} s (it turns {turned[k]:.3g} rad)"
                )
        if miss.any():
            k = int(np.argmax(miss))
            self._raise_reach(t_check[k], p_d[k])
        ratio = self._conditioning(q)
        low = ratio < self.singular_tolerance
        if low.any():
            k = int(np.argmax(low))
            self._raise_singular(t_check[k], p_d[k], ratio[k])
        for i, joint in enumerate(self.robot.joints):
            if joint.limits is None:
                continue
            lower, upper = joint.limits
            out = (q[:, i] < lower) | (q[:, i] > upper)
            if out.any():
                k = int(np.argmax(out))
                unit = "rad" if joint.type == "revolute" else "m"
                raise ProblemError(
                    f"{self.label}: trajectory: point {_point(p_d[k])} m at t = {_time(t_check[k])} s "
                    f"needs q[{i}] = {_number(q[k, i])} {unit}, outside {self.robot.limits_name(i)} "
                    f"[{_number(lower)}, {_number(upper)}]; if the limits are right, "
                    f"{_reach_suspects(self.robot)}"
                )

    # ------------------------------------------------------------ evaluation
    def _positions(self, tc):
        if self.ik == "analytic-2r":
            return self._planar_q(tc)
        q = self._dense(tc).T
        return self._project(np.ascontiguousarray(q), self._tool(tc)[0])

    def _joint(self, tc):
        q = self._positions(tc)
        _, p1, p2, p3, p4 = self._tool(tc)
        q1, q2, q3, q4 = self.model.map(self._rates, q, p1, p2, p3, p4)
        return q, q1, q2, q3, q4

    def _tool(self, tc):
        return self.model.map(self._desired, tc)

    def _rotation(self, tc):
        return np.broadcast_to(self.rotation_held, (np.size(tc), 3, 3)).copy()


def _turning_basis(model, poses, basis):
    """The world directions the tool frame can turn about (:func:`dlcc.model.orientation.turning_directions`)
    when the IK can hold the tool frame besides the tool point along ``basis``: the stacked task
    Jacobian has full rank at the sampled ``poses``; else None (the frame then follows the IK)."""
    limits = [None] * model.n
    turning = turning_directions(model, limits)
    rows = basis.shape[1] + turning.shape[1]
    if rows > model.n or turning.shape[1] == 0:
        return None
    angular = angular_jacobian(model)
    for q in poses:
        jac = np.vstack([basis.T @ np.asarray(model.tool_jacobian(q)), turning.T @ np.asarray(angular(q))])
        sigma = np.linalg.svd(jac, compute_uv=False)
        if sigma[-1] > 1e-6 * sigma[0]:
            return turning
    return None


def _planar_2r(robot, payload):
    """Planar 2R geometry (link lengths, angle offsets, base) or ``None``.

    For ``A_1 = Rz(theta_1) Tz(d_1) Tx(a_1)`` (``alpha_1 = 0``) and any second
    revolute joint, the tool point in the base xy-plane is
    ``a_1 e(theta_1) + l_2 e(theta_1 + theta_2 + gamma)`` with
    ``(l_2 cos gamma, l_2 sin gamma) = (a_2 + t_x, cos(alpha_2) t_y - sin(alpha_2) t_z)``
    and ``theta_i = q_i + offset_i``.
    """
    if robot.urdf is not None or robot.n != 2 or any(joint.type != "revolute" for joint in robot.joints):
        return None
    first, second = robot.joints
    if abs(math.sin(first.alpha)) > 1e-12 or math.cos(first.alpha) < 0 or first.a <= 0:
        return None
    tx, ty, tz = (float(v) for v in payload.tool)
    wx = second.a + tx
    wy = math.cos(second.alpha) * ty - math.sin(second.alpha) * tz
    l2 = math.hypot(wx, wy)
    if l2 <= 0:
        return None
    gamma = math.atan2(wy, wx)
    return {
        "l1": float(first.a),
        "l2": l2,
        "offset1": float(first.offset),
        "offset2": float(second.offset) + gamma,
        "base_xyz": np.asarray(robot.base_xyz, dtype=float),
        "base_rotation": rpy_rotation(robot.base_rpy),
    }


# -------------------------------------------------------------------- builder
