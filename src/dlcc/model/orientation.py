"""The tool's orientation: its angle to a desired frame, the constraint rows, the free-tool check.

The tool frame has the axes of the chain's tip frame (frame n, or ``robot.tip``
of a URDF robot) and its origin at the tool point; its rotation in the world
frame is ``R(q)`` (:attr:`dlcc.model.Model.tool_rotation`, from the same
forward kinematics as the tool point). Its angle to a desired frame ``R_d`` is
the angle of the relative rotation ``R_d^T R``::

    angle = atan2(|vee(R_d^T R - R^T R_d)| / 2, (trace(R_d^T R) - 1) / 2)

(the same as ``arccos((trace - 1) / 2)``, without its loss of digits near 0).
``angle <= theta_p`` is the smooth row ``trace(R_d^T R) >= 1 + 2 cos(theta_p)``
(DESIGN section 13), written scaled (:func:`orientation_row`) as

    (3 - trace(R_d^T R)) / (2 (1 - cos theta_p)) = (1 - cos angle) / (1 - cos theta_p) <= 1,

which is 0 on the desired frame. ``theta_p = 0`` (exact) cannot be imposed so:
the row's gradient vanishes where it holds, and an exact frame at every check
point over-determines a spline. An NLP bounds the angle by
:data:`EXACT_ANGLE` instead (:func:`nlp_bound`) and the verification accepts
:data:`EXACT_TOLERANCE`; exact tracking (``R_p = 0`` too) follows the desired
frames exactly.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

ORIENTATION_WEIGHT = 2.0
"""How much payload a relative tightening of theta_p costs per unit multiplier of the
scaled row, against a cube row's 1: ``d(1 - cos(theta (1 + e)))/(1 - cos theta)/de = 2``
for a small angle (binding compares multipliers as payload per relative tightening), -."""

EXACT_TOLERANCE = 1e-4
"""Verification tolerance of the angle when ``constraints.orientation = 0``, rad."""

EXACT_ANGLE = 5e-5
"""The bound an NLP imposes for ``constraints.orientation = 0``, rad (within :data:`EXACT_TOLERANCE`)."""


def nlp_bound(theta_p) -> float | None:
    """The angle an NLP bounds the tool by for ``constraints.orientation = theta_p`` (rad):
    ``theta_p``, :data:`EXACT_ANGLE` for 0, None when free."""
    if theta_p is None:
        return None
    return float(theta_p) if theta_p > 0 else EXACT_ANGLE


def vee(skew):
    """``(s_32, s_13, s_21)`` of a 3x3 (skew-symmetric) matrix, SX or numpy (..., 3, 3)."""
    if isinstance(skew, (ca.SX, ca.MX, ca.DM)):
        return ca.vertcat(skew[2, 1], skew[0, 2], skew[1, 0])
    return np.stack([skew[..., 2, 1], skew[..., 0, 2], skew[..., 1, 0]], axis=-1)


def angles(desired, actual) -> np.ndarray:
    """Angle between frames, rad: ``desired`` and ``actual`` rotations (K, 3, 3) -> (K,).

    ``atan2(|vee(D^T A - A^T D)| / 2, (trace(D^T A) - 1) / 2)`` in [0, pi].
    """
    relative = np.einsum("kji,kjl->kil", np.asarray(desired, dtype=float), np.asarray(actual, dtype=float))
    sine = 0.5 * np.linalg.norm(vee(relative - np.swapaxes(relative, 1, 2)), axis=-1)
    cosine = 0.5 * (np.trace(relative, axis1=1, axis2=2) - 1.0)
    return np.arctan2(sine, cosine)


def tool_rotations(model, q) -> np.ndarray:
    """``R(q)`` of the tool frame at poses ``q`` (K, n), rad or m: (K, 3, 3)."""
    found = model.__dict__.get("_tool_rotation_columns")
    if found is None:
        q_sx = ca.SX.sym("q", model.n)
        found = ca.Function("tool_rotation_columns", [q_sx], [ca.vec(model.tool_rotation(q_sx).T)])
        model.__dict__["_tool_rotation_columns"] = found
    rows = np.atleast_2d(model.map(found, np.atleast_2d(np.asarray(q, dtype=float))))
    return rows.reshape(-1, 3, 3)


def tool_angles(model, q, desired) -> np.ndarray:
    """Angle of the tool frame at poses ``q`` (K, n) to the frames ``desired`` (K, 3, 3), rad (K,)."""
    return angles(desired, tool_rotations(model, q))


def orientation_row(rotation, desired, theta_p):
    """The scaled row ``(3 - trace(R_d^T R)) / (2 (1 - cos theta_p))`` (SX), ``<= 1`` when
    the angle is at most ``theta_p`` (rad, > 0); ``rotation`` and ``desired`` 3x3 SX,
    ``desired`` may be given as its 9 entries column by column."""
    if desired.shape != (3, 3):
        desired = ca.reshape(desired, 3, 3)
    trace = ca.sum1(ca.sum2(desired * rotation))
    return (3 - trace) / (2 * (1 - ca.cos(theta_p)))


# ----------------------------------------------------------------- numeric kinematics
def _axis_rotation(axis, angle) -> np.ndarray:
    k = np.asarray(axis, dtype=float)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle) * kx + (1.0 - math.cos(angle)) * (kx @ kx)


def frame_jacobian(chain, tool, q) -> np.ndarray:
    """The tool frame's geometric Jacobian ``[J_p; J_w]`` (6, n) in the world frame (numpy).

    ``J_p`` (m per rad, or - per m) moves the tool point ``tool`` (m, frame n),
    ``J_w`` (rad/s per unit joint rate) turns the tool frame: a revolute
    joint turns it about its world axis ``z_i``, ``J_p = z_i x (p - o_i)``;
    a prismatic joint moves it along ``z_i`` and does not turn it.
    """
    rot, pos = np.eye(3), np.zeros(3)
    axes, origins, kinds = [], [], []
    for joint, value in zip(chain.joints, np.asarray(q, dtype=float)):
        r_f, p_f = joint.fixed[:3, :3], joint.fixed[:3, 3]
        pos = pos + rot @ p_f
        rot = rot @ r_f
        axis = rot @ joint.axis
        axes.append(axis)
        origins.append(pos.copy())
        kinds.append(joint.kind)
        if joint.kind == "revolute":
            rot = rot @ _axis_rotation(joint.axis, value + joint.offset)
        else:
            pos = pos + axis * (value + joint.offset)
    tip = chain.tip @ np.append(np.asarray(tool, dtype=float), 1.0)
    point = pos + rot @ tip[:3]
    columns = []
    for axis, origin, kind in zip(axes, origins, kinds):
        if kind == "revolute":
            columns.append(np.concatenate([np.cross(axis, point - origin), axis]))
        else:
            columns.append(np.concatenate([axis, np.zeros(3)]))
    return np.array(columns).T


def sample_poses(chain, limits, count: int = 12, seed: int = 0) -> np.ndarray:
    """``count`` random poses (count, n) within the joint ``limits`` (rad or m, per joint
    ``(lower, upper)`` or None: +-pi rad, +-1 m), reproducible."""
    rng = np.random.default_rng(seed)
    low, high = [], []
    for joint, lim in zip(chain.joints, limits):
        if lim is not None:
            low.append(lim[0])
            high.append(lim[1])
        else:
            span = math.pi if joint.kind == "revolute" else 1.0
            low.append(-span)
            high.append(span)
    return rng.uniform(low, high, size=(count, len(low)))


def _rank(matrix) -> int:
    sigma = np.linalg.svd(matrix, compute_uv=False)
    return int(np.sum(sigma > 1e-9 * max(sigma[0], 1e-300))) if sigma.size else 0


def mobility(chain, tool, limits) -> tuple:
    """``(position rank, frame rank)`` of the arm: the largest ranks of ``J_p`` and of
    ``[J_p; J_w]`` (:func:`frame_jacobian`) over sampled poses (:func:`sample_poses`).

    The tool's orientation is fixed by its position when both are equal: no joint
    motion that keeps the tool point turns the tool.
    """
    position = frame = 0
    for q in sample_poses(chain, limits):
        jac = frame_jacobian(chain, tool, q)
        position = max(position, _rank(jac[:3]))
        frame = max(frame, _rank(jac))
    return position, frame


def orientation_free(chain, tool, limits) -> bool:
    """True for a spatial arm (its tool point moves in 3 directions) whose tool can turn
    while the tool point stays (:func:`mobility`): a wrist, or more than three joints."""
    position, frame = mobility(chain, tool, limits)
    return position == 3 and frame > position


def turning_directions(model, limits) -> np.ndarray:
    """Orthonormal world directions the tool frame can turn about, (3, r): the range of
    ``J_w`` over sampled poses (coordinate axes where the others never turn)."""
    stacked = np.hstack([frame_jacobian(model.chain, model.tool, q)[3:] for q in sample_poses(model.chain, limits)])
    u, sigma, _ = np.linalg.svd(stacked)
    rank = int(np.sum(sigma > 1e-9 * max(sigma[0], 1e-300))) if sigma.size else 0
    zero_rows = np.abs(stacked).max(axis=1) <= 1e-12 * max(np.abs(stacked).max(), 1e-300)
    if int((~zero_rows).sum()) == rank:
        return np.eye(3)[:, ~zero_rows]
    return u[:, :rank]


def angular_jacobian(model) -> ca.Function:
    """``q -> J_w`` (3, n): the tool frame's angular velocity in the world frame per joint rate,
    ``J_w[:, i] = vee(dR/dq_i R^T)`` (rad per rad; zero columns for prismatic joints)."""
    found = model.__dict__.get("_angular_jacobian")
    if found is None:
        q = ca.SX.sym("q", model.n)
        rotation = model.tool_rotation(q)
        columns = ca.jacobian(ca.vec(rotation), q)
        jac = ca.horzcat(*[vee(ca.reshape(columns[:, i], 3, 3) @ rotation.T) for i in range(model.n)])
        found = model.__dict__["_angular_jacobian"] = ca.Function("angular_jacobian", [q], [jac])
    return found


def rotation_error(rotation, target):
    """``vee(R_t R^T - R R_t^T) / 2`` (SX): the world-frame rotation that turns ``rotation``
    toward ``target``, ``sin(angle)`` times the axis."""
    relative = target @ rotation.T
    return 0.5 * vee(relative - relative.T)


def orientation_point_rows(model, q, desired, theta_p):
    """The orientation row of one point (SX, :func:`orientation_row`, within ``[-1, 1]``):
    ``q`` the point's joint positions, ``desired`` the 9 entries of ``R_d`` column by
    column, ``theta_p`` the bound, rad (> 0, :func:`nlp_bound`)."""
    return orientation_row(model.tool_rotation(q), desired, theta_p)


def orientation_tolerance(theta_p: float, cube_tolerance: float) -> float:
    """How far a verified angle may pass ``theta_p``: ``cube_tolerance theta_p`` (rad), or
    :data:`EXACT_TOLERANCE` for ``theta_p = 0``."""
    return cube_tolerance * theta_p if theta_p > 0 else EXACT_TOLERANCE


def orientation_report(model, path, t, q, theta_p, cube_tolerance: float) -> tuple:
    """The tool's angle along a motion and how it meets ``theta_p``.

    Parameters
    ----------
    model : dlcc.model.Model
    path : the desired motion (its ``rotation_desired``)
    t : numpy.ndarray (K,)
        Times, s.
    q : numpy.ndarray (K, n)
        Joint positions at ``t`` (re-integrated or planned), rad or m.
    theta_p : float or None
        ``constraints.orientation``, rad (None: free).
    cube_tolerance : float
        ``solver.cube_tolerance``: the verified angle may reach ``(1 + tol) theta_p``.

    Returns
    -------
    fields : dict
        ``max_orientation_angle_rad`` (the worst angle to ``R_d``),
        ``max_orientation_angle_time_s`` and, with ``theta_p``,
        ``max_orientation_violation_rad`` (its excess over ``theta_p``) and
        ``orientation_bound_rad``.
    angle : numpy.ndarray (K,)
        The angle at every time, rad.
    ratio : numpy.ndarray (K,)
        Excess over ``theta_p`` divided by its tolerance (:func:`orientation_tolerance`);
        zeros when free.
    """
    t = np.asarray(t, dtype=float)
    angle = tool_angles(model, q, np.asarray(path.rotation_desired(t), dtype=float).reshape(-1, 3, 3))
    k = int(np.argmax(angle))
    fields = {"max_orientation_angle_rad": float(angle[k]), "max_orientation_angle_time_s": float(t[k])}
    if theta_p is None:
        return fields, angle, np.zeros(t.size)
    excess = np.maximum(angle - theta_p, 0.0)
    fields.update(max_orientation_violation_rad=float(excess.max()), orientation_bound_rad=float(theta_p))
    return fields, angle, excess / orientation_tolerance(theta_p, cube_tolerance)


def angle_entry(problem, model, path, t, q) -> dict:
    """``{"tool_angle": angle (K,), rad}`` of a result's trajectory at ``t`` (s) for the joint
    positions ``q`` (K, n) with ``constraints.orientation`` set; ``{}`` without it."""
    if problem.constraints.orientation is None or q is None or len(t) == 0:
        return {}
    t = np.asarray(t, dtype=float)
    return {"tool_angle": tool_angles(model, q, np.asarray(path.rotation_desired(t)).reshape(-1, 3, 3))}
