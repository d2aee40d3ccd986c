"""Load diagrams (DESIGN section 11): m* over a grid of payload centre-of-mass offsets.

A robot vendor's load diagram gives the allowed payload mass against the
distance of its centre of mass from the flange: ``L_z`` along the flange's z
axis and ``L_xy`` away from it. Here the payload's centre of mass is put at
``(L_xy, 0, L_z)`` in the tip frame (DH frame n or the URDF ``robot.tip``
link; the tool point, and so the path, stays where the problem puts it) and
the DLCC ``m*`` is solved at every grid point, with the payload's shape or
inertia per kg carried along. The grid is a :func:`dlcc.sweep.sweep` over
``payload.cog[2]`` and ``payload.cog[0]``: local workers, a Dask cluster, rows
streamed to a CSV file and resumed from it. Drawn as the vendors draw theirs:
level lines of m* in the ``(L_xy, L_z)`` plane (:func:`dlcc.plots_load.plot_load_diagram`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from dlcc.labels import binding_text, joint_labels
from dlcc.problem.schema import ProblemError
from dlcc.sweep import sweep

LZ_KEY = "payload.cog[2]"
"""The key path of ``L_z`` (m): the payload's centre of mass along the tip z axis."""
LXY_KEY = "payload.cog[0]"
"""The key path of ``L_xy`` (m): the payload's centre of mass along the tip x axis."""


@dataclass(frozen=True)
class LoadDiagram:
    """m* over a grid of payload centre-of-mass offsets.

    Attributes
    ----------
    problem : str
        Problem name.
    method : str
        ``"collocation"`` or ``"pointwise"``.
    lz : numpy.ndarray (a,)
        ``L_z`` values, m (the rows).
    lxy : numpy.ndarray (b,)
        ``L_xy`` values, m (the columns).
    payload : numpy.ndarray (a, b)
        m*, kg; ``nan`` where the point was not solved (or has no row yet).
    status : numpy.ndarray of object (a, b)
        The solver's status per point (``None``: no row).
    binding : numpy.ndarray of object (a, b)
        What bound m* (``"torque-speed envelope of joints[5] (wrist_3_joint)"``), ``None``
        unless solved.
    rows : list of dict
        The sweep's rows (:func:`dlcc.sweep.sweep`).
    """

    problem: str
    method: str
    lz: np.ndarray
    lxy: np.ndarray
    payload: np.ndarray
    status: np.ndarray
    binding: np.ndarray
    rows: list = field(default_factory=list, repr=False)

    @property
    def success(self) -> np.ndarray:
        """(a, b) bool: the points with a payload."""
        return np.isfinite(self.payload)

    @property
    def complete(self) -> bool:
        """True when every point was solved."""
        return bool(np.all(self.success))

    def table(self) -> str:
        """m* (kg) with ``L_z`` down the rows and ``L_xy`` across, m; ``-`` where not solved."""
        head = (
            f"load diagram of {self.problem} ({self.method}): m* (kg) by the payload's centre of "
            "mass, L_z along the tip z axis (rows) and L_xy along tip x (columns), m"
        )
        cells = [["L_z \\ L_xy"] + [f"{v:g}" for v in self.lxy]]
        for i, lz in enumerate(self.lz):
            cells.append([f"{lz:g}"] + ["-" if not math.isfinite(m) else f"{m:.4g}" for m in self.payload[i]])
        widths = [max(len(row[k]) for row in cells) for k in range(len(cells[0]))]
        lines = [head] + ["  " + "  ".join(text.rjust(w) for text, w in zip(row, widths)) for row in cells]
        failed = int(np.sum(~self.success))
        if failed:
            lines.append(f"  {failed} of {self.payload.size} points not solved ('-')")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-able: ``problem``, ``method``, ``lz_m``, ``lxy_m``, ``payload_kg`` (rows of L_z,
        null where not solved), ``status`` and ``binding`` (the same layout)."""

        def finite(value):
            return float(value) if math.isfinite(value) else None

        return {
            "problem": self.problem,
            "method": self.method,
            "lz_m": [float(v) for v in self.lz],
            "lxy_m": [float(v) for v in self.lxy],
            "payload_kg": [[finite(m) for m in row] for row in self.payload],
            "status": [list(row) for row in self.status],
            "binding": [list(row) for row in self.binding],
        }


def _values(name: str, values, label: str) -> np.ndarray:
    array = np.asarray(list(values) if not hasattr(values, "shape") else values, dtype=float).ravel()
    if array.size == 0:
        raise ProblemError(f"{label}: {name}: give at least one offset, m")
    if not np.all(np.isfinite(array)):
        raise ProblemError(f"{label}: {name}: offsets must be finite numbers, m (got {array.tolist()})")
    if np.unique(array).size != array.size:
        raise ProblemError(f"{label}: {name}: an offset is given twice (got {array.tolist()})")
    return array


def load_diagram(
    problem,
    lz: Sequence[float],
    lxy: Sequence[float],
    method: str | None = None,
    nodes: int | None = None,
    workers: int | None = 1,
    scheduler=None,
    out=None,
    progress: bool = False,
    max_time: float | None = None,
    **solver_options,
) -> LoadDiagram:
    """m* over the payload's centre of mass at ``(L_xy, 0, L_z)`` in the tip frame.

    Parameters
    ----------
    problem : dlcc.Problem
        Its tool, path and the payload's inertia per kg stay; only
        ``payload.cog`` moves.
    lz, lxy : sequence of float
        ``L_z`` (along the tip z axis) and ``L_xy`` (along tip x) values, m.
    method, nodes, workers, scheduler, out, progress, max_time, **solver_options
        As :func:`dlcc.sweep.sweep` takes them (``out``: CSV file with the
        columns ``payload.cog[2]``, ``payload.cog[0]`` and the result columns;
        running the same diagram again resumes it).

    Returns
    -------
    LoadDiagram

    Raises
    ------
    ProblemError
        Empty, repeated or non-finite offsets, a grid point the problem
        rejects, bad solver options or an ``out`` file of another sweep;
        raised before anything is solved or written.
    """
    label = problem.source or problem.name
    lz = _values("lz", lz, label)
    lxy = _values("lxy", lxy, label)
    base = problem.with_values({"payload.cog": [0.0, 0.0, 0.0]})
    rows = sweep(
        base,
        vary={LZ_KEY: lz.tolist(), LXY_KEY: lxy.tolist()},
        method=method,
        nodes=nodes,
        workers=workers,
        scheduler=scheduler,
        out=out,
        progress=progress,
        max_time=max_time,
        **solver_options,
    )
    payload = np.full((lz.size, lxy.size), np.nan)
    status = np.full((lz.size, lxy.size), None, dtype=object)
    binding = np.full((lz.size, lxy.size), None, dtype=object)
    where = {(float(a), float(b)): (i, j) for i, a in enumerate(lz) for j, b in enumerate(lxy)}
    labels = joint_labels(problem)
    for row in rows:
        i, j = where[(float(row[LZ_KEY]), float(row[LXY_KEY]))]
        status[i, j] = row.get("status")
        if row.get("success") and row.get("payload_kg") is not None:
            payload[i, j] = float(row["payload_kg"])
            binding[i, j] = binding_text(row.get("binding_kind"), row.get("binding_joint"), labels)
    return LoadDiagram(
        problem=problem.name,
        method=method or problem.solver.method,
        lz=lz,
        lxy=lxy,
        payload=payload,
        status=status,
        binding=binding,
        rows=list(rows),
    )
