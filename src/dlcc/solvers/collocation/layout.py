"""Named layouts: the NLP parameter vector and the key of a cached transcription."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dlcc.model.orientation import nlp_bound


@dataclass(frozen=True)
class ParameterLayout:
    """Slices of the NLP parameter vector ``p`` of a mesh with ``points`` points.

    ``p = (R_p, tau_s (n), w_0 (n), k (ne), T, q_start (n), q_goal (n),
    p_d (3 points), q_ref (n points), theta_p, R_d (9 points))`` in m, N m,
    rad/s, N m/rad, s, rad, rad, m, rad, rad and - (each ``R_d`` column by
    column). These are parameters so that the multipliers give ``dm*/dp`` and
    one NLP serves a whole sweep. ``theta_p`` is the bound the NLP imposes
    (:func:`dlcc.model.orientation.nlp_bound`); ``pi`` (no row reads it)
    without ``constraints.orientation``.
    """

    n: int
    ne: int
    points: int

    def _sizes(self):
        n, ne, P = self.n, self.ne, self.points
        return (
            ("deflection", 1),
            ("stall_torque", n),
            ("no_load_speed", n),
            ("stiffness", ne),
            ("duration", 1),
            ("q_start", n),
            ("q_goal", n),
            ("tool_desired", 3 * P),
            ("q_reference", n * P),
            ("orientation", 1),
            ("orientation_desired", 9 * P),
        )

    def slices(self) -> dict:
        """Name -> ``slice`` into ``p``."""
        out, start = {}, 0
        for name, size in self._sizes():
            out[name] = slice(start, start + size)
            start += size
        return out

    def __getitem__(self, name: str) -> slice:
        return self.slices()[name]

    @property
    def size(self) -> int:
        """Length of ``p``."""
        return sum(size for _, size in self._sizes())

    def split(self, p) -> dict:
        """Name -> part of a symbolic or numeric ``p`` (tool points (3, P), q_ref (n, P))."""
        parts = {name: p[s] for name, s in self.slices().items()}
        for name in ("deflection", "duration", "orientation"):
            parts[name] = parts[name][0]
        return parts

    def of_problem(self, model, problem, path, duration: float, t) -> np.ndarray:
        """``p`` of a problem: its drives, R_p and theta_p, its path sampled at ``t`` (s,
        ``points`` of them)."""
        return self.pack(
            deflection=problem.constraints.deflection,
            stall_torque=np.where(np.isnan(model.stall_torque), 1.0, model.stall_torque),
            no_load_speed=np.where(np.isnan(model.no_load_speed), 1.0, model.no_load_speed),
            stiffness=model.stiffness,
            duration=duration,
            q_start=path.start_pose(),
            q_goal=path.evaluate(duration)[0],
            tool_desired=path.tool_desired(t).T,
            q_reference=path.evaluate(t)[0].T,
            **orientation_parameters(problem, path, t),
        )

    def pack(self, **values) -> np.ndarray:
        """``p`` from its named parts (arrays are flattened column-major, one point a column)."""
        out = np.zeros(self.size)
        for name, s in self.slices().items():
            out[s] = np.asarray(values[name], dtype=float).ravel(order="F")
        return out


def orientation_parameters(problem, path, t) -> dict:
    """``orientation`` (theta_p, rad; pi when not set) and ``orientation_desired`` (the desired
    tool frames at ``t``, s, each column by column: (9, points)) of :class:`ParameterLayout`."""
    theta = nlp_bound(problem.constraints.orientation)
    frames = np.asarray(path.rotation_desired(np.asarray(t, dtype=float)), dtype=float).reshape(-1, 3, 3)
    return {
        "orientation": np.pi if theta is None else theta,
        "orientation_desired": frames.transpose(0, 2, 1).reshape(-1, 9).T,
    }


def orientation_kind(problem) -> str | None:
    """Whether the NLP bounds the tool's orientation: None (``constraints.orientation`` not set),
    ``"bound"`` (theta_p > 0) or ``"exact"`` (theta_p = 0, bounded by
    :data:`dlcc.model.orientation.EXACT_ANGLE`; its dm*/dtheta_p is one-sided). Both have
    the one scaled trace row per point."""
    theta = problem.constraints.orientation
    if theta is None:
        return None
    return "exact" if theta == 0 else "bound"


@dataclass(frozen=True)
class TranscriptionKey:
    """What fixes the structure of a collocation NLP (a cached NLP serves equal keys)."""

    model_id: int
    fractions: tuple
    scheme: str
    degree: int
    mode: str
    settle: bool
    cube_axes: tuple
    line_joints: tuple
    scales: tuple
    payload_scale: float
    limits: tuple
    torque_limit: tuple
    regularization: float
    ipopt: tuple
    orientation: str | None = None
    ratings: tuple = ()
