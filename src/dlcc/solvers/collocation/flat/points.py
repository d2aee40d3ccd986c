"""One check point of the flat transcription: its rows, their Jacobian and Hessian.

The rows of a check point (cube, tool orientation, torque-speed lines, torque caps,
gear peak and input speed, joint limits) go through the flatness inverse
(:func:`dlcc.model.flat.flat_inverse`) from ``y = (q, q', .., q'''', m)``, which is
linear in the variables ``z`` of the point's knot interval; the derivatives in ``z``
are the chain rule through that linear map. They are built once per model and row
structure and compiled where a C compiler is on the path (:func:`compiled_function`,
:mod:`dlcc.solvers.collocation.flat.compiled`). The cycle rules' rows
(:func:`cycle_functions`) are built the same way.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import tempfile

import casadi as ca
import numpy as np

from dlcc.budget import UNLIMITED
from dlcc.model.drives import CYCLE_KINDS, INSTANT_KINDS, gear_torque
from dlcc.model.flat import flat_inverse
from dlcc.model.orientation import orientation_point_rows
from dlcc.solvers.collocation.flat.bspline import DEGREE
from dlcc.solvers.collocation.flat.compiled import compiled

JIT = shutil.which("gcc") is not None  # compile the check-point functions with gcc
JIT_INSTRUCTIONS = 20000  # CasADi's JIT (the fallback): -O1 up to this size, -O0 above
JIT_MAX_INSTRUCTIONS = 250000  # nothing larger is compiled (gcc takes minutes beyond)
_JIT_DIRECTORY = None  # their sources and libraries, a temporary directory


_POINTS: dict = {}


def point_functions(model, mode, cube_axes, line_joints, cap, limits=None, budget=UNLIMITED, orientation=None):
    """One check point's rows, their Jacobian and their Lagrangian Hessian in its interval's variables.

    Inputs ``(z, x, c, T, k, tau_s, w_0, p_d, R_p, R_d, theta_p)``: ``z = (m_k, D_k)`` the
    ``6 n + 1`` scaled variables of the point's knot interval ``k``
    (:class:`FlatTranscription`), ``x`` the point's offset from the interval's
    left knot (a fraction of T) and ``c`` the scales of ``z``. The point's
    ``y = (q, q', .., q'''', m)`` (derivatives in the normalised time
    ``s = t / T``, rad / unit s^r, and kg) is ``y_ra = sum_{i >= r} c_ia z_ia
    x^(i-r) / (i-r)!`` and ``m = c_0 z_0``; with unit scales ``z`` holds the
    piece's own derivatives at its left knot (:meth:`FlatTranscription.dense_rows`).
    Rows: cube ``(p_k - p_dk) / R_p`` (tracking), the tool's orientation
    (with ``orientation``: :func:`dlcc.model.orientation.orientation_point_rows`,
    ``R_d`` the desired frame's 9 entries column by column, ``theta_p`` rad),
    torque-speed lines, torque caps ``u / u_max``, the drives' gear peak torque
    and gear input speed (where rated, each over its rating), joint limits
    ``(q - centre) / half range`` (``limits``, rad or m per joint, None where
    there is none); every row within ``[-1, 1]``.
    The Jacobian is in ``z`` and the Hessian is its upper triangle, so that
    the NLP only scatters them into the interval's columns. All rows but the
    joint limits go through the flatness inverse: their functions are built
    (and compiled, :func:`compiled_function`) once per model and row structure (gcc
    stops at ``budget``'s deadline). The joint limits are linear in ``z`` and
    are appended around those functions, in increasing joint order, so that
    adding a joint's limit rows compiles nothing. Returns the three functions,
    the row layout ``(kind, joint)``, the rows again as a plain (uncompiled)
    function, the one CasADi differentiates (for ``lam_p``), and the Jacobian's
    sparsity at a knot (offset 0, where its entries in the higher
    derivatives vanish: :func:`_at_knot`).
    """
    fn, jac, hess, layout, plain, knot = inverse_rows(model, mode, cube_axes, line_joints, cap, budget, orientation)
    joints = [j for j, lim in enumerate(limits or ()) if lim is not None]
    if not joints:
        return fn, jac, hess, layout, plain, knot
    n = model.n
    centre = np.array([0.5 * (limits[j][0] + limits[j][1]) for j in joints])
    half = np.array([0.5 * (limits[j][1] - limits[j][0]) for j in joints])
    z, x, c = (ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(3))
    limit_rows = (_local_y(z, x, c, n)[joints] - ca.DM(centre)) / ca.DM(half)
    limit_jac = ca.jacobian(limit_rows, z)
    limit_fn = ca.Function("flat_limits", [z, x, c], [limit_rows, limit_jac])
    knot = ca.vertcat(knot, _at_knot(limit_jac, x))
    args = [ca.MX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
    limit_rows, limit_jac = limit_fn(*args[:3])
    lam = ca.MX.sym("lam", fn.size1_out(0) + len(joints))
    nr = fn.size1_out(0)
    functions = (
        ca.Function("flat_point", args, [ca.vertcat(fn(*args), limit_rows)]),
        ca.Function("flat_point_jac", args, [ca.vertcat(jac(*args), limit_jac)]),
        ca.Function("flat_point_hess", args + [lam], [hess(*args, lam[:nr])]),
    )
    return (
        *functions,
        layout + [("joint-limit", j) for j in joints],
        ca.Function("flat_point_plain", args, [ca.vertcat(plain(*args), limit_rows)]),
        knot,
    )


def inverse_rows(model, mode, cube_axes, line_joints, cap, budget=UNLIMITED, orientation=None):
    """The rows of :func:`point_functions` that go through the flatness inverse (cube,
    orientation, torque-speed lines, torque caps, gear peak and input speed), their Jacobian and Hessian (compiled where
    :func:`compiled_function` compiles), the layout, the plain rows and the Jacobian's
    sparsity at a knot, cached per model and row structure."""
    key = (id(model), mode, cube_axes, line_joints, tuple(np.nan_to_num(cap, nan=-1.0)), JIT, orientation)
    found = _POINTS.get(key)
    if found is not None and found[0] is model:
        return found[1]
    n, ne = model.n, model.ne
    y = ca.SX.sym("y", 5 * n + 1)
    duration = ca.SX.sym("T")
    ks = ca.SX.sym("k", ne)
    tss = ca.SX.sym("ts", n)
    w0s = ca.SX.sym("w0", n)
    pd = ca.SX.sym("pd", 3)
    rps = ca.SX.sym("rp")
    rd = ca.SX.sym("rd", 9)
    thp = ca.SX.sym("thp")
    d = [y[r * n : (r + 1) * n] / duration**r for r in range(5)]
    _, w_sx, u_sx, wd_sx = flat_inverse(model)(*d, y[5 * n], ks)
    rows, layout = [], []
    if mode == "tracking":
        tool = model.tool_position(d[0])
        for axis in cube_axes:
            rows.append((tool[axis] - pd[axis]) / rps)
            layout.append(("cube", None))
    if orientation is not None:
        rows.append(orientation_point_rows(model, d[0], rd, thp))
        layout.append(("orientation", None))
    for j in line_joints:
        rows.append(u_sx[j] / tss[j] + w_sx[j] / w0s[j])
        layout.append(("torque-speed", j))
    for j in range(n):
        if np.isfinite(cap[j]):
            rows.append(u_sx[j] / cap[j])
            layout.append(("torque-limit", j))
    if model.ratings.any:
        tau_out = gear_torque(u_sx, w_sx, wd_sx, ca.DM(model.rotor_inertia), ca.DM(model.friction))
        for kind in INSTANT_KINDS:
            for j in model.ratings.joints(kind):
                value = tau_out[j] if kind == "gear-peak" else w_sx[j]
                rows.append(value / float(model.ratings.limits(kind)[j]))
                layout.append((kind, j))
    rows = ca.vertcat(*rows) if rows else ca.SX(0, 1)
    lam = ca.SX.sym("lam", rows.numel())
    in_y = ca.Function(
        "flat_point_y",
        [y, duration, ks, tss, w0s, pd, rps, rd, thp, lam],
        [rows, ca.jacobian(rows, y), ca.hessian(ca.dot(lam, rows), y)[0]],
    )
    # y of the interval's variables (linear); the derivatives in z by the chain rule, as sparse
    # products (CasADi's own Hessian in z has three times the instructions on the PUMA 560)
    z = ca.SX.sym("z", 6 * n + 1)
    x = ca.SX.sym("x")
    c = ca.SX.sym("c", 6 * n + 1)
    y_z = _local_y(z, x, c, n)
    basis = ca.jacobian(y_z, z)
    rows_z, jac_y, hess_y = in_y(y_z, duration, ks, tss, w0s, pd, rps, rd, thp, lam)
    args = [z, x, c, duration, ks, tss, w0s, pd, rps, rd, thp]
    jac_z = ca.mtimes(jac_y, basis)
    outputs = (
        ("flat_point", args, rows_z),
        ("flat_point_jac", args, jac_z),
        ("flat_point_hess", args + [lam], ca.triu(ca.mtimes(basis.T, ca.mtimes(hess_y, basis)))),
    )
    functions = tuple(compiled_function(name, inputs, out, budget) for name, inputs, out in outputs)
    if len(_POINTS) > 16:
        _POINTS.clear()
    _POINTS[key] = (model, (*functions, layout, ca.Function("flat_point_plain", args, [rows_z]), _at_knot(jac_z, x)))
    return _POINTS[key][1]


def cycle_functions(model, budget=UNLIMITED):
    """One quadrature point's contributions to the cycle rules, in its interval's variables.

    Inputs ``(z, x, c, T, k)`` as :func:`point_functions`; outputs, per joint with a
    thermal rating ``u_j^2`` and per joint with a gear average rating ``|tau_out,j|^3``
    (:data:`dlcc.model.drives.CYCLE_KINDS` order; N^2 m^2, N^3 m^3), through the flatness
    inverse (``tau_out = u - J_r w' - B w``). Returns the rows, their Jacobian in ``z``
    and their Lagrangian's Hessian (upper triangle; a fourth input ``lam``), compiled
    where :func:`compiled_function` compiles, the plain rows (for ``lam_p``), the layout
    ``(kind, joint)`` and the Jacobian's sparsity at a knot. Cached per model.
    """
    key = ("cycle", id(model), JIT)
    found = _POINTS.get(key)
    if found is not None and found[0] is model:
        return found[1]
    n, ne = model.n, model.ne
    y = ca.SX.sym("y", 5 * n + 1)
    duration = ca.SX.sym("T")
    ks = ca.SX.sym("k", ne)
    d = [y[r * n : (r + 1) * n] / duration**r for r in range(5)]
    _, speed, torque, acceleration = flat_inverse(model)(*d, y[5 * n], ks)
    tau_out = gear_torque(torque, speed, acceleration, ca.DM(model.rotor_inertia), ca.DM(model.friction))
    rows, layout = [], []
    for kind in CYCLE_KINDS:
        for j in model.ratings.joints(kind):
            rows.append(torque[j] ** 2 if kind == "thermal" else ca.fabs(tau_out[j]) ** 3)
            layout.append((kind, j))
    rows = ca.vertcat(*rows)
    lam = ca.SX.sym("lam", rows.numel())
    in_y = ca.Function(
        "flat_cycle_y", [y, duration, ks, lam], [rows, ca.jacobian(rows, y), ca.hessian(ca.dot(lam, rows), y)[0]]
    )
    z = ca.SX.sym("z", 6 * n + 1)
    x = ca.SX.sym("x")
    c = ca.SX.sym("c", 6 * n + 1)
    y_z = _local_y(z, x, c, n)
    basis = ca.jacobian(y_z, z)
    rows_z, jac_y, hess_y = in_y(y_z, duration, ks, lam)
    args = [z, x, c, duration, ks]
    jac_z = ca.mtimes(jac_y, basis)
    outputs = (
        ("flat_cycle", args, rows_z),
        ("flat_cycle_jac", args, jac_z),
        ("flat_cycle_hess", args + [lam], ca.triu(ca.mtimes(basis.T, ca.mtimes(hess_y, basis)))),
    )
    functions = tuple(compiled_function(name, inputs, out, budget) for name, inputs, out in outputs)
    _POINTS[key] = (model, (*functions, ca.Function("flat_cycle_plain", args, [rows_z]), layout, _at_knot(jac_z, x)))
    return _POINTS[key][1]


def _at_knot(jacobian, x) -> ca.Sparsity:
    """The sparsity of ``jacobian`` (SX, in ``z``) at offset ``x = 0``: at a knot the point's
    ``y_r`` holds ``D_r`` alone, so its other entries vanish there."""
    return ca.sparsify(ca.substitute(jacobian, x, ca.SX(0.0))).sparsity()


def _local_y(z, x, c, n: int):
    """``y = (q, q', .., q'''', m)`` (SX) of a check point from its interval's variables ``z``,
    their scales ``c`` and its offset ``x`` (:func:`point_functions`)."""
    scaled = z * c
    taylor = [1.0] + [x**p / math.factorial(p) for p in range(1, DEGREE + 1)]
    return ca.vertcat(
        *[sum(scaled[1 + i * n : 1 + (i + 1) * n] * taylor[i - r] for i in range(r, DEGREE + 1)) for r in range(5)],
        scaled[0],
    )


def compiled_function(name, inputs, output, budget=UNLIMITED):
    """``ca.Function`` of ``output``, compiled when a C compiler is on the path.

    Compiled with ``-O1`` once per machine into the on-disk cache
    (:mod:`dlcc.solvers.collocation.flat.compiled`); where that fails, by CasADi's
    JIT once per process, ``-O1`` up to :data:`JIT_INSTRUCTIONS` and ``-O0``
    above (gcc compiles it three to four times faster). Nothing above
    :data:`JIT_MAX_INSTRUCTIONS` instructions is compiled. A compiled function
    is only evaluated, never differentiated. Past ``budget``'s deadline gcc
    raises :class:`dlcc.budget.TimeLimit` (and completes the cache in the
    background). ``-O1`` is the trade-off on the PUMA 560's check-point
    Hessian: ``-O0`` evaluates it about three times more slowly, ``-O2`` no
    faster after ten times the gcc time.
    """
    global _JIT_DIRECTORY
    plain = ca.Function(name, inputs, [output])
    size = plain.n_instructions()
    if not JIT or size > JIT_MAX_INSTRUCTIONS:
        return plain
    try:
        return compiled(plain, ["-O1"], budget)
    except (RuntimeError, OSError, subprocess.CalledProcessError):
        pass
    if _JIT_DIRECTORY is None:
        _JIT_DIRECTORY = tempfile.mkdtemp(prefix="dlcc_jit_")
    try:
        return ca.Function(
            name,
            inputs,
            [output],
            {
                "jit": True,
                "compiler": "shell",
                "jit_options": {
                    "flags": ["-O1"] if size <= JIT_INSTRUCTIONS else ["-O0"],
                    "verbose": False,
                    "directory": _JIT_DIRECTORY,
                },
            },
        )
    except RuntimeError:
        return plain
