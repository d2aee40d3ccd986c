"""Benchmark of the symbolic model: build time and cost per point of ``f`` and
of the rigid inverse dynamics over many points with ``Function.map``.

Run ``python benchmarks/bench_model.py`` (``--help`` for options). Targets:
building the PUMA 560 ``Model`` takes <= 1 s; ``f`` and the rigid inverse
dynamics cost <= 0.5 us per point on a planar 3R when evaluated over 10^4
points at once. Levers compared:

``map``          ``fn.map(K)`` of the SX function (CasADi virtual machine, serial)
``map-thread2``  ``fn.map(K, "thread", 2)``
``expand``       ``fn.map(K).expand()`` (one flat SX graph of all K copies)
``jit``          ``Function(..., {"jit": True, "compiler": "shell", -O3})`` then ``map(K)``
``jit-thread2``  the JIT function mapped with ``"thread", 2``
``codegen``      ``fn.generate`` + ``gcc -O3 -shared`` + ``casadi.external``, then ``map(K)``

Each time is the best of ``--repeats`` calls with inputs already converted to
``DM`` (the pure evaluation cost); the ``numpy-in`` column repeats the plain
``map`` with numpy inputs (conversion included). Numeric Pinocchio ``rnea``
called from Python in a loop is listed for reference.
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from dlcc.model import model_from_robot
from dlcc.problem import Drive, Joint, Link, Payload, Robot
from timing import best_time

TARGET_BUILD_S = 1.0
TARGET_POINT_US = 0.5


# ---------------------------------------------------------------------- robots
def planar3(elastic: bool) -> Robot:
    """Planar 3R of uniform 1 m, 1 kg rods (the second seed's swing arm)."""
    joints = []
    for _ in range(3):
        drive = Drive(stiffness=500.0 if elastic else None, rotor_inertia=0.05)
        joints.append(
            Joint(
                type="revolute",
                a=1.0,
                link=Link(1.0, (-0.5, 0.0, 0.0), (0.0, 1 / 12, 1 / 12, 0.0, 0.0, 0.0)),
                drive=drive,
            )
        )
    return Robot(joints=tuple(joints))


def puma560(elastic: bool) -> Robot:
    """PUMA 560, standard DH with Armstrong/Corke inertial parameters."""
    a = (0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0)
    d = (0.0, 0.0, 0.15005, 0.4318, 0.0, 0.0)
    alpha = (math.pi / 2, 0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, 0.0)
    mass = (0.0, 17.4, 4.8, 0.82, 0.34, 0.09)
    com = (
        (0.0, 0.0, 0.0),
        (-0.3638, 0.006, 0.2275),
        (-0.0203, -0.0141, 0.070),
        (0.0, 0.019, 0.0),
        (0.0, 0.0, 0.0),
        (0.0, 0.0, 0.032),
    )
    inertia = (
        (0.0, 0.35, 0.0),
        (0.13, 0.524, 0.539),
        (0.066, 0.086, 0.0125),
        (1.8e-3, 1.3e-3, 1.8e-3),
        (0.3e-3, 0.4e-3, 0.3e-3),
        (0.15e-3, 0.15e-3, 0.04e-3),
    )
    jm = (200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6)
    gear = (-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686)
    stiffness = (3e4, 3e4, 2e4, 2e3, 2e3, 1e3)
    joints = []
    for i in range(6):
        drive = Drive(stiffness=stiffness[i] if elastic else None, rotor_inertia=jm[i] * gear[i] ** 2)
        link = Link(mass[i], com[i], (*inertia[i], 0.0, 0.0, 0.0))
        joints.append(Joint(type="revolute", a=a[i], alpha=alpha[i], d=d[i], link=link, drive=drive))
    return Robot(joints=tuple(joints))


ROBOTS = {"planar3": planar3, "puma560": puma560}
GRAVITY = (0.0, 0.0, -9.81)
PAYLOAD = Payload(tool=(0.0, 0.0, 0.05), radius_of_gyration=0.03)


# ------------------------------------------------------------------- utilities
def rewrap(fn: ca.Function, name: str, options: dict | None = None) -> ca.Function:
    """The same SX graph under a new name, with extra Function options."""
    args = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    outs = fn(*args)
    outs = list(outs) if isinstance(outs, (list, tuple)) else [outs]
    return ca.Function(name, args, outs, options or {})


def jit_function(fn: ca.Function, name: str, directory: Path) -> ca.Function:
    """Re-wrap an SX function with CasADi's shell JIT (gcc -O3)."""
    return rewrap(
        fn,
        name,
        {
            "jit": True,
            "compiler": "shell",
            "jit_cleanup": True,
            "jit_options": {"flags": ["-O3"], "verbose": False, "directory": str(directory) + "/"},
        },
    )


def codegen_function(fn: ca.Function, name: str, directory: Path) -> ca.Function:
    """``CodeGenerator`` C file + ``gcc -O3 -shared -fPIC`` + ``casadi.external``."""
    renamed = rewrap(fn, name)
    generator = ca.CodeGenerator(name + ".c", {"with_header": False})
    generator.add(renamed)
    generator.generate(str(directory) + "/")
    source = directory / f"{name}.c"
    library = directory / f"{name}.so"
    subprocess.run(
        ["gcc", "-O3", "-march=native", "-shared", "-fPIC", str(source), "-o", str(library), "-lm"], check=True
    )
    return ca.external(name, str(library))


def inputs(fn: ca.Function, count: int, rng) -> list:
    """Random inputs, one column per point (DM); the payload mass is kept >= 0 kg."""
    values = [rng.normal(size=(fn.size1_in(i), count)) for i in range(fn.n_in())]
    return [ca.DM(np.abs(v) if fn.name_in(i) == "m" else v) for i, v in enumerate(values)]


def levers(fn: ca.Function, name: str, count: int, workdir: Path, use_jit: bool, use_expand: bool):
    """(name, mapped function, preparation time s) for each lever."""
    out = []
    start = time.perf_counter()
    out.append(("map", fn.map(count), time.perf_counter() - start))
    start = time.perf_counter()
    out.append(("map-thread2", fn.map(count, "thread", 2), time.perf_counter() - start))
    if use_expand:
        start = time.perf_counter()
        out.append(("expand", fn.map(count).expand(), time.perf_counter() - start))
    if use_jit and shutil.which("gcc"):
        start = time.perf_counter()
        jitted = jit_function(fn, name + "_jit", workdir)
        prep = time.perf_counter() - start
        out.append(("jit", jitted.map(count), prep))
        out.append(("jit-thread2", jitted.map(count, "thread", 2), prep))
        start = time.perf_counter()
        compiled = codegen_function(fn, name + "_cg", workdir)
        out.append(("codegen", compiled.map(count), time.perf_counter() - start))
    return out


# ------------------------------------------------------------------------ main
def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, default=10_000, help="points per map call (K)")
    parser.add_argument("--repeats", type=int, default=7, help="repeats (best is kept)")
    parser.add_argument("--no-jit", action="store_true", help="skip JIT and codegen")
    parser.add_argument("--no-expand", action="store_true", help="skip map(K).expand()")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    count = args.points

    print("Build time (best of %d), s" % args.repeats)
    print(f"{'robot':<18}{'Model()':>10}{'+ f':>10}{'f instr.':>10}{'target':>9}")
    models = {}
    for name, factory in ROBOTS.items():
        for elastic in (False, True):
            robot = factory(elastic)
            label = f"{name}-{'elastic' if elastic else 'rigid'}"
            build = best_time(lambda: model_from_robot(robot, GRAVITY, PAYLOAD), args.repeats)

            def build_f():
                model = model_from_robot(robot, GRAVITY, PAYLOAD)
                return model.f

            with_f = best_time(build_f, args.repeats)
            model = model_from_robot(robot, GRAVITY, PAYLOAD)
            models[label] = model
            ok = "ok" if with_f <= TARGET_BUILD_S else "MISS"
            print(f"{label:<18}{build:>10.4f}{with_f:>10.4f}{model.f.n_instructions():>10d}{ok:>9}")

    print()
    print(
        f"Cost per point over K = {count} points (best of {args.repeats}), us/point; "
        f"target <= {TARGET_POINT_US} us (planar3)"
    )
    header = f"{'robot':<18}{'function':<15}{'lever':<13}{'us/point':>10}{'prep s':>9}{'target':>8}"
    print(header)
    print("-" * len(header))
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        for label, model in models.items():
            functions = [("f", model.f)]
            if label.endswith("rigid"):
                functions.append(("rigid_inverse", model.rigid_inverse))
            for fname, fn in functions:
                data = inputs(fn, count, rng)
                numpy_data = [np.asarray(d) for d in data]
                reference = None
                for lever, mapped, prep in levers(
                    fn,
                    f"{label.replace('-', '_')}_{fname}",
                    count,
                    workdir,
                    not args.no_jit,
                    not args.no_expand and label.startswith("planar"),
                ):
                    result = mapped(*data)
                    result = result[0] if isinstance(result, (list, tuple)) else result
                    if reference is None:
                        reference = np.asarray(result)
                    else:
                        err = np.max(np.abs(np.asarray(result) - reference))
                        assert err <= 1e-9 * max(1.0, np.max(np.abs(reference))), (lever, err)
                    per_point = best_time(lambda: mapped(*data), args.repeats) / count * 1e6
                    ok = "ok" if per_point <= TARGET_POINT_US else "-"
                    print(f"{label:<18}{fname:<15}{lever:<13}{per_point:>10.3f}{prep:>9.3f}{ok:>8}")
                    if lever == "map":
                        plain = fn.map(count)
                        numpy_cost = best_time(lambda: plain(*numpy_data), args.repeats) / count * 1e6
                        print(
                            f"{label:<18}{fname:<15}{'numpy-in':<13}{numpy_cost:>10.3f}"
                            f"{0.0:>9.3f}{'ok' if numpy_cost <= TARGET_POINT_US else '-':>8}"
                        )

    try:
        import pinocchio as pin
    except ImportError:  # pragma: no cover - optional reference
        print("\n(pinocchio not installed: no reference timing)")
        return
    print()
    print("Reference: numeric Pinocchio rnea called from Python in a loop")
    print(f"{'robot':<18}{'us/point':>10}")
    for name, factory in ROBOTS.items():
        pm = _pinocchio(factory(False), pin)
        pd = pm.createData()
        q, qd, qdd = (rng.normal(size=(count, pm.nq)) for _ in range(3))
        rnea = pin.rnea

        def loop():
            for k in range(count):
                rnea(pm, pd, q[k], qd[k], qdd[k])

        print(f"{name:<18}{best_time(loop, max(2, args.repeats // 2)) / count * 1e6:>10.3f}")


def _pinocchio(robot: Robot, pin):
    """Minimal numeric Pinocchio model of a DH robot (revolute joints, no base)."""
    model = pin.Model()
    model.gravity = pin.Motion(np.array(GRAVITY), np.zeros(3))
    placement = pin.SE3.Identity()
    parent = 0
    for i, joint in enumerate(robot.joints):
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"j{i}")
        ca_, sa = math.cos(joint.alpha), math.sin(joint.alpha)
        rot = np.array([[1.0, 0.0, 0.0], [0.0, ca_, -sa], [0.0, sa, ca_]])
        constant = pin.SE3(rot, np.array([joint.a, 0.0, joint.d]))
        ixx, iyy, izz, ixy, ixz, iyz = joint.link.inertia
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        model.appendBodyToJoint(jid, pin.Inertia(joint.link.mass, np.array(joint.link.com), inertia), constant)
        placement, parent = constant, jid
    return model


if __name__ == "__main__":
    main()
