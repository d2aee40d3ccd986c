"""What a user reads: joint names, unit-slip warnings, summary lines, CLI reports (issue 15).

Messages are checked through the ``dlcc`` command (``cli.main`` in this
process); expectations come from the problem data (sums of link lengths,
closed-form bounds, the JSON contract), never from re-running the code.
"""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
import types
import warnings
from pathlib import Path

import numpy as np
import pytest
import tomli_w

import dlcc
from dlcc import cli
from dlcc.labels import joint_label
from dlcc.problem import ProblemWarning, load_problem
from dlcc.result import DLCCResult
from dlcc.solvers.collocation.driver import resolution_note

ROOT = Path(__file__).resolve().parents[1]
ROD = {"mass": 1.0, "com": [-0.5, 0.0, 0.0], "inertia": [0.0, 1 / 12, 1 / 12, 0.0, 0.0, 0.0]}


def rigid_two_link() -> dict:
    """Planar 2R of 1 m, 1 kg rods in the vertical plane; joint 1 has the weaker drive."""
    return {
        "problem": {"name": "two-link-rigid", "gravity": [0.0, -9.81, 0.0]},
        "robot": {
            "joints": [
                {"type": "revolute", "a": 1.0, "link": copy.deepcopy(ROD), "drive": {"torque_limit": 1000.0}},
                {"type": "revolute", "a": 1.0, "link": copy.deepcopy(ROD), "drive": {"torque_limit": 20.0}},
            ]
        },
        "payload": {"experimental_mass": 1.0},
        "trajectory": {"duration": 1.0, "start": [-1.5, 0.0], "goal": [0.0, 1.5]},
        "solver": {"method": "pointwise", "nodes": 50},
    }


def write(tmp_path, data, name="arm.toml") -> Path:
    path = tmp_path / name
    path.write_text(tomli_w.dumps(data))
    return path


def main(capsys, *args):
    """Run ``dlcc`` in this process: (exit code, stdout lines, stderr lines)."""
    code = cli.main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out.splitlines(), captured.err.splitlines()


def line_starting(lines, prefix):
    found = [line for line in lines if line.startswith(prefix)]
    assert len(found) == 1, lines
    return found[0]


# --------------------------------------------------------------------- naming
def test_joint_label_is_the_key_path_index_and_adds_a_name():
    joints = (types.SimpleNamespace(), types.SimpleNamespace(name="elbow_joint"))
    problem = types.SimpleNamespace(robot=types.SimpleNamespace(joints=joints))
    assert joint_label(problem, 0) == "joints[0]"
    assert joint_label(problem, 1) == "joints[1] (elbow_joint)"
    assert joint_label(None, 4) == "joints[4]"


def test_check_names_joints_like_the_key_paths(tmp_path, capsys):
    code, out, err = main(capsys, "check", write(tmp_path, rigid_two_link()))
    assert code == 0 and err == []
    assert [line.split()[0] for line in out if line.startswith("  ")] == ["joints[0]", "joints[1]"]
    assert not any(re.search(r"\bjoint [0-9]", line) for line in out)


def test_summary_names_the_binding_joint_of_the_json(tmp_path, capsys):
    # joint 1's 20 N m cap is the weaker drive: the payload is bound there
    path = write(tmp_path, rigid_two_link())
    out_json = tmp_path / "r.json"
    code, out, _ = main(capsys, "solve", path, "--json", out_json)
    assert code == 0
    data = json.loads(out_json.read_text())
    assert data["binding"]["kind"] == "torque-limit" and data["binding"]["joint"] == 1
    bound = line_starting(out, "bound by")
    assert f"torque limit of joints[{data['binding']['joint']}]" in bound
    assert f"t = {data['binding']['time_s']:.4g} s" in bound


# ----------------------------------------------------------------- unit slips
def _mutate(data, key, value):
    node = data
    parts = key.split(".")
    for part in parts[:-1]:
        match = re.fullmatch(r"(\w+)\[(\d+)\]", part)
        node = node[match.group(1)][int(match.group(2))] if match else node[part]
    node[parts[-1]] = value


@pytest.mark.parametrize(
    "key, value",
    [
        ("robot.joints[0].limits", [-145.0, 145.0]),
        ("robot.joints[1].alpha", 180.0),
        ("robot.joints[0].offset", 90.0),
        ("trajectory.goal", [0.0, 90.0]),
    ],
)
def test_an_angle_beyond_two_pi_warns_once_in_check(tmp_path, capsys, key, value):
    data = rigid_two_link()
    _mutate(data, key, value)
    path = write(tmp_path, data)
    code, _, err = main(capsys, "check", path)
    assert code == 0, err
    assert len(err) == 1 and err[0].startswith(f"warning: {path}: {key}:"), err
    assert "2 pi" in err[0] and "degrees" in err[0]


def test_a_prismatic_theta_in_degrees_warns(tmp_path, capsys):
    data = rigid_two_link()
    data["robot"]["joints"][1].update(type="prismatic", theta=90.0, limits=[0.0, 0.5])
    data["trajectory"] = {"duration": 1.0, "start": [-1.5, 0.1], "goal": [0.0, 0.4]}
    code, _, err = main(capsys, "check", write(tmp_path, data))
    assert code == 0
    assert len(err) == 1 and "robot.joints[1].theta" in err[0] and "degrees" in err[0]


def test_angles_within_two_pi_do_not_warn(tmp_path, capsys):
    data = rigid_two_link()
    data["robot"]["joints"][0]["limits"] = [-2 * math.pi, 2 * math.pi]
    data["robot"]["joints"][1]["alpha"] = math.pi
    code, _, err = main(capsys, "check", write(tmp_path, data))
    assert code == 0 and err == []


@pytest.mark.parametrize("deflection, warns", [(3.0, True), (0.51, True), (0.49, False)])
def test_rp_against_the_reach(tmp_path, capsys, deflection, warns):
    # reach = |a_1| + |a_2| = 2 m; a quarter of it is 0.5 m
    data = rigid_two_link()
    data["constraints"] = {"deflection": deflection}
    code, _, err = main(capsys, "check", write(tmp_path, data))
    assert code == 0
    if not warns:
        assert err == []
        return
    assert len(err) == 1 and "constraints.deflection" in err[0], err
    assert "reach 2 m" in err[0] and f"{deflection / 2.0:.3g} of the arm's reach" in err[0]


@pytest.mark.parametrize("izz, warns", [(1 / 12, False), (3.9, False), (4.1, True), (83333.3, True)])
def test_inertia_against_the_links_size(tmp_path, capsys, izz, warns):
    # link 0: size L = |a| = 1 m (> |com| = 0.5 m, > reach / 10), bound m (2 L)^2 = 4 kg m^2;
    # 83333 is the rod's m l^2 / 12 written in kg mm^2
    data = rigid_two_link()
    data["robot"]["joints"][0]["link"]["inertia"] = [0.0, izz, izz, 0.0, 0.0, 0.0]
    code, _, err = main(capsys, "check", write(tmp_path, data))
    assert code == 0
    assert bool(err) == warns, err
    if warns:
        assert len(err) == 1 and "robot.joints[0].link.inertia" in err[0]
        assert "4 kg m^2" in err[0]


@pytest.mark.parametrize("mass, warns", [(50.0, False), (500.0, True)])
def test_mass_against_the_links_size(tmp_path, capsys, mass, warns):
    # 0.1 m links: a solid steel cube of edge 0.2 m weighs 8000 * 0.2^3 = 64 kg
    data = rigid_two_link()
    for joint in data["robot"]["joints"]:
        joint["a"] = 0.1
        joint["link"] = {"mass": 0.5, "com": [-0.05, 0.0, 0.0]}
    data["robot"]["joints"][0]["link"]["mass"] = mass
    code, _, err = main(capsys, "check", write(tmp_path, data))
    assert code == 0
    assert bool(err) == warns, err
    if warns:
        assert len(err) == 1 and "robot.joints[0].link.mass" in err[0] and "64 kg" in err[0]


def test_shipped_problems_raise_no_unit_slip():
    for path in sorted((ROOT / "problems").glob("*.toml")):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            load_problem(path)
        slips = [
            str(w.message) for w in caught if issubclass(w.category, ProblemWarning) and "meant?" in str(w.message)
        ]
        assert slips == [], path


def test_solve_shows_the_unit_slip_too(tmp_path, capsys):
    data = rigid_two_link()
    data["robot"]["joints"][0]["limits"] = [-145.0, 145.0]
    code, out, err = main(capsys, "solve", write(tmp_path, data))
    assert code == 0
    assert len(err) == 1 and "robot.joints[0].limits" in err[0] and "degrees" in err[0]
    assert line_starting(out, "payload").endswith("kg)")


def test_reach_error_names_the_reach_and_the_usual_keys(tmp_path, capsys):
    data = rigid_two_link()
    data["trajectory"] = {
        "duration": 1.0,
        "space": "task",
        "shape": "line",
        "from": [2.5, 0.0, 0.0],
        "to": [3.0, 0.0, 0.0],
    }
    path = write(tmp_path, data)
    code, _, err = main(capsys, "check", path)
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"error: {path}: trajectory: point (2.5, 0.0, 0.0) m at t = 0.0 s")
    assert "2.5 m from the base, beyond the arm's reach of 2 m" in err[0]
    for key in ("alpha", "robot.joints[i].d", "trajectory.ik_seed"):
        assert key in err[0]


# -------------------------------------------------------------------- summary
def test_pointwise_summary_explains_the_coefficients(tmp_path, capsys):
    path = write(tmp_path, rigid_two_link())
    out_json = tmp_path / "r.json"
    code, out, _ = main(capsys, "solve", path, "--json", out_json)
    assert code == 0
    data = json.loads(out_json.read_text())
    c_a = min(data["coefficients"]["actuator"])
    assert all(value is None for value in data["coefficients"]["accuracy"])  # R_p = 0: inf
    # eqs. 28-29 with c_p = inf: payload = min c_a * m_e
    assert data["payload_kg"] == pytest.approx(c_a * data["experimental_mass_kg"], rel=1e-12)
    line_a = line_starting(out, "min c_a")
    assert float(line_a.split()[2]) == pytest.approx(c_a, rel=1e-5)
    assert "actuator coefficient" in line_a and "envelope" in line_a
    line_p = line_starting(out, "min c_p")
    assert line_p.split()[2] == "inf" and "accuracy coefficient" in line_p and "R_p = 0" in line_p
    assert line_starting(out, "solver").startswith("solver    1 fixed-point iteration,")


def test_collocation_summary_gives_the_exact_tracking_payload(capsys, tmp_path):
    out_json = tmp_path / "r.json"
    code, out, _ = main(
        capsys, "solve", ROOT / "problems" / "two_link_elastic.toml", "--json", out_json, "--scheme", "hermite-simpson"
    )
    assert code == 0
    data = json.loads(out_json.read_text())
    exact = data["exact_tracking_payload_kg"]
    # R_p = 0.01 m > 0 can only add freedom: m*(R_p) >= m*(0)
    assert exact < data["payload_kg"]
    line = line_starting(out, "exact")
    assert float(line.split()[1]) == pytest.approx(exact, rel=1e-5)
    assert "R_p = 0" in line
    assert line_starting(out, "method").endswith(
        f"(tracking, hermite-simpson), nodes {data['nodes']} (refined from 100)"
    )
    note = line_starting(out, "warning   joints[0]: natural frequency")
    assert note.endswith(f"the refined mesh of {data['nodes']} intervals verified")


def test_no_exact_line_when_the_payload_is_the_exact_one(tmp_path, capsys):
    data = rigid_two_link()
    data["solver"]["method"] = "collocation"
    code, out, _ = main(capsys, "solve", write(tmp_path, data))
    assert code == 0
    assert not any(line.startswith("exact") for line in out)


def _fake_result(method, joint, types_):
    t = np.linspace(0.0, 1.0, 5)
    zeros = np.zeros((5, 3))
    return DLCCResult(
        problem="arm",
        method=method,
        mode="tracking",
        success=True,
        status="solved",
        payload=1.0,
        nodes=5,
        iterations=3,
        solve_time_s=0.1,
        binding={"kind": "torque-speed", "joint": joint, "time_s": 0.5},
        verification={
            "max_cube_violation_m": 0.0,
            "max_envelope_violation_nm": 0.5,
            "max_envelope_violation_joint": joint,
        },
        trajectory={
            "t": t,
            "q": zeros,
            "theta": zeros,
            "u": zeros,
            "upper": zeros + 1,
            "lower": zeros - 1,
            "tool": zeros,
            "tool_desired": zeros,
        },
        joint_labels=[f"joints[{i}]" for i in range(3)],
        joint_types=types_,
    )


@pytest.mark.parametrize("joint, unit", [(2, "N"), (0, "N m")])
def test_envelope_violation_in_the_joints_unit(tmp_path, capsys, monkeypatch, joint, unit):
    types_ = ["revolute", "revolute", "prismatic"]
    monkeypatch.setattr(dlcc, "solve", lambda *a, **k: _fake_result("collocation", joint, types_))
    out_json = tmp_path / "r.json"
    code, out, _ = main(capsys, "solve", write(tmp_path, rigid_two_link()), "--json", out_json)
    assert code == 0
    assert line_starting(out, "verified").endswith(f"envelope violation 0.5 {unit} (joints[{joint}])")
    assert json.loads(out_json.read_text())["verification"]["max_envelope_violation_nm"] == 0.5
    assert line_starting(out, "solver").startswith("solver    3 IPOPT iterations,")


def test_resolution_note_only_when_it_mattered():
    args = ("joints[1]", 200.0, 191)
    assert resolution_note(*args, [100], True, True, True) is None  # verified anyway
    assert resolution_note(*args, [200], True, False, True) is None  # resolved
    refined = resolution_note(*args, [100, 150, 285], True, True, True)
    assert refined.startswith(
        "joints[1]: natural frequency sqrt(k/J_r) = 200 rad/s is not "
        "resolved by 100 intervals (about 191 would resolve it)"
    )
    assert refined.endswith("; the refined mesh of 285 intervals verified")
    assert resolution_note(*args, [100], True, False, False).endswith(
        "the result did not verify at 100 intervals (refine = false)"
    )
    assert resolution_note(*args, [100, 150], False, False, True).endswith("the NLP did not converge at 150 intervals")


def test_unrefined_coarse_mesh_says_it_did_not_verify(tmp_path, capsys):
    data = tomllib.loads((ROOT / "problems" / "two_link_elastic.toml").read_text())
    data.setdefault("solver", {}).update(refine=False, nodes=40, method="collocation", scheme="hermite-simpson")
    code, out, err = main(capsys, "solve", write(tmp_path, data))
    assert code == 1 and err[-1].startswith("error: not solved")
    note = line_starting(out, "warning   joints[0]: natural frequency")
    # sqrt(2000 / 0.05) = 200 rad/s; 6 points a period over 1 s, 2 per Hermite-Simpson interval
    assert "= 200 rad/s is not resolved by 40 intervals (about 191 would" in note
    assert note.endswith("the result did not verify at 40 intervals (refine = false)")


# -------------------------------------------------------------- small things
def test_both_methods_write_both_figures(tmp_path, capsys, monkeypatch):
    from dlcc import plots

    monkeypatch.setattr(dlcc, "solve", lambda problem, method, **k: _fake_result(method, 0, ["revolute"] * 3))
    drawn = []
    original = plots.plot_result

    def record(result, problem, path):
        drawn.append(result["method"])
        return original(result, problem, path)

    monkeypatch.setattr(plots, "plot_result", record)
    data = rigid_two_link()
    data["robot"]["joints"].append(copy.deepcopy(data["robot"]["joints"][1]))
    data["trajectory"] = {"duration": 1.0, "start": [-1.5, 0.0, 0.0], "goal": [0.0, 1.5, 0.0]}
    figure = tmp_path / "result.png"
    code, _, _ = main(capsys, "solve", write(tmp_path, data), "--method", "both", "--plot", figure)
    assert code == 0
    assert sorted(drawn) == ["collocation", "pointwise"]
    pointwise = tmp_path / "result-pointwise.png"
    assert figure.read_bytes()[:4] == pointwise.read_bytes()[:4] == b"\x89PNG"
    assert figure.read_bytes() != pointwise.read_bytes()


def test_help_says_where_the_pointwise_figure_goes(capsys):
    with pytest.raises(SystemExit):
        cli.main(["solve", "--help"])
    assert "-pointwise" in " ".join(capsys.readouterr().out.split())


def test_resumed_sweep_reports_kept_rows(tmp_path, capsys):
    path = write(tmp_path, rigid_two_link())
    csv_path = tmp_path / "tl.csv"
    args = ["sweep", path, "--vary", "robot.joints[1].drive.torque_limit=20:30:2", "--out", csv_path]
    code, out, _ = main(capsys, *args)
    assert code == 0 and out == [f"sweep: 2 points: 2 solved, 0 failed; rows in {csv_path}"]
    code, out, _ = main(capsys, *args)
    assert code == 0
    assert out == [f"sweep: 2 points: 0 solved, 0 failed in this run, 2 kept from {csv_path} (2 solved, 0 failed)"]
    wider = ["sweep", path, "--vary", "robot.joints[1].drive.torque_limit=20:30:3", "--out", csv_path]
    code, out, _ = main(capsys, *wider)  # 20 and 30 N m are kept, 25 N m is new
    assert code == 0
    assert out == [f"sweep: 3 points: 1 solved, 0 failed in this run, 2 kept from {csv_path} (2 solved, 0 failed)"]
