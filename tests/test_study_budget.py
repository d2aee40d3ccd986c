"""Design studies keep a wall-clock budget over their whole search (``--max-time``)."""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import dlcc

TWO_LINK = Path(__file__).resolve().parent.parent / "problems" / "two_link_elastic.toml"


def test_fastest_stops_at_its_budget_without_an_answer():
    problem = dlcc.load_problem(TWO_LINK)
    start = time.monotonic()
    result = dlcc.fastest(problem, payload=0.3, max_time=1.0)
    elapsed = time.monotonic() - start
    assert result.status == "time_limit" and not result.success
    assert math.isnan(result.duration) and math.isnan(result.payload)
    assert elapsed < 1.0 + 6.0  # the running solve's grace and packaging


def test_size_command_with_a_budget_exits_1_with_one_line(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "dlcc", "size", str(TWO_LINK), "--payload", "0.6", "--max-time", "1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert lines == ["error: not solved: time_limit"]
