"""Benchmark of the collocation solver against a plain CasADi Opti transcription.

Run ``python benchmarks/bench_collocation.py`` (``--help`` for options). Prints one
table, every row measured in the same run:

* ``baseline-opti``: a direct Hermite-Simpson transcription of the two-link problem
  written here with ``casadi.Opti`` (IPOPT defaults apart from ``max_iter = 1000``, no
  warm start, explicit dynamics ``xdot = model.f(x, u, m)``, torque-speed envelope and
  accuracy cube at the nodes and the midpoints, the static equilibrium at the start (at rest,
  no acceleration, so the motors hold the loaded arm), rest at the end (``settle``), joint
  limits, objective ``max m``), at N = 100 and 200. The
  initial guess is the desired joint path (motors on it too) with zero torque and no payload;
  the time is that of ``opti.solve()`` (the NLP build is listed in the notes).
* ``dlcc``: :func:`dlcc.solve` on ``problems/two_link_elastic.toml`` at N = 100 and 200
  with ``refine=False`` (one NLP; the first call builds it, the second reuses the cached
  solver) and with the default verified solve (mesh refinement, the final interval count
  and the iterations summed over all NLPs are shown); Radau of degree 3 at N = 100; and
  ``problems/puma560.toml`` at N = 100.

Targets printed beside the figures: two-link N = 100 <= 0.3 s; N = 200 <= 1.5 s with
<= 60 iterations; elastic PUMA 560 N = 100 <= 5 s (all for the single cached NLP).
Timings are wall-clock times on whatever machine runs this, noisy on a shared one.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

import dlcc
from dlcc.model import build_model
from dlcc.problem import ProblemWarning
from dlcc.trajectory import build_path

ROOT = Path(__file__).resolve().parent.parent
TWO_LINK = ROOT / "problems" / "two_link_elastic.toml"
PUMA = ROOT / "problems" / "puma560.toml"
TARGETS = {  # (problem, N): (seconds, iterations or None)
    ("two-link-elastic", 100): (0.3, None),
    ("two-link-elastic", 200): (1.5, 60),
    ("puma560-elastic", 100): (5.0, None),
}
BASELINE_MAX_ITER = 1000


# ------------------------------------------------------------------ baseline
def baseline_opti(problem, nodes: int, max_iter: int = BASELINE_MAX_ITER) -> dict:
    """Maximum payload of ``problem`` by a textbook Hermite-Simpson Opti transcription.

    Variables: ``m``, the states and controls at the ``N + 1`` nodes and ``N`` midpoints.
    Returns a dict with ``payload`` (kg), ``iterations``, ``time_s`` (``opti.solve``),
    ``build_s``, ``status`` and ``success``.
    """
    tick = time.perf_counter()
    model = build_model(problem)
    path = build_path(problem, model)
    n, ne, nx = model.n, model.ne, model.nx
    T = float(problem.trajectory.duration)
    h = T / nodes
    t_nodes = np.linspace(0.0, T, nodes + 1)
    t_mid = t_nodes[:-1] + h / 2
    rp = float(problem.constraints.deflection)
    stall, speed = model.stall_torque, model.no_load_speed
    f = model.f

    opti = ca.Opti()
    m = opti.variable()
    X = opti.variable(nx, nodes + 1)
    U = opti.variable(n, nodes + 1)
    Xc = opti.variable(nx, nodes)
    Uc = opti.variable(n, nodes)
    opti.minimize(-m)
    opti.subject_to(m >= 0)

    F = f.map(nodes + 1)(X, U, m)
    Fc = f.map(nodes)(Xc, Uc, m)
    # Hermite-Simpson, separated form
    opti.subject_to(Xc == (X[:, :-1] + X[:, 1:]) / 2 + h / 8 * (F[:, :-1] - F[:, 1:]))
    opti.subject_to(X[:, 1:] == X[:, :-1] + h / 6 * (F[:, :-1] + 4 * Fc + F[:, 1:]))

    # torque-speed envelope |u / tau_s + w / w_0| <= 1 and the cube, at nodes and midpoints
    axes = [0, 1, 2]
    q_sym = ca.SX.sym("q", n)
    p_sym = model.tool_position(q_sym)
    axes = [a for a in axes if ca.depends_on(p_sym[a], q_sym)]
    for XX, UU, tt in ((X, U, t_nodes), (Xc, Uc, t_mid)):
        count = tt.size
        w = model.motor_speed.map(count)(XX)
        for j in range(n):
            line = UU[j, :] / stall[j] + w[j, :] / speed[j]
            opti.subject_to(opti.bounded(-1, line, 1))
        tool = model.tool_position.map(count)(XX[:n, :])
        desired = path.tool_desired(tt).T
        for a in axes:
            opti.subject_to(opti.bounded(-rp, tool[a, :] - desired[a : a + 1, :], rp))
        for i, joint in enumerate(problem.robot.joints):
            if joint.limits is not None:
                opti.subject_to(opti.bounded(joint.limits[0], XX[i, :], joint.limits[1]))

    # start: static equilibrium carrying m; end: at rest (settle)
    q0 = path.start_pose()
    g0 = model.gravity_torque(q0, m)
    e = [int(i) for i in model.elastic_index]
    opti.subject_to(X[:n, 0] == ca.DM(q0))
    if ne:
        opti.subject_to(X[n : n + ne, 0] == ca.DM(q0[e]) + g0[e] / ca.DM(model.stiffness))
    opti.subject_to(X[n + ne :, 0] == 0)
    # not accelerating either, so the motors hold the loaded arm (u = g); the elastic links'
    # accelerations then vanish by themselves (imposing them too would be redundant)
    held = [n + ne + int(j) for j in model.rigid_index] + [2 * n + ne + i for i in range(ne)]
    opti.subject_to(F[held, 0] == 0)
    if problem.constraints.settle:
        opti.subject_to(X[n + ne :, -1] == 0)
        opti.subject_to(F[n + ne :, -1] == 0)

    # initial guess: the desired path, motors on it, no torque, no payload
    for XX, tt in ((X, t_nodes), (Xc, t_mid)):
        q, q1 = path.evaluate(tt)[:2]
        guess = np.concatenate([q, q[:, e], q1, q1[:, e]], axis=1).T
        opti.set_initial(XX, guess)
    opti.set_initial(m, 0.0)
    opti.solver("ipopt", {"print_time": False}, {"max_iter": max_iter, "print_level": 0, "sb": "yes"})
    build = time.perf_counter() - tick

    tick = time.perf_counter()
    try:
        sol = opti.solve()
        payload = float(sol.value(m))
    except RuntimeError:
        payload = float(opti.debug.value(m))
    elapsed = time.perf_counter() - tick
    stats = opti.stats()
    return {
        "payload": payload,
        "iterations": int(stats.get("iter_count", 0)),
        "time_s": elapsed,
        "build_s": build,
        "status": str(stats.get("return_status")),
        "success": bool(stats.get("success", False)),
    }


# ---------------------------------------------------------------------- dlcc
def dlcc_row(problem, **options) -> dict:
    """One timed :func:`dlcc.solve` call (collocation)."""
    tick = time.perf_counter()
    result = dlcc.solve(problem, method="collocation", **options)
    elapsed = time.perf_counter() - tick
    refinements = result.extra["refinements"]
    return {
        "payload": result.extra["candidate_payload_kg"],
        "iterations": int(result.iterations),
        "time_s": elapsed,
        "nlp_s": sum(r["nlp_time_s"] for r in refinements),
        "status": result.status,
        "success": bool(result.success),
        "intervals": int(refinements[-1]["intervals"]),
        "nlps": len(refinements),
    }


# --------------------------------------------------------------------- table
HEADER = (
    f"{'problem':<18}{'N':>5}  {'scheme':<11}{'solver':<26}{'iter':>6}{'time, s':>10}"
    f"{'m*, kg':>11}  {'target':<18}{'':<6}notes"
)


def print_row(problem: str, nodes: int, scheme: str, solver: str, row: dict, target=None, note: str = "") -> None:
    goal, verdict = "", ""
    if target is not None:
        seconds, iterations = target
        goal = f"<= {seconds:g} s" + (f", {iterations} it" if iterations else "")
        ok = row["time_s"] <= seconds and (iterations is None or row["iterations"] <= iterations)
        verdict = "ok" if ok else "MISS"
    print(
        f"{problem:<18}{nodes:>5}  {scheme:<11}{solver:<26}{row['iterations']:>6}"
        f"{row['time_s']:>10.3f}{row['payload']:>11.5f}  {goal:<18}{verdict:<6}{note}"
    )


def dlcc_note(row: dict, verified: bool = False) -> str:
    text = f"{row['status']}"
    if verified:
        text += f", {row['nlps']} NLP(s), final {row['intervals']} intervals"
    return text + f", NLP {row['nlp_s']:.3f} s"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--skip-baseline", action="store_true", help="do not run the Opti baseline")
    parser.add_argument("--skip-puma", action="store_true", help="do not run the PUMA 560 rows")
    parser.add_argument(
        "--puma-verified", action="store_true", help="also run the verified (refined) PUMA 560 solve (slow)"
    )
    args = parser.parse_args(argv)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ProblemWarning)
        two_link = dlcc.load_problem(TWO_LINK)
        puma = dlcc.load_problem(PUMA)
    warnings.simplefilter("ignore", RuntimeWarning)
    warnings.simplefilter("ignore", ProblemWarning)
    warnings.filterwarnings("ignore", category=FutureWarning, module="casadi")

    print(
        f"Collocation benchmark, casadi {ca.__version__}; wall-clock times (noisy on a shared "
        f"machine); m* is the NLP's payload (verified only where the status says so)"
    )
    print(HEADER)
    print("-" * len(HEADER))
    name = two_link.name
    for nodes in (100, 200):
        if not args.skip_baseline:
            row = baseline_opti(two_link, nodes)
            print_row(
                name, nodes, "HS", "baseline-opti (cold)", row, None, f"{row['status']}, build {row['build_s']:.3f} s"
            )
        for label in ("dlcc refine=False, 1st", "dlcc refine=False, 2nd"):
            row = dlcc_row(two_link, nodes=nodes, refine=False, scheme="hermite-simpson")
            print_row(
                name, nodes, "HS", label, row, TARGETS.get((name, nodes)) if "2nd" in label else None, dlcc_note(row)
            )
        row = dlcc_row(two_link, nodes=nodes, scheme="hermite-simpson")
        print_row(name, nodes, "HS", "dlcc verified (refine)", row, None, dlcc_note(row, True))
    for label in ("dlcc refine=False, 1st", "dlcc refine=False, 2nd"):
        row = dlcc_row(two_link, nodes=100, refine=False, scheme="radau", degree=3)
        print_row(name, 100, "Radau-3", label, row, None, dlcc_note(row))
    if not args.skip_puma:
        for label in ("dlcc refine=False, 1st", "dlcc refine=False, 2nd"):
            row = dlcc_row(puma, nodes=100, refine=False, scheme="hermite-simpson")
            print_row(
                puma.name,
                100,
                "HS",
                label,
                row,
                TARGETS.get((puma.name, 100)) if "2nd" in label else None,
                dlcc_note(row),
            )
        if args.puma_verified:
            row = dlcc_row(puma, nodes=100, scheme="hermite-simpson")
            print_row(puma.name, 100, "HS", "dlcc verified (refine)", row, None, dlcc_note(row, True))


if __name__ == "__main__":
    main()
