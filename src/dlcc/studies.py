"""Design studies (DESIGN section 9): the fastest motion and the smallest motors for a payload.

Both studies look for the smallest value of one variable ``x`` at which the capacity
``m*(x)`` reaches the payload ``m`` (kg), and return the verified solve at that value:

* :func:`fastest`: ``x`` is the duration ``T`` (s). Tracking times the given path
  uniformly by ``T`` (``q(t) = Q(t / T)``, see :func:`retimed`); point-to-point
  optimises the free motion at every ``T`` (time-optimal motion with the payload).
* :func:`size_motors`: ``x`` is a common factor ``s`` (-) on some drive fields (stall
  torques, no-load speeds, torque limits, see :func:`scaled_motors`); ``s < 1`` means the
  motors are oversized for the payload.

Pointwise: an exact set, no monotonicity assumed
    Timed by ``T``, the path's derivatives at a sample are ``q^(k) = Q^(k) r^k`` with
    ``r = T_0 / T``. The motor torque is quadratic in the joint rates and the flatness
    inverse adds ``theta''`` (rates up to ``q''''``), so every envelope row
    ``a_u u + a_w w - b`` of the pointwise algorithm, at no load and at ``m``, is a
    polynomial of degree <= 4 in ``r``. With the drive fields scaled by ``s``, ``b`` and
    ``a_w = tau_s / w_0`` scale by ``s``, ``1 / s`` or not at all, so ``s`` times each row
    is a polynomial of degree <= 2 in ``s``. The polynomials are interpolated exactly
    from a few evaluations (and checked at one more); their positive roots split
    ``(0, inf)`` into intervals on which no row changes sign, and the set of values that
    carry ``m`` (every row <= 0 at no load and at ``m``: the pointwise algorithm's own
    condition) is a union of such intervals. The answer is its end: the largest ``r``,
    the smallest ``s``. When the set has several windows, ``m*(x)`` is not monotone; the
    windows are reported (``extra["windows"]``, a warning) and the fastest (smallest)
    one is taken. The accuracy coefficient (``R_p > 0``) comes from simulations: it does
    not depend on the motors, so ``size_motors`` checks it once at the answer; for
    ``fastest`` it may bind above the actuator limit, and then a bracketed search on
    full pointwise solves continues upwards from the actuator limit (it assumes
    ``m*(T)`` increases there, and warns when the evaluated points say otherwise).

Collocation: a bracketed search on verified solves
    Every evaluation is a full, verified :func:`dlcc.solve`, warm-started from the
    nearest evaluated point (for ``fastest`` re-timed to the new duration). The bracket
    ``[lo, hi]`` (``lo`` does not carry, ``hi`` carries) is found by safeguarded Newton
    steps on ``m*(x) - m`` using the NLP's own sensitivity (``trajectory.duration``, or
    the sum of ``value * dm*/dp`` over the scaled fields), else by secant or halving
    steps, and shrunk until ``hi / lo - 1 <= tolerance``; ``hi`` is returned. The search
    assumes ``m*(x)`` increases; the evaluated points are checked and a decrease is a
    warning. For point-to-point it is a theorem: a longer motion can wait at the start
    (held in static equilibrium, which every motion needs anyway) and then run the
    faster one, so ``m*(T)`` is non-decreasing. A solve that fails counts as not
    carrying (its durations are listed in a warning: the answer is then still a
    verified upper bound).

No value carries the payload: ``success = False`` with status
``"no_duration_carries_payload"`` or ``"no_scale_carries_payload"``, and no duration or
scale is reported.
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass, field

import numpy as np

from dlcc.budget import TimeLimit
from dlcc.model import build_model
from dlcc.model.envelope import envelope_rows
from dlcc.model.flat import motor_motion
from dlcc.problem import ProblemError, problem_from_dict
from dlcc.result import DLCCResult
from dlcc.solvers import solve
from dlcc.trajectory import build_path

MOTOR_FIELDS = ("stall_torque", "no_load_speed", "torque_limit")
"""Drive fields :func:`size_motors` may scale."""

EXACT_MARGIN = 1e-7          # the exact answer is moved this far (relative) into the carrying set
CARRY_TOLERANCE = 1e-9       # a capacity this close (relative) below the payload still carries it
MONOTONE_TOLERANCE = 2e-3    # relative drop of m* between evaluated points reported as not monotone
SATURATION = 1e-3            # relative gain of m* per step below which it has stopped growing
COLLOCATION_TOLERANCE = 1e-3
POINTWISE_TOLERANCE = 1e-4   # search on full pointwise solves (accuracy part), relative
MAX_EVALUATIONS = 24
MAX_DURATION_FACTOR = 16.0   # searches on solves go up to this factor of their first duration
MAX_SCALE_FACTOR = 1024.0
FRONT_POINTS = 41            # exact pointwise front drawn from half to twice the answer
NOISE = 1e-9                 # polynomial coefficients below this fraction of a row's largest are zero
_DRIVE_KEY = re.compile(r"^(robot\.joints\[\d+\]\.drive|robot\.drives\.[^.\[\]]+)\.([a-z_]+)$")


class StudyResult(DLCCResult):
    """The verified solve at a study's answer, with the study's own fields.

    Attributes (besides those of :class:`dlcc.result.DLCCResult`)
    ----------------------------------------------------------------
    study : str
        ``"fastest"`` or ``"size_motors"``.
    payload : float
        The payload asked for, kg (``nan`` unless ``success``).
    duration : float
        Duration of the motion, s: the answer of ``fastest`` (``nan`` if none), the
        problem's duration for ``size_motors``.
    scale : float
        ``size_motors``: the common factor on the scaled fields, - (``nan`` if none);
        ``fastest``: 1.
    capacity : float
        m* of the final solve, kg (>= ``payload``).
    evaluations : list of dict
        Every evaluated point in order: ``duration_s`` or ``scale``, ``payload_kg``
        (m* there, ``None`` if the solve failed), ``carries``, ``success``,
        ``status``, ``time_s``, ``exact`` (true for values of the exact pointwise set).
    """

    def __repr__(self) -> str:
        return (f"StudyResult(study={self.get('study')!r}, success={self.get('success')!r}, "
                f"status={self.get('status')!r}, duration={self.get('duration')!r}, "
                f"scale={self.get('scale')!r})")

    def to_dict(self) -> dict:
        """The stable solve keys plus ``study``, ``duration_s``, ``scale``, ``capacity_kg``
        and ``evaluations`` (``scenarios`` too for a problem with scenarios)."""
        out = super().to_dict()
        ok = bool(self.get("success"))
        out["study"] = self.get("study")
        out["duration_s"] = _finite(self.get("duration")) if ok else None
        out["scale"] = _finite(self.get("scale")) if ok else None
        out["capacity_kg"] = _finite(self.get("capacity")) if ok else None
        out["evaluations"] = [{k: (_finite(v) if isinstance(v, float) else v) for k, v in e.items()}
                              for e in self.get("evaluations") or []]
        return out

    def summary(self) -> str:
        """A readable multi-line summary: the study's answer, then the final solve."""
        study = self.get("study")
        lines = [f"study     {study}, payload {self.get('requested_payload', math.nan):.6g} kg"]
        if self.get("success"):
            if study == "fastest":
                lines.append(f"duration  {self['duration']:.6g} s (shortest that carries the payload)")
            else:
                keys = ", ".join(self.get("scaled_keys") or [])
                lines.append(f"scale     {self['scale']:.6g} (smallest common factor on {keys})")
            lines.append(f"capacity  {self.get('capacity', math.nan):.6g} kg at that "
                         f"{'duration' if study == 'fastest' else 'scale'}")
        else:
            lines.append(f"answer    none ({self.get('status')})")
        lines.append(f"searched  {len(self.get('evaluations') or [])} solve(s), "
                     f"{self.get('study_time_s', 0.0):.3g} s")
        return "\n".join(lines) + "\n" + super().summary()


# --------------------------------------------------------------------------- problem variants
def retimed(problem, duration: float):
    """The problem with its path timed uniformly by ``duration`` (s).

    Paths in normalised time (joint quintics, task lines and circles) only need the new
    ``trajectory.duration``; a task polynomial in absolute time gets its coefficients
    rescaled, ``c_k (T_0 / T)^k``, so that ``p_d(t) = P_0(t T_0 / T)`` follows the same
    curve.

    Parameters
    ----------
    problem : dlcc.Problem
    duration : float
        New motion time T, s (> 0).

    Returns
    -------
    dlcc.Problem
    """
    values = {"trajectory.duration": float(duration)}
    trajectory = problem.trajectory
    if trajectory.space == "task" and trajectory.shape == "polynomial":
        ratio = trajectory.duration / float(duration)
        for axis in ("x", "y", "z"):
            coefficients = getattr(trajectory, axis)
            values[f"trajectory.{axis}"] = [c * ratio ** k for k, c in enumerate(coefficients)]
    return problem.with_values(values)


def motor_fields(problem) -> list[str]:
    """Key paths of every stall torque, no-load speed and torque limit the problem sets."""
    model = build_model(problem)
    keys = []
    for drive_key in model.drive_keys:
        for name in MOTOR_FIELDS:
            if problem.get_value(f"{drive_key}.{name}") is not None:
                keys.append(f"{drive_key}.{name}")
    return keys


def check_motor_keys(problem, keys) -> list[str]:
    """Validate the key paths :func:`size_motors` scales (one-line ProblemError otherwise).

    Each must name a stall torque, no-load speed or torque limit that the problem sets,
    ``robot.joints[i].drive.FIELD`` or ``robot.drives.NAME.FIELD``, once.
    """
    label = problem.source or problem.name
    if isinstance(keys, str):
        keys = [keys]
    keys = list(keys)
    if not keys:
        raise ProblemError(f"{label}: scale: name at least one drive field to scale (got nothing)")
    seen = set()
    for key in keys:
        match = _DRIVE_KEY.match(key) if isinstance(key, str) else None
        if match is None or match.group(2) not in MOTOR_FIELDS:
            raise ProblemError(f"{label}: {key}: not a motor field to scale; expected "
                               f"robot.joints[i].drive.FIELD with FIELD one of "
                               f"{', '.join(MOTOR_FIELDS)} (got {key!r})")
        if key in seen:
            raise ProblemError(f"{label}: {key}: named twice (got {key!r})")
        seen.add(key)
        if problem.get_value(key) is None:
            raise ProblemError(f"{label}: {key}: the problem does not set this field, "
                               f"so there is nothing to scale (got nothing)")
    return keys


def scaled_motors(problem, keys, factor: float):
    """The problem with the drive fields ``keys`` multiplied by ``factor`` (-).

    A scenario that sets one of these fields has it multiplied too, so a robust problem
    is scaled consistently.
    """
    factor = float(factor)
    values = {key: factor * float(problem.get_value(key)) for key in keys}
    if not problem.data.get("scenarios"):
        return problem.with_values(values)
    variant = problem.with_values(values)
    data = dict(variant.data)
    data["scenarios"] = [{k: (factor * float(v) if k in values else v) for k, v in table.items()}
                         for table in problem.data["scenarios"]]
    return problem_from_dict(data, source=problem.source,
                             label=problem.source or problem.name)


# --------------------------------------------------------------------------- public studies
def fastest(problem, payload: float, method: str | None = None, *, tolerance: float | None = None,
            initial_guess=None, **solver_options) -> StudyResult:
    """The shortest duration T (s) whose motion still carries ``payload`` kg.

    Parameters
    ----------
    problem : dlcc.Problem
        Tracking: the given path, timed uniformly by ``T``; point-to-point
        (``mode="point-to-point"``): the time-optimal free motion with the payload.
        A problem with ``[[scenarios]]`` is solved robustly at every ``T``.
    payload : float
        Payload, kg (>= 0).
    method : {"collocation", "pointwise"}, optional
        Default: the problem's ``solver.method``.
    tolerance : float, optional
        Relative width of the final bracket on ``T`` for searches on solves (default
        1e-3 for collocation, 1e-4 for pointwise solves); the exact pointwise set needs
        none.
    initial_guess : DLCCResult, optional
        Collocation: a previous result to warm-start the first solve from.
    **solver_options
        Any ``[solver]`` key (``nodes``, ``mode``, ``scheme``, ``inverse_model``, ...).

    Returns
    -------
    StudyResult
        The verified solve at ``T`` with ``duration`` (s), ``capacity`` (kg, m* at
        ``T``, >= ``payload``), ``evaluations`` and, in ``extra``, ``windows`` (the
        exact pointwise sets of durations that carry the payload, s) and
        ``duration_sensitivities`` (collocation: ``dT/dp = -(dm*/dp) / (dm*/dT)``, s
        per unit, by the implicit function theorem). ``success = False`` and status
        ``"no_duration_carries_payload"`` when no duration does, ``"search_failed"``
        when the search did not close its bracket.

    Raises
    ------
    ProblemError
        A negative payload, bad solver options, or a method that does not apply.
    """
    start = time.perf_counter()
    problem, method = _configured(problem, method, solver_options)
    payload = _check_payload(problem, payload)
    study = _Study("fastest", problem, payload, method, deadline=_deadline(problem, start))
    try:
        outcome = _fastest(study, tolerance, initial_guess)
    except TimeLimit:
        outcome = _Outcome("time_limit")
    return study.finish(outcome, start)


def _fastest(study, tolerance, initial_guess) -> "_Outcome":
    problem, payload, method = study.problem, study.payload, study.method
    mode = problem.solver.mode
    t0 = float(problem.trajectory.duration)
    if method == "pointwise":
        if mode != "tracking":
            raise ProblemError(f"{problem.source or problem.name}: solver.mode: pointwise needs a "
                               f"prescribed path (got {mode!r})")
        study.extra["search"] = ("exact set of the pointwise envelope rows, polynomials in 1 / T"
                                 + ("; then a bracketed search on pointwise solves if the accuracy "
                                    "coefficient binds" if _accuracy_applies(problem) else ""))
        outcome = _fastest_pointwise(study, tolerance or POINTWISE_TOLERANCE)
    else:
        bound = _holding_limit(problem, goal=mode == "point-to-point")
        if payload > bound * (1 + CARRY_TOLERANCE):
            study.warnings.append(
                f"the payload exceeds the {bound:.6g} kg the motors can hold at rest at the "
                f"{'start or goal' if mode == 'point-to-point' else 'start'} pose, which every "
                f"motion must do: no duration carries it")
            outcome = _Outcome("no_duration_carries_payload")
        else:
            study.extra["search"] = _search_note(tolerance or COLLOCATION_TOLERANCE, "trajectory.duration")
            if mode == "point-to-point":
                study.extra["search"] += ("; point-to-point: m*(T) is non-decreasing in T (a longer "
                                          "motion may wait at the start), so the bracket is exact")
            outcome = _search(study, lambda x, guess: _solve_at_duration(study, x, guess), t0,
                              tolerance or COLLOCATION_TOLERANCE, upper=MAX_DURATION_FACTOR * t0,
                              lower=t0 / 4096, initial_guess=initial_guess,
                              none_status="no_duration_carries_payload")
    return outcome


def size_motors(problem, payload: float, scale=None, method: str | None = None, *,
                tolerance: float | None = None, initial_guess=None, **solver_options) -> StudyResult:
    """The smallest common factor s on some drive fields whose motors carry ``payload`` kg.

    Parameters
    ----------
    problem : dlcc.Problem
    payload : float
        Payload, kg (>= 0).
    scale : sequence of str, optional
        Key paths of the fields to scale together, each a stall torque, no-load speed
        or torque limit the problem sets (``robot.joints[1].drive.stall_torque``,
        ``robot.drives.NAME.no_load_speed``). Default: all of them
        (:func:`motor_fields`). Scaling a stall torque and its no-load speed together
        widens the envelope at every speed; one of them alone moves the DC line's other
        end the opposite way at some speeds, so ``m*(s)`` need not be monotone (the exact
        pointwise set handles that; collocation warns).
    method : {"collocation", "pointwise"}, optional
    tolerance : float, optional
        Relative width of the final bracket on ``s`` for collocation (default 1e-3).
    initial_guess : DLCCResult, optional
        Collocation warm start of the first solve.
    **solver_options
        Any ``[solver]`` key.

    Returns
    -------
    StudyResult
        The verified solve of the scaled problem with ``scale`` (-), ``capacity``
        (kg), ``binding`` (the constraint that binds at ``s``), ``evaluations``,
        ``scaled_keys`` and, in ``extra``, ``windows`` (pointwise: the exact sets of
        factors that carry the payload) and ``scale_sensitivities`` (collocation:
        ``ds/dp``). ``success = False`` and status ``"no_scale_carries_payload"`` when
        no factor does (e.g. the accuracy cube binds, which no motor changes).

    Raises
    ------
    ProblemError
        A key path that does not name a motor field the problem sets, a negative
        payload, bad solver options.
    """
    start = time.perf_counter()
    problem, method = _configured(problem, method, solver_options)
    payload = _check_payload(problem, payload)
    keys = check_motor_keys(problem, motor_fields(problem) if scale is None else scale)
    study = _Study("size_motors", problem, payload, method, deadline=_deadline(problem, start))
    study.keys = keys
    try:
        if method == "pointwise":
            study.extra["search"] = "exact set of the pointwise envelope rows, s times each a polynomial in s"
            outcome = _size_pointwise(study)
        else:
            study.extra["search"] = _search_note(tolerance or COLLOCATION_TOLERANCE, "the scaled fields")
            outcome = _search(study, lambda x, guess: _solve_at_scale(study, x, guess), 1.0,
                              tolerance or COLLOCATION_TOLERANCE, upper=MAX_SCALE_FACTOR,
                              lower=1.0 / MAX_SCALE_FACTOR, initial_guess=initial_guess,
                              none_status="no_scale_carries_payload")
    except TimeLimit:
        outcome = _Outcome("time_limit")
    return study.finish(outcome, start)


def _deadline(problem, start: float) -> float | None:
    """End of the study's wall-clock budget (``solver.max_time`` covers the whole search), s."""
    limit = problem.solver.max_time
    return None if limit is None else start + float(limit)


# --------------------------------------------------------------------------- bookkeeping
@dataclass
class _Evaluation:
    x: float
    capacity: float
    carries: bool
    result: object
    slope: float | None = None
    exact: bool = False


@dataclass
class _Outcome:
    status: str
    best: _Evaluation | None = None


@dataclass
class _Study:
    kind: str
    problem: object
    payload: float
    method: str
    keys: list = field(default_factory=list)
    evaluations: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)
    _rows: list = field(default_factory=list)
    deadline: float | None = None

    @property
    def label(self) -> str:
        return "T" if self.kind == "fastest" else "s"

    @property
    def unit(self) -> str:
        return " s" if self.kind == "fastest" else ""

    def variant(self, x: float):
        """The problem at duration or scale ``x``, its solve given what is left of the budget.

        Raises
        ------
        TimeLimit
            The study's budget is spent.
        """
        variant = retimed(self.problem, x) if self.kind == "fastest" else \
            scaled_motors(self.problem, self.keys, x)
        if self.deadline is None:
            return variant
        left = self.deadline - time.perf_counter()
        if left <= 0:
            raise TimeLimit()
        return variant.with_values({"solver.max_time": left})

    def record(self, x, result, started, exact=False, slope=None) -> _Evaluation:
        if result.get("status") == "time_limit":
            raise TimeLimit()
        ok = bool(result.get("success"))
        capacity = float(result["payload"]) if ok else math.nan
        carries = ok and capacity >= self.payload * (1 - CARRY_TOLERANCE)
        evaluation = _Evaluation(float(x), capacity, carries, result, slope, exact)
        self.evaluations.append(evaluation)
        self._rows.append({("duration_s" if self.kind == "fastest" else "scale"): float(x),
                           "payload_kg": capacity if ok else None, "carries": carries,
                           "success": ok, "status": str(result.get("status")),
                           "time_s": time.perf_counter() - started, "exact": exact})
        return evaluation

    def check_monotone(self) -> None:
        """Warn when the solved points say that m*(x) decreases somewhere."""
        solved = sorted((e for e in self.evaluations if math.isfinite(e.capacity)), key=lambda e: e.x)
        top = max((e.capacity for e in solved), default=0.0)
        for a, b in zip(solved[:-1], solved[1:]):
            if b.x > a.x and b.capacity < a.capacity - MONOTONE_TOLERANCE * max(top, 1e-12):
                self.warnings.append(
                    f"m*({self.label}) is not monotone on the evaluated points: "
                    f"{a.capacity:.6g} kg at {self.label} = {a.x:.6g}{self.unit} but "
                    f"{b.capacity:.6g} kg at {b.x:.6g}{self.unit}; the search assumes it increases, "
                    f"so a smaller {self.label} that carries the payload may exist below the bracket")
                return

    def finish(self, outcome: _Outcome, start: float) -> StudyResult:
        """The study result from the search's outcome."""
        self.check_monotone()
        failed = [e for e in self.evaluations if not e.result.get("success")
                  and e.result.get("status") not in _NOT_CARRIED_STATUSES]
        if failed:
            shown = ", ".join(f"{e.x:.6g}{self.unit} ({e.result.get('status')})" for e in failed[:4])
            self.warnings.append(f"{len(failed)} solve(s) failed and were taken as not carrying the "
                                 f"payload: {self.label} = {shown}")
        best = outcome.best
        success = outcome.status == "found" and best is not None and best.carries
        if best is None:
            best = max(self.evaluations, key=lambda e: (math.isfinite(e.capacity), e.capacity),
                       default=None)
        base = dict(best.result) if best is not None else {
            "method": self.method, "mode": self.problem.solver.mode, "problem": self.problem.name,
            "binding": {"kind": None, "joint": None, "time_s": None}, "trajectory": {},
            "verification": {}, "sensitivities": {}, "iterations": 0, "nodes": 0}
        result = StudyResult(base)
        iterations = sum(int(e.result.get("iterations", 0) or 0) for e in self.evaluations)
        x = best.x if success else math.nan
        extra = dict(result.get("extra") or {})
        extra.update(self.extra)
        result.update(
            study=self.kind, success=success,
            status=(best.result.get("status") if success else outcome.status),
            payload=self.payload if success else math.nan, requested_payload=self.payload,
            duration=(x if self.kind == "fastest" else float(self.problem.trajectory.duration)),
            scale=(x if self.kind == "size_motors" else 1.0),
            capacity=best.capacity if success else math.nan,
            evaluations=list(self._rows), iterations=iterations,
            scaled_keys=list(self.keys), study_time_s=time.perf_counter() - start,
            solve_time_s=time.perf_counter() - start,
            warnings=list(result.get("warnings") or []) + self.warnings, extra=extra)
        if success and self.method == "collocation":
            slope = best.slope
            sens = result.get("sensitivities") or {}
            name = "duration_sensitivities" if self.kind == "fastest" else "scale_sensitivities"
            if slope is not None and slope > 0:
                extra[name] = {k: -float(v) / slope for k, v in sens.items()
                               if not (self.kind == "fastest" and k == "trajectory.duration")}
        if not success:
            result["binding"] = {"kind": None, "joint": None, "time_s": None}
        return result


_NOT_CARRIED_STATUSES = ("infeasible_without_payload", "Infeasible_Problem_Detected",
                         "no_duration_carries_payload", "no_scale_carries_payload")


def _search_note(tolerance: float, slope: str) -> str:
    return (f"bracketed search on verified solves: Newton steps with dm*/d{'T' if 'duration' in slope else 's'} "
            f"from the sensitivities of {slope}, else secant or halving, to a bracket of {tolerance:g}")


def _finite(value):
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _configured(problem, method, options):
    options = dict(options)
    if method is not None:
        options["method"] = method
    if options:
        problem = problem.with_values({f"solver.{key}": value for key, value in options.items()})
    return problem, problem.solver.method


def _check_payload(problem, payload) -> float:
    label = problem.source or problem.name
    if isinstance(payload, bool) or not isinstance(payload, (int, float, np.floating, np.integer)) \
            or not math.isfinite(float(payload)) or float(payload) < 0:
        raise ProblemError(f"{label}: payload: must be a finite mass >= 0 kg (got {payload!r})")
    return float(payload)


def _holding_limit(problem, goal: bool) -> float:
    """Largest payload (kg) the motors hold at rest at the path's start (and the goal).

    At rest the motor torque is the gravity torque ``g(q; m) = g_0 + m g_1`` (affine in
    ``m``) and must stay within ``tau_s`` and the torque cap; every motion starts from
    this equilibrium (and a point-to-point motion ends in one at the goal), so this
    bounds m* for every duration.
    """
    limits = []
    for variant in _scenario_list(problem):
        model = build_model(variant)
        path = build_path(variant, model)
        cap = np.fmin(model.stall_torque, model.torque_limit)
        poses = [path.start_pose()] + ([path.evaluate(path.duration)[0]] if goal else [])
        for q in poses:
            g0 = np.asarray(model.gravity_torque(q, 0.0)).ravel()
            g1 = np.asarray(model.gravity_torque(q, 1.0)).ravel() - g0
            with np.errstate(divide="ignore", invalid="ignore"):
                room = np.where(np.abs(g1) > 1e-12 * np.nan_to_num(cap, nan=1.0),
                                (np.nan_to_num(cap, nan=np.inf) - np.sign(g1) * g0) / np.abs(g1), np.inf)
            limits.append(float(np.min(room)))
    return max(0.0, min(limits)) if limits else math.inf


def _scenario_list(problem) -> list:
    variants = problem.scenario_problems()
    return list(variants) if variants else [problem]


# --------------------------------------------------------------------------- search on solves
def _search(study: _Study, evaluate, x0: float, tolerance: float, upper: float, lower: float,
            initial_guess=None, none_status: str = "none_carries") -> _Outcome:
    """Smallest ``x`` with m*(x) >= payload, for m* increasing in ``x`` (checked afterwards).

    ``evaluate(x, guess)`` returns an :class:`_Evaluation` (recorded by the study).
    """
    payload = study.payload
    first = evaluate(x0, initial_guess)
    lo = hi = None
    if first.carries:
        hi = first
    else:
        lo = first

    def guess_near(x):
        solved = [e for e in study.evaluations if e.result.get("success")]
        return min(solved, key=lambda e: abs(math.log(e.x / x))).result if solved else None

    # bracket: step down from a carrying point, up from one that does not carry
    while lo is None or hi is None:
        if len(study.evaluations) >= MAX_EVALUATIONS:
            return _Outcome("search_failed", hi)
        if lo is None:
            step = _newton(hi, payload, aim=1.5)
            x = min(max(step, hi.x / 4), hi.x * (1 - 2 * tolerance)) if step is not None else hi.x / 2
            if x < lower:
                study.warnings.append(f"every {study.label} down to {hi.x:.6g}{study.unit} carries "
                                      f"the payload: no smallest value")
                return _Outcome("search_failed", None)
            current = evaluate(x, guess_near(x))
        else:
            step = _newton(lo, payload, aim=1.5)
            x = min(max(step, lo.x * (1 + 2 * tolerance)), lo.x * 4) if step is not None else lo.x * 2
            if x > upper * (1 + 1e-12):
                if lo.x >= upper * (1 - 1e-12):
                    study.warnings.append(f"no {study.label} up to {upper:.6g}{study.unit} carries "
                                          f"the payload (searched from {x0:.6g}{study.unit})")
                    return _Outcome(none_status, None)
                x = upper
            current = evaluate(x, guess_near(x))
            if not current.carries and _saturated(study, current):
                level = (f"{current.capacity:.6g} kg" if math.isfinite(current.capacity)
                         else f"no payload ({current.result.get('status')})")
                study.warnings.append(
                    f"m*({study.label}) has stopped growing at {level} ({study.label} = "
                    f"{current.x:.6g}{study.unit}), below the payload")
                return _Outcome(none_status, None)
        if current.carries:
            hi = current if hi is None or current.x < hi.x else hi
        else:
            lo = current if lo is None or current.x > lo.x else lo

    # shrink the bracket
    while hi.x / lo.x - 1 > tolerance:
        if len(study.evaluations) >= MAX_EVALUATIONS:
            study.warnings.append(f"the bracket [{lo.x:.6g}, {hi.x:.6g}]{study.unit} did not close to "
                                  f"{tolerance:g} within {MAX_EVALUATIONS} evaluations")
            return _Outcome("search_failed", None)
        # Newton from the end nearer the root, else the secant, else the geometric middle
        ends = sorted((e for e in (lo, hi) if math.isfinite(e.capacity)),
                      key=lambda e: abs(e.capacity - payload))
        x = next((step for step in (_newton(e, payload, aim=1.0) for e in ends) if step is not None), None)
        if x is None and len(ends) == 2 and hi.capacity > lo.capacity:
            x = lo.x + (payload - lo.capacity) * (hi.x - lo.x) / (hi.capacity - lo.capacity)
        if x is None or not lo.x < x < hi.x:
            x = math.sqrt(lo.x * hi.x)
        nudge = tolerance * x / 3
        x = x + nudge if x - lo.x < hi.x - x else x - nudge
        x = min(max(x, lo.x * (1 + tolerance / 10)), hi.x / (1 + tolerance / 10))
        current = evaluate(x, guess_near(x))
        if current.carries:
            hi = current
        else:
            lo = current
    return _Outcome("found", hi)


def _newton(point: _Evaluation, payload: float, aim: float) -> float | None:
    """Root of the tangent of m* at ``point``, ``aim`` times as far (None without a slope)."""
    if point.slope is None or not math.isfinite(point.capacity) or not point.slope > 0:
        return None
    x = point.x + aim * (payload - point.capacity) / point.slope
    return x if x > 0 else None


def _saturated(study: _Study, current: _Evaluation) -> bool:
    """Has m* stopped growing: no gain since the previous point, the search twice as far?

    A solve infeasible even without payload counts as m* = 0 here.
    """
    def level(e):
        return 0.0 if e.result.get("status") in _NOT_CARRIED_STATUSES else e.capacity

    below = sorted((e for e in study.evaluations if e.x < current.x and math.isfinite(level(e))),
                   key=lambda e: e.x)
    if len(below) < 2 or not math.isfinite(level(current)):
        return False
    gain = level(current) - level(below[-1])
    return gain <= SATURATION * max(abs(level(current)), 1e-9) and current.x >= 2 * below[0].x


def _solve_at_duration(study: _Study, duration: float, guess) -> _Evaluation:
    started = time.perf_counter()
    variant = study.variant(duration)
    result = solve(variant, initial_guess=_retimed_guess(guess, duration), sensitivities=False)
    slope = (result.get("sensitivities") or {}).get("trajectory.duration")
    return study.record(duration, result, started, slope=slope)


def _solve_at_scale(study: _Study, factor: float, guess) -> _Evaluation:
    started = time.perf_counter()
    variant = study.variant(factor)
    result = solve(variant, initial_guess=guess, sensitivities=False)
    sens = result.get("sensitivities") or {}
    slope = None
    if all(key in sens for key in study.keys):
        # d m* / d s = sum over the scaled fields of (nominal value) * d m* / d p
        slope = sum(float(study.problem.get_value(key)) * float(sens[key]) for key in study.keys)
    return study.record(factor, result, started, slope=slope)


def _retimed_guess(guess, duration: float):
    """A collocation warm start re-timed to ``duration``: rates scale by ``T_old / T``.

    Works on a single solve's and a robust solve's stored motion. The multipliers
    belong to the old timing and are dropped (the NLP then starts from the primal
    guess alone, which measured as fast).
    """
    if guess is None:
        return None
    q = (guess.get("trajectory") or {}).get("q")
    name = "_collocation" if guess.get("_collocation") is not None else "_robust"
    warm = guess.get(name)
    if warm is None or q is None:
        return None
    warm = dict(warm)
    old = float(warm["t"][-1])
    if not old > 0 or abs(old / duration - 1) < 1e-12:
        return guess
    n = np.shape(q)[1]
    ratio = old / duration

    def retime(block, controls):
        # rows: x = (q, theta_e, q', theta_e') (2 na), then ``controls`` rows of u, then a (na)
        block = np.array(block, dtype=float, copy=True)
        na = (block.shape[0] - controls) // 3
        block[na:2 * na] *= ratio
        block[2 * na + controls:] *= ratio ** 2
        return block

    if name == "_collocation":
        warm["z"] = retime(warm["z"], n)
    else:
        warm["states"] = [retime(block, 0) for block in warm["states"]]
    warm.update(t=np.asarray(warm["t"], dtype=float) * duration / old, lam_x=None, lam_g=None)
    out = DLCCResult(guess)
    out[name] = warm
    return out


# --------------------------------------------------------------------------- exact pointwise sets
def _fastest_pointwise(study: _Study, tolerance: float) -> _Outcome:
    problem = study.problem
    t0 = float(problem.trajectory.duration)
    rows = _RowPolynomials.for_durations(problem, study.payload)
    windows = rows.carrying_set()
    study.extra["windows"] = [[_duration(t0, b), _duration(t0, a)] for a, b in reversed(windows)]
    if not windows:
        study.warnings.append("the exact actuator limit: no duration carries the payload "
                              "(at no load or with it, some sample leaves the envelope at every T)")
        return _Outcome("no_duration_carries_payload")
    top = windows[-1][1]
    if math.isinf(top):
        study.warnings.append("the payload is carried at every duration, however short: the path "
                              "has no motion that loads the motors")
        return _Outcome("search_failed")
    if len(windows) > 1:
        study.warnings.append(
            f"m*(T) is not monotone: the actuators carry the payload on {len(windows)} separate "
            f"duration windows ({_show_windows(study.extra['windows'])}); the fastest is the start of "
            f"the first")
    duration = t0 / (top * (1 - EXACT_MARGIN))
    grid = np.geomspace(duration / 2, duration * 2, FRONT_POINTS)
    blocks = [_duration_rows(variant, 1.0) for variant in _scenario_list(problem)]
    study.extra["front"] = {"duration_s": grid.tolist(),
                            "payload_kg": _RowPolynomials.capacity(blocks, t0 / grid).tolist(),
                            "label": "actuator limit (exact, pointwise)"}
    started = time.perf_counter()
    evaluation = study.record(duration, solve(study.variant(duration), sensitivities=False), started,
                              exact=True)
    if evaluation.carries:
        return _Outcome("found", evaluation)
    if evaluation.result.get("status") == "simulation_failed" or not _accuracy_applies(problem):
        study.warnings.append(f"the pointwise solve at the exact actuator limit T = {duration:.9g} s "
                              f"does not carry the payload ({evaluation.result.get('status')})")
        return _Outcome("search_failed")
    # the accuracy coefficient binds: search upwards from the actuator limit on full solves
    def evaluate(x, guess):
        begun = time.perf_counter()
        return study.record(x, solve(study.variant(x), sensitivities=False), begun)

    def evaluate_first(x, guess):
        return evaluation if x == duration else evaluate(x, guess)

    return _search(study, evaluate_first, duration, tolerance,
                   upper=min(_duration(t0, windows[0][0]), MAX_DURATION_FACTOR * duration),
                   lower=duration, none_status="no_duration_carries_payload")


def _size_pointwise(study: _Study) -> _Outcome:
    rows = _RowPolynomials.for_scales(study.problem, study.payload, study.keys)
    windows = rows.carrying_set()
    study.extra["windows"] = [[a, b] for a, b in windows]
    if not windows:
        study.warnings.append("no scale of the named fields keeps every sample inside the envelope "
                              "with the payload (the unscaled drives or fields limit it)")
        return _Outcome("no_scale_carries_payload")
    bottom = windows[0][0]
    if bottom <= 0:
        study.warnings.append("the payload is carried however small the scaled fields are: they "
                              "do not limit it")
        return _Outcome("search_failed")
    if len(windows) > 1:
        study.warnings.append(
            f"m*(s) is not monotone: the payload is carried on {len(windows)} separate windows of "
            f"the scale ({_show_windows(study.extra['windows'])}); the smallest is the start of the first")
    factor = bottom * (1 + EXACT_MARGIN)
    grid = np.geomspace(factor / 2, factor * 2, FRONT_POINTS)
    blocks = [_scale_rows(variant, 1.0, study.keys) for variant in _scenario_list(study.problem)]
    study.extra["front"] = {"scale": grid.tolist(),
                            "payload_kg": _RowPolynomials.capacity(blocks, grid).tolist(),
                            "label": "actuator limit (exact, pointwise)"}
    started = time.perf_counter()
    evaluation = study.record(factor, solve(study.variant(factor), sensitivities=False), started,
                              exact=True)
    if evaluation.carries:
        return _Outcome("found", evaluation)
    if _accuracy_applies(study.problem):
        accuracy = np.asarray((evaluation.result.get("coefficients") or {}).get("accuracy", []), dtype=float)
        limit = float(np.nanmin(accuracy)) * float(evaluation.result.get("experimental_mass_kg") or math.nan) \
            if accuracy.size else math.nan
        if limit < study.payload * (1 - CARRY_TOLERANCE):
            study.warnings.append(
                f"the accuracy cube limits the payload to {max(limit, 0.0):.6g} kg whatever the motors "
                f"(the pointwise accuracy coefficient does not depend on them)")
            return _Outcome("no_scale_carries_payload")
    study.warnings.append(f"the pointwise solve at the exact actuator limit s = {factor:.9g} does not "
                          f"carry the payload ({evaluation.result.get('status')})")
    return _Outcome("search_failed")


def _accuracy_applies(problem) -> bool:
    return problem.constraints.deflection > 0


def _duration(t0: float, r: float) -> float:
    return math.inf if r <= 0 else (0.0 if math.isinf(r) else t0 / r)


def _show_windows(windows) -> str:
    return ", ".join(f"[{a:.6g}, {b:.6g}]" for a, b in windows[:4]) + (", ..." if len(windows) > 4 else "")


class _RowPolynomials:
    """The pointwise envelope rows as polynomials in one variable, and where all are <= 0.

    Parameters
    ----------
    coefficients : numpy.ndarray (R, d + 1)
        Ascending powers; row ``i`` reads ``sum_k c_ik z^k <= 0``.
    scale : numpy.ndarray (R,)
        Magnitude of each row (N m), for the tolerance of a touching row.
    """

    def __init__(self, coefficients: np.ndarray, scale: np.ndarray):
        self.coefficients = coefficients
        self.scale = scale

    @classmethod
    def for_durations(cls, problem, payload: float) -> "_RowPolynomials":
        """Rows in ``r = T_0 / T`` (degree 4): the path's rates scale by ``r^k``."""
        blocks = [_duration_rows(variant, payload) for variant in _scenario_list(problem)]
        return cls._fit(blocks, degree=4, weight=lambda z: 1.0)

    @staticmethod
    def capacity(blocks, values) -> np.ndarray:
        """The exact pointwise actuator capacity (kg) at each value, from rows at 0 and 1 kg.

        Parameters
        ----------
        blocks : list of (rows_at, keep)
            Rows at no load and at 1 kg (:func:`_duration_rows` / :func:`_scale_rows`).
        values : sequence of float
        """
        out = []
        for z in values:
            limit = math.inf
            for rows_at, keep in blocks:
                rows = rows_at(z)[keep].reshape(2, -1)
                g0, g1 = rows[0], rows[1] - rows[0]
                scale = np.maximum(np.abs(rows).max(axis=0), 1e-300)
                if np.any(g0 > 1e-10 * scale):
                    limit = 0.0
                    break
                binding = g1 > 1e-12 * scale
                if binding.any():
                    limit = min(limit, float(np.min(-g0[binding] / g1[binding])))
            out.append(limit)
        return np.array(out)

    @classmethod
    def for_scales(cls, problem, payload: float, keys) -> "_RowPolynomials":
        """Rows times ``s`` in the factor ``s`` on the drive fields ``keys`` (degree 2)."""
        blocks = [_scale_rows(variant, payload, keys) for variant in _scenario_list(problem)]
        return cls._fit(blocks, degree=2, weight=lambda z: z)

    @classmethod
    def _fit(cls, blocks, degree: int, weight) -> "_RowPolynomials":
        nodes = np.linspace(0.5, 2.0, degree + 1)
        check = 3.0
        coefficients, scales = [], []
        vander = np.vander(nodes, degree + 1, increasing=True)
        for rows_at, keep in blocks:
            values = np.array([weight(z) * rows_at(z)[keep] for z in nodes])      # (d + 1, R)
            coeffs = np.linalg.solve(vander, values).T                             # (R, d + 1)
            predicted = coeffs @ (check ** np.arange(degree + 1))
            actual = weight(check) * rows_at(check)[keep]
            magnitude = np.maximum(np.abs(values).max(axis=0), np.abs(actual))
            if np.any(np.abs(predicted - actual) > 1e-7 * np.maximum(magnitude, 1e-9)):
                raise RuntimeError("the envelope rows are not polynomial in the study's variable "
                                   "(is the path timed uniformly?)")
            coefficients.append(coeffs)
            scales.append(np.maximum(magnitude, 1e-300))
        return cls(np.vstack(coefficients), np.concatenate(scales))

    def carrying_set(self) -> list:
        """Intervals ``[a, b]`` of ``z > 0`` where every row is <= 0 (``b`` may be inf)."""
        c = np.array(self.coefficients, dtype=float, copy=True)
        count, width = c.shape
        tol = 1e-10 * self.scale
        roots = np.full((count, width - 1), np.nan)
        # coefficients at rounding level of the fit are zero (a rigid inverse has no r^3, r^4):
        # kept, they would dominate far from the fitted range and invent roots there
        top = np.abs(c).max(axis=1)
        c[np.abs(c) <= NOISE * top[:, None]] = 0.0
        degree = np.zeros(count, dtype=int)
        for k in range(width - 1, 0, -1):
            unset = degree == 0
            degree[unset & (c[:, k] != 0.0)] = k
        for k in range(1, width):
            idx = np.flatnonzero(degree == k)
            if idx.size == 0:
                continue
            lead = c[idx, k]
            companion = np.zeros((idx.size, k, k))
            companion[:, 1:, :-1] = np.eye(k - 1)[None] if k > 1 else 0.0
            companion[:, :, -1] = -c[idx, :k] / lead[:, None]
            eig = np.linalg.eigvals(companion)
            real = np.where(np.abs(eig.imag) <= 1e-9 * np.maximum(np.abs(eig.real), 1e-300),
                            eig.real, np.nan)
            real = np.where(real > 0, real, np.nan)
            roots[idx, :k] = np.sort(real, axis=1)
        roots = np.sort(roots, axis=1)                                   # nan last
        # the sign of each row between its own roots
        bounds = np.concatenate([np.zeros((count, 1)), roots, np.full((count, 1), np.nan)], axis=1)
        lows, highs = bounds[:, :-1], bounds[:, 1:]
        last = np.isnan(highs)
        mids = np.where(last, np.where(lows > 0, 2 * lows, 1.0), 0.5 * (lows + highs))
        mids = np.where(np.isnan(lows), np.nan, mids)
        values = np.einsum("rk,rjk->rj", c, np.nan_to_num(mids)[..., None] ** np.arange(width))
        bad = values > tol[:, None]
        # events: a row's feasibility toggles at each of its own roots
        events_at, events_delta = [], []
        for j in range(width - 1):
            has = ~np.isnan(roots[:, j])
            events_at.append(roots[has, j])
            events_delta.append(bad[has, j + 1].astype(int) - bad[has, j].astype(int))
        at = np.concatenate(events_at) if events_at else np.array([])
        delta = np.concatenate(events_delta) if events_delta else np.array([], dtype=int)
        order = np.argsort(at, kind="stable")
        at, delta = at[order], delta[order]
        count_bad = int(bad[:, 0].sum())
        intervals = []
        start = 0.0 if count_bad == 0 else None
        unique, first = np.unique(at, return_index=True)
        sums = np.add.reduceat(delta, first) if at.size else np.array([], dtype=int)
        for z, change in zip(unique, sums):
            before = count_bad
            count_bad += int(change)
            if before == 0 and count_bad > 0:
                intervals.append([start, float(z)])
                start = None
            elif before > 0 and count_bad == 0:
                start = float(z)
        if start is not None:
            intervals.append([start, math.inf])
        return [iv for iv in intervals if iv[1] > iv[0] or math.isinf(iv[1])]


def _row_values(stall_torque, no_load_speed, torque_limit, u, w):
    """Rows ``a_u u + a_w w - b`` (..., 4, n) of the envelope at torques ``u`` and speeds ``w``."""
    a_u, a_w, b = envelope_rows(stall_torque, no_load_speed, torque_limit)
    return a_u * u[..., None, :] + a_w * w[..., None, :] - b


def _kept_rows(model, count: int) -> np.ndarray:
    """Mask of the rows a joint has, for no load and the payload at ``count`` samples."""
    _, _, b = envelope_rows(model.stall_torque, model.no_load_speed, model.torque_limit)
    return np.broadcast_to(~np.isnan(b), (2, count) + b.shape).ravel()


def _duration_rows(problem, payload: float):
    """``rows_at(r)`` for the problem's path timed by ``T_0 / r``; rows at no load and at ``payload`` (kg)."""
    model = build_model(problem)
    path = build_path(problem, model)
    t = np.linspace(0.0, float(path.duration), int(problem.solver.nodes))
    samples = path.evaluate(t)
    inverse = problem.solver.inverse_model

    def rows_at(r):
        scaled = tuple(s * r ** k for k, s in enumerate(samples))
        motion = motor_motion(model, scaled, (0.0, payload), inverse)
        return _row_values(model.stall_torque, model.no_load_speed, model.torque_limit,
                           motion["u"], motion["w"]).ravel()

    return rows_at, _kept_rows(model, t.size)


def _scale_rows(problem, payload: float, keys):
    """``rows_at(s)`` with the drive fields ``keys`` times ``s``; rows at no load and at ``payload``."""
    model = build_model(problem)
    path = build_path(problem, model)
    t = np.linspace(0.0, float(path.duration), int(problem.solver.nodes))
    motion = motor_motion(model, path.evaluate(t), (0.0, payload), problem.solver.inverse_model)
    scaled = {name: np.zeros(model.n, dtype=bool) for name in MOTOR_FIELDS}
    for key in keys:
        drive_key, name = key.rsplit(".", 1)
        scaled[name][model.drive_keys.index(drive_key)] = True

    def rows_at(s):
        fields = [np.where(scaled[name], s, 1.0) * getattr(model, name) for name in MOTOR_FIELDS]
        return _row_values(*fields, motion["u"], motion["w"]).ravel()

    return rows_at, _kept_rows(model, t.size)
