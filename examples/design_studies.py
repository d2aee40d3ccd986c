"""Design studies on the two-link arm: the fastest motion, the smallest motors, robust capacity.

DLCC answers "how much can the arm carry along this motion". An engineer sizing a cell
asks the inverse questions too, and this script answers them for the elastic two-link
arm of ``problems/two_link_elastic.toml`` (two 1 m, 1 kg rods lifted in 1 s from hanging
down to upper arm horizontal, forearm up; 60 and 30 N m motors; R_p = 1 cm):

1. The capacity of the motion as given (pointwise and collocation), the reference.
2. **Fastest motion**: the shortest duration T that still carries a payload of 70 % of
   the collocation capacity -- exactly with the pointwise algorithm (its envelope rows
   are polynomials in 1 / T, so the set of durations that carry the payload comes from
   their roots), and by a bracketed search on verified collocation solves.
3. **Smallest motors**: the smallest common factor on both motors' stall torques and
   no-load speeds that carries 1.5 times the capacity (s > 1: the motors must grow).
4. **Robust capacity**: the payload ONE motor command carries when the joint stiffness
   is only known to +-20 % (two ``[[scenarios]]``), against each scenario's own payload,
   and the pointwise minimum over the scenarios.

Every answer is a verified solve; the last column of the table says how it was checked.

Run::

    python examples/design_studies.py              # the table (about 2 minutes)
    python examples/design_studies.py --out figs   # also write the PNG figures into figs/
    python examples/design_studies.py --quick      # rigid joints, 40 intervals (smoke test)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import dlcc
from dlcc import plots

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "two_link_elastic.toml"
MOTORS = [
    "robot.joints[0].drive.stall_torque",
    "robot.joints[0].drive.no_load_speed",
    "robot.joints[1].drive.stall_torque",
    "robot.joints[1].drive.no_load_speed",
]
FIGURES = ("fastest_front.png", "motor_sizing.png", "robust_scenarios.png")


def the_problem(quick: bool):
    """The two-link problem; ``--quick`` makes the joints rigid and the mesh coarse (fast)."""
    problem = dlcc.load_problem(PROBLEM)
    if quick:
        problem = problem.with_values(
            {"robot.joints[0].drive.stiffness": None, "robot.joints[1].drive.stiffness": None, "solver.nodes": 40}
        )
    return problem


def stiffness_scenarios(problem, spread: float = 0.2) -> list:
    """Two scenarios, every elastic joint at (1 - spread) and (1 + spread) times its stiffness.

    A rigid arm has no stiffness to vary; its scenarios vary the stall torques instead.
    """
    keys = [
        f"robot.joints[{i}].drive.stiffness"
        for i, j in enumerate(problem.robot.joints)
        if j.drive.stiffness is not None
    ] or MOTORS[::2]
    return [
        {"name": f"x {factor:g}", **{key: factor * problem.get_value(key) for key in keys}}
        for factor in (1 - spread, 1 + spread)
    ]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="directory for the PNG figures")
    parser.add_argument(
        "--quick", action="store_true", help="rigid joints and 40 intervals: seconds instead of minutes"
    )
    args = parser.parse_args(argv)
    start = time.perf_counter()
    problem = the_problem(args.quick)
    rows = []

    def row(quantity, value, unit, check):
        rows.append((quantity, value, unit, check))

    # 1. the reference capacity of the motion as given
    pointwise = dlcc.solve(problem, method="pointwise")
    reference = dlcc.solve(problem)
    row("capacity, pointwise", pointwise.payload, "kg", pointwise.status)
    row("capacity, collocation", reference.payload, "kg", reference.status)

    # 2. the fastest motion that carries 70 % of it
    payload = 0.7 * reference.payload
    exact = dlcc.fastest(problem, payload, method="pointwise")
    searched = dlcc.fastest(problem, payload, initial_guess=reference)
    row("fastest payload asked", payload, "kg", "0.7 x collocation capacity")
    row(
        "fastest T, pointwise (exact)",
        exact.duration,
        "s",
        f"m*(T) = {exact.capacity:.4g} kg, {len(exact.extra['windows'])} window(s)",
    )
    row(
        "fastest T, collocation",
        searched.duration,
        "s",
        f"m*(T) = {searched.capacity:.4g} kg after {len(searched.evaluations)} verified solves",
    )
    check = dlcc.solve(dlcc.studies.retimed(problem, searched.duration * 0.995))
    row("collocation m* at 0.995 T", check.payload, "kg", "below the payload asked: T is the shortest")

    # 3. the smallest motors for 1.5 times the capacity
    heavier = 1.5 * reference.payload
    sized = dlcc.size_motors(problem, heavier, scale=MOTORS, initial_guess=reference)
    sized_exact = dlcc.size_motors(problem, heavier, scale=MOTORS, method="pointwise")
    row("sizing payload asked", heavier, "kg", "1.5 x collocation capacity")
    row(
        "motor factor s, collocation",
        sized.scale,
        "-",
        f"binding {sized.binding.get('kind')} at t = {sized.binding.get('time_s') or 0:.3g} s",
    )
    row("motor factor s, pointwise (exact)", sized_exact.scale, "-", sized_exact.status)

    # 4. robust capacity: one command for +-20 % stiffness
    tables = stiffness_scenarios(problem)
    robust_problem = problem.with_values({"scenarios": tables})
    robust = dlcc.solve(robust_problem)
    alone = [dlcc.solve(variant) for variant in robust_problem.scenario_problems()]
    minimum = dlcc.solve(robust_problem, method="pointwise")
    for table, result in zip(tables, alone):
        row(f"scenario {table['name']}, alone", result.payload, "kg", result.status)
    row(
        "robust, one command",
        robust.payload,
        "kg",
        f"<= min alone {min(r.payload for r in alone):.4g} kg; "
        f"worst re-integrated cube excess {robust.verification['max_cube_violation_m']:.2g} m",
    )
    row("robust, pointwise minimum", minimum.payload, "kg", "minimum of the scenarios' own")

    width = max(len(r[0]) for r in rows)
    print(f"Design studies on {problem.name}{' (quick: rigid joints, 40 intervals)' if args.quick else ''}")
    print(f"{'quantity':<{width}}  {'value':>12}  {'unit':<4}  check")
    print("-" * (width + 60))
    for quantity, value, unit, check in rows:
        print(f"{quantity:<{width}}  {value:12.6g}  {unit:<4}  {check}")

    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        plots.plot_study(searched, problem, args.out / FIGURES[0])
        plots.plot_study(sized, problem, args.out / FIGURES[1])
        plots.plot_scenarios(robust, robust_problem, args.out / FIGURES[2])
        print(f"figures: {', '.join(str(args.out / name) for name in FIGURES)}")
    print(f"total run time {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
