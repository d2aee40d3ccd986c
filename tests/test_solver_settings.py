"""``[solver.ipopt]`` and the verification settings reach the solver they configure."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dlcc

TWO_LINK = Path(__file__).resolve().parent.parent / "problems" / "two_link_elastic.toml"


def test_unknown_ipopt_option_is_one_line_naming_the_key():
    problem = dlcc.load_problem(TWO_LINK)
    with pytest.raises(dlcc.ProblemError) as info:
        problem.with_values({"solver.ipopt.bogus_option": 1})
    message = str(info.value)
    assert "solver.ipopt.bogus_option" in message and "no such IPOPT option" in message
    assert "\n" not in message


def test_ipopt_option_of_the_wrong_type_is_rejected():
    problem = dlcc.load_problem(TWO_LINK)
    with pytest.raises(dlcc.ProblemError, match=r"solver\.ipopt\.max_iter"):
        problem.with_values({"solver.ipopt.max_iter": "many"})


def test_ipopt_table_reaches_ipopt(tmp_path):
    """IPOPT's own iteration limit from the table: it stops, and no payload is reported."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.ipopt.max_iter": 2, "solver.refine": False})
    result = dlcc.solve(problem)
    assert not result.success
    assert result.status == "Maximum_Iterations_Exceeded"
    assert result.payload != result.payload  # nan


def test_cli_rejects_a_bad_ipopt_option_with_exit_2(tmp_path):
    text = TWO_LINK.read_text() + "\n[solver.ipopt]\nnot_an_option = 3\n"
    path = tmp_path / "bad.toml"
    path.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "dlcc", "check", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "solver.ipopt.not_an_option" in lines[0] and str(path) in lines[0]


def test_max_refinements_bounds_the_refinement():
    """Hermite-Simpson on the two-link problem needs ~285 intervals to verify: with no
    refinement allowed, 100 intervals end unverified after one solve."""
    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.max_refinements": 0, "solver.scheme": "hermite-simpson"})
    result = dlcc.solve(problem)
    assert len(result.extra["refinements"]) == 1
    assert result.status == "verification_failed" and not result.success


def test_looser_envelope_tolerance_is_used_by_the_verification():
    """Loosening the tolerance past the unrefined mesh's worst violation lets it verify."""
    strict = dlcc.solve(
        dlcc.load_problem(TWO_LINK).with_values({"solver.refine": False, "solver.scheme": "hermite-simpson"})
    )
    worst = strict.verification["max_envelope_violation_nm"] / 30.0  # smallest stall torque
    cube = strict.verification["max_cube_violation_m"] / 0.01
    loose = dlcc.load_problem(TWO_LINK).with_values(
        {
            "solver.refine": False,
            "solver.scheme": "hermite-simpson",
            "solver.envelope_tolerance": 2 * worst + 1e-6,
            "solver.cube_tolerance": 2 * cube + 1e-6,
        }
    )
    result = dlcc.solve(loose)
    assert not strict.success and result.success
    assert result.verification["max_violation_ratio"] <= 1.0


def test_limit_excess_is_the_distance_past_each_limit_over_its_tolerance():
    """Closed form: positions past a limit by d give excess d and ratio d / (tol * range);
    joints without limits count nothing."""
    from dlcc.solvers.collocation.verify import limit_excess

    data = copy.deepcopy(dlcc.load_problem(TWO_LINK).data)
    del data["robot"]["joints"][1]["limits"]
    data["robot"]["joints"][0]["limits"] = [-2.0, 2.0]
    data.setdefault("solver", {})["limit_tolerance"] = 1e-2
    problem = dlcc.problem_from_dict(data)
    assert problem.robot.joints[1].limits is None
    q = np.array([[0.5, 9.0], [2.003, -9.0], [-2.01, 0.0]])
    excess, ratio = limit_excess(q, problem)
    assert np.allclose(excess, [[0.0, 0.0], [0.003, 0.0], [0.01, 0.0]], atol=1e-15)
    assert np.allclose(ratio, [0.0, 0.003 / 0.04, 0.01 / 0.04], atol=1e-12)


@pytest.mark.parametrize("value", [0, -1e-3, "tight"])
def test_a_bad_limit_tolerance_is_one_line_naming_the_key(value):
    with pytest.raises(dlcc.ProblemError) as info:
        dlcc.load_problem(TWO_LINK).with_values({"solver.limit_tolerance": value})
    assert "solver.limit_tolerance" in str(info.value) and "\n" not in str(info.value)
