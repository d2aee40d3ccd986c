"""Instructions per solve (callgrind), the cost that does not move with a shared machine.

Run ``python benchmarks/bench_instructions.py`` (needs ``valgrind``, with its
``callgrind_annotate``, on the path; ``--help`` for options). The wall time of a
short solve on the 2-core development machine moves by up to 2x within minutes
(other virtual machines on the host); the number of instructions it executes does
not. The script runs ``dlcc.solve`` under callgrind in two fresh processes, one
making a warm-up solve alone (it builds and compiles what the process needs) and one
the warm-up and ``--solves`` more, and prints the difference per solve:
the total, and the inclusive share of IPOPT (with MUMPS, its linear solver, and the
NLP's derivative functions it calls), CVODES (the re-integration), the compiled
check-point functions and the compiled re-integration ODE. The total moves by up to
1.6 % between runs (Python's own work: 900.3, 886.5 and 895.8 M in three runs of the
default, the last with ``PYTHONHASHSEED=0``), the parts listed by less than 0.1 %.
Defaults: the two-link one-NLP solve of ``benchmarks/bench_flat.py`` (R_p = 1 cm, 40
knot intervals, ``refine = false``, without the sensitivity report). About 1.5 minutes
per process. A bad option or problem file is one line on stderr and exit 2, a failed
solve exit 1, Ctrl-C exit 130; a time limit is ``--options '{"max_time": ...}'``.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import dlcc
from dlcc.problem import ProblemError

ROOT = Path(__file__).resolve().parent.parent

# inclusive counts of these symbols (callgrind_annotate --inclusive=yes), by a part of their names
PARTS = {
    "IPOPT (all)": "casadi::IpoptInterface::solve(",
    "  MUMPS": "dmumps_c ",
    "  IPOPT's Jacobian evaluations": "casadi::IpoptUserClass::eval_jac_g(",
    "  IPOPT's Hessian evaluations": "casadi::IpoptUserClass::eval_h(",
    "CVODES (re-integration)": "casadi::Integrator::eval(",
    "compiled check-point rows": "???:flat_point ",
    "compiled check-point Jacobian": "???:flat_point_jac ",
    "compiled check-point Hessian": "???:flat_point_hess ",
    "compiled re-integration ODE": "???:verify_ode ",
}

CHILD = """
import json, sys, warnings
import dlcc
from dlcc.problem import ProblemError
warnings.simplefilter("ignore")
problem = dlcc.load_problem(sys.argv[1])
options = json.loads(sys.argv[2])
try:
    for _ in range(1 + int(sys.argv[3])):
        result = dlcc.solve(problem, **options)
except (ProblemError, TypeError) as exc:
    print(exc, file=sys.stderr)
    sys.exit(2)
print(json.dumps({"payload": result.payload, "iterations": result.iterations, "success": result.success}))
"""


def run(problem: Path, options: dict, solves: int, workdir: Path):
    """Callgrind counts of a process making ``1 + solves`` solves: (total, {symbol line: count}, result)."""
    out = workdir / f"callgrind.{solves}"
    script = workdir / "child.py"
    script.write_text(CHILD)
    done = subprocess.run(
        [
            "valgrind",
            "--tool=callgrind",
            f"--callgrind-out-file={out}",
            sys.executable,
            str(script),
            str(problem),
            json.dumps(options),
            str(solves),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    result = json.loads(done.stdout.strip().splitlines()[-1])
    annotated = subprocess.run(
        ["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(out)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    counts = {}
    total = None
    for line in annotated.splitlines():
        match = re.match(r"\s*([\d,]+) \([^)]*\)\s+(.*)$", line)
        if not match:
            continue
        value = int(match.group(1).replace(",", ""))
        if "PROGRAM TOTALS" in line:
            total = value
        else:
            counts[match.group(2)] = counts.get(match.group(2), 0) + value
    return total, counts, result


def part(counts: dict, needle: str) -> int:
    """The largest inclusive count among the symbols whose line contains ``needle`` (the
    outermost call of a recursive one)."""
    values = [v for name, v in counts.items() if needle in name + " "]
    return max(values) if values else 0


def _error(message: str, code: int = 2) -> int:
    print(f"bench_instructions.py: {message}", file=sys.stderr)
    return code


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problem", default=str(ROOT / "problems" / "two_link_elastic.toml"))
    parser.add_argument(
        "--options",
        default='{"scheme": "flat", "nodes": 40, "refine": false, "sensitivities": false}',
        help="dlcc.solve keyword arguments, JSON",
    )
    parser.add_argument("--solves", type=int, default=2, help="solves counted (the difference of two processes)")
    args = parser.parse_args(argv)
    missing = [tool for tool in ("valgrind", "callgrind_annotate") if shutil.which(tool) is None]
    if missing:
        return _error(f"needs {' and '.join(missing)} on the path (Debian: apt install valgrind)")
    try:
        options = json.loads(args.options)
    except json.JSONDecodeError:
        options = None
    if not isinstance(options, dict):
        return _error(f"--options: not a JSON object of dlcc.solve keyword arguments (got {args.options!r})")
    if args.solves < 1:
        return _error(f"--solves: must be at least 1 (got {args.solves})")
    try:
        dlcc.load_problem(args.problem)
    except ProblemError as exc:
        return _error(str(exc))
    try:
        with tempfile.TemporaryDirectory(prefix="dlcc_callgrind_") as workdir:
            one = run(Path(args.problem), options, 0, Path(workdir))
            many = run(Path(args.problem), options, args.solves, Path(workdir))
    except subprocess.CalledProcessError as exc:
        lines = [line for line in (exc.stderr or "").splitlines() if line.strip() and not line.startswith("==")]
        message = lines[-1] if lines else "no message"
        return _error(message, 2) if exc.returncode == 2 else _error(f"the solve failed: {message}", 1)
    except KeyboardInterrupt:
        return _error("interrupted", 130)
    total = (many[0] - one[0]) / args.solves
    print(
        f"{Path(args.problem).name} {json.dumps(options)}: payload {many[2]['payload']:.6f} kg, "
        f"{many[2]['iterations']} IPOPT iterations, success {many[2]['success']}"
    )
    print("| part | M instructions per solve | share |")
    print("|---|---|---|")
    print(f"| total | {total / 1e6:.1f} | 100 % |")
    for label, needle in PARTS.items():
        value = (part(many[1], needle) - part(one[1], needle)) / args.solves
        if value > 0:
            print(f"| {label} | {value / 1e6:.1f} | {100 * value / total:.1f} % |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
