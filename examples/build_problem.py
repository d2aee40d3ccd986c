"""Build the two-link problem in Python, solve it, change it, sweep it, study it, save it.

The companion of docs/python.md: the reference problem of ``problems/two_link_elastic.toml``
(two 1 m, 1 kg rods on elastic joints, lifted in 1 s from hanging down to upper arm
horizontal, forearm up; R_p = 1 cm), written from numbers instead of read from the file.
Every step prints one line; the last one saves the problem as TOML and reads it back.

Run::

    python examples/build_problem.py               # about half a minute
    python examples/build_problem.py --quick       # fewer intervals and sweep points
    python examples/build_problem.py --out folder  # also write two_link.toml there
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tempfile
import time
from pathlib import Path

import dlcc


def rod(mass: float, length: float) -> dlcc.Link:
    """A uniform slender rod along the DH x axis, its centre of mass half a length behind
    frame i: I_yy = I_zz = m l^2 / 12 (kg m^2) about the centre of mass."""
    moment = round(mass * length**2 / 12.0, 4)
    return dlcc.Link(mass=mass, com=(-length / 2.0, 0.0, 0.0), inertia=(0.0, moment, moment, 0.0, 0.0, 0.0))


def two_link() -> dlcc.Problem:
    """The two-link elastic arm of problems/two_link_elastic.toml, from numbers."""
    limits = (-3.1416, 3.1416)  # rad
    shoulder = dlcc.Joint(
        type="revolute",
        a=1.0,
        limits=limits,
        link=rod(1.0, 1.0),
        drive=dlcc.Drive(
            stiffness=2000.0,
            rotor_inertia=0.05,  # N m/rad, kg m^2
            stall_torque=60.0,
            no_load_speed=8.0,
        ),
    )  # N m, rad/s
    elbow = dlcc.Joint(
        type="revolute",
        a=1.0,
        limits=limits,
        link=rod(1.0, 1.0),
        drive=dlcc.Drive(stiffness=2000.0, rotor_inertia=0.05, stall_torque=30.0, no_load_speed=10.0),
    )
    return dlcc.Problem(
        name="two-link-elastic",
        gravity=(0.0, -9.81, 0.0),  # m/s^2, base frame
        robot=dlcc.Robot(joints=(shoulder, elbow)),
        payload=dlcc.Payload(tool=(0.0, 0.0, 0.0), experimental_mass=1.0),  # m, kg
        trajectory=dlcc.Trajectory(
            duration=1.0,
            start=(-math.pi / 2, 0.0),  # s, rad
            goal=(0.0, math.pi / 2),
        ),
        constraints=dlcc.Constraints(deflection=0.01, settle=True),  # m
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer intervals and sweep points")
    parser.add_argument("--out", type=Path, help="folder for two_link.toml (default: a temporary one)")
    args = parser.parse_args(argv)
    one_nlp = {"scheme": "flat", "nodes": 20 if args.quick else 40, "refine": False}

    problem = two_link()
    started = time.perf_counter()
    exact = dlcc.solve(problem, method="pointwise", nodes=200)
    print(f"1 pointwise payload                    {exact.payload:.6f} kg  ({exact.status})")
    result = dlcc.solve(problem, **one_nlp)
    print(f"2 collocation payload (one flat NLP)   {result.payload:.6f} kg  ({result.status})")

    # a change is a new, validated problem: by its sections or by a key path
    stronger = problem.replace(
        robot=dataclasses.replace(
            problem.robot,
            joints=(
                problem.robot.joints[0],
                dataclasses.replace(
                    problem.robot.joints[1], drive=dataclasses.replace(problem.robot.joints[1].drive, stall_torque=36.0)
                ),
            ),
        )
    )
    same = problem.with_values({"robot.joints[1].drive.stall_torque": 36.0})
    assert stronger == same
    print(f"3 elbow stall torque 30 -> 36 N m      {dlcc.solve(stronger, **one_nlp).payload:.6f} kg")

    deflections = [0.005, 0.02] if args.quick else [0.005, 0.01, 0.02]
    rows = dlcc.sweep(problem, {"constraints.deflection": deflections}, **one_nlp)
    sweep = ", ".join(f"{row['constraints.deflection']:g} m: {row['payload_kg']:.4f} kg" for row in rows)
    print(f"4 sweep over R_p                       {sweep}")

    study = dlcc.fastest(problem, payload=0.3, method="pointwise", nodes=200)
    print(f"5 fastest motion carrying 0.3 kg       T = {study.duration:.4f} s ({study.status})")

    folder = args.out or Path(tempfile.mkdtemp())
    folder.mkdir(parents=True, exist_ok=True)
    path = dlcc.save_problem(problem, folder / "two_link.toml")
    again = dlcc.load_problem(path)
    print(f"6 saved as {path.name}, read back equal  {again == problem}")
    print(f"total {time.perf_counter() - started:.1f} s")
    return 0 if again == problem and result.success else 1


if __name__ == "__main__":
    raise SystemExit(main())
