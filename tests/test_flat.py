"""The flat transcription (``solver.scheme = "flat"``, DESIGN section 7).

Checked against: the model's own flatness inverse (fixed stiffness) and the
closed-form exact-tracking payload of the elastic lift; Hermite-Simpson (an
independent transcription of the ODE); re-integration with ``dlcc.simulate``
(SciPy DOP853, independent of the CVODES verifier); monotonicity in ``R_p``
(a relaxation); an infeasible cube, which must fail honestly.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import dlcc
from dlcc.model import build_model
from dlcc.problem import ProblemError
from dlcc.model.flat import flat_inverse
from dlcc.solvers.collocation import resolved_scheme
from dlcc.solvers.collocation.flat.bspline import Spline, interval_samples
from dlcc.solvers.collocation.driver import AUTO_FLAT_INSTRUCTIONS
from dlcc.solvers.collocation.flat import refine as flat_module
from dlcc.solvers.collocation.flat.transcription import FlatTranscription, uniform_checks
from dlcc.solvers.collocation.flat.sensitivity import ModelRows
from dlcc.solvers.collocation.setup import exact_tracking_guess, scales_of
from dlcc.trajectory import build_path
from test_collocation import lift_exact_payload, lift_problem

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
TWO_LINK = PROBLEMS / "two_link_elastic.toml"


def rod(mass=1.0, length=1.0):
    """A uniform slender rod along x of its frame (the frame sits at its far end)."""
    inertia = mass * length**2 / 12
    return {"mass": mass, "com": [-length / 2, 0.0, 0.0], "inertia": [0.0, inertia, inertia, 0.0, 0.0, 0.0]}


def three_link_problem(**solver):
    """Planar 3R elastic arm in the vertical plane (links 0.6 m, 0.5 m, 0.4 m)."""
    joints = []
    for a, mass, stall, speed in ((0.6, 1.0, 60.0, 8.0), (0.5, 0.8, 30.0, 10.0), (0.4, 0.5, 15.0, 12.0)):
        joints.append(
            {
                "type": "revolute",
                "a": a,
                "link": rod(mass, a),
                "drive": {"stiffness": 3000.0, "rotor_inertia": 0.03, "stall_torque": stall, "no_load_speed": speed},
            }
        )
    return dlcc.problem_from_dict(
        {
            "problem": {"name": "three-link-elastic", "gravity": [0.0, -9.81, 0.0]},
            "robot": {"joints": joints},
            "payload": {"experimental_mass": 1.0},
            "trajectory": {"duration": 1.0, "space": "joint", "start": [-1.2, 0.3, 0.2], "goal": [0.2, 1.0, -0.4]},
            "constraints": {"deflection": 0.01, "settle": True},
            "solver": {"method": "collocation", **solver},
        }
    )


def test_flat_inverse_with_symbolic_stiffness_matches_the_model():
    """The NLP's inverse (stiffness an input) equals the model's (stiffness built in)."""
    model = build_model(dlcc.load_problem(TWO_LINK))
    rng = np.random.default_rng(3)
    for _ in range(5):
        d = [rng.standard_normal(model.n) for _ in range(5)]
        m = float(rng.uniform(0.0, 2.0))
        theta_e, w, u, wd = flat_inverse(model)(*d, m, model.stiffness)
        ref_theta, ref_thetad, ref_thetadd, ref_u = model.elastic_inverse_full(*d, m)
        assert np.allclose(np.asarray(wd).ravel(), np.asarray(ref_thetadd).ravel(), rtol=1e-12, atol=1e-12)
        assert np.allclose(np.asarray(theta_e).ravel(), np.asarray(ref_theta).ravel(), rtol=1e-12, atol=1e-12)
        assert np.allclose(np.asarray(w).ravel(), np.asarray(ref_thetad).ravel(), rtol=1e-12, atol=1e-12)
        assert np.allclose(np.asarray(u).ravel(), np.asarray(ref_u).ravel(), rtol=1e-12, atol=1e-12)


def test_closed_form_drive_sensitivities_equal_the_rows_of_moved_models(monkeypatch):
    """dm*/dJ_r and dm*/dB from the motor accelerations and speeds (``drive_slopes``) equal,
    to 1e-8, the forward differences of the rows evaluated with a model whose constant is
    moved (the path every other model constant takes); the rest of the report is unchanged."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"robot.joints[1].drive.torque_limit": 20.0})
    options = dict(scheme="flat", nodes=20, refine=False)
    closed = dlcc.solve(problem, **options)
    monkeypatch.delattr(ModelRows, "drive_slopes")
    moved = dlcc.solve(problem, **options)
    assert closed.success and closed.payload == moved.payload
    drive_keys = [k for k in closed.sensitivities if k.endswith(("rotor_inertia", "friction"))]
    assert len(drive_keys) == 4
    for key, value in moved.sensitivities.items():
        if key in drive_keys:
            assert abs(value) > 1e-4, key
            assert closed.sensitivities[key] == pytest.approx(value, rel=1e-8), key
        else:
            assert closed.sensitivities[key] == value, key


def test_moved_models_rows_in_one_evaluation_equal_each_models_own(monkeypatch):
    """The report's rows of all moved models (link masses, tool point) from one function with
    their common subexpressions shared give the sensitivities that each moved model's own
    flatness inverse gives, evaluated one model at a time."""
    problem = dlcc.load_problem(TWO_LINK)
    options = dict(scheme="flat", nodes=20, refine=False)
    batched = dlcc.solve(problem, **options)
    monkeypatch.delattr(ModelRows, "models_rows")
    one_by_one = dlcc.solve(problem, **options)
    assert batched.success and batched.payload == one_by_one.payload
    moved = [k for k in batched.sensitivities if k.endswith("link.mass") or k.startswith("payload.tool")]
    assert len(moved) == 5 and any(abs(batched.sensitivities[k]) > 1e-3 for k in moved)
    assert list(batched.sensitivities) == list(one_by_one.sensitivities)
    for key, value in one_by_one.sensitivities.items():
        if value is None:  # undefined in the flat scheme (spring damping)
            assert batched.sensitivities[key] is None, key
        else:
            assert batched.sensitivities[key] == pytest.approx(value, rel=1e-12, abs=1e-15), key


def test_exact_control_reintegrated_by_simulate_stays_in_the_cube_and_envelope():
    """The spline's own u(t), integrated by dlcc.simulate (DOP853) from the static
    equilibrium, keeps the tool within 1.02 R_p and the torques within the envelope."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 40, "solver.refine": False})
    result = dlcc.solve(problem, scheme="flat")
    assert result.success, result.status
    assert result.extra["scheme"] == "flat"
    sim = dlcc.simulate(problem, payload=result.payload, control=result)
    rp = problem.constraints.deflection
    deviation = np.max(np.abs(sim.tool - sim.tool_desired))
    assert deviation <= 1.02 * rp, deviation
    model = build_model(problem)
    lower, upper = model.envelope(sim.thetad)
    u = result.control(sim.t)
    excess = np.maximum(0.0, np.maximum(u - upper, lower - u))
    assert np.all(excess <= 1e-3 * model.stall_torque[None, :] + 1e-9), excess.max()
    # and the re-integrated links follow the planned spline
    spline = result["_collocation"]
    planned = Spline(spline["breakpoints"], spline["control"], problem.trajectory.duration).derivatives(sim.t)[0]
    assert np.max(np.abs(planned - sim.q)) < 1e-6


def test_bdf_takes_over_when_the_adams_reintegration_fails_and_both_agree(monkeypatch):
    """The re-integration tries Adams first, BDF where Adams fails (here: allowed one step).
    Two different CVODES methods give the same deviation and envelope figures on the same
    spline; when neither integrates, the result fails and says why for both."""
    from dlcc.solvers.collocation.flat import verify as flat_verify

    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 30, "solver.refine": False})
    adams = dlcc.solve(problem, scheme="flat", sensitivities=False)
    assert adams.success, adams.status
    assert adams.verification["integrator"].startswith("cvodes Adams")
    monkeypatch.setitem(flat_verify.INTEGRATORS, "Adams", {**flat_verify.INTEGRATORS["Adams"], "max_num_steps": 1})
    flat_verify._VERIFIERS.clear()
    bdf = dlcc.solve(problem, scheme="flat", sensitivities=False)
    flat_verify._VERIFIERS.clear()
    assert bdf.success, bdf.status
    assert bdf.verification["integrator"].startswith("cvodes BDF")
    assert bdf.payload == pytest.approx(adams.payload, rel=1e-12)  # the same spline, verified twice
    for key in ("max_deviation_m", "max_envelope_violation_nm"):
        assert bdf.verification[key] == pytest.approx(adams.verification[key], rel=1e-5, abs=1e-6), key
    assert bdf.verification["max_tracking_error_rad"] < 1e-6
    monkeypatch.setitem(flat_verify.INTEGRATORS, "BDF", {**flat_verify.INTEGRATORS["BDF"], "max_num_steps": 1})
    neither = dlcc.solve(problem, scheme="flat", sensitivities=False)
    flat_verify._VERIFIERS.clear()
    assert not neither.success and neither.status == "verification_failed"
    assert neither.verification["integrator"].startswith("failed: Adams: ")
    assert "; BDF: " in neither.verification["integrator"]


def test_deflection_to_zero_approaches_exact_tracking():
    """Elastic lift on the nonic (derivatives to the fourth zero at both ends): as R_p -> 0
    the flat payload decreases towards the closed-form exact-tracking payload, never below."""
    k = 2.0e4
    exact = lift_exact_payload(stiffness=k, path="nonic")
    payloads = []
    for rp in (1e-3, 1e-4, 1e-5):
        result = dlcc.solve(lift_problem(stiffness=k, path="nonic", nodes=30, deflection=rp), scheme="flat")
        assert result.success, (rp, result.status)
        payloads.append(result.payload)
    gaps = np.array(payloads) - exact
    assert np.all(gaps > -1e-4 * exact), (payloads, exact)
    assert gaps[2] < 0.5 * gaps[1] and gaps[1] < 0.5 * gaps[0], gaps


def test_payload_non_decreasing_in_deflection():
    """A larger cube is a relaxation: the flat payload never decreases in R_p."""
    base = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 30, "solver.refine": False})
    payloads = []
    for rp in (0.005, 0.01, 0.02, 0.05):
        result = dlcc.solve(base.with_values({"constraints.deflection": rp}), scheme="flat")
        assert result.extra["refinements"][0]["status"] == "Solve_Succeeded", rp
        payloads.append(result.extra["candidate_payload_kg"])
    assert np.all(np.diff(payloads) >= -1e-6 * max(payloads)), payloads
    assert payloads[-1] > payloads[0]


def test_a_cube_the_spline_cannot_reach_fails_honestly():
    """The quintic path starts with jerk; the motion must start at rest with zero jerk.
    Within a 1 micrometre cube on four knot intervals (no refinement) no such spline
    exists: the solve must fail with no payload and a solver status."""
    problem = dlcc.load_problem(TWO_LINK).with_values(
        {"constraints.deflection": 1e-6, "solver.nodes": 4, "solver.refine": False}
    )
    result = dlcc.solve(problem, scheme="flat")
    assert not result.success
    assert np.isnan(result.payload)
    assert result.status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert result.to_dict()["payload_kg"] is None


def test_spring_damping_is_rejected_in_one_line_naming_the_key():
    """Spring damping makes the arm not flat: the flat scheme refuses it, naming the key
    (from dlcc.solve and from the NLP itself)."""
    problem = dlcc.load_problem(TWO_LINK).with_values(
        {"robot.joints[1].drive.damping": 0.5, "solver.nodes": 20, "solver.refine": False}
    )
    with pytest.raises(ProblemError, match=r"robot\.joints\[1\]\.drive\.damping") as info:
        dlcc.solve(problem, scheme="flat")
    assert "\n" not in str(info.value)
    model = build_model(problem)
    path = build_path(problem, model)
    breakpoints = np.linspace(0.0, 1.0, 5)
    z, m, _ = exact_tracking_guess(model, path, np.linspace(0.0, 1.0, 9))
    with pytest.raises(ProblemError, match=r"robot\.joints\[1\]\.drive\.damping"):
        FlatTranscription(
            model,
            breakpoints,
            uniform_checks(breakpoints),
            "tracking",
            True,
            (0, 1),
            (0, 1),
            scales_of(model, problem, path, (z, m)),
            (None, None),
            model.torque_limit,
            {},
        )


def test_the_first_interval_is_graded_and_halving_keeps_the_old_knots():
    """Rest at the start (and at the end when required) gets geometrically graded knots;
    refinement only adds knots, so the refined spline space contains the old one
    (knot insertion reproduces the old curve exactly)."""
    b = flat_module.initial_breakpoints(10, end_at_rest=False)
    h = 0.1
    expected_start = h * 0.5 ** np.arange(flat_module.GRADING, 0, -1)
    assert np.allclose(b[1 : 1 + flat_module.GRADING], expected_start)
    assert np.allclose(b[1 + flat_module.GRADING :], np.linspace(h, 1.0, 10))
    both = flat_module.initial_breakpoints(10, end_at_rest=True)
    assert np.allclose(1.0 - both[::-1], both)
    marked = np.zeros(b.size - 1, dtype=bool)
    marked[[0, 5]] = True
    finer = flat_module.halved(b, marked)
    assert finer.size == b.size + 2 and set(b) <= set(finer)
    rng = np.random.default_rng(0)
    coarse = Spline(b, rng.standard_normal((b.size - 1 + 5, 2)), 2.0)
    t = np.linspace(0.0, 2.0, 301)
    for got, want in zip(coarse.refined(finer).derivatives(t), coarse.derivatives(t)):
        assert np.allclose(got, want, rtol=1e-8, atol=1e-8 * np.abs(want).max())


def test_piece_derivatives_of_a_b_spline_satisfy_the_continuity_rows_and_convert_back():
    """A quintic B-spline with simple knots (SciPy) is C4, so its derivatives at the knots
    satisfy the NLP's linear continuity rows exactly; unpacking them gives the same
    control points back, and the check-point values S w equal SciPy's derivatives."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 6})
    model = build_model(problem)
    path = build_path(problem, model)
    breakpoints = flat_module.initial_breakpoints(6, end_at_rest=True)
    checks = uniform_checks(breakpoints)
    z, m, _ = exact_tracking_guess(model, path, np.linspace(0.0, 1.0, 9))
    tr = FlatTranscription(
        model,
        breakpoints,
        checks,
        "tracking",
        False,
        (0, 1),
        (0, 1),
        scales_of(model, problem, path, (z, m)),
        (None, None),
        model.torque_limit,
        {"print_level": 0, "sb": "yes"},
        1.0,
    )
    rng = np.random.default_rng(5)
    control = rng.standard_normal((breakpoints.size - 1 + 5, model.n))
    w = tr.pack(control, 0.3)
    linear = tr._linear_rows()
    rows = linear[: (tr.N - 1) * 5 * model.n]
    relative = np.abs(rows @ w) / (abs(rows) @ np.abs(w))
    assert np.max(relative) < 1e-12, np.max(relative)
    back, m_back, pieces = tr.unpack(w)
    assert m_back == pytest.approx(0.3)
    assert np.allclose(back, control, atol=1e-8)
    y = (tr.basis @ w).reshape(tr.P, 5 * model.n + 1)
    spline = Spline(breakpoints, control, 1.0)
    for r, values in enumerate(spline.derivatives(checks)):
        assert np.allclose(y[:, r * model.n : (r + 1) * model.n], values, rtol=1e-9, atol=1e-9 * np.abs(values).max())


def test_dense_rows_equal_the_envelope_and_cube_of_the_elastic_inverse():
    """The dense check's rows (the compiled check-point function mapped over each piece's
    samples) equal the torque-speed lines ``u / tau_s + w / w_0`` of the model's own
    elastic inverse (:meth:`Spline.motion`) and the cube rows of its forward kinematics,
    at the same samples, for a spline given by control points and by its pieces."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 6})
    model = build_model(problem)
    path = build_path(problem, model)
    breakpoints = flat_module.initial_breakpoints(6, end_at_rest=True)
    z, m, _ = exact_tracking_guess(model, path, np.linspace(0.0, 1.0, 9))
    tr = FlatTranscription(
        model,
        breakpoints,
        uniform_checks(breakpoints),
        "tracking",
        False,
        (0, 1),
        (0, 1),
        scales_of(model, problem, path, (z, m)),
        (None, None),
        model.torque_limit,
        {"print_level": 0, "sb": "yes"},
        1.0,
    )
    rng = np.random.default_rng(11)
    control = 0.3 * rng.standard_normal((breakpoints.size - 1 + 5, model.n))
    params = tr.parameters(model, problem, path, 1.0)
    count = 7
    s = interval_samples(breakpoints, count + 1)
    desired = path.tool_desired(s)
    rp = problem.constraints.deflection
    by_control = Spline(breakpoints, control, 1.0)
    by_pieces = Spline(breakpoints, control, 1.0, tr.unpack(tr.pack(control, 0.4))[2])
    for spline in (by_control, by_pieces):
        rows = tr.dense_rows(params, spline, 0.4, count, desired)
        motion = spline.motion(model, s, 0.4)
        tool = model.map(model.tool_position, motion["q"])
        assert rows.shape == (s.size, len(tr.row_layout))
        cube = iter((0, 1))
        for r, (kind, j) in enumerate(tr.row_layout):
            if kind == "cube":
                axis = next(cube)
                expected = (tool[:, axis] - desired[:, axis]) / rp
            else:
                assert kind == "torque-speed"
                expected = motion["u"][:, j] / model.stall_torque[j] + motion["thetad"][:, j] / model.no_load_speed[j]
            assert np.allclose(rows[:, r], expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max()), (kind, j)


def test_flat_time_limit_stops_without_a_payload():
    """Past solver.max_time the flat solve stops with status time_limit and no payload."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.max_time": 1e-3})
    result = dlcc.solve(problem, scheme="flat")
    assert not result.success
    assert result.status == "time_limit"
    assert np.isnan(result.payload) and result.to_dict()["payload_kg"] is None


def test_joint_limits_far_from_the_path_get_rows_only_when_the_motion_reaches_them(monkeypatch):
    """Joint-limit rows are left out where the path keeps 10 % of the range from the limits
    (the two-link arm, limits +-3.1416 rad around a path in [-pi/2, pi/2]) and kept where it
    comes closer (elbow limit 1.5708 rad, the goal pi/2). Told that no limit is near, the solve
    finds the elbow past 1.5708 rad on the exact motion, adds its rows and solves again:
    the payload of the solve with rows from the start, and the motion within the limit."""
    base = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 20, "solver.refine": False})
    model = build_model(base)
    q_path = build_path(base, model).evaluate(np.linspace(0.0, 1.0, 81))[0]
    assert flat_module.limit_joints_near(base, q_path, (0, 1)) == set()
    tight = base.with_values({"robot.joints[1].limits": [-3.1416, 1.5708]})
    assert flat_module.limit_joints_near(tight, q_path, (0, 1)) == {1}
    rows_first = dlcc.solve(tight, scheme="flat")
    monkeypatch.setattr(flat_module, "LIMIT_MARGIN", -1.0)
    lazy = dlcc.solve(tight, scheme="flat")
    assert rows_first.success and lazy.success, (rows_first.status, lazy.status)
    assert [r.get("joint_limit_rows_added") for r in lazy.extra["refinements"]][0] == [1]
    assert lazy.extra["joint_limit_rows"] == [1]
    spline = Spline(lazy["_collocation"]["breakpoints"], lazy["_collocation"]["control"], 1.0)
    q = spline.derivatives(np.linspace(0.0, 1.0, 4001))[0]
    assert q[:, 1].max() <= 1.5708 + 1e-6, q[:, 1].max()
    assert abs(lazy.payload - rows_first.payload) <= 1e-3 * rows_first.payload, (lazy.payload, rows_first.payload)
    # a sweep neighbour warm-started from it starts with the elbow's rows (its multipliers fit them)
    warm = dlcc.solve(tight.with_values({"constraints.deflection": 0.012}), scheme="flat", initial_guess=lazy)
    assert warm.success, warm.status
    assert "joint_limit_rows_added" not in warm.extra["refinements"][0]
    assert warm.extra["joint_limit_rows"] == [1]


def test_a_redundant_arm_has_rows_for_every_limited_joint_from_its_first_nlp():
    """The planar 3R in its plane has two cube axes for three joints, so the cube leaves the
    motion free in joint space. Its path keeps joint 2 within [-0.4, 0.2] rad, more than
    10 % of the range from limits of +-0.55 rad, yet the free optimum (no limits) swings
    joint 2 past 0.55 rad: the path's distance says nothing about the optimum's. So every
    limited joint has rows from the first NLP, none is added later, and the solve ends
    within the limits (to 1e-4 rad at 4001 samples: the rows hold at the check points),
    below the payload without limits. (A joint found past a limit later gets its rows:
    ``test_joint_limits_far_from_the_path_get_rows_only_when_the_motion_reaches_them``.)"""
    limits = {f"robot.joints[{j}].limits": [-3.1416, 3.1416] for j in (0, 1)}
    base = three_link_problem(nodes=20, refine=False)
    free = dlcc.solve(base, scheme="flat", sensitivities=False)
    free_spline = Spline(free["_collocation"]["breakpoints"], free["_collocation"]["control"], 1.0)
    assert np.abs(free_spline.positions(np.linspace(0.0, 1.0, 4001))[:, 2]).max() > 0.56
    limited = base.with_values({**limits, "robot.joints[2].limits": [-0.55, 0.55]})
    model = build_model(limited)
    q_path = build_path(limited, model).evaluate(np.linspace(0.0, 1.0, 81))[0]
    assert np.abs(q_path[:, 2]).max() <= 0.4 + 1e-9
    assert flat_module.limit_joints_near(limited, q_path, (0, 1)) == {0, 1, 2}
    assert flat_module.limit_joints_near(limited, q_path, (0, 1, 2)) == set()
    result = dlcc.solve(limited, scheme="flat", sensitivities=False)
    assert free.success and result.success, (free.status, result.status)
    assert not any(r.get("joint_limit_rows_added") for r in result.extra["refinements"])
    assert result.extra["joint_limit_rows"] == [0, 1, 2]
    spline = Spline(result["_collocation"]["breakpoints"], result["_collocation"]["control"], 1.0)
    q = spline.positions(np.linspace(0.0, 1.0, 4001))
    assert np.abs(q[:, 2]).max() <= 0.55 + 1e-4, np.abs(q[:, 2]).max()
    assert result.payload < free.payload
    # the re-integrated motion is checked against the limits too: it follows the plan, so
    # its excess at the verification samples cannot exceed the plan's at 4001 samples
    passed = result.verification["max_joint_limit_violation"]
    assert 0.0 <= passed <= max(np.abs(q[:, 2]).max() - 0.55, 0.0) + 1e-8, passed
    assert passed == 0.0 or result.verification["max_joint_limit_violation_joint"] == 2


def test_a_tight_limit_tolerance_makes_the_dense_check_hold_the_limits_between_check_points():
    """The dense check evaluates the joint-limit rows between the check points too: with
    ``solver.limit_tolerance`` = 1e-6 the planar 3R's joint 2, which passes its +-0.55 rad
    limits between check points by about 2e-5 rad, gets check points where it does, and
    the exact motion then stays within 1e-6 of the range at its dense samples (within
    1.5e-6 at 4001 samples)."""
    limits = {f"robot.joints[{j}].limits": [-3.1416, 3.1416] for j in (0, 1)}
    problem = three_link_problem(nodes=20, refine=False, limit_tolerance=1e-6).with_values(
        {**limits, "robot.joints[2].limits": [-0.55, 0.55]}
    )
    result = dlcc.solve(problem, scheme="flat", sensitivities=False)
    assert result.success, result.status
    records = result.extra["refinements"]
    excess = [r.get("dense_joint_limit_excess") for r in records]
    assert max((e for e in excess if e is not None), default=0.0) > 1.1e-6, excess
    assert records[-1]["check_points"] > records[0]["check_points"], [r["check_points"] for r in records]
    spline = Spline(result["_collocation"]["breakpoints"], result["_collocation"]["control"], 1.0)
    q = spline.positions(np.linspace(0.0, 1.0, 4001))
    # the dense check samples 24 points per knot interval: between them a peak may rise a little more
    assert np.abs(q[:, 2]).max() <= 0.55 + 1.5e-6, np.abs(q[:, 2]).max() - 0.55
    assert result.verification["max_joint_limit_violation"] <= 1.1e-6


def test_a_payload_that_rose_without_agreeing_is_dense_checked_before_refining():
    """Two-link, R_p = 2 cm: the 164-interval payload rises past the 108-interval one by more
    than the agreement (1e-3), so its knots get dense-check rounds (more check points, the
    same intervals) before they are halved; the answer then verifies by re-integration."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"constraints.deflection": 0.02})
    result = dlcc.solve(problem, scheme="flat", sensitivities=False)
    assert result.success, result.status
    records = result.extra["refinements"]
    meshes = [r["intervals"] for r in records]
    rises = [
        i
        for i in range(1, len(records))
        if records[i]["intervals"] > records[i - 1]["intervals"]
        and records[i]["payload_kg"] > records[i - 1]["payload_kg"] * (1 + flat_module.AGREEMENT)
    ]
    assert rises, meshes  # the case this test is about occurs
    i = rises[0]
    assert records[i + 1]["intervals"] == records[i]["intervals"]
    assert records[i + 1]["check_points"] > records[i]["check_points"]
    assert result.verification["max_violation_ratio"] <= 1.0


def test_refinement_splits_only_where_check_points_are_active():
    """Knot refinement halves the intervals whose check points carry multipliers (the
    constraints that hold the payload down) and their neighbours, and leaves the rest:
    on the two-link arm nothing binds between ~0.6 s and the end, so knots stay as they were there."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 20})
    result = dlcc.solve(problem, scheme="flat")
    assert result.success, result.status
    sizes = [r["intervals"] for r in result.extra["refinements"]]
    assert len(sizes) >= 2 and sizes[1] < 2 * sizes[0], sizes
    breaks = result["_collocation"]["breakpoints"]
    widths = np.diff(breaks)
    assert np.isclose(widths, 1.0 / 20).sum() >= 3, widths
    assert widths[breaks[:-1] < 0.3].max() < 1.0 / 20


def test_warm_start_from_a_neighbour_agrees_with_a_cold_solve():
    """A sweep neighbour (R_p 1 cm -> 1.2 cm) warm-started from a flat result starts on that
    result's coarser knot set, refines from there, and lands where a cold solve lands
    (both within the refinement's agreement); the larger cube carries more."""
    base = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 20})
    neighbour = dlcc.solve(base, scheme="flat")
    assert neighbour.success, neighbour.status
    coarse = neighbour["_collocation"]["coarse_breakpoints"]
    assert coarse is not None
    moved = base.with_values({"constraints.deflection": 0.012})
    warm = dlcc.solve(moved, scheme="flat", initial_guess=neighbour)
    cold = dlcc.solve(moved, scheme="flat")
    assert warm.success and cold.success, (warm.status, cold.status)
    assert warm.extra["refinements"][0]["intervals"] == coarse.size - 1
    assert warm.payload > neighbour.payload
    assert abs(warm.payload - cold.payload) <= 2e-3 * cold.payload, (warm.payload, cold.payload)


@pytest.mark.slow
def test_flat_agrees_with_hermite_simpson_on_the_two_link_arm():
    """The verified flat payload, knots refined until two successive payloads agree to
    0.1 %, and the verified, refined Hermite-Simpson payload within 0.5 %."""
    problem = dlcc.load_problem(TWO_LINK)
    flat = dlcc.solve(problem, scheme="flat", nodes=40)
    hs = dlcc.solve(problem, scheme="hermite-simpson")
    assert flat.success, flat.status
    assert hs.success, hs.status
    assert abs(flat.payload - hs.payload) <= 0.005 * hs.payload, (flat.payload, hs.payload)


@pytest.mark.slow
def test_flat_agrees_with_hermite_simpson_on_a_three_link_arm(monkeypatch):
    """The verified flat payload, knots doubled from 80 until two successive payloads agree
    to 0.5 % (not the default 0.1 %, to keep the test short), and the verified, refined
    Hermite-Simpson payload within 1 % (elastic 3R)."""
    monkeypatch.setattr(flat_module, "AGREEMENT", 5e-3)
    problem = three_link_problem(nodes=100)
    flat = dlcc.solve(problem, scheme="flat", nodes=80)
    hs = dlcc.solve(problem, scheme="hermite-simpson")
    assert flat.success, flat.status
    assert hs.success, hs.status
    assert abs(flat.payload - hs.payload) <= 0.01 * hs.payload, (flat.payload, hs.payload)


def test_point_to_point_reaches_the_goal_at_rest_and_carries_at_least_tracking():
    """Point-to-point (free path, rest at both ends) verified, ends on the goal, and carries
    at least the tracking payload of the same arm between the same poses."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 20, "solver.refine": False})
    free = dlcc.solve(problem, scheme="flat", mode="point-to-point")
    tracking = dlcc.solve(problem, scheme="flat")
    assert free.success, free.status
    assert tracking.success, tracking.status
    assert free.payload >= tracking.payload
    assert np.allclose(free.trajectory["q"][-1], problem.trajectory.goal, atol=1e-6)
    assert free.verification["goal_error"] <= problem.solver.goal_tolerance


@pytest.mark.slow
def test_long_unstable_motion_verifies_interval_by_interval():
    """korayem2009_mobile_circle (25 s, open-loop unstable, so the open-loop re-integration
    from t = 0 drifts): on sampled knot intervals the spline's u(t), integrated by SciPy
    (DOP853, independent of the CVODES verifier) from the planned state, follows the
    planned q to 1e-6 rad, and the dense check keeps the tool in the cube."""
    from scipy.integrate import solve_ivp

    problem = dlcc.load_problem(PROBLEMS / "korayem2009_mobile_circle.toml")
    result = dlcc.solve(problem, method="collocation", scheme="flat", nodes=100)
    assert result.success, (result.status, result.verification)
    assert "restarted" in result.verification["integrator"]
    assert result.verification["max_cube_violation_m"] == 0.0
    assert result.extra["refinements"][-1]["dense_cube_excess_m"] == 0.0
    model = build_model(problem)
    saved = result["_collocation"]
    duration = problem.trajectory.duration
    spline = Spline(saved["breakpoints"], saved["control"], duration)
    edges = saved["breakpoints"] * duration
    f = model.f
    for k in np.linspace(0, edges.size - 2, 6).astype(int):
        a, b = edges[k], edges[k + 1]
        motion = spline.motion(model, np.array([a]), result.payload)
        x0 = model.state(motion["q"], motion["theta_e"], motion["qd"], motion["thetad_e"])[0]

        def rhs(t, x):
            return np.asarray(f(x, result.control(np.array([t]))[0], result.payload)).ravel()

        sol = solve_ivp(rhs, (a, b), x0, method="DOP853", rtol=1e-10, atol=1e-12)
        assert sol.success
        planned = spline.derivatives(np.array([b]))[0][0]
        assert np.max(np.abs(sol.y[: model.n, -1] - planned)) < 1e-6, (k, sol.y[: model.n, -1] - planned)


def test_auto_scheme_is_flat_where_it_applies_and_is_fast():
    """``solver.scheme = "auto"`` (the default): flat on the two-link arm; Hermite-Simpson
    with spring damping (not flat), with R_p = 0 (exact tracking) and on arms whose
    flatness inverse is large (PUMA 560, 4406 instructions > 2500)."""
    two_link = dlcc.load_problem(TWO_LINK)
    assert two_link.solver.scheme == "auto"
    model = build_model(two_link)
    assert flat_inverse(model).n_instructions() <= AUTO_FLAT_INSTRUCTIONS
    assert resolved_scheme(two_link, model) == "flat"
    assert resolved_scheme(two_link.with_values({"solver.scheme": "radau"}), model) == "radau"
    exact = two_link.with_values({"constraints.deflection": 0.0})
    assert resolved_scheme(exact, build_model(exact)) == "hermite-simpson"
    damped = two_link.with_values({"robot.joints[1].drive.damping": 0.5})
    assert resolved_scheme(damped, build_model(damped)) == "hermite-simpson"
    puma = dlcc.load_problem(PROBLEMS / "puma560.toml")
    puma_model = build_model(puma)
    assert flat_inverse(puma_model).n_instructions() > AUTO_FLAT_INSTRUCTIONS
    assert resolved_scheme(puma, puma_model) == "hermite-simpson"
    result = dlcc.solve(damped, nodes=20, refine=False, max_iter=3, sensitivities=False)
    assert result.extra["scheme"] == "hermite-simpson"
    assert "hermite-simpson" in result.summary().splitlines()[1]


def test_knots_are_halved_on_infeasibility_only_when_the_path_leaves_the_cube():
    """A stall torque below the holding torque (pendulum of test_collocation, 2 N m against
    up to 4.9 N m by hand) is infeasible at any resolution: one NLP, and a note. A 1
    micrometre cube the path's own spline leaves (the path starts with jerk, the spline at
    rest) is worth finer knots: they are tried."""
    from test_collocation import pendulum_problem

    weak = dlcc.solve(pendulum_problem(stall=2.0, deflection=0.01, nodes=20), scheme="flat")
    assert not weak.success and "Infeasible" in weak.status
    assert len(weak.extra["refinements"]) == 1
    assert any("finer knots would not make it feasible" in w for w in weak.warnings)
    tiny = dlcc.load_problem(TWO_LINK).with_values({"constraints.deflection": 1e-6, "solver.nodes": 4})
    result = dlcc.solve(tiny, scheme="flat", max_refinements=1)
    assert not result.success
    intervals = [r["intervals"] for r in result.extra["refinements"]]
    assert len(intervals) == 2 and intervals[1] == 2 * intervals[0]
