"""Hostile inputs on the two-link problem: exit code, seconds to answer, peak memory.

Each case runs ``python -m dlcc ...`` in its own process (seconds include the
interpreter start and the imports, about 1-3 s on a shared machine); the peak
memory is the child's ``ru_maxrss`` from ``os.wait4``. The Ctrl-C case sends
SIGINT after 6 s (inside IPOPT) and reports the seconds from the signal to
the exit.

Usage::

    python benchmarks/bench_budgets.py
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import tomli_w

ROOT = Path(__file__).resolve().parents[1]
TWO_LINK = ROOT / "problems" / "two_link_elastic.toml"


def variant(folder: Path, name: str, **changes) -> Path:
    data = tomllib.loads(TWO_LINK.read_text())
    for key, value in changes.items():
        section, field = key.split("__")
        data[section][field] = value
    path = folder / f"{name}.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def run(args, interrupt_after=None):
    """(exit code, seconds, peak MiB, last stderr line) of ``python -m dlcc ARGS``."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    start = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "dlcc", *args],
        env=env,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    if interrupt_after is not None:
        time.sleep(interrupt_after)
        proc.send_signal(signal.SIGINT)
        start = time.monotonic()
    err = proc.stderr.read().decode()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    last = err.strip().splitlines()[-1] if err.strip() else ""
    return proc.returncode, time.monotonic() - start, usage.ru_maxrss / 1024, last


def main() -> None:
    folder = Path(tempfile.mkdtemp(prefix="dlcc-budgets-"))
    cases = [
        ("two-link as shipped", ["solve", str(TWO_LINK)], None),
        ("solver.nodes = 1e8 (collocation)", ["solve", str(variant(folder, "huge", solver__nodes=100_000_000))], None),
        (
            "solver.nodes = 1e8 (pointwise)",
            ["solve", str(variant(folder, "huge_pw", solver__nodes=100_000_000, solver__method="pointwise"))],
            None,
        ),
        (
            "simulate, duration = 1e12 s",
            ["simulate", str(variant(folder, "forever", trajectory__duration=1e12)), "--payload", "0.1"],
            None,
        ),
        ("duration = 1e12 s", ["solve", str(folder / "forever.toml")], None),
        ("duration = 1e-6 s", ["solve", str(variant(folder, "short", trajectory__duration=1e-6))], None),
        (
            "deflection = 100 m (hanging start)",
            ["solve", str(variant(folder, "rp100", constraints__deflection=100.0))],
            None,
        ),
        (
            "deflection = 100 m, start [0, 0]",
            ["solve", str(variant(folder, "level", constraints__deflection=100.0, trajectory__start=[0.0, 0.0]))],
            None,
        ),
        (
            "no gravity, no motion (unbounded)",
            [
                "solve",
                str(
                    variant(
                        folder, "still", problem__gravity=[0.0, 0.0, 0.0], trajectory__goal=[-1.5707963267948966, 0.0]
                    )
                ),
            ],
            None,
        ),
        (
            "duration = 2e4 s, 10 nodes (CVODES mxstep)",
            ["solve", str(variant(folder, "mxstep", trajectory__duration=2e4, solver__nodes=10))],
            None,
        ),
        (
            "nodes = 1500, --max-time 2",
            ["solve", str(variant(folder, "big", solver__nodes=1500)), "--max-time", "2"],
            None,
        ),
        ("nodes = 1500, Ctrl-C after 6 s (s after SIGINT)", ["solve", str(folder / "big.toml")], 6.0),
    ]
    print(f"{'input':48s} {'exit':>4s} {'seconds':>8s} {'peak MiB':>9s}  last stderr line")
    for label, args, interrupt in cases:
        code, seconds, peak, last = run(args, interrupt)
        print(f"{label:48s} {code:4d} {seconds:8.2f} {peak:9.0f}  {last[:110]}")


if __name__ == "__main__":
    main()
