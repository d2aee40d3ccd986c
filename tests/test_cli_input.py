"""Tests of the ``dlcc`` command's input handling: exit codes and one-line errors."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tomli_w

import dlcc
from dlcc import cli

SRC = str(Path(__file__).resolve().parents[1] / "src")


def two_link() -> dict:
    """A minimal valid 2-joint problem."""
    link = {"mass": 1.0, "com": [-0.5, 0.0, 0.0], "inertia": [0.0, 0.0833, 0.0833, 0.0, 0.0, 0.0]}
    return {
        "problem": {"name": "two-link", "gravity": [0.0, -9.81, 0.0]},
        "robot": {
            "joints": [
                {
                    "type": "revolute",
                    "a": 1.0,
                    "link": dict(link),
                    "drive": {"stiffness": 2000.0, "rotor_inertia": 0.05, "stall_torque": 60.0, "no_load_speed": 8.0},
                },
                {"type": "revolute", "a": 1.0, "link": dict(link), "drive": {"torque_limit": 10.0}},
            ]
        },
        "trajectory": {"duration": 1.0, "start": [-1.5708, 0.0], "goal": [0.0, 1.5708]},
    }


@pytest.fixture
def good(tmp_path) -> Path:
    path = tmp_path / "good.toml"
    path.write_text(tomli_w.dumps(two_link()))
    return path


@pytest.fixture
def bad(tmp_path) -> Path:
    data = two_link()
    data["robot"]["joints"][1]["drive"]["torque_limit"] = -3.0
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def run(*args, cwd=None):
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run(
        [sys.executable, "-m", "dlcc", *map(str, args)], capture_output=True, text=True, env=env, cwd=cwd, timeout=120
    )


def assert_one_error_line(proc, *fragments):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: ")
    assert "Traceback" not in proc.stderr
    for fragment in fragments:
        assert fragment in lines[0]


# --------------------------------------------------------------------------
# through a real process
# --------------------------------------------------------------------------


def test_check_valid_problem(good):
    proc = run("check", good)
    assert proc.returncode == 0, proc.stderr
    assert "two-link" in proc.stdout
    assert "elastic" in proc.stdout and "rigid" in proc.stdout
    assert "200 rad/s" in proc.stdout  # sqrt(2000 / 0.05)


def test_check_bad_file_one_line(bad):
    proc = run("check", bad)
    assert_one_error_line(proc, "bad.toml", "robot.joints[1].drive.torque_limit", "-3.0")


def test_check_missing_file(tmp_path):
    proc = run("check", tmp_path / "missing.toml")
    assert_one_error_line(proc, "missing.toml", "not found")


def test_bad_vary_syntax(good):
    assert_one_error_line(run("sweep", good, "--vary", "solver.nodes"), "--vary", "KEY=START")


def test_unknown_subcommand():
    assert_one_error_line(run("frobnicate"), "invalid choice", "frobnicate")


def test_unknown_flag(good):
    assert_one_error_line(run("check", good, "--bogus"), "--bogus")


def test_triangle_warning_is_one_line(tmp_path):
    data = two_link()
    data["robot"]["joints"][0]["link"] = {"mass": 0.0, "inertia": [0.0, 0.0, 0.35, 0, 0, 0]}
    path = tmp_path / "puma.toml"
    path.write_text(tomli_w.dumps(data))
    proc = run("check", path)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("warning: ")
    assert "robot.joints[0].link.inertia" in lines[0]


# --------------------------------------------------------------------------
# in process (fast), with the library calls replaced
# --------------------------------------------------------------------------


def main(capsys, *args):
    """Run the command in this process; return (exit code, stdout, stderr lines)."""
    code = cli.main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err.splitlines()


def assert_usage(capsys, args, *fragments):
    code, _, err = main(capsys, *args)
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error: "), err
    for fragment in fragments:
        assert fragment in err[0]


def test_check_not_toml(tmp_path, capsys):
    path = tmp_path / "broken.toml"
    path.write_text("[robot\njoints = 3\n")
    assert_usage(capsys, ["check", path], "broken.toml", "TOML")


def test_check_unreachable_task_path(tmp_path, capsys):
    data = two_link()
    data["trajectory"] = {
        "duration": 1.0,
        "space": "task",
        "shape": "line",
        "from": [1.5, 0.5, 0.0],
        "to": [5.0, 0.5, 0.0],
    }
    path = tmp_path / "far.toml"
    path.write_text(tomli_w.dumps(data))
    assert_usage(capsys, ["check", path], "far.toml", "trajectory")


@pytest.mark.parametrize(
    "vary",
    [
        "solver.nodes",
        "a=1:2",
        "=0:1:2",
        "constraints.deflection=0:x:3",
        "constraints.deflection=0:0.1:2.5",
        "constraints.deflection=0:0.1:0",
        "constraints.deflection=0:inf:3",
    ],
)
def test_sweep_bad_vary_syntax(good, capsys, vary):
    assert_usage(capsys, ["sweep", good, "--vary", vary], "--vary")


def test_sweep_unknown_key_path(good, capsys):
    assert_usage(
        capsys,
        ["sweep", good, "--vary", "constraints.deflektion=0:0.1:3"],
        "good.toml",
        "constraints.deflektion",
        "deflection",
    )


def test_sweep_bad_value(good, capsys):
    assert_usage(
        capsys,
        ["sweep", good, "--vary", "constraints.deflection=-1:1:3"],
        "good.toml",
        "constraints.deflection",
        ">= 0",
    )


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["frobnicate"], "invalid choice"),
        ([], "required"),
        (["check"], "PROBLEM.toml"),
        (["check", "x.toml", "--bogus"], "--bogus"),
        (["solve", "x.toml", "--method", "magic"], "--method"),
        (["solve", "x.toml", "--nodes", "1"], "--nodes"),
        (["solve", "x.toml", "--nodes", "ten"], "--nodes"),
        (["simulate", "x.toml"], "--payload"),
        (["simulate", "x.toml", "--payload", "nan"], "--payload"),
        (["simulate", "x.toml", "--payload", "-1"], "--payload"),
        (["sweep", "x.toml"], "--vary"),
        (["sweep", "x.toml", "--vary", "a=0:1:2", "--workers", "0"], "--workers"),
        (["sweep", "x.toml", "--vary", "a=0:1:2", "--scheme", "euler"], "--scheme"),
        (["plot", "x.csv"], "--out"),
    ],
)
def test_usage_errors(capsys, args, fragment):
    assert_usage(capsys, args, fragment)


@pytest.mark.parametrize("command", ["solve", "simulate", "sweep", "check"])
def test_missing_problem_file(tmp_path, capsys, command):
    args = [command, tmp_path / "none.toml"]
    args += {"simulate": ["--payload", "1"], "sweep": ["--vary", "solver.nodes=2:4:2"]}.get(command, [])
    assert_usage(capsys, args, "none.toml", "not found")


def test_help_exits_zero(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for command in ("solve", "simulate", "sweep", "check", "plot"):
        assert command in out


def test_solve_checks_output_folder_before_solving(good, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(dlcc, "solve", _fail_if_called, raising=False)
    code = cli.main(["solve", str(good), "--json", str(tmp_path / "nowhere" / "r.json")])
    assert code == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("error: --json: folder does not exist")


def test_plot_missing_result(tmp_path, capsys):
    assert cli.main(["plot", str(tmp_path / "r.csv"), "--out", str(tmp_path / "f.png")]) == 2
    assert capsys.readouterr().err.startswith("error: ")


def _fail_if_called(*args, **kwargs):
    raise AssertionError("must not be called")


class FakeResult:
    def __init__(self, method, success=True):
        self.method = method
        self.success = success
        self.status = "Solve_Succeeded" if success else "Infeasible_Problem_Detected"
        self.payload = 2.5

    def summary(self):
        return f"{self.method}: payload {self.payload} kg"

    def to_dict(self):
        return {
            "method": self.method,
            "success": self.success,
            "status": self.status,
            "payload_kg": np.float64(self.payload),
            "nodes": np.int64(10),
            "binding": {"kind": "envelope", "joint": 0, "time_s": float("nan")},
        }


def _fake_solve(calls, fail=()):
    def solve(problem, method, nodes, mode):
        calls.append((method, nodes, mode))
        return FakeResult(method, success=method not in fail)

    return solve


def test_solve_json_to_stdout_both(good, capsys, monkeypatch):
    calls = []
    monkeypatch.setattr(dlcc, "solve", _fake_solve(calls), raising=False)
    code = cli.main(["solve", str(good), "--method", "both", "--nodes", "10", "--json", "-"])
    assert code == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert calls == [("pointwise", 10, "tracking"), ("collocation", 10, "tracking")]
    assert data["method"] == "collocation" and data["cross_check"]["method"] == "pointwise"
    assert data["payload_kg"] == 2.5 and data["binding"]["time_s"] is None
    assert "payload 2.5 kg" in captured.err


def test_solve_failure_exit_one_and_json_file(good, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(dlcc, "solve", _fake_solve([], fail=("pointwise",)), raising=False)
    out = tmp_path / "result.json"
    code = cli.main(["solve", str(good), "--method", "both", "--json", str(out)])
    assert code == 1
    assert json.loads(out.read_text())["cross_check"]["success"] is False
    assert sorted(p.name for p in tmp_path.iterdir()) == ["good.toml", "result.json"]
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("error: not solved: pointwise")


def test_sweep_passes_linspace_grid(good, tmp_path, capsys, monkeypatch):
    seen = {}

    def sweep(problem, vary, method, nodes, workers, scheduler, out, progress):
        seen.update(vary=vary, method=method, nodes=nodes, workers=workers, out=out)
        return [{"success": True}, {"success": False}]

    monkeypatch.setattr(cli, "sweep", sweep)
    out = tmp_path / "sweep.csv"
    code = cli.main(
        [
            "sweep",
            str(good),
            "--vary",
            "constraints.deflection=0:0.02:3",
            "--vary",
            "robot.joints[0].drive.stiffness=1e3:1e4:2",
            "--workers",
            "2",
            "--out",
            str(out),
        ]
    )
    assert code == 1
    np.testing.assert_allclose(seen["vary"]["constraints.deflection"], [0.0, 0.01, 0.02])
    np.testing.assert_allclose(seen["vary"]["robot.joints[0].drive.stiffness"], [1e3, 1e4])
    assert seen["method"] == "collocation" and seen["nodes"] == 100 and seen["workers"] == 2
    assert seen["out"] == str(out)
    assert "2 points: 1 solved, 1 failed" in capsys.readouterr().out


def test_sweep_duplicate_vary(good, capsys):
    code = cli.main(["sweep", str(good), "--vary", "solver.nodes=10:20:2", "--vary", "solver.nodes=10:30:3"])
    assert code == 2
    assert "given twice" in capsys.readouterr().err


def test_internal_errors_are_one_line(good, capsys, monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("multi\nline")

    monkeypatch.setattr(dlcc, "solve", boom, raising=False)
    assert cli.main(["solve", str(good)]) == 3
    err = capsys.readouterr().err.splitlines()
    assert err == ["error: internal: RuntimeError: multi line"]


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.json"
    target.write_text("old")

    def half_way(tmp):
        Path(tmp).write_text("partial")
        raise OSError("disk full")

    with pytest.raises(OSError):
        cli._atomic_write(str(target), half_way)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]

    cli._atomic_write(str(target), lambda tmp: Path(tmp).write_text("new"))
    assert target.read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_temporary_name_keeps_extension(tmp_path):
    names = []
    cli._atomic_write(str(tmp_path / "fig.png"), lambda tmp: (names.append(tmp), Path(tmp).write_bytes(b"x")))
    assert names[0].endswith(".png") and os.path.dirname(names[0]) == str(tmp_path)


def test_a_reader_that_leaves_early_gets_no_internal_error():
    """``dlcc solve ... | true``: the reader exits before the result is written; the closed
    pipe ends the command quietly (no internal error, exit 0)."""
    import subprocess
    import sys

    command = (
        f'"{sys.executable}" -m dlcc solve "{Path(__file__).resolve().parent.parent}'
        '/problems/two_link_elastic.toml" --method pointwise | true; exit ${PIPESTATUS[0]}'
    )
    run = subprocess.run(["bash", "-c", command], capture_output=True, text=True, timeout=120)
    assert "internal" not in run.stderr and "Traceback" not in run.stderr, run.stderr
    assert run.returncode == 0, (run.returncode, run.stderr)
