"""Figures are checked through their data: lines, images, bars and labels."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from dlcc.plots import plot_file, plot_result, plot_simulation, plot_sweep
from dlcc.problem import problem_from_dict
from dlcc.result import DLCCResult
from dlcc.sweep import sweep

RP = "constraints.deflection"
K2 = "robot.joints[1].drive.stiffness"
PNG = b"\x89PNG\r\n\x1a\n"

LINK = {"mass": 1.0, "com": [-0.5, 0.0, 0.0], "inertia": [0.0, 0.0833, 0.0833, 0.0, 0.0, 0.0]}
PROBLEM = {
    "problem": {"name": "two-link", "gravity": [0.0, -9.81, 0.0]},
    "robot": {
        "joints": [
            {
                "type": "revolute",
                "a": 1.0,
                "link": LINK,
                "drive": {"stiffness": 2000.0, "rotor_inertia": 0.05, "stall_torque": 60.0, "no_load_speed": 8.0},
            },
            {
                "type": "revolute",
                "a": 1.0,
                "link": LINK,
                "drive": {"stiffness": 2000.0, "rotor_inertia": 0.05, "stall_torque": 30.0, "no_load_speed": 10.0},
            },
        ]
    },
    "trajectory": {"duration": 1.0, "space": "joint", "start": [-1.5, 0.0], "goal": [0.0, 1.5]},
    "constraints": {"deflection": 0.01},
}


@pytest.fixture(scope="module")
def problem():
    return problem_from_dict(PROBLEM)


@pytest.fixture
def trajectory():
    t = np.linspace(0.0, 1.0, 11)
    q = np.column_stack([np.sin(t), np.cos(t)])
    u = np.column_stack([10 * t, -5 * t])
    tool = np.column_stack([t, 2 * t, np.zeros_like(t)])
    return {
        "t": t,
        "q": q,
        "theta": q + 0.01,
        "qd": np.gradient(q, t, axis=0),
        "thetad": np.gradient(q, t, axis=0),
        "u": u,
        "upper": np.column_stack([60 - t, 30 - t]),
        "lower": np.column_stack([-60 - t, -30 - t]),
        "tool": tool,
        "tool_desired": tool + 0.003 * np.sin(5 * t)[:, None],
    }


def lines_by_label(ax):
    return {line.get_label(): line for line in ax.get_lines()}


def legend_labels(ax):
    legend = ax.get_legend()
    return [text.get_text() for text in legend.get_texts()] if legend else []


def test_plot_result_draws_the_trajectory_envelope_and_cube(problem, trajectory, tmp_path):
    result = DLCCResult(
        payload=1.25,
        success=True,
        status="Solve_Succeeded",
        method="collocation",
        binding={"kind": "torque-speed", "joint": 1, "time_s": 0.4},
        trajectory=trajectory,
    )
    path = tmp_path / "result.png"
    fig = plot_result(result, problem, path)
    assert isinstance(fig, Figure)
    assert path.read_bytes()[:8] == PNG
    axes = fig.axes
    assert len(axes) == problem.n + 2
    assert "1.25 kg" in fig._suptitle.get_text()

    positions = lines_by_label(axes[0])
    assert set(positions) == {"q joints[0]", "theta joints[0]", "q joints[1]", "theta joints[1]"}
    np.testing.assert_array_equal(positions["q joints[1]"].get_xdata(), trajectory["t"])
    np.testing.assert_array_equal(positions["q joints[1]"].get_ydata(), trajectory["q"][:, 1])
    np.testing.assert_array_equal(positions["theta joints[0]"].get_ydata(), trajectory["theta"][:, 0])

    for i in range(problem.n):
        torques = lines_by_label(axes[1 + i])
        np.testing.assert_array_equal(torques["u"].get_ydata(), trajectory["u"][:, i])
        np.testing.assert_array_equal(torques["upper limit"].get_ydata(), trajectory["upper"][:, i])
        np.testing.assert_array_equal(torques["lower limit"].get_ydata(), trajectory["lower"][:, i])
        assert "N m" in axes[1 + i].get_ylabel()
    assert "binding: torque-speed" in legend_labels(axes[2])
    assert "binding: torque-speed" not in legend_labels(axes[1])
    binding_line = lines_by_label(axes[2])["binding: torque-speed"]
    assert list(binding_line.get_xdata()) == [0.4, 0.4]

    deviation = lines_by_label(axes[3])
    expected = trajectory["tool"] - trajectory["tool_desired"]
    for k, name in enumerate("xyz"):
        np.testing.assert_allclose(deviation[name].get_ydata(), expected[:, k])
    assert list(deviation["+R_p"].get_ydata()) == [0.01, 0.01]
    assert list(deviation["-R_p"].get_ydata()) == [-0.01, -0.01]
    assert {"x", "y", "z", "+R_p", "-R_p"} <= set(legend_labels(axes[3]))


def test_plot_result_rigid_joint_and_cube_binding(problem, trajectory):
    rigid = problem.with_values({"robot.joints[0].drive.stiffness": None})
    result = DLCCResult(
        payload=0.5,
        success=True,
        status="ok",
        method="pointwise",
        binding={"kind": "cube", "joint": None, "time_s": 0.7},
        trajectory=trajectory,
    )
    fig = plot_result(result, rigid, None)
    assert set(lines_by_label(fig.axes[0])) == {"q joints[0]", "q joints[1]", "theta joints[1]"}
    assert "binding: cube" in legend_labels(fig.axes[-1])


def test_plot_result_without_trajectory_is_a_note(problem):
    result = DLCCResult(payload=float("nan"), success=False, status="Infeasible", method="pointwise")
    fig = plot_result(result, problem, None)
    assert len(fig.axes) == 1
    assert "Infeasible" in fig.axes[0].texts[0].get_text()


def test_plot_simulation_draws_motion_torques_deviation_and_energy(problem, trajectory, tmp_path):
    energy = np.linspace(3.0, 3.5, trajectory["t"].size)
    sim = {**trajectory, "energy": energy, "payload": 0.2}
    path = tmp_path / "sim.png"
    fig = plot_simulation(sim, problem, path)
    assert path.read_bytes()[:8] == PNG
    assert len(fig.axes) == 4
    positions = lines_by_label(fig.axes[0])
    np.testing.assert_array_equal(positions["q joints[0]"].get_ydata(), trajectory["q"][:, 0])
    torques = lines_by_label(fig.axes[1])
    np.testing.assert_array_equal(torques["u joints[0]"].get_ydata(), trajectory["u"][:, 0])
    np.testing.assert_array_equal(torques["u joints[1]"].get_ydata(), trajectory["u"][:, 1])
    deviation = lines_by_label(fig.axes[2])
    np.testing.assert_allclose(deviation["y"].get_ydata(), trajectory["tool"][:, 1] - trajectory["tool_desired"][:, 1])
    assert list(deviation["+R_p"].get_ydata()) == [0.01, 0.01]
    np.testing.assert_array_equal(lines_by_label(fig.axes[3])["energy"].get_ydata(), energy)
    assert fig.axes[3].get_ylabel() == "energy (J)"


def sweep_rows_1d():
    return [
        {RP: 0.02, "payload_kg": 2.0, "success": True, "binding_kind": "torque-speed", "binding_joint": 0},
        {RP: 0.005, "payload_kg": 0.5, "success": True, "binding_kind": "cube", "binding_joint": None},
        {RP: 0.01, "payload_kg": None, "success": False, "binding_kind": None, "binding_joint": None},
        {RP: 0.015, "payload_kg": 1.5, "success": True, "binding_kind": "torque-speed", "binding_joint": 0},
    ]


def test_plot_sweep_one_key_is_a_line_with_binding_markers(tmp_path):
    path = tmp_path / "sweep.png"
    fig = plot_sweep(sweep_rows_1d(), [RP], path)
    assert path.read_bytes()[:8] == PNG
    assert len(fig.axes) == 1
    ax = fig.axes[0]
    lines = lines_by_label(ax)
    np.testing.assert_array_equal(lines["payload"].get_xdata(), [0.005, 0.01, 0.015, 0.02])
    np.testing.assert_array_equal(lines["payload"].get_ydata(), [0.5, np.nan, 1.5, 2.0])
    np.testing.assert_array_equal(lines["torque-speed envelope of joints[0]"].get_xdata(), [0.015, 0.02])
    np.testing.assert_array_equal(lines["torque-speed envelope of joints[0]"].get_ydata(), [1.5, 2.0])
    np.testing.assert_array_equal(lines["accuracy cube (tool)"].get_xdata(), [0.005])
    np.testing.assert_array_equal(lines["failed"].get_xdata(), [0.01])
    assert lines["failed"].get_marker() == "x"
    assert set(legend_labels(ax)) == {"payload", "accuracy cube (tool)", "torque-speed envelope of joints[0]", "failed"}
    assert ax.get_xlabel() == f"{RP} (m)" and ax.get_ylabel() == "payload (kg)"
    assert plot_sweep(sweep_rows_1d()).axes[0].get_xlabel() == f"{RP} (m)"


def test_plot_sweep_two_keys_is_an_annotated_heatmap():
    rows = []
    for rp in (0.005, 0.01, 0.02):
        for k in (1000.0, 3000.0):
            ok = not (rp == 0.01 and k == 3000.0)
            rows.append(
                {
                    RP: rp,
                    K2: k,
                    "payload_kg": rp * k if ok else None,
                    "success": ok,
                    "binding_kind": "torque-speed" if ok else None,
                    "binding_joint": 1 if ok else None,
                }
            )
    fig = plot_sweep(rows, [RP, K2])
    assert len(fig.axes) == 2
    ax = fig.axes[0]
    grid = np.asarray(ax.images[0].get_array(), dtype=float)
    expected = np.array([[5.0, 10.0, 20.0], [15.0, np.nan, 60.0]])
    np.testing.assert_array_equal(grid, expected)
    texts = sorted(text.get_text() for text in ax.texts)
    assert texts.count("failed") == 1
    assert "60\nts joints[1]" in texts
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0.005", "0.01", "0.02"]
    assert ax.get_xlabel() == f"{RP} (m)" and ax.get_ylabel() == f"{K2} (N m/rad or N/m)"
    assert fig.axes[1].get_ylabel() == "payload (kg)"


def test_plot_sweep_refuses_three_keys():
    rows = [{"a.b": 1, "c.d": 2, "e.f": 3, "payload_kg": 1.0, "success": True}]
    with pytest.raises(ValueError, match="one or two"):
        plot_sweep(rows)


def fake_solve(problem, method=None, initial_guess=None, **options):
    rp = problem.constraints.deflection
    return DLCCResult(
        payload=100.0 * rp, success=True, status="ok", binding={"kind": "cube", "joint": None, "time_s": 0.5}
    )


def test_plot_file_reads_a_sweep_csv(problem, tmp_path):
    csv_path = tmp_path / "sweep.csv"
    sweep(problem, {RP: [0.02, 0.01, 0.005]}, out=csv_path, solve_fn=fake_solve)
    out = tmp_path / "sweep.png"
    fig = plot_file(csv_path, out)
    assert out.read_bytes()[:8] == PNG
    line = lines_by_label(fig.axes[0])["payload"]
    np.testing.assert_array_equal(line.get_xdata(), [0.005, 0.01, 0.02])
    np.testing.assert_allclose(line.get_ydata(), [0.5, 1.0, 2.0])


def test_plot_file_reads_a_solve_json_as_a_summary(tmp_path):
    main = DLCCResult(
        problem="two-link",
        method="collocation",
        mode="tracking",
        success=True,
        status="Solve_Succeeded",
        payload=1.5,
        binding={"kind": "torque-speed", "joint": 0, "time_s": 0.3},
    ).to_dict()
    main["cross_check"] = DLCCResult(
        problem="two-link",
        method="pointwise",
        mode="tracking",
        success=False,
        status="infeasible",
        payload=float("nan"),
        binding={},
    ).to_dict()
    path = tmp_path / "result.json"
    path.write_text(json.dumps(main))
    out = tmp_path / "result.png"
    fig = plot_file(path, out)
    assert out.read_bytes()[:8] == PNG
    ax = fig.axes[0]
    assert [patch.get_height() for patch in ax.patches] == [1.5, 0.0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["collocation", "pointwise"]
    notes = [text.get_text() for text in ax.texts]
    assert "torque-speed envelope of joints[0]" in notes[0] and "failed" in notes[1]
    assert ax.get_ylabel() == "payload (kg)"
    assert "two-link" in ax.get_title()


def test_plot_file_rejects_other_json(tmp_path):
    path = tmp_path / "other.json"
    path.write_text(json.dumps({"hello": 1}))
    with pytest.raises(ValueError, match="dlcc solve --json"):
        plot_file(path, None)


# ---------------------------------------------------------------- issue 15
PRISMATIC = {
    **PROBLEM,
    "robot": {
        "joints": [
            PROBLEM["robot"]["joints"][0],
            {**PROBLEM["robot"]["joints"][1], "type": "prismatic", "limits": [0.0, 0.5]},
        ]
    },
    "trajectory": {"duration": 1.0, "space": "joint", "start": [-1.5, 0.1], "goal": [0.0, 0.4]},
}


def _documented_units():
    """Units of docs/problem-format.md: {field: unit} and, for drives, {field: (revolute, prismatic)}."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "problem-format.md").read_text()
    text = text.replace("²", "^2")
    tables, section = {}, None
    for line in text.splitlines():
        if line.startswith("#"):
            section = line.strip("# `").split("`")[0].strip("[]")
        match = re.match(r"^\| `(\w+)` \| [^|]+ \| ([^|]+) \|", line)
        if match and section:
            tables.setdefault(section, {})[match.group(1)] = match.group(2).strip()
    return tables


@pytest.mark.parametrize("joint_type", ["revolute", "prismatic"])
def test_sweep_axis_carries_the_documented_unit(joint_type):
    problem = problem_from_dict(PROBLEM if joint_type == "revolute" else PRISMATIC)
    tables = _documented_units()
    keys = {
        f"robot.joints[1].drive.{field}": unit.split(" / ")[joint_type == "prismatic"]
        for field, unit in tables["drive"].items()
    }
    keys["constraints.deflection"] = tables["constraints"]["deflection"]
    keys["trajectory.duration"] = tables["trajectory"]["duration"]
    keys["robot.joints[1].link.mass"] = tables["link"]["mass"]
    keys["payload.experimental_mass"] = tables["payload"]["experimental_mass"]
    assert len(keys) == 12
    for key, unit in keys.items():
        rows = [
            {key: value, "payload_kg": value, "success": True, "binding_kind": None, "binding_joint": None}
            for value in (1.0, 2.0)
        ]
        ax = plot_sweep(rows, [key], problem=problem).axes[0]
        assert ax.get_xlabel() == f"{key} ({unit})"
        assert ax.get_title() == f"DLCC payload (kg) against {key}"
    both = plot_sweep([{"robot.joints[1].drive.stall_torque": 1.0, "payload_kg": 1.0, "success": True}]).axes[0]
    assert both.get_xlabel() == "robot.joints[1].drive.stall_torque (N m or N)"


def test_sweep_legend_and_axis_name_a_joint_alike():
    key = "robot.joints[1].drive.stall_torque"
    rows = [
        {key: tau, "payload_kg": tau / 10, "success": True, "binding_kind": "torque-speed", "binding_joint": 1}
        for tau in (10.0, 20.0)
    ]
    ax = plot_sweep(rows, [key]).axes[0]
    named = re.findall(r"joints\[\d+\]", " ".join(legend_labels(ax)) + " " + ax.get_xlabel())
    assert set(named) == {"joints[1]"} and len(named) == 2


def test_result_legends_sit_beside_their_axes(problem, trajectory):
    result = DLCCResult(
        payload=1.0,
        success=True,
        status="ok",
        method="collocation",
        binding={"kind": "cube", "joint": None, "time_s": 0.4},
        trajectory=trajectory,
    )
    fig = plot_result(result, problem, None)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = 0
    for ax in fig.axes:
        legend = ax.get_legend()
        if legend is None:
            continue
        legends += 1
        box, frame = legend.get_window_extent(renderer), ax.get_window_extent(renderer)
        assert box.x0 >= frame.x1, ax.get_ylabel()  # right of the plotting area
        assert box.x1 <= fig.bbox.x1 + 1.0  # and still on the figure
    assert legends == len(fig.axes)


def test_prismatic_panel_is_a_force_in_newtons(trajectory):
    problem = problem_from_dict(PRISMATIC)
    result = DLCCResult(
        payload=1.0,
        success=True,
        status="ok",
        method="pointwise",
        binding={"kind": "torque-speed", "joint": 1, "time_s": 0.4},
        trajectory=trajectory,
    )
    fig = plot_result(result, problem, None)
    assert fig.axes[1].get_ylabel() == "joints[0] torque (N m)"
    assert fig.axes[2].get_ylabel() == "joints[1] force (N)"
    assert fig._suptitle.get_text().endswith("bound by the torque-speed envelope of joints[1]")
