"""Tests of the symbolic model (:mod:`dlcc.model.chain`, :mod:`dlcc.model.dynamics`).

Rigid-body quantities are checked against an independent numeric Pinocchio
model built from the DH table (``conftest.make_pinocchio_model``), against
closed forms, and through identities that must hold exactly (affinity in the
payload mass, ``residual(x, f(x)) = 0``, energy conservation, the flatness
inverse).
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dlcc.model import model_from_robot
from dlcc.problem import Drive, Joint, Link, Payload, ProblemError, Robot

G_STANDARD = (0.0, 0.0, -9.81)
G_OBLIQUE = (1.3, -2.1, -9.4)
LOADED = Payload(tool=(0.05, -0.02, 0.1), experimental_mass=1.0, radius_of_gyration=0.07)
NO_LOAD = Payload()
RTOL_PIN = 1e-9


# --------------------------------------------------------------------- helpers
def vec(value) -> np.ndarray:
    """CasADi output as a flat numpy array."""
    return np.asarray(value, dtype=float).ravel()


def rel_err(actual, expected, floor: float = 1.0) -> float:
    """``|actual - expected| / max(|expected|, floor)`` (2-norms)."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, (actual.shape, expected.shape)
    return float(np.linalg.norm(actual - expected) / max(np.linalg.norm(expected), floor))


def random_states(robot, count: int, seed: int):
    """Random ``(q, qd, qdd)`` triples; prismatic joints stay within +-0.3 m."""
    rng = np.random.default_rng(seed)
    prismatic = np.array([j.type == "prismatic" for j in robot.joints])
    for _ in range(count):
        q = np.where(prismatic, rng.uniform(-0.3, 0.3, robot.n), rng.uniform(-np.pi, np.pi, robot.n))
        yield q, rng.normal(size=robot.n) * 2.0, rng.normal(size=robot.n) * 5.0


def with_drives(robot, **changes):
    """Copy of ``robot`` with the same changes applied to every drive."""
    joints = tuple(dataclasses.replace(j, drive=dataclasses.replace(j.drive, **changes)) for j in robot.joints)
    return dataclasses.replace(robot, joints=joints)


def symmetric(upper: np.ndarray) -> np.ndarray:
    """Full matrix from Pinocchio's (possibly upper-triangular) CRBA output."""
    return np.triu(upper) + np.triu(upper, 1).T


ROBOT_CASES = ("puma560", "puma560-base", "planar3", "prismatic")


@pytest.fixture(params=ROBOT_CASES)
def rigid_case(request, planar_robot, puma560_robot, prismatic_robot):
    """``(name, robot)`` for every rigid test robot; non-identity bases included."""
    name = request.param
    if name == "puma560":
        robot = puma560_robot()
    elif name == "puma560-base":
        robot = puma560_robot(base_xyz=(0.1, -0.2, 0.6), base_rpy=(0.1, 0.2, -0.3))
    elif name == "planar3":
        # the second seed's 3-link table, stood up in a vertical plane
        robot = planar_robot(
            3,
            lengths=(0.40, 0.35, 0.30),
            masses=(1.2, 1.0, 0.8),
            base_xyz=(0.0, 0.0, 0.2),
            base_rpy=(math.pi / 2, 0.0, 0.3),
        )
    else:
        robot = prismatic_robot()
    return name, robot


# ----------------------------------------------------------- vs. Pinocchio
@pytest.mark.pinocchio
@pytest.mark.parametrize("gravity", [G_STANDARD, G_OBLIQUE], ids=["g-standard", "g-oblique"])
@pytest.mark.parametrize("mass,payload", [(0.0, NO_LOAD), (2.5, LOADED)], ids=["no-load", "load"])
def test_rigid_dynamics_match_pinocchio(rigid_case, gravity, mass, payload, pinocchio_model):
    """RNEA, CRBA, gravity and bias vs Pinocchio on random states (1e-9 relative)."""
    pin = pytest.importorskip("pinocchio")
    _, robot = rigid_case
    model = model_from_robot(robot, gravity, payload)
    pm, pd, _ = pinocchio_model(robot, gravity, mass, payload)
    worst = 0.0
    for q, qd, qdd in random_states(robot, 12, seed=1):
        tau = vec(model.inverse_dynamics(q, qd, qdd, mass))
        worst = max(worst, rel_err(tau, pin.rnea(pm, pd, q, qd, qdd)))
        m_dlcc = np.asarray(model.mass_matrix(q, mass))
        worst = max(worst, rel_err(m_dlcc, symmetric(pin.crba(pm, pd, q))))
        assert np.allclose(m_dlcc, m_dlcc.T, rtol=0, atol=1e-14)
        worst = max(worst, rel_err(vec(model.gravity_torque(q, mass)), pin.computeGeneralizedGravity(pm, pd, q)))
        worst = max(worst, rel_err(vec(model.bias(q, qd, mass)), pin.nonLinearEffects(pm, pd, q, qd)))
    assert worst <= RTOL_PIN


@pytest.mark.pinocchio
def test_rigid_inverse_matches_pinocchio_with_armature(rigid_case, pinocchio_model):
    """``rigid_inverse`` = RNEA with rotor inertia (Pinocchio armature) + B q'."""
    pin = pytest.importorskip("pinocchio")
    _, robot = rigid_case
    rng = np.random.default_rng(7)
    jr = rng.uniform(0.01, 0.5, robot.n)
    b = rng.uniform(0.0, 2.0, robot.n)
    joints = tuple(
        dataclasses.replace(j, drive=Drive(stiffness=1e3 if i % 2 else None, rotor_inertia=jr[i], friction=b[i]))
        for i, j in enumerate(robot.joints)
    )
    robot = dataclasses.replace(robot, joints=joints)
    model = model_from_robot(robot, G_OBLIQUE, LOADED)
    pm, pd, _ = pinocchio_model(robot, G_OBLIQUE, 1.5, LOADED)
    pm.armature = jr
    pd = pm.createData()
    for q, qd, qdd in random_states(robot, 8, seed=2):
        u = vec(model.rigid_inverse(q, qd, qdd, 1.5))
        assert rel_err(u, pin.rnea(pm, pd, q, qd, qdd) + b * qd) <= RTOL_PIN


@pytest.mark.pinocchio
@pytest.mark.parametrize("payload", [NO_LOAD, LOADED], ids=["tool-origin", "tool-offset"])
def test_kinematics_match_pinocchio(rigid_case, payload, pinocchio_model):
    """Tool point, its Jacobian (LOCAL_WORLD_ALIGNED) and every DH frame vs Pinocchio."""
    pin = pytest.importorskip("pinocchio")
    _, robot = rigid_case
    model = model_from_robot(robot, G_STANDARD, payload)
    pm, pd, frames = pinocchio_model(robot, G_STANDARD, 0.0, payload)
    for q, _, _ in random_states(robot, 10, seed=3):
        pin.framesForwardKinematics(pm, pd, q)
        tool = pd.oMf[frames["tool"]].translation
        assert rel_err(vec(model.tool_position(q)), tool) <= 1e-12
        jac = pin.computeFrameJacobian(pm, pd, q, frames["tool"], pin.LOCAL_WORLD_ALIGNED)[:3]
        assert rel_err(np.asarray(model.tool_jacobian(q)), jac) <= 1e-12
        dh = model.frames(q)
        dh = dh if isinstance(dh, (list, tuple)) else [dh]
        for t_dlcc, fid in zip(dh, frames["dh"]):
            assert rel_err(np.asarray(t_dlcc), pd.oMf[fid].homogeneous) <= 1e-12


# --------------------------------------------------------------- affinity in m
@pytest.mark.parametrize("case", ["puma560", "prismatic"])
def test_affine_in_payload_mass(case, puma560_robot, prismatic_robot):
    """Every dynamic quantity is exactly affine in m (1e-12 relative)."""
    if case == "puma560":
        robot = puma560_robot(elastic=(True, True, True, False, False, False))
    else:
        robot = prismatic_robot(elastic=(False, True, True, False))
    model = model_from_robot(robot, G_OBLIQUE, LOADED)
    rng = np.random.default_rng(11)
    n, nx = model.n, model.nx
    q, qd, qdd, q3, q4, u = rng.normal(size=(6, n))
    x = rng.normal(size=nx)
    xdot = rng.normal(size=nx)
    evaluations = {
        "inverse_dynamics": lambda m: vec(model.inverse_dynamics(q, qd, qdd, m)),
        "mass_matrix": lambda m: vec(model.mass_matrix(q, m)),
        "bias": lambda m: vec(model.bias(q, qd, m)),
        "gravity_torque": lambda m: vec(model.gravity_torque(q, m)),
        "rigid_inverse": lambda m: vec(model.rigid_inverse(q, qd, qdd, m)),
        "residual": lambda m: vec(model.residual(x, xdot, u, m)),
        "energy": lambda m: vec(model.energy(x, m)),
        "elastic_inverse": lambda m: np.concatenate([vec(v) for v in model.elastic_inverse(q, qd, qdd, q3, q4, m)]),
    }
    for name, fn in evaluations.items():
        v0, v1 = fn(0.0), fn(1.0)
        for m in (0.37, 3.0, 12.5):
            assert rel_err(fn(m), v0 + m * (v1 - v0)) <= 1e-12, name


# ----------------------------------------------------------------- closed forms
def one_link(mass, com, inertia, length=1.0, joint_type="revolute", alpha=0.0):
    """One-joint robot (drive rigid, no rotor)."""
    return Robot(
        joints=(
            Joint(
                type=joint_type,
                a=length if joint_type == "revolute" else 0.0,
                alpha=alpha,
                link=Link(mass, com, inertia),
            ),
        )
    )


@pytest.mark.parametrize("payload_mass", [0.0, 1.7])
def test_point_mass_pendulum(payload_mass):
    """Point mass on a massless rod: tau = m l^2 q'' + m g l cos q (q from horizontal)."""
    g, length, m_link = 9.81, 0.8, 2.0
    robot = one_link(m_link, (0.0, 0.0, 0.0), (0.0,) * 6, length)  # point mass at the tip
    model = model_from_robot(robot, (0.0, -g, 0.0), Payload(tool=(0.0, 0.0, 0.0)))
    mass = m_link + payload_mass
    for q, qd, qdd in random_states(robot, 10, seed=4):
        expected = mass * length**2 * qdd[0] + mass * g * length * math.cos(q[0])
        assert vec(model.inverse_dynamics(q, qd, qdd, payload_mass))[0] == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_point_mass_pendulum_as_payload():
    """The payload alone (massless link) is the same pendulum; radius of gyration adds m rg^2."""
    g, length, m, rg = 9.81, 0.8, 2.0, 0.1
    robot = one_link(0.0, (0.0, 0.0, 0.0), (0.0,) * 6, length)
    model = model_from_robot(robot, (0.0, -g, 0.0), Payload(tool=(0.0, 0.0, 0.0), radius_of_gyration=rg))
    for q, qd, qdd in random_states(robot, 10, seed=5):
        expected = m * (length**2 + rg**2) * qdd[0] + m * g * length * math.cos(q[0])
        assert vec(model.inverse_dynamics(q, qd, qdd, m))[0] == pytest.approx(expected, rel=1e-12)


def test_uniform_rod_pendulum():
    """Uniform rod about its end: tau = (M l^2 / 3) q'' + M g (l/2) cos q."""
    g, length, mass = 9.82, 1.3, 2.4
    i_rod = mass * length**2 / 12
    robot = one_link(mass, (-length / 2, 0.0, 0.0), (0.0, i_rod, i_rod, 0.0, 0.0, 0.0), length)
    model = model_from_robot(robot, (0.0, -g, 0.0), NO_LOAD)
    for q, qd, qdd in random_states(robot, 10, seed=6):
        expected = mass * length**2 / 3 * qdd[0] + mass * g * length / 2 * math.cos(q[0])
        assert vec(model.inverse_dynamics(q, qd, qdd, 0.0))[0] == pytest.approx(expected, rel=1e-12)
        assert vec(model.mass_matrix(q, 0.0))[0] == pytest.approx(mass * length**2 / 3, rel=1e-12)


@pytest.mark.parametrize("payload_mass", [0.0, 3.2])
def test_vertical_prismatic_lift(payload_mass):
    """Vertical slide: tau = (m_link + m)(q'' + g), independent of q and q'."""
    g, m_link = 9.81, 4.0
    robot = Robot(
        joints=(
            Joint(
                type="prismatic",
                theta=0.4,
                a=0.2,
                alpha=0.3,
                offset=0.1,
                link=Link(m_link, (0.1, -0.05, 0.2), (0.1, 0.2, 0.15, 0.01, 0.0, -0.02)),
            ),
        )
    )
    model = model_from_robot(robot, (0.0, 0.0, -g), LOADED)
    for q, qd, qdd in random_states(robot, 10, seed=8):
        expected = (m_link + payload_mass) * (qdd[0] + g)
        assert vec(model.inverse_dynamics(q, qd, qdd, payload_mass))[0] == pytest.approx(expected, rel=1e-12)
        assert vec(model.tool_jacobian(q)) == pytest.approx([0.0, 0.0, 1.0], abs=1e-15)


@pytest.mark.parametrize("payload_mass", [0.0, 1.5])
def test_planar_2r_holding_torques(planar_robot, payload_mass):
    """Static holding torques of a planar 2R (uniform rods, payload at the tip)."""
    g, (l1, l2), (m1, m2) = 9.81, (0.7, 0.5), (2.0, 1.2)
    robot = planar_robot(2, lengths=(l1, l2), masses=(m1, m2))
    model = model_from_robot(robot, (0.0, -g, 0.0), NO_LOAD)
    mp = payload_mass
    for q1, q2 in [(0.0, 0.0), (0.3, -1.1), (-2.0, 2.5), (math.pi / 2, 0.0)]:
        c1, c12 = math.cos(q1), math.cos(q1 + q2)
        g2 = g * (m2 * l2 / 2 + mp * l2) * c12
        g1 = g * (m1 * l1 / 2 + (m2 + mp) * l1) * c1 + g2
        q = np.array([q1, q2])
        assert vec(model.gravity_torque(q, mp)) == pytest.approx([g1, g2], rel=1e-12, abs=1e-12)
        x, u = model.static_equilibrium(q, mp)
        assert u == pytest.approx([g1, g2], rel=1e-12, abs=1e-12)


# ---------------------------------------------------------------------- energy
@pytest.mark.pinocchio
@pytest.mark.parametrize("mass,payload", [(0.0, NO_LOAD), (2.5, LOADED)], ids=["no-load", "load"])
def test_energy_matches_pinocchio(rigid_case, mass, payload, pinocchio_model):
    """Rigid arm: energy = Pinocchio kinetic + potential + rotor 0.5 J_r q'^2."""
    pin = pytest.importorskip("pinocchio")
    _, robot = rigid_case
    jr = np.linspace(0.1, 0.3, robot.n)
    robot = dataclasses.replace(
        robot,
        joints=tuple(dataclasses.replace(j, drive=Drive(rotor_inertia=jr[i])) for i, j in enumerate(robot.joints)),
    )
    model = model_from_robot(robot, G_OBLIQUE, payload)
    pm, pd, _ = pinocchio_model(robot, G_OBLIQUE, mass, payload)
    for q, qd, _ in random_states(robot, 8, seed=9):
        kinetic = pin.computeKineticEnergy(pm, pd, q, qd)
        potential = pin.computePotentialEnergy(pm, pd, q)
        expected = kinetic + potential + 0.5 * jr @ qd**2
        assert vec(model.energy(model.state(q, qd=qd), mass))[0] == pytest.approx(expected, rel=1e-10, abs=1e-10)
        # kinetic part is also 0.5 q'^T (M + J_r) q'
        m_full = np.asarray(model.mass_matrix(q, mass)) + np.diag(jr)
        assert 0.5 * qd @ m_full @ qd + potential == pytest.approx(expected, rel=1e-10)


@pytest.mark.pinocchio
def test_energy_elastic_terms(prismatic_robot, pinocchio_model):
    """Elastic arm: link energy + rotors (0.5 J_r theta'^2, 0.5 J_r q'^2 rigid) + springs."""
    pin = pytest.importorskip("pinocchio")
    robot = prismatic_robot(
        elastic=(True, False, True, True), stiffness=(800.0, None, 5e3, 300.0), rotor_inertia=(0.2, 0.07, 0.5, 0.03)
    )
    model = model_from_robot(robot, G_OBLIQUE, LOADED)
    pm, pd, _ = pinocchio_model(robot, G_OBLIQUE, 1.1, LOADED)
    rng = np.random.default_rng(10)
    e = model.elastic_index
    k = np.array([800.0, 5e3, 300.0])
    jr = np.array([0.2, 0.07, 0.5, 0.03])
    for q, qd, _ in random_states(robot, 8, seed=10):
        theta = q[e] + rng.normal(size=3) * 0.05
        thetad = qd[e] + rng.normal(size=3)
        link = pin.computeKineticEnergy(pm, pd, q, qd) + pin.computePotentialEnergy(pm, pd, q)
        rotors = 0.5 * jr[1] * qd[1] ** 2 + 0.5 * jr[e] @ thetad**2
        springs = 0.5 * k @ (q[e] - theta) ** 2
        energy = vec(model.energy(model.state(q, theta, qd, thetad), 1.1))[0]
        assert energy == pytest.approx(link + rotors + springs, rel=1e-10)


# --------------------------------------------------------- f, residual, statics
def mixed_models(planar_robot, puma560_robot, prismatic_robot, damping=0.0, friction=0.0):
    """Mixed rigid/elastic arms (elastic revolute and elastic prismatic joints)."""
    robots = [
        planar_robot(
            3,
            elastic=(False, True, True),
            stiffness=(None, 500.0, 200.0),
            damping=damping,
            friction=friction,
            rotor_inertia=(0.03, 0.05, 0.02),
        ),
        puma560_robot(
            elastic=(True, True, True, False, False, True), friction=bool(friction), base_rpy=(0.0, 0.1, 0.2)
        ),
        prismatic_robot(
            elastic=(True, False, True, False), stiffness=(900.0, None, 4e3, None), rotor_inertia=(0.1, 0.02, 0.4, 0.01)
        ),
    ]
    if damping:
        robots[1] = with_drives(robots[1], damping=damping)
    return [model_from_robot(r, G_OBLIQUE, LOADED) for r in robots]


def test_f_solves_residual(planar_robot, puma560_robot, prismatic_robot):
    """residual(x, f(x, u, m), u, m) = 0 with damping and friction present."""
    models = mixed_models(planar_robot, puma560_robot, prismatic_robot, damping=0.3, friction=0.2)
    rng = np.random.default_rng(12)
    for model in models:
        for _ in range(10):
            x = rng.normal(size=model.nx)
            u = rng.normal(size=model.n) * 20
            m = rng.uniform(0, 5)
            xdot = vec(model.f(x, u, m))
            assert xdot[: model.n + model.ne] == pytest.approx(x[model.n + model.ne :], abs=0)
            r = vec(model.residual(x, xdot, u, m))
            scale = np.linalg.norm(
                vec(
                    model.inverse_dynamics(
                        x[: model.n],
                        x[model.n + model.ne : 2 * model.n + model.ne],
                        xdot[model.n + model.ne : 2 * model.n + model.ne],
                        m,
                    )
                )
            ) + np.linalg.norm(u)
            assert np.linalg.norm(r) <= 1e-10 * scale


def test_static_equilibrium_is_rest(planar_robot, puma560_robot, prismatic_robot):
    """x, u = static_equilibrium(q, m) makes f vanish on mixed rigid/elastic arms."""
    rng = np.random.default_rng(13)
    for model in mixed_models(planar_robot, puma560_robot, prismatic_robot, damping=0.2):
        for m in (0.0, 2.0):
            q = rng.uniform(-1.0, 1.0, model.n)
            x, u = model.static_equilibrium(q, m)
            q_, theta, qd, thetad = model.split(x)
            assert np.array_equal(q_, q) and not qd.any() and not thetad.any()
            g = vec(model.gravity_torque(q, m))
            assert u == pytest.approx(g, rel=1e-14)
            assert theta == pytest.approx(q[model.elastic_index] + g[model.elastic_index] / model.stiffness, rel=1e-14)
            xdot = vec(model.f(x, u, m))
            assert np.max(np.abs(xdot)) <= 1e-9 * max(1.0, np.max(np.abs(g)))


def test_rigid_inverse_inverts_f(rigid_case):
    """All-rigid arm: f(x, rigid_inverse(q, q', q'', m), m) returns q''."""
    _, robot = rigid_case
    robot = with_drives(robot, rotor_inertia=0.2, friction=0.4)
    model = model_from_robot(robot, G_OBLIQUE, LOADED)
    assert model.ne == 0
    for q, qd, qdd in random_states(robot, 6, seed=14):
        u = vec(model.rigid_inverse(q, qd, qdd, 1.3))
        xdot = vec(model.f(model.state(q, qd=qd), u, 1.3))
        assert rel_err(xdot[model.n :], qdd) <= 1e-10


def rigid_twin(robot):
    """The same robot with every joint rigid (rotor inertia and friction kept)."""
    return with_drives(robot, stiffness=None)


@pytest.mark.parametrize("k", [1e2, 1e4, 1e6, 1e8])
def test_slow_manifold_matches_rigid_dynamics(puma560_robot, k):
    """On the slow manifold theta = q + tau_link / k the elastic arm accelerates
    exactly like the rigid arm (link and motor sides), for any k up to 1e8."""
    robot = puma560_robot(elastic=True, stiffness=k, friction=True)
    elastic, rigid = model_from_robot(robot, G_OBLIQUE, LOADED), model_from_robot(rigid_twin(robot), G_OBLIQUE, LOADED)
    rng = np.random.default_rng(15)
    for q, qd, _ in random_states(robot, 5, seed=15):
        u = rng.normal(size=6) * 30
        m = 0.8
        qdd = vec(rigid.f(rigid.state(q, qd=qd), u, m))[6:]
        tau_link = vec(elastic.inverse_dynamics(q, qd, qdd, m))
        x = elastic.state(q, q + tau_link / k, qd, qd)
        acc = vec(elastic.f(x, u, m))[12:]
        # roundoff in k (theta - q) grows like k eps |q| / |tau|
        tol = 1e-9 + 1e-14 * k
        assert rel_err(acc[:6], qdd) <= tol
        assert rel_err(acc[6:], qdd) <= tol


def test_stiff_limit_trajectories_converge(planar_robot):
    """Driven from static equilibrium by a smooth torque, the elastic arm's motion
    approaches the rigid arm's as k grows (error ~ 1/k)."""
    q0 = np.array([-0.4, 0.6])
    duration = 0.6
    errors = []
    rigid = model_from_robot(
        rigid_twin(planar_robot(2, lengths=(0.6, 0.4), masses=(1.5, 0.8), elastic=True, rotor_inertia=0.05)),
        (0.0, -9.81, 0.0),
        NO_LOAD,
    )
    hold = vec(rigid.gravity_torque(q0, 0.0))

    def torque(t):
        s = math.sin(math.pi * t / duration) ** 2  # zero value and slope at t = 0
        return hold + np.array([3.0, -1.0]) * s**2

    def integrate(model, x0):
        f = model.f
        sol = solve_ivp(
            lambda t, x: vec(f(x, torque(t), 0.0)), (0.0, duration), x0, method="DOP853", rtol=1e-10, atol=1e-10
        )
        assert sol.success
        return sol.y[: model.n, -1]

    reference = integrate(rigid, rigid.state(q0))
    for k in (1e3, 1e4, 1e5):
        model = model_from_robot(
            planar_robot(2, lengths=(0.6, 0.4), masses=(1.5, 0.8), elastic=True, stiffness=k, rotor_inertia=0.05),
            (0.0, -9.81, 0.0),
            NO_LOAD,
        )
        x0, _ = model.static_equilibrium(q0, 0.0)
        errors.append(np.max(np.abs(integrate(model, x0) - reference)))
    assert errors[0] < 1e-3
    # first order in 1/k: each decade of stiffness gains one decade of accuracy
    assert errors[1] / errors[0] == pytest.approx(0.1, rel=0.1), errors
    assert errors[2] / errors[1] == pytest.approx(0.1, rel=0.1), errors


# ---------------------------------------------------------- energy conservation
def swing(model, x0, t_final, m=0.0):
    """Integrate the passive arm (u = 0) with DOP853, rtol = atol = 1e-11."""
    f = model.f
    u0 = np.zeros(model.n)
    sol = solve_ivp(
        lambda t, x: vec(f(x, u0, m)),
        (0.0, t_final),
        x0,
        method="DOP853",
        rtol=1e-11,
        atol=1e-11,
        dense_output=False,
        t_eval=np.linspace(0, t_final, 201),
    )
    assert sol.success
    energy = model.map(model.energy, sol.y.T, m).ravel()
    return sol, energy


def test_passive_three_link_swing_conserves_energy(planar_robot):
    """The second seed's 3-link swing (1 m, 1 kg rods, g = 9.82, 30/-30/45 deg), 10 s."""
    robot = planar_robot(3)
    model = model_from_robot(robot, (0.0, -9.82, 0.0), NO_LOAD)
    q0 = np.radians([30.0, -30.0, 45.0])
    sol, energy = swing(model, model.state(q0), 10.0)
    # initial energy: potential only, sum m g y_c
    a1, a2, a3 = np.cumsum(q0)
    y = [0.5 * math.sin(a1), math.sin(a1) + 0.5 * math.sin(a2), math.sin(a1) + math.sin(a2) + 0.5 * math.sin(a3)]
    assert energy[0] == pytest.approx(9.82 * sum(y), rel=1e-14)
    drift = np.max(np.abs(energy - energy[0])) / abs(energy[0])
    assert drift <= 1e-6
    assert np.ptp(sol.y[:3], axis=1).max() > 1.0  # it really swings


def test_passive_elastic_arm_conserves_energy(planar_robot):
    """Passive 3-link arm, one rigid joint with a rotor and two elastic joints (springs)."""
    robot = planar_robot(
        3, elastic=(False, True, True), stiffness=(None, 300.0, 150.0), rotor_inertia=(0.02, 0.05, 0.03)
    )
    model = model_from_robot(robot, (0.0, -9.82, 0.0), LOADED)
    q0 = np.radians([30.0, -30.0, 45.0])
    x0 = model.state(q0, q0[model.elastic_index] + np.array([0.05, -0.08]))
    sol, energy = swing(model, x0, 3.0, m=0.4)
    drift = np.max(np.abs(energy - energy[0])) / abs(energy[0])
    assert drift <= 1e-6
    deflection = sol.y[model.elastic_index] - sol.y[3:5]
    assert np.abs(deflection).max() > 0.01  # the springs work


# -------------------------------------------------------------- elastic inverse
def polynomial_path(coefficients):
    """SX ``t`` and ``q(t)`` with its first four derivatives (ascending powers)."""
    t = ca.SX.sym("t")
    c = np.asarray(coefficients, dtype=float)  # (degree + 1, n)
    q = sum(ca.DM(c[j]) * t**j for j in range(c.shape[0]))
    derivs = [q]
    for _ in range(4):
        derivs.append(ca.jacobian(derivs[-1], t))
    return t, derivs


@pytest.mark.parametrize("case", ["planar", "puma560", "prismatic"])
def test_elastic_inverse_satisfies_residual(case, planar_robot, puma560_robot, prismatic_robot):
    """Along a polynomial q(t), (theta, theta', u) from elastic_inverse with the exact
    theta'' make the implicit dynamics vanish; theta' is the time derivative of theta."""
    if case == "planar":
        robot = planar_robot(
            3,
            elastic=(True, False, True),
            stiffness=(400.0, None, 250.0),
            friction=0.3,
            rotor_inertia=(0.05, 0.02, 0.04),
        )
    elif case == "puma560":
        robot = puma560_robot(elastic=(True, True, True, False, True, False), friction=True)
    else:
        robot = prismatic_robot(elastic=(True, False, True, False), stiffness=(900.0, None, 4e3, None))
    model = model_from_robot(robot, G_OBLIQUE, LOADED)
    n, e = model.n, model.elastic_index
    k = model.stiffness
    rng = np.random.default_rng(16)
    coefficients = rng.normal(size=(7, n)) * np.array([1.0, 1.0, 1.0, 0.5, 0.3, 0.2, 0.1])[:, None]
    coefficients[:, [j.type == "prismatic" for j in robot.joints]] *= 0.2
    t, (q, q1, q2, q3, q4) = polynomial_path(coefficients)
    m = 1.3
    # independent route: theta(t) = q_e + tau_e(t) / k differentiated in t directly
    tau = model.inverse_dynamics(q, q1, q2, m)
    theta = q[e.tolist()] + tau[e.tolist()] / ca.DM(k)
    thetad = ca.jacobian(theta, t)
    thetadd = ca.jacobian(thetad, t)
    path = ca.Function("path", [t], [q, q1, q2, q3, q4, theta, thetad, thetadd])
    for time in np.linspace(0.0, 1.0, 6):
        qv, q1v, q2v, q3v, q4v, th, thd, thdd = (vec(v) for v in path(time))
        th_i, thd_i, u = (vec(v) for v in model.elastic_inverse(qv, q1v, q2v, q3v, q4v, m))
        assert rel_err(th_i, th) <= 1e-12
        assert rel_err(thd_i, thd) <= 1e-10
        x = np.concatenate([qv, th_i, q1v, thd_i])
        xdot = np.concatenate([q1v, thd_i, q2v, thdd])
        r = vec(model.residual(x, xdot, u, m))
        assert np.linalg.norm(r) <= 1e-9 * max(1.0, np.linalg.norm(u)), time
        # and theta' agrees with a central difference of theta(t)
        h = 1e-5
        fd = (vec(path(time + h)[5]) - vec(path(time - h)[5])) / (2 * h)
        assert rel_err(thd_i, fd) <= 1e-7


def test_elastic_inverse_approaches_rigid_inverse(puma560_robot):
    """As k -> inf, elastic_inverse -> (q_e, q_e', rigid_inverse), error ~ 1/k."""
    rng = np.random.default_rng(17)
    q, q1, q2, q3, q4 = rng.normal(size=(5, 6))
    errors = []
    for k in (1e3, 1e5, 1e7):
        model = model_from_robot(puma560_robot(elastic=True, stiffness=k, friction=True), G_STANDARD, LOADED)
        th, thd, u = (vec(v) for v in model.elastic_inverse(q, q1, q2, q3, q4, 0.7))
        u_rigid = vec(model.rigid_inverse(q, q1, q2, 0.7))
        errors.append(rel_err(u, u_rigid))
        assert rel_err(th, q) <= 1e3 / k and rel_err(thd, q1) <= 1e4 / k
    assert errors[2] <= 1e-3
    assert errors[1] == pytest.approx(errors[0] / 100, rel=0.05)
    assert errors[2] == pytest.approx(errors[1] / 100, rel=0.05)


def test_elastic_inverse_on_rigid_arm_is_rigid_inverse(rigid_case):
    """No elastic joint: u of elastic_inverse equals rigid_inverse exactly."""
    _, robot = rigid_case
    model = model_from_robot(with_drives(robot, rotor_inertia=0.1, friction=0.2), G_OBLIQUE, LOADED)
    rng = np.random.default_rng(18)
    q, q1, q2, q3, q4 = rng.normal(size=(5, model.n))
    out = model.elastic_inverse(q, q1, q2, q3, q4, 0.5)
    assert rel_err(vec(out[2]), vec(model.rigid_inverse(q, q1, q2, 0.5))) <= 1e-14


# ----------------------------------------------------------- map and envelope
def test_map_matches_pointwise(puma560_robot):
    """model.map: 2-D per-point rows, 1-D per-point scalars, constants broadcast."""
    model = model_from_robot(puma560_robot(elastic=(True, False, True, False, False, False)), G_STANDARD, LOADED)
    rng = np.random.default_rng(19)
    count = 7
    qs, qds, qdds = rng.normal(size=(3, count, 6))
    ms = rng.uniform(0, 3, count)
    taus = model.map(model.inverse_dynamics, qs, qds, qdds, ms)
    assert taus.shape == (count, 6)
    for i in range(count):
        assert taus[i] == pytest.approx(
            vec(model.inverse_dynamics(qs[i], qds[i], qdds[i], ms[i])), rel=1e-14, abs=1e-12
        )
    const = model.map(model.inverse_dynamics, qs, qds[0], qdds, 2.0)
    for i in range(count):
        assert const[i] == pytest.approx(vec(model.inverse_dynamics(qs[i], qds[0], qdds[i], 2.0)), rel=1e-14, abs=1e-12)
    xs = rng.normal(size=(count, model.nx))
    theta, thetad, u = model.map(model.elastic_inverse, qs, qds, qdds, qds, qdds, 1.0)
    assert theta.shape == (count, model.ne) and u.shape == (count, 6)
    assert model.map(model.energy, xs, ms).shape == (count, 1)


def test_envelope_line_and_cap(planar_robot):
    """DC-motor line intersected with the symmetric cap."""
    robot = planar_robot(2, stall_torque=20.0, no_load_speed=4.0, torque_limit=12.0)
    model = model_from_robot(robot, G_STANDARD, NO_LOAD)
    lower, upper = model.envelope(np.array([[0.0, 2.0], [-4.0, 6.0]]))
    np.testing.assert_allclose(upper, [[12.0, 10.0], [12.0, -10.0]], rtol=1e-15)
    np.testing.assert_allclose(lower, [[-12.0, -12.0], [0.0, -12.0]], rtol=1e-15)


@pytest.mark.parametrize(
    "stall,speed,cap,upper,lower",
    [
        (20.0, 4.0, None, [20.0, 10.0, -10.0], [-20.0, -30.0, -50.0]),
        (None, None, 7.0, [7.0, 7.0, 7.0], [-7.0, -7.0, -7.0]),
        (None, None, None, [np.inf] * 3, [-np.inf] * 3),
    ],
    ids=["line", "cap", "unbounded"],
)
def test_envelope_cases(planar_robot, stall, speed, cap, upper, lower):
    """Line only, cap only, and no limit at all (infinite bounds)."""
    robot = planar_robot(1, stall_torque=stall, no_load_speed=speed, torque_limit=cap)
    model = model_from_robot(robot, G_STANDARD, NO_LOAD)
    lo, up = model.envelope(np.array([[0.0], [2.0], [6.0]]))
    np.testing.assert_allclose(up.ravel(), upper, rtol=1e-15)
    np.testing.assert_allclose(lo.ravel(), lower, rtol=1e-15)


def test_elastic_joint_needs_rotor_inertia(planar_robot):
    """An elastic joint without rotor inertia is rejected, naming the key path."""
    robot = planar_robot(2, elastic=(False, True), rotor_inertia=(0.0, 0.0))
    with pytest.raises(ProblemError, match=r"robot\.joints\[1\]\.drive\.rotor_inertia"):
        model_from_robot(robot, G_STANDARD, NO_LOAD)


def test_buffered_call_equals_casadi_call_and_checks_sizes():
    """:func:`dlcc.model.numeric.call` (arrays handed over as memory) gives CasADi's own
    call, for dense outputs and for an output with a structural zero (densified); an input
    of the wrong size is refused rather than read past its end."""
    from dlcc.model import numeric

    x = ca.SX.sym("x", 3)
    k = ca.SX.sym("k", 2)
    f = ca.Function(
        "f", [x, k], [ca.vertcat(ca.sin(x[0]) * k[0], x[1] * x[2] + k[1]), ca.jacobian(ca.vertcat(x[0] ** 2, 3.0), x)]
    )
    mapped = f.map("f_5", "serial", 5, [1], [])  # k shared by the 5 points
    rng = np.random.default_rng(2)
    points, shared = rng.standard_normal((5, 3)), rng.standard_normal(2)
    first, second = numeric.call(mapped, [points, shared])
    expected = mapped(points.T, shared)
    assert np.array_equal(first, np.asarray(expected[0]).T)
    assert np.array_equal(second, np.asarray(ca.densify(expected[1])).T)
    assert first.shape == (5, 2) and second.shape == (15, 2)
    dense_only = ca.Function("g", [x], [2 * x]).map(4)
    (out,) = numeric.call(dense_only, [points[:4]])
    assert np.array_equal(out, 2 * points[:4])
    with pytest.raises(ValueError, match="input 0 has 9 elements, expected 12"):
        numeric.call(dense_only, [points[:3]])
