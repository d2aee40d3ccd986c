"""Compiled check-point derivatives kept on disk (:mod:`dlcc.solvers.collocation.compiled`).

Checked against CasADi's own virtual machine evaluating the same SX function,
and by what lands in (and is read from) the cache directory.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import dlcc
from dlcc.solvers.collocation import compiled as compiled_module
from dlcc.solvers.collocation import flat
from dlcc.solvers.collocation.compiled import cache_directory, compiled, library_key

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs the C compiler gcc")

TWO_LINK = Path(__file__).resolve().parent.parent / "problems" / "two_link_elastic.toml"


def hessian_like(name="h"):
    """A sparse symmetric output of two inputs, as the check-point Hessian is."""
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p")
    value = p * ca.sin(x[0]) * x[1] ** 2 + ca.exp(x[2] / (1 + p ** 2))
    return ca.Function(name, [x, p], [ca.hessian(value, x)[0]])


def agree(function, other, rng):
    for _ in range(5):
        args = [rng.standard_normal(function.size_in(i)) for i in range(function.n_in())]
        np.testing.assert_allclose(np.asarray(other(*args)), np.asarray(function(*args)), rtol=1e-13, atol=1e-13)


def test_a_library_is_built_once_and_a_later_call_loads_it(tmp_path, monkeypatch):
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(tmp_path))
    function = hessian_like()
    first = compiled(function, ["-O1"])
    libraries = list(tmp_path.glob("*.so"))
    assert [p.name for p in libraries] == [f"h-{library_key(function, ['-O1'])}.so"]
    assert first.sparsity_out(0) == function.sparsity_out(0)
    agree(function, first, np.random.default_rng(1))

    def no_build(*args):
        raise AssertionError("built again")

    monkeypatch.setattr(compiled_module, "_build", no_build)
    again = compiled(hessian_like(), ["-O1"])          # rebuilt symbolically: the same key
    agree(function, again, np.random.default_rng(2))
    assert not list(tmp_path.glob("*.c")) and not list(tmp_path.glob("*.partial"))


def test_the_key_follows_the_function_and_the_flags():
    function = hessian_like()
    assert library_key(function, ["-O1"]) == library_key(hessian_like(), ["-O1"])
    assert library_key(function, ["-O1"]) != library_key(function, ["-O0"])
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p")
    other = ca.Function("h", [x, p], [ca.hessian(p * ca.cos(x[0]) * x[1] ** 2 + ca.exp(x[2]), x)[0]])
    assert library_key(function, ["-O1"]) != library_key(other, ["-O1"])


def test_a_damaged_library_is_built_again(tmp_path, monkeypatch):
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(tmp_path))
    function = hessian_like()
    library = tmp_path / f"h-{library_key(function, ['-O0'])}.so"
    library.write_bytes(b"not a shared library")
    loaded = compiled(function, ["-O0"])
    agree(function, loaded, np.random.default_rng(3))
    assert library.stat().st_size > 1000


def test_off_keeps_libraries_in_a_directory_of_the_process(tmp_path, monkeypatch):
    monkeypatch.setenv(compiled_module.CACHE_ENV, "off")
    directory = cache_directory()
    assert directory != tmp_path and directory.name.startswith("dlcc_jit_")
    agree(hessian_like(), compiled(hessian_like(), ["-O1"]), np.random.default_rng(4))
    assert list(directory.glob("h-*.so"))


def test_the_least_recently_used_libraries_go_past_the_size_limit(tmp_path, monkeypatch):
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(compiled_module, "MAX_CACHE_BYTES", 1)
    compiled(hessian_like("first"), ["-O1"])
    compiled(hessian_like("second"), ["-O1"])
    assert [p.name.split("-")[0] for p in tmp_path.glob("*.so")] == ["second"]


def test_a_flat_solve_keeps_its_check_point_derivatives_and_a_fresh_build_reuses_them(tmp_path, monkeypatch):
    """The check-point Jacobian and Hessian land in the cache; with the in-process caches
    emptied (as in a new process) the same solve loads them and gives the same payload."""
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(flat, "_POINTS", {})
    monkeypatch.setattr(flat, "_CACHE", {})
    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 20, "solver.refine": False})
    first = dlcc.solve(problem, scheme="flat", sensitivities=False)
    assert first.success, first.status
    names = sorted(p.name.split("-")[0] for p in tmp_path.glob("*.so"))
    assert names == ["flat_point_hess", "flat_point_jac"], names
    monkeypatch.setattr(flat, "_POINTS", {})
    monkeypatch.setattr(flat, "_CACHE", {})

    def no_build(*args):
        raise AssertionError("built again")

    monkeypatch.setattr(compiled_module, "_build", no_build)
    second = dlcc.solve(problem, scheme="flat", sensitivities=False)
    assert second.success and second.payload == pytest.approx(first.payload, rel=1e-12)
