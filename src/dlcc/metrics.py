"""Validation metrics for simulated or measured runs.

Every function takes plain numpy arrays with time (or the repetition index)
along axis 0 and returns floats or numpy arrays. Units follow the inputs: the
formulas below state them for positions in m, angles in rad, torques in N m and
times in s (prismatic joints: N and m/s instead of N m and rad/s).

Sources:

- ISO 9283 pose accuracy and repeatability, as written in Korayem & Heidari
  (2009), eqs. (14)-(17);
- maximum absolute error, sum of squared errors and its variation, the same
  paper's eqs. (18)-(20) (reconstructed, see :func:`sse_variation`);
- mean square error of the tool path, torque deviation between two models,
  actuator energy and jerk-based smoothness, the 3-link validation study
  (second seed document, section 3.1.5-3.1.6).
"""

from __future__ import annotations

import numpy as np


def _points(values, name: str) -> np.ndarray:
    """``values`` as a float array of shape (K, d): one row per sample."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] == 0:
        raise ValueError(f"{name}: expected an array of shape (K,) or (K, d) with K >= 1, got shape {np.shape(values)}")
    return arr


def _pair(actual, desired, names=("actual", "desired")):
    """Two sample arrays of identical shape (K, d)."""
    a = _points(actual, names[0])
    b = _points(desired, names[1])
    if a.shape != b.shape:
        raise ValueError(f"{names[0]} and {names[1]} differ in shape: {a.shape} vs {b.shape}")
    return a, b


def _time(t, count: int) -> np.ndarray:
    """Sample times as a strictly increasing float array of length ``count``."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.shape[0] != count:
        raise ValueError(f"t: expected shape ({count},), got {t.shape}")
    if count < 2:
        raise ValueError("t: at least 2 samples are needed to integrate")
    if np.any(np.diff(t) <= 0.0):
        raise ValueError("t: sample times must be strictly increasing")
    return t


def _trapezoid(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Trapezoid rule along axis 0: ``sum_k (y_k + y_{k+1}) (t_{k+1} - t_k) / 2``."""
    dt = np.diff(t)
    return 0.5 * np.tensordot(dt, y[1:] + y[:-1], axes=(0, 0))


# ----------------------------------------------------------------- ISO 9283


def barycentre(attained) -> np.ndarray:
    """Barycentre of n attained positions of one commanded pose.

    ``x_bar = (1/n) sum_j x_j`` (and likewise for y and z), Korayem & Heidari
    (2009) eq. (15).

    Parameters
    ----------
    attained : array_like, shape (n, d)
        Attained positions ``x_j`` of n repetitions, m (d = 3, or 2 for a
        planar arm).

    Returns
    -------
    numpy.ndarray, shape (d,)
        Barycentre, m.
    """
    return _points(attained, "attained").mean(axis=0)


def pose_accuracy_axes(attained, commanded) -> np.ndarray:
    """Per-axis ISO 9283 pose accuracy ``AP_x, AP_y, AP_z``.

    ``AP_x = x_bar - x_c``, ``AP_y = y_bar - y_c``, ``AP_z = z_bar - z_c``:
    the signed offset of the barycentre of the attained positions from the
    commanded position, axis by axis.

    Parameters
    ----------
    attained : array_like, shape (n, d)
        Attained positions of n repetitions, m.
    commanded : array_like, shape (d,)
        Commanded position ``(x_c, y_c, z_c)``, m.

    Returns
    -------
    numpy.ndarray, shape (d,)
        Signed per-axis pose accuracy, m.
    """
    centre = barycentre(attained)
    target = np.asarray(commanded, dtype=float).reshape(-1)
    if target.shape != centre.shape:
        raise ValueError(f"commanded: expected shape {centre.shape}, got {target.shape}")
    return centre - target


def pose_accuracy(attained, commanded) -> float:
    """ISO 9283 pose accuracy ``AP``.

    ``AP = sqrt((x_bar - x_c)^2 + (y_bar - y_c)^2 + (z_bar - z_c)^2)``,
    Korayem & Heidari (2009) eq. (14): the distance from the commanded
    position to the barycentre of the attained positions.

    Parameters
    ----------
    attained : array_like, shape (n, d)
        Attained positions of n repetitions, m.
    commanded : array_like, shape (d,)
        Commanded position, m.

    Returns
    -------
    float
        Pose accuracy, m.
    """
    return float(np.linalg.norm(pose_accuracy_axes(attained, commanded)))


def pose_repeatability(attained) -> float:
    """ISO 9283 pose repeatability ``RP``.

    Korayem & Heidari (2009) eqs. (16)-(17)::

        l_j   = ||x_j - x_bar||                      (distance to the barycentre)
        l_bar = (1/n) sum_j l_j
        S_l   = sqrt( sum_j (l_j - l_bar)^2 / (n - 1) )
        RP    = l_bar + 3 S_l

    ``RP`` is the radius of the sphere about the barycentre that holds the
    attained positions.

    Parameters
    ----------
    attained : array_like, shape (n, d)
        Attained positions of n >= 2 repetitions of one commanded pose, m.

    Returns
    -------
    float
        Pose repeatability, m.
    """
    points = _points(attained, "attained")
    if points.shape[0] < 2:
        raise ValueError("attained: pose repeatability needs at least 2 repetitions")
    distances = np.linalg.norm(points - points.mean(axis=0), axis=1)
    spread = np.std(distances, ddof=1)
    return float(distances.mean() + 3.0 * spread)


# ------------------------------------------------------------ path errors


def path_errors(actual, desired, norm: str = "euclidean") -> np.ndarray:
    """Error size at every sample of a path.

    ``e_k = ||x_k - x_th,k||`` with the Euclidean norm (``norm =
    "euclidean"``) or the largest component (``norm = "inf"``, the measure of
    the accuracy cube of half-edge R_p). For 1-D inputs both are ``|x_k -
    x_th,k|``.

    Parameters
    ----------
    actual, desired : array_like, shape (K,) or (K, d)
        Measured and theoretical (desired) values, m (or rad).
    norm : {"euclidean", "inf"}
        How a vector error is reduced to one number.

    Returns
    -------
    numpy.ndarray, shape (K,)
        Error per sample, same unit as the inputs.
    """
    a, b = _pair(actual, desired)
    diff = a - b
    if norm == "euclidean":
        return np.linalg.norm(diff, axis=1)
    if norm == "inf":
        return np.max(np.abs(diff), axis=1)
    raise ValueError(f"norm: expected 'euclidean' or 'inf', got {norm!r}")


def max_abs_error(actual, desired, norm: str = "euclidean") -> float:
    """Maximum absolute path error ``e_max``.

    ``e_max = max_k ||x_k - x_th,k||``, Korayem & Heidari (2009) eq. (18),
    with the norm of :func:`path_errors` for vector-valued samples.

    Parameters
    ----------
    actual, desired : array_like, shape (K,) or (K, d)
        Measured and theoretical values, m (or rad).
    norm : {"euclidean", "inf"}
        Norm of a vector error.

    Returns
    -------
    float
        Maximum error, same unit as the inputs.
    """
    return float(np.max(path_errors(actual, desired, norm)))


def sse(actual, desired) -> float:
    """Sum of squared errors of a path.

    ``SSE = sum_k ||x_k - x_th,k||^2`` (the squares of every component),
    Korayem & Heidari (2009) eq. (19).

    Parameters
    ----------
    actual, desired : array_like, shape (K,) or (K, d)
        Measured and theoretical values, m.

    Returns
    -------
    float
        SSE, m^2.
    """
    a, b = _pair(actual, desired)
    return float(np.sum((a - b) ** 2))


def sse_variation(actual, desired) -> float:
    """ "Variation" of a path: the SSE per residual degree of freedom.

    ``Variation = SSE / (n_k - 2)``, with ``n_k`` the number of samples
    (Korayem & Heidari 2009, eq. 20). The printed equation is garbled; only
    ``SSE``, ``n_k`` and a ``2`` survive. This reading (the residual variance of
    a regression, without a square root) is chosen because it matches the
    magnitudes the paper reports: variations of 0.001-0.006 next to maximum
    errors of 0.02-0.16 m, i.e. m^2 rather than m.

    Parameters
    ----------
    actual, desired : array_like, shape (K,) or (K, d), K >= 3
        Measured and theoretical values, m.

    Returns
    -------
    float
        Variation, m^2.
    """
    a, b = _pair(actual, desired)
    count = a.shape[0]
    if count < 3:
        raise ValueError("actual: the variation SSE / (n_k - 2) needs at least 3 samples")
    return float(np.sum((a - b) ** 2)) / (count - 2)


def mse(actual, desired) -> float:
    """Mean square error of a tool path.

    ``MSE = (1/K) sum_k ||p_k - p_d,k||^2``: the mean over samples of the
    squared Euclidean distance between attained and desired tool points (the
    second seed's trajectory-accuracy measure). Averaging over samples only,
    not over coordinates, keeps the value the same whether a planar path is
    given with 2 or with 3 coordinates.

    Parameters
    ----------
    actual, desired : array_like, shape (K,) or (K, d)
        Attained and desired tool positions, m.

    Returns
    -------
    float
        MSE, m^2.
    """
    a, b = _pair(actual, desired)
    return float(np.mean(np.sum((a - b) ** 2, axis=1)))


# ---------------------------------------------------------------- torques


def torque_deviation(torque_a, torque_b):
    """Per-joint deviation between the torques of two models.

    With ``e_kj = tau_a,kj - tau_b,kj`` at sample k and joint j::

        max_abs_j = max_k |e_kj|
        rms_j     = sqrt( (1/K) sum_k e_kj^2 )

    The RMS weights every sample equally (use a uniform time grid for a
    time average).

    Parameters
    ----------
    torque_a, torque_b : array_like, shape (K, n) or (K,)
        Joint torques of the two models on the same samples, N m (N for
        prismatic joints).

    Returns
    -------
    max_abs : numpy.ndarray, shape (n,)
        Largest absolute deviation per joint, N m.
    rms : numpy.ndarray, shape (n,)
        Root-mean-square deviation per joint, N m.
    """
    a, b = _pair(torque_a, torque_b, ("torque_a", "torque_b"))
    diff = a - b
    return np.max(np.abs(diff), axis=0), np.sqrt(np.mean(diff**2, axis=0))


# ----------------------------------------------------------------- energy


def _power(t, torque, speed):
    u, w = _pair(torque, speed, ("torque", "speed"))
    return _time(t, u.shape[0]), u * w


def actuator_energy(t, torque, speed, per_joint: bool = False):
    """Energy spent by the actuators, ``E = sum_j int_0^T |u_j w_j| dt``.

    Positive and negative (braking) power both count as spent. The integral
    is the trapezoid rule on the given samples of ``|u_j w_j|``; where the
    power changes sign between two samples the rule slightly overestimates.

    Parameters
    ----------
    t : array_like, shape (K,)
        Sample times, s (strictly increasing, any spacing).
    torque : array_like, shape (K, n) or (K,)
        Motor torques u, N m.
    speed : array_like, shape (K, n) or (K,)
        Motor speeds ``w = theta'`` (joint side), rad/s.
    per_joint : bool
        Return one value per joint instead of the sum.

    Returns
    -------
    float or numpy.ndarray, shape (n,)
        Energy, J.
    """
    times, power = _power(t, torque, speed)
    energy = _trapezoid(np.abs(power), times)
    return energy if per_joint else float(np.sum(energy))


def net_work(t, torque, speed, per_joint: bool = False):
    """Net work done by the actuators, ``W = sum_j int_0^T u_j w_j dt``.

    Trapezoid rule on the given samples of the power ``u_j w_j``. For a
    frictionless arm this is the change of its mechanical energy.

    Parameters
    ----------
    t : array_like, shape (K,)
        Sample times, s (strictly increasing, any spacing).
    torque : array_like, shape (K, n) or (K,)
        Motor torques u, N m.
    speed : array_like, shape (K, n) or (K,)
        Motor speeds ``w = theta'`` (joint side), rad/s.
    per_joint : bool
        Return one value per joint instead of the sum.

    Returns
    -------
    float or numpy.ndarray, shape (n,)
        Work, J.
    """
    times, power = _power(t, torque, speed)
    work = _trapezoid(power, times)
    return work if per_joint else float(np.sum(work))


# ------------------------------------------------------------- smoothness


def third_difference(q, step: float) -> np.ndarray:
    """Jerk from positions on a uniform grid by the third forward difference.

    ``j_k = (q_{k+3} - 3 q_{k+2} + 3 q_{k+1} - q_k) / h^3``, k = 0..K-4. It is
    exact for cubic motion and is centred at ``t_k + 3h/2``, where it is
    second-order accurate.

    Parameters
    ----------
    q : array_like, shape (K,) or (K, n), K >= 4
        Joint positions on a uniform grid, rad.
    step : float
        Grid spacing h, s.

    Returns
    -------
    numpy.ndarray, shape (K - 3, n)
        Jerk at the midpoints ``t_k + 3h/2``, rad/s^3.
    """
    pos = _points(q, "q")
    if pos.shape[0] < 4:
        raise ValueError("q: a third difference needs at least 4 samples")
    if not step > 0.0:
        raise ValueError(f"step: expected a positive grid spacing, s (got {step!r})")
    diff = pos[3:] - 3.0 * pos[2:-1] + 3.0 * pos[1:-2] - pos[:-3]
    return diff / step**3


def jerk_smoothness(t, jerk=None, q=None, per_joint: bool = False, rtol: float = 1e-6):
    """Jerk-based smoothness ``S = sum_j int |q_j'''|^2 dt`` (lower is smoother).

    Give exactly one of ``jerk`` or ``q``:

    - ``jerk``: samples of ``q'''`` at the times ``t`` (any spacing); the
      integral is the trapezoid rule on ``|q'''|^2``;
    - ``q``: positions on a *uniform* grid ``t``; the jerk is the third forward
      difference (:func:`third_difference`), attributed to the midpoints
      ``t_k + 3h/2`` (K - 3 of them), and ``|q'''|^2`` is integrated by the
      trapezoid rule over those midpoints, i.e. over
      ``[t_0 + 3h/2, t_{K-1} - 3h/2]``. The ends (1.5 steps each) are left out
      rather than extrapolated.

    Parameters
    ----------
    t : array_like, shape (K,)
        Sample times, s.
    jerk : array_like, shape (K,) or (K, n), optional
        Jerk ``q'''``, rad/s^3.
    q : array_like, shape (K,) or (K, n), optional
        Joint positions, rad, on the uniform grid ``t`` (K >= 5).
    per_joint : bool
        Return one value per joint instead of the sum.
    rtol : float
        Relative tolerance on the spacing of ``t`` when ``q`` is given.

    Returns
    -------
    float or numpy.ndarray, shape (n,)
        Smoothness, rad^2/s^5.
    """
    if (jerk is None) == (q is None):
        raise ValueError("give exactly one of jerk or q")
    if jerk is not None:
        values = _points(jerk, "jerk")
        times = _time(t, values.shape[0])
    else:
        pos = _points(q, "q")
        times = _time(t, pos.shape[0])
        steps = np.diff(times)
        step = float(np.mean(steps))
        if np.max(np.abs(steps - step)) > rtol * step:
            raise ValueError("t: finite differences of q need a uniform time grid")
        if pos.shape[0] < 5:
            raise ValueError("q: at least 5 samples are needed (2 jerk midpoints)")
        values = third_difference(pos, step)
        times = times[:-3] + 1.5 * step
    total = _trapezoid(values**2, times)
    return total if per_joint else float(np.sum(total))
