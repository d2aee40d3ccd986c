"""Problem variants, bookkeeping and the bracketed search on verified solves of the
design studies (:mod:`dlcc.studies`, whose docstring states the method)."""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dlcc.budget import TimeLimit
from dlcc.model import build_model
from dlcc.problem import ProblemError
from dlcc.result import DLCCResult
from dlcc.solvers import retimed_warm_start, solve
from dlcc.trajectory import build_path

MOTOR_FIELDS = ("stall_torque", "no_load_speed", "torque_limit")
"""Drive fields :func:`dlcc.studies.size_motors` may scale (and ``motor.stall_torque``,
``motor.no_load_speed`` of a drive from data sheets)."""
CATALOGUE_MOTOR_FIELDS = ("motor.stall_torque", "motor.no_load_speed")

EXACT_MARGIN = 1e-7  # the exact answer is moved this far (relative) into the carrying set
CARRY_TOLERANCE = 1e-9  # a capacity this close (relative) below the payload still carries it
MONOTONE_TOLERANCE = 2e-3  # relative drop of m* between evaluated points reported as not monotone
SATURATION = 1e-3  # relative gain of m* per step below which it has stopped growing
COLLOCATION_TOLERANCE = 1e-3
POINTWISE_TOLERANCE = 1e-4  # search on full pointwise solves (accuracy part), relative
MAX_EVALUATIONS = 24
MAX_DURATION_FACTOR = 16.0  # searches on solves go up to this factor of their first duration
MAX_SCALE_FACTOR = 1024.0
FRONT_POINTS = 41  # exact pointwise front drawn from half to twice the answer
NOISE = 1e-9  # polynomial coefficients below this fraction of a row's largest are zero
_DRIVE_KEY = re.compile(r"^(robot\.joints\[\d+\]\.drive|robot\.drives\.[^.\[\]]+)\.((?:motor\.)?[a-z_]+)$")


class StudyResult(DLCCResult):
    """The verified solve at a study's answer, with the study's own fields.

    Attributes (besides those of :class:`dlcc.result.DLCCResult`)
    ----------------------------------------------------------------
    study : str
        ``"fastest"``, ``"size_motors"`` or ``"size_catalogue"`` (:func:`dlcc.studies.size_motors`
        with a catalogue).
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
        return (
            f"StudyResult(study={self.get('study')!r}, success={self.get('success')!r}, "
            f"status={self.get('status')!r}, duration={self.get('duration')!r}, "
            f"scale={self.get('scale')!r})"
        )

    def to_dict(self) -> dict:
        """The stable solve keys plus ``study``, ``duration_s``, ``scale``, ``capacity_kg``
        and ``evaluations`` (``scenarios`` too for a problem with scenarios)."""
        out = super().to_dict()
        ok = bool(self.get("success"))
        out["study"] = self.get("study")
        out["duration_s"] = _finite(self.get("duration")) if ok else None
        out["scale"] = _finite(self.get("scale")) if ok else None
        out["capacity_kg"] = _finite(self.get("capacity")) if ok else None
        out["evaluations"] = [
            {k: (_finite(v) if isinstance(v, float) else v) for k, v in e.items()}
            for e in self.get("evaluations") or []
        ]
        if self.get("study") == "size_catalogue":
            out["choice"] = [
                {k: (_finite(v) if isinstance(v, float) else v) for k, v in c.items()} for c in self.get("choice") or []
            ]
            out["catalogue_mass_kg"] = _finite(self.get("catalogue_mass_kg")) if ok else None
        return out

    def summary(self) -> str:
        """A readable multi-line summary: the study's answer, then the final solve."""
        study = self.get("study")
        lines = [f"study     {study}, payload {self.get('requested_payload', math.nan):.6g} kg"]
        if self.get("success"):
            if study == "fastest":
                lines.append(f"duration  {self['duration']:.6g} s (shortest that carries the payload)")
            elif study == "size_catalogue":
                for c in self.get("choice") or []:
                    gear = f" + gear {c['gear']}" if c.get("gear") else ""
                    lines.append(
                        f"choice    {c['label']}: motor {c['motor']}{gear}, {c['mass_kg']:.4g} kg "
                        f"(carries {c['limit_kg']:.6g} kg on the path)"
                    )
                lines.append(f"mass      {self.get('catalogue_mass_kg', math.nan):.6g} kg of motors and gears")
            else:
                keys = ", ".join(self.get("scaled_keys") or [])
                lines.append(f"scale     {self['scale']:.6g} (smallest common factor on {keys})")
            what = {"fastest": "duration", "size_catalogue": "choice"}.get(study, "scale")
            lines.append(f"capacity  {self.get('capacity', math.nan):.6g} kg at that {what}")
        else:
            lines.append(f"answer    none ({self.get('status')})")
        if study == "size_catalogue":
            lines.append(
                f"searched  {len(self.get('evaluations') or [])} pair(s) x joint(s) on the path "
                f"and 1 verified solve, {self.get('study_time_s', 0.0):.3g} s"
            )
        else:
            lines.append(
                f"searched  {len(self.get('evaluations') or [])} solve(s), {self.get('study_time_s', 0.0):.3g} s"
            )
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
            values[f"trajectory.{axis}"] = [c * ratio**k for k, c in enumerate(coefficients)]
    return problem.with_values(values)


def motor_fields(problem) -> list[str]:
    """Key paths of every stall torque, no-load speed and torque limit the problem sets."""
    model = build_model(problem)
    keys = []
    for drive_key in model.drive_keys:
        for name in MOTOR_FIELDS + CATALOGUE_MOTOR_FIELDS:
            if problem.get_value(f"{drive_key}.{name}") is not None:
                keys.append(f"{drive_key}.{name}")
    return keys


def with_rated(problem, keys) -> list[str]:
    """``keys`` and, for every stall torque among them, its drive's rated (thermal) torque
    where the problem sets one (``drive.rated_torque`` or ``drive.motor.rated_torque``): a
    motor scaled in size has both in proportion."""
    out = list(keys)
    for key in keys:
        match = _DRIVE_KEY.match(key)
        if match is None or not match.group(2).endswith("stall_torque"):
            continue
        rated = f"{match.group(1)}.{match.group(2).replace('stall_torque', 'rated_torque')}"
        if rated not in out and problem.get_value(rated) is not None:
            out.append(rated)
    return out


def check_motor_keys(problem, keys) -> list[str]:
    """Validate the key paths :func:`dlcc.studies.size_motors` scales (one-line ProblemError otherwise).

    Each must name a stall torque, no-load speed or torque limit that the problem sets,
    ``robot.joints[i].drive.FIELD`` or ``robot.drives.NAME.FIELD`` (``FIELD`` also
    ``motor.stall_torque`` or ``motor.no_load_speed`` of a drive from data sheets), once.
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
        if match is None or match.group(2) not in MOTOR_FIELDS + CATALOGUE_MOTOR_FIELDS:
            raise ProblemError(
                f"{label}: {key}: not a motor field to scale; expected "
                f"robot.joints[i].drive.FIELD with FIELD one of "
                f"{', '.join(MOTOR_FIELDS + CATALOGUE_MOTOR_FIELDS)} (got {key!r})"
            )
        if key in seen:
            raise ProblemError(f"{label}: {key}: named twice (got {key!r})")
        seen.add(key)
        if problem.get_value(key) is None:
            raise ProblemError(
                f"{label}: {key}: the problem does not set this field, so there is nothing to scale (got nothing)"
            )
    return keys


def scaled_motors(problem, keys, factor: float):
    """The problem with the drive fields ``keys`` multiplied by ``factor`` (-).

    A scenario that sets one of these fields has it multiplied too, so a robust problem
    is scaled consistently.
    """
    factor = float(factor)
    values = {key: factor * float(problem.get_value(key)) for key in keys}
    if problem.scenarios:
        values["scenarios"] = [
            {
                "name": scenario.name,
                **{key: factor * float(value) if key in values else value for key, value in scenario.values},
            }
            for scenario in problem.scenarios
        ]
    return problem.with_values(values)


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
class Outcome:
    status: str
    best: _Evaluation | None = None


@dataclass
class Study:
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
    progress: Callable | None = None
    started: float = field(default_factory=time.perf_counter)

    def solve_options(self) -> dict:
        """``progress`` for the study's solves: their IPOPT iterations only (one line per
        evaluation comes from :meth:`record`)."""
        if self.progress is None:
            return {}
        return {"progress": lambda event: self.progress(event) if event.get("stage") == "iteration" else None}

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
        variant = retimed(self.problem, x) if self.kind == "fastest" else scaled_motors(self.problem, self.keys, x)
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
        self._rows.append(
            {
                ("duration_s" if self.kind == "fastest" else "scale"): float(x),
                "payload_kg": capacity if ok else None,
                "carries": carries,
                "success": ok,
                "status": str(result.get("status")),
                "time_s": time.perf_counter() - started,
                "exact": exact,
            }
        )
        if self.progress is not None:
            self.progress(
                {
                    "stage": "evaluation",
                    "study": self.kind,
                    "label": self.label,
                    "unit": self.unit,
                    "value": float(x),
                    "requested_kg": self.payload,
                    **self._rows[-1],
                    "elapsed_s": time.perf_counter() - self.started,
                }
            )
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
                    f"so a smaller {self.label} that carries the payload may exist below the bracket"
                )
                return

    def finish(self, outcome: Outcome, start: float) -> StudyResult:
        """The study result from the search's outcome."""
        self.check_monotone()
        failed = [
            e
            for e in self.evaluations
            if not e.result.get("success") and e.result.get("status") not in _NOT_CARRIED_STATUSES
        ]
        if failed:
            shown = ", ".join(f"{e.x:.6g}{self.unit} ({e.result.get('status')})" for e in failed[:4])
            self.warnings.append(
                f"{len(failed)} solve(s) failed and were taken as not carrying the payload: {self.label} = {shown}"
            )
        best = outcome.best
        success = outcome.status == "found" and best is not None and best.carries
        if best is None:
            best = max(self.evaluations, key=lambda e: (math.isfinite(e.capacity), e.capacity), default=None)
        base = (
            dict(best.result)
            if best is not None
            else {
                "method": self.method,
                "mode": self.problem.solver.mode,
                "problem": self.problem.name,
                "binding": {"kind": None, "joint": None, "time_s": None},
                "trajectory": {},
                "verification": {},
                "sensitivities": {},
                "iterations": 0,
                "nodes": 0,
            }
        )
        result = StudyResult(base)
        iterations = sum(int(e.result.get("iterations", 0) or 0) for e in self.evaluations)
        x = best.x if success else math.nan
        extra = dict(result.get("extra") or {})
        extra.update(self.extra)
        result.update(
            study=self.kind,
            success=success,
            status=(best.result.get("status") if success else outcome.status),
            payload=self.payload if success else math.nan,
            requested_payload=self.payload,
            duration=(x if self.kind == "fastest" else float(self.problem.trajectory.duration)),
            scale=(x if self.kind == "size_motors" else 1.0),
            capacity=best.capacity if success else math.nan,
            evaluations=list(self._rows),
            iterations=iterations,
            scaled_keys=list(self.keys),
            study_time_s=time.perf_counter() - start,
            solve_time_s=time.perf_counter() - start,
            warnings=list(result.get("warnings") or []) + self.warnings,
            extra=extra,
        )
        if success and self.method == "collocation":
            slope = best.slope
            sens = result.get("sensitivities") or {}
            name = "duration_sensitivities" if self.kind == "fastest" else "scale_sensitivities"
            if slope is not None and slope > 0:
                extra[name] = {
                    k: -float(v) / slope
                    for k, v in sens.items()
                    if not (self.kind == "fastest" and k == "trajectory.duration")
                }
        if not success:
            result["binding"] = {"kind": None, "joint": None, "time_s": None}
        return result


_NOT_CARRIED_STATUSES = (
    "infeasible_without_payload",
    "Infeasible_Problem_Detected",
    "no_duration_carries_payload",
    "no_scale_carries_payload",
)


def search_note(tolerance: float, slope: str) -> str:
    return (
        f"bracketed search on verified solves: Newton steps with dm*/d{'T' if 'duration' in slope else 's'} "
        f"from the sensitivities of {slope}, else secant or halving, to a bracket of {tolerance:g}"
    )


def _finite(value):
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def configured(problem, method, options):
    options = dict(options)
    if method is not None:
        options["method"] = method
    if options:
        problem = problem.with_values({f"solver.{key}": value for key, value in options.items()})
    return problem, problem.solver.method


def check_payload(problem, payload) -> float:
    label = problem.source or problem.name
    if (
        isinstance(payload, bool)
        or not isinstance(payload, (int, float, np.floating, np.integer))
        or not math.isfinite(float(payload))
        or float(payload) < 0
    ):
        raise ProblemError(f"{label}: payload: must be a finite mass >= 0 kg (got {payload!r})")
    return float(payload)


def holding_limit(problem, goal: bool) -> float:
    """Largest payload (kg) the motors hold at rest at the path's start (and the goal).

    At rest the motor torque is the gravity torque ``g(q; m) = g_0 + m g_1`` (affine in
    ``m``) and must stay within ``tau_s`` and the torque cap; every motion starts from
    this equilibrium (and a point-to-point motion ends in one at the goal), so this
    bounds m* for every duration.
    """
    limits = []
    for variant in scenario_list(problem):
        model = build_model(variant)
        path = build_path(variant, model)
        cap = np.fmin(model.stall_torque, model.torque_limit)
        poses = [path.start_pose()] + ([path.evaluate(path.duration)[0]] if goal else [])
        for q in poses:
            g0 = np.asarray(model.gravity_torque(q, 0.0)).ravel()
            g1 = np.asarray(model.gravity_torque(q, 1.0)).ravel() - g0
            with np.errstate(divide="ignore", invalid="ignore"):
                room = np.where(
                    np.abs(g1) > 1e-12 * np.nan_to_num(cap, nan=1.0),
                    (np.nan_to_num(cap, nan=np.inf) - np.sign(g1) * g0) / np.abs(g1),
                    np.inf,
                )
            limits.append(float(np.min(room)))
    return max(0.0, min(limits)) if limits else math.inf


def scenario_list(problem) -> list:
    variants = problem.scenario_problems()
    return list(variants) if variants else [problem]


# --------------------------------------------------------------------------- search on solves
def bracket_search(
    study: Study,
    evaluate,
    x0: float,
    tolerance: float,
    upper: float,
    lower: float,
    initial_guess=None,
    none_status: str = "none_carries",
) -> Outcome:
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
            return Outcome("search_failed", hi)
        if lo is None:
            step = _newton(hi, payload, aim=1.5)
            x = min(max(step, hi.x / 4), hi.x * (1 - 2 * tolerance)) if step is not None else hi.x / 2
            if x < lower:
                study.warnings.append(
                    f"every {study.label} down to {hi.x:.6g}{study.unit} carries the payload: no smallest value"
                )
                return Outcome("search_failed", None)
            current = evaluate(x, guess_near(x))
        else:
            step = _newton(lo, payload, aim=1.5)
            x = min(max(step, lo.x * (1 + 2 * tolerance)), lo.x * 4) if step is not None else lo.x * 2
            if x > upper * (1 + 1e-12):
                if lo.x >= upper * (1 - 1e-12):
                    study.warnings.append(
                        f"no {study.label} up to {upper:.6g}{study.unit} carries "
                        f"the payload (searched from {x0:.6g}{study.unit})"
                    )
                    return Outcome(none_status, None)
                x = upper
            current = evaluate(x, guess_near(x))
            if not current.carries and _saturated(study, current):
                level = (
                    f"{current.capacity:.6g} kg"
                    if math.isfinite(current.capacity)
                    else f"no payload ({current.result.get('status')})"
                )
                study.warnings.append(
                    f"m*({study.label}) has stopped growing at {level} ({study.label} = "
                    f"{current.x:.6g}{study.unit}), below the payload"
                )
                return Outcome(none_status, None)
        if current.carries:
            hi = current if hi is None or current.x < hi.x else hi
        else:
            lo = current if lo is None or current.x > lo.x else lo

    # shrink the bracket
    while hi.x / lo.x - 1 > tolerance:
        if len(study.evaluations) >= MAX_EVALUATIONS:
            study.warnings.append(
                f"the bracket [{lo.x:.6g}, {hi.x:.6g}]{study.unit} did not close to "
                f"{tolerance:g} within {MAX_EVALUATIONS} evaluations"
            )
            return Outcome("search_failed", None)
        # Newton from the end nearer the root, else the secant, else the geometric middle
        ends = sorted((e for e in (lo, hi) if math.isfinite(e.capacity)), key=lambda e: abs(e.capacity - payload))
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
    return Outcome("found", hi)


def _newton(point: _Evaluation, payload: float, aim: float) -> float | None:
    """Root of the tangent of m* at ``point``, ``aim`` times as far (None without a slope)."""
    if point.slope is None or not math.isfinite(point.capacity) or not point.slope > 0:
        return None
    x = point.x + aim * (payload - point.capacity) / point.slope
    return x if x > 0 else None


def _saturated(study: Study, current: _Evaluation) -> bool:
    """Has m* stopped growing: no gain since the previous point, the search twice as far?

    A solve infeasible even without payload counts as m* = 0 here.
    """

    def level(e):
        return 0.0 if e.result.get("status") in _NOT_CARRIED_STATUSES else e.capacity

    below = sorted((e for e in study.evaluations if e.x < current.x and math.isfinite(level(e))), key=lambda e: e.x)
    if len(below) < 2 or not math.isfinite(level(current)):
        return False
    gain = level(current) - level(below[-1])
    return gain <= SATURATION * max(abs(level(current)), 1e-9) and current.x >= 2 * below[0].x


def solve_at_duration(study: Study, duration: float, guess) -> _Evaluation:
    started = time.perf_counter()
    variant = study.variant(duration)
    result = solve(
        variant, initial_guess=retimed_warm_start(guess, duration), sensitivities=False, **study.solve_options()
    )
    slope = (result.get("sensitivities") or {}).get("trajectory.duration")
    return study.record(duration, result, started, slope=slope)


def solve_at_scale(study: Study, factor: float, guess) -> _Evaluation:
    started = time.perf_counter()
    variant = study.variant(factor)
    result = solve(variant, initial_guess=guess, sensitivities=False, **study.solve_options())
    sens = result.get("sensitivities") or {}
    slope = None
    if all(key in sens for key in study.keys):
        # d m* / d s = sum over the scaled fields of (nominal value) * d m* / d p
        slope = sum(float(study.problem.get_value(key)) * float(sens[key]) for key in study.keys)
    return study.record(factor, result, started, slope=slope)
