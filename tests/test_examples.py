"""Smoke tests of the tutorial scripts in examples/ (run with --quick as subprocesses)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
TIMEOUT = 180  # s; each quick run takes well under a minute on the 2-core machine


def run_example(script: str, out: Path) -> str:
    """Run ``examples/<script> --quick --out <out>`` and return its standard output."""
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), "--quick", "--out", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        check=False,
    )
    assert proc.returncode == 0, f"{script} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def value_of(stdout: str, label: str) -> str:
    """The value column of the table row whose quantity is ``label``."""
    for line in stdout.splitlines():
        if label in line:
            return line.split(label, 1)[1].split()[0]
    raise AssertionError(f"no row {label!r} in:\n{stdout}")


def test_validate_3r(tmp_path):
    stdout = run_example("validate_3r.py", tmp_path)
    for name in ("3r_tool_paths.png", "3r_torques.png", "3r_energy_jerk.png", "swing_energy.png", "swing_joints.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    for label in (
        "FK(q(t)) vs path, max error",
        "tool path MSE (adaptive)",
        "tool path max error (RK4 h = 0.01 s)",
        "RNEA vs Lagrange formula, max |dev|",
        "no link inertia (eq. 2.26), joints[0] max |dev|",
        "actuator energy int |u w| dt",
        "net work int u w dt",
        "int |q'''|^2 dt (path, analytic)",
        "payload (pointwise, exact for a rigid arm)",
        "relative energy drift (adaptive)",
        "relative energy drift (RK4 h = 0.01 s)",
        "eqs. 2.26-2.40 as printed, T + V min..max",
    ):
        assert label in stdout, label
    # the consistent model: FK reproduces the path, two derivations give one torque,
    # and the accurately integrated swing keeps its energy
    assert float(value_of(stdout, "FK(q(t)) vs path, max error")) < 1e-9
    assert float(value_of(stdout, "RNEA vs Lagrange formula, max |dev|")) < 1e-9
    assert float(value_of(stdout, "relative energy drift (adaptive)")) < 1e-6
    assert 0.0 < float(value_of(stdout, "payload (pointwise, exact for a rigid arm)")) < 10.0


def test_stiffness_study(tmp_path):
    stdout = run_example("stiffness_study.py", tmp_path)
    for name in (
        "fig09_trolley.png",
        "fig10_theta1.png",
        "fig11_theta2.png",
        "fig12_theta4.png",
        "fig13_torques.png",
        "tool_deviation.png",
    ):
        assert (tmp_path / name).stat().st_size > 0, name
    assert "Pointwise load-coefficient algorithm" in stdout
    assert "Collocation, N = 20" in stdout
    assert "Joint responses" in stdout
    # each set has one row in the response, the pointwise and the collocation table
    for name in ("K1", "K2", "K4", "rigid"):
        rows = [line for line in stdout.splitlines() if re.match(rf"{name}\s", line)]
        assert len(rows) == 3, (name, rows)
        payload = float(rows[1].split()[2])  # pointwise payload, kg
        assert 0.0 < payload < 1e3, rows[1]
        assert float(rows[2].split()[1]) > 0.0, rows[2]  # collocation payload, kg


def test_design_studies(tmp_path):
    stdout = run_example("design_studies.py", tmp_path)
    for name in ("fastest_front.png", "motor_sizing.png", "robust_scenarios.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    asked = float(value_of(stdout, "fastest payload asked"))
    # the fastest duration is the shortest: half a percent faster no longer carries the payload
    assert float(value_of(stdout, "collocation m* at 0.995 T")) < asked
    assert 0.0 < float(value_of(stdout, "fastest T, collocation")) < 1.0
    assert float(value_of(stdout, "fastest T, pointwise (exact)")) > 0.0
    # 1.5 x the capacity needs stronger motors
    assert float(value_of(stdout, "motor factor s, collocation")) > 1.0
    assert float(value_of(stdout, "motor factor s, pointwise (exact)")) > 1.0
    alone = [float(line.split()[4]) for line in stdout.splitlines() if ", alone" in line]
    assert len(alone) == 2
    assert float(value_of(stdout, "robust, one command")) <= min(alone) * (1 + 1e-3)


def test_no_figures_without_out(tmp_path):
    """Without --out a script writes no file (the cheap one is run for real)."""
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / "validate_3r.py"), "--quick"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "figures:" not in proc.stdout
    assert not list(tmp_path.iterdir())
    for script in ("validate_3r.py", "stiffness_study.py", "design_studies.py"):
        proc = subprocess.run(
            [sys.executable, str(EXAMPLES / script), "--help"],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        assert proc.returncode == 0 and "--out" in proc.stdout and "--quick" in proc.stdout
