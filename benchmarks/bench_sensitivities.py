"""Cost of the sensitivity report (:mod:`dlcc.sensitivity`) beside the solve itself.

Run ``python benchmarks/bench_sensitivities.py``. For each case the table shows the
solve with ``sensitivities=False`` (the NLP cached by a first call; collocation keeps
its free NLP-parameter sensitivities), the extra time of the full report with the
cache of model variants empty ("cold": one model build per inertia, friction, damping,
link mass and two per tool component) and with it filled ("warm": a sweep over values
that leave the robot alone, or a repeated solve), and the number of parameters
reported.

Targets printed beside the figures: warm report <= 0.5 s on every case (the cold one
is dominated by model builds, about 0.04 s each for the two-link arm and 0.1 s for the
PUMA 560). Timings are wall-clock times, noisy on a shared machine.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import dlcc
from dlcc import sensitivity
from dlcc.problem import ProblemWarning

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
WARM_TARGET = 0.5


def cases():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ProblemWarning)
        two_link = dlcc.load_problem(PROBLEMS / "two_link_elastic.toml")
        puma = dlcc.load_problem(PROBLEMS / "puma560.toml")
    return [
        ("two-link collocation N = 100 (refine off)", two_link, {"nodes": 100, "refine": False}),
        (
            "two-link pointwise R_p = 0, K = 100",
            two_link.with_values({"constraints.deflection": 0.0}),
            {"method": "pointwise"},
        ),
        ("PUMA 560 collocation N = 30 (refine off)", puma, {"nodes": 30, "refine": False}),
        (
            "PUMA 560 pointwise R_p = 0, K = 100",
            puma.with_values({"constraints.deflection": 0.0}),
            {"method": "pointwise"},
        ),
    ]


def timed(call):
    start = time.perf_counter()
    out = call()
    return time.perf_counter() - start, out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.parse_args(argv)
    print(f"{'case':<44}{'solve, s':>10}{'cold, s':>10}{'warm, s':>10}{'keys':>6}{'':>6}")
    print("-" * 86)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ProblemWarning)
        for label, problem, options in cases():
            dlcc.solve(problem, sensitivities=False, **options)
            plain, _ = timed(lambda: dlcc.solve(problem, sensitivities=False, **options))
            sensitivity._MODEL_CACHE.clear()
            cold, result = timed(lambda: dlcc.solve(problem, **options))
            warm, _ = timed(lambda: dlcc.solve(problem, **options))
            extra_cold, extra_warm = cold - plain, warm - plain
            verdict = "ok" if extra_warm <= WARM_TARGET else "SLOW"
            print(
                f"{label:<44}{plain:>10.2f}{extra_cold:>10.2f}{extra_warm:>10.2f}"
                f"{len(result.sensitivities):>6}{verdict:>6}"
            )


if __name__ == "__main__":
    main()
