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
  violations, and the exact-tracking payload (R_p = 0) for comparison.

Timings are wall-clock times, noisy on a shared machine.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import dlcc
from dlcc.model import dynamics, model_from_robot, urdf
from timing import best_time

ROOT = Path(__file__).resolve().parent.parent
PROBLEMS = {"ur5": ROOT / "problems" / "ur5.toml", "panda": ROOT / "problems" / "panda.toml"}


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

    return {"n": robot.n, "ne": sum(j.drive.elastic for j in robot.joints),
            "read": best_time(read, repeats), "load": best_time(load, repeats),
            "model": best_time(model, repeats), "model_f": best_time(model_f, repeats),
            "f_instructions": model().f.n_instructions()}


def verified_solve(name: str) -> dict:
    problem = dlcc.load_problem(PROBLEMS[name])
    start = time.perf_counter()
    result = dlcc.solve(problem)
    wall = time.perf_counter() - start
    ver = result.verification or {}
    return {"payload": result.payload, "status": result.status, "success": result.success,
            "nodes": result.nodes, "iterations": result.iterations, "time": wall,
            "cube": ver.get("max_cube_violation_m"), "envelope": ver.get("max_envelope_violation_nm"),
            "exact": (result.extra or {}).get("exact_tracking_payload_kg"),
            "rp": problem.constraints.deflection}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs per build timing (best kept)")
    parser.add_argument("--robots", nargs="+", default=list(PROBLEMS), choices=list(PROBLEMS))
    parser.add_argument("--no-solve", action="store_true", help="only the build table")
    args = parser.parse_args(argv)

    print(f"URDF model build (best of {args.repeats}), s")
    print(f"{'robot':8s} {'n':>3s} {'ne':>3s} {'read URDF':>10s} {'load file':>10s} "
          f"{'Model()':>9s} {'+ f':>9s} {'f instr.':>9s}")
    for name in args.robots:
        b = build_times(name, args.repeats)
        print(f"{name:8s} {b['n']:3d} {b['ne']:3d} {b['read']:10.4f} {b['load']:10.4f} "
              f"{b['model']:9.4f} {b['model_f']:9.4f} {b['f_instructions']:9d}")
    if args.no_solve:
        return
    print()
    print("Verified collocation solve of the shipped problem (file settings, refinement on)")
    print(f"{'robot':8s} {'R_p, m':>7s} {'m*, kg':>9s} {'status':16s} {'N':>5s} {'iter':>5s} "
          f"{'time, s':>8s} {'cube viol., m':>14s} {'env. viol., N m':>16s} {'R_p = 0, kg':>12s}")
    for name in args.robots:
        s = verified_solve(name)
        exact = f"{s['exact']:12.4f}" if s["exact"] is not None else f"{'-':>12s}"
        print(f"{name:8s} {s['rp']:7.4f} {s['payload']:9.4f} {s['status']:16s} {s['nodes']:5d} "
              f"{s['iterations']:5d} {s['time']:8.2f} {s['cube']:14.3g} {s['envelope']:16.3g} {exact}")


if __name__ == "__main__":
    main()
