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

This module parses the arguments and runs the commands; the text printed about
problems and results is in :mod:`dlcc.cli.report`, the argument values'
converters in :mod:`dlcc.cli.arguments`, the output files in :mod:`dlcc.cli.files`
and the progress and the Ctrl-C watchdog in :mod:`dlcc.cli.terminal`.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import sys
import time
import warnings
from typing import Any, Callable

import numpy as np

import dlcc
from dlcc import budget, plots, plots_load, studies
from dlcc.cli import terminal as cli_terminal
from dlcc.catalogue import load_catalogue
from dlcc.cli.arguments import integer, mass, offset_range, seconds, vary_range
from dlcc.cli.files import atomic_write as _atomic_write  # also dlcc.cli._atomic_write, as the tests call it
from dlcc.cli.files import jsonable, write_json, write_text
from dlcc.cli.report import describe, has_report
from dlcc.cli.report import evaluation_line as evaluation_line  # public names of dlcc.cli before the split
from dlcc.cli.report import rating_fields as rating_fields
from dlcc.load_diagram import load_diagram
from dlcc.model import build_model
from dlcc.problem import ProblemError, load_problem
from dlcc.problem.schema import SCHEMES
from dlcc.sensitivity import table
from dlcc.sweep import sweep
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
            with budget.catch_interrupt(), cli_terminal.Watchdog(INTERRUPT_GRACE_S, EXIT_INTERRUPTED):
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
        "--nodes", type=integer(2), metavar="N", help="collocation intervals or pointwise samples (>= 2)"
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
    solve.add_argument("--max-time", type=seconds, metavar="S", help="wall-clock budget, s (overrides solver.max_time)")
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
    simulate.add_argument("--payload", type=mass, required=True, metavar="KG", help="payload mass, kg")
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
        type=vary_range,
        action="append",
        required=True,
        metavar="KEY=START:STOP:COUNT",
        help="key path and linspace range; several make a grid",
    )
    sweep.add_argument("--workers", type=integer(1), metavar="N", help="local worker processes")
    sweep.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address")
    sweep.add_argument("--out", metavar="FILE", help="CSV file, one row per finished point")
    sweep.add_argument("--method", choices=("collocation", "pointwise"))
    sweep.add_argument("--nodes", type=integer(2), metavar="N")
    sweep.add_argument(
        "--scheme",
        choices=SCHEMES,
        help="collocation scheme of every point (default: [solver].scheme); "
        "hermite-simpson gains most from warm starts",
    )
    sweep.add_argument(
        "--max-time",
        type=seconds,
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
    usage.add_argument("--payload", type=mass, required=True, metavar="KG", help="payload mass, kg")
    usage.add_argument(
        "--samples",
        type=integer(2),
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
        "--lz", type=offset_range, required=True, metavar="START:STOP:COUNT", help="L_z values, m (linspace)"
    )
    diagram.add_argument(
        "--lxy", type=offset_range, required=True, metavar="START:STOP:COUNT", help="L_xy values, m (linspace)"
    )
    diagram.add_argument("--out", metavar="FILE", help="CSV file, one row per finished point (resumes)")
    diagram.add_argument("--plot", metavar="FILE", help="write the diagram (level lines of m*)")
    diagram.add_argument("--json", metavar="FILE", help="write the grid as JSON ('-': stdout)")
    diagram.add_argument("--method", choices=("collocation", "pointwise"))
    diagram.add_argument("--nodes", type=integer(2), metavar="N")
    diagram.add_argument("--scheme", choices=SCHEMES, help="collocation scheme of every point")
    diagram.add_argument("--workers", type=integer(1), metavar="N", help="local worker processes")
    diagram.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address")
    diagram.add_argument(
        "--max-time",
        type=seconds,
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
        with cli_terminal.progress(method, PROGRESS_DELAY_S) as progress:
            shown = {} if progress is None else {"progress": progress}
            return dlcc.solve(problem, method=method, nodes=nodes, mode=mode, **shown)

    if method == "both":
        cross = solve("pointwise")
        result = solve("collocation")
        print("pointwise:", file=out)
        print(cross.summary(), file=out)
        if top != 0 and has_report(cross):
            print(table(cross, top), file=out)
        print("collocation:", file=out)
        print(result.summary(), file=out)
        if top != 0 and has_report(result):
            print(table(result, top), file=out)
        data = result.to_dict()
        data["cross_check"] = cross.to_dict()
        failed = [(name, r) for name, r in (("pointwise", cross), ("collocation", result)) if not r.success]
    else:
        result = solve(method)
        print(result.summary(), file=out)
        if top != 0 and has_report(result):
            print(table(result, top), file=out)
        data = result.to_dict()
        failed = [] if result.success else [(method, result)]

    if args.json:
        text = json.dumps(jsonable(data), indent=2) + "\n"
        if to_stdout:
            sys.stdout.write(text)
            sys.stdout.flush()
        else:
            _atomic_write(args.json, lambda tmp: write_text(tmp, text))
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
        if has_report(result):
            tornado = plots.sensitivity_path(args.plot)
            _atomic_write(tornado, lambda tmp: plots.plot_sensitivities(result, tmp, top=plots.TORNADO_TOP))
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
    parser.add_argument("--payload", type=mass, required=True, metavar="KG", help="payload mass, kg")
    parser.add_argument("--method", choices=("collocation", "pointwise"), help="default: [solver].method")
    parser.add_argument(
        "--nodes", type=integer(2), metavar="N", help="collocation intervals or pointwise samples (>= 2)"
    )
    parser.add_argument("--mode", choices=("tracking", "point-to-point"))
    parser.add_argument("--json", metavar="FILE", help="write the result as JSON ('-': stdout)")
    parser.add_argument(
        "--plot", metavar="FILE", help="write the payload against the searched variable, the answer marked"
    )
    parser.add_argument(
        "--max-time",
        type=seconds,
        metavar="S",
        help="wall-clock budget of the whole search, s (overrides solver.max_time)",
    )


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
    with cli_terminal.progress(args.command, PROGRESS_DELAY_S) as progress:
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
        text = json.dumps(jsonable(result.to_dict()), indent=2) + "\n"
        if args.json == "-":
            sys.stdout.write(text)
            sys.stdout.flush()
        else:
            _atomic_write(args.json, lambda tmp: write_text(tmp, text))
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
        write_json(args.json, table.to_dict())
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
        write_json(args.json, diagram.to_dict())
    if args.plot:
        _atomic_write(args.plot, lambda tmp: plots_load.plot_load_diagram(diagram, tmp))
    if not diagram.complete:
        missing = int(np.sum(~diagram.success))
        later = "; run again to resume" if args.out else ""
        _error(f"{missing} of {diagram.payload.size} points not solved{later}")
        return EXIT_FAILED
    return EXIT_OK


def _run_check(args: argparse.Namespace) -> int:
    problem = load_problem(args.problem)
    print(describe(problem))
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
