"""Benchmark of the pointwise load-coefficient algorithm on the PUMA 560.

Run ``python benchmarks/bench_pointwise.py`` (``--help`` for options). Uses
``problems/puma560.toml`` (elastic joints 1-3, rigid wrist). Target: the
actuator part (sampling the path, motor torques and speeds with no load and
with m_e through ``Function.map``, closed-form load coefficients) takes
<= 50 ms for 1000 samples once the model is built. The accuracy coefficient
(two adaptive simulations of the elastic arm, no load and m_e) and the
verification simulation at the found load are timed separately.

Each actuator time is the best of ``--repeats`` runs; the simulations run once.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

from dlcc.model import build_model
from dlcc.problem import ProblemWarning, load_problem
from dlcc.solvers.pointwise import actuator_coefficients, motor_motion, solve_pointwise
from dlcc.trajectory import build_path
from timing import best_time

TARGET_ACTUATOR_S = 0.050
PROBLEM = Path(__file__).resolve().parent.parent / "problems" / "puma560.toml"


def actuator_part(model, path, t, m_e: float, inverse_model: str):
    """Path samples, motor motion for (0, m_e) and the coefficients c_a (K,)."""
    samples = path.evaluate(t)
    motion = motor_motion(model, samples, (0.0, m_e), inverse_model)
    return actuator_coefficients(model, motion["u"][0], motion["u"][1], motion["w"][0], motion["w"][1])[0]


def row(label: str, seconds: float, target: float | None = None, note: str = "") -> None:
    verdict = "" if target is None else ("ok" if seconds <= target else "SLOW")
    goal = "" if target is None else f"{target * 1e3:.0f}"
    print(f"{label:<44}{seconds * 1e3:>12.2f}{goal:>9}{verdict:>6}  {note}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--nodes", type=int, default=1000, help="samples along the path")
    parser.add_argument("--repeats", type=int, default=7, help="repeats of the actuator part")
    parser.add_argument("--skip-accuracy", action="store_true", help="do not run the accuracy simulations")
    args = parser.parse_args(argv)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ProblemWarning)
        problem = load_problem(PROBLEM).with_values({"solver.method": "pointwise", "solver.nodes": args.nodes})
        no_accuracy = problem.with_values({"constraints.deflection": 0.0})
    m_e = problem.payload.experimental_mass

    tick = time.perf_counter()
    model = build_model(problem)
    build = time.perf_counter() - tick
    tick = time.perf_counter()
    path = build_path(problem, model)
    path_build = time.perf_counter() - tick
    t = np.linspace(0.0, path.duration, args.nodes)
    for inverse_model in ("rigid", "elastic"):
        actuator_part(model, path, t, m_e, inverse_model)

    print(
        f"Pointwise algorithm, {problem.name}: n = {model.n} ({model.ne} elastic), "
        f"K = {args.nodes} samples, m_e = {m_e} kg"
    )
    print(f"{'step':<44}{'time, ms':>12}{'target':>9}{'':>6}")
    print("-" * 72)
    row("build_model (cold)", build)
    row("build_path", path_build)
    row("path.evaluate(t)", best_time(lambda: path.evaluate(t), args.repeats))
    for inverse_model in ("rigid", "elastic"):
        seconds = best_time(lambda: actuator_part(model, path, t, m_e, inverse_model), args.repeats)
        row(f"actuator part, {inverse_model} inverse", seconds, TARGET_ACTUATOR_S if inverse_model == "rigid" else None)
    samples = path.evaluate(t)
    row(
        "  of which motor_motion, rigid (2K points)",
        best_time(lambda: motor_motion(model, samples, (0.0, m_e), "rigid"), args.repeats),
    )
    row(
        "  of which motor_motion, elastic (2K points)",
        best_time(lambda: motor_motion(model, samples, (0.0, m_e), "elastic"), args.repeats),
    )
    motion = motor_motion(model, samples, (0.0, m_e), "rigid")
    row(
        "  of which actuator_coefficients",
        best_time(
            lambda: actuator_coefficients(model, motion["u"][0], motion["u"][1], motion["w"][0], motion["w"][1]),
            args.repeats,
        ),
    )
    row("path.tool_desired(t)", best_time(lambda: path.tool_desired(t), args.repeats))

    result = solve_pointwise(no_accuracy)
    seconds = best_time(lambda: solve_pointwise(no_accuracy), args.repeats)
    row(
        "solve_pointwise, R_p = 0 (no simulation)",
        seconds,
        None,
        f"payload {result.payload:.4f} kg, {result.binding['kind']} joints[{result.binding['joint']}]",
    )
    row("  its extra['actuator_time_s']", result.extra["actuator_time_s"], TARGET_ACTUATOR_S)

    if not args.skip_accuracy:
        result = solve_pointwise(problem)
        r_p = problem.constraints.deflection
        row(
            "accuracy coefficient: 2 simulations",
            result.extra["accuracy_time_s"],
            None,
            f"R_p {r_p} m, min c_p {np.min(result.coefficients['accuracy']):.4g}",
        )
        row("verification simulation at m_load", result.extra["verification_time_s"])
        row(
            "solve_pointwise, total",
            result.solve_time_s,
            None,
            f"payload {result.payload:.4f} kg ({result.status}), binding {result.binding['kind']}",
        )


if __name__ == "__main__":
    main()
