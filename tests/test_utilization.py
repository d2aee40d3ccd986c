"""Per-axis utilization and load diagrams (DESIGN section 11).

Checked against: closed forms of the torque-speed share; the shares recomputed
from Pinocchio's RNEA on the prescribed path (rigid UR5 of example-robot-data);
the exact property that at the pointwise m* the binding limit is used to 100 %
on the solver's own samples (and past it above m*); the load diagram's points
against the payload recomputed from Pinocchio's RNEA for each centre of mass;
the sweep machinery's resume (no point solved twice) and its local workers.
"""

from __future__ import annotations

import csv
import importlib
import json
import math

import numpy as np
import pytest
from test_load import (
    GRIPPER,
    PROBLEMS,
    ROD,
    UR5_DRIVES,
    pin,
    quintic,
    two_link_with_load,
    ur5_data,
    ur5_pinocchio,
    ur5_pointwise_oracle,
)

import dlcc
from dlcc import cli, plots_load
from dlcc.load_diagram import LXY_KEY, LZ_KEY, load_diagram
from dlcc.model.envelope import torque_speed_share
from dlcc.problem import ProblemError
from dlcc.utilization import COLUMNS, utilization

ROD_LOAD = {"cog": [0.0, 0.0, 0.2], "shape": {"cylinder": ROD}, "rpy": [math.pi / 2, 0.0, 0.0]}


# ------------------------------------------------------------------- closed form
def test_torque_speed_share_closed_form():
    """tau_s = 10 N m, w_0 = 5 rad/s: the line gives 10 (1 - w / 5) forwards, -10 (1 + w / 5) backwards."""
    ts, w0 = np.array([10.0]), np.array([5.0])
    cases = [
        ((5.0, 0.0), 0.5),
        ((6.0, 2.0), 1.0),
        ((3.0, 2.0), 0.5),
        ((-14.0, 2.0), 1.0),
        ((-7.0, 2.0), 0.5),
        ((0.0, 1.0), 0.0),
        ((8.0, 2.0), 8.0 / 6.0),
        ((1.0, 5.0), math.inf),
        ((0.0, 6.0), math.inf),
        ((-1.0, 6.0), math.inf),
        ((-5.0, 6.0), 5.0 / 22.0),
    ]
    for (u, w), expected in cases:
        share = torque_speed_share(np.array([[u]]), np.array([[w]]), ts, w0)[0, 0]
        assert share == pytest.approx(expected, rel=1e-14), (u, w)
    none = torque_speed_share(np.array([[1.0]]), np.array([[0.0]]), np.array([np.nan]), np.array([np.nan]))
    assert np.isnan(none[0, 0])


# ---------------------------------------------------------- against Pinocchio
@pytest.mark.pinocchio
def test_utilization_equals_the_shares_of_pinocchios_torques():
    """Exact tracking of the rigid UR5 carrying a gripper and a rod: every joint's largest envelope,
    speed and torque-cap share equal those of u = rnea + J_r q'' + B q' from Pinocchio (1e-9)."""
    mass = 4.0
    problem = dlcc.problem_from_dict(ur5_data(GRIPPER, ROD_LOAD))
    table = utilization(problem, mass, samples=301)
    t = np.linspace(0.0, float(problem.trajectory.duration), 301)
    q, qd, qdd = quintic(problem, t)
    pm, pd = ur5_pinocchio(GRIPPER, ROD_LOAD, mass)
    stall, speed, rotor, friction = (np.array(c) for c in zip(*UR5_DRIVES))
    u = np.array([pin.rnea(pm, pd, *s) for s in zip(q, qd, qdd)]) + rotor * qdd + friction * qd
    cap = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])  # the URDF's <limit effort>
    envelope = np.where(u >= 0, u / (stall - stall / speed * qd), u / (-stall - stall / speed * qd))
    expected = {"envelope": envelope, "speed": np.abs(qd) / speed, "torque_limit": np.abs(u) / cap}
    keys = [c.key for c in table.columns]
    for key, shares in expected.items():
        c = keys.index(key)
        assert np.allclose(table.shares[:, c], shares.max(axis=0), rtol=1e-9, atol=1e-12), key
        assert np.allclose(table.times[:, c], t[np.argmax(shares, axis=0)]), key


def test_the_binding_axis_is_at_100_percent_at_the_pointwise_payload_and_past_it_above():
    """At the rigid pointwise m* (R_p = 0) the wrist turning the rod uses 100 % of its envelope on the
    solver's own samples (result.utilization and dlcc.utilization agree); 1 % more overloads it,
    named with the limit and the instant."""
    problem = dlcc.problem_from_dict(ur5_data(GRIPPER, ROD_LOAD))
    result = dlcc.solve(problem, sensitivities=False)
    assert result.success
    table = result.utilization
    j, c, share, time_s = table.binding()
    assert (j, table.columns[c].key) == (5, "envelope")
    assert share == pytest.approx(1.0, abs=1e-9)
    assert time_s == pytest.approx(result.binding["time_s"])
    assert table.fits
    again = utilization(problem, result.payload, samples=problem.solver.nodes)
    assert np.allclose(again.shares, table.shares, rtol=1e-12, equal_nan=True)
    heavier = utilization(problem, 1.01 * result.payload, samples=problem.solver.nodes)
    assert not heavier.fits
    (overload,) = heavier.overloaded()
    assert overload["joint"] == 5 and overload["limit"] == "envelope" and overload["percent"] > 100.0
    assert overload["time_s"] == pytest.approx(result.binding["time_s"])
    assert heavier.verdict().startswith("overloaded: joints[5] (wrist_3_joint) ")
    assert "of its torque-speed envelope at t = 0.24 s" in heavier.verdict()


def test_utilization_of_an_elastic_arm_tracks_it_through_the_flatness_inverse():
    """The elastic two-link arm with a tool and a box: at the elastic pointwise m* (R_p = 0) on the
    same samples the binding axis is at 100 %, and the exact-tracking collocation result's own
    table binds at 100 % too."""
    problem = two_link_with_load(nodes=201).with_values({"constraints.deflection": 0.0})
    pointwise = dlcc.solve(problem, method="pointwise", inverse_model="elastic", sensitivities=False)
    assert pointwise.success
    table = utilization(problem, pointwise.payload, samples=201)
    j, _, share, _ = table.binding()
    assert j == pointwise.binding["joint"] and share == pytest.approx(1.0, abs=1e-9)
    collocation = dlcc.solve(
        problem, method="collocation", scheme="hermite-simpson", nodes=100, refine=False, sensitivities=False
    )
    assert collocation.utilization.binding()[2] == pytest.approx(1.0, abs=1e-9)
    assert collocation.to_dict()["utilization"]["joints"][j]["envelope"]["percent"] == pytest.approx(100.0, abs=1e-7)


def test_bad_utilization_input_is_one_line():
    problem = dlcc.problem_from_dict(ur5_data(GRIPPER, ROD_LOAD))
    for call in (
        lambda: utilization(problem, -1.0),
        lambda: utilization(problem, 1.0, samples=1),
        lambda: utilization(problem.with_values({"solver.mode": "point-to-point"}), 1.0),
    ):
        with pytest.raises(ProblemError) as caught:
            call()
        assert "\n" not in str(caught.value)


def test_columns_have_distinct_keys_and_a_limit_each():
    assert len({c.key for c in COLUMNS}) == len(COLUMNS)
    assert all(c.limit and c.title for c in COLUMNS)


# ------------------------------------------------------------------------ CLI
@pytest.fixture
def rod_file(tmp_path):
    tomli_w = pytest.importorskip("tomli_w")
    path = tmp_path / "rod.toml"
    data = ur5_data(GRIPPER, ROD_LOAD)
    data.setdefault("constraints", {})["orientation"] = 0.01  # rad: the UR5's tool is not free
    path.write_bytes(tomli_w.dumps(data).encode())
    return path


def test_cli_utilization_exit_codes_json_and_bar_chart(rod_file, tmp_path, capsys):
    """Within 100 %: exit 0; above: exit 1 and one error line naming the axis, limit and instant;
    --json holds the table; --plot's bars are the shares in %."""
    m = dlcc.solve(dlcc.load_problem(rod_file), sensitivities=False).payload
    out = tmp_path / "u.json"
    png = tmp_path / "u.png"
    assert (
        cli.main(
            [
                "utilization",
                str(rod_file),
                "--payload",
                str(0.9 * m),
                "--samples",
                "161",
                "--json",
                str(out),
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    captured = capsys.readouterr()
    assert "verdict: fits" in captured.out and captured.err == ""
    data = json.loads(out.read_text())
    assert data["fits"] is True and data["samples"] == 161 and png.stat().st_size > 0
    assert cli.main(["utilization", str(rod_file), "--payload", str(1.1 * m), "--samples", "161"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: overloaded: joints[5] (wrist_3_joint) ")
    assert "of its torque-speed envelope at t = " in err[0]
    table = utilization(dlcc.load_problem(rod_file), 1.1 * m, samples=161)
    fig = plots_load.plot_utilization(table)
    bars = [p for p in fig.axes[0].patches if p.get_visible()]
    heights = sorted(b.get_height() for b in bars)
    assert np.allclose(heights, sorted(100.0 * table.shares[np.isfinite(table.shares)]))
    assert any(b.get_hatch() for b in bars)  # the overloaded bar


def test_cli_solve_plot_writes_the_utilization_chart(rod_file, tmp_path, capsys):
    png = tmp_path / "r.png"
    assert cli.main(["solve", str(rod_file), "--sensitivities", "none", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "utilized  joints[5] (wrist_3_joint) 100.0 % of its torque-speed envelope" in out
    assert (tmp_path / "r-utilization.png").stat().st_size > 0


def test_the_chart_of_a_drive_with_every_rating_keeps_its_legend_above_the_bars_in_distinct_colours():
    """problems/ur5_datasheets.toml has seven columns (envelope, speed, cap and four ratings): every
    column has its own colour, and the legend lies inside the axes, above the 100 % line and the
    tallest bar (nothing clipped at the figure's edge)."""
    from pathlib import Path

    problem = dlcc.load_problem(Path(__file__).resolve().parent.parent / "problems" / "ur5_datasheets.toml")
    table = utilization(problem, 5.0, samples=121)
    assert len(table.columns) == 7
    fig = plots_load.plot_utilization(table)
    fig.canvas.draw()
    ax = fig.axes[0]
    bars = [p for p in ax.patches if p.get_visible()]
    colours = {tuple(np.round(b.get_facecolor(), 6)) for b in bars}
    assert len(colours) == len(table.columns)
    legend = ax.get_legend().get_window_extent()
    axes = ax.get_window_extent()
    assert axes.x0 <= legend.x0 and legend.x1 <= axes.x1 and legend.y1 <= axes.y1
    floor = ax.transData.transform((0.0, max(100.0, max(b.get_height() for b in bars))))[1]
    assert legend.y0 >= floor


# --------------------------------------------------------------- load diagram
@pytest.mark.pinocchio
def test_load_diagram_points_equal_pinocchios_payload_and_resume(tmp_path, monkeypatch):
    """A 2 x 3 diagram of the rigid UR5 (pointwise, R_p = 0): every m* equals the payload from
    Pinocchio's RNEA with the rod's cog at (L_xy, 0, L_z); m* falls with L_xy; run again on its CSV
    it solves nothing."""
    problem = dlcc.problem_from_dict(ur5_data(GRIPPER, ROD_LOAD, nodes=81))
    out = tmp_path / "d.csv"
    lz, lxy = [0.1, 0.25], [0.0, 0.05, 0.1]
    diagram = load_diagram(problem, lz=lz, lxy=lxy, out=out)
    assert diagram.complete and diagram.payload.shape == (2, 3)
    for i, z in enumerate(lz):
        for j, x in enumerate(lxy):
            data = ur5_data(GRIPPER, {**ROD_LOAD, "cog": [x, 0.0, z]}, nodes=81)
            assert diagram.payload[i, j] == pytest.approx(ur5_pointwise_oracle(data), rel=1e-8)
    assert np.all(np.diff(diagram.payload, axis=1) < 0)
    with open(out, newline="") as handle:
        header = next(csv.reader(handle))
    assert header[:2] == [LZ_KEY, LXY_KEY]

    def no_solve(*args, **kwargs):
        raise AssertionError("a finished point was solved again")

    monkeypatch.setattr(importlib.import_module("dlcc.sweep"), "solve", no_solve)
    again = load_diagram(problem, lz=lz, lxy=lxy, out=out)
    assert np.array_equal(again.payload, diagram.payload)


@pytest.mark.slow
def test_load_diagram_on_two_workers_equals_one(tmp_path):
    problem = dlcc.problem_from_dict(ur5_data(GRIPPER, ROD_LOAD, nodes=41))
    serial = load_diagram(problem, lz=[0.1, 0.2], lxy=[0.0, 0.1])
    parallel = load_diagram(problem, lz=[0.1, 0.2], lxy=[0.0, 0.1], workers=2)
    assert np.array_equal(serial.payload, parallel.payload)


@pytest.mark.dask
def test_load_diagram_on_a_dask_cluster_equals_one_process(tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed")
    problem = dlcc.problem_from_dict(ur5_data(GRIPPER, ROD_LOAD, nodes=41))
    serial = load_diagram(problem, lz=[0.1, 0.2], lxy=[0.0, 0.1])
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        remote = load_diagram(
            problem, lz=[0.1, 0.2], lxy=[0.0, 0.1], scheduler=cluster.scheduler_address, out=tmp_path / "d.csv"
        )
    assert np.array_equal(serial.payload, remote.payload)
    assert len((tmp_path / "d.csv").read_text().splitlines()) == 1 + 4


def test_load_diagram_bad_offsets_are_one_line():
    problem = dlcc.problem_from_dict(ur5_data(GRIPPER, ROD_LOAD))
    for lz, lxy in (([], [0.0]), ([0.1, 0.1], [0.0]), ([float("nan")], [0.0])):
        with pytest.raises(ProblemError) as caught:
            load_diagram(problem, lz=lz, lxy=lxy)
        assert "\n" not in str(caught.value)


def test_cli_diagram_writes_csv_json_and_level_lines(rod_file, tmp_path, capsys):
    """dlcc diagram: the grid table, the CSV, the JSON grid and a figure whose level lines lie within
    the range of m*; a bad range is exit 2."""
    out, png, js = tmp_path / "d.csv", tmp_path / "d.png", tmp_path / "d.json"
    assert (
        cli.main(
            [
                "diagram",
                str(rod_file),
                "--lz",
                "0.1:0.3:3",
                "--lxy",
                "0:0.1:3",
                "--nodes",
                "41",
                "--out",
                str(out),
                "--plot",
                str(png),
                "--json",
                str(js),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert text.splitlines()[0].startswith("load diagram of ur5-load (pointwise)")
    grid = json.loads(js.read_text())
    payload = np.array(grid["payload_kg"])
    assert payload.shape == (3, 3) and grid["lz_m"] == pytest.approx([0.1, 0.2, 0.3])
    assert len(out.read_text().splitlines()) == 1 + 9 and png.stat().st_size > 0
    diagram = load_diagram(dlcc.load_problem(rod_file), lz=grid["lz_m"], lxy=grid["lxy_m"], nodes=41, out=out)
    fig = plots_load.plot_load_diagram(diagram)
    contour = [c for c in fig.axes[0].collections if hasattr(c, "levels")]
    levels = np.asarray(contour[-1].levels, dtype=float)
    assert levels.size and np.all((levels > payload.min()) & (levels < payload.max()))
    assert cli.main(["diagram", str(rod_file), "--lz", "0.1:0.3", "--lxy", "0:0.1:3"]) == 2
    assert "START:STOP:COUNT" in capsys.readouterr().err


# ------------------------------------------------------------ the shipped problem
def test_the_gripper_problem_loads_without_warnings(capsys):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        problem = dlcc.load_problem(PROBLEMS / "ur5_gripper.toml")
    assert problem.tool.mass == 0.9 and problem.payload.cog == problem.tool.tcp
    assert problem.payload.shape == ("box", (0.16, 0.08, 0.05))
    assert cli.main(["check", str(PROBLEMS / "ur5_gripper.toml")]) == 0
    assert (
        "load: tool point [0, 0, 0.15] m, tool 0.9 kg at [0, 0, 0.055] m; payload cog "
        "[0, 0, 0.15] m, a box 0.16 x 0.08 x 0.05 m turned by rpy [0, 0, 1.5708] rad"
    ) in capsys.readouterr().out


@pytest.mark.slow
def test_gripper_diagram_by_collocation_holds_the_wrists_static_rating():
    """By collocation (R_p = 2 mm, the tool free to turn) the start pose's holding torque binds;
    there the tip z axis points down and tip x lies along the shoulder axis, so at
    L_xy = 0.2 m wrist_2 holds m g L_xy = 28 N m: m* = 28 / (9.81 * 0.2) kg, for any L_z
    (closed form, 1e-4). (The shipped file bounds the tool's orientation, which makes the
    motion itself bind below that.)"""
    with pytest.warns(dlcc.ProblemWarning, match="constraints.orientation: not set"):
        problem = dlcc.load_problem(PROBLEMS / "ur5_gripper.toml").with_values({"constraints.orientation": None})
    diagram = load_diagram(problem, lz=[0.0, 0.3], lxy=[0.2])
    assert diagram.complete
    assert np.allclose(diagram.payload[:, 0], 28.0 / (9.81 * 0.2), rtol=1e-4)
    assert all("wrist_2_joint" in b for b in diagram.binding[:, 0])
