"""Benchmark of the flat transcription (``solver.scheme = "flat"``) against Hermite-Simpson.

Run ``python benchmarks/bench_flat.py`` (``--parts two-link,puma,sweep,korayem,default`` picks parts). Prints
one table, every row measured in the same run; times are wall-clock, the first flat
solve of a model includes compiling its check-point functions and is listed
separately ("cold") where it matters (the run starts with an empty on-disk cache of
compiled derivatives, ``DLCC_JIT_CACHE``, in a temporary directory); the cached
two-link rows are the best of :data:`REPEATS` solves:

* ``two_link_elastic`` R_p = 1 cm: the verified flat solve (cold and cached) and the
  verified Hermite-Simpson solve (cold and cached; targets: flat within 0.5 % of 0.4294 kg, <= 0.1 s,
  >= 10x faster than Hermite-Simpson);
* elastic PUMA 560: the verified flat solve (cold, cached, and in a new process that loads the
  compiled derivatives from the disk cache) and one verified flat NLP on 30 (+8 graded)
  intervals (``refine = false``, the form of the two-link one-NLP rows) against one
  Hermite-Simpson NLP at N = 100 (best of 3);
* ``korayem2009_mobile_circle`` by flat collocation (<= 5 min target) and
  ``korayem2009_mobile`` with R_p = 0.05 and 0.02 m;
* two-link payload against R_p from 2 mm to 1 m (non-decreasing) and R_p = 100 m
  (an answer within 60 s);
* ``default``: the scheme ``solver.scheme = "auto"`` picks, against both schemes forced,
  on ``two_link_elastic``, ``korayem2009_mobile``, ``ur5`` and ``puma560`` at their own settings.
"""

from __future__ import annotations

import argparse
import atexit
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import dlcc
from dlcc.problem import ProblemWarning
from dlcc.solvers.collocation.flat.compiled import CACHE_ENV

ROOT = Path(__file__).resolve().parent.parent
PROBLEMS = ROOT / "problems"
MAX_TIME = 300.0  # s: the budget of each long row (the five-minute target)
REPEATS = 10  # cached two-link rows: the best of this many solves (the machine is shared)


def timed(problem, **options):
    start = time.perf_counter()
    result = dlcc.solve(problem, method="collocation", **options)
    return result, time.perf_counter() - start


def timed_in_new_process(path, **options):
    """:func:`timed` of the problem file ``path`` in a new Python process (empty in-process
    caches; the on-disk cache of compiled derivatives as this process left it). The time is
    that of ``dlcc.solve`` alone, without starting Python, importing dlcc or reading the file."""
    script = (
        "import json, sys, time, warnings, dlcc\n"
        "warnings.simplefilter('ignore')\n"
        "problem = dlcc.load_problem(sys.argv[1])\n"
        "start = time.perf_counter()\n"
        "result = dlcc.solve(problem, method='collocation', **json.loads(sys.argv[2]))\n"
        "seconds = time.perf_counter() - start\n"
        "print(json.dumps({'seconds': seconds, 'result': result.to_dict()}))\n"
    )
    run = subprocess.run([sys.executable, "-c", script, str(path), json.dumps(options)], capture_output=True, text=True)
    if run.returncode != 0:
        raise RuntimeError(f"the new process failed: {run.stderr.strip()[-500:]}")
    data = json.loads(run.stdout.strip().splitlines()[-1])
    return _JsonResult(data["result"]), data["seconds"]


class _JsonResult:
    """What :func:`row` reads of a result, from its JSON."""

    def __init__(self, data):
        self.success = data["success"]
        self.payload = data["payload_kg"] if data["payload_kg"] is not None else math.nan
        self.status = data["status"]
        self.nodes = data["nodes"]
        self.verification = {k: math.nan if v is None else v for k, v in (data.get("verification") or {}).items()}
        self.extra = {"scheme": data.get("scheme", "-")}


def best_of(repeats, problem, **options):
    """The fastest of ``repeats`` solves (cached rows: the process's own noise, +-30 %
    between runs on the 2-core machine, is not the solver's)."""
    runs = [timed(problem, **options) for _ in range(repeats)]
    return min(runs, key=lambda run: run[1])


def row(rows, case, result, seconds, note=""):
    payload = result.payload if result.success else math.nan
    ver = result.verification or {}
    rows.append(
        (
            case,
            result.extra.get("scheme", "-"),
            result.nodes,
            f"{payload:.4f}",
            str(result.success),
            result.status,
            f"{seconds:.4f}" if seconds < 1 else f"{seconds:.2f}",
            f"{ver.get('max_cube_violation_m', math.nan):.2e}",
            f"{ver.get('max_envelope_violation_nm', math.nan):.2e}",
            note,
        )
    )
    print(" | ".join(str(c) for c in rows[-1]), flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        "--parts", default="two-link,puma,sweep,korayem,default", help="comma-separated parts to run (default: all)"
    )
    args = parser.parse_args()
    parts = set(args.parts.split(","))
    os.environ[CACHE_ENV] = tempfile.mkdtemp(prefix="bench_flat_jit_")
    atexit.register(shutil.rmtree, os.environ[CACHE_ENV], True)
    warnings.simplefilter("ignore", ProblemWarning)
    rows = []
    header = (
        "case",
        "scheme",
        "intervals",
        "m* (kg)",
        "success",
        "status",
        "time (s)",
        "cube viol. (m)",
        "env. viol. (N m)",
        "note",
    )
    print(" | ".join(header))

    two_link = dlcc.load_problem(PROBLEMS / "two_link_elastic.toml")
    if "two-link" in parts:
        two_link_rows(rows, two_link)
    if "puma" in parts:
        puma_rows(rows)
    if "sweep" in parts:
        sweep_rows(rows, two_link)
    if "korayem" in parts:
        korayem_rows(rows)
    if "default" in parts:
        default_rows(rows)
    print()
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for r in rows:
        print("| " + " | ".join(str(c) for c in r) + " |")


def two_link_rows(rows, two_link):
    flat, t_cold = timed(two_link, scheme="flat")
    row(rows, "two-link R_p=1cm", flat, t_cold, "flat, cold (JIT compile included)")
    flat, t_flat = best_of(REPEATS, two_link, scheme="flat")
    row(rows, "two-link R_p=1cm", flat, t_flat, f"flat, cached, best of {REPEATS}")
    single, t_single = best_of(REPEATS, two_link, scheme="flat", nodes=40, refine=False)
    row(
        rows,
        "two-link R_p=1cm",
        single,
        t_single,
        f"flat, one NLP on 40 (+8 graded) intervals, cached, best of {REPEATS}",
    )
    bare, t_bare = best_of(REPEATS, two_link, scheme="flat", nodes=40, refine=False, sensitivities=False)
    row(rows, "two-link R_p=1cm", bare, t_bare, f"the same, sensitivities=False, best of {REPEATS}")
    hs, t_hs_cold = timed(two_link, scheme="hermite-simpson")
    row(rows, "two-link R_p=1cm", hs, t_hs_cold, "hermite-simpson verified, cold (builds its meshes' NLPs)")
    hs, t_hs = best_of(REPEATS, two_link, scheme="hermite-simpson")
    row(rows, "two-link R_p=1cm", hs, t_hs, f"hermite-simpson verified, cached, best of {REPEATS}")
    if flat.success:
        print(
            f"# two-link: flat {flat.payload:.4f} kg vs 0.4294 kg: {100 * (flat.payload / 0.4294 - 1):+.2f} %; "
            f"speed-up vs HS {t_hs / t_flat:.1f}x (both cached), {t_hs_cold / t_cold:.1f}x (both cold)"
        )
    if single.success:
        print(
            f"# two-link, one flat NLP: {single.payload:.4f} kg ({100 * (single.payload / 0.4294 - 1):+.2f} %) "
            f"in {t_single:.4f} s ({t_bare:.4f} s without sensitivities), {t_hs / t_single:.1f}x faster than "
            f"HS cached, {t_hs_cold / t_single:.1f}x than HS cold"
        )


def puma_rows(rows):
    puma = dlcc.load_problem(PROBLEMS / "puma560.toml")
    flat, t_cold = timed(puma, scheme="flat", nodes=20, max_time=MAX_TIME)
    row(rows, "PUMA 560 elastic", flat, t_cold, f"flat from 20 intervals, cold, max_time {MAX_TIME:g} s")
    flat, t_flat = timed(puma, scheme="flat", nodes=20, max_time=MAX_TIME)
    row(rows, "PUMA 560 elastic", flat, t_flat, "the same, cached (compiled check-point functions, built NLPs)")
    fresh, t_fresh = timed_in_new_process(PROBLEMS / "puma560.toml", scheme="flat", nodes=20, max_time=MAX_TIME)
    row(
        rows,
        "PUMA 560 elastic",
        fresh,
        t_fresh,
        "the same in a new process, derivatives from the disk cache (dlcc.solve alone)",
    )
    single, t_single = best_of(3, puma, scheme="flat", nodes=30, refine=False, max_time=MAX_TIME)
    row(rows, "PUMA 560 elastic", single, t_single, "flat, one NLP on 30 (+8 graded) intervals, cached, best of 3")
    bare, t_bare = best_of(3, puma, scheme="flat", nodes=30, refine=False, sensitivities=False, max_time=MAX_TIME)
    row(rows, "PUMA 560 elastic", bare, t_bare, "the same, sensitivities=False, best of 3")
    hs, t_hs = best_of(3, puma, scheme="hermite-simpson", nodes=100, refine=False)
    row(rows, "PUMA 560 elastic", hs, t_hs, "one HS NLP at N=100 (not verified), best of 3")
    if single.success and flat.success:
        print(
            f"# PUMA 560, one flat NLP: {single.payload:.4f} kg ({100 * (single.payload / flat.payload - 1):+.2f} % "
            f"against the refined flat solve) in {t_single:.2f} s ({t_bare:.2f} s without sensitivities), "
            f"{t_hs / t_single:.2f}x faster than one HS NLP at N = 100; refined flat {t_flat / t_hs:.2f}x one HS NLP"
        )


def sweep_rows(rows, two_link):
    for rp in (0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 100.0):
        problem = two_link.with_values({"constraints.deflection": rp})
        result, seconds = timed(problem, scheme="flat", max_time=60.0 if rp > 1 else MAX_TIME)
        row(rows, f"two-link R_p={rp:g} m", result, seconds, "flat")


def korayem_rows(rows):
    korayem = dlcc.load_problem(PROBLEMS / "korayem2009_mobile.toml")
    for rp in (0.05, 0.02):
        result, seconds = timed(
            korayem.with_values({"constraints.deflection": rp}), scheme="flat", nodes=40, max_time=MAX_TIME
        )
        row(rows, f"Korayem R_p={rp:g} m", result, seconds, "flat from 40 intervals")
    circle = dlcc.load_problem(PROBLEMS / "korayem2009_mobile_circle.toml")
    result, seconds = timed(circle, scheme="flat", nodes=100, max_time=MAX_TIME)
    row(rows, "Korayem circle", result, seconds, "flat from 100 intervals")


def default_rows(rows):
    for name in ("two_link_elastic", "korayem2009_mobile", "ur5", "puma560"):
        problem = dlcc.load_problem(PROBLEMS / f"{name}.toml")
        for scheme in ("auto", "flat", "hermite-simpson"):
            result, seconds = timed(problem, scheme=scheme, max_time=MAX_TIME)
            row(rows, name, result, seconds, f"solver.scheme = {scheme!r}")


if __name__ == "__main__":
    main()
