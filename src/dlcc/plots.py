"""Matplotlib figures of solve results, simulations and sweeps.

Every function builds a :class:`matplotlib.figure.Figure` on an Agg canvas
(no pyplot, no window, nothing shown), saves it to ``path`` when one is
given (the format follows the file extension, PNG by default) and returns
it. The data drawn are the inputs unchanged (SI units: s, rad or m, N m or
N, m, J, kg), so a figure can be checked through its lines.
"""

from __future__ import annotations

import json
import math
import os
import textwrap
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from dlcc.labels import (
    axis_label,
    binding_text,
    force_unit,
    joint_label,
    joint_labels,
    joint_unit,
    label_from,
)
from dlcc.model import build_model
from dlcc.sensitivity import ranked
from dlcc.simulate import simulate
from dlcc.sweep import RESULT_COLUMNS, read_csv

if TYPE_CHECKING:
    from matplotlib.figure import Figure

_AXES = ("x", "y", "z")
_SHORT_KIND = {"torque-speed": "ts", "torque-limit": "tl", "cube": "cube"}
_DPI = 120
_OUTSIDE = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0}
"""Legend placement of the result and simulation panels: right of the axes, off the curves."""
_CHAR_EM = 0.6
"""Average width of a character of matplotlib's default font (DejaVu Sans), in em: what
:func:`_fit` wraps by (its digits and lower case letters are 0.55-0.65 em)."""
_PANEL_IN = 2.2
"""Height of one joint's torque panel in :func:`plot_result`, inches."""


def plot_result(result, problem, path: str | os.PathLike | None = None) -> Figure:
    """Figure of one solve: joint motion, torques against their envelope, tool deviation.

    Parameters
    ----------
    result : dlcc.result.DLCCResult
        Uses ``trajectory`` (``t``, ``q``, ``theta``, ``u``, ``upper``,
        ``lower``, ``tool``, ``tool_desired``), ``payload``, ``success``,
        ``status``, ``method`` and ``binding``.
    problem : dlcc.Problem
        Joint types and drives (``theta`` is drawn for elastic joints only)
        and ``R_p`` (``constraints.deflection``).
    path : str or path-like, optional
        Where to save the figure.

    Returns
    -------
    matplotlib.figure.Figure
        ``n + 2`` axes, top to bottom: joint positions ``q`` (solid) and
        motor positions ``theta`` (dashed), rad or m; one axes per joint
        with the motor torque ``u`` and the envelope ``upper``/``lower``,
        N m or N; the tool deviation ``p - p_d`` per axis with lines at
        ``+R_p`` and ``-R_p``, m; with ``constraints.orientation`` (a
        trajectory with ``tool_angle``) one more: the tool's angle to its
        desired frame with the bound ``theta_p``, rad. A vertical line marks
        the binding time.
        Joints are named ``joints[i]`` as in the key paths; legends sit to
        the right of their axes. A result without a trajectory gives one
        axes with a note.
    """
    trajectory = _get(result, "trajectory") or {}
    n = problem.n
    if trajectory.get("t") is None:
        fig = _figure(7.0, 2.5)
        ax = fig.add_subplot()
        ax.set_axis_off()
        ax.text(
            0.5,
            0.5,
            _fit(f"{_headline(result, problem)}\n(no trajectory to plot)", 7.0, 10.0),
            ha="center",
            va="center",
            transform=ax.transAxes,
        )
        return _save(fig, path)

    t = np.asarray(trajectory["t"], dtype=float)
    angle = trajectory.get("tool_angle")
    count = n + 2 + (angle is not None)
    fig = _figure(8.0, _PANEL_IN * count)
    axes = fig.subplots(count, 1, sharex=True, squeeze=False)[:, 0]
    fig.suptitle(_fit(_headline(result, problem), 8.0, 12.0))
    binding = _get(result, "binding") or {}

    _plot_positions(axes[0], t, trajectory, problem)

    u = _array(trajectory.get("u"))
    upper = _array(trajectory.get("upper"))
    lower = _array(trajectory.get("lower"))
    for i in range(n):
        ax = axes[1 + i]
        if u is not None:
            ax.plot(t, u[:, i], color="C0", label="u")
        if upper is not None:
            ax.plot(t, upper[:, i], color="C3", linestyle="--", label="upper limit")
        if lower is not None:
            ax.plot(t, lower[:, i], color="C3", linestyle=":", label="lower limit")
        # a named joint's label is longer than its panel is high: wrapped onto lines that fit
        ax.set_ylabel(
            _fit(f"{joint_label(problem, i)} {_effort(problem, i)} ({force_unit(problem, i)})", _PANEL_IN - 0.3, 10.0)
        )
        if binding.get("joint") == i:
            _mark_binding(ax, binding)
        ax.legend(fontsize="small", **_OUTSIDE)

    deviation_ax = axes[n + 1]
    _plot_deviation(deviation_ax, t, trajectory.get("tool"), trajectory.get("tool_desired"), problem)
    if binding.get("kind") and binding.get("joint") is None and binding.get("kind") != "orientation":
        _mark_binding(deviation_ax, binding)
        deviation_ax.legend(fontsize="small", **_OUTSIDE)
    if angle is not None:
        angle_ax = axes[n + 2]
        _plot_angle(angle_ax, t, angle, problem)
        if binding.get("kind") == "orientation":
            _mark_binding(angle_ax, binding)
            angle_ax.legend(fontsize="small", **_OUTSIDE)
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def plot_simulation(sim, problem, path: str | os.PathLike | None = None) -> Figure:
    """Figure of a simulation: joint motion, torques, tool deviation, energy.

    Parameters
    ----------
    sim : dlcc.simulate.SimulationResult
        Uses ``t``, ``q``, ``theta``, ``u``, ``tool``, ``tool_desired`` and
        ``energy``.
    problem : dlcc.Problem
    path : str or path-like, optional
        Where to save the figure.

    Returns
    -------
    matplotlib.figure.Figure
        Four axes: joint and motor positions (rad or m); motor torques
        ``u`` of every joint (N m or N); tool deviation ``p - p_d`` per
        axis with ``±R_p`` lines (m) -- the tool position itself when the
        simulation has no desired path; total mechanical energy (J).
    """
    t = np.asarray(_get(sim, "t"), dtype=float)
    fig = _figure(8.0, 9.0)
    axes = fig.subplots(4, 1, sharex=True, squeeze=False)[:, 0]
    payload = _get(sim, "payload")
    title = f"{problem.name}: simulation"
    if payload is not None:
        title += f", payload {payload:.4g} kg"
    fig.suptitle(_fit(title, 8.0, 12.0))

    _plot_positions(axes[0], t, {"q": _get(sim, "q"), "theta": _get(sim, "theta")}, problem)

    u = _array(_get(sim, "u"))
    if u is not None:
        for i in range(problem.n):
            axes[1].plot(t, u[:, i], color=f"C{i}", label=f"u {joint_label(problem, i)}")
        axes[1].legend(fontsize="small", **_OUTSIDE)
    axes[1].set_ylabel(f"motor torque ({_force_units(problem)})")

    _plot_deviation(axes[2], t, _get(sim, "tool"), _get(sim, "tool_desired"), problem)

    energy = _array(_get(sim, "energy"))
    if energy is not None:
        axes[3].plot(t, energy, color="C0", label="energy")
        axes[3].legend(fontsize="small", **_OUTSIDE)
    axes[3].set_ylabel("energy (J)")
    axes[3].set_xlabel("time (s)")
    return _save(fig, path)


def plot_sweep(
    rows: Sequence[Mapping], keys: Sequence[str] | None = None, path: str | os.PathLike | None = None, problem=None
) -> Figure:
    """Figure of a sweep: payload against the varied parameter(s).

    Parameters
    ----------
    rows : sequence of dict
        Rows as :func:`dlcc.sweep.sweep` returns them.
    keys : sequence of str, optional
        The varied key paths (1 or 2); default: every column that is not a
        result column.
    path : str or path-like, optional
        Where to save the figure.
    problem : dlcc.Problem, optional
        Resolves joint-type-dependent units of the keys (N m or N, ...);
        without it both are named.

    Returns
    -------
    matplotlib.figure.Figure
        One key: a grey line of ``payload_kg`` (kg) against the values
        (sorted when numeric, gaps at failed points), then one marker
        series per binding (kind, joint) labelled like
        ``"torque-speed envelope of joints[0]"``, and failed points as red
        crosses at 0 labelled ``"failed"``; the title names the output and
        the key (``"DLCC payload (kg) against constraints.deflection"``),
        the x label the key and its unit (:func:`dlcc.labels.key_unit`).
        Two keys: a heatmap of ``payload_kg`` (first key across, second key
        up, NaN where failed), each cell annotated with the payload and a
        short binding code (``ts``: torque-speed, ``tl``: torque limit,
        ``cube``, then the joint, ``joints[0]``), plus a colour bar; axis
        labels with units, the title names both keys.

    Raises
    ------
    ValueError
        No rows, or not one or two keys.
    """
    rows = list(rows)
    if not rows:
        raise ValueError("no sweep rows to plot")
    if keys is None:
        keys = [key for key in rows[0] if key not in RESULT_COLUMNS]
    keys = list(keys)
    if len(keys) == 1:
        return _save(_sweep_line(rows, keys[0], problem), path)
    if len(keys) == 2:
        return _save(_sweep_heatmap(rows, keys, problem), path)
    raise ValueError(f"a sweep figure shows one or two varied keys (got {len(keys)}: {', '.join(keys)})")


TORNADO_TOP = 30  # bars of the tornado chart that dlcc solve --plot and dlcc plot draw


def plot_sensitivities(result, path: str | os.PathLike | None = None, top: int | None = None) -> Figure:
    """Tornado chart of the elasticities ``(p / m*) dm*/dp`` of one solve.

    Parameters
    ----------
    result : dlcc.result.DLCCResult or dict
        A result, or the object of ``dlcc solve --json``: uses
        ``elasticities``, ``binding``, ``problem``, ``method`` and the
        payload.
    path : str or path-like, optional
        Where to save the figure.
    top : int, optional
        Draw only the ``top`` largest |elasticity| (default: every defined one; the
        command line draws :data:`TORNADO_TOP`); the x label counts those left out.

    Returns
    -------
    matplotlib.figure.Figure
        One axes: a horizontal bar per parameter (key path on the y axis),
        largest |elasticity| at the top, positive bars blue, negative red,
        each labelled with its value; the title names the problem, the
        payload and the binding constraint; undefined (null) elasticities are
        counted in the x label. No defined elasticity gives one axes with a
        note.
    """
    rows = [r for r in ranked(result) if r[4] is not None]
    undefined = len(ranked(result)) - len(rows)
    smaller = max(0, len(rows) - top) if top is not None else 0
    if top is not None:
        rows = rows[:top]
    fig = _figure(8.0, max(2.5, 1.2 + 0.32 * len(rows)))
    ax = fig.add_subplot()
    binding = _get(result, "binding") or {}
    payload = _get(result, "payload")
    if payload is None or (isinstance(payload, float) and math.isnan(payload)):
        payload = _get(result, "payload_kg")
    if payload is None:
        payload = (_get(result, "extra") or result).get("candidate_payload_kg")
    title = f"{_get(result, 'problem') or 'result'}: {_get(result, 'method') or 'solve'}"
    if payload is not None:
        title += f", m* = {float(payload):.4g} kg"
    if binding.get("kind"):
        title += "\nbound by the " + _binding_with_source(binding, _get(result, "joint_labels"))
    ax.set_title(title, fontsize="medium")
    if not rows:
        ax.set_axis_off()
        ax.text(0.5, 0.5, "no defined elasticities", ha="center", va="center", transform=ax.transAxes)
        return _save(fig, path)
    values = np.array([r[4] for r in rows], dtype=float)
    y = np.arange(len(rows))[::-1]
    ax.barh(y, values, color=["C0" if v >= 0 else "C3" for v in values], height=0.6)
    ax.set_yticks(y, [r[0] for r in rows], fontsize="small")
    ax.axvline(0.0, color="k", linewidth=0.8)
    for yi, v in zip(y, values):
        ax.annotate(
            f"{v:+.3g}",
            (v, yi),
            xytext=(4 if v >= 0 else -4, 0),
            textcoords="offset points",
            ha="left" if v >= 0 else "right",
            va="center",
            fontsize="x-small",
        )
    span = max(float(np.max(np.abs(values))), 1e-12)
    ax.set_xlim(
        -1.25 * span if np.any(values < 0) else -0.05 * span, 1.25 * span if np.any(values > 0) else 0.05 * span
    )
    label = "elasticity (p / m*) dm*/dp (% payload per % parameter)"
    if smaller:
        label += f"\nthe {len(rows)} largest of {len(rows) + smaller} drawn"
    if undefined:
        label += f"\n{undefined} undefined (null) not drawn"
    ax.set_xlabel(label)
    ax.grid(True, axis="x", alpha=0.3)
    # the title is centred on the axes, which the key paths push right: wrap it to their width
    fig.draw_without_rendering()
    ax.set_title(_fit(title, ax.get_position().width * fig.get_figwidth(), 10.0), fontsize="medium")
    return _save(fig, path)


def sensitivity_path(path: str | os.PathLike) -> str:
    """``result-sensitivities.png`` next to ``result.png``: where ``--plot`` puts the tornado chart."""
    root, ext = os.path.splitext(os.fspath(path))
    return f"{root}-sensitivities{ext or '.png'}"


def plot_file(path_in: str | os.PathLike, out: str | os.PathLike | None = None, kind: str = "summary") -> Figure:
    """Draw a saved result: a sweep CSV or a ``dlcc solve --json`` file.

    Parameters
    ----------
    path_in : str or path-like
        ``*.csv``: a sweep file (drawn by :func:`plot_sweep`); ``*.json``:
        the object written by ``dlcc solve --json``. Other extensions are
        recognised by their first character (``{`` or ``[`` for JSON).
    out : str or path-like, optional
        Where to save the figure.
    kind : {"summary", "sensitivities"}
        For a JSON file: the payload bars, or the tornado chart of its
        ``elasticities`` (:func:`plot_sensitivities`).

    Returns
    -------
    matplotlib.figure.Figure
        For a CSV, the sweep figure. The JSON holds no arrays (no
        trajectory), so a JSON file gives a summary bar chart: one bar per
        result (the main one and its ``cross_check``, if any) with the
        payload in kg (0 and a "failed" note when not solved), labelled by
        method and annotated with the binding constraint.

    Raises
    ------
    ValueError
        The file is neither (``dlcc.ProblemError`` for a malformed CSV).
    """
    label = os.fspath(path_in)
    with open(path_in, "rb") as handle:
        raw = handle.read()
    extension = os.path.splitext(label)[1].lower()
    is_json = extension == ".json" or (extension != ".csv" and raw.lstrip()[:1] in (b"{", b"["))
    if not is_json:
        if kind == "sensitivities":
            raise ValueError(f"{label}: a sensitivity chart needs a 'dlcc solve --json' file")
        keys, rows = read_csv(path_in)
        return plot_sweep(rows, keys, out)
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{label}: not a JSON file: {exc}") from None
    if kind == "sensitivities":
        entry = _solve_entries(data, label)[0]
        if not entry.get("elasticities"):
            raise ValueError(f"{label}: the result has no elasticities (not solved?)")
        return plot_sensitivities(entry, out, top=TORNADO_TOP)
    return _save(_summary_bars(_solve_entries(data, label), label), out)


def plot_study(result, problem, path: str | os.PathLike | None = None) -> Figure:
    """Figure of a design study: the payload against the searched variable, the answer marked.

    Parameters
    ----------
    result : dlcc.studies.StudyResult
        Uses ``study``, ``evaluations`` (each ``duration_s`` or ``scale`` with
        ``payload_kg``), ``requested_payload``, ``duration`` / ``scale``, ``success``
        and ``extra["front"]`` (the exact pointwise actuator limit, when present).
    problem : dlcc.Problem
    path : str or path-like, optional
        Where to save the figure.

    Returns
    -------
    matplotlib.figure.Figure
        One axes: the evaluated points (m* in kg against T in s, or against the
        factor s), the exact front as a line where known, the requested payload
        as a horizontal line and the answer as a star with a vertical line.
    """
    study = _get(result, "study")
    key = "duration_s" if study == "fastest" else "scale"
    label = "duration T (s)" if study == "fastest" else "scale factor s (-)"
    fig = _figure(7.0, 4.2)
    ax = fig.add_subplot()
    extra = _get(result, "extra") or {}
    front = extra.get("front")
    if front:
        ax.plot(front[key], front["payload_kg"], color="C0", label=front.get("label", "front"))
    points = [e for e in (_get(result, "evaluations") or []) if e.get("payload_kg") is not None]
    if points:
        points.sort(key=lambda e: e[key])
        ax.plot([e[key] for e in points], [e["payload_kg"] for e in points], "o", color="C1", label="evaluated solves")
    requested = _get(result, "requested_payload")
    if requested is not None:
        ax.axhline(float(requested), color="C3", linestyle="--", label=f"payload {requested:.4g} kg")
    answer = _get(result, "duration" if study == "fastest" else "scale")
    if _get(result, "success") and answer is not None and math.isfinite(answer):
        ax.plot(
            [answer],
            [float(_get(result, "capacity"))],
            "*",
            color="C3",
            markersize=14,
            label=f"{'fastest' if study == 'fastest' else 'smallest'}: {answer:.5g}",
        )
        ax.axvline(answer, color="C3", linewidth=0.8)
    title = f"{problem.name}: {'fastest motion' if study == 'fastest' else 'motor sizing'}"
    if not _get(result, "success"):
        title += f" (no answer: {_get(result, 'status')})"
    ax.set_title(_fit(title, 7.0, 12.0))
    ax.set_xlabel(label)
    ax.set_ylabel("payload capacity m* (kg)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return _save(fig, path)


def plot_scenarios(result, problem, path: str | os.PathLike | None = None) -> Figure:
    """Figure of a robust solve: the one command re-integrated in every scenario.

    Parameters
    ----------
    result : dlcc.result.DLCCResult
        A collocation result of a problem with ``[[scenarios]]``: its ``control``,
        ``payload`` (``extra["candidate_payload_kg"]`` when not solved).
    problem : dlcc.Problem
        With ``scenarios``; each scenario's problem is simulated (adaptive, from its
        own static equilibrium) under the command.
    path : str or path-like, optional

    Returns
    -------
    matplotlib.figure.Figure
        Three axes: the command ``u`` per joint (N m or N); each scenario's tool
        deviation ``max_k |p_k - p_dk|`` (m) with its ``R_p``; each scenario's
        envelope use ``max_j |u_j / tau_s,j + w_j / w_0,j|`` (-, 1 is the
        torque-speed line).
    """
    extra = _get(result, "extra") or {}
    payload = _get(result, "payload") if _get(result, "success") else extra.get("candidate_payload_kg")
    fig = _figure(8.0, 8.0)
    axes = fig.subplots(3, 1, sharex=True, squeeze=False)[:, 0]
    fig.suptitle(_fit(_headline(result, problem) + f", {len(problem.scenarios)} scenarios", 8.0, 12.0))
    if payload is None or not math.isfinite(float(payload)):
        axes[0].text(0.5, 0.5, "(no command to re-integrate)", ha="center", va="center", transform=axes[0].transAxes)
        return _save(fig, path)
    duration = float(problem.trajectory.duration)
    t = np.linspace(0.0, duration, 401)
    u = np.asarray(result.control(t), dtype=float)
    for j in range(problem.n):
        axes[0].plot(t, u[:, j], color=f"C{j}", label=f"u{j + 1}")
    axes[0].set_ylabel(f"command ({_force_units(problem)})")
    axes[0].legend(loc="best", fontsize="small")
    for i, (scenario, variant) in enumerate(zip(problem.scenarios, problem.scenario_problems())):
        sim = simulate(variant, payload=float(payload), control=result, samples=t.size)
        color = f"C{i}"
        if sim.tool_desired is not None:
            deviation = np.max(np.abs(np.asarray(sim.tool) - np.asarray(sim.tool_desired)), axis=1)
            axes[1].plot(sim.t, deviation, color=color, label=scenario.name)
            if variant.constraints.deflection > 0:
                axes[1].axhline(variant.constraints.deflection, color=color, linestyle=":")
        model = build_model(variant)
        use = np.abs(np.asarray(sim.u) / model.stall_torque + np.asarray(sim.thetad) / model.no_load_speed)
        if np.any(np.isfinite(use)):
            axes[2].plot(sim.t, np.nanmax(use, axis=1), color=color, label=scenario.name)
    axes[1].set_ylabel("tool deviation (m)")
    axes[1].legend(loc="best", fontsize="small")
    axes[2].axhline(1.0, color="k", linestyle="--", linewidth=0.8)
    axes[2].set_ylabel("torque-speed use (-)")
    axes[2].set_xlabel("time (s)")
    axes[2].legend(loc="best", fontsize="small")
    return _save(fig, path)


# ---------------------------------------------------------------------------
# Pieces
# ---------------------------------------------------------------------------


def _figure(width: float, height: float) -> Figure:
    # imported here: matplotlib takes 0.4 s to import, which every dlcc command paid
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path) -> Figure:
    if path is not None:
        fig.savefig(path, dpi=_DPI)
    return fig


def _get(obj, name: str):
    if isinstance(obj, Mapping):
        return obj.get(name)
    return getattr(obj, name, None)


def _array(value) -> np.ndarray | None:
    return None if value is None else np.asarray(value, dtype=float)


def _headline(result, problem) -> str:
    method = _get(result, "method") or "solve"
    if _get(result, "success"):
        text = f"{problem.name}: {method}, payload {float(_get(result, 'payload')):.4g} kg"
    else:
        text = f"{problem.name}: {method}, not solved ({_get(result, 'status')})"
    binding = _get(result, "binding") or {}
    if binding.get("kind"):
        text += f", bound by the {binding_text(binding.get('kind'), binding.get('joint'), joint_labels(problem), binding.get('source'))}"
    return text


def _binding_with_source(binding: Mapping, labels) -> str:
    """``"torque limit (URDF <limit effort>) of joints[2] (elbow_joint) at t = 0.1 s"``."""
    text = binding_text(binding.get("kind"), binding.get("joint"), labels, binding.get("source"))
    time_s = binding.get("time_s")
    if time_s is not None and math.isfinite(float(time_s)):
        text += f" at t = {float(time_s):.4g} s"
    return text


def _fit(text: str, width_in: float, fontsize_pt: float) -> str:
    """``text`` wrapped onto lines that fit ``width_in`` inches at ``fontsize_pt`` points
    (:data:`_CHAR_EM`): a line too long breaks first before its ``bound by`` clause, then
    at spaces; lines already shorter, and words longer, stay whole."""
    chars = max(8, int(width_in * 72.0 / (_CHAR_EM * fontsize_pt)))
    lines = []
    for line in text.split("\n"):
        if len(line) > chars:
            line = line.replace(", bound by ", ",\nbound by ", 1)
        lines.extend(
            textwrap.fill(part, chars, break_long_words=False, break_on_hyphens=False) for part in line.split("\n")
        )
    return "\n".join(lines)


def _binding_label(kind, joint) -> str:
    return binding_text(kind, joint)


def _short_binding(kind, joint) -> str:
    if not kind:
        return ""
    code = _SHORT_KIND.get(kind, kind)
    return code if joint is None else f"{code} {label_from(None, joint)}"


def _position_unit(problem, i: int) -> str:
    return joint_unit(problem.robot.joints[i].type, "position")


def _effort(problem, i: int) -> str:
    return "force" if problem.robot.joints[i].type == "prismatic" else "torque"


def _force_units(problem) -> str:
    units = sorted({force_unit(problem, i) for i in range(problem.n)}, reverse=True)
    return ", ".join(units)


def _plot_positions(ax, t, trajectory: Mapping, problem) -> None:
    q = _array(trajectory.get("q"))
    theta = _array(trajectory.get("theta"))
    for i in range(problem.n):
        if q is not None:
            ax.plot(t, q[:, i], color=f"C{i}", label=f"q {joint_label(problem, i)}")
        if theta is not None and problem.robot.joints[i].drive.elastic:
            ax.plot(t, theta[:, i], color=f"C{i}", linestyle="--", label=f"theta {joint_label(problem, i)}")
    units = sorted({_position_unit(problem, i) for i in range(problem.n)}, reverse=True)
    ax.set_ylabel(f"position ({', '.join(units)})")
    ax.legend(fontsize="small", **_OUTSIDE)


def _plot_deviation(ax, t, tool, tool_desired, problem) -> None:
    tool = _array(tool)
    if tool is None:
        return
    if tool_desired is None:
        for k, name in enumerate(_AXES):
            ax.plot(t, tool[:, k], color=f"C{k}", label=name)
        ax.set_ylabel("tool position (m)")
        ax.legend(fontsize="small", **_OUTSIDE)
        return
    deviation = tool - _array(tool_desired)
    for k, name in enumerate(_AXES):
        ax.plot(t, deviation[:, k], color=f"C{k}", label=name)
    r_p = float(problem.constraints.deflection)
    if r_p > 0:
        ax.axhline(r_p, color="k", linestyle="--", linewidth=1.0, label="+R_p")
        ax.axhline(-r_p, color="k", linestyle="--", linewidth=1.0, label="-R_p")
    ax.set_ylabel("tool deviation p - p_d (m)")
    ax.legend(fontsize="small", **_OUTSIDE)


def _plot_angle(ax, t, angle, problem) -> None:
    ax.plot(t, _array(angle), color="C4", label="angle to R_d")
    bound = problem.constraints.orientation
    if bound is not None:
        ax.axhline(float(bound), color="k", linestyle="--", linewidth=1.0, label="theta_p")
    ax.set_ylim(bottom=0.0)
    ax.set_ylabel("tool angle (rad)")
    ax.legend(fontsize="small", **_OUTSIDE)


def _mark_binding(ax, binding: Mapping) -> None:
    time_s = binding.get("time_s")
    if time_s is None or not math.isfinite(float(time_s)):
        return
    ax.axvline(float(time_s), color="0.4", linestyle="-.", linewidth=1.0, label=f"binding: {binding.get('kind')}")


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _payload(row: Mapping) -> float:
    value = row.get("payload_kg")
    if not row.get("success") or value is None:
        return math.nan
    return float(value)


def _sweep_line(rows: list, key: str, problem=None) -> Figure:
    fig = _figure(7.0, 4.5)
    ax = fig.add_subplot()
    values = [row[key] for row in rows]
    numeric = all(_is_number(value) for value in values)
    if numeric:
        rows = sorted(rows, key=lambda row: row[key])
        x = np.array([float(row[key]) for row in rows])
    else:
        x = np.arange(len(rows), dtype=float)
        ax.set_xticks(x, [str(row[key]) for row in rows], rotation=30, ha="right")
    y = np.array([_payload(row) for row in rows])
    ax.plot(x, y, color="0.6", linewidth=1.2, label="payload")

    groups: dict = {}
    for xi, yi, row in zip(x, y, rows):
        label = "failed" if math.isnan(yi) else _binding_label(row.get("binding_kind"), row.get("binding_joint"))
        groups.setdefault(label, []).append((xi, 0.0 if math.isnan(yi) else yi))
    for index, (label, points) in enumerate(sorted(groups.items(), key=lambda g: g[0] == "failed")):
        xs, ys = zip(*points)
        if label == "failed":
            ax.plot(xs, ys, linestyle="none", marker="x", color="red", markersize=8, label=label)
        else:
            ax.plot(xs, ys, linestyle="none", marker="o", color=f"C{index}", label=label)
    ax.set_xlabel(axis_label(key, problem))
    ax.set_ylabel("payload (kg)")
    ax.set_title(_fit(f"DLCC payload (kg) against {key}", 7.0, 12.0))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return fig


def _unique(values: list) -> list:
    seen, out = set(), []
    for value in values:
        marker = json.dumps(value, sort_keys=True)
        if marker not in seen:
            seen.add(marker)
            out.append(value)
    if all(_is_number(value) for value in out):
        out.sort()
    return out


def _sweep_heatmap(rows: list, keys: list, problem=None) -> Figure:
    fig = _figure(8.0, 6.0)
    ax = fig.add_subplot()
    xs = _unique([row[keys[0]] for row in rows])
    ys = _unique([row[keys[1]] for row in rows])
    x_index = {json.dumps(v, sort_keys=True): i for i, v in enumerate(xs)}
    y_index = {json.dumps(v, sort_keys=True): j for j, v in enumerate(ys)}
    payload = np.full((len(ys), len(xs)), np.nan)
    notes = {}
    for row in rows:
        i = x_index[json.dumps(row[keys[0]], sort_keys=True)]
        j = y_index[json.dumps(row[keys[1]], sort_keys=True)]
        payload[j, i] = _payload(row)
        if math.isnan(payload[j, i]):
            notes[j, i] = "failed"
        else:
            code = _short_binding(row.get("binding_kind"), row.get("binding_joint"))
            notes[j, i] = f"{payload[j, i]:.3g}\n{code}".strip()
    image = ax.imshow(payload, origin="lower", aspect="auto", cmap="viridis")
    for (j, i), text in sorted(notes.items()):
        ax.text(
            i,
            j,
            text,
            ha="center",
            va="center",
            fontsize="x-small",
            bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "alpha": 0.6, "linewidth": 0},
        )
    ax.set_xticks(range(len(xs)), [_tick(v) for v in xs], rotation=30, ha="right")
    ax.set_yticks(range(len(ys)), [_tick(v) for v in ys])
    ax.set_xlabel(axis_label(keys[0], problem))
    ax.set_ylabel(axis_label(keys[1], problem))
    ax.set_title(_fit(f"DLCC payload (kg) over {keys[0]} and {keys[1]}\n(cells: payload kg, binding)", 7.0, 12.0))
    fig.colorbar(image, ax=ax, label="payload (kg)")
    return fig


def _tick(value) -> str:
    return f"{value:.4g}" if _is_number(value) else str(value)


def _solve_entries(data, label: str) -> list:
    if isinstance(data, Mapping) and "payload_kg" in data:
        entries = [data]
        if isinstance(data.get("cross_check"), Mapping):
            entries.append(data["cross_check"])
        return entries
    if isinstance(data, list) and data and all(isinstance(e, Mapping) and "payload_kg" in e for e in data):
        return list(data)
    if isinstance(data, Mapping) and data and all(isinstance(e, Mapping) and "payload_kg" in e for e in data.values()):
        return list(data.values())
    raise ValueError(f"{label}: not a 'dlcc solve --json' file (no payload_kg)")


def _summary_bars(entries: list, label: str) -> Figure:
    fig = _figure(max(4.0, 2.0 + 1.8 * len(entries)), 4.5)
    ax = fig.add_subplot()
    names = [str(entry.get("method") or f"result {i + 1}") for i, entry in enumerate(entries)]
    heights = []
    for entry in entries:
        value = entry.get("payload_kg")
        heights.append(float(value) if entry.get("success") and value is not None else 0.0)
    colours = ["C0" if entry.get("success") else "0.7" for entry in entries]
    bars = ax.bar(range(len(entries)), heights, color=colours, width=0.6)
    for bar, entry in zip(bars, entries):
        binding = entry.get("binding") or {}
        if entry.get("success"):
            where = _binding_label(binding.get("kind"), binding.get("joint"))
            text = f"{bar.get_height():.4g} kg\n{where}"
            time_s = binding.get("time_s")
            if time_s is not None:
                text += f"\nat t = {float(time_s):.3g} s"
        else:
            text = f"failed\n{entry.get('status')}"
        ax.annotate(
            text,
            (bar.get_x() + bar.get_width() / 2, bar.get_height()),
            xytext=(0, 4),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize="small",
        )
    ax.set_xticks(range(len(entries)), names)
    ax.set_ylabel("payload (kg)")
    ax.set_ylim(0.0, max(heights + [1e-9]) * 1.35)
    first = entries[0]
    title = str(first.get("problem") or os.path.basename(label))
    if first.get("mode"):
        title += f" ({first['mode']})"
    ax.set_title(title)
    return fig
