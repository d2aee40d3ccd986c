"""The sensitivity report (:mod:`dlcc.sensitivity`): dm*/dp for every design parameter.

References, each independent of the code under test:

* closed form: a rigid one-joint arm turning in the horizontal plane under a torque cap.
  With ``I_O = I_zz + m_l r^2`` about the joint and the payload at distance ``L``,
  ``u = (I_O + J_r + m L^2) q'' + B q'``, so the capacity at sample ``j`` is
  ``m_j = (u_max - (I_O + J_r) q''_j - B q'_j) / (L^2 q''_j)`` (accelerating) and the
  derivatives follow by hand; ``q(t)`` is the quintic written out here. Pointwise and exact
  tracking (``R_p = 0``) sample the same instants.
* central finite differences of re-solved problems (``problem.with_values(key +- h)``,
  ``dlcc.solve``): forward differences where the parameter sits at 0 (friction, damping), on
  the same uniform mesh (``refine = false``) comparing the NLP's own payload
  (``extra["candidate_payload_kg"]``), within 2 % (or both below 1e-6 kg per unit).
* an exact tie (a kink): the mirrored accelerating and braking samples of the same arm
  without friction bind together; friction moves them apart, the cap does not.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

import dlcc
from dlcc import cli
from dlcc.plots import plot_file
from dlcc.sensitivity import parameters, sensitivity_unit
from dlcc.model import build_model

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
TWO_LINK = PROBLEMS / "two_link_elastic.toml"
PUMA = PROBLEMS / "puma560.toml"


# ------------------------------------------------------------------ problems
ARM = {
    "a": 0.5,
    "mass": 1.0,
    "com_distance": 0.25,
    "izz": 0.02,
    "rotor": 0.05,
    "cap": 10.0,
    "stroke": 1.0,
    "duration": 1.0,
}


def horizontal_arm(friction=0.1, method="pointwise", nodes=201, **solver):
    """Rigid one-joint arm, axis along gravity (no gravity torque), torque cap only."""
    return dlcc.problem_from_dict(
        {
            "problem": {"name": "horizontal-arm", "gravity": [0.0, 0.0, -9.81]},
            "robot": {
                "joints": [
                    {
                        "type": "revolute",
                        "a": ARM["a"],
                        "link": {
                            "mass": ARM["mass"],
                            "com": [ARM["com_distance"] - ARM["a"], 0.0, 0.0],
                            "inertia": [0.0, ARM["izz"], ARM["izz"], 0.0, 0.0, 0.0],
                        },
                        "drive": {"rotor_inertia": ARM["rotor"], "friction": friction, "torque_limit": ARM["cap"]},
                    }
                ]
            },
            "payload": {"tool": [0.0, 0.0, 0.0], "experimental_mass": 1.0},
            "trajectory": {"duration": ARM["duration"], "space": "joint", "start": [0.0], "goal": [ARM["stroke"]]},
            "constraints": {"deflection": 0.0},
            "solver": {"method": method, "nodes": nodes, **solver},
        }
    )


def elastic_arm(**solver):
    """Elastic one-joint arm in the horizontal plane with a torque cap, friction, damping and
    an offset tool, R_p = 5 mm: every kind of parameter is active."""
    solver = {"nodes": 30, "refine": False, "tolerance": 1e-10, **solver}
    return dlcc.problem_from_dict(
        {
            "problem": {"name": "elastic-arm", "gravity": [0.0, 0.0, -9.81]},
            "robot": {
                "joints": [
                    {
                        "type": "revolute",
                        "a": 0.5,
                        "link": {"mass": 1.0, "com": [-0.25, 0.0, 0.0], "inertia": [0.0, 0.02, 0.02, 0.0, 0.0, 0.0]},
                        "drive": {
                            "rotor_inertia": 0.1,
                            "friction": 0.2,
                            "torque_limit": 12.0,
                            "stiffness": 300.0,
                            "damping": 0.5,
                        },
                    }
                ]
            },
            "payload": {"tool": [0.0, 0.0, 0.0]},
            "trajectory": {"duration": 1.0, "space": "joint", "start": [-1.5707963267948966], "goal": [0.0]},
            "constraints": {"deflection": 0.005, "settle": True},
            "solver": solver,
        }
    )


def quintic(t, duration=ARM["duration"], stroke=ARM["stroke"]):
    """``q'`` and ``q''`` of ``stroke (10 s^3 - 15 s^4 + 6 s^5)``, ``s = t / T``."""
    s = np.asarray(t) / duration
    qd = stroke * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    qdd = stroke * (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return qd, qdd


def payload_of(problem, report=False, **options):
    """The payload a solve reports for comparison: the NLP's own (candidate) payload."""
    result = dlcc.solve(problem, sensitivities=report, **options)
    assert result.extra.get("candidate_payload_kg") is not None or result.success, result.status
    return result.extra.get("candidate_payload_kg", result.payload), result


def values_of(problem):
    return {key: value for key, (value, _) in parameters(problem, build_model(problem)).items()}


def variant(problem, key, value):
    if key.startswith("payload.tool["):
        tool = list(problem.payload.tool)
        tool[int(key[-2])] = value
        return problem.with_values({"payload.tool": tool})
    return problem.with_values({key: value})


def finite_difference(problem, key, value, step, **options):
    """Central (forward at 0) difference of re-solved payloads, kg per unit."""
    floor = {"constraints.deflection": 0.0}.get(key, 0.1 if key.startswith("payload.tool") else 1.0)
    h = step * max(abs(value), floor)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plus = payload_of(variant(problem, key, value + h), **options)[0]
        if value - h < 0 and not key.startswith("payload.tool"):
            return (plus - payload_of(problem, **options)[0]) / h
        minus = payload_of(variant(problem, key, value - h), **options)[0]
    return (plus - minus) / (2 * h)


def check_against_resolves(problem, keys=None, step=1e-4, within=0.02, **options):
    """Every (or the listed) defined sensitivity within ``within`` (relative) of the finite
    difference, or both below 1e-6 kg per unit."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _, result = payload_of(problem, report=True, **options)
    values = values_of(problem)
    if keys is None:
        keys = [key for key, value in result.sensitivities.items() if value is not None]
    failures = []
    for key in keys:
        sensitivity = result.sensitivities[key]
        assert sensitivity is not None, (key, result.extra["sensitivity_notes"].get(key))
        fd = finite_difference(problem, key, values[key], step, **options)
        if not (abs(sensitivity - fd) <= within * abs(fd) or max(abs(sensitivity), abs(fd)) < 1e-6):
            failures.append((key, sensitivity, fd))
    assert not failures, failures
    return result


# --------------------------------------------------------------- closed form
def closed_form(problem, times):
    """m* and dm*/dp of the horizontal arm at the accelerating binding sample (by hand)."""
    drive = problem.robot.joints[0].drive
    link = problem.robot.joints[0].link
    tool = problem.payload.tool
    L2 = (ARM["a"] + tool[0]) ** 2 + tool[1] ** 2
    inertia = ARM["izz"] + link.mass * ARM["com_distance"] ** 2 + drive.rotor_inertia
    qd, qdd = quintic(times)
    cap, friction = drive.torque_limit, drive.friction
    with np.errstate(divide="ignore", invalid="ignore"):
        upper = np.where(qdd > 0, (cap - inertia * qdd - friction * qd) / (L2 * qdd), np.inf)
        lower = np.where(qdd < 0, (cap + inertia * qdd + friction * qd) / (-L2 * qdd), np.inf)
    j = int(np.argmin(upper))
    m = float(upper[j])
    assert m <= lower.min() * (1 + 1e-9), "the accelerating sample binds"
    c1, c2 = qd[j] * ARM["duration"], qdd[j] * ARM["duration"] ** 2
    T = ARM["duration"]
    return m, {
        "robot.joints[0].drive.torque_limit": 1.0 / (L2 * qdd[j]),
        "robot.joints[0].drive.rotor_inertia": -1.0 / L2,
        "robot.joints[0].drive.friction": -qd[j] / (L2 * qdd[j]),
        "robot.joints[0].link.mass": -(ARM["com_distance"] ** 2) / L2,
        "payload.tool[0]": -2.0 * m * (ARM["a"] + tool[0]) / L2,
        "payload.tool[1]": -2.0 * m * tool[1] / L2,
        "payload.tool[2]": 0.0,
        "trajectory.duration": 2 * cap * T / (L2 * c2) - friction * c1 / (L2 * c2),
    }


@pytest.mark.parametrize("method", ["pointwise", "exact"])
def test_affine_sensitivities_match_the_closed_form(method):
    """Pointwise (rigid inverse) and exact tracking on the same 201 instants: every dm*/dp of
    the cap, J_r, B, the link mass, the tool and T equals the hand derivative to 1e-6; the
    elasticities are (p / m*) dm*/dp."""
    if method == "pointwise":
        problem = horizontal_arm()
        result = dlcc.solve(problem)
    else:
        problem = horizontal_arm(method="collocation", nodes=100, refine=False)
        result = dlcc.solve(problem)
        assert result.status == "exact_tracking"
    assert result.success, result.status
    m, expected = closed_form(problem, np.linspace(0.0, ARM["duration"], 201))
    assert result.payload == pytest.approx(m, rel=1e-9)
    for key, value in expected.items():
        assert result.sensitivities[key] == pytest.approx(value, rel=1e-6, abs=1e-9), key
    values = values_of(problem)
    for key, slope in result.sensitivities.items():
        if slope is not None:
            assert result.elasticities[key] == pytest.approx(values[key] / m * slope, rel=1e-12, abs=1e-15)
    note = result.extra["sensitivity_notes"]["constraints.deflection"]
    assert result.sensitivities["constraints.deflection"] is None and "R_p = 0" in note


def test_a_kink_is_null_with_a_reason():
    """Without friction the braking sample mirrors the accelerating one and both bind: the cap
    and J_r move both alike (defined, the closed form), friction does not (null, 'kink')."""
    problem = horizontal_arm(friction=0.0)
    result = dlcc.solve(problem)
    assert result.success
    notes = result.extra["sensitivity_notes"]
    assert result.sensitivities["robot.joints[0].drive.friction"] is None
    assert "kink" in notes["robot.joints[0].drive.friction"]
    assert result.elasticities["robot.joints[0].drive.friction"] is None
    _, expected = closed_form(problem, np.linspace(0.0, ARM["duration"], 201))
    for key in (
        "robot.joints[0].drive.torque_limit",
        "robot.joints[0].drive.rotor_inertia",
        "robot.joints[0].link.mass",
    ):
        assert result.sensitivities[key] == pytest.approx(expected[key], rel=1e-6), key


def test_units_follow_the_joint_type():
    """The report's units come from the one unit table: N, m/s, kg, N s/m on a prismatic
    joint, N m, rad/s, kg m^2 on a revolute one; dm*/dp is in kg per that unit."""
    lift = dlcc.problem_from_dict(
        {
            "problem": {"name": "lift", "gravity": [0.0, 0.0, -9.81]},
            "robot": {
                "joints": [
                    {
                        "type": "revolute",
                        "a": 0.2,
                        "link": {"mass": 1.0},
                        "drive": {"rotor_inertia": 0.1, "stall_torque": 50.0, "no_load_speed": 5.0},
                    },
                    {
                        "type": "prismatic",
                        "link": {"mass": 1.0},
                        "drive": {"rotor_inertia": 0.5, "friction": 1.0, "stall_torque": 100.0, "no_load_speed": 2.0},
                    },
                ]
            },
            "payload": {"experimental_mass": 1.0},
            "trajectory": {"duration": 1.0, "space": "joint", "start": [0.0, 0.0], "goal": [0.5, 0.3]},
            "solver": {"method": "pointwise", "nodes": 50},
        }
    )
    result = dlcc.solve(lift)
    assert result.success, result.status
    units = result.extra["parameter_units"]
    assert units["robot.joints[1].drive.stall_torque"] == "N"
    assert units["robot.joints[1].drive.no_load_speed"] == "m/s"
    assert units["robot.joints[1].drive.rotor_inertia"] == "kg"
    assert units["robot.joints[1].drive.friction"] == "N s/m"
    assert units["robot.joints[0].drive.stall_torque"] == "N m"
    assert units["robot.joints[0].drive.no_load_speed"] == "rad/s"
    assert units["robot.joints[0].drive.rotor_inertia"] == "kg m^2"
    assert units["robot.joints[0].link.mass"] == "kg"
    assert units["payload.tool[1]"] == "m" and units["trajectory.duration"] == "s"
    assert sensitivity_unit("N m/rad") == "kg/(N m/rad)"
    assert sensitivity_unit("s") == "kg/s"


# ---------------------------------------------------------- finite differences
def test_collocation_sensitivities_match_resolves_elastic_arm():
    """Elastic arm, N = 30: every parameter (R_p, cap, k, D, J_r, B, link mass, tool, T) from the
    multipliers within 2 % of central differences of re-solved NLPs."""
    result = check_against_resolves(elastic_arm(), step=1e-3)
    assert result.binding["kind"] == "torque-limit"
    assert abs(result.sensitivities["robot.joints[0].drive.rotor_inertia"]) > 0.1


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["hermite-simpson", "flat"])
def test_collocation_sensitivities_match_resolves_two_link(scheme, monkeypatch):
    """problems/two_link_elastic.toml, N = 40: rotor inertias, friction, link masses, tool
    and duration; and a torque cap on joint 2 that binds. Flat: damping is not defined
    (the scheme needs zero damping) and says so."""
    from dlcc.solvers.collocation.flat import points

    monkeypatch.setattr(points, "JIT", False)  # every re-solved variant is a new model: no compiling
    problem = dlcc.load_problem(TWO_LINK)
    keys = [
        "robot.joints[0].drive.rotor_inertia",
        "robot.joints[1].drive.rotor_inertia",
        "robot.joints[1].drive.friction",
        "robot.joints[0].link.mass",
        "robot.joints[1].link.mass",
        "payload.tool[0]",
        "payload.tool[1]",
        "trajectory.duration",
    ]
    result = check_against_resolves(problem, keys, nodes=40, refine=False, scheme=scheme)
    assert result.extra["scheme"] == scheme
    if scheme == "flat":
        assert result.sensitivities["robot.joints[0].drive.damping"] is None
        assert "zero spring damping" in result.extra["sensitivity_notes"]["robot.joints[0].drive.damping"]
    capped = problem.with_values({"robot.joints[1].drive.torque_limit": 12.0})
    result = check_against_resolves(
        capped, ["robot.joints[1].drive.torque_limit"], nodes=40, refine=False, scheme=scheme
    )
    assert result.sensitivities["robot.joints[1].drive.torque_limit"] > 0


def test_pointwise_sensitivities_match_resolves_two_link():
    """problems/two_link_elastic.toml with R_p = 0 (actuator limit only), pointwise: every
    parameter within 2 % of re-solves; the elastic inverse also gives dm*/dk."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"constraints.deflection": 0.0})
    result = check_against_resolves(problem, method="pointwise")
    assert "R_p = 0" in result.extra["sensitivity_notes"]["constraints.deflection"]
    elastic = problem.with_values({"solver.inverse_model": "elastic"})
    result = check_against_resolves(
        elastic, ["robot.joints[0].drive.stiffness", "robot.joints[1].link.mass"], method="pointwise"
    )
    assert "damping" in result.extra["sensitivity_notes"]["robot.joints[0].drive.damping"]


@pytest.mark.slow
def test_pointwise_accuracy_binding_gives_only_the_deflection():
    """Two-link with R_p = 1 mm: the accuracy coefficient binds; dm*/dR_p = m_e / (delta_e -
    delta_n) matches re-solves, the others are null with a reason."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"constraints.deflection": 0.001})
    result = dlcc.solve(problem, method="pointwise")
    assert result.success and result.binding["kind"] == "cube", result.binding
    check_against_resolves(problem, ["constraints.deflection"], method="pointwise")
    assert result.sensitivities["robot.joints[0].drive.stall_torque"] is None
    assert "c_p" in result.extra["sensitivity_notes"]["robot.joints[0].drive.stall_torque"]


@pytest.mark.slow
def test_exact_tracking_sensitivities_match_resolves_two_link():
    """Two-link with R_p = 0 (exact tracking, N = 60 uniform): k, J_r, B, link masses, tool, T."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"constraints.deflection": 0.0})
    keys = [
        "robot.joints[0].drive.stiffness",
        "robot.joints[0].drive.rotor_inertia",
        "robot.joints[0].drive.friction",
        "robot.joints[1].link.mass",
        "payload.tool[0]",
        "trajectory.duration",
    ]
    check_against_resolves(problem, keys, nodes=60, refine=False)


PUMA_KEYS = [
    "robot.joints[1].drive.stall_torque",
    "robot.joints[1].drive.rotor_inertia",
    "robot.joints[1].drive.friction",
    "robot.joints[3].drive.rotor_inertia",
    "robot.joints[4].drive.friction",
    "robot.joints[1].link.mass",
    "robot.joints[2].link.mass",
    "payload.tool[2]",
    "trajectory.duration",
]


@pytest.mark.slow
def test_collocation_sensitivities_match_resolves_puma560():
    """problems/puma560.toml on a coarse uniform mesh (N = 30, refine = false, the NLP's own
    payload, IPOPT tolerance 1e-10 so that the differences resolve 1e-3 kg per unit): the
    parameters that move the payload, against re-solves. The tool free to turn, as these
    keys were chosen: with the file's orientation bound the wrist drives move the payload
    less (joint 3's rotor inertia -0.17 kg/(kg m^2) instead of -0.41) and Hermite-Simpson's
    multipliers give them to 4-6 % (the bound's own dm*/dtheta_p to 0.6 %)."""
    problem = dlcc.load_problem(PUMA).with_values({"constraints.orientation": None})
    check_against_resolves(problem, PUMA_KEYS, nodes=30, refine=False, tolerance=1e-10)


@pytest.mark.slow
def test_pointwise_sensitivities_match_resolves_puma560():
    """problems/puma560.toml, pointwise with R_p = 0 and no orientation bound (the actuator
    limit, no accuracy simulation): every parameter."""
    problem = dlcc.load_problem(PUMA).with_values({"constraints.deflection": 0.0, "constraints.orientation": None})
    check_against_resolves(problem, method="pointwise")


# ------------------------------------------------------------------- CLI, plot
def write_problem(tmp_path):
    text = Path(TWO_LINK).read_text().replace("deflection = 0.01 ", "deflection = 0.0  ")
    path = tmp_path / "two_link.toml"
    path.write_text(text)
    return path


def test_cli_ranks_the_table_and_writes_elasticities(tmp_path, capsys):
    """``--sensitivities top 3``: three rows, largest |elasticity| first, equal to the JSON's;
    JSON elasticities are (p / m*) dm*/dp; ``none`` prints no table; a bad value exits 2."""
    problem = write_problem(tmp_path)
    out = tmp_path / "r.json"
    code = cli.main(["solve", str(problem), "--method", "pointwise", "--json", str(out), "--sensitivities", "top", "3"])
    assert code == 0
    text = capsys.readouterr().out
    data = json.loads(out.read_text())
    payload = data["payload_kg"]
    for key, slope in data["sensitivities"].items():
        if slope is not None:
            assert data["elasticities"][key] == pytest.approx(
                data["parameter_values"][key] / payload * slope, rel=1e-12, abs=1e-15
            )
    ranking = sorted(
        (k for k, e in data["elasticities"].items() if e is not None), key=lambda k: -abs(data["elasticities"][k])
    )
    table = text[text.index("sensitivities (top 3") :].splitlines()[2:5]
    assert [line.split()[0] for line in table] == ranking[:3]
    first = data["elasticities"][ranking[0]]
    assert f"{first:+.4f}" in table[0]

    assert cli.main(["solve", str(problem), "--method", "pointwise", "--sensitivities", "none"]) == 0
    assert "sensitivities (" not in capsys.readouterr().out
    assert cli.main(["solve", str(problem), "--sensitivities", "top", "x"]) == 2
    assert "--sensitivities" in capsys.readouterr().err


def test_tornado_chart_draws_the_elasticities(tmp_path, capsys):
    """``dlcc solve --plot r.png`` writes r-sensitivities.png beside it; ``dlcc plot r.json
    --kind sensitivities``: one bar per defined elasticity, its width the value, largest at
    the top, the binding constraint in the title; a non-JSON file exits 2."""
    problem = write_problem(tmp_path)
    out = tmp_path / "r.json"
    assert (
        cli.main(
            [
                "solve",
                str(problem),
                "--method",
                "pointwise",
                "--json",
                str(out),
                "--sensitivities",
                "none",
                "--plot",
                str(tmp_path / "r.png"),
            ]
        )
        == 0
    )
    assert (tmp_path / "r-sensitivities.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    png = tmp_path / "t.png"
    assert cli.main(["plot", str(out), "--kind", "sensitivities", "--out", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = json.loads(out.read_text())
    fig = plot_file(out, kind="sensitivities")
    ax = fig.axes[0]
    defined = {k: e for k, e in data["elasticities"].items() if e is not None}
    top_down = sorted(ax.patches, key=lambda bar: -bar.get_y())
    assert len(top_down) == len(defined)
    widths = [bar.get_width() for bar in top_down]
    assert widths == sorted(widths, key=lambda w: -abs(w))
    ticks = {round(y): t.get_text() for y, t in zip(ax.get_yticks(), ax.get_yticklabels())}
    for bar in top_down:
        key = ticks[round(bar.get_y() + bar.get_height() / 2)]
        assert bar.get_width() == pytest.approx(defined[key], rel=1e-12, abs=1e-15), key
    assert "torque-speed envelope of joints[0]" in ax.get_title()
    assert cli.main(["plot", str(TWO_LINK), "--kind", "sensitivities", "--out", str(png)]) == 2
