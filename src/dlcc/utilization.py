"""Per-axis utilization (DESIGN section 11): how much of each joint's limits a motion uses.

The check robot vendors run on a load (KUKA.Load, ABB RobotLoad), along the
motion: for every joint ``j`` and every limit, the largest share used over the
samples ``t_k``, in %:

* ``envelope``: the torque against the torque-speed line at the motor speed,
  ``u / (tau_s - (tau_s / w_0) w)`` for a positive torque and
  ``u / (-tau_s - (tau_s / w_0) w)`` for a negative one
  (:func:`dlcc.model.envelope.torque_speed_share`);
* ``speed``: ``|w| / w_0``, the motor speed against the no-load speed;
* ``torque_limit``: ``|u| / u_max``, the torque against the cap.

A limit a joint does not have is ``nan`` (shown as ``-``). At the DLCC ``m*``
the binding limit is at 100 %: :func:`attach` puts the table of a solved
result's own motion in ``result["utilization"]``. :func:`utilization` gives it
for any payload on the prescribed path, tracked exactly (the links on the
path, the motors as the flatness inverse of the model says; the rigid inverse
model for a rigid arm), with a verdict: every axis within 100 %, or the
overloaded axes with their limit and instant.

The columns are :data:`COLUMNS`, one :class:`Column` each; another limit is one
more :class:`Column` whose ``evaluate`` returns its share per joint and, where it
has one, the instant. The drive ratings of DESIGN section 12 are four of them
(``nan`` for a joint without the rating):

* ``thermal``: the RMS motor torque over the cycle (the goal pose held after the
  motion) against the rated torque (no instant);
* ``gear_peak``: ``|tau_out|`` against the gear's repeated-peak torque;
* ``gear_average``: the cube mean of ``|tau_out|`` over the cycle against the gear's
  rated torque (no instant);
* ``input_speed``: ``|N w|`` against the gear's maximum input speed.

``tau_out`` is the torque the gear passes to the link (:mod:`dlcc.model.drives`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from dlcc.labels import joint_labels
from dlcc.model import build_model
from dlcc.model.drives import sample_weights, values_of
from dlcc.model.envelope import torque_speed_share
from dlcc.model.flat import motor_motion, require_flat
from dlcc.problem.schema import ProblemError
from dlcc.trajectory import build_path

TOLERANCE = 1e-6
"""A share up to ``1 + TOLERANCE`` is within its limit (rounding at m*), -."""
SAMPLES = 1001
"""Default number of uniform samples of :func:`utilization`, ends included."""


def peak(shares: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per joint the largest share over the samples and its time.

    Parameters
    ----------
    shares : numpy.ndarray (K, n)
        -, ``nan`` where a joint has no such limit.
    t : numpy.ndarray (K,)
        s.

    Returns
    -------
    share, time_s : numpy.ndarray (n,)
        ``nan`` for a joint whose shares are all ``nan``.
    """
    shares = np.asarray(shares, dtype=float)
    t = np.asarray(t, dtype=float)
    given = ~np.all(np.isnan(shares), axis=0)
    filled = np.where(np.isnan(shares), -np.inf, shares)
    index = np.argmax(filled, axis=0)
    n = shares.shape[1]
    share = np.where(given, filled[index, np.arange(n)], np.nan)
    return share, np.where(given, t[index], np.nan)


def _envelope(model, problem, motion):
    return peak(torque_speed_share(motion["u"], motion["w"], model.stall_torque, model.no_load_speed), motion["t"])


def _speed(model, problem, motion):
    with np.errstate(invalid="ignore"):
        return peak(np.abs(motion["w"]) / model.no_load_speed, motion["t"])


def _torque_limit(model, problem, motion):
    with np.errstate(invalid="ignore"):
        return peak(np.abs(motion["u"]) / model.torque_limit, motion["t"])


def _rating_values(model, problem, motion) -> dict:
    """The rating rules' values of the motion (:func:`dlcc.model.drives.values_of`), kept in it."""
    if "rating_values" not in motion:
        n = model.n
        tau = motion.get("tau_out")
        tau = np.full_like(np.asarray(motion["u"], dtype=float), np.nan) if tau is None else tau
        q_goal = motion.get("q_goal")
        hold = (
            np.full(n, np.nan)
            if q_goal is None
            else np.asarray(model.gravity_torque(q_goal, float(motion.get("payload", 0.0)))).ravel()
        )
        t = np.asarray(motion["t"], dtype=float)
        duration = float(t[-1] - t[0])
        motion["rating_values"] = values_of(
            model.ratings,
            sample_weights(t),
            motion["u"],
            tau,
            motion["w"],
            hold,
            problem.trajectory.cycle - duration,
            problem.trajectory.cycle,
        )
    return motion["rating_values"]


def _mean_rating(kind):
    def evaluate(model, problem, motion):
        if not model.ratings.joints(kind):
            return np.full(model.n, np.nan), np.full(model.n, np.nan)
        return _rating_values(model, problem, motion)[kind] / model.ratings.limits(kind), np.full(model.n, np.nan)

    return evaluate


def _peak_rating(kind, key):
    def evaluate(model, problem, motion):
        if not model.ratings.joints(kind):
            return np.full(model.n, np.nan), np.full(model.n, np.nan)
        values = motion.get(key)
        if values is None:
            return np.full(model.n, np.nan), np.full(model.n, np.nan)
        with np.errstate(invalid="ignore"):
            return peak(np.abs(np.asarray(values, dtype=float)) / model.ratings.limits(kind), motion["t"])

    return evaluate


@dataclass(frozen=True)
class Column:
    """One limit of the table.

    Attributes
    ----------
    key : str
        Its name in JSON and in messages (``"envelope"``).
    title : str
        Its header in the text table.
    limit : str
        What 100 % is, for messages (``"its torque-speed envelope"``).
    evaluate : callable
        ``evaluate(model, problem, motion) -> (share (n,), time_s (n,))``: per
        joint the share used (-, ``nan`` where the joint has no such limit)
        and the instant (s, ``nan`` for a share that has none, such as an RMS
        value). ``motion`` holds ``t`` (K,) s and ``q``, ``qd`` (K, n) rad,
        rad/s, the motor torques ``u`` (K, n) N m and the motor speeds ``w``
        (K, n) rad/s (m, m/s, N for prismatic joints), and where the drives have
        ratings the gear output torques ``tau_out`` (K, n) N m, the held pose
        ``q_goal`` (n,) rad and the ``payload`` kg.
    """

    key: str
    title: str
    limit: str
    evaluate: Callable


COLUMNS = (
    Column("envelope", "envelope", "its torque-speed envelope", _envelope),
    Column("speed", "speed", "its no-load speed", _speed),
    Column("torque_limit", "torque cap", "its torque cap", _torque_limit),
)
"""The columns of every utilization table, in order."""

RATING_COLUMNS = (
    Column("thermal", "thermal (RMS)", "its rated (RMS) torque", _mean_rating("thermal")),
    Column("gear_peak", "gear peak", "its gear's peak torque", _peak_rating("gear-peak", "tau_out")),
    Column("gear_average", "gear average", "its gear's rated (average) torque", _mean_rating("gear-average")),
    Column("input_speed", "input speed", "its gear's input speed limit", _peak_rating("gear-input-speed", "w")),
)
"""The columns of the drive ratings (DESIGN section 12), after :data:`COLUMNS` in a table
whose problem has that rating on some joint."""
_RATING_OF_COLUMN = {
    "thermal": "thermal",
    "gear_peak": "gear-peak",
    "gear_average": "gear-average",
    "input_speed": "gear-input-speed",
}


def columns_of(model) -> tuple:
    """:data:`COLUMNS` and the :data:`RATING_COLUMNS` some joint of ``model`` has."""
    return COLUMNS + tuple(c for c in RATING_COLUMNS if model.ratings.joints(_RATING_OF_COLUMN[c.key]))


@dataclass(frozen=True)
class Utilization:
    """The per-axis utilization of one motion with one payload.

    Attributes
    ----------
    problem : str
        Problem name.
    payload_kg : float
        kg.
    motion : str
        Which motion: ``"exact tracking of the prescribed path"`` or the solve's.
    joints : tuple of str
        Joint labels, base to tip.
    columns : tuple of Column
    shares : numpy.ndarray (n, C)
        Largest share per joint and column, - (1 = 100 %; ``nan``: no such limit).
    times : numpy.ndarray (n, C)
        When it occurs, s (``nan``: no instant).
    samples : int
        Number of samples along the motion.
    """

    problem: str
    payload_kg: float
    motion: str
    joints: tuple
    columns: tuple
    shares: np.ndarray
    times: np.ndarray
    samples: int

    def worst(self, joint: int) -> tuple:
        """``(column index, share, time_s)`` of the largest share of ``joint`` (``None`` index
        when the joint has no limit)."""
        row = self.shares[joint]
        if np.all(np.isnan(row)):
            return None, math.nan, math.nan
        c = int(np.nanargmax(row))
        return c, float(row[c]), float(self.times[joint, c])

    def binding(self) -> tuple:
        """``(joint, column index, share, time_s)`` of the largest share of the table."""
        best = (None, None, -math.inf, math.nan)
        for j in range(len(self.joints)):
            c, share, time_s = self.worst(j)
            if c is not None and share > best[2]:
                best = (j, c, share, time_s)
        return best

    def overloaded(self) -> list[dict]:
        """The axes past 100 % (beyond :data:`TOLERANCE`), largest first: one dict per joint with
        ``joint`` (0-based), ``label``, ``limit`` (column key), ``percent`` and ``time_s``."""
        rows = []
        for j, label in enumerate(self.joints):
            c, share, time_s = self.worst(j)
            if c is not None and share > 1.0 + TOLERANCE:
                rows.append(
                    {
                        "joint": j,
                        "label": label,
                        "limit": self.columns[c].key,
                        "percent": 100.0 * share,
                        "time_s": _finite(time_s),
                    }
                )
        return sorted(rows, key=lambda r: -r["percent"])

    @property
    def fits(self) -> bool:
        """True when every axis is within 100 % of every limit."""
        return not self.overloaded()

    def verdict(self) -> str:
        """``"fits: ..."`` (the largest share) or ``"overloaded: ..."`` (each axis past 100 %)."""
        if self.fits:
            j, c, share, time_s = self.binding()
            if j is None:
                return "fits: no axis has a limit"
            return f"fits: every axis within 100 % (largest: {self._share_text(j, c, share, time_s)})"
        parts = [
            self._share_text(
                r["joint"], [col.key for col in self.columns].index(r["limit"]), r["percent"] / 100.0, r["time_s"]
            )
            for r in self.overloaded()
        ]
        return "overloaded: " + "; ".join(parts)

    def _share_text(self, j: int, c: int, share: float, time_s) -> str:
        at = f" at t = {time_s:.4g} s" if time_s is not None and math.isfinite(time_s) else ""
        return f"{self.joints[j]} {_percent(share)} of {self.columns[c].limit}{at}"

    def table(self) -> str:
        """The text table: one row per joint, the largest share of each limit and its instant."""
        head = (
            f"utilization at {self.payload_kg:.6g} kg ({self.motion}, {self.samples} samples): "
            "the largest share of each limit along the motion"
        )
        cells = [("joint",) + tuple(c.title for c in self.columns)]
        for j, label in enumerate(self.joints):
            row = [label]
            for c in range(len(self.columns)):
                share, time_s = self.shares[j, c], self.times[j, c]
                if np.isnan(share):
                    row.append("-")
                    continue
                at = f" at {time_s:.3g} s" if math.isfinite(time_s) else ""
                row.append(_percent(share) + at)
            cells.append(tuple(row))
        widths = [max(len(r[k]) for r in cells) for k in range(len(cells[0]))]
        lines = [head]
        for row in cells:
            lines.append("  " + "  ".join(text.ljust(w) for text, w in zip(row, widths)).rstrip())
        lines.append("verdict: " + self.verdict())
        return "\n".join(lines)

    def summary_line(self) -> str:
        """One line for a result's summary: the most used axis and limit."""
        j, c, share, time_s = self.binding()
        if j is None:
            return "utilized  no axis has a limit"
        return f"utilized  {self._share_text(j, c, share, time_s)} (the most used axis)"

    def to_dict(self) -> dict:
        """JSON-able: ``problem``, ``payload_kg``, ``motion``, ``samples``, ``fits``,
        ``columns`` (key -> what 100 % is), ``joints`` (one dict per joint: ``joint``, and per
        column key ``{"percent", "time_s"}`` or null) and ``overloaded``."""
        joints = []
        for j, label in enumerate(self.joints):
            row = {"joint": label}
            for c, column in enumerate(self.columns):
                share = self.shares[j, c]
                row[column.key] = (
                    None
                    if np.isnan(share)
                    else {"percent": _finite(100.0 * share), "time_s": _finite(self.times[j, c])}
                )
            joints.append(row)
        return {
            "problem": self.problem,
            "payload_kg": _finite(self.payload_kg),
            "motion": self.motion,
            "samples": int(self.samples),
            "fits": bool(self.fits),
            "columns": {c.key: c.limit for c in self.columns},
            "joints": joints,
            "overloaded": self.overloaded(),
        }


def _percent(share: float) -> str:
    return "inf %" if share == math.inf else f"{100.0 * share:.1f} %"


def _finite(value):
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def utilization_of(model, problem, motion: dict, payload: float, description: str, columns=None) -> Utilization:
    """The :class:`Utilization` of a motion (``motion`` as :class:`Column` describes it);
    ``columns`` default :func:`columns_of` the model."""
    columns = columns_of(model) if columns is None else columns
    evaluated = [column.evaluate(model, problem, motion) for column in columns]
    shares = np.stack([share for share, _ in evaluated], axis=1)
    times = np.stack([time_s for _, time_s in evaluated], axis=1)
    return Utilization(
        problem=problem.name,
        payload_kg=float(payload),
        motion=description,
        joints=tuple(joint_labels(problem)),
        columns=tuple(columns),
        shares=shares,
        times=times,
        samples=int(np.asarray(motion["t"]).size),
    )


def utilization(problem, payload: float, samples: int = SAMPLES) -> Utilization:
    """Per-axis utilization of the prescribed motion carrying ``payload`` kg, tracked exactly.

    Parameters
    ----------
    problem : dlcc.Problem
        A tracking problem (its path); the tool follows it exactly (``R_p`` is
        not used).
    payload : float
        kg (>= 0).
    samples : int
        Uniform samples of the motion, ends included (>= 2).

    Returns
    -------
    Utilization
        ``fits`` and ``verdict()`` say whether every axis is within 100 %.

    Raises
    ------
    ProblemError
        A point-to-point problem (no prescribed path), spring damping on an
        elastic joint (the flatness inverse needs none), a negative payload or
        fewer than 2 samples.
    """
    where = f"{problem.source}: " if problem.source else ""
    if not (isinstance(payload, (int, float)) and math.isfinite(payload) and payload >= 0):
        raise ProblemError(f"{where}payload: must be a finite mass >= 0 kg (got {payload!r})")
    if int(samples) < 2:
        raise ProblemError(f"{where}samples: at least 2 (got {samples!r})")
    if problem.solver.mode != "tracking":
        raise ProblemError(
            f"{where}solver.mode: utilization follows the prescribed path, which "
            f"a point-to-point problem does not have (got {problem.solver.mode!r})"
        )
    model = build_model(problem)
    if model.ne:
        require_flat(model, "utilization (exact tracking of the path)", problem.source)
    path = build_path(problem, model)
    t = np.linspace(0.0, float(path.duration), int(samples))
    derivatives = path.evaluate(t)
    motion = motor_motion(model, derivatives, (float(payload),), "elastic" if model.ne else "rigid")
    tau = model.map(model.inverse_dynamics, *derivatives[:3], float(payload)) if model.ratings.any else None
    return utilization_of(
        model,
        problem,
        {
            "t": t,
            "q": derivatives[0],
            "qd": derivatives[1],
            "u": motion["u"][0],
            "w": motion["w"][0],
            "tau_out": tau,
            "q_goal": path.evaluate(float(path.duration))[0],
            "payload": float(payload),
        },
        payload,
        "exact tracking of the prescribed path",
    )


def attach(problem, result) -> None:
    """Put the utilization of a solved result's own motion at m* in ``result["utilization"]``.

    Uses the result's ``trajectory`` (``t``, ``q``, ``qd``, motor torques ``u``
    and motor speeds ``thetad``); nothing for a result that did not succeed or
    carries no motion.
    """
    trajectory = result.get("trajectory") or {}
    if not result.get("success") or any(trajectory.get(k) is None for k in ("t", "u", "thetad")):
        return
    u = np.asarray(trajectory["u"], dtype=float)
    if u.ndim != 2 or u.shape[1] != problem.n:
        return
    motion = {
        "t": np.asarray(trajectory["t"], dtype=float),
        "q": trajectory.get("q"),
        "qd": trajectory.get("qd"),
        "u": u,
        "w": np.asarray(trajectory["thetad"], dtype=float),
        "tau_out": trajectory.get("tau_out"),
        "payload": float(result["payload"]),
    }
    model = build_model(problem)
    if model.ratings.cycle:
        path = build_path(problem, model)
        motion["q_goal"] = path.evaluate(float(path.duration))[0]
    result["utilization"] = utilization_of(
        model, problem, motion, result["payload"], f"the {result.get('method')} solution's motion at m*"
    )
