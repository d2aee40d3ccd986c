"""Consistency tests of the collocation solver (:mod:`dlcc.solvers.collocation`).

Every reference here is independent of the collocation code (DESIGN.md section 3,
"Consistency that must hold"):

* closed forms written in this file: a vertical prismatic lift (rigid and elastic,
  exact tracking), a one-joint pendulum, the static holding capacity;
* numeric Pinocchio inverse dynamics (``pin.rnea``, model built from the DH table by
  ``conftest.make_pinocchio_model``) with the affine payload solve done here;
* the pointwise algorithm (another solver) for the exact-tracking payloads;
* central finite differences of re-solved problems for the sensitivities;
* ``dlcc.simulate`` (scipy DOP853, not the solver's own CVODES verification) for the
  re-integrated solution.

The collocation enforces the constraints only at its points (and, for R_p > 0, halfway
between them), so exact payloads are compared through convergence as N grows, not to
machine precision. Where a single NLP's re-integration fails verification on a coarse
uniform mesh, its payload (``extra["candidate_payload_kg"]``) is what is compared.
"""

from __future__ import annotations

import functools
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import dlcc

G = 9.81
PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
TWO_LINK = PROBLEMS / "two_link_elastic.toml"


# ------------------------------------------------------------------ problems
def make_problem(
    joints, trajectory, *, gravity, deflection=0.0, settle=False, nodes=40, name="collocation-test", **solver
):
    """A validated problem from ``[[robot.joints]]`` tables and a ``[trajectory]`` table."""
    return dlcc.problem_from_dict(
        {
            "problem": {"name": name, "gravity": list(gravity)},
            "robot": {"joints": joints},
            "payload": {"experimental_mass": 1.0},
            "trajectory": trajectory,
            "constraints": {"deflection": deflection, "settle": settle},
            "solver": {"method": "collocation", "nodes": nodes, **solver},
        }
    )


def drive(stall, speed, rotor, stiffness=None, friction=0.0):
    """A ``drive`` table; ``stiffness=None`` is a rigid joint."""
    out = {"rotor_inertia": rotor, "friction": friction, "stall_torque": stall, "no_load_speed": speed}
    if stiffness is not None:
        out["stiffness"] = stiffness
    return out


LIFT = {"mass": 1.0, "rotor": 0.5, "stall": 100.0, "speed": 2.0, "stroke": 0.5, "duration": 1.0}


def lift_problem(*, stiffness=None, stall=LIFT["stall"], path="quintic", stroke=LIFT["stroke"], **options):
    """Vertical prismatic lift (gravity along -z, the joint's axis), a point link of 1 kg.

    ``path="quintic"``: joint-space quintic from 0 to ``stroke`` m. ``path="nonic"``: the
    task-space polynomial ``z(t) = stroke * (126 s^5 - 420 s^6 + 540 s^7 - 315 s^8 + 70 s^9)``,
    ``s = t / T``, rest to rest with zero derivatives up to the fourth at both ends (what an
    elastic joint starting from equilibrium can follow exactly).
    """
    joint = {
        "type": "prismatic",
        "link": {"mass": LIFT["mass"]},
        "drive": drive(stall, LIFT["speed"], LIFT["rotor"], stiffness),
    }
    T = LIFT["duration"]
    if path == "quintic":
        trajectory = {"duration": T, "space": "joint", "start": [0.0], "goal": [stroke]}
    else:
        z = [0.0] * 10
        for k, c in NONIC.items():
            z[k] = stroke * c / T**k
        trajectory = {"duration": T, "space": "task", "shape": "polynomial", "x": [0.0], "y": [0.0], "z": z}
    return make_problem([joint], trajectory, gravity=(0.0, 0.0, -G), name="lift", **options)


PENDULUM = {"mass": 1.0, "length": 1.0, "rotor": 0.1, "stall": 40.0, "speed": 6.0}


def pendulum_problem(
    *, start=-1.2, goal=0.4, stiffness=None, stall=PENDULUM["stall"], speed=PENDULUM["speed"], duration=1.0, **options
):
    """One revolute joint in the vertical xy plane: a uniform rod, the payload at its tip."""
    L, mass = PENDULUM["length"], PENDULUM["mass"]
    rod = mass * L**2 / 12.0
    joint = {
        "type": "revolute",
        "a": L,
        "link": {"mass": mass, "com": [-L / 2, 0.0, 0.0], "inertia": [0.0, rod, rod, 0.0, 0.0, 0.0]},
        "drive": drive(stall, speed, PENDULUM["rotor"], stiffness),
    }
    trajectory = {"duration": duration, "space": "joint", "start": [start], "goal": [goal]}
    return make_problem([joint], trajectory, gravity=(0.0, -G, 0.0), name="pendulum", **options)


def planar_2r_problem(*, stiffness=(None, None), rotor=(0.05, 0.05), start=(-1.2, 0.3), goal=(0.4, 1.2), **options):
    """Planar 2R of uniform 1 kg, 1 m rods in the vertical xy plane (60 / 30 N m drives)."""
    joints = []
    for i, (stall, speed) in enumerate(((60.0, 8.0), (30.0, 10.0))):
        joints.append(
            {
                "type": "revolute",
                "a": 1.0,
                "link": {"mass": 1.0, "com": [-0.5, 0.0, 0.0], "inertia": [0.0, 1 / 12, 1 / 12, 0.0, 0.0, 0.0]},
                "drive": drive(stall, speed, rotor[i], stiffness[i]),
            }
        )
    trajectory = {"duration": 1.0, "space": "joint", "start": list(start), "goal": list(goal)}
    return make_problem(joints, trajectory, gravity=(0.0, -G, 0.0), name="planar-2r", **options)


def elastic_pendulum(**options):
    """Elastic pendulum (k = 300 N m/rad, J_r = 0.1 kg m^2, 8.7 Hz), R_p = 5 mm."""
    options.setdefault("deflection", 0.005)
    options.setdefault("nodes", 60)
    return pendulum_problem(stiffness=300.0, **options)


def elastic_2r(**options):
    """Planar 2R with elastic joints (k = 400 N m/rad, J_r = 0.2 kg m^2), R_p = 5 mm."""
    options.setdefault("deflection", 0.005)
    return planar_2r_problem(stiffness=(400.0, 400.0), rotor=(0.2, 0.2), **options)


# ---------------------------------------------------------- reference motions
NONIC = {5: 126.0, 6: -420.0, 7: 540.0, 8: -315.0, 9: 70.0}
QUINTIC = {3: 10.0, 4: -15.0, 5: 6.0}


def polynomial_law(coefficients, stroke, duration, t):
    """``stroke * sum c_k (t / T)^k`` and its first four time derivatives, each (K,)."""
    s = np.asarray(t, dtype=float) / duration
    out = []
    for order in range(5):
        value = np.zeros_like(s)
        for k, c in coefficients.items():
            if k >= order:
                value = value + c * math.perm(k, order) * s ** (k - order)
        out.append(stroke * value / duration**order)
    return out


def quintic_joint(start, goal, duration, t):
    """Joint-space quintic ``q_s + (q_g - q_s) s(t / T)``: q, q', q'' each (K, n)."""
    start, goal = np.atleast_1d(start).astype(float), np.atleast_1d(goal).astype(float)
    s = polynomial_law(QUINTIC, 1.0, duration, t)
    return [start * (k == 0) + np.outer(s[k], goal - start) for k in range(3)]


def affine_bound(u0, u1, w0, w1, stall, speed):
    """Largest m with ``-tau_s (1 + w / w_0) <= u0 + m u1`` and ``u0 + m u1 <= tau_s (1 - w / w_0)``
    where ``w = w0 + m w1``; arrays (K, n). Returns the bound per sample (K,)."""
    slope = np.asarray(stall) / np.asarray(speed)
    bounds = []
    for sign in (1.0, -1.0):
        a = sign * (u1 + slope * w1)
        b = stall - sign * (u0 + slope * w0)
        with np.errstate(divide="ignore", invalid="ignore"):
            bounds.append(np.where(a > 0, b / a, np.where(b >= 0, np.inf, -np.inf)))
    return np.min(np.minimum(*bounds), axis=1)


def continuous_minimum(bound_at, duration, samples=20001):
    """``min_t bound_at(t)`` over ``[0, T]``: dense grid, then a bounded 1-D search."""
    t = np.linspace(0.0, duration, samples)
    values = bound_at(t)
    k = int(np.argmin(values))
    lo, hi = t[max(k - 1, 0)], t[min(k + 1, samples - 1)]
    best = minimize_scalar(
        lambda s: float(bound_at(np.array([s]))[0]), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12}
    )
    return min(float(values[k]), float(best.fun))


def lift_exact_payload(stiffness=None, path="quintic", stall=LIFT["stall"]):
    """Exact-tracking payload of the lift, closed form (kg).

    Rigid: ``u = (m_l + m + J_r) q'' + (m_l + m) g``, ``w = q'``. Elastic (Spong, flatness):
    ``theta = q + M (q'' + g) / k`` with ``M = m_l + m``, ``w = theta' = q' + M q''' / k``,
    ``u = J_r theta'' + M (q'' + g)`` with ``theta'' = q'' + M q'''' / k``.
    """
    coefficients = QUINTIC if path == "quintic" else NONIC
    ml, jr = LIFT["mass"], LIFT["rotor"]

    def motion(t, m):
        _, q1, q2, q3, q4 = polynomial_law(coefficients, LIFT["stroke"], LIFT["duration"], t)
        M = ml + m
        if stiffness is None:
            return (M + jr) * q2 + M * G, q1
        return jr * (q2 + M * q4 / stiffness) + M * (q2 + G), q1 + M * q3 / stiffness

    def bound_at(t):
        u0, w0 = motion(t, 0.0)
        u_one, w_one = motion(t, 1.0)
        return affine_bound(
            u0[:, None], (u_one - u0)[:, None], w0[:, None], (w_one - w0)[:, None], stall, LIFT["speed"]
        )

    return continuous_minimum(bound_at, LIFT["duration"])


def pendulum_exact_payload(start=-1.2, goal=0.4, duration=1.0):
    """Rigid pendulum on the quintic, closed form (kg):
    ``u = (m_l L^2 / 3 + m L^2 + J_r) q'' + (m_l L / 2 + m L) g cos q``, ``w = q'``."""
    L, ml, jr = PENDULUM["length"], PENDULUM["mass"], PENDULUM["rotor"]

    def bound_at(t):
        q, q1, q2 = (x[:, 0] for x in quintic_joint(start, goal, duration, t))
        u0 = (ml * L**2 / 3 + jr) * q2 + ml * L / 2 * G * np.cos(q)
        u1 = L**2 * q2 + L * G * np.cos(q)
        return affine_bound(
            u0[:, None], u1[:, None], q1[:, None], np.zeros((q1.size, 1)), PENDULUM["stall"], PENDULUM["speed"]
        )

    return continuous_minimum(bound_at, duration)


def solve(problem, **options):
    """``dlcc.solve(problem, method="collocation", **options)``."""
    return dlcc.solve(problem, method="collocation", **options)


def candidate(problem, **options):
    """The payload of the NLP on the uniform mesh (``refine=False``), kg, even when the
    re-integration of that single NLP fails verification; and the result."""
    result = solve(problem, refine=False, **options)
    first = result.extra["refinements"][0]
    assert first["status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level"), first["status"]
    return result.extra["candidate_payload_kg"], result


def relative(a, b):
    """``|a - b| / |b|``."""
    return abs(a - b) / abs(b)


# ------------------------------------------------------- rigid, exact tracking
SCHEMES = ["hermite-simpson", "radau"]
NODES_EXACT = (20, 40, 80, 160)


def check_exact_convergence(build, exact, scheme):
    """Solve ``build(nodes=N)`` on meshes N = 20, 40, 80, 160 and compare with the exact
    payload: the constraints hold at the mesh's points only, so the error is a sampling
    (or discretisation) error, O(h^2) but not monotone; it must be small at every N and
    below 1e-4 at N = 160."""
    errors = []
    for nodes in NODES_EXACT:
        result = solve(build(nodes=nodes), scheme=scheme)
        assert result.success, (nodes, result.status)
        errors.append(relative(result.payload, exact))
    assert max(errors) < 3e-3, errors
    assert errors[-1] < 1e-4, errors


@pytest.mark.parametrize("scheme", SCHEMES)
def test_rigid_lift_exact_tracking_matches_closed_form(scheme):
    """Rigid lift, R_p = 0: the collocation payload tends to the closed-form exact payload
    as N grows (the constraints hold at the mesh's points only), and the pointwise (rigid)
    algorithm gives the same exact value."""
    exact = lift_exact_payload()
    pointwise = dlcc.solve(lift_problem(nodes=4001), method="pointwise")
    assert pointwise.success
    assert relative(pointwise.payload, exact) < 1e-5

    check_exact_convergence(lift_problem, exact, scheme)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_rigid_pendulum_exact_tracking_matches_closed_form(scheme):
    """Rigid one-joint pendulum on a quintic, R_p = 0 (one joint pins the tool in x and y):
    the collocation payload tends to the closed-form exact payload as N grows."""
    exact = pendulum_exact_payload()
    check_exact_convergence(pendulum_problem, exact, scheme)


@pytest.mark.pinocchio
@pytest.mark.parametrize("scheme", SCHEMES)
def test_rigid_planar_2r_exact_tracking_matches_pinocchio(scheme, pinocchio_model):
    """Rigid planar 2R, R_p = 0: the collocation payload tends to the exact payload from
    Pinocchio's RNEA (u = rnea + J_r q'', affine in m, solved here), which the pointwise
    (rigid) algorithm also gives."""
    pin = pytest.importorskip("pinocchio")
    start, goal = (-1.2, 0.3), (0.4, 1.2)
    problem = planar_2r_problem(start=start, goal=goal)
    robot = problem.robot
    rotor = np.array([j.drive.rotor_inertia for j in robot.joints])
    stall = np.array([j.drive.stall_torque for j in robot.joints])
    speed = np.array([j.drive.no_load_speed for j in robot.joints])
    models = [pinocchio_model(robot, problem.gravity, payload_mass=m, payload=problem.payload)[:2] for m in (0.0, 1.0)]

    def bound_at(t):
        q, qd, qdd = quintic_joint(start, goal, 1.0, t)
        u = [
            np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(q, qd, qdd)]) + rotor * qdd
            for model, data in models
        ]
        return affine_bound(u[0], u[1] - u[0], qd, np.zeros_like(qd), stall, speed)

    exact = continuous_minimum(bound_at, 1.0, samples=4001)
    pointwise = dlcc.solve(planar_2r_problem(start=start, goal=goal, nodes=4001), method="pointwise")
    assert relative(pointwise.payload, exact) < 1e-5

    check_exact_convergence(functools.partial(planar_2r_problem, start=start, goal=goal), exact, scheme)


def test_rigid_deflection_to_zero_approaches_exact():
    """Default scheme (Hermite-Simpson), rigid lift: as R_p -> 0 the payload decreases
    towards the closed-form exact-tracking payload (never below it), the gap shrinking."""
    exact = lift_exact_payload()
    payloads = [candidate(lift_problem(nodes=80, deflection=rp))[0] for rp in (1e-3, 1e-4, 1e-5)]
    gaps = np.array(payloads) - exact
    assert np.all(gaps > -1e-4 * exact), gaps
    assert gaps[2] < 0.5 * gaps[1] and gaps[1] < 0.5 * gaps[0], gaps


# ----------------------------------------------------- elastic, exact tracking
@pytest.mark.parametrize(
    "scheme, degree",
    [("hermite-simpson", 3), ("radau", 3), ("radau", 5)],
    ids=["hermite-simpson", "radau-3", "radau-5"],
)
def test_elastic_exact_tracking_matches_pointwise_elastic(scheme, degree):
    """Elastic lift (k = 2e3 N/m, 10 Hz) on the rest-to-rest nonic, R_p = 0: the pointwise
    payload with ``inverse_model="elastic"`` equals the closed form (flatness), and the
    collocation payload at N = 40 and 80 agrees with it within 2e-3."""
    k = 2.0e3
    exact = lift_exact_payload(stiffness=k, path="nonic")
    pointwise = dlcc.solve(
        lift_problem(stiffness=k, path="nonic", nodes=4001), method="pointwise", inverse_model="elastic"
    )
    assert pointwise.success
    assert relative(pointwise.payload, exact) < 1e-5
    for nodes in (40, 80):
        result = solve(lift_problem(stiffness=k, path="nonic", nodes=nodes), scheme=scheme, degree=degree)
        assert result.success, (nodes, result.status)
        assert relative(result.payload, pointwise.payload) < 2e-3, (nodes, result.payload, exact)


def test_elastic_exact_tracking_motor_motion_obeys_the_motor_equation():
    """Elastic lift on the nonic, R_p = 0: the reported motor motion satisfies the motor's own
    equation ``J_r theta'' + k (theta - q) = u`` (no friction), with ``theta''`` a central
    difference of the reported ``theta'``, and ``theta'`` the difference of ``theta``."""
    k = 2.0e3
    result = solve(lift_problem(stiffness=k, path="nonic", nodes=400))
    assert result.success, result.status
    traj = result.trajectory
    t, q, theta, thetad, u = (np.asarray(traj[key], dtype=float) for key in ("t", "q", "theta", "thetad", "u"))
    assert theta.shape == q.shape == u.shape
    inner = slice(5, -5)
    assert np.allclose(np.gradient(theta[:, 0], t)[inner], thetad[inner, 0], rtol=1e-3, atol=1e-4)
    residual = LIFT["rotor"] * np.gradient(thetad[:, 0], t) + k * (theta[:, 0] - q[:, 0]) - u[:, 0]
    assert np.max(np.abs(residual[inner])) < 1e-3 * np.max(np.abs(u)), np.max(np.abs(residual[inner]))


def test_elastic_deflection_to_zero_approaches_exact():
    """Default scheme, elastic lift on the nonic: as R_p -> 0 the payload decreases towards
    the exact-tracking (flatness) payload, never below it, the gap shrinking."""
    k = 2.0e4
    exact = lift_exact_payload(stiffness=k, path="nonic")
    payloads = [
        candidate(lift_problem(stiffness=k, path="nonic", nodes=80, deflection=rp))[0] for rp in (1e-3, 1e-4, 1e-5)
    ]
    gaps = np.array(payloads) - exact
    assert np.all(gaps > -1e-4 * exact), gaps
    assert gaps[2] < 0.5 * gaps[1] and gaps[1] < 0.5 * gaps[0], gaps


def test_exact_tracking_on_a_path_with_jerk_says_it_is_the_limit():
    """Elastic lift on the joint-space quintic (non-zero jerk at both ends), R_p = 0, settle:
    no motion from rest follows it exactly (the flat motor speed q' + M q^(3) / k is not zero
    at t = 0), so the result is the limit R_p -> 0; it must say so, and start on that state."""
    k = 2.0e4
    problem = lift_problem(stiffness=k, settle=True, nodes=40)
    stroke = problem.trajectory.goal[0]
    # limits just outside the stroke: the path keeps them, and so must the re-integrated motion
    result = solve(problem.with_values({"robot.joints[0].limits": [-1e-3, stroke + 1e-3]}))
    assert result.success, result.status
    assert any("limit R_p -> 0" in w for w in result.warnings), result.warnings
    thetad = result.trajectory["thetad"][:, 0]
    assert abs(thetad[0]) > 1e-6 and abs(thetad[-1]) > 1e-6
    assert result.verification["max_joint_limit_violation"] == 0.0


def test_stiffness_to_infinity_tends_to_rigid():
    """k -> inf gives the rigid payload: exact tracking (each value within 2e-3 of its
    closed form; the distance to the rigid value falls like 1/k), and R_p = 5 mm
    (Hermite-Simpson, one mesh; the distance shrinks as k grows)."""
    rigid = solve(lift_problem(path="nonic", nodes=40))
    assert rigid.success, rigid.status
    assert relative(rigid.payload, lift_exact_payload(path="nonic")) < 2e-3
    distances = []
    for k in (2e3, 2e4, 2e5):
        result = solve(lift_problem(stiffness=k, path="nonic", nodes=40))
        assert result.success, (k, result.status)
        assert relative(result.payload, lift_exact_payload(stiffness=k, path="nonic")) < 2e-3
        distances.append(abs(result.payload - rigid.payload))
    # the elastic correction is O(1/k): each decade of stiffness must shrink it at least 5x
    assert distances[1] < distances[0] / 5 and distances[2] < distances[1] / 5, distances

    m_rigid = candidate(pendulum_problem(deflection=0.005, nodes=40))[0]
    gaps = [
        abs(candidate(pendulum_problem(stiffness=k, deflection=0.005, nodes=40))[0] - m_rigid) for k in (3e2, 3e3, 3e4)
    ]
    assert gaps[0] > gaps[1] > gaps[2], gaps
    assert gaps[-1] < 1e-3 * m_rigid, gaps


# ----------------------------------------------------------------- monotonicity
def test_payload_non_decreasing_in_deflection_stall_torque_and_speed():
    """On one mesh the NLP's payload never decreases when R_p, the stall torque or the
    no-load speed grows (each a relaxation of the constraints)."""
    base = elastic_pendulum()
    series = {
        "constraints.deflection": (0.002, 0.005, 0.01, 0.02),
        "robot.joints[0].drive.stall_torque": (30.0, 40.0, 50.0),
        "robot.joints[0].drive.no_load_speed": (4.0, 6.0, 8.0),
    }
    for key, values in series.items():
        payloads = [candidate(base.with_values({key: v}))[0] for v in values]
        steps = np.diff(payloads)
        assert np.all(steps >= -1e-7 * max(payloads)), (key, payloads)
        assert payloads[-1] > payloads[0], (key, payloads)


def test_hermite_simpson_warm_start_from_a_neighbour_agrees_with_a_cold_solve():
    """Two-link, R_p 1 cm -> 1.2 cm: warm-started from the neighbour's final mesh and
    multipliers, Hermite-Simpson lands where a cold solve lands (both verified) in fewer
    IPOPT iterations; the larger cube carries more."""
    base = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 60, "solver.scheme": "hermite-simpson"})
    neighbour = dlcc.solve(base)
    assert neighbour.success, neighbour.status
    moved = base.with_values({"constraints.deflection": 0.012})
    warm = dlcc.solve(moved, initial_guess=neighbour)
    cold = dlcc.solve(moved)
    assert warm.success and cold.success, (warm.status, cold.status)
    assert warm.extra["scheme"] == "hermite-simpson"
    assert warm.payload > neighbour.payload
    assert abs(warm.payload - cold.payload) <= 2e-3 * cold.payload, (warm.payload, cold.payload)
    assert warm.iterations < cold.iterations, (warm.iterations, cold.iterations)


@pytest.mark.parametrize("scheme", ["hermite-simpson", "flat"])
@pytest.mark.parametrize("stiffness", [None, 300.0], ids=["rigid", "elastic"])
def test_point_to_point_at_least_tracking(stiffness, scheme):
    """The maximum-payload trajectory between the path's end poses (point-to-point, at rest
    at both ends) carries at least the tracking payload with settle (both verified). The
    pendulum has one joint: the flat check points have one row each."""
    tracking = solve(pendulum_problem(stiffness=stiffness, deflection=0.005, settle=True, nodes=40), scheme=scheme)
    free = solve(
        pendulum_problem(stiffness=stiffness, deflection=0.005, nodes=40), mode="point-to-point", scheme=scheme
    )
    assert free.extra["scheme"] == scheme
    assert tracking.success, tracking.status
    assert free.success, free.status
    assert free.payload >= tracking.payload
    final = free.trajectory["q"][-1]
    assert np.allclose(final, [0.4], atol=1e-6)


def static_capacity(q0):
    """Hand formula: ``(m_l L / 2 + m L) g cos q0 <= tau_s`` (pendulum held at rest at q0)."""
    L, ml = PENDULUM["length"], PENDULUM["mass"]
    return (PENDULUM["stall"] / (G * L * math.cos(q0)) - ml * L / 2) / L


@pytest.mark.parametrize("scheme", ["hermite-simpson", "radau"])
@pytest.mark.parametrize("stiffness", [None, 500.0], ids=["rigid", "elastic"])
def test_static_pose_gives_static_capacity(scheme, stiffness):
    """A zero-velocity path (start = goal, settle) carries the static capacity: holding
    torque <= stall torque (pendulum above the horizontal, R_p = 1 cm; lift with R_p = 0)."""
    q0 = 0.3
    result = solve(
        pendulum_problem(start=q0, goal=q0, stiffness=stiffness, deflection=0.01, settle=True, nodes=20), scheme=scheme
    )
    assert result.success, result.status
    assert relative(result.payload, static_capacity(q0)) < 1e-4
    if scheme == "radau":
        k = None if stiffness is None else 2e4
        lift = solve(lift_problem(stiffness=k, stroke=0.0, nodes=20), scheme=scheme)
        assert lift.success, lift.status
        assert relative(lift.payload, LIFT["stall"] / G - LIFT["mass"]) < 1e-4


@pytest.mark.parametrize(
    "q0, settle", [(-0.3, True), (0.3, False), (-0.3, False)], ids=["below-settle", "above", "below"]
)
def test_static_pose_start_holds_the_payload(q0, settle):
    """A zero-velocity path cannot carry more than what the arm can hold at rest at the
    start (holding torque <= stall torque), whatever R_p allows later: below the horizontal
    the arm could otherwise sink within the cube towards a cheaper pose, and a back-driven
    motor (w < 0) may exceed its stall torque."""
    result = solve(pendulum_problem(start=q0, goal=q0, deflection=0.01, settle=settle, nodes=20))
    assert result.success, result.status
    assert result.payload <= static_capacity(q0) * (1 + 1e-5), (result.payload, static_capacity(q0))
    assert relative(result.payload, static_capacity(q0)) < 1e-4


# ------------------------------------------------------------- transcriptions
def test_transcriptions_agree():
    """Rockit style: one problem, several transcriptions (Hermite-Simpson, Radau of degree 3),
    verified results that agree within 1e-3."""
    problem = elastic_pendulum(nodes=40)
    payloads = {}
    for scheme, degree in (("hermite-simpson", 3), ("radau", 3)):
        result = solve(problem, scheme=scheme, degree=degree)
        assert result.success, (scheme, result.status)
        assert result.extra["scheme"] == scheme
        payloads[scheme, degree] = result.payload
    values = np.array(list(payloads.values()))
    assert (values.max() - values.min()) / values.mean() < 1e-3, payloads


def test_payload_converges_as_nodes_grow():
    """Elastic planar 2R, fixed uniform meshes N = 20, 40, 80, 160: successive differences
    of m* shrink."""
    payloads = [candidate(elastic_2r(nodes=n))[0] for n in (20, 40, 80, 160)]
    diffs = np.abs(np.diff(payloads))
    assert diffs[0] > diffs[1] > diffs[2], payloads
    assert diffs[-1] < 5e-3 * payloads[-1], payloads


# ---------------------------------------------------------------- sensitivities
def check_sensitivities(problem, keys, step=1e-3, tolerance=0.02, **options):
    """``result.sensitivities[key]`` against central differences of re-solved problems on
    the same uniform mesh (``refine=False``)."""
    _, result = candidate(problem, **options)
    for key in keys:
        value = problem.get_value(key)
        h = step * abs(value)
        plus = candidate(problem.with_values({key: value + h}), **options)[0]
        minus = candidate(problem.with_values({key: value - h}), **options)[0]
        fd = (plus - minus) / (2 * h)
        assert key in result.sensitivities, (key, sorted(result.sensitivities))
        sensitivity = result.sensitivities[key]
        assert abs(sensitivity - fd) <= tolerance * abs(fd), (key, sensitivity, fd)


SENSITIVITY_KEYS_1 = (
    "constraints.deflection",
    "robot.joints[0].drive.stall_torque",
    "robot.joints[0].drive.no_load_speed",
    "robot.joints[0].drive.stiffness",
    "trajectory.duration",
)


def test_sensitivities_match_finite_differences():
    """Elastic pendulum, N = 60: dm*/dp from the multipliers for R_p, tau_s, w_0, k and T
    within 2 % of central finite differences."""
    check_sensitivities(elastic_pendulum(), SENSITIVITY_KEYS_1)


@pytest.mark.slow
def test_sensitivities_match_finite_differences_two_link():
    """Reference problem, N = 100: dm*/dp for R_p, joint 2's tau_s and w_0, joint 1's k and T
    within 2 % of central finite differences."""
    keys = (
        "constraints.deflection",
        "robot.joints[1].drive.stall_torque",
        "robot.joints[1].drive.no_load_speed",
        "robot.joints[0].drive.stiffness",
        "trajectory.duration",
    )
    check_sensitivities(dlcc.load_problem(TWO_LINK), keys, nodes=100)


# ----------------------------------------------------------------- verification
def check_reintegration(problem, result):
    """Re-integrate with ``dlcc.simulate`` (DOP853): tool within 1.02 R_p of the path, envelope
    within 1e-3 of each stall torque, ``control`` equal to the collocated controls."""
    assert result.success, result.status
    sim = dlcc.simulate(problem, payload=result.payload, control=result)
    assert sim.success, sim.message
    rp = problem.constraints.deflection
    deviation = np.abs(sim.tool - sim.tool_desired).max()
    assert deviation <= 1.02 * rp, deviation / rp
    stall = np.array([j.drive.stall_torque for j in problem.robot.joints])
    speed = np.array([j.drive.no_load_speed for j in problem.robot.joints])
    upper = stall * (1 - sim.thetad / speed)
    lower = -stall * (1 + sim.thetad / speed)
    violation = np.maximum(sim.u - upper, lower - sim.u).max(axis=0)
    assert np.all(violation <= 1e-3 * stall), violation / stall
    t = result.trajectory["t"]
    np.testing.assert_allclose(result.control(t), result.trajectory["u"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.control(t[3]), result.trajectory["u"][3], rtol=0, atol=1e-9)


@pytest.mark.parametrize("scheme", ["hermite-simpson", "radau"])
def test_reintegrated_solution_meets_the_constraints(scheme):
    """Verified results of an elastic pendulum and an elastic 2R, re-integrated
    independently, stay in the cube and the envelope."""
    for problem in (elastic_pendulum(nodes=40), elastic_2r(nodes=40)):
        if scheme == "radau" and problem.robot.n == 2:
            continue  # Radau's refinement of the 2R takes ~5 s; the pendulum covers the scheme
        check_reintegration(problem, solve(problem, scheme=scheme))


@pytest.mark.slow
def test_reintegrated_reference_problem_meets_the_constraints():
    """The reference problem's verified result, re-integrated with DOP853."""
    problem = dlcc.load_problem(TWO_LINK)
    check_reintegration(problem, solve(problem))


# ---------------------------------------------------------------- failure path
INFEASIBLE_TOML = """
[problem]
name = "too-weak"
gravity = [0.0, -9.81, 0.0]

[[robot.joints]]
type = "revolute"
a = 1.0
link = { mass = 1.0, com = [-0.5, 0.0, 0.0], inertia = [0.0, 0.0833, 0.0833, 0.0, 0.0, 0.0] }
drive = { rotor_inertia = 0.1, stall_torque = 2.0, no_load_speed = 6.0 }

[trajectory]
duration = 1.0
start = [-1.2]
goal = [0.4]

[constraints]
deflection = 0.01

[solver]
nodes = 20
"""


def test_infeasible_problem_fails_cleanly(tmp_path):
    """A stall torque (2 N m) below the unloaded holding torque (up to 4.9 N m): no payload,
    ``success`` false, a status, and ``dlcc solve`` exits with 1."""
    problem = pendulum_problem(stall=2.0, deflection=0.01, nodes=20)
    result = solve(problem)
    assert result.success is False
    assert math.isnan(result.payload)
    assert isinstance(result.status, str) and result.status
    assert result.to_dict()["payload_kg"] is None

    path = tmp_path / "too_weak.toml"
    path.write_text(INFEASIBLE_TOML)
    run = subprocess.run(
        [sys.executable, "-m", "dlcc", "solve", str(path)], check=False, capture_output=True, text=True, timeout=300
    )
    assert run.returncode == 1, (run.returncode, run.stdout, run.stderr)
    assert "Traceback" not in run.stderr


# -------------------------------------------------------------- regularisation
@pytest.mark.parametrize(
    "problem", [elastic_pendulum, lambda: elastic_2r(nodes=80)], ids=["elastic-pendulum", "elastic-2r"]
)
def test_regularization_barely_moves_the_payload(problem):
    """The control-smoothness term changes m* by less than 1e-4 relative (1e-7 against 1e-8
    on the same mesh)."""
    p = problem()
    default = candidate(p, regularization=1e-7)[0]
    smaller = candidate(p, regularization=1e-8)[0]
    assert relative(default, smaller) < 1e-4, (default, smaller)


# ------------------------------------------------------------------ IPOPT, slow
@pytest.fixture(scope="module")
def two_link_uniform():
    """Single NLP solves of the reference problem on uniform meshes (no refinement)."""
    problem = dlcc.load_problem(TWO_LINK)
    return {n: solve(problem, nodes=n, refine=False) for n in (25, 50, 100, 200, 400)}


@pytest.mark.slow
def test_ipopt_converges_on_the_reference_problem(two_link_uniform):
    """IPOPT reaches Solve_Succeeded at N = 25, 50, 100, 200, 400 (refine=False)."""
    statuses = {n: r.extra["refinements"][0]["status"] for n, r in two_link_uniform.items()}
    assert all(s == "Solve_Succeeded" for s in statuses.values()), statuses


@pytest.mark.slow
def test_reference_payload_converges_as_nodes_grow(two_link_uniform):
    """On the reference problem the differences of m* between successive meshes shrink."""
    payloads = [r.extra["candidate_payload_kg"] for r in two_link_uniform.values()]
    diffs = np.abs(np.diff(payloads))
    assert np.all(diffs[1:] < diffs[:-1]), payloads
