"""The ``dlcc`` command: solve, simulate, sweep, check and plot problem files,
the design studies ``fastest`` and ``size`` (DESIGN section 9), and the load
data of section 11: ``utilization`` (per-axis check of a payload) and
``diagram`` (the load diagram).

Exit codes: 0 solved / ok, 1 solver failed or infeasible (also past
``--max-time``), 2 bad input or usage (also a size that does not fit in
memory), 3 internal error, 130 interrupted (Ctrl-C). Every error is one line
on stderr starting with ``error:``; warnings are one line starting with
``warning:``. IPOPT, CVODES and CasADi print nothing unless ``--verbose``;
a solve that takes more than a couple of seconds shows its progress on
stderr when stderr is a terminal.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import math
import os
import signal
import socket
import sys
import tempfile
import threading
import time
import warnings
from typing import Any, Callable

import numpy as np
from tqdm import tqdm

import dlcc
from dlcc import budget, plots, plots_load, studies
from dlcc.catalogue import load_catalogue
from dlcc.labels import joint_label, joint_unit
from dlcc.load_diagram import load_diagram
from dlcc.model import build_model
from dlcc.model.load import describe_load
from dlcc.problem import Problem, ProblemError, load_problem
from dlcc.problem.plausibility import arm_reach, reach_terms
from dlcc.problem.schema import SCHEMES
from dlcc.sensitivity import table
from dlcc.sweep import grid, sweep
from dlcc.sweep import summary as sweep_summary
from dlcc.trajectory import build_path
from dlcc.utilization import SAMPLES, utilization
from dlcc_entry import caused_by_interrupt

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_INPUT = 2
EXIT_INTERNAL = 3
EXIT_INTERRUPTED = 130
INTERRUPT_GRACE_S = 1.0  # after Ctrl-C, the solvers' own checks get this long to stop
PROGRESS_DELAY_S = 2.0  # progress shows for solves that run longer than this


class UsageError(Exception):
    """Bad command-line usage (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    """Argument parser that raises instead of printing usage and exiting."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{message} (see '{self.prog} --help')")


def main(argv: list[str] | None = None) -> int:
    """Run the ``dlcc`` command.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        Exit code: 0 ok, 1 solver failed or infeasible, 2 bad input or
        usage, 3 internal error.
    """
    parser = build_parser()
    with warnings.catch_warnings():
        warnings.showwarning = functools.partial(_show_warning, set())
        try:
            with budget.catch_interrupt(), _Watchdog():
                args = parser.parse_args(argv)
                budget.set_verbose(args.verbose)
                return args.run(args)
        except UsageError as exc:
            _error(str(exc))
            return EXIT_INPUT
        except ProblemError as exc:
            _error(str(exc))
            return EXIT_INPUT
        except KeyboardInterrupt:
            _error("interrupted")
            return EXIT_INTERRUPTED
        except BrokenPipeError:
            # the reader of stdout left (``dlcc solve ... | head``): nothing more to say
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
        except Exception as exc:  # noqa: BLE001 - the command must never print a traceback
            if caused_by_interrupt(exc):  # e.g. an extension module's import, interrupted
                _error("interrupted")
                return EXIT_INTERRUPTED
            _error(f"internal: {type(exc).__name__}: {exc}")
            return EXIT_INTERNAL
        finally:
            budget.set_verbose(False)


class _Watchdog:
    """Ends the process (exit 130, one line) when Ctrl-C is not honoured in time.

    The C-level signal handler writes to a wake-up socket even while a native
    call runs; this thread then gives the solvers' own checks
    :data:`INTERRUPT_GRACE_S` to raise ``KeyboardInterrupt`` before it exits.
    Only in the main thread (Python delivers signals there).
    """

    def __init__(self):
        self.done = threading.Event()
        self.sockets = None
        self.previous = -1
        self.stderr = -1

    def __enter__(self):
        if threading.current_thread() is not threading.main_thread():
            return self
        reader, writer = socket.socketpair()
        writer.setblocking(False)
        try:
            self.previous = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
        except ValueError:
            reader.close()
            writer.close()
            return self
        self.sockets = (reader, writer)
        self.stderr = os.dup(2)
        threading.Thread(target=self._watch, name="dlcc-interrupt-watchdog", daemon=True).start()
        return self

    def _watch(self) -> None:
        reader = self.sockets[0]
        while True:
            try:
                data = reader.recv(64)
            except OSError:
                return
            if not data or self.done.is_set():
                return
            if signal.SIGINT in data and not self.done.wait(INTERRUPT_GRACE_S):
                os.write(self.stderr, b"error: interrupted\n")
                os._exit(EXIT_INTERRUPTED)

    def __exit__(self, *exc) -> None:
        self.done.set()
        if self.sockets is not None:
            signal.set_wakeup_fd(self.previous)
            for sock in self.sockets:
                sock.close()
            os.close(self.stderr)


class _Progress:
    """Terminal progress of a solve (tqdm on a copy of stderr, so quiet native
    calls do not hide it): IPOPT iterations on the bar, one line per refined
    mesh. Nothing appears before :data:`PROGRESS_DELAY_S`."""

    def __init__(self, label: str):
        self.stream = os.fdopen(os.dup(2), "w", buffering=1)
        self.bar = tqdm(
            desc=label,
            unit=" it",
            file=self.stream,
            delay=PROGRESS_DELAY_S,
            leave=False,
            bar_format="{desc}: {n_fmt} IPOPT iterations [{elapsed}]{postfix}",
        )
        self.pending: list[str] = []

    def __call__(self, event: dict) -> None:
        stage = event.get("stage")
        if stage == "iteration":
            self.bar.set_postfix_str(f"iterate {event['payload_kg']:.6g} kg", refresh=False)
            self.bar.update(1)
        elif stage == "refinement":
            ratio = event.get("max_violation_ratio")
            self._line(
                f"mesh {event['intervals']} intervals: payload {event['payload_kg']:.6g} kg, "
                f"worst violation {ratio:.3g} x tolerance, {event['status']}"
                + (", verified" if event.get("verified") else ""),
                event["elapsed_s"],
            )
        elif stage == "simulation":
            self._line(f"accuracy simulation with {event['payload_kg']:.6g} kg", event["elapsed_s"])
        elif stage == "evaluation":
            self._line(evaluation_line(event), event["elapsed_s"])

    def _line(self, text: str, elapsed: float) -> None:
        self.pending.append(text)
        if elapsed >= PROGRESS_DELAY_S:
            for line in self.pending:
                self.bar.write(line, file=self.stream)
            self.pending.clear()

    def close(self) -> None:
        self.bar.close()
        self.stream.close()


def evaluation_line(event: dict) -> str:
    """One line per evaluation of a design study: the value tried, the payload there, the time.

    For example ``"T = 0.8 s: payload 3.21 kg, carries 3 kg (12.4 s)"`` or
    ``"s = 0.5: not solved (Infeasible_Problem_Detected), does not carry 3 kg (2.1 s)"``.
    """
    value = f"{event['label']} = {event['value']:.6g}{event['unit']}"
    payload = (
        f"payload {event['payload_kg']:.6g} kg"
        if event.get("payload_kg") is not None
        else f"not solved ({event.get('status')})"
    )
    carries = "carries" if event.get("carries") else "does not carry"
    return f"{value}: {payload}, {carries} {event['requested_kg']:.6g} kg ({event['time_s']:.3g} s)"


@contextlib.contextmanager
def _progress(label: str):
    """A :class:`_Progress` when stderr is a terminal, else ``None``."""
    if not sys.stderr.isatty():
        yield None
        return
    shown = _Progress(label)
    try:
        yield shown
    finally:
        shown.close()


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``dlcc`` command."""
    parser = _Parser(
        prog="dlcc",
        description="Dynamic load carrying capacity of elastic-joint robot arms.",
    )
    parser.add_argument("--verbose", action="store_true", help="let IPOPT, CVODES and CasADi print their own messages")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--verbose",
        action="store_true",
        default=argparse.SUPPRESS,
        help="let IPOPT, CVODES and CasADi print their own messages",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, parser_class=_Parser)

    solve = commands.add_parser(
        "solve",
        help="compute the DLCC of a problem file",
        parents=[common],
        description="Compute the dynamic load carrying capacity.",
    )
    solve.add_argument("problem", metavar="PROBLEM.toml")
    solve.add_argument(
        "--method",
        choices=("collocation", "pointwise", "both"),
        help="default: [solver].method; 'both' runs pointwise then collocation",
    )
    solve.add_argument(
        "--nodes", type=_integer(2), metavar="N", help="collocation intervals or pointwise samples (>= 2)"
    )
    solve.add_argument("--mode", choices=("tracking", "point-to-point"))
    solve.add_argument(
        "--scheme",
        choices=SCHEMES,
        help="collocation scheme (default: [solver].scheme, 'auto': flat where it "
        "applies and is fast, else hermite-simpson)",
    )
    solve.add_argument("--json", metavar="FILE", help="write the result as JSON ('-': stdout)")
    solve.add_argument(
        "--plot",
        metavar="FILE",
        help="write a figure of the result; with --method both, FILE is the "
        "collocation figure and FILE with a '-pointwise' suffix before its "
        "extension the pointwise one (result.png, result-pointwise.png); a "
        "solved result's tornado chart of the elasticities goes to "
        "FILE-sensitivities.EXT and its utilization bar chart to "
        "FILE-utilization.EXT",
    )
    solve.add_argument(
        "--sensitivities",
        nargs="+",
        default=["top", "8"],
        metavar="all|top N|none",
        help="ranked sensitivity table: every parameter, the N with the largest |elasticity| (default top 8), or none",
    )
    solve.add_argument(
        "--max-time", type=_seconds, metavar="S", help="wall-clock budget, s (overrides solver.max_time)"
    )
    solve.set_defaults(run=_run_solve)

    fastest = commands.add_parser(
        "fastest",
        parents=[common],
        help="the shortest duration that carries a payload",
        description="The shortest duration T (s) whose motion still carries the payload: the "
        "path timed uniformly by T (tracking) or the time-optimal free motion "
        "(point-to-point).",
    )
    _study_arguments(fastest)
    fastest.set_defaults(run=_run_fastest)

    size = commands.add_parser(
        "size",
        parents=[common],
        help="the smallest motors that carry a payload",
        description="The smallest common factor s on some drive fields (stall torques, no-load "
        "speeds, torque limits) that carries the payload; s < 1: oversized motors.",
    )
    _study_arguments(size)
    size.add_argument(
        "--scale",
        nargs="+",
        action="extend",
        metavar="KEY",
        help="key paths of the drive fields to scale together, e.g. "
        "robot.joints[0].drive.stall_torque (default: every stall torque, "
        "no-load speed and torque limit the problem sets; a stall torque's "
        "rated torque scales with it)",
    )
    size.add_argument(
        "--catalogue",
        metavar="FILE",
        help="a TOML file of candidate motors and gears ([[motors]], [[gears]], each "
        "with a name and a mass in kg): the lightest pair per joint that carries "
        "the payload (not with --scale)",
    )
    size.set_defaults(run=_run_size)

    simulate = commands.add_parser(
        "simulate",
        help="integrate the arm carrying a payload",
        parents=[common],
        description="Forward-simulate the arm (zero motor torque).",
    )
    simulate.add_argument("problem", metavar="PROBLEM.toml")
    simulate.add_argument("--payload", type=_mass, required=True, metavar="KG", help="payload mass, kg")
    simulate.add_argument("--plot", metavar="FILE", help="write a figure of the simulation")
    simulate.set_defaults(run=_run_simulate)

    sweep = commands.add_parser(
        "sweep",
        help="vary problem values over a grid",
        parents=[common],
        description="Solve a grid of problem variants; resumable.",
    )
    sweep.add_argument("problem", metavar="PROBLEM.toml")
    sweep.add_argument(
        "--vary",
        type=_vary,
        action="append",
        required=True,
        metavar="KEY=START:STOP:COUNT",
        help="key path and linspace range; several make a grid",
    )
    sweep.add_argument("--workers", type=_integer(1), metavar="N", help="local worker processes")
    sweep.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address")
    sweep.add_argument("--out", metavar="FILE", help="CSV file, one row per finished point")
    sweep.add_argument("--method", choices=("collocation", "pointwise"))
    sweep.add_argument("--nodes", type=_integer(2), metavar="N")
    sweep.add_argument(
        "--scheme",
        choices=SCHEMES,
        help="collocation scheme of every point (default: [solver].scheme); "
        "hermite-simpson gains most from warm starts",
    )
    sweep.add_argument(
        "--max-time",
        type=_seconds,
        metavar="S",
        help="wall-clock budget of the whole sweep, s; unsolved points resume later",
    )
    sweep.set_defaults(run=_run_sweep)

    usage = commands.add_parser(
        "utilization",
        parents=[common],
        help="per-axis utilization of a payload on the path",
        description="How much of each joint's limits (torque-speed envelope, no-load speed, torque "
        "cap) the prescribed motion uses with a payload, tracked exactly; exit 0 when "
        "every axis is within 100 %%, 1 when one is not.",
    )
    usage.add_argument("problem", metavar="PROBLEM.toml")
    usage.add_argument("--payload", type=_mass, required=True, metavar="KG", help="payload mass, kg")
    usage.add_argument(
        "--samples",
        type=_integer(2),
        default=SAMPLES,
        metavar="N",
        help=f"uniform samples of the motion, ends included (default {SAMPLES})",
    )
    usage.add_argument("--json", metavar="FILE", help="write the table as JSON ('-': stdout)")
    usage.add_argument("--plot", metavar="FILE", help="write the bar chart")
    usage.set_defaults(run=_run_utilization)

    diagram = commands.add_parser(
        "diagram",
        parents=[common],
        help="load diagram: m* over the payload's cog offsets",
        description="m* over a grid of payload centre-of-mass offsets in the tip frame, at "
        "(L_xy, 0, L_z): L_z along the tip z axis, L_xy along tip x; resumable.",
    )
    diagram.add_argument("problem", metavar="PROBLEM.toml")
    diagram.add_argument(
        "--lz", type=_offsets, required=True, metavar="START:STOP:COUNT", help="L_z values, m (linspace)"
    )
    diagram.add_argument(
        "--lxy", type=_offsets, required=True, metavar="START:STOP:COUNT", help="L_xy values, m (linspace)"
    )
    diagram.add_argument("--out", metavar="FILE", help="CSV file, one row per finished point (resumes)")
    diagram.add_argument("--plot", metavar="FILE", help="write the diagram (level lines of m*)")
    diagram.add_argument("--json", metavar="FILE", help="write the grid as JSON ('-': stdout)")
    diagram.add_argument("--method", choices=("collocation", "pointwise"))
    diagram.add_argument("--nodes", type=_integer(2), metavar="N")
    diagram.add_argument("--scheme", choices=SCHEMES, help="collocation scheme of every point")
    diagram.add_argument("--workers", type=_integer(1), metavar="N", help="local worker processes")
    diagram.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address")
    diagram.add_argument(
        "--max-time",
        type=_seconds,
        metavar="S",
        help="wall-clock budget of the whole diagram, s; unsolved points resume later",
    )
    diagram.set_defaults(run=_run_diagram)

    check = commands.add_parser(
        "check",
        help="validate a problem file and its model",
        parents=[common],
        description="Validate the file and build the model.",
    )
    check.add_argument("problem", metavar="PROBLEM.toml")
    check.set_defaults(run=_run_check)

    plot = commands.add_parser(
        "plot",
        help="plot a saved result",
        parents=[common],
        description="Plot a RESULT.csv (sweep) or RESULT.json (solve).",
    )
    plot.add_argument("result", metavar="RESULT.csv|RESULT.json")
    plot.add_argument("--out", metavar="FILE.png", required=True)
    plot.add_argument(
        "--kind",
        choices=("summary", "sensitivities"),
        default="summary",
        help="for a RESULT.json: the payload bars (default) or the tornado chart of the elasticities",
    )
    plot.set_defaults(run=_run_plot)
    return parser


def _run_solve(args: argparse.Namespace) -> int:
    top = _sensitivity_rows(args.sensitivities)
    problem = load_problem(args.problem)
    _check_output(args.json, "--json")
    _check_output(args.plot, "--plot")
    nodes = args.nodes or problem.solver.nodes
    mode = args.mode or problem.solver.mode
    method = args.method or problem.solver.method
    if args.max_time is not None:
        problem = problem.with_values({"solver.max_time": args.max_time})
    if args.scheme is not None:
        problem = problem.with_values({"solver.scheme": args.scheme})
    to_stdout = args.json == "-"
    out = sys.stderr if to_stdout else sys.stdout

    def solve(method):
        with _progress(method) as progress:
            shown = {} if progress is None else {"progress": progress}
            return dlcc.solve(problem, method=method, nodes=nodes, mode=mode, **shown)

    if method == "both":
        cross = solve("pointwise")
        result = solve("collocation")
        print("pointwise:", file=out)
        print(cross.summary(), file=out)
        if top != 0 and _has_report(cross):
            print(table(cross, top), file=out)
        print("collocation:", file=out)
        print(result.summary(), file=out)
        if top != 0 and _has_report(result):
            print(table(result, top), file=out)
        data = result.to_dict()
        data["cross_check"] = cross.to_dict()
        failed = [(name, r) for name, r in (("pointwise", cross), ("collocation", result)) if not r.success]
    else:
        result = solve(method)
        print(result.summary(), file=out)
        if top != 0 and _has_report(result):
            print(table(result, top), file=out)
        data = result.to_dict()
        failed = [] if result.success else [(method, result)]

    if args.json:
        text = json.dumps(_jsonable(data), indent=2) + "\n"
        if to_stdout:
            sys.stdout.write(text)
            sys.stdout.flush()
        else:
            _atomic_write(args.json, lambda tmp: _write_text(tmp, text))
    drawable = (getattr(result, "trajectory", None) or {}).get("t") is not None
    if args.plot and drawable:
        figure = (
            plots.plot_scenarios if problem.scenarios and result.get("method") == "collocation" else plots.plot_result
        )
        _atomic_write(args.plot, lambda tmp: figure(result, problem, tmp))
        if method == "both" and (getattr(cross, "trajectory", None) or {}).get("t") is not None:
            _atomic_write(pointwise_plot_path(args.plot), lambda tmp: plots.plot_result(cross, problem, tmp))
        if result.get("utilization") is not None:
            bars = plots_load.utilization_path(args.plot)
            _atomic_write(bars, lambda tmp: plots_load.plot_utilization(result["utilization"], tmp))
            print(f"wrote {bars}", file=out)
        if _has_report(result):
            tornado = plots.sensitivity_path(args.plot)
            _atomic_write(tornado, lambda tmp: plots.plot_sensitivities(result, tmp))
            print(f"wrote {args.plot} and {tornado}", file=out)
    elif args.plot:
        warnings.warn(f"--plot: {args.plot} not written: the result has no motion to draw", stacklevel=2)
    if failed:
        _error("not solved: " + "; ".join(f"{name}: {r.status}" for name, r in failed))
        return EXIT_FAILED
    return EXIT_OK


def pointwise_plot_path(path: str) -> str:
    """Where ``dlcc solve --method both --plot PATH`` writes the pointwise figure.

    ``PATH`` with ``-pointwise`` before its extension: ``out/result.png`` ->
    ``out/result-pointwise.png``.
    """
    root, ext = os.path.splitext(path)
    return f"{root}-pointwise{ext}"


def _study_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("problem", metavar="PROBLEM.toml")
    parser.add_argument("--payload", type=_mass, required=True, metavar="KG", help="payload mass, kg")
    parser.add_argument("--method", choices=("collocation", "pointwise"), help="default: [solver].method")
    parser.add_argument(
        "--nodes", type=_integer(2), metavar="N", help="collocation intervals or pointwise samples (>= 2)"
    )
    parser.add_argument("--mode", choices=("tracking", "point-to-point"))
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON ('-': stdout)")
    parser.add_argument(
        "--plot", metavar="FILE", help="write the payload against the searched variable, the answer marked"
    )
    parser.add_argument(
        "--max-time",
        type=_seconds,
        metavar="S",
        help="wall-clock budget of the whole search, s (overrides solver.max_time)",
    )


def rating_fields(drive, units) -> list[str]:
    """``dlcc check``'s words for a drive's ratings (joint side) and its data sheets."""
    out = []
    if drive.rated_torque is not None:
        out.append(f"rated {drive.rated_torque:g} {units['force']}")
    gear = drive.gear
    if gear is not None:
        for name, label, unit in (
            ("rated_torque", "gear rated", units["force"]),
            ("peak_torque", "gear peak", units["force"]),
            ("max_input_speed", "input <=", "rad/s"),
        ):
            if getattr(gear, name) is not None:
                out.append(f"{label} {getattr(gear, name):g} {unit}")
    if drive.motor is not None:
        out.append(
            "from motor"
            + (f" and gear (N = {gear.ratio:g}, eta = {gear.efficiency:g})" if gear else "")
            + " data sheets"
        )
    return out


def _run_fastest(args: argparse.Namespace) -> int:
    return _run_study(args, lambda problem, options: studies.fastest(problem, args.payload, **options))


def _run_size(args: argparse.Namespace) -> int:
    if args.catalogue is not None and args.scale:
        raise UsageError("argument --catalogue: not allowed with --scale (a catalogue picks motors and gears)")
    if args.catalogue is not None and args.plot:
        raise UsageError("argument --plot: not available with --catalogue (the choice is a table: see --json)")
    catalogue = load_catalogue(args.catalogue) if args.catalogue is not None else None
    return _run_study(
        args,
        lambda problem, options: studies.size_motors(
            problem, args.payload, scale=args.scale, catalogue=catalogue, **options
        ),
    )


def _run_study_shown(args: argparse.Namespace, run: Callable, problem, options: dict):
    """``run(problem, options)`` with its progress on the terminal (one line per evaluation)."""
    with _progress(args.command) as progress:
        return run(problem, options if progress is None else {**options, "progress": progress})


def _run_study(args: argparse.Namespace, run: Callable) -> int:
    problem = load_problem(args.problem)
    _check_output(args.json, "--json")
    _check_output(args.plot, "--plot")
    options = {
        key: value
        for key, value in (
            ("method", args.method),
            ("nodes", args.nodes),
            ("mode", args.mode),
            ("max_time", args.max_time),
        )
        if value is not None
    }
    if args.command == "size" and args.scale:
        studies.check_motor_keys(problem, args.scale)
    result = _run_study_shown(args, run, problem, options)
    out = sys.stderr if args.json == "-" else sys.stdout
    print(result.summary(), file=out)
    if args.json:
        text = json.dumps(_jsonable(result.to_dict()), indent=2) + "\n"
        if args.json == "-":
            sys.stdout.write(text)
            sys.stdout.flush()
        else:
            _atomic_write(args.json, lambda tmp: _write_text(tmp, text))
    if args.plot:
        _atomic_write(args.plot, lambda tmp: plots.plot_study(result, problem, tmp))
    if not result.success:
        _error(f"not solved: {result.status}")
        return EXIT_FAILED
    return EXIT_OK


def _run_simulate(args: argparse.Namespace) -> int:
    problem = load_problem(args.problem)
    _check_output(args.plot, "--plot")
    sim = dlcc.simulate(problem, payload=args.payload)
    t = np.asarray(sim.t, dtype=float)
    print(f"problem: {problem.name}")
    print(f"payload: {args.payload:g} kg")
    print(f"simulated: {t[0]:g} .. {t[-1]:g} s ({len(t)} samples)")
    desired = getattr(sim, "tool_desired", None)
    if desired is not None:
        deviation = np.max(np.abs(np.asarray(sim.tool) - np.asarray(desired)))
        print(f"max tool deviation: {deviation:.6g} m (largest axis, vs the desired path)")
    energy = getattr(sim, "energy", None)
    if energy is not None and len(energy):
        energy = np.asarray(energy, dtype=float)
        drift = np.max(np.abs(energy - energy[0]))
        print(f"energy: {energy[0]:.6g} J at start, {energy[-1]:.6g} J at end, max drift {drift:.3g} J")
    if args.plot:
        _atomic_write(args.plot, lambda tmp: plots.plot_simulation(sim, problem, tmp))
    return EXIT_OK


def _run_sweep(args: argparse.Namespace) -> int:
    problem = load_problem(args.problem)
    _check_output(args.out, "--out")
    vary: dict[str, Any] = {}
    for key, values in args.vary:
        if key in vary:
            raise UsageError(f"argument --vary: {key} is given twice")
        problem.with_values({key: float(values[0])})
        vary[key] = values
    if args.scheme is not None:
        problem = problem.with_values({"solver.scheme": args.scheme})
    rows = sweep(
        problem,
        vary=vary,
        method=args.method or problem.solver.method,
        nodes=args.nodes or problem.solver.nodes,
        workers=args.workers,
        scheduler=args.scheduler,
        out=args.out,
        progress=sys.stderr.isatty(),
        **({} if args.max_time is None else {"max_time": args.max_time}),
    )
    print(sweep_summary(rows, args.out))
    succeeded = sum(1 for row in rows if _truthy(row.get("success")))
    return EXIT_OK if succeeded == getattr(rows, "total", len(rows)) else EXIT_FAILED


def _run_utilization(args: argparse.Namespace) -> int:
    problem = load_problem(args.problem)
    _check_output(args.json, "--json")
    _check_output(args.plot, "--plot")
    table = utilization(problem, args.payload, samples=args.samples)
    out = sys.stderr if args.json == "-" else sys.stdout
    print(table.table(), file=out)
    if args.json:
        _write_json(args.json, table.to_dict())
    if args.plot:
        _atomic_write(args.plot, lambda tmp: plots_load.plot_utilization(table, tmp))
    if not table.fits:
        _error(table.verdict())
        return EXIT_FAILED
    return EXIT_OK


def _run_diagram(args: argparse.Namespace) -> int:
    problem = load_problem(args.problem)
    for path, flag in ((args.out, "--out"), (args.plot, "--plot"), (args.json, "--json")):
        _check_output(path, flag)
    if args.scheme is not None:
        problem = problem.with_values({"solver.scheme": args.scheme})
    diagram = load_diagram(
        problem,
        lz=args.lz,
        lxy=args.lxy,
        method=args.method,
        nodes=args.nodes,
        workers=args.workers,
        scheduler=args.scheduler,
        out=args.out,
        progress=sys.stderr.isatty(),
        max_time=args.max_time,
    )
    out = sys.stderr if args.json == "-" else sys.stdout
    print(diagram.table(), file=out)
    if args.json:
        _write_json(args.json, diagram.to_dict())
    if args.plot:
        _atomic_write(args.plot, lambda tmp: plots_load.plot_load_diagram(diagram, tmp))
    if not diagram.complete:
        missing = int(np.sum(~diagram.success))
        later = "; run again to resume" if args.out else ""
        _error(f"{missing} of {diagram.payload.size} points not solved{later}")
        return EXIT_FAILED
    return EXIT_OK


def _write_json(path: str, data: dict) -> None:
    """``data`` as JSON to ``path`` (``"-"``: stdout), written whole or not at all."""
    text = json.dumps(_jsonable(data), indent=2) + "\n"
    if path == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        _atomic_write(path, lambda tmp: _write_text(tmp, text))


def _run_check(args: argparse.Namespace) -> int:
    problem = load_problem(args.problem)
    print(_describe(problem))
    start = time.perf_counter()
    model = build_model(problem)
    print(f"model: ok (built in {time.perf_counter() - start:.2f} s)")
    start = time.perf_counter()
    build_path(problem, model)
    print(f"path: ok (reachable, checked in {time.perf_counter() - start:.2f} s)")
    return EXIT_OK


def _run_plot(args: argparse.Namespace) -> int:
    if not os.path.isfile(args.result):
        raise UsageError(f"{args.result}: file not found")
    _check_output(args.out, "--out")
    try:
        _atomic_write(args.out, lambda tmp: plots.plot_file(args.result, tmp, kind=args.kind))
    except (ValueError, KeyError) as exc:
        raise UsageError(f"{args.result}: cannot plot: {exc}") from None
    print(f"wrote {args.out}")
    return EXIT_OK


def _describe(problem: Problem) -> str:
    """Readable multi-line summary of a problem (for ``dlcc check``)."""
    lines = [f"problem: {problem.name}" + (f" ({problem.source})" if problem.source else "")]
    robot = problem.robot
    description = robot.description
    if description is not None:
        lines.append(
            f"robot: {description.robot_name} from {robot.urdf_path}, chain {description.root} -> {description.tip}"
        )
        lines.append(
            f"mass: {description.moving_mass:.6g} kg moving (held links included), "
            f"{description.total_mass:.6g} kg in the file"
        )
        if description.hold:
            kinds = dict(description.joint_types)
            lines.append(
                "held: "
                + ", ".join(
                    f"{name} = {value:g} {'m' if kinds[name] == 'prismatic' else 'rad'}"
                    for name, value in description.hold
                )
            )
        types = [j.urdf_type for j in description.joints]
    else:
        mass = sum(joint.link.mass for joint in robot.joints)
        lines.append(f"robot: DH table, mass {mass:.6g} kg (links)")
        types = [joint.type for joint in robot.joints]
    lines.append(f"joints: {problem.n}")
    labels = [joint_label(problem, i) for i in range(problem.n)]
    width = max(len(label) for label in labels)
    for i, joint in enumerate(robot.joints):
        drive = joint.drive
        units = {
            quantity: joint_unit(joint.type, quantity)
            for quantity in ("position", "speed", "force", "stiffness", "damping", "inertia")
        }
        text = f"  {labels[i]:{width}s} {types[i]:10s}"
        if joint.limits is not None:
            text += f" [{joint.limits[0]:.4g}, {joint.limits[1]:.4g}] {units['position']}"
        else:
            text += " unlimited"
        if drive.elastic:
            text += f", elastic k = {drive.stiffness:g} {units['stiffness']}"
            if drive.rotor_inertia > 0:
                omega = math.sqrt(drive.stiffness / drive.rotor_inertia)
                text += f", sqrt(k/J_r) = {omega:.4g} rad/s ({omega / (2 * math.pi):.4g} Hz)"
        else:
            text += ", rigid"
        fields = []
        if drive.rotor_inertia:
            fields.append(f"J_r = {drive.rotor_inertia:g} {units['inertia']}")
        if drive.damping:
            fields.append(f"D = {drive.damping:g} {units['damping']}")
        if drive.friction:
            fields.append(f"B = {drive.friction:g} {units['damping']}")
        if drive.stall_torque is not None:
            fields.append(
                f"tau_s = {drive.stall_torque:g} {units['force']}, w_0 = {drive.no_load_speed:g} {units['speed']}"
            )
        if drive.torque_limit is not None:
            source = f" ({drive.torque_limit_source})" if drive.torque_limit_source else ""
            fields.append(f"|u| <= {drive.torque_limit:g} {units['force']}{source}")
        fields += rating_fields(drive, units)
        if fields:
            text += "; " + ", ".join(fields)
        lines.append(text)
    lines.append("load: " + describe_load(problem.tool, problem.payload))
    reach, unknown = arm_reach(problem.robot, problem.payload, problem.trajectory)
    lines.append(f"reach: {'at least ' if unknown else ''}{reach:.4g} m ({reach_terms(robot)})")
    trajectory = problem.trajectory
    path = trajectory.space if trajectory.shape is None else f"{trajectory.space}, {trajectory.shape}"
    lines.append(
        f"duration: {trajectory.duration:g} s ({path})"
        + (f", cycle {trajectory.cycle_time:g} s" if trajectory.cycle_time is not None else "")
    )
    lines.append(f"R_p: {problem.constraints.deflection:g} m")
    if problem.constraints.orientation is not None:
        lines.append(f"tool orientation: within {problem.constraints.orientation:g} rad of the desired frame")
    solver = problem.solver
    lines.append(f"method: {solver.method} ({solver.mode}, {solver.nodes} nodes)")
    return "\n".join(lines)


def _has_report(result) -> bool:
    """A solved result with a sensitivity report (table and tornado chart)."""
    return bool(getattr(result, "success", False) and getattr(result, "sensitivities", None))


def _sensitivity_rows(words: list) -> int | None:
    """``--sensitivities``: None for ``all``, 0 for ``none``, N for ``top N``."""
    text = " ".join(words)
    if words == ["all"]:
        return None
    if words == ["none"]:
        return 0
    if len(words) == 2 and words[0] == "top":
        try:
            count = int(words[1])
        except ValueError:
            count = -1
        if count >= 1:
            return count
    raise UsageError(f"argument --sensitivities: expected all, none or top N with N >= 1 (got {text!r})")


def _integer(low: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer (got {text!r})") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low} (got {value})")
        return value

    parse.__name__ = "integer"
    return parse


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a time in s (got {text!r})") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite time > 0 s (got {text!r})")
    return value


def _mass(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a mass in kg (got {text!r})") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite mass >= 0 kg (got {text!r})")
    return value


def _vary(text: str) -> tuple:
    """Parse ``KEY=START:STOP:COUNT`` into ``(key, values)``: :func:`dlcc.sweep.grid`, the
    linspace rounded to the decimals the grid is written with."""
    key, sep, spec = text.partition("=")
    parts = spec.split(":")
    if not sep or not key.strip() or len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected KEY=START:STOP:COUNT (got {text!r})")
    try:
        start, stop = float(parts[0]), float(parts[1])
        count = int(parts[2])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"START and STOP must be numbers and COUNT an integer (got {text!r})"
        ) from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise argparse.ArgumentTypeError(f"START and STOP must be finite (got {text!r})")
    if count < 1:
        raise argparse.ArgumentTypeError(f"COUNT must be >= 1 (got {text!r})")
    return key.strip(), grid(parts[0], parts[1], count)


_vary.__name__ = "KEY=START:STOP:COUNT"


def _offsets(text: str) -> np.ndarray:
    """Parse ``START:STOP:COUNT`` (m) into ``numpy.linspace(START, STOP, COUNT)``."""
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected START:STOP:COUNT, numbers in m and an integer (got {text!r})"
        ) from None
    if not (math.isfinite(start) and math.isfinite(stop)) or count < 1:
        raise argparse.ArgumentTypeError(f"START and STOP must be finite and COUNT >= 1 (got {text!r})")
    if count > 1 and start == stop:
        raise argparse.ArgumentTypeError(f"START = STOP gives the same offset {count} times (got {text!r})")
    return np.linspace(start, stop, count)


_offsets.__name__ = "START:STOP:COUNT"


def _check_output(path: str | None, flag: str) -> None:
    """Fail early (before a long solve) when an output file cannot be written."""
    if path is None or path == "-":
        return
    if os.path.isdir(path):
        raise UsageError(f"{flag}: {path} is a folder, expected a file name")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise UsageError(f"{flag}: folder does not exist: {folder}")
    if not os.access(folder, os.W_OK):
        raise UsageError(f"{flag}: folder is not writable: {folder}")


def _atomic_write(path: str, write: Callable[[str], Any]) -> None:
    """Call ``write(tmp)`` on a temporary file next to ``path``, then rename it.

    The temporary name keeps the extension of ``path`` (matplotlib picks
    the format from it) and holds this process's id. On any failure the
    temporary file is removed and ``path`` is left untouched; a process killed
    while writing (SIGKILL, a power cut) leaves its temporary file, which the
    next write of ``path`` removes once its process is gone.
    """
    folder = os.path.dirname(os.path.abspath(path))
    root, ext = os.path.splitext(os.path.basename(path))
    _remove_abandoned(folder, root, ext)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{root}.{os.getpid()}.", suffix=f".tmp{ext}")
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _remove_abandoned(folder: str, root: str, ext: str) -> None:
    """Remove the temporary files of :func:`_atomic_write` for ``root + ext`` in ``folder``
    whose process (the id in their name) no longer runs."""
    prefix, suffix = f".{root}.", f".tmp{ext}"
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        if not (name.startswith(prefix) and name.endswith(suffix)):
            continue
        pid = name[len(prefix) : -len(suffix)].split(".", 1)[0]
        if not pid.isdigit() or _running(int(pid)):
            continue
        with contextlib.suppress(OSError):
            os.unlink(os.path.join(folder, name))


def _running(pid: int) -> bool:
    """True when a process ``pid`` exists (or may: one of another user)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _write_text(path: str, text: str) -> None:
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(text)


def _jsonable(value: Any) -> Any:
    """Plain JSON data: NumPy values to Python, non-finite floats to null."""
    if hasattr(value, "tolist") and type(value).__module__ == "numpy":
        value = value.tolist()
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


def _truthy(value: Any) -> bool:
    if isinstance(value, str):
        return value.strip().lower() in ("true", "1", "yes")
    return bool(value)


def _error(message: str) -> None:
    print("error: " + " ".join(str(message).split()), file=sys.stderr)


def _show_warning(shown: set, message, category, filename, lineno, file=None, line=None) -> None:
    """Print a warning as one line, once per run (a problem is re-validated by each variant)."""
    text = "warning: " + " ".join(str(message).split())
    if text not in shown:
        shown.add(text)
        print(text, file=sys.stderr)
