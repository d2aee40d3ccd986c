"""Drives from data sheets (DESIGN section 12): the shipped problem and the catalogue sizing study.

Rows: problems/ur5_datasheets.toml solved pointwise and by collocation (its default
scheme, Hermite-Simpson), with and without the drive ratings (the same drives, the
ratings and the cycle removed: what the ratings cost in payload and in time); then
``size_motors`` with problems/catalogues/servo_and_strain_wave.toml (the UR5's three major
axes from 4 motors x 5 gears) for a payload, pointwise and by collocation. Each row
runs once, in this order, in one process: a row builds what an earlier row did not
(models, NLPs, compiled functions), so the times include building. Wall and CPU time, s.

Usage::

    python benchmarks/bench_drives.py [--payload 12] [--methods pointwise collocation]
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import dlcc

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "ur5_datasheets.toml"
CATALOGUE = ROOT / "problems" / "catalogues" / "servo_and_strain_wave.toml"


def without_ratings(problem):
    """The problem with every rating and the cycle removed (the same joint-side drives)."""
    data = problem.to_dict()
    for table in data["robot"]["drives"].values():
        table["motor"].pop("rated_torque", None)
        for key in ("rated_torque", "peak_torque", "max_input_speed"):
            table.get("gear", {}).pop(key, None)
    data["trajectory"].pop("cycle_time", None)
    return dlcc.problem_from_dict(data, source=problem.source)


def timed(call):
    wall, cpu = time.perf_counter(), time.process_time()
    result = call()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--payload", type=float, default=12.0, help="kg, for the catalogue sizing")
    parser.add_argument("--methods", nargs="+", default=["pointwise", "collocation"])
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore", dlcc.ProblemWarning)
    problem = dlcc.load_problem(PROBLEM)
    plain = without_ratings(problem)
    rows = []
    for method in args.methods:
        for label, variant in (("ratings", problem), ("no ratings", plain)):
            result, wall, cpu = timed(lambda: dlcc.solve(variant, method=method))
            binding = result.binding
            what = (
                f"{binding['kind']} of joints[{binding['joint']}]"
                if binding.get("joint") is not None
                else str(binding.get("kind"))
            )
            rows.append(
                (
                    f"solve, {label}",
                    method,
                    f"m* = {result.payload:.5g} kg" if result.success else "-",
                    what,
                    result.get("nodes"),
                    wall,
                    cpu,
                    result.status,
                )
            )
    for method in args.methods:
        result, wall, cpu = timed(lambda: dlcc.size_motors(problem, args.payload, method=method, catalogue=CATALOGUE))
        choice = ", ".join(f"{c['motor']}+{c['gear'].removeprefix('strain-wave-')}" for c in result.get("choice") or [])
        answer = f"{result.catalogue_mass_kg:.4g} kg of drives" if result.success else "-"
        rows.append(
            (
                f"catalogue, {args.payload:g} kg",
                method,
                answer,
                choice or "-",
                len(result.get("evaluations") or []),
                wall,
                cpu,
                result.status,
            )
        )
    print(
        f"{problem.name}: {problem.trajectory.duration:g} s lift, cycle {problem.trajectory.cycle:g} s, "
        f"R_p = {problem.constraints.deflection:g} m"
    )
    header = ("row", "method", "answer", "binding / choice", "nodes / pairs", "wall s", "cpu s", "status")
    table = [header] + [(r[0], r[1], r[2], r[3], str(r[4]), f"{r[5]:.2f}", f"{r[6]:.2f}", r[7]) for r in rows]
    widths = [max(len(line[k]) for line in table) for k in range(len(header))]
    for line in table:
        print("  ".join(text.ljust(w) for text, w in zip(line, widths)).rstrip())


if __name__ == "__main__":
    main()
