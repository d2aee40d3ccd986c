"""Design studies (DESIGN section 9): fastest motion, motor sizing, robust capacity.

The expectations come from outside the studies' code: closed forms (a rigid link
swung in a horizontal plane by a capped motor, an outstretched arm held at rest),
round trips through the ordinary solver (the payload asked for must be the capacity
that ``dlcc.solve`` finds at the returned duration or scale, and a slightly smaller
value must not carry it), hand-worked polynomial sets, and orderings that hold
exactly (one command for every scenario carries at most what each scenario carries
alone).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import dlcc
from dlcc.cli import main
from dlcc.studies.sets import RowPolynomials
from dlcc.studies import fastest, retimed, size_motors
from dlcc.trajectory import build_path

ROOT = Path(__file__).resolve().parents[1]
TWO_LINK = ROOT / "problems" / "two_link_elastic.toml"
G = 9.81
STALL_KEYS = [
    "robot.joints[0].drive.stall_torque",
    "robot.joints[0].drive.no_load_speed",
    "robot.joints[1].drive.stall_torque",
    "robot.joints[1].drive.no_load_speed",
]


def link_problem(cap=20.0, rotor=0.1, mass=2.0, length=0.8, swing=1.2, nodes=201):
    """One rigid link turning about a vertical axis (no gravity torque), a capped motor."""
    inertia = mass * length**2 / 12
    return dlcc.problem_from_dict(
        {
            "problem": {"name": "swung-link", "gravity": [0.0, 0.0, -G]},
            "robot": {
                "joints": [
                    {
                        "type": "revolute",
                        "a": length,
                        "link": {
                            "mass": mass,
                            "com": [-length / 2, 0.0, 0.0],
                            "inertia": [0.0, inertia, inertia, 0.0, 0.0, 0.0],
                        },
                        "drive": {"rotor_inertia": rotor, "torque_limit": cap},
                    }
                ]
            },
            "payload": {"tool": [0.0, 0.0, 0.0]},
            "trajectory": {"duration": 1.0, "space": "joint", "start": [0.0], "goal": [swing]},
            "constraints": {"deflection": 0.0},
            "solver": {"method": "pointwise", "nodes": nodes},
        }
    )


def held_arm_problem(stall=(60.0, 30.0), speed=(8.0, 10.0)):
    """Rigid planar 2R of 1 m, 1 kg rods held outstretched (q = 0) in a vertical plane."""
    rod = {"mass": 1.0, "com": [-0.5, 0.0, 0.0], "inertia": [0.0, 1 / 12, 1 / 12, 0.0, 0.0, 0.0]}
    joints = [
        {
            "type": "revolute",
            "a": 1.0,
            "link": rod,
            "drive": {"stall_torque": s, "no_load_speed": w, "rotor_inertia": 0.05},
        }
        for s, w in zip(stall, speed)
    ]
    return dlcc.problem_from_dict(
        {
            "problem": {"name": "held-arm", "gravity": [0.0, -G, 0.0]},
            "robot": {"joints": joints},
            "trajectory": {"duration": 1.0, "space": "joint", "start": [0.0, 0.0], "goal": [0.0, 0.0]},
            "constraints": {"deflection": 0.0},
            "solver": {"method": "pointwise", "nodes": 11},
        }
    )


def quintic_peak_acceleration(nodes: int) -> float:
    """max |s''(tau_j)| of s = 10 tau^3 - 15 tau^4 + 6 tau^5 on the pointwise samples."""
    tau = np.linspace(0.0, 1.0, nodes)
    return float(np.max(np.abs(60 * tau - 180 * tau**2 + 120 * tau**3)))


@pytest.fixture(scope="module")
def two_link_exact():
    """The shipped two-link problem with R_p = 0: the pointwise actuator limit alone."""
    return dlcc.load_problem(TWO_LINK).with_values({"constraints.deflection": 0.0, "solver.method": "pointwise"})


# ----------------------------------------------------------------------------- fastest
@pytest.mark.parametrize("payload", [0.5, 3.0])
def test_fastest_swung_link_closed_form(payload):
    """u = (m l^2 / 3 + J_r + m_p l^2) q'' <= cap: T* = sqrt(swing s''_max J / cap)."""
    problem = link_problem()
    inertia = 2.0 * 0.8**2 / 3 + 0.1 + payload * 0.8**2
    expected = math.sqrt(1.2 * quintic_peak_acceleration(201) * inertia / 20.0)
    result = fastest(problem, payload)
    assert result.success, result.status
    assert result.duration == pytest.approx(expected, rel=1e-6)
    assert result.capacity >= payload
    assert result.binding["kind"] == "torque-limit"
    assert result.extra["windows"] == [[pytest.approx(expected, rel=1e-9), math.inf]]


@pytest.mark.parametrize("duration", [0.9, 1.4])
@pytest.mark.parametrize("inverse_model", ["rigid", "elastic"])
def test_fastest_round_trip_pointwise(two_link_exact, duration, inverse_model):
    problem = two_link_exact.with_values({"solver.inverse_model": inverse_model})
    capacity = dlcc.solve(problem.with_values({"trajectory.duration": duration})).payload
    result = fastest(problem, capacity)
    assert result.success, result.status
    assert result.duration == pytest.approx(duration, rel=1e-5)
    # a little faster does not carry it
    faster = dlcc.solve(problem.with_values({"trajectory.duration": duration * (1 - 1e-3)}))
    assert faster.payload < capacity
    data = result.to_dict()
    assert data["duration_s"] == pytest.approx(duration, rel=1e-5)
    assert data["payload_kg"] == pytest.approx(capacity) and data["scale"] == 1.0


def test_fastest_point_to_point_is_bang_bang():
    """Time-optimal rest-to-rest swing of an inertia J under |u| <= cap: T* = 2 sqrt(swing J / cap).

    Collocation starts and ends holding the (zero) gravity torque, so the command ramps
    over the first and last interval: m*(T) is short by about 1 / N, checked to 1 %;
    the round trip through ``dlcc.solve`` is checked to 0.5 %.
    """
    problem = link_problem().with_values(
        {"solver.method": "collocation", "solver.nodes": 400, "solver.mode": "point-to-point"}
    )
    payload = 3.0
    inertia = 2.0 * 0.8**2 / 3 + 0.1 + payload * 0.8**2
    result = fastest(problem, payload)
    assert result.success, result.status
    assert result.duration == pytest.approx(2 * math.sqrt(1.2 * inertia / 20.0), rel=1e-2)
    assert "non-decreasing" in result.extra["search"]
    again = dlcc.solve(problem.with_values({"trajectory.duration": result.duration}))
    assert again.payload == pytest.approx(payload, rel=5e-3)
    with pytest.raises(dlcc.ProblemError, match="pointwise needs a prescribed path"):
        fastest(problem, payload, method="pointwise")


@pytest.mark.parametrize("name", ["puma560", "ur5"])
@pytest.mark.parametrize("factor", [0.8, 1.25])
def test_fastest_round_trip_pointwise_six_joints(name, factor):
    """PUMA 560 (DH, elastic) and UR5 (URDF, rigid): m* at T = factor T_0, back to T."""
    problem = dlcc.load_problem(ROOT / "problems" / f"{name}.toml").with_values(
        {"constraints.deflection": 0.0, "solver.method": "pointwise"}
    )
    duration = factor * problem.trajectory.duration
    capacity = dlcc.solve(retimed(problem, duration)).payload
    result = fastest(problem, capacity)
    assert result.success, (result.status, result.warnings)
    assert result.duration == pytest.approx(duration, rel=1e-5)
    assert dlcc.solve(retimed(problem, duration * (1 - 1e-3))).payload < capacity


def test_fastest_light_payload_far_from_the_fitted_range():
    """UR5 with 3 kg (a third of its capacity): the answer lies far from the durations the
    row polynomials are interpolated on, where rounding in their high powers must not count."""
    problem = dlcc.load_problem(ROOT / "problems" / "ur5.toml").with_values(
        {"constraints.deflection": 0.0, "solver.method": "pointwise"}
    )
    result = fastest(problem, 3.0)
    assert result.success, (result.status, result.warnings)
    assert result.duration < problem.trajectory.duration
    assert dlcc.solve(retimed(problem, result.duration)).payload >= 3.0
    assert dlcc.solve(retimed(problem, result.duration * (1 - 1e-3))).payload < 3.0


def test_fastest_no_duration_carries(two_link_exact):
    result = fastest(two_link_exact, 100.0)
    assert not result.success
    assert result.status == "no_duration_carries_payload"
    assert math.isnan(result.duration) and math.isnan(result.payload)
    data = result.to_dict()
    assert data["duration_s"] is None and data["payload_kg"] is None


def test_fastest_holding_bound_collocation():
    """Collocation: a payload the motors cannot hold at the start is refused without a solve.

    Outstretched, the shoulder holds g (0.5 + 1.5 + 2 m) <= 60 N m: m <= 60 / (2 g) - 1.
    """
    problem = held_arm_problem().with_values({"solver.method": "collocation", "constraints.deflection": 0.01})
    bound = 60.0 / (2 * G) - 1.0
    result = fastest(problem, bound * 1.01)
    assert not result.success and result.status == "no_duration_carries_payload"
    assert result.evaluations == []
    assert f"{bound:.6g} kg" in result.warnings[0]


# ----------------------------------------------------------------------------- size_motors
def test_size_motors_held_arm_closed_form():
    """At rest u = g(q; m) must stay under s tau_s: s* = max_j g_j / tau_s,j."""
    problem = held_arm_problem()
    payload = 3.0
    shoulder = G * (0.5 + 1.5 + 2 * payload)
    elbow = G * (0.5 + payload)
    expected = max(shoulder / 60.0, elbow / 30.0)
    result = size_motors(problem, payload, scale=STALL_KEYS)
    assert result.success, result.status
    assert result.scale == pytest.approx(expected, rel=1e-6)
    assert result.binding["joint"] == 0 and result.binding["kind"] == "torque-speed"
    # the elbow alone: the shoulder's 60 N m carry 3 kg only up to the shoulder's limit
    elbow_only = size_motors(problem, 1.0, scale=STALL_KEYS[2:])
    assert elbow_only.scale == pytest.approx(G * 1.5 / 30.0, rel=1e-6)
    assert not size_motors(problem, payload, scale=STALL_KEYS[2:]).success


@pytest.mark.parametrize("target", [0.1, 2.0])
def test_size_motors_round_trip_pointwise(two_link_exact, target):
    result = size_motors(two_link_exact, target, scale=STALL_KEYS)
    assert result.success, result.status
    s = result.scale
    assert (s < 1) == (target < dlcc.solve(two_link_exact).payload)

    def scaled(factor):
        return two_link_exact.with_values({key: factor * two_link_exact.get_value(key) for key in STALL_KEYS})

    assert dlcc.solve(scaled(s)).payload == pytest.approx(target, rel=5e-3)
    assert dlcc.solve(scaled(s * (1 - 1e-3))).payload < target
    assert result.to_dict()["scale"] == pytest.approx(s)


def test_size_motors_default_keys_and_bad_keys(two_link_exact):
    default = size_motors(two_link_exact, 0.3)
    assert default.scaled_keys == STALL_KEYS
    for bad, words in (
        ("robot.joints[0].drive.stiffness", "not a motor field"),
        ("robot.joints[0].drive.torque_limit", "does not set"),
        ("robot.joints[7].drive.stall_torque", "index out of range"),
        ("trajectory.duration", "not a motor field"),
    ):
        with pytest.raises(dlcc.ProblemError) as info:
            size_motors(two_link_exact, 0.3, scale=[bad])
        message = str(info.value)
        assert words in message and bad in message and "\n" not in message
    with pytest.raises(dlcc.ProblemError, match="named twice"):
        size_motors(two_link_exact, 0.3, scale=STALL_KEYS[:1] * 2)
    with pytest.raises(dlcc.ProblemError, match="payload"):
        size_motors(two_link_exact, -1.0)


def test_size_motors_cannot_fix_the_cube():
    """Driven by the rigid-model torques the elastic arm lags by the spring's change of
    deflection, about (14.7 N m / 2000 N m/rad) x 2 m = 15 mm, whatever the motors: a
    0.4 mm cube is left with no load, so no factor carries any payload."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.method": "pointwise", "constraints.deflection": 0.0004})
    result = size_motors(problem, 0.3)
    assert not result.success and result.status == "no_scale_carries_payload"
    assert any("whatever the motors" in w for w in result.warnings)


def test_retimed_polynomial_follows_the_same_curve():
    """A task polynomial in absolute time, retimed to 2 T: p_2T(2 t) = p_T(t)."""
    problem = dlcc.load_problem(TWO_LINK).with_values(
        {
            "trajectory.space": "task",
            "trajectory.start": None,
            "trajectory.goal": None,
            "trajectory.shape": "polynomial",
            "trajectory.x": [1.2, 0.3, -0.2],
            "trajectory.y": [0.5, 0.0, 0.4, -0.1],
            "trajectory.z": [0.0],
            "trajectory.ik_seed": [-0.5, 1.0],
        }
    )
    slower = retimed(problem, 2.0)
    t = np.linspace(0.0, 1.0, 11)
    original = build_path(problem).tool_desired(t)
    assert build_path(slower).tool_desired(2 * t) == pytest.approx(original, abs=1e-12)
    assert slower.trajectory.x == pytest.approx((1.2, 0.15, -0.05))


# ----------------------------------------------------------------------------- exact sets
def test_carrying_set_of_hand_made_rows():
    """-(z-1)(z-2)(z-3)(z-4) <= 0 on (0, 1] u [2, 3] u [4, inf); z - 3.5 <= 0 cuts the last."""
    quartic = -np.polynomial.polynomial.polyfromroots([1.0, 2.0, 3.0, 4.0])
    line = np.array([-3.5, 1.0, 0.0, 0.0, 0.0])
    rows = RowPolynomials(np.vstack([quartic, line]), np.ones(2))
    windows = rows.carrying_set()
    assert len(windows) == 2
    assert windows[0] == [0.0, pytest.approx(1.0)]
    assert windows[1] == [pytest.approx(2.0), pytest.approx(3.0)]
    alone = RowPolynomials(quartic[None, :], np.ones(1)).carrying_set()
    assert alone[-1] == [pytest.approx(4.0), math.inf]
    never = RowPolynomials(np.array([[1.0, 0.0, 1.0]]), np.ones(1)).carrying_set()  # 1 + z^2 > 0
    assert never == []


# ----------------------------------------------------------------------------- scenarios
def test_scenario_tables_are_validated():
    problem = dlcc.load_problem(TWO_LINK)
    robust = problem.with_values({"scenarios": [{"name": "soft", "robot.joints[0].drive.stiffness": 1600.0}, {}]})
    variants = robust.scenario_problems()
    assert [s.name for s in robust.scenarios] == ["soft", "scenarios[1]"]
    assert variants[0].robot.joints[0].drive.stiffness == 1600.0
    assert variants[1].robot == problem.robot
    for tables, words in (
        ([{"robot.joints[0].drive.stiffness": -1.0}], "scenarios[0]: robot.joints[0]"),
        ([{"solver.nodes": 10}], "cannot change solver"),
        ([{"trajectory.duration": 2.0}], "cannot change trajectory.duration"),
        ([{"robot.joints[1].drive.stall_torque": 20.0}, {"robot..x": 1}], "scenarios[1]"),
        ([3.0], "expected a table"),
        ({"a": 1}, "expected an array of tables"),
    ):
        with pytest.raises(dlcc.ProblemError) as info:
            problem.with_values({"scenarios": tables})
        assert words in str(info.value) and "\n" not in str(info.value)


def test_pointwise_robust_is_the_minimum(two_link_exact):
    tables = [
        {"name": "weak shoulder", "robot.joints[0].drive.stall_torque": 50.0},
        {"name": "weak elbow", "robot.joints[1].drive.stall_torque": 24.0},
        {"name": "nominal"},
    ]
    robust = two_link_exact.with_values({"scenarios": tables})
    result = dlcc.solve(robust)
    alone = [
        dlcc.solve(two_link_exact.with_values({k: v for k, v in t.items() if k != "name"})).payload for t in tables
    ]
    assert result.success
    assert result.payload == pytest.approx(min(alone), rel=1e-12)
    assert "MINIMUM" in result.warnings[0]
    listed = result.to_dict()["scenarios"]
    assert [entry["payload_kg"] for entry in listed] == pytest.approx(alone, rel=1e-12)
    assert result.binding["scenario"] == int(np.argmin(alone))


def rigid_two_link():
    problem = dlcc.load_problem(TWO_LINK)
    return problem.with_values(
        {"robot.joints[0].drive.stiffness": None, "robot.joints[1].drive.stiffness": None, "solver.nodes": 60}
    )


def test_robust_collocation_one_scenario_is_the_nominal():
    problem = rigid_two_link()
    nominal = dlcc.solve(problem)
    robust = dlcc.solve(problem.with_values({"scenarios": [{}]}))
    assert nominal.success and robust.success
    assert robust.payload == pytest.approx(nominal.payload, rel=1e-2)


def test_robust_collocation_motor_scenarios():
    """A 10 % weaker drive set dominates: the robust payload is its own, at most each one's."""
    problem = rigid_two_link()
    weaker = {key: 0.9 * problem.get_value(key) for key in STALL_KEYS[::2]}
    robust = dlcc.solve(problem.with_values({"scenarios": [{}, weaker]}))
    alone = [dlcc.solve(problem).payload, dlcc.solve(problem.with_values(weaker)).payload]
    assert robust.success, robust.status
    assert robust.payload <= min(alone) * (1 + 1e-3)
    assert robust.payload == pytest.approx(alone[1], rel=1e-2)
    table = robust.to_dict()["scenarios"]
    assert len(table) == 2
    for entry in table:
        assert entry["verification"]["max_envelope_violation_nm"] <= 1e-3 * 60
        assert entry["verification"]["max_cube_violation_m"] <= 0.02 * 0.01


def test_robust_report_has_values_units_and_elasticities():
    """The scenarios' report is the nominal report's kind: each slope with its value and
    unit, elasticity = (p / m*) dm*/dp; dm*/dR_p agrees with a central difference of
    robust payloads."""
    problem = rigid_two_link().with_values({"solver.nodes": 40})
    weaker = {key: 0.9 * problem.get_value(key) for key in STALL_KEYS[::2]}
    robust = problem.with_values({"scenarios": [{}, weaker]})
    result = dlcc.solve(robust)
    assert result.success, result.status
    data = result.to_dict()
    values, units = result.extra["parameter_values"], result.extra["parameter_units"]
    assert data["elasticities"] and set(data["elasticities"]) == set(result.sensitivities)
    for key, slope in result.sensitivities.items():
        assert units[key] and units[key] != "kg/", key
        assert result.elasticities[key] == pytest.approx(values[key] / result.payload * slope, rel=1e-12)
    assert values["constraints.deflection"] == 0.01
    h = 5e-4
    up, down = (dlcc.solve(robust.with_values({"constraints.deflection": 0.01 + d})) for d in (h, -h))
    assert up.success and down.success
    difference = (up.payload - down.payload) / (2 * h)
    assert result.sensitivities["constraints.deflection"] == pytest.approx(difference, rel=0.1, abs=0.05)


def test_robust_solve_keeps_its_time_limit(tmp_path):
    """solver.max_time holds for [[scenarios]]: time_limit, no payload, exit 1."""
    problem = rigid_two_link().with_values({"solver.nodes": 400, "solver.scheme": "hermite-simpson"})
    tables = [{"robot.joints[0].drive.stall_torque": 60.0}, {"robot.joints[0].drive.stall_torque": 50.0}]
    robust = problem.with_values({"scenarios": tables})
    start = time.monotonic()
    result = dlcc.solve(robust, max_time=1.0)
    elapsed = time.monotonic() - start
    assert result.status == "time_limit" and not result.success and math.isnan(result.payload)
    assert elapsed < 1.0 + 0.5 + 10.0  # the budget, the grace, building the NLP
    path = tmp_path / "robust.toml"
    dlcc.save_problem(robust, path)
    proc = subprocess.run(
        [sys.executable, "-m", "dlcc", "solve", str(path), "--max-time", "1", "--json", "-"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1, proc.stderr
    assert json.loads(proc.stdout)["status"] == "time_limit"


@pytest.mark.slow
def test_robust_collocation_stiffness_scenarios():
    """+-20 % joint stiffness: one command for both carries at most what each carries alone."""
    problem = dlcc.load_problem(TWO_LINK)
    tables = [{"robot.joints[0].drive.stiffness": k, "robot.joints[1].drive.stiffness": k} for k in (1600.0, 2400.0)]
    robust = dlcc.solve(problem.with_values({"scenarios": tables}))
    alone = [dlcc.solve(problem.with_values(t)).payload for t in tables]
    assert robust.success, robust.status
    assert robust.payload <= min(alone) * (1 + 1e-3)
    for entry in robust.to_dict()["scenarios"]:
        assert entry["verification"]["max_violation_ratio"] <= 1.0


# ----------------------------------------------------------------------------- collocation searches
# The two round trips use Hermite-Simpson (the scheme the default no longer picks on this
# arm); test_examples.py::test_design_studies runs the same searches with the default, flat.
HERMITE_SIMPSON = {"solver.scheme": "hermite-simpson"}


@pytest.mark.slow
def test_fastest_round_trip_collocation():
    problem = dlcc.load_problem(TWO_LINK).with_values(HERMITE_SIMPSON)
    capacity = dlcc.solve(problem.with_values({"trajectory.duration": 0.9})).payload
    result = fastest(problem, capacity)
    assert result.success, result.status
    assert result.duration == pytest.approx(0.9, rel=5e-3)
    assert result.capacity >= capacity
    assert "trajectory.duration" not in result.extra["duration_sensitivities"]


@pytest.mark.slow
def test_size_motors_round_trip_collocation():
    problem = dlcc.load_problem(TWO_LINK).with_values(HERMITE_SIMPSON)
    result = size_motors(problem, 0.3, scale=STALL_KEYS)
    assert result.success, result.status
    scaled = problem.with_values({key: result.scale * problem.get_value(key) for key in STALL_KEYS})
    assert dlcc.solve(scaled).payload == pytest.approx(0.3, rel=5e-3)


# ----------------------------------------------------------------------------- command line
def exact_file(tmp_path, extra=""):
    text = TWO_LINK.read_text().replace("deflection = 0.01 ", "deflection = 0.0  ")
    text = text.replace('method = "collocation"', 'method = "pointwise"')
    assert "deflection = 0.0 " in text
    path = tmp_path / "two_link_exact.toml"
    path.write_text(text + extra)
    return path


def test_cli_fastest_and_size(tmp_path, capsys, two_link_exact):
    path = exact_file(tmp_path)
    capacity = dlcc.solve(two_link_exact).payload
    out = tmp_path / "fastest.json"
    figure = tmp_path / "front.png"
    assert main(["fastest", str(path), "--payload", repr(capacity), "--json", str(out), "--plot", str(figure)]) == 0
    data = json.loads(out.read_text())
    for key in (
        "problem",
        "method",
        "mode",
        "success",
        "status",
        "payload_kg",
        "binding",
        "verification",
        "duration_s",
        "scale",
    ):
        assert key in data
    assert data["duration_s"] == pytest.approx(1.0, rel=1e-5)
    assert figure.stat().st_size > 0
    capsys.readouterr()
    assert main(["size", str(path), "--payload", "0.3", "--scale", *STALL_KEYS, "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["scale"] > 0
    assert main(["fastest", str(path), "--payload", "100"]) == 1
    capsys.readouterr()
    assert main(["size", str(path), "--payload", "0.3", "--scale", "robot.joints[0].drive.mass"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "robot.joints[0].drive.mass" in err[0]
    assert main(["fastest", str(path), "--payload", "-2"]) == 2


def test_cli_solve_with_scenarios(tmp_path, capsys):
    path = exact_file(
        tmp_path, '\n[[scenarios]]\nname = "weak"\n"robot.joints[0].drive.stall_torque" = 50.0\n\n[[scenarios]]\n'
    )
    assert main(["solve", str(path), "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [entry["name"] for entry in data["scenarios"]] == ["weak", "scenarios[1]"]
    rigid = tmp_path / "rigid.toml"
    rigid.write_text(
        TWO_LINK.read_text().replace("stiffness = 2000.0, ", "").replace("nodes = 100", "nodes = 40")
        + '\n[[scenarios]]\n"robot.joints[1].drive.stall_torque" = 27.0\n\n[[scenarios]]\n'
    )
    figure = tmp_path / "scenarios.png"
    assert main(["solve", str(rigid), "--plot", str(figure), "--json", str(tmp_path / "r.json")]) == 0
    assert figure.stat().st_size > 0
    assert len(json.loads((tmp_path / "r.json").read_text())["scenarios"]) == 2
    bad = exact_file(tmp_path, '\n[[scenarios]]\n"robot.joints[0].drive.stall_torque" = -5.0\n')
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scenarios[0]" in err[0] and "-5.0" in err[0]
