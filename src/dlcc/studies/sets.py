"""The exact pointwise sets of the design studies (:mod:`dlcc.studies`): the envelope rows
of the pointwise algorithm as polynomials in the speed-up ``r = T_0 / T`` or the motor
scale ``s``, interpolated exactly, and the set of values that carry the payload."""

from __future__ import annotations

import math
import time

import numpy as np

from dlcc.model import build_model
from dlcc.model.drives import cycle_mean, sample_weights
from dlcc.model.envelope import envelope_rows
from dlcc.model.flat import motor_motion
from dlcc.solvers import solve
from dlcc.studies.search import (
    CARRY_TOLERANCE,
    EXACT_MARGIN,
    FRONT_POINTS,
    MAX_DURATION_FACTOR,
    MOTOR_FIELDS,
    NOISE,
    Outcome,
    Study,
    bracket_search,
    scenario_list,
)
from dlcc.trajectory import build_path


# --------------------------------------------------------------------------- exact pointwise sets
def fastest_pointwise(study: Study, tolerance: float) -> Outcome:
    problem = study.problem
    t0 = float(problem.trajectory.duration)
    rows = RowPolynomials.for_durations(problem, study.payload)
    windows = rows.carrying_set()
    study.extra["windows"] = [[_duration(t0, b), _duration(t0, a)] for a, b in reversed(windows)]
    if not windows:
        study.warnings.append(
            "the exact actuator limit: no duration carries the payload "
            "(at no load or with it, some sample leaves the envelope at every T)"
        )
        return Outcome("no_duration_carries_payload")
    top = windows[-1][1]
    if math.isinf(top):
        study.warnings.append(
            "the payload is carried at every duration, however short: the path has no motion that loads the motors"
        )
        return Outcome("search_failed")
    if len(windows) > 1:
        study.warnings.append(
            f"m*(T) is not monotone: the actuators carry the payload on {len(windows)} separate "
            f"duration windows ({_show_windows(study.extra['windows'])}); the fastest is the start of "
            f"the first"
        )
    duration = t0 / (top * (1 - EXACT_MARGIN))
    grid = np.geomspace(duration / 2, duration * 2, FRONT_POINTS)
    blocks = [_duration_rows(variant, 1.0) for variant in scenario_list(problem)]
    study.extra["front"] = {
        "duration_s": grid.tolist(),
        "payload_kg": RowPolynomials.capacity(blocks, t0 / grid).tolist(),
        "label": "actuator limit (exact, pointwise)",
    }
    started = time.perf_counter()
    evaluation = study.record(duration, solve(study.variant(duration), sensitivities=False), started, exact=True)
    if evaluation.carries:
        return Outcome("found", evaluation)
    if evaluation.result.get("status") == "simulation_failed" or not accuracy_applies(problem):
        study.warnings.append(
            f"the pointwise solve at the exact actuator limit T = {duration:.9g} s "
            f"does not carry the payload ({evaluation.result.get('status')})"
        )
        return Outcome("search_failed")

    # the accuracy coefficient binds: search upwards from the actuator limit on full solves
    def evaluate(x, guess):
        begun = time.perf_counter()
        return study.record(x, solve(study.variant(x), sensitivities=False), begun)

    def evaluate_first(x, guess):
        return evaluation if x == duration else evaluate(x, guess)

    return bracket_search(
        study,
        evaluate_first,
        duration,
        tolerance,
        upper=min(_duration(t0, windows[0][0]), MAX_DURATION_FACTOR * duration),
        lower=duration,
        none_status="no_duration_carries_payload",
    )


def size_pointwise(study: Study) -> Outcome:
    rows = RowPolynomials.for_scales(study.problem, study.payload, study.keys)
    windows = rows.carrying_set()
    study.extra["windows"] = [[a, b] for a, b in windows]
    if not windows:
        study.warnings.append(
            "no scale of the named fields keeps every sample inside the envelope "
            "with the payload (the unscaled drives or fields limit it)"
        )
        return Outcome("no_scale_carries_payload")
    bottom = windows[0][0]
    if bottom <= 0:
        study.warnings.append("the payload is carried however small the scaled fields are: they do not limit it")
        return Outcome("search_failed")
    if len(windows) > 1:
        study.warnings.append(
            f"m*(s) is not monotone: the payload is carried on {len(windows)} separate windows of "
            f"the scale ({_show_windows(study.extra['windows'])}); the smallest is the start of the first"
        )
    factor = bottom * (1 + EXACT_MARGIN)
    if not build_model(study.problem).ratings.any:
        # the front reads every row as affine in the payload, which the cycle ratings are not
        grid = np.geomspace(factor / 2, factor * 2, FRONT_POINTS)
        blocks = [_scale_rows(variant, 1.0, study.keys) for variant in scenario_list(study.problem)]
        study.extra["front"] = {
            "scale": grid.tolist(),
            "payload_kg": RowPolynomials.capacity(blocks, grid).tolist(),
            "label": "actuator limit (exact, pointwise)",
        }
    started = time.perf_counter()
    evaluation = study.record(factor, solve(study.variant(factor), sensitivities=False), started, exact=True)
    if evaluation.carries:
        return Outcome("found", evaluation)
    if accuracy_applies(study.problem):
        accuracy = np.asarray((evaluation.result.get("coefficients") or {}).get("accuracy", []), dtype=float)
        limit = (
            float(np.nanmin(accuracy)) * float(evaluation.result.get("experimental_mass_kg") or math.nan)
            if accuracy.size
            else math.nan
        )
        if limit < study.payload * (1 - CARRY_TOLERANCE):
            study.warnings.append(
                f"the accuracy cube limits the payload to {max(limit, 0.0):.6g} kg whatever the motors "
                f"(the pointwise accuracy coefficient does not depend on them)"
            )
            return Outcome("no_scale_carries_payload")
    study.warnings.append(
        f"the pointwise solve at the exact actuator limit s = {factor:.9g} does not "
        f"carry the payload ({evaluation.result.get('status')})"
    )
    return Outcome("search_failed")


def accuracy_applies(problem) -> bool:
    """The pointwise accuracy coefficient is computed: a cube (R_p > 0) or an orientation bound."""
    return problem.constraints.deflection > 0 or (problem.constraints.orientation or 0.0) > 0


def _duration(t0: float, r: float) -> float:
    return math.inf if r <= 0 else (0.0 if math.isinf(r) else t0 / r)


def _show_windows(windows) -> str:
    return ", ".join(f"[{a:.6g}, {b:.6g}]" for a, b in windows[:4]) + (", ..." if len(windows) > 4 else "")


class RowPolynomials:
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
    def for_durations(cls, problem, payload: float) -> "RowPolynomials":
        """Rows in ``r = T_0 / T`` (degree 4): the path's rates scale by ``r^k``."""
        blocks = [_duration_rows(variant, payload) for variant in scenario_list(problem)]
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
    def for_scales(cls, problem, payload: float, keys) -> "RowPolynomials":
        """Rows times ``s`` in the factor ``s`` on the drive fields ``keys`` (degree 2)."""
        blocks = [_scale_rows(variant, payload, keys) for variant in scenario_list(problem)]
        return cls._fit(blocks, degree=2, weight=lambda z: z)

    @classmethod
    def _fit(cls, blocks, degree: int, weight) -> "RowPolynomials":
        nodes = np.linspace(0.5, 2.0, degree + 1)
        check = 3.0
        coefficients, scales = [], []
        vander = np.vander(nodes, degree + 1, increasing=True)
        for rows_at, keep in blocks:
            values = np.array([weight(z) * rows_at(z)[keep] for z in nodes])  # (d + 1, R)
            coeffs = np.linalg.solve(vander, values).T  # (R, d + 1)
            predicted = coeffs @ (check ** np.arange(degree + 1))
            actual = weight(check) * rows_at(check)[keep]
            magnitude = np.maximum(np.abs(values).max(axis=0), np.abs(actual))
            if np.any(np.abs(predicted - actual) > 1e-7 * np.maximum(magnitude, 1e-9)):
                raise RuntimeError(
                    "the envelope rows are not polynomial in the study's variable (is the path timed uniformly?)"
                )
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
            real = np.where(np.abs(eig.imag) <= 1e-9 * np.maximum(np.abs(eig.real), 1e-300), eig.real, np.nan)
            real = np.where(real > 0, real, np.nan)
            roots[idx, :k] = np.sort(real, axis=1)
        roots = np.sort(roots, axis=1)  # nan last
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
        scaled = tuple(s * r**k for k, s in enumerate(samples))
        motion = motor_motion(model, scaled, (0.0, payload), inverse)
        return _row_values(
            model.stall_torque, model.no_load_speed, model.torque_limit, motion["u"], motion["w"]
        ).ravel()

    return rows_at, _kept_rows(model, t.size)


def _scale_rows(problem, payload: float, keys):
    """``rows_at(s)`` with the drive fields ``keys`` times ``s``; rows at no load and at ``payload``.

    With drive ratings their rules are rows too (:func:`_rating_rows`): the RMS torque less
    ``s`` times a scaled rated torque, the cube mean and peak of the gear torque and the
    input speed less their (unscaled) ratings.
    """
    model = build_model(problem)
    path = build_path(problem, model)
    t = np.linspace(0.0, float(path.duration), int(problem.solver.nodes))
    samples = path.evaluate(t)
    motion = motor_motion(model, samples, (0.0, payload), problem.solver.inverse_model)
    scaled = {name: np.zeros(model.n, dtype=bool) for name in MOTOR_FIELDS + ("rated_torque",)}
    for key in keys:
        drive_key, name = key.rsplit(".", 1)
        scaled[name][model.drive_keys.index(drive_key.removesuffix(".motor"))] = True
    kept = _kept_rows(model, t.size)
    rated = None
    if model.ratings.any:
        rated = _rating_rows(problem, model, path, t, samples, motion, (0.0, payload))
        kept = np.concatenate([kept.reshape(2, -1), rated[1]], axis=1).ravel()

    def rows_at(s):
        fields = [np.where(scaled[name], s, 1.0) * getattr(model, name) for name in MOTOR_FIELDS]
        rows = _row_values(*fields, motion["u"], motion["w"])
        if rated is None:
            return rows.ravel()
        return np.concatenate([rows.reshape(2, -1), rated[0](np.where(scaled["rated_torque"], s, 1.0))], axis=1).ravel()

    return rows_at, kept


def _rating_rows(problem, model, path, t, samples, motion, masses):
    """The rating rules as rows ``value - limit <= 0`` at no load and at the payload (2, R):
    ``(rows(scale), kept)`` with ``scale`` (n,) multiplying the thermal ratings."""
    ratings = model.ratings
    duration = float(path.duration)
    cycle = problem.trajectory.cycle
    weights = sample_weights(t)
    q_goal = path.evaluate(duration)[0]
    blocks = []
    for k, mass in enumerate(masses):
        tau = model.map(model.inverse_dynamics, *samples[:3], float(mass))
        hold = np.asarray(model.gravity_torque(q_goal, float(mass))).ravel()
        rms = np.sqrt(cycle_mean(weights, motion["u"][k], hold, cycle - duration, cycle, 2))
        cube = np.cbrt(cycle_mean(weights, tau, hold, cycle - duration, cycle, 3))
        instant = np.concatenate(
            [
                np.stack([tau, -tau], axis=1) - ratings.peak,
                np.stack([motion["w"][k], -motion["w"][k]], axis=1) - ratings.speed,
            ],
            axis=1,
        )
        blocks.append((rms, cube, instant.ravel()))

    def rows(scale):
        return np.array(
            [
                np.concatenate([rms - scale * ratings.thermal, cube - ratings.average, instant])
                for rms, cube, instant in blocks
            ]
        )

    return rows, ~np.isnan(rows(np.ones(model.n)))
