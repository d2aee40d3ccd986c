"""Sweep throughput: points per second, 1 vs 2 workers, warm start on vs off.

The sweep is the R_p study of ``problems/two_link_elastic.toml``:
``constraints.deflection`` from 0.005 to 0.02 m in 16 points, solved with the
collocation method. Each configuration is a fresh :func:`dlcc.sweep.sweep`
call, so the time includes starting the worker processes and building the
CasADi model in each of them. Speed-ups are relative to 1 worker without
warm start.

Usage::

    python benchmarks/bench_sweep.py [--method collocation|pointwise] [--nodes N]
                                     [--points 16] [--problem FILE] [--scheme NAME]

``--scheme`` sets ``solver.scheme`` (default: the problem's, ``"auto"``: flat on the
two-link arm); ``--scheme hermite-simpson`` gives the Hermite-Simpson baseline.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from dlcc.problem import load_problem
from dlcc.sweep import sweep

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "two_link_elastic.toml"
KEY = "constraints.deflection"
CONFIGS = ((1, False), (1, True), (2, False), (2, True))


def run(problem, values, method: str, nodes: int | None, workers: int, warm_start: bool) -> dict:
    """Time one sweep.

    Returns
    -------
    dict
        ``seconds`` (wall clock, s), ``rows`` (the sweep rows).
    """
    start = time.perf_counter()
    rows = sweep(problem, {KEY: values}, method=method, nodes=nodes, workers=workers, warm_start=warm_start)
    return {"seconds": time.perf_counter() - start, "rows": rows}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problem", default=str(PROBLEM), help="problem file (TOML)")
    parser.add_argument("--method", default="collocation", choices=("collocation", "pointwise"))
    parser.add_argument(
        "--nodes", type=int, default=None, help="collocation intervals / pointwise samples (default: the problem's)"
    )
    parser.add_argument("--points", type=int, default=16, help="number of R_p values")
    parser.add_argument(
        "--scheme",
        default=None,
        choices=("auto", "flat", "hermite-simpson", "radau"),
        help="collocation scheme (default: the problem's)",
    )
    args = parser.parse_args(argv)

    problem = load_problem(args.problem)
    if args.scheme is not None:
        problem = problem.with_values({"solver.scheme": args.scheme})
    values = np.linspace(0.005, 0.02, args.points)
    nodes = args.nodes or problem.solver.nodes
    print(
        f"{problem.name}: {args.points}-point sweep of {KEY} = "
        f"{values[0]:g} .. {values[-1]:g} m, method {args.method}, nodes {nodes}, "
        f"scheme {problem.solver.scheme}"
    )

    runs = {}
    for workers, warm_start in CONFIGS:
        runs[workers, warm_start] = run(problem, values, args.method, nodes, workers, warm_start)
        seconds = runs[workers, warm_start]["seconds"]
        print(f"  done: {workers} worker(s), warm start {'on' if warm_start else 'off'}: {seconds:.1f} s", flush=True)

    baseline = runs[CONFIGS[0]]["seconds"]
    reference = [row["payload_kg"] for row in runs[CONFIGS[0]]["rows"]]
    print()
    print(
        f"{'workers':>7}  {'warm start':>10}  {'solved':>6}  {'time (s)':>8}  "
        f"{'points/s':>8}  {'speed-up':>8}  {'iterations':>10}  {'max |dm| (kg)':>13}"
    )
    for (workers, warm_start), result in runs.items():
        rows = result["rows"]
        solved = sum(row["success"] for row in rows)
        iterations = sum(row["iterations"] for row in rows) / len(rows)
        differences = [
            abs(row["payload_kg"] - ref)
            for row, ref in zip(rows, reference)
            if row["payload_kg"] is not None and ref is not None
        ]
        worst = max(differences) if differences else math.nan
        print(
            f"{workers:>7}  {'on' if warm_start else 'off':>10}  {solved:>3}/{len(rows):<2}  "
            f"{result['seconds']:>8.2f}  {len(rows) / result['seconds']:>8.3f}  "
            f"{baseline / result['seconds']:>7.2f}x  {iterations:>10.1f}  {worst:>13.3g}"
        )


if __name__ == "__main__":
    main()
