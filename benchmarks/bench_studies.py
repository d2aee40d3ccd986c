"""Design studies: wall time of fastest, size_motors and robust capacity per method.

For each problem the payload is a fixed fraction of the problem's own pointwise
capacity (so the answer is near the problem's duration and motors); the robust
rows use two scenarios with every elastic joint's stiffness at 80 % and 120 %.
Each study runs once from a fresh process state of its own caches (models and
NLPs built inside the timed call, except what an earlier row of the same problem
already built), so the times include building.

Usage::

    python benchmarks/bench_studies.py [--problems two_link_elastic puma560]
                                       [--methods pointwise collocation] [--fraction 0.7]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import dlcc
from dlcc.studies import fastest, size_motors

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def stiffness_scenarios(problem) -> list:
    """Two scenarios: every elastic joint's stiffness at 80 % and at 120 %."""
    keys = [
        f"robot.joints[{i}].drive.stiffness"
        for i, joint in enumerate(problem.robot.joints)
        if joint.drive.stiffness is not None
    ]
    return [
        {"name": f"k x {factor:g}", **{key: factor * problem.get_value(key) for key in keys}} for factor in (0.8, 1.2)
    ]


def row(problem_name, study, method, call) -> dict:
    start = time.perf_counter()
    try:
        result = call()
        seconds = time.perf_counter() - start
    except dlcc.ProblemError as exc:
        return {
            "problem": problem_name,
            "study": study,
            "method": method,
            "seconds": float("nan"),
            "answer": "-",
            "evaluations": 0,
            "status": f"error: {exc}",
        }
    if study == "fastest":
        answer = f"T = {result.duration:.5g} s" if result.success else "-"
    elif study == "size_motors":
        answer = f"s = {result.scale:.5g}" if result.success else "-"
    else:
        answer = f"m* = {result.payload:.5g} kg" if result.success else "-"
    evaluations = len(result.get("evaluations") or []) if study != "robust" else len(problem_scenarios(result))
    return {
        "problem": problem_name,
        "study": study,
        "method": method,
        "seconds": seconds,
        "answer": answer,
        "evaluations": evaluations,
        "status": str(result.status),
    }


def problem_scenarios(result) -> list:
    return (result.get("extra") or {}).get("scenarios") or []


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problems", nargs="+", default=["two_link_elastic", "puma560"])
    parser.add_argument("--methods", nargs="+", default=["pointwise", "collocation"])
    parser.add_argument(
        "--fraction", type=float, default=0.7, help="payload as a fraction of the problem's pointwise capacity"
    )
    args = parser.parse_args(argv)

    rows = []
    for name in args.problems:
        problem = dlcc.load_problem(PROBLEMS / f"{name}.toml")
        reference = dlcc.solve(problem, method="pointwise")
        payload = args.fraction * reference.payload
        print(
            f"{problem.name}: payload {payload:.4g} kg ({args.fraction:g} x the pointwise "
            f"{reference.payload:.4g} kg at T = {problem.trajectory.duration:g} s), "
            f"R_p = {problem.constraints.deflection:g} m",
            flush=True,
        )
        robust = problem.with_values({"scenarios": stiffness_scenarios(problem)})
        for method in args.methods:
            for study, call in (
                ("fastest", lambda: fastest(problem, payload, method=method)),
                ("size_motors", lambda: size_motors(problem, payload, method=method)),
                ("robust", lambda: dlcc.solve(robust, method=method)),
            ):
                rows.append(row(problem.name, study, method, call))
                r = rows[-1]
                print(
                    f"  {r['study']:12s} {r['method']:12s} {r['seconds']:9.2f} s  {r['answer']:20s} "
                    f"{r['evaluations']:3d}  {r['status']}",
                    flush=True,
                )

    print()
    print(
        "Design studies, wall-clock times (noisy on a shared machine); evaluations: solves of "
        "the search (robust: scenarios)"
    )
    header = f"{'problem':18s} {'study':12s} {'method':12s} {'time, s':>9s}  {'answer':20s} {'evals':>5s}  status"
    print(header)
    print("-" * len(header))
    for r in rows:
        print(
            f"{r['problem']:18s} {r['study']:12s} {r['method']:12s} {r['seconds']:9.2f}  "
            f"{r['answer']:20s} {r['evaluations']:5d}  {r['status']}"
        )


if __name__ == "__main__":
    main()
