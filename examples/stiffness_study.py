"""Joint stiffness and the load an elastic-joint mobile manipulator can carry.

Korayem & Heidari (2009) simulate their petrol-tank manipulator (a trolley on a rail, a
column turning about the vertical, a pitching arm and a wrist; see docs/seeds.md) on the
oblique line of their eq. (3) with three sets of joint stiffnesses and a rigid arm
(their Figs. 9-13), and quote a dynamic load carrying capacity (DLCC) of 10 kg in
simulation and 15 kg in the experiment for an accuracy cube of R_p = 0.15 m. This script
repeats that study on the reconstructed arm of ``problems/korayem2009_mobile*.toml``:

1. joint responses and drive torques of each stiffness set and of the rigid arm, driven
   by the rigid-model torques plus the file's motor-side PD (what the pointwise
   algorithm simulates), carrying the 10 kg tank;
2. the DLCC of each set by the pointwise load-coefficient algorithm (the paper's) and by
   direct collocation (dlcc's main solver), in one table.

The arm's dimensions, masses and motors are plausible reconstructions, not the paper's
(none are printed), so the numbers are this arm's, not a reproduction of 10 / 15 kg;
docs/reproductions.md discusses them.

Run::

    python examples/stiffness_study.py              # print the tables (about 1 min)
    python examples/stiffness_study.py --out figs   # also write the PNG figures
    python examples/stiffness_study.py --quick      # first second of the path, N = 20,
                                                    # no mesh refinement (smoke test)
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicHermiteSpline

import dlcc
from dlcc.model import build_model
from dlcc.solvers.pointwise import actuator_coefficients, motor_motion, tracking_control
from dlcc.trajectory import build_path

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
SET_FILES = (
    ("K1", "korayem2009_mobile.toml"),  # (5e4, 8e4, 4e4) N m/rad, stiff
    ("K2", "korayem2009_mobile_k2.toml"),  # (5000, 8000, 4000), medium
    ("K4", "korayem2009_mobile_k4.toml"),
)  # (3500, 5000, 3000), soft
DRIVES = ("rail", "theta1", "theta2", "theta4")  # the paper's joint names
UNITS = ("m", "rad", "rad", "rad")
TANK = 10.0  # kg, the petrol tank
NODES = 200  # collocation intervals (full run)
QUICK_NODES = 20
QUICK_DURATION = 1.0  # s, the first second of eq. (3)

FIGURES = (
    "fig09_trolley.png",
    "fig10_theta1.png",
    "fig11_theta2.png",
    "fig12_theta4.png",
    "fig13_torques.png",
    "tool_deviation.png",
)


# ----------------------------------------------------------------------------- helpers
def stiffness_sets(quick=False):
    """The three stiffness sets and the rigid arm, as problems.

    Parameters
    ----------
    quick : bool
        Cut the path to its first ``QUICK_DURATION`` seconds.

    Returns
    -------
    dict of str to dlcc.Problem
        ``"K1"``, ``"K2"``, ``"K4"`` and ``"rigid"`` (the K1 file with every
        stiffness removed, which makes those joints rigid).
    """
    sets = {name: dlcc.load_problem(PROBLEMS / file) for name, file in SET_FILES}
    elastic = [i for i, joint in enumerate(sets["K1"].robot.joints) if joint.drive.stiffness is not None]
    sets["rigid"] = sets["K1"].with_values({f"robot.joints[{i}].drive.stiffness": None for i in elastic})
    if quick:
        sets = {name: p.with_values({"trajectory.duration": QUICK_DURATION}) for name, p in sets.items()}
    return sets


def stiffness_label(problem):
    """The stiffnesses of the elastic joints as ``"k1/k2/k4"`` in N m/rad."""
    ks = [j.drive.stiffness for j in problem.robot.joints if j.drive.stiffness is not None]
    return "/".join(f"{k:g}" for k in ks) if ks else "rigid"


def joint_response(problem, payload, samples):
    """The arm driven by the rigid-model torques plus the file's motor-side PD.

    Parameters
    ----------
    problem : dlcc.Problem
    payload : float
        Payload, kg.
    samples : int
        Output samples over the path's duration.

    Returns
    -------
    dlcc.SimulationResult
        Starts from static equilibrium at the path's start.
    """
    model = build_model(problem)
    path = build_path(problem, model)
    control = tracking_control(model, path, payload, problem.controller)
    return dlcc.simulate(problem, payload=payload, control=control, samples=samples, rtol=1e-8, atol=1e-8)


def elastic_actuator_limit(problem, nodes):
    """Actuator-limited payload of the pointwise algorithm with the elastic inverse model.

    The accuracy coefficients do not depend on the inverse model (they always come from
    the rigid-model torques), so only the actuator coefficients are recomputed here.

    Parameters
    ----------
    problem : dlcc.Problem
    nodes : int
        Path samples.

    Returns
    -------
    float
        ``min_j (c_a)_j m_e``, kg.
    """
    model = build_model(problem)
    path = build_path(problem, model)
    t = np.linspace(0.0, problem.trajectory.duration, nodes)
    m_e = problem.payload.experimental_mass
    inverse = "elastic" if model.ne else "rigid"
    motion = motor_motion(model, path.evaluate(t), (0.0, m_e), inverse)
    c_a, _, _, _ = actuator_coefficients(model, motion["u"][0], motion["u"][1], motion["w"][0], motion["w"][1])
    return float(np.min(c_a) * m_e)


def closed_loop_check(problem, result, payload):
    """Re-integrate a collocation solution with the file's motor PD closed around it.

    The library verifies a collocation result by integrating its control open loop.
    This arm is open-loop unstable (the rail is a free double integrator), so on a
    coarse mesh small transcription errors grow until the check fails although the
    NLP's motion is sound. Here the optimal motor trajectory ``theta*(t)`` is tracked
    instead, ``u = u*(t) + k_p (theta* - theta) + k_d (theta*' - theta')``: the PD only
    corrects drift, so the tool stays in the cube (and the torques in the envelope)
    only if the NLP solution is close to a true motion of the arm.

    Parameters
    ----------
    problem : dlcc.Problem
    result : dlcc.DLCCResult
        A collocation result (its ``trajectory`` and ``control``).
    payload : float
        Payload to carry, kg (the NLP's candidate).

    Returns
    -------
    max_deviation : float
        Largest tool deviation from the path, infinity norm, m (compare with R_p).
    envelope_excess : float
        Largest excess of the applied torque over the torque-speed envelope at the
        simulated motor speeds, N m (0 = inside).
    """
    model = build_model(problem)
    traj = result.trajectory
    reference = CubicHermiteSpline(traj["t"], traj["theta"], traj["thetad"])
    rate = reference.derivative()
    kp = np.asarray(problem.controller.kp, dtype=float)
    kd = np.asarray(problem.controller.kd, dtype=float)

    def control(t, x):
        q, theta_e, qd, thetad_e = model.split(x)
        theta = model.full_motor(q, theta_e)
        thetad = model.full_motor(qd, thetad_e)
        return result.control(t) + kp * (reference(t) - theta) + kd * (rate(t) - thetad)

    x0 = {"q": traj["q"][0], "theta": traj["theta"][0]}
    samples = round(problem.trajectory.duration * 200) + 1
    sim = dlcc.simulate(problem, payload=payload, control=control, x0=x0, samples=samples, rtol=1e-8, atol=1e-8)
    deviation = float(np.max(np.abs(sim.tool - sim.tool_desired)))
    lower, upper = model.envelope(sim.thetad)
    excess = float(np.max(np.maximum(sim.u - upper, lower - sim.u)))
    return deviation, max(excess, 0.0)


def describe_binding(binding):
    """``"torque-speed theta2 @ 4.00 s"`` from a result's binding dict."""
    if not binding or not binding.get("kind"):
        return "-"
    joint = binding.get("joint")
    where = DRIVES[joint] if joint is not None else "tool"
    return f"{binding['kind']} {where} @ {binding['time_s']:.2f} s"


# ----------------------------------------------------------------------------- study
def run(quick=False, payload=TANK):
    """Run the study.

    Parameters
    ----------
    quick : bool
        First ``QUICK_DURATION`` s of the path, ``QUICK_NODES`` intervals, no refinement.
    payload : float
        Payload of the joint responses, kg.

    Returns
    -------
    rows : list of dict
        One per set: the pointwise and collocation results.
    notes : list of str
        Solver warnings.
    info : dict
        Settings and the R_p = 0 cross-check.
    data : dict
        ``sets`` (the problems) and ``responses`` (simulations) for the figures.
    """
    sets = stiffness_sets(quick)
    nodes = QUICK_NODES if quick else NODES
    duration = sets["K1"].trajectory.duration
    samples = round(duration * 100) + 1

    # --- 1. Joint responses (Figs. 9-12) and drive torques (Fig. 13) --------------
    # Every set is driven by the torques the *rigid* model needs for the path, plus
    # the motor-side PD of the file, starting at rest in static equilibrium. The
    # springs then deflect under the load and the motion's inertia forces; the
    # stiffer the joint, the closer the response to the rigid arm's. (The path starts
    # at 0.72 m/s while the arm starts at rest: the first ~0.5 s is a catch-up
    # transient common to all sets.)
    responses = {}
    for name, problem in sets.items():
        tick = time.perf_counter()
        responses[name] = joint_response(problem, payload, samples)
        responses[name]["run_time_s"] = time.perf_counter() - tick

    # --- 2. DLCC by the pointwise algorithm -----------------------------------------
    # Korayem & Heidari's algorithm: the torques (rigid inverse model, as in the paper)
    # and the tool deviation (simulated, as above) are evaluated with no load and with
    # m_e = 5 kg; both are extrapolated affinely in the load. The actuator coefficient
    # does not depend on the stiffness with the rigid inverse model, the accuracy
    # coefficient does. The elastic (flatness) inverse model adds the motor-side
    # dynamics of the springs to the torques. With a 0.15 m cube the accuracy limit
    # comes from the catch-up transient at the start, not from the springs' sag.
    pointwise = {}
    for name, problem in sets.items():
        tick = time.perf_counter()
        options = {"nodes": 50} if quick else {}
        result = dlcc.solve(problem, method="pointwise", **options)
        m_e = result.experimental_mass_kg
        coeff = result.coefficients
        pointwise[name] = dict(
            result=result,
            actuator=float(np.min(coeff["actuator"]) * m_e),
            accuracy=float(np.min(coeff["accuracy"]) * m_e),
            elastic_actuator=elastic_actuator_limit(problem, result.nodes),
            run_time_s=time.perf_counter() - tick,
        )
        entry = pointwise[name]
        entry["elastic"] = min(entry["elastic_actuator"], entry["accuracy"])

    # --- 3. DLCC by direct collocation ------------------------------------------------
    # The payload itself is maximised over all motions of the elastic arm that start at
    # rest in static equilibrium (the motors holding the arm and the load) and keep the
    # tool inside the 0.15 m cube and every motor inside its envelope. Unlike the
    # pointwise algorithm it may leave the prescribed joint path: the tool can use the
    # cube, and the arm its redundancy (four joints for three tool coordinates). Every
    # result is re-integrated; with ``refine`` the mesh is refined until that check
    # passes. A result that still fails is shown as *unverified* together with a
    # closed-loop re-integration (the file's PD tracking the optimal motor motion).
    collocation = {}
    notes = set()
    refine = not quick
    for name, problem in sets.items():
        tick = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = dlcc.solve(problem, method="collocation", nodes=nodes, refine=refine)
        messages = [str(w.message) for w in caught] + list(result.get("warnings") or [])
        notes.update(f"{name}: {message}" for message in messages)
        candidate = result.extra.get("candidate_payload_kg")
        entry = dict(
            result=result, candidate=np.nan if candidate is None else float(candidate), deviation=None, excess=None
        )
        if not result.success and np.isfinite(entry["candidate"]):
            entry["deviation"], entry["excess"] = closed_loop_check(problem, result, entry["candidate"])
        entry["run_time_s"] = time.perf_counter() - tick
        collocation[name] = entry

    # With R_p = 0 the path fixes the motion (exact tracking, started on the path's
    # moving state): collocation must then agree with the pointwise algorithm using the
    # elastic inverse model, the exact torques of the elastic arm on that motion.
    tick = time.perf_counter()
    exact = dlcc.solve(sets["K1"].with_values({"constraints.deflection": 0.0}), method="collocation", nodes=nodes)
    exact_info = dict(
        result=exact, run_time_s=time.perf_counter() - tick, pointwise_elastic=pointwise["K1"]["elastic_actuator"]
    )

    rows = []
    for name, problem in sets.items():
        pw, co = pointwise[name], collocation[name]
        result = co["result"]
        ver = result.verification or {}
        rows.append(
            dict(
                set=name,
                stiffness=stiffness_label(problem),
                pointwise=float(pw["result"].payload),
                binding=describe_binding(pw["result"].binding),
                actuator=pw["actuator"],
                accuracy=pw["accuracy"],
                elastic=pw["elastic"],
                pointwise_time=pw["run_time_s"],
                verified=bool(result.success),
                collocation=float(result.payload) if result.success else co["candidate"],
                status=result.status,
                intervals=int(result.nodes),
                collocation_binding=describe_binding(result.binding),
                cube=ver.get("max_cube_violation_m"),
                envelope=ver.get("max_envelope_violation_nm"),
                deviation=ver.get("max_deviation_m"),
                closed_dev=co["deviation"],
                closed_env=co["excess"],
                collocation_time=co["run_time_s"],
            )
        )
    schemes = sorted({str(co["result"].extra.get("scheme", "-")) for co in collocation.values()})
    info = dict(
        nodes=nodes,
        refine=refine,
        duration=duration,
        payload=payload,
        exact=exact_info,
        schemes=", ".join(schemes),
        r_p=sets["K1"].constraints.deflection,
        m_e=sets["K1"].payload.experimental_mass,
    )
    return rows, sorted(notes), info, dict(sets=sets, responses=responses)


def print_responses(responses, payload):
    """Print how far each set's joints and tool stray from the rigid arm's (the Figs. 9-12 story).

    Parameters
    ----------
    responses : dict of str to dlcc.SimulationResult
        Joint responses of every set, including ``"rigid"``.
    payload : float
        Their payload, kg.
    """
    rigid = responses["rigid"]
    cut = min(1.0, 0.5 * float(rigid.t[-1]))  # s, past the catch-up transient
    print(f"Joint responses, {payload:g} kg, rigid-model torques + PD: max |q - q_rigid| and tool deviation")
    head = (
        f"{'set':<6} {'rail (mm)':>10} {'theta1 (mrad)':>14} {'theta2 (mrad)':>14} "
        f"{'theta4 (mrad)':>14} {'tool dev (m)':>13} {f'after {cut:g} s (m)':>15} {'time':>7}"
    )
    print(head)
    print("-" * len(head))
    for name, sim in responses.items():
        diff = 1e3 * np.max(np.abs(sim.q - rigid.q), axis=0)
        dev = np.max(np.abs(sim.tool - sim.tool_desired), axis=1)
        late = dev[sim.t >= cut]
        print(
            f"{name:<6} {diff[0]:>10.3f} {diff[1]:>14.3f} {diff[2]:>14.3f} {diff[3]:>14.3f} "
            f"{dev.max():>13.4f} {late.max():>15.4f} {sim['run_time_s']:>6.1f}s"
        )
    print("  tool dev: infinity norm; the first ~0.5 s is the catch-up from rest onto the moving path.")
    print()


def print_tables(rows, notes, info):
    """Print the pointwise and the collocation table."""
    print(
        f"DLCC of the oblique path (eq. 3, {info['duration']:g} s), R_p = {info['r_p']:g} m, m_e = {info['m_e']:g} kg"
    )
    print()
    print("Pointwise load-coefficient algorithm (kg)")
    head = (
        f"{'set':<6} {'k (N m/rad)':<18} {'payload':>8}  {'binding':<30} {'actuator':>9} "
        f"{'accuracy':>9} {'elastic inv.':>12} {'time':>7}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['set']:<6} {r['stiffness']:<18} {r['pointwise']:>8.2f}  {r['binding']:<30} "
            f"{r['actuator']:>9.2f} {r['accuracy']:>9.2f} {r['elastic']:>12.2f} "
            f"{r['pointwise_time']:>6.1f}s"
        )
    print(
        "  payload: rigid inverse model (the paper's); actuator / accuracy: min_j c_a m_e and "
        "min_j c_p m_e;\n  elastic inv.: the payload with the elastic (flatness) inverse model."
    )
    print()
    refine = "mesh refined until verified" if info["refine"] else "no mesh refinement"
    print(f"Collocation, N = {info['nodes']} intervals ({info['schemes']}), {refine} (kg)")
    head = (
        f"{'set':<6} {'payload':>8}  {'verified':<8}  {'status':<20} {'N':>5}  {'binding':<30} "
        f"{'cube':>9} {'envelope':>9} {'max dev':>8} {'time':>7}"
    )
    print(head)
    print(f"{'':<6} {'':>8}  {'':<8}  {'':<20} {'':>5}  {'':<30} {'(m)':>9} {'(N m)':>9} {'(m)':>8}")
    print("-" * len(head))

    def num(value, fmt):
        return format(value, fmt) if value is not None and np.isfinite(value) else "-"

    unverified = [r for r in rows if not r["verified"]]
    for r in rows:
        print(
            f"{r['set']:<6} {num(r['collocation'], '8.2f')}  {'yes' if r['verified'] else 'NO':<8}  "
            f"{r['status']:<20} {r['intervals']:>5}  {r['collocation_binding']:<30} "
            f"{num(r['cube'], '9.2g')} {num(r['envelope'], '9.2g')} {num(r['deviation'], '8.4f')} "
            f"{r['collocation_time']:>6.1f}s"
        )
    print(
        "  cube / envelope: worst violation after re-integrating the optimal control "
        "(the library's verification);\n  max dev: worst tool deviation there, infinity norm "
        f"(R_p = {info['r_p']:g} m)."
    )
    for r in unverified:
        print(
            f"  {r['set']}: UNVERIFIED NLP payload {num(r['collocation'], '.2f')} kg; with the file's "
            f"PD closed around the optimal motion: max dev {num(r['closed_dev'], '.4f')} m, "
            f"envelope excess {num(r['closed_env'], '.3g')} N m"
        )
    exact = info["exact"]
    result = exact["result"]
    payload = f"{result.payload:.2f} kg" if result.success else f"failed ({result.status})"
    print(
        f"  K1 with R_p = 0 (exact tracking): {payload}, {describe_binding(result.binding)}, "
        f"{exact['run_time_s']:.1f} s;\n    pointwise actuator limit with the elastic inverse model: "
        f"{exact['pointwise_elastic']:.2f} kg"
    )
    for note in notes:
        print(f"  note: {note}")


# ----------------------------------------------------------------------------- figures
def write_figures(data, out, payload):
    """Write the PNG figures (the layout of the paper's Figs. 9-13) into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    responses = data["responses"]
    styles = {"rigid": ("k-", 2.5), "K1": ("C0--", 1.5), "K2": ("C1-.", 1.5), "K4": ("C3:", 2.0)}
    legend = {
        name: f"{name} = {stiffness_label(p)}" if name != "rigid" else "rigid" for name, p in data["sets"].items()
    }
    rigid = responses["rigid"]

    # Figs. 9-12: one drive per figure, all sets overlaid; below, the difference from
    # the rigid arm, which is where the stiffness shows (the curves above coincide).
    for j, (file, drive, unit) in enumerate(zip(FIGURES[:4], DRIVES, UNITS)):
        fig, (ax, ax_diff) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
        scale, diff_unit = (1e3, "mm") if unit == "m" else (1e3, "mrad")
        for name, sim in responses.items():
            style, width = styles[name]
            ax.plot(sim.t, sim.q[:, j], style, lw=width, label=legend[name])
            if name != "rigid":
                ax_diff.plot(sim.t, scale * (sim.q[:, j] - rigid.q[:, j]), style, lw=width)
        ax.set(ylabel=f"{drive} ({unit})", title=f"{drive} response, {payload:g} kg, rigid-model torques + PD")
        ax.legend(fontsize=8)
        ax_diff.set(xlabel="t (s)", ylabel=f"minus rigid ({diff_unit})")
        fig.tight_layout()
        fig.savefig(out / file, dpi=120)
        plt.close(fig)

    # Fig. 13: the commands of the four drives (stiff set), and how much each set's
    # commands differ from the rigid arm's -- that difference is the PD's correction.
    fig, (ax, ax_diff) = plt.subplots(1, 2, figsize=(12, 4.2))
    k1 = responses["K1"]
    for j, drive in enumerate(DRIVES):
        unit = "N" if j == 0 else "N m"
        ax.plot(k1.t, k1.u[:, j], f"C{j}-", label=f"{'F' if j == 0 else 'torque ' + drive} ({unit})")
    ax.set(xlabel="t (s)", ylabel="N or N m", title="Drive commands, K1 set")
    ax.legend(fontsize=8)
    for name, sim in responses.items():
        if name == "rigid":
            continue
        style, width = styles[name]
        ax_diff.plot(sim.t, np.max(np.abs(sim.u[:, 1:] - rigid.u[:, 1:]), axis=1), style, lw=width, label=legend[name])
    ax_diff.set(xlabel="t (s)", ylabel="max_j |u_j - u_j,rigid| (N m)", title="Joint torques minus the rigid arm's")
    ax_diff.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / FIGURES[4], dpi=120)
    plt.close(fig)

    # The accuracy constraint: tool deviation of each set against the cube R_p.
    fig, ax = plt.subplots(figsize=(7, 4))
    r_p = data["sets"]["K1"].constraints.deflection
    for name, sim in responses.items():
        style, width = styles[name]
        ax.semilogy(sim.t, np.max(np.abs(sim.tool - sim.tool_desired), axis=1), style, lw=width, label=legend[name])
    ax.axhline(r_p, color="0.4", lw=1, label=f"R_p = {r_p:g} m")
    ax.set(
        xlabel="t (s)",
        ylabel="max_k |p_k - p_d,k| (m)",
        ylim=(1e-4, 0.5),
        title=f"Tool deviation, {payload:g} kg (start: catching up with a moving path)",
    )
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / FIGURES[5], dpi=120)
    plt.close(fig)


def main(argv=None):
    """Command-line entry point."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="directory for the PNG figures")
    parser.add_argument(
        "--quick", action="store_true", help=f"first {QUICK_DURATION:g} s of the path, N = {QUICK_NODES} (smoke test)"
    )
    parser.add_argument(
        "--payload", type=float, default=TANK, help="payload of the joint responses, kg (default: the 10 kg tank)"
    )
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rows, notes, info, data = run(quick=args.quick, payload=args.payload)
    print_responses(data["responses"], args.payload)
    print_tables(rows, notes, info)
    if args.out is not None:
        write_figures(data, args.out, args.payload)
        print(f"figures: {', '.join(str(args.out / name) for name in FIGURES)}")
    print(f"total run time {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
