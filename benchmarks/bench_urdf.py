"""Benchmark of the URDF front end on the shipped UR5 and Panda problems.

Run ``python benchmarks/bench_urdf.py`` (needs ``pip install ".[robots]"``; ``--help``
for options). Prints two tables:

* model build: reading the URDF (yourdfpy, no meshes; the file cache cleared before
  each call), loading and validating the whole problem file, building the symbolic
  :class:`dlcc.model.Model` (cold: the model cache cleared) and its state equation
  ``f``, best of ``--repeats`` runs each, plus the instruction count of ``f``;
* one verified collocation solve of each problem (``dlcc.solve`` with the file's
  settings, mesh refinement on): payload, status, final intervals, IPOPT iterations
  summed over the NLPs, wall time, the verification's worst cube and envelope
  violations, and the exact-tracking payload (R_p = 0) for comparison;
* the tool's orientation (DESIGN section 13) on the UR5 and the PUMA 560 (a DH robot,
  here as the other shipped six-joint arm): the file's ``constraints.orientation`` and
  the same problem without it (the tool free to turn), each one verified solve at the
  file's other settings: payload, status, final intervals, iterations, wall time, the
  re-integrated tool's worst angle to its desired frame and dm*/dtheta_p.

Timings are wall-clock times, noisy on a shared machine.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import dlcc
from dlcc.model import dynamics, model_from_robot, urdf
from dlcc.problem import ProblemWarning
from timing import best_time

ROOT = Path(__file__).resolve().parent.parent
PROBLEMS = {"ur5": ROOT / "problems" / "ur5.toml", "panda": ROOT / "problems" / "panda.toml"}
ORIENTATION_PROBLEMS = {"ur5": ROOT / "problems" / "ur5.toml", "puma560": ROOT / "problems" / "puma560.toml"}


def build_times(name: str, repeats: int) -> dict:
    """Best times (s) of the URDF read, the problem load and the model build."""
    problem = dlcc.load_problem(PROBLEMS[name])
    robot = problem.robot

    def read():
        urdf._CACHE.clear()
        urdf.read_urdf(robot.urdf_path, robot.tip, dict(robot.hold))

    def load():
        urdf._CACHE.clear()
        dlcc.load_problem(PROBLEMS[name])

    def model():
        dynamics._CACHE.clear()
        return model_from_robot(robot, problem.gravity, problem.payload, problem.source)

    def model_f():
        return model().f

    return {
        "n": robot.n,
        "ne": sum(j.drive.elastic for j in robot.joints),
        "read": best_time(read, repeats),
        "load": best_time(load, repeats),
        "model": best_time(model, repeats),
        "model_f": best_time(model_f, repeats),
        "f_instructions": model().f.n_instructions(),
    }


def verified_solve(name: str) -> dict:
    problem = dlcc.load_problem(PROBLEMS[name])
    start = time.perf_counter()
    result = dlcc.solve(problem)
    wall = time.perf_counter() - start
    ver = result.verification or {}
    return {
        "payload": result.payload,
        "status": result.status,
        "success": result.success,
        "nodes": result.nodes,
        "iterations": result.iterations,
        "time": wall,
        "cube": ver.get("max_cube_violation_m"),
        "envelope": ver.get("max_envelope_violation_nm"),
        "exact": (result.extra or {}).get("exact_tracking_payload_kg"),
        "rp": problem.constraints.deflection,
    }


def orientation_solve(name: str, bounded: bool) -> dict:
    """One verified solve of a shipped problem with its orientation bound, or without it."""
    problem = dlcc.load_problem(ORIENTATION_PROBLEMS[name])
    if not bounded:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ProblemWarning)  # the free-tool warning, meant here
            problem = problem.with_values({"constraints.orientation": None})
    start = time.perf_counter()
    result = dlcc.solve(problem)
    wall = time.perf_counter() - start
    ver = result.verification or {}
    return {
        "theta": problem.constraints.orientation,
        "payload": result.payload,
        "status": result.status,
        "nodes": result.nodes,
        "iterations": result.iterations,
        "time": wall,
        "angle": ver.get("max_orientation_angle_rad"),
        "slope": (result.sensitivities or {}).get("constraints.orientation"),
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs per build timing (best kept)")
    parser.add_argument("--robots", nargs="+", default=list(PROBLEMS), choices=list(PROBLEMS))
    parser.add_argument("--no-solve", action="store_true", help="only the build table")
    parser.add_argument(
        "--orientation",
        action="store_true",
        help="only the tool-orientation table (UR5 and PUMA 560, with and without the bound)",
    )
    args = parser.parse_args(argv)
    if args.orientation:
        orientation_table()
        return

    print(f"URDF model build (best of {args.repeats}), s")
    print(
        f"{'robot':8s} {'n':>3s} {'ne':>3s} {'read URDF':>10s} {'load file':>10s} "
        f"{'Model()':>9s} {'+ f':>9s} {'f instr.':>9s}"
    )
    for name in args.robots:
        b = build_times(name, args.repeats)
        print(
            f"{name:8s} {b['n']:3d} {b['ne']:3d} {b['read']:10.4f} {b['load']:10.4f} "
            f"{b['model']:9.4f} {b['model_f']:9.4f} {b['f_instructions']:9d}"
        )
    if args.no_solve:
        return
    print()
    print("Verified collocation solve of the shipped problem (file settings, refinement on)")
    print(
        f"{'robot':8s} {'R_p, m':>7s} {'m*, kg':>9s} {'status':16s} {'N':>5s} {'iter':>5s} "
        f"{'time, s':>8s} {'cube viol., m':>14s} {'env. viol., N m':>16s} {'R_p = 0, kg':>12s}"
    )
    for name in args.robots:
        s = verified_solve(name)
        exact = f"{s['exact']:12.4f}" if s["exact"] is not None else f"{'-':>12s}"
        print(
            f"{name:8s} {s['rp']:7.4f} {s['payload']:9.4f} {s['status']:16s} {s['nodes']:5d} "
            f"{s['iterations']:5d} {s['time']:8.2f} {s['cube']:14.3g} {s['envelope']:16.3g} {exact}"
        )
    print()
    orientation_table()


def orientation_table() -> None:
    print("Tool orientation: the shipped bound against the tool free to turn (file settings, refinement on)")
    print(
        f"{'robot':8s} {'theta_p, rad':>12s} {'m*, kg':>9s} {'status':16s} {'N':>5s} {'iter':>5s} "
        f"{'time, s':>8s} {'worst angle, rad':>17s} {'dm*/dtheta_p, kg/rad':>21s}"
    )
    for name in ORIENTATION_PROBLEMS:
        for bounded in (True, False):
            s = orientation_solve(name, bounded)
            theta = f"{s['theta']:12.4g}" if s["theta"] is not None else f"{'free':>12s}"
            slope = f"{s['slope']:21.4g}" if s["slope"] is not None else f"{'-':>21s}"
            angle = f"{s['angle']:17.4g}" if s["angle"] is not None else f"{'-':>17s}"
            print(
                f"{name:8s} {theta} {s['payload']:9.4f} {s['status']:16s} {s['nodes']:5d} "
                f"{s['iterations']:5d} {s['time']:8.2f} {angle} {slope}"
            )


if __name__ == "__main__":
    main()
