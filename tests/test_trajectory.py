"""Paths and inverse kinematics (dlcc.trajectory)."""

import math
import re

import casadi as ca
import numpy as np
import pytest

from dlcc.model import build_model
from dlcc.problem import Drive, Joint, Link, Problem, ProblemError, Robot, Solver, Trajectory
from dlcc.trajectory import analytic_ik_2r, analytic_ik_3r, build_path, quintic

FD_STEP = 1e-3
FD_RELATIVE = 1e-6
TRACKING = 1e-9


def _link(length):
    return Link(mass=1.0, com=(-length / 2, 0.0, 0.0), inertia=(0.01, 0.1, 0.1, 0.0, 0.0, 0.0))


MOTOR = Drive(torque_limit=100.0)  # N m (N): paths need no motors, a problem does


def planar_robot(lengths, limits=None):
    return Robot(
        joints=tuple(
            Joint(
                type="revolute", a=length, link=_link(length), drive=MOTOR, limits=None if limits is None else limits[i]
            )
            for i, length in enumerate(lengths)
        )
    )


def spatial_robot():
    """R-R-R-P arm: base yaw, shoulder, wrist pitch, telescopic tool (prismatic)."""
    return Robot(
        base_xyz=(0.05, -0.02, 0.0),
        joints=(
            Joint(type="revolute", d=0.5, alpha=math.pi / 2, link=_link(0.1), drive=MOTOR),
            Joint(type="revolute", a=0.6, link=_link(0.6), drive=MOTOR),
            Joint(type="revolute", alpha=math.pi / 2, offset=math.pi / 2, link=_link(0.1), drive=MOTOR),
            Joint(type="prismatic", offset=0.3, limits=(-0.3, 0.6), link=_link(0.1), drive=MOTOR),
        ),
    )


def task(robot, source="test.toml", mode="tracking", **trajectory):
    trajectory.setdefault("duration", 1.0)
    return Problem(
        robot=robot,
        gravity=(0.0, -9.81, 0.0),
        source=source,
        trajectory=Trajectory(space="task", **trajectory),
        solver=Solver(mode=mode),
    )


def five_point_derivative(function, t, h=FD_STEP):
    """Fourth-order central difference of ``function`` (K, ...) at times ``t``."""
    return (function(t - 2 * h) - 8 * function(t - h) + 8 * function(t + h) - function(t + 2 * h)) / (12 * h)


def assert_derivatives_consistent(path, t):
    """Each returned derivative equals the finite difference of the one below."""
    exact = path.evaluate(t)
    for k in range(4):
        fd = five_point_derivative(lambda s, k=k: path.evaluate(s)[k], t)
        assert np.abs(fd - exact[k + 1]).max() <= FD_RELATIVE * _scale(exact, k + 1), k
    tool = path.tool_derivatives(t)
    for k in range(4):
        fd = five_point_derivative(lambda s, k=k: path.tool_derivatives(s)[k], t)
        assert np.abs(fd - tool[k + 1]).max() <= FD_RELATIVE * _scale(tool, k + 1), k


def _scale(derivatives, k):
    """Magnitude of derivative k; that of derivative k - 1 where it vanishes (a linear law)."""
    scale = np.abs(derivatives[k]).max()
    return scale if scale > 1e-12 else np.abs(derivatives[k - 1]).max()


def chain_rule(model):
    """d^k/dt^k p(q(t)) from (q, q1, ..., q4), forward, by repeated differentiation in t.

    Built here independently of dlcc.trajectory: q(t) is replaced by its
    Taylor polynomial at t = 0 and p(q(t)) is differentiated with respect to t.
    """
    n = model.n
    t = ca.SX.sym("t")
    qs = [ca.SX.sym(f"q{k}", n) for k in range(5)]
    q_of_t = sum(qs[k] * t**k / math.factorial(k) for k in range(5))
    p = model.tool_position(q_of_t)
    out = [p]
    for _ in range(4):
        out.append(ca.jacobian(out[-1], t))
    out = [ca.substitute(o, t, 0) for o in out]
    return ca.Function("chain_rule", qs, out)


def assert_tracks_desired(path, model, t):
    q = path.evaluate(t)
    p_d = path.tool_derivatives(t)
    assert np.abs(model.map(model.tool_position, q[0]) - p_d[0]).max() <= TRACKING
    rates = model.map(chain_rule(model), *q)
    for k in range(1, 5):
        scale = max(np.abs(p_d[k]).max(), 1.0)
        assert np.abs(rates[k] - p_d[k]).max() <= 1e-8 * scale, k

    # d/dt [J(q) q1] by finite differences of the returned q, q1 equals p_d''
    def velocity(s):
        qs, q1s = path.evaluate(s)[:2]
        return np.einsum("kij,kj->ki", jacobians(model, qs), q1s)

    inner = t[2:-2]
    fd = five_point_derivative(velocity, inner)
    assert np.abs(fd - p_d[2][2:-2]).max() <= FD_RELATIVE * max(np.abs(p_d[2]).max(), 1.0)


def jacobians(model, q):
    return np.array([np.asarray(model.tool_jacobian(qk)) for qk in q])


# ------------------------------------------------------------------ quintic
def test_quintic_boundary_conditions_and_closed_form():
    s = quintic(np.array([0.0, 1.0]))
    np.testing.assert_allclose([v[0] for v in s[:3]], [0.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose([v[1] for v in s[:3]], [1.0, 0.0, 0.0], atol=1e-15)
    tau = np.linspace(0.0, 1.0, 7)
    np.testing.assert_allclose(quintic(tau)[0], 10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    np.testing.assert_allclose(quintic(0.5)[0], 0.5)
    inner = np.linspace(0.1, 0.9, 9)
    for k in range(4):
        fd = five_point_derivative(lambda x, k=k: quintic(x)[k], inner, 1e-3)
        np.testing.assert_allclose(fd, quintic(inner)[k + 1], rtol=0, atol=1e-9)


def test_joint_quintic_path():
    robot = planar_robot([1.0, 0.8])
    start, goal = np.array([-1.5708, 0.0]), np.array([0.0, 1.5708])
    problem = Problem(robot=robot, trajectory=Trajectory(duration=2.0, start=tuple(start), goal=tuple(goal)))
    model = build_model(problem)
    path = build_path(problem, model)
    assert path.duration == 2.0 and path.space == "joint"
    q, q1, q2, q3, q4 = path.evaluate(np.array([0.0, 1.0, 2.0]))
    np.testing.assert_allclose(q, [start, 0.5 * (start + goal), goal], atol=1e-15)
    np.testing.assert_allclose(q1[[0, 2]], 0.0, atol=1e-15)
    np.testing.assert_allclose(q2[[0, 2]], 0.0, atol=1e-15)
    np.testing.assert_allclose(q1[1], (goal - start) * 30 / 16 / 2.0)
    np.testing.assert_allclose(path.start_pose(), start)
    t, qs = path.q_samples(5)
    np.testing.assert_allclose(t, [0.0, 0.5, 1.0, 1.5, 2.0])
    np.testing.assert_allclose(qs[[0, -1]], [start, goal])
    inner = np.linspace(0.05, 1.95, 15)
    assert_derivatives_consistent(path, inner)
    p = path.tool_derivatives(inner)
    np.testing.assert_allclose(p[0], model.map(model.tool_position, path.evaluate(inner)[0]))
    rates = model.map(chain_rule(model), *path.evaluate(inner))
    for k in range(5):
        np.testing.assert_allclose(rates[k], p[k], rtol=0, atol=1e-10)
    held = path.evaluate(np.array([-0.5, 3.0]))
    np.testing.assert_allclose(held[0], [start, goal])
    assert not np.any(held[1])


# --------------------------------------------------------------- analytic IK
def test_analytic_ik_2r_round_trip_both_elbows():
    l1, l2 = 1.0, 0.7
    angle = np.linspace(-3.0, 3.0, 13)
    radius = np.linspace(0.4, 1.6, 13)
    x, y = radius * np.cos(angle), radius * np.sin(angle)
    for elbow, sign in (("down", 1.0), ("up", -1.0)):
        theta1, theta2 = analytic_ik_2r(x, y, l1, l2, elbow)
        assert np.all(sign * theta2 >= 0)
        np.testing.assert_allclose(l1 * np.cos(theta1) + l2 * np.cos(theta1 + theta2), x, atol=1e-12)
        np.testing.assert_allclose(l1 * np.sin(theta1) + l2 * np.sin(theta1 + theta2), y, atol=1e-12)
    with pytest.raises(ValueError):
        analytic_ik_2r(2.0, 0.0, l1, l2)


def test_analytic_ik_3r_round_trip():
    lengths = (0.6, 0.5, 0.4)
    x, y, phi = np.array([0.9, -0.3, 0.2]), np.array([0.4, 0.8, -1.0]), np.array([0.3, 2.0, -1.2])
    for elbow in ("down", "up"):
        th = analytic_ik_3r(x, y, phi, *lengths, elbow=elbow)
        angles = np.cumsum(np.column_stack(th), axis=1)
        np.testing.assert_allclose((lengths * np.cos(angles)).sum(axis=1), x, atol=1e-12)
        np.testing.assert_allclose((lengths * np.sin(angles)).sum(axis=1), y, atol=1e-12)
        np.testing.assert_allclose(angles[:, -1], phi, atol=1e-12)


# ------------------------------------------------------------- planar 2R
def test_planar_2r_line_analytic_equals_numerical():
    problem = task(
        planar_robot([1.0, 0.8]), shape="line", from_=(1.2, 0.3, 0.0), to=(0.4, 1.1, 0.0), ik_seed=(0.0, 1.0)
    )
    model = build_model(problem)
    analytic = build_path(problem, model)
    numerical = build_path(problem, model, ik="numerical")
    assert analytic.ik == "analytic-2r" and numerical.ik == "numerical"
    t = np.linspace(0.0, 1.0, 41)
    for a, b in zip(analytic.evaluate(t), numerical.evaluate(t)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(np.abs(a).max(), 1.0))
    assert analytic.start_pose()[1] > 0
    assert_tracks_desired(analytic, model, t)
    assert_tracks_desired(numerical, model, t)
    assert_derivatives_consistent(analytic, t[2:-2])
    assert_derivatives_consistent(numerical, t[2:-2])


def test_planar_2r_elbow_from_seed_and_full_turns():
    problem = task(
        planar_robot([1.0, 0.8]),
        shape="circle",
        center=(0.0, 0.0, 0.0),
        radius=1.2,
        normal=(0.0, 0.0, 1.0),
        turns=2.0,
        start_angle=0.5,
        ik_seed=(0.0, -1.0),
        duration=2.0,
    )
    model = build_model(problem)
    path = build_path(problem, model)
    t = np.linspace(0.0, 2.0, 801)
    q = path.evaluate(t)[0]
    assert np.all(q[:, 1] < 0)
    assert abs(q[-1, 0] - q[0, 0] - 4 * math.pi) < 1e-9
    assert np.abs(np.diff(q, axis=0)).max() < 0.1
    assert_tracks_desired(path, model, t[::20])
    assert_derivatives_consistent(path, np.linspace(0.02, 1.98, 25))


# ------------------------------------------------------------- planar 3R
def test_planar_3r_redundant_circle_minimum_norm():
    problem = task(
        planar_robot([0.6, 0.5, 0.4]),
        shape="circle",
        center=(0.8, 0.3, 0.0),
        radius=0.2,
        normal=(0.0, 0.0, 1.0),
        timing="quintic",
        ik_seed=(0.1, 0.6, 0.5),
    )
    model = build_model(problem)
    path = build_path(problem, model)
    assert path.ik == "numerical"
    t = np.linspace(0.0, 1.0, 41)
    assert_tracks_desired(path, model, t)
    assert_derivatives_consistent(path, t[2:-2])
    q, q1 = path.evaluate(t)[:2]
    jac = jacobians(model, q)[:, :2, :]
    # minimum norm: q1 lies in the row space of J (no self-motion component)
    null = np.array([np.linalg.svd(j)[2][-1] for j in jac])
    assert np.abs(np.einsum("ki,ki->k", null, q1)).max() < 1e-10 * np.abs(q1).max()
    # the analytic 3R solution with phi = sum of the angles reproduces q
    phi = q.sum(axis=1)
    p = path.tool_desired(t)
    theta = np.column_stack(analytic_ik_3r(p[:, 0], p[:, 1], phi, 0.6, 0.5, 0.4, elbow="down"))
    wrapped = np.angle(np.exp(1j * (theta - q)))
    assert np.abs(wrapped).max() < 1e-9


# ------------------------------------------------------------- spatial 4R/P
def test_spatial_arm_with_prismatic_joint_polynomial_path():
    problem = task(
        spatial_robot(),
        shape="polynomial",
        x=(0.58, -0.55),
        y=(0.25, 0.42),
        z=(0.835, -0.15, 0.03),
        ik_seed=(0.4, 0.5, 0.3, 0.1),
    )
    model = build_model(problem)
    path = build_path(problem, model)
    t = np.linspace(0.0, 1.0, 41)
    p = path.tool_desired(t)
    np.testing.assert_allclose(p[:, 2], 0.835 - 0.15 * t + 0.03 * t**2)
    assert_tracks_desired(path, model, t)
    assert_derivatives_consistent(path, t[2:-2])


def test_spatial_arm_line_linear_timing():
    problem = task(
        spatial_robot(),
        shape="line",
        from_=(0.71, 0.43, 1.07),
        to=(0.47, 0.64, 0.89),
        timing="linear",
        ik_seed=(0.6, 0.5, 0.3, 0.1),
    )
    model = build_model(problem)
    path = build_path(problem, model)
    t = np.linspace(0.0, 1.0, 21)
    assert_tracks_desired(path, model, t)
    assert_derivatives_consistent(path, t[2:-2])


# ------------------------------------------------------------------ errors
def _reported(error):
    message = str(error.value)
    match = re.search(r"point \(([-\d.e, ]+)\) m at t = ([-\d.e]+) s", message)
    assert match, message
    return np.array([float(v) for v in match.group(1).split(",")]), float(match.group(2))


@pytest.mark.parametrize("lengths, ik", [((1.0, 0.8), "auto"), ((1.0, 0.8), "numerical"), ((0.6, 0.5, 0.7), "auto")])
def test_unreachable_line_names_time_and_point(lengths, ik):
    problem = task(
        planar_robot(lengths),
        shape="line",
        from_=(1.0, 0.5, 0.0),
        to=(2.0, 1.0, 0.0),
        timing="linear",
        ik_seed=(0.0, 1.0, 0.5)[: len(lengths)],
    )
    with pytest.raises(ProblemError, match=r"^test\.toml: trajectory: .* is out of reach: ") as error:
        build_path(problem, ik=ik)
    point, time = _reported(error)
    reach = sum(lengths)
    expected = np.roots([1.25, 2.5, 1.25 - reach**2]).max()
    assert abs(time - expected) < 1e-5
    np.testing.assert_allclose(point, [1.0 + time, 0.5 + 0.5 * time, 0.0], atol=1e-5)


def test_motion_out_of_the_arm_plane_is_unreachable():
    problem = task(
        planar_robot([1.0, 0.8]), shape="line", from_=(1.0, 0.5, 0.0), to=(1.0, 0.5, 0.3), ik_seed=(0.0, 1.0)
    )
    with pytest.raises(ProblemError, match="out of reach"):
        build_path(problem)
    off_plane = task(
        planar_robot([1.0, 0.8]), shape="line", from_=(1.0, 0.5, 0.2), to=(1.2, 0.5, 0.2), ik_seed=(0.0, 1.0)
    )
    with pytest.raises(ProblemError, match=r"at t = 0\.0 s is out of reach"):
        build_path(off_plane)


def test_singular_crossing_raises():
    problem = task(
        planar_robot([1.0, 1.0]),
        shape="line",
        from_=(0.5, 0.0, 0.0),
        to=(-0.5, 0.0, 0.0),
        timing="linear",
        ik_seed=(0.0, 2.5),
    )
    for ik in ("auto", "numerical"):
        with pytest.raises(ProblemError, match="singular") as error:
            build_path(problem, ik=ik)
        point, time = _reported(error)
        assert abs(time - 0.5) < 1e-3 and np.abs(point).max() < 1e-3


def test_joint_limit_violation_raises():
    robot = planar_robot([1.0, 0.8], limits=[(-3.0, 3.0), (0.0, 3.0)])
    problem = task(robot, shape="line", from_=(1.2, 0.3, 0.0), to=(0.4, 1.1, 0.0), ik_seed=(0.0, 1.0))
    path = build_path(problem)
    q = path.evaluate(np.linspace(0, 1, 201))[0]
    tight = planar_robot([1.0, 0.8], limits=[(-3.0, 3.0), (0.0, 0.5 * (q[:, 1].min() + q[:, 1].max()))])
    with pytest.raises(ProblemError, match=r"needs q\[1\] = .* outside robot\.joints\[1\]\.limits"):
        build_path(task(tight, shape="line", from_=(1.2, 0.3, 0.0), to=(0.4, 1.1, 0.0), ik_seed=(0.0, 1.0)))


def test_task_path_without_shape_is_the_line_from_start_to_goal():
    problem = task(
        planar_robot([1.0, 0.8]), start=(1.2, 0.3, 0.0), goal=(0.4, 1.1, 0.0), ik_seed=(0.0, 1.0), mode="point-to-point"
    )
    path = build_path(problem)
    p = path.tool_desired(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(p, [[1.2, 0.3, 0.0], [0.8, 0.7, 0.0], [0.4, 1.1, 0.0]], atol=1e-15)
    np.testing.assert_allclose(path.evaluate(1.0)[1], 0.0, atol=1e-12)
