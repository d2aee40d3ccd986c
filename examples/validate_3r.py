"""Validating a planar 3R arm model: the second seed document's study, redone consistently.

The seed document ("Review for Computer-Aided Validation of Kinematic Models for a 3-Link
Articulated Robot", see docs/seeds.md) validates a kinematic model against a Lagrangian
dynamic model with four checks -- trajectory consistency, torque deviation, the MSE of the
tool path, and energy/jerk "performance" numbers -- and ends with a passive swing whose
total energy it reports as "oscillating between 10 J and 28 J". This script runs the same
checks with dlcc on ``problems/planar3r_validation.toml`` (Table 3.1 arm on a 2 s straight
line) and ``problems/passive_swing_3r.toml`` (the Table 3.3 swing), and shows:

* the kinematic model (the path's joint motion through forward kinematics) and the
  dynamic model (the arm integrated under the inverse-dynamics torques) trace the same
  tool path, to the integrator's accuracy;
* dlcc's recursive Newton-Euler torques agree with an independent closed-form Lagrange
  formula written out below, while dropping the link inertias (as the seed's kinetic
  energy, eq. 2.26, does) changes them visibly;
* the passive swing conserves its energy (15.75 J) when integrated accurately; fixed-step
  RK4 at the seed's 0.01 s does not, and neither does the kinetic energy built from the
  seed's printed velocity equations 2.38 and 2.40, whose signs are wrong.

Run::

    python examples/validate_3r.py              # print the table
    python examples/validate_3r.py --out figs   # also write the PNG figures into figs/
    python examples/validate_3r.py --quick      # 3 s swing, coarse collocation (smoke test)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import dlcc
from dlcc import metrics
from dlcc.model import build_model
from dlcc.trajectory import build_path

ROOT = Path(__file__).resolve().parents[1]
VALIDATION_FILE = ROOT / "problems" / "planar3r_validation.toml"
SWING_FILE = ROOT / "problems" / "passive_swing_3r.toml"
STEP = 0.01  # s, the seed's RK4 step and our sampling grid
FINE_STEP = 0.001  # s, output step of the adaptive swing
SEED_ENERGY_BAND = (10.0, 28.0)  # J, the seed's reported "oscillation" of the swing energy

FIGURES = ("3r_tool_paths.png", "3r_torques.png", "3r_energy_jerk.png", "swing_energy.png", "swing_joints.png")


# ----------------------------------------------------------------------------- helpers
def planar_geometry(problem):
    """Link lengths, centre-of-mass distances, masses and inertias of a planar chain.

    Parameters
    ----------
    problem : dlcc.Problem
        A planar arm: revolute joints, ``alpha = d = 0``, centre of mass on the
        link's x axis.

    Returns
    -------
    lengths, com, masses, inertias : numpy.ndarray (n,)
        ``l_i`` (m), distance of the centre of mass from joint ``i`` (m),
        ``m_i`` (kg) and ``Izz`` about the centre of mass (kg m^2).
    """
    joints = problem.robot.joints
    lengths = np.array([j.a for j in joints])
    # frame i sits at the far end of link i, so a COM at x = -l/2 is l/2 from joint i
    com = lengths + np.array([j.link.com[0] for j in joints])
    masses = np.array([j.link.mass for j in joints])
    inertias = np.array([j.link.inertia[2] for j in joints])
    return lengths, com, masses, inertias


def lagrange_torques(q, qd, qdd, lengths, com, masses, inertias, g):
    """Joint torques of a planar serial arm from Lagrange's equations, in closed form.

    Independent of dlcc's Newton-Euler code: the mass matrix is assembled from the
    centre-of-mass Jacobians, the Coriolis/centrifugal terms from its derivatives
    (Christoffel symbols), gravity from the potential ``V = sum m_k g y_k``::

        tau_i = sum_j M_ij q''_j + sum_jp (dM_ij/dq_p - 1/2 dM_jp/dq_i) q'_j q'_p + dV/dq_i

    Parameters
    ----------
    q, qd, qdd : array_like (K, n)
        Relative joint angles (rad), rates (rad/s) and accelerations (rad/s^2).
    lengths, com, masses, inertias : array_like (n,)
        Link lengths (m), centre-of-mass distances from the joints (m), masses (kg),
        inertias about the centres of mass (kg m^2).
    g : float
        Gravitational acceleration along -y, m/s^2.

    Returns
    -------
    numpy.ndarray (K, n)
        Torques, N m.
    """
    q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
    count, n = q.shape
    phi = np.cumsum(q, axis=1)  # absolute link angles
    e = np.stack([np.cos(phi), np.sin(phi)], axis=-1)  # (K, n, 2) along each link
    e_perp = np.stack([-np.sin(phi), np.cos(phi)], axis=-1)  # d e / d phi
    jac = np.zeros((count, n, n, 2))  # jac[:, k, i]   = d p_k / d q_i (COM k)
    djac = np.zeros((count, n, n, n, 2))  # djac[:, k, i, p] = d^2 p_k / d q_i d q_p
    for k in range(n):
        arm = np.append(lengths[:k], com[k])  # lever of each link l <= k towards COM k
        for i in range(k + 1):
            jac[:, k, i] = np.einsum("l,kld->kd", arm[i:], e_perp[:, i : k + 1])
            for p in range(k + 1):
                lo = max(i, p)
                djac[:, k, i, p] = -np.einsum("l,kld->kd", arm[lo:], e[:, lo : k + 1])
    # rotational part: link k turns at sum_{l <= k} q'_l, so dw_k/dq'_i = 1 for i <= k
    rot = np.array([[inertias[max(i, j) :].sum() for j in range(n)] for i in range(n)])
    mass = np.einsum("k,xkid,xkjd->xij", masses, jac, jac) + rot
    dmass = np.einsum("k,xkipd,xkjd->xijp", masses, djac, jac) + np.einsum(
        "k,xkid,xkjpd->xijp", masses, jac, djac
    )  # dM_ij / dq_p
    christoffel = dmass - 0.5 * np.transpose(dmass, (0, 3, 1, 2))  # dM_ij/dq_p - dM_jp/dq_i / 2
    bias = np.einsum("xijp,xj,xp->xi", christoffel, qd, qd)
    gravity = g * np.einsum("k,xki->xi", masses, jac[..., 1])  # dV/dq_i
    return np.einsum("xij,xj->xi", mass, qdd) + bias + gravity


def seed_energy(q, qd, lengths, masses, g, printed=True):
    """Total energy ``T + V`` of the seed's point-mass model, eqs. 2.26-2.40.

    Parameters
    ----------
    q, qd : array_like (K, 3)
        Relative joint angles (rad) and rates (rad/s).
    lengths, masses : array_like (3,)
        Link lengths (m) and masses (kg); each mass sits at its link's midpoint.
    g : float
        Gravitational acceleration, m/s^2.
    printed : bool
        ``True``: the velocities exactly as printed, with ``-w1 l1 cos(theta1)`` in
        eq. 2.38 and ``-(w1 + w2 + w3) l3/2 cos(...)`` in eq. 2.40; ``False``: the
        correct time derivatives of eqs. 2.29-2.34.

    Returns
    -------
    numpy.ndarray (K,)
        Energy, J (potential zero at y = 0).
    """
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    l1, l2, l3 = lengths
    m1, m2, m3 = masses
    a1, a12, a123 = q[:, 0], q[:, 0] + q[:, 1], q.sum(axis=1)
    w1, w12, w123 = qd[:, 0], qd[:, 0] + qd[:, 1], qd.sum(axis=1)
    sign = -1.0 if printed else 1.0
    vx1 = -w1 * l1 / 2 * np.sin(a1)  # 2.35
    vy1 = w1 * l1 / 2 * np.cos(a1)  # 2.36
    vx2 = -w1 * l1 * np.sin(a1) - w12 * l2 / 2 * np.sin(a12)  # 2.37
    vy2 = sign * w1 * l1 * np.cos(a1) + w12 * l2 / 2 * np.cos(a12)  # 2.38
    vx3 = -w1 * l1 * np.sin(a1) - w12 * l2 * np.sin(a12) - w123 * l3 / 2 * np.sin(a123)  # 2.39
    vy3 = w1 * l1 * np.cos(a1) + w12 * l2 * np.cos(a12) + sign * w123 * l3 / 2 * np.cos(a123)  # 2.40
    kinetic = 0.5 * (m1 * (vx1**2 + vy1**2) + m2 * (vx2**2 + vy2**2) + m3 * (vx3**2 + vy3**2))  # 2.26
    y1 = l1 / 2 * np.sin(a1)  # 2.32
    y2 = l1 * np.sin(a1) + l2 / 2 * np.sin(a12)  # 2.33
    y3 = l1 * np.sin(a1) + l2 * np.sin(a12) + l3 / 2 * np.sin(a123)  # 2.34
    return kinetic + g * (m1 * y1 + m2 * y2 + m3 * y3)  # + 2.27


def feed_forward(model, path, duration, payload=0.0):
    """The inverse-dynamics torques of the path as an open-loop control ``u(t)``.

    Parameters
    ----------
    model : dlcc.model.Model
    path : dlcc.trajectory.Path
    duration : float
        End of the path, s (the path is held beyond it).
    payload : float
        Payload, kg.

    Returns
    -------
    callable
        ``u(t) -> (n,)`` in N m.
    """

    def control(t):
        q, q1, q2, _, _ = path.evaluate(np.array([min(max(float(t), 0.0), duration)]))
        return np.asarray(model.rigid_inverse(q[0], q1[0], q2[0], payload)).ravel()

    return control


def relative_drift(energy):
    """``max_k |E_k - E_0| / |E_0|``: the relative energy drift of a simulation."""
    return float(np.max(np.abs(energy - energy[0])) / abs(energy[0]))


def peak_squared_jerk(t, q):
    """Peak of ``sum_j q_j'''^2`` from third differences, (rad/s^3)^2, and its time (s)."""
    step = float(t[1] - t[0])
    jerk2 = np.sum(metrics.third_difference(q, step) ** 2, axis=1)
    k = int(np.argmax(jerk2))
    return float(jerk2[k]), float(t[k] + 1.5 * step), jerk2


# ----------------------------------------------------------------------------- study
def run(quick=False):
    """Run the study.

    Parameters
    ----------
    quick : bool
        A 3 s swing instead of 10 s and a coarser collocation mesh.

    Returns
    -------
    rows : list of tuple
        ``(section, quantity, value, unit)`` table rows.
    data : dict
        The arrays the figures need.
    """
    rows = []

    def row(section, name, value, unit=""):
        rows.append((section, name, value, unit))

    # --- 1. The arm and its path ---------------------------------------------------
    # Table 3.1 arm in a vertical plane, tool on a 2 s horizontal line (rest to rest).
    # We sample on the seed's 0.01 s grid; the path object gives q and its derivatives
    # up to q'''' analytically (inverse kinematics continued along the line).
    problem = dlcc.load_problem(VALIDATION_FILE)
    model = build_model(problem)
    path = build_path(problem, model)
    duration = float(problem.trajectory.duration)
    t = np.linspace(0.0, duration, round(duration / STEP) + 1)
    q, q1, q2, q3, _ = path.evaluate(t)
    desired = path.tool_desired(t)

    # --- 2. Kinematic model: forward kinematics of the path's joint motion ------------
    # If IK and FK are consistent the tool lands on the line to rounding error.
    tool_kin = model.map(model.tool_position, q)
    row("kinematic", "FK(q(t)) vs path, max error", metrics.max_abs_error(tool_kin, desired), "m")

    # --- 3. Dynamic model: integrate the arm under the inverse-dynamics torques -------
    # The torques that the rigid model says produce q(t) are fed open loop to the
    # forward dynamics, starting from rest at the path's start. A consistent model
    # reproduces the path; what is left is integration error. (Open loop, any model
    # error would grow: this is a strict test.)
    u_ff = model.map(model.rigid_inverse, q, q1, q2, 0.0)
    control = feed_forward(model, path, duration)
    dynamic = {}
    for method in ("adaptive", "rk4"):
        sim = dlcc.simulate(problem, payload=0.0, control=control, method=method, step=STEP, samples=t.size)
        dynamic[method] = sim
        label = "adaptive" if method == "adaptive" else f"RK4 h = {STEP:g} s"
        row("dynamic", f"tool path MSE ({label})", metrics.mse(sim.tool, desired), "m^2")
        row("dynamic", f"tool path max error ({label})", metrics.max_abs_error(sim.tool, desired), "m")
        row("dynamic", f"joint max error ({label})", float(np.max(np.abs(sim.q - q))), "rad")

    # --- 4. Torque deviation ----------------------------------------------------------
    # (a) dlcc's Newton-Euler torques against the closed-form Lagrange torques of the
    #     same arm: two derivations of one model must agree to rounding error.
    # (b) against a perturbed model, the seed's own eq. 2.26, which has no rotational
    #     kinetic energy: same arm with the link inertias set to zero. The deviation is
    #     the inertia torque I q'' that the seed's model leaves out.
    lengths, com, masses, inertias = planar_geometry(problem)
    g = float(-problem.gravity[1])
    u_lagrange = lagrange_torques(q, q1, q2, lengths, com, masses, inertias, g)
    dev_max, dev_rms = metrics.torque_deviation(u_ff, u_lagrange)
    row("torque", "RNEA vs Lagrange formula, max |dev|", float(dev_max.max()), "N m")
    row("torque", "RNEA vs Lagrange formula, RMS (worst joint)", float(dev_rms.max()), "N m")
    no_inertia = problem.with_values({f"robot.joints[{i}].link.inertia": [0.0] * 6 for i in range(model.n)})
    model_ni = build_model(no_inertia)
    u_ni = model_ni.map(model_ni.rigid_inverse, q, q1, q2, 0.0)
    ni_max, ni_rms = metrics.torque_deviation(u_ff, u_ni)
    for j in range(model.n):
        row("torque", f"no link inertia (eq. 2.26), joints[{j}] max |dev|", float(ni_max[j]), "N m")
    row("torque", "no link inertia (eq. 2.26), RMS (worst joint)", float(ni_rms.max()), "N m")
    row("torque", "peak |u| (limit 10 N m)", float(np.abs(u_ff).max()), "N m")

    # --- 5. Energy and smoothness -----------------------------------------------------
    # The seed's "energy consumption" is the integral of torque over angular
    # displacement. Counting braking as spent gives the actuator energy; the signed
    # integral is the net work, which for a frictionless arm must equal the change of
    # its mechanical energy (here the arm ends higher than it starts).
    sim = dynamic["adaptive"]
    row("energy", "actuator energy int |u w| dt", metrics.actuator_energy(t, u_ff, q1), "J")
    row("energy", "net work int u w dt", metrics.net_work(t, u_ff, q1), "J")
    row("energy", "change of mechanical energy (simulated)", float(sim.energy[-1] - sim.energy[0]), "J")
    # Smoothness: the integral of the squared jerk, from the path's analytic q''' and
    # from third differences of the simulated motion (which skip 1.5 steps at each end).
    row("smoothness", "int |q'''|^2 dt (path, analytic)", metrics.jerk_smoothness(t, jerk=q3), "rad^2/s^5")
    row("smoothness", "int |q'''|^2 dt (simulated, 3rd differences)", metrics.jerk_smoothness(t, q=sim.q), "rad^2/s^5")
    peak_path = float(np.max(np.sum(q3**2, axis=1)))
    row("smoothness", "peak sum q'''^2 (path)", peak_path, "(rad/s^3)^2")

    # --- 6. DLCC, for reference ---------------------------------------------------------
    # A rigid arm on a prescribed joint motion: the pointwise algorithm is exact (the
    # torque is affine in the payload, so the largest payload inside |u| <= 10 N m is
    # one ratio), and collocation with R_p = 0 (exact tracking) must agree. The arm is
    # redundant, though: three joints for two tool coordinates. Any R_p > 0 lets the
    # collocation choose the arm's self-motion too, and even 1 mm of freedom gains more
    # than the cube itself explains.
    dlcc_result = dlcc.solve(problem, method="pointwise")
    row("dlcc", "payload (pointwise, exact for a rigid arm)", float(dlcc_result.payload), "kg")
    binding = dlcc_result.binding
    row("dlcc", "binding joint / time", f"joints[{binding['joint']}] at t = {binding['time_s']:.2f} s", "")
    nodes = 10 if quick else 40
    for r_p, label in ((0.0, "R_p = 0, exact tracking"), (1e-3, "R_p = 1 mm")):
        result = dlcc.solve(problem.with_values({"constraints.deflection": r_p}), method="collocation", nodes=nodes)
        shown = f"{result.payload:.6g}" if result.success else f"failed ({result.status})"
        row("dlcc", f"payload (collocation, {label})", shown, "kg")

    # --- 7. The passive swing of Table 3.3 ----------------------------------------------
    # Unit links, point masses, released from rest with zero torque: a conservative
    # system. Its energy is fixed by the release, 9.82 (0.25 + 0.5 + 0.8536) = 15.75 J.
    # The swing is chaotic and whips the last link up to ~60 rad/s, so the step matters:
    # the adaptive integrator (DOP853, tolerance 1e-10) keeps the energy constant,
    # fixed-step RK4 at 0.01 s does not.
    swing = dlcc.load_problem(SWING_FILE)
    t_swing = 3.0 if quick else float(swing.trajectory.duration)
    swings = {}
    for method in ("adaptive", "rk4"):
        tick = time.perf_counter()
        # the adaptive solution is sampled every millisecond (for the jerk below), RK4
        # returns its own 0.01 s steps
        s = dlcc.simulate(
            swing,
            payload=0.0,
            control=None,
            t_final=t_swing,
            method=method,
            step=STEP,
            samples=round(t_swing / FINE_STEP) + 1,
        )
        swings[method] = s
        label = "adaptive" if method == "adaptive" else f"RK4 h = {STEP:g} s"
        row("swing", f"energy min..max ({label})", f"{s.energy.min():.4f} .. {s.energy.max():.4f}", "J")
        row("swing", f"relative energy drift ({label})", relative_drift(s.energy), "-")
        row("swing", f"max |q_j|, j = 1..3 ({label})", " ".join(f"{v:.2f}" for v in np.abs(s.q).max(axis=0)), "rad")
        row("swing", f"run time ({label})", time.perf_counter() - tick, "s")
    exact = swings["adaptive"]
    s_lengths, _, s_masses, _ = planar_geometry(swing)
    s_g = float(-swing.gravity[1])
    # The seed's point-mass energy along the accurately integrated motion: with the
    # corrected signs it is dlcc's energy; with the printed signs of eqs. 2.38/2.40 the
    # "kinetic energy" is not the arm's, and T + V wanders although the motion is the same.
    e_fixed = seed_energy(exact.q, exact.qd, s_lengths, s_masses, s_g, printed=False)
    e_printed = seed_energy(exact.q, exact.qd, s_lengths, s_masses, s_g, printed=True)
    row(
        "swing",
        "eqs. 2.26-2.40 corrected vs dlcc energy, max |diff|",
        float(np.max(np.abs(e_fixed - exact.energy))),
        "J",
    )
    row("swing", "eqs. 2.26-2.40 as printed, T + V min..max", f"{e_printed.min():.2f} .. {e_printed.max():.2f}", "J")
    # Jerk of the swing. Released from rest with no input, q''' = d(M^-1 g)/dt vanishes
    # at t = 0 (it is proportional to q'), so there is no "abrupt initiation". The
    # large values come from the whips of the light outer links; third differences do
    # not resolve them, so the peak grows as the sampling step shrinks.
    stride = round(STEP / FINE_STEP)
    for step, t_s, q_s in ((STEP, exact.t[::stride], exact.q[::stride]), (FINE_STEP, exact.t, exact.q)):
        peak, when, jerk2 = peak_squared_jerk(t_s, q_s)
        row("swing", f"peak sum q'''^2 (3rd differences, h = {step:g} s)", peak, "(rad/s^3)^2")
        row("swing", f"time of that peak (h = {step:g} s)", when, "s")
    row("swing", f"first sum q'''^2 sample (t = {1.5 * FINE_STEP:g} s)", float(jerk2[0]), "(rad/s^3)^2")

    frames = [[np.asarray(f) for f in model.frames(qk)] for qk in q]
    data = dict(
        t=t,
        q=q,
        q3=q3,
        desired=desired,
        tool_kin=tool_kin,
        dynamic=dynamic,
        frames=frames,
        u_ff=u_ff,
        u_lagrange=u_lagrange,
        u_ni=u_ni,
        swings=swings,
        e_printed=e_printed,
        limit=float(np.nanmax(model.torque_limit)),
    )
    return rows, data


def print_table(rows):
    """Print the rows as an aligned text table."""
    width = max(len(name) for _, name, _, _ in rows)
    print(f"{'section':<11} {'quantity':<{width}}  {'value':>22}  unit")
    print("-" * (width + 48))
    for section, name, value, unit in rows:
        shown = f"{value:.6g}" if isinstance(value, (float, np.floating)) else str(value)
        print(f"{section:<11} {name:<{width}}  {shown:>22}  {unit}")


# ----------------------------------------------------------------------------- figures
def write_figures(data, out):
    """Write the PNG figures of the study into the directory ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    t, desired = data["t"], data["desired"]
    dyn = data["dynamic"]

    # Tool paths and their errors: the arm at a few instants, the line, and the tool
    # traced by the kinematic and the dynamic model (they overlay exactly).
    fig, (ax_path, ax_err) = plt.subplots(1, 2, figsize=(11, 4.2))
    for k in np.linspace(0, t.size - 1, 5).astype(int):
        joints = np.array([[0.0, 0.0]] + [frame[:2, 3] for frame in data["frames"][k]])
        ax_path.plot(joints[:, 0], joints[:, 1], "o-", color="0.6", lw=1.5, ms=3)
    ax_path.plot(desired[:, 0], desired[:, 1], "k-", lw=4, alpha=0.25, label="desired line")
    ax_path.plot(data["tool_kin"][:, 0], data["tool_kin"][:, 1], "C0--", label="kinematic: FK(q(t))")
    ax_path.plot(
        dyn["adaptive"].tool[:, 0], dyn["adaptive"].tool[:, 1], "C1:", lw=2, label="dynamic: simulated (adaptive)"
    )
    ax_path.set(xlabel="x (m)", ylabel="y (m)", title="Arm and tool path", aspect="equal")
    ax_path.legend(fontsize=8, loc="lower left")
    for key, style, label in (("adaptive", "C1-", "adaptive"), ("rk4", "C2-", f"RK4, h = {STEP:g} s")):
        err = metrics.path_errors(dyn[key].tool, desired)
        ax_err.semilogy(t, np.maximum(err, 1e-18), style, label=label)
    ax_err.semilogy(t, np.maximum(metrics.path_errors(data["tool_kin"], desired), 1e-18), "C0--", label="kinematic")
    ax_err.set(xlabel="t (s)", ylabel="|p - p_d| (m)", title="Tool error, dynamic vs kinematic")
    ax_err.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "3r_tool_paths.png", dpi=120)
    plt.close(fig)

    # Torques: Newton-Euler, Lagrange (indistinguishable), and the model without inertia.
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), sharey=True)
    for j, ax in enumerate(axes):
        ax.plot(t, data["u_ff"][:, j], "C0-", lw=2.5, label="dlcc (Newton-Euler)")
        ax.plot(t, data["u_lagrange"][:, j], "C1--", label="Lagrange formula")
        ax.plot(t, data["u_ni"][:, j], "C3:", lw=2, label="no link inertia (eq. 2.26)")
        for sign in (1, -1):
            ax.axhline(sign * data["limit"], color="0.5", lw=0.8, ls="--")
        ax.set(xlabel="t (s)", title=f"joints[{j}]")
    axes[0].set_ylabel("torque (N m)")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "3r_torques.png", dpi=120)
    plt.close(fig)

    # Power and squared jerk along the line.
    fig, (ax_p, ax_j) = plt.subplots(1, 2, figsize=(11, 3.8))
    power = data["u_ff"] * dyn["adaptive"].thetad
    for j in range(power.shape[1]):
        ax_p.plot(t, power[:, j], label=f"joints[{j}]")
    ax_p.set(xlabel="t (s)", ylabel="u w (W)", title="Actuator power")
    ax_p.legend(fontsize=8)
    ax_j.plot(t, np.sum(data["q3"] ** 2, axis=1), "C0-")
    ax_j.set(xlabel="t (s)", ylabel="sum q'''^2 ((rad/s^3)^2)", title="Squared jerk of the path")
    fig.tight_layout()
    fig.savefig(out / "3r_energy_jerk.png", dpi=120)
    plt.close(fig)

    # The passive swing: total energy of both integrations (left) and the "energy"
    # built from the printed velocity equations along the same, accurate motion (right).
    swings = data["swings"]
    fig, (ax, ax_printed) = plt.subplots(1, 2, figsize=(12, 4.2))
    ax.axhspan(*SEED_ENERGY_BAND, color="0.9", label="seed: 'oscillates between 10 J and 28 J'")
    ax.plot(swings["rk4"].t, swings["rk4"].energy, "C3-", lw=1, label=f"RK4, h = {STEP:g} s")
    ax.plot(
        swings["adaptive"].t,
        swings["adaptive"].energy,
        "C0-",
        lw=2.5,
        label=f"adaptive (DOP853): {swings['adaptive'].energy[0]:.2f} J, constant",
    )
    ax.set(xlabel="t (s)", ylabel="total energy T + V (J)", title="Passive swing (Table 3.3)")
    ax.legend(fontsize=8, loc="lower left")
    ax_printed.plot(
        swings["adaptive"].t, data["e_printed"], "C2-", lw=0.8, label="T + V from eqs. 2.38/2.40 as printed"
    )
    ax_printed.plot(swings["adaptive"].t, swings["adaptive"].energy, "C0-", lw=2, label="T + V, consistent model")
    ax_printed.set(xlabel="t (s)", ylabel="J", title="Same motion, printed velocity equations")
    ax_printed.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(out / "swing_energy.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(8, 4.2))
    for j in range(3):
        ax.plot(swings["adaptive"].t, swings["adaptive"].q[:, j], f"C{j}-", label=f"joints[{j}]")
        ax.plot(swings["rk4"].t, swings["rk4"].q[:, j], f"C{j}:", lw=1)
    ax.set(xlabel="t (s)", ylabel="joint angle (rad)", title="Passive swing: adaptive (solid) vs RK4 0.01 s (dotted)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "swing_joints.png", dpi=120)
    plt.close(fig)


def main(argv=None):
    """Command-line entry point: ``--out DIR`` for figures, ``--quick`` for a short swing."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="directory for the PNG figures")
    parser.add_argument("--quick", action="store_true", help="3 s swing instead of 10 s")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    rows, data = run(quick=args.quick)
    print_table(rows)
    if args.out is not None:
        write_figures(data, args.out)
        print(f"figures: {', '.join(str(args.out / name) for name in FIGURES)}")
    print(f"total run time {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
