"""Load diagram throughput: points per second, pointwise and collocation; the utilization table.

The diagram is ``dlcc.load_diagram`` on ``problems/ur5_gripper.toml`` (a UR5 with a
0.9 kg gripper and a boxed part): the payload's centre of mass over an
``L_z x L_xy`` grid (default 3 x 3, L_z 0 .. 0.3 m, L_xy 0 .. 0.2 m), in this
process (one worker). Each grid point is a new problem, so every point builds
its CasADi model and path again; the pointwise method also runs its two
accuracy simulations of the elastic arm (R_p = 2 mm) per point, the collocation
method one NLP (warm-started from its neighbour) and its re-integration. The
last row times ``dlcc.utilization`` (exact tracking, 1001 samples) at the
problem's experimental mass.

Usage::

    python benchmarks/bench_load.py [--problem FILE] [--lz 3] [--lxy 3] [--methods pointwise collocation]

Times are wall clock and this process's CPU time (``time.process_time``) on whatever
machine runs it; on a shared machine the wall clock moves with its load, the CPU time
much less. The last column is the range of m* over the grid (kg), or the payload of the
utilization row.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import dlcc

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "ur5_gripper.toml"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problem", default=str(PROBLEM), help="problem file (TOML)")
    parser.add_argument("--lz", type=int, default=3, help="number of L_z values (0 .. 0.3 m)")
    parser.add_argument("--lxy", type=int, default=3, help="number of L_xy values (0 .. 0.2 m)")
    parser.add_argument(
        "--methods", nargs="+", default=["pointwise", "collocation"], choices=("pointwise", "collocation")
    )
    args = parser.parse_args(argv)

    problem = dlcc.load_problem(args.problem)
    lz, lxy = np.linspace(0.0, 0.3, args.lz), np.linspace(0.0, 0.2, args.lxy)
    points = lz.size * lxy.size
    print(
        f"{problem.name}: load diagram of {lz.size} x {lxy.size} = {points} points, "
        f"L_z {lz[0]:g} .. {lz[-1]:g} m, L_xy {lxy[0]:g} .. {lxy[-1]:g} m, one worker"
    )
    rows = []
    for method in args.methods:
        start, cpu = time.perf_counter(), time.process_time()
        diagram = dlcc.load_diagram(problem, lz=lz, lxy=lxy, method=method)
        seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
        solved = int(np.sum(diagram.success))
        finite = diagram.payload[diagram.success]
        span = f"{finite.min():.4g} .. {finite.max():.4g}" if finite.size else "-"
        rows.append((f"load diagram, {method}", f"{solved}/{points}", seconds, cpu, points, span))
        print(f"  done: {method}: {seconds:.1f} s", flush=True)
    start, cpu = time.perf_counter(), time.process_time()
    table = dlcc.utilization(problem, payload=problem.payload.experimental_mass)
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    rows.append(
        (
            f"utilization, {table.samples} samples",
            "fits" if table.fits else "overloaded",
            seconds,
            cpu,
            1,
            f"{problem.payload.experimental_mass:g}",
        )
    )

    print()
    print(
        f"{'what':<34}  {'solved':>10}  {'wall (s)':>8}  {'CPU (s)':>8}  {'points/s':>8}  {'per CPU s':>9}  {'kg':>15}"
    )
    for what, solved, seconds, cpu, count, span in rows:
        print(
            f"{what:<34}  {solved:>10}  {seconds:>8.2f}  {cpu:>8.2f}  {count / seconds:>8.3f}  "
            f"{count / cpu:>9.3f}  {span:>15}"
        )


if __name__ == "__main__":
    main()
