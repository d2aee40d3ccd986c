"""Desired motions and inverse kinematics.

A :class:`Path` gives the joint positions ``q(t)`` (rad, or m for prismatic
joints) and their first four time derivatives, and the desired tool point
``p_d(t)`` (m, world frame of :attr:`dlcc.model.Model.tool_position`) and its
first four derivatives. Every derivative is exact: closed form, or symbolic
differentiation (CasADi) of the law that defines the path; nothing is
approximated by finite differences.

Joint space (``space = "joint"``)
    Quintic rest-to-rest ``q(t) = q_s + (q_g - q_s) s(t / T)`` with
    ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` (zero velocity and acceleration
    at both ends). ``p_d(t)`` is the forward kinematics of ``q(t)``.

Task space (``space = "task"``)
    ``shape = "polynomial"``: ``p_d = (sum x_k t^k, sum y_k t^k, sum z_k t^k)``;
    ``"line"``: ``p_d = from + (to - from) s(t)``; ``"circle"``:
    ``p_d = c + R (cos phi e_1 + sin phi e_2)``, ``phi = start_angle + 2 pi turns s(t)``,
    where ``e_1`` is world x projected onto the circle plane (world y when the
    normal is along x) and ``e_2 = n x e_1``, so the motion turns
    counter-clockwise about the normal. The time law ``s`` is the quintic above
    (``timing = "quintic"``) or ``s = t / T`` (``"linear"``). With no shape
    (point-to-point mode) the path is the line from ``start`` to ``goal``.
    The desired tool frame ``R_d`` is held: ``trajectory.orientation = "start"``
    (the default) holds the start pose's, ``{ rpy = [r, p, y] }`` the frame
    ``Rz(y) Ry(p) Rx(r)`` (world frame). Joint-space paths take ``R_d(t) = R(q(t))``.

Inverse kinematics
    Task directions the arm cannot move in at all (directions orthogonal to
    the range of ``J(q)`` for every ``q``, found from the Jacobian at sampled
    poses; e.g. z for a planar arm in the xy-plane) are dropped: ``P`` is an
    orthonormal basis of the remaining ``r`` directions and ``J_r = P^T J``.
    The desired path must be constant along the dropped directions, at the
    arm's value, or it is out of reach.

    A planar 2R arm (two revolute joints, ``alpha_1 = 0``) uses the closed
    form :func:`analytic_ik_2r`, elbow branch from the sign of the elbow angle
    of ``ik_seed``. Any other chain (including the redundant planar 3R, whose
    schema has no tool-orientation field) follows the minimum-norm
    resolved-rate law (the first seed's eq. 2)::

        q' = J_r^+(q) P^T p_d'(t),    J_r^+ = J_r^T (J_r J_r^T)^-1

    integrated (DOP853, rtol = atol = 1e-12, with a small closed-loop term that
    vanishes on the path) from the pose reached by damped least squares from
    ``ik_seed``; every evaluation is then projected onto ``p(q) = p_d`` by
    minimum-norm Newton steps. In both cases ``q'`` is the law above and
    ``q''``, ``q'''``, ``q''''`` are its exact symbolic time derivatives, e.g.
    ``q'' = d/dt [J_r^+(q) P^T p_d'] = (d J_r^+ P^T p_d' / dq) q' + J_r^+ P^T p_d''``.
    :func:`analytic_ik_3r` gives the planar 3R closed form for a given tool
    orientation.

    With ``constraints.orientation`` or ``trajectory.orientation`` set, an arm
    that can hold the tool frame ``R_d`` besides the tool point (the stacked
    Jacobian ``[P^T J_p; B^T J_w]`` has full row rank, ``B`` the directions
    the tool turns about, e.g. any six-joint wrist arm or the planar 3R) has the
    held frame as task rows too: the law above with ``J_r = [P^T J_p; B^T J_w]``
    and a zero angular velocity, Newton steps on ``[P^T (p_d - p); B^T e]``,
    ``e = vee(R_d R^T - R R_d^T) / 2``. Any other arm's IK follows the tool
    point only (its frame may then leave ``R_d``; the solvers report the angle).

Errors (:class:`dlcc.problem.ProblemError`): a point out of reach, a
singular pose on the path (``sigma_min / sigma_max`` of ``J_r`` below
:data:`SINGULAR_TOLERANCE`) and a joint-limit violation name the time (s) and
the tool point (m).

Outside ``[0, T]`` a path holds its nearest end point at rest (all
derivatives zero).
"""

from __future__ import annotations

import numpy as np

from dlcc.model import build_model
from dlcc.problem import ProblemError
from dlcc.trajectory.ik import analytic_ik_2r, analytic_ik_3r
from dlcc.trajectory.paths import REACH_TOLERANCE, SINGULAR_TOLERANCE, JointPath, Path, _number, quintic
from dlcc.trajectory.task import TaskPath

__all__ = [
    "REACH_TOLERANCE",
    "SINGULAR_TOLERANCE",
    "JointPath",
    "Path",
    "TaskPath",
    "analytic_ik_2r",
    "analytic_ik_3r",
    "build_path",
    "quintic",
]

_CACHE: dict = {}


def _joint_path(problem, model) -> JointPath:
    trajectory = problem.trajectory
    label = problem.source or problem.name
    n = model.n
    poses = {}
    for key in ("start", "goal"):
        value = getattr(trajectory, key)
        if value is None:
            raise ProblemError(f"{label}: trajectory.{key}: missing for space = 'joint'")
        pose = np.asarray(value, dtype=float).ravel()
        if pose.shape != (n,):
            raise ProblemError(f"{label}: trajectory.{key}: must have {n} entries, rad or m (got {list(pose)})")
        for i, joint in enumerate(problem.robot.joints):
            if joint.limits is not None and not joint.limits[0] <= pose[i] <= joint.limits[1]:
                raise ProblemError(
                    f"{label}: trajectory.{key}[{i}]: outside "
                    f"{problem.robot.limits_name(i)} "
                    f"[{_number(joint.limits[0])}, {_number(joint.limits[1])}] "
                    f"(got {_number(pose[i])})"
                )
        poses[key] = pose
    return JointPath(model, trajectory.duration, poses["start"], poses["goal"])


def build_path(problem, model=None, *, singular_tolerance: float = SINGULAR_TOLERANCE, ik: str = "auto") -> Path:
    """The desired motion of a problem (see the module docstring for the math).

    Parameters
    ----------
    problem : dlcc.problem.Problem
    model : dlcc.model.Model, optional
        Default: ``build_model(problem)``.
    singular_tolerance : float
        Smallest admissible ``sigma_min / sigma_max`` of the task Jacobian
        along a task-space path, -.
    ik : {"auto", "analytic", "numerical"}
        Task space: ``"auto"`` uses the closed form for a planar 2R arm and
        the resolved-rate law otherwise; the other two force one of them.

    Returns
    -------
    Path
        ``JointPath`` or ``TaskPath``; results are cached per robot, tool
        point and trajectory.

    Raises
    ------
    ProblemError
        Missing or malformed trajectory data, a point out of reach, a singular
        pose or a joint-limit violation on the path (naming time, s, and point, m).
    """
    if model is None:
        model = build_model(problem)
    trajectory = problem.trajectory
    if trajectory.duration is None or not trajectory.duration > 0:
        raise ProblemError(
            f"{problem.source or problem.name}: trajectory.duration: must be > 0, s (got {trajectory.duration!r})"
        )
    key = (
        id(model),
        repr(problem.robot),
        repr(problem.payload.tool),
        repr(trajectory),
        problem.constraints.orientation is not None,
        problem.source or problem.name,
        float(singular_tolerance),
        ik,
    )
    path = _CACHE.get(key)
    if path is not None and path.model is model:
        return path
    if trajectory.space == "joint":
        path = _joint_path(problem, model)
    elif trajectory.space == "task":
        path = TaskPath(problem, model, singular_tolerance=singular_tolerance, ik=ik)
    else:
        raise ProblemError(
            f"{problem.source or problem.name}: trajectory.space: must be 'joint' or 'task' (got {trajectory.space!r})"
        )
    if len(_CACHE) > 32:
        _CACHE.clear()
    _CACHE[key] = path
    return path
