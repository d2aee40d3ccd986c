"""Paths in normalised time: the time law, the path protocol and joint-space paths."""

from __future__ import annotations

import casadi as ca
import numpy as np

from dlcc.model.dynamics import time_derivative
from dlcc.model.orientation import tool_rotations

SINGULAR_TOLERANCE = 1e-4
"""Smallest admissible ``sigma_min / sigma_max`` of the task Jacobian ``J_r``, -."""

REACH_TOLERANCE = 1e-9
"""Largest admissible distance between ``p(q)`` and ``p_d``, m."""

_NEWTON_TOLERANCE = 1e-13
_NEWTON_ITERATIONS = 12
_CHECK_SAMPLES = 2001
_UNWRAP_SAMPLES = 2001


# --------------------------------------------------------------------- time law
def quintic(tau):
    """Rest-to-rest quintic ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` and its derivatives.

    Parameters
    ----------
    tau : array_like
        Normalised time ``t / T``, -.

    Returns
    -------
    tuple of 5 numpy.ndarray
        ``s, ds/dtau, ..., d^4 s/dtau^4``; ``s(0) = 0``, ``s(1) = 1``, first
        and second derivatives zero at both ends.
    """
    tau = np.asarray(tau, dtype=float)
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    s1 = 30.0 * tau**2 * (1.0 - tau) ** 2
    s2 = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    s3 = 60.0 * (1.0 - 6.0 * tau + 6.0 * tau**2)
    s4 = 360.0 * (2.0 * tau - 1.0)
    return s, s1, s2, s3, s4


# ----------------------------------------------------------------- analytic IK

_REACH_SUSPECTS = (
    "the keys that usually cause this: robot.joints[i].alpha (rad, not degrees), "
    "robot.joints[i].d (m) and trajectory.ik_seed (the IK branch)"
)
_REACH_SUSPECTS_URDF = (
    "the keys that usually cause this: robot.tip, payload.tool (m, in the tip "
    "frame) and trajectory.ik_seed (the IK branch)"
)


def _reach_suspects(robot) -> str:
    return _REACH_SUSPECTS if robot.urdf is None else _REACH_SUSPECTS_URDF


def _number(value: float) -> str:
    return repr(round(float(value), 6) + 0.0)


def _point(p) -> str:
    return "(" + ", ".join(_number(v) for v in p) + ")"


def _time(t: float) -> str:
    return repr(round(float(t), 6) + 0.0)


# ------------------------------------------------------------------- the path
class Path:
    """A desired motion on ``[0, T]``; arrays have time along axis 0.

    Attributes
    ----------
    duration : float
        Motion time T, s.
    n : int
        Number of joints.
    space : str
        ``"joint"`` or ``"task"``.
    ik : str
        How ``q(t)`` is obtained: ``"quintic"`` (joint space),
        ``"analytic-2r"`` or ``"numerical"``.
    normalized_time : bool
        The path is a function of ``t / T`` (quintic, line, circle): changing
        ``T`` re-times it. False for a polynomial in absolute time ``t``.
    """

    normalized_time = True

    def __init__(self, duration: float, n: int, space: str, ik: str):
        self.duration = float(duration)
        self.n = n
        self.space = space
        self.ik = ik

    def _times(self, t):
        t = np.asarray(t, dtype=float)
        scalar = t.ndim == 0
        t = np.atleast_1d(t).ravel()
        inside = (t >= 0.0) & (t <= self.duration)
        return np.clip(t, 0.0, self.duration), inside, scalar

    @staticmethod
    def _finish(values, inside, scalar):
        values = [np.array(v, dtype=float) for v in values]
        for v in values[1:]:
            v[~inside] = 0.0
        if scalar:
            values = [v[0] for v in values]
        return tuple(values)

    def evaluate(self, t):
        """Joint positions and their first four time derivatives.

        Parameters
        ----------
        t : array_like (K,) or float
            Times, s.

        Returns
        -------
        q, q1, q2, q3, q4 : numpy.ndarray (K, n), or (n,) for a scalar ``t``
            ``q`` in rad (m for prismatic joints), ``q1`` in rad/s, ...,
            ``q4`` in rad/s^4.
        """
        tc, inside, scalar = self._times(t)
        return self._finish(self._joint(tc), inside, scalar)

    def tool_derivatives(self, t):
        """Desired tool point and its first four time derivatives.

        Parameters
        ----------
        t : array_like (K,) or float
            Times, s.

        Returns
        -------
        p, p1, p2, p3, p4 : numpy.ndarray (K, 3), or (3,) for a scalar ``t``
            m, m/s, m/s^2, m/s^3, m/s^4 (world frame).
        """
        tc, inside, scalar = self._times(t)
        return self._finish(self._tool(tc), inside, scalar)

    def tool_desired(self, t):
        """Desired tool point ``p_d(t)``, m: (K, 3), or (3,) for a scalar ``t``."""
        return self.tool_derivatives(t)[0]

    def rotation_desired(self, t):
        """Desired tool frame ``R_d(t)`` in the world frame: (K, 3, 3), or (3, 3) for a scalar ``t``.

        Joint space: the tool frame of the planned joints, ``R(q(t))``; task
        space: the held frame (:class:`dlcc.trajectory.TaskPath`). Outside
        ``[0, T]`` the nearest end's.
        """
        tc, _, scalar = self._times(t)
        rotations = self._rotation(tc)
        return rotations[0] if scalar else rotations

    def q_samples(self, nodes: int):
        """Joint positions on a uniform grid that includes both ends.

        Parameters
        ----------
        nodes : int
            Number of grid points (>= 2).

        Returns
        -------
        t : numpy.ndarray (nodes,)
            ``linspace(0, T, nodes)``, s.
        q : numpy.ndarray (nodes, n)
            rad or m.
        """
        if nodes < 2:
            raise ValueError(f"nodes must be at least 2 (got {nodes})")
        t = np.linspace(0.0, self.duration, int(nodes))
        return t, self.evaluate(t)[0]

    def start_pose(self) -> np.ndarray:
        """``q(0)``, rad or m (n,)."""
        return self.evaluate(0.0)[0]

    def _joint(self, tc):
        raise NotImplementedError

    def _tool(self, tc):
        raise NotImplementedError

    def _rotation(self, tc):
        raise NotImplementedError


def _forward_rates(model) -> ca.Function:
    """``(q, q1, q2, q3, q4) -> (p, p1, p2, p3, p4)``: tool point derivatives by the chain rule."""
    n = model.n
    q, q1, q2, q3, q4 = (ca.SX.sym(name, n) for name in ("q", "q1", "q2", "q3", "q4"))
    p = model.tool_position(q)
    p1 = ca.jtimes(p, q, q1)
    p2 = time_derivative(p1, [q, q1], [q1, q2])
    p3 = time_derivative(p2, [q, q1, q2], [q1, q2, q3])
    p4 = time_derivative(p3, [q, q1, q2, q3], [q1, q2, q3, q4])
    return ca.Function("forward_rates", [q, q1, q2, q3, q4], [p, p1, p2, p3, p4])


class JointPath(Path):
    """Quintic rest-to-rest joint motion ``q = q_s + (q_g - q_s) s(t / T)``."""

    def __init__(self, model, duration: float, start, goal):
        super().__init__(duration, model.n, "joint", "quintic")
        self.model = model
        self.start = np.asarray(start, dtype=float)
        self.goal = np.asarray(goal, dtype=float)
        self._rates = _forward_rates(model)

    def _joint(self, tc, orders: int = 5):
        T = self.duration
        s = quintic(tc / T)
        step = self.goal - self.start
        q = self.start + np.outer(s[0], step)
        return (q,) + tuple(np.outer(s[k] / T**k, step) for k in range(1, orders))

    def _tool(self, tc):
        return self.model.map(self._rates, *self._joint(tc))

    def tool_desired(self, t):
        """Desired tool point ``p_d(t) = p(q(t))``, m: (K, 3), or (3,) for a scalar ``t``."""
        tc, _, scalar = self._times(t)
        p = self.model.map(self.model.tool_position, self._joint(tc, 1)[0])
        return p[0] if scalar else p

    def _rotation(self, tc):
        return tool_rotations(self.model, self._joint(tc, 1)[0])


# ------------------------------------------------------------ desired tool path
