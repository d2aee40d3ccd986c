"""Compiled check-point derivatives kept on disk (:mod:`dlcc.solvers.collocation.flat.compiled`).

Checked against CasADi's own virtual machine evaluating the same SX function,
and by what lands in (and is read from) the cache directory.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import dlcc
from dlcc.model import build_model
from dlcc.solvers.collocation.flat import compiled as compiled_module
from dlcc.solvers.collocation.flat import points, transcription as flat, verify as flat_verify
from dlcc.solvers.collocation.flat.compiled import cache_directory, compiled, library_key
from dlcc.solvers.collocation.setup import line_joints

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs the C compiler gcc")

TWO_LINK = Path(__file__).resolve().parent.parent / "problems" / "two_link_elastic.toml"


def hessian_like(name="h"):
    """A sparse symmetric output of two inputs, as the check-point Hessian is."""
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p")
    value = p * ca.sin(x[0]) * x[1] ** 2 + ca.exp(x[2] / (1 + p**2))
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
    again = compiled(hessian_like(), ["-O1"])  # rebuilt symbolically: the same key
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
    with pytest.warns(compiled_module.CompileCacheWarning, match="has no record"):
        loaded = compiled(function, ["-O0"])
    agree(function, loaded, np.random.default_rng(3))
    assert library.stat().st_size > 1000


def test_off_keeps_libraries_in_a_directory_of_the_process(tmp_path, monkeypatch):
    monkeypatch.setenv(compiled_module.CACHE_ENV, "off")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))  # where the default would go
    directory = cache_directory()
    assert directory.name.startswith("dlcc_jit_")
    agree(hessian_like(), compiled(hessian_like(), ["-O1"]), np.random.default_rng(4))
    assert list(directory.glob("h-*.so")) and not (tmp_path / "dlcc").exists()


def test_a_directory_others_may_write_is_not_used(tmp_path, monkeypatch):
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(shared))
    with pytest.warns(compiled_module.CompileCacheWarning, match="others may write it"):
        assert cache_directory().name.startswith("dlcc_jit_")
    shared.chmod(0o700)
    assert cache_directory() == shared


def test_the_least_recently_used_libraries_go_past_the_size_limit(tmp_path, monkeypatch):
    """Three libraries where two fit: the one used longest ago goes, the others stay."""
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(tmp_path))
    compiled(hessian_like("first"), ["-O1"])
    compiled(hessian_like("second"), ["-O1"])
    (first,), (second,) = tmp_path.glob("first-*.so"), tmp_path.glob("second-*.so")
    os.utime(second, (1.0e9, 1.0e9))
    os.utime(first, (2.0e9, 2.0e9))  # used after the second
    monkeypatch.setattr(compiled_module, "MAX_CACHE_BYTES", 2 * max(first.stat().st_size, second.stat().st_size))
    compiled(hessian_like("third"), ["-O1"])
    assert sorted(p.name.split("-")[0] for p in tmp_path.glob("*.so")) == ["first", "third"]


def test_a_library_with_its_jacobian_gives_the_same_jacobian_as_casadi(tmp_path, monkeypatch):
    """``jacobian=True`` puts ``jac_<name>`` beside the function; its values are the
    virtual machine's, and a library built without it has no derivatives."""
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(tmp_path))
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p")
    function = ca.Function("rates", [x, p], [ca.vertcat(p * ca.sin(x[0]) * x[1], ca.exp(x[2] * p))])
    assert library_key(function, ["-O1"], jacobian=True) != library_key(function, ["-O1"])
    with_jacobian = compiled(function, ["-O1"], jacobian=True)
    reference, loaded = function.jacobian(), with_jacobian.jacobian()
    rng = np.random.default_rng(7)
    for _ in range(5):
        args = [rng.standard_normal(reference.size_in(i)) for i in range(reference.n_in())]
        for mine, theirs in zip(loaded(*args), reference(*args)):
            np.testing.assert_allclose(np.asarray(mine), np.asarray(theirs), rtol=1e-13, atol=1e-13)
    without = compiled(function, ["-O1"])
    with pytest.raises(RuntimeError):
        without.jacobian()
    assert len(list(tmp_path.glob("rates-*.so"))) == 2


def test_the_compiled_reintegration_follows_the_virtual_machines(tmp_path, monkeypatch):
    """CVODES on the compiled ODE of the flat re-integration gives the states it gives on
    the SX ODE (same method, tolerances and inputs), by Adams and by BDF."""
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(tmp_path))
    model = build_model(dlcc.load_problem(TWO_LINK))
    compiled_verifier = flat_verify._FlatVerifier(model)
    compiled_verifier.compile()
    assert compiled_verifier._ode.class_name() == "External"
    plain_verifier = flat_verifier_on_the_virtual_machine(model)
    rng = np.random.default_rng(11)
    n = model.n
    coefficients = np.zeros((n, 6))
    coefficients[:, 0] = [-1.2, 0.3]
    coefficients[:, 3:] = 0.05 * rng.standard_normal((n, 3))
    params = np.concatenate([coefficients.ravel(order="F"), [0.05, 0.3]])[:, None].repeat(3, axis=1)
    x0, _ = model.static_equilibrium(coefficients[:, 0], 0.3)
    for method in flat_verify.INTEGRATORS:
        states = [
            np.asarray(v._step(method).mapaccum("chain", 3)(x0, params)[1]) for v in (compiled_verifier, plain_verifier)
        ]
        # rounding differs (gcc against the virtual machine); CVODES' own tolerance is 1e-10
        np.testing.assert_allclose(states[0], states[1], rtol=1e-7, atol=1e-9)


def flat_verifier_on_the_virtual_machine(model):
    """A verifier whose ODE CasADi's virtual machine evaluates (as without gcc)."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(points, "JIT", False)
        verifier = flat_verify._FlatVerifier(model)
        verifier.compile()
    assert isinstance(verifier._ode, dict)
    return verifier


def test_the_key_of_a_check_point_hessian_is_the_same_in_another_process(monkeypatch):
    """A new process builds the same SX graph, so it finds the library this one built."""
    script = (
        "import dlcc\n"
        "from dlcc.model import build_model\n"
        "from dlcc.solvers.collocation.flat import points, transcription as flat\n"
        "from dlcc.solvers.collocation.flat.compiled import library_key\n"
        "from dlcc.solvers.collocation.setup import line_joints\n"
        "points.JIT = False\n"
        f"model = build_model(dlcc.load_problem({str(TWO_LINK)!r}))\n"
        "hess = points.inverse_rows(model, 'tracking', (0, 1), line_joints(model), model.torque_limit)[2]\n"
        "print(library_key(hess, ['-O1']))\n"
    )
    there = subprocess.run([sys.executable, "-c", script], check=True, capture_output=True, text=True)
    monkeypatch.setattr(points, "JIT", False)
    model = build_model(dlcc.load_problem(TWO_LINK))
    hess = points.inverse_rows(model, "tracking", (0, 1), line_joints(model), model.torque_limit)[2]
    assert there.stdout.strip().splitlines()[-1] == library_key(hess, ["-O1"])


def test_a_failed_build_falls_back_to_casadi_jit(monkeypatch):
    def broken(*args):
        raise OSError("no space left on device")

    monkeypatch.setattr(points, "compiled", broken)
    x = ca.SX.sym("x", 2)
    function = points.compiled_function("fallback", [x], ca.vertcat(x[0] * ca.cos(x[1]), x[1] ** 3))
    assert function.class_name() != "External"
    plain = ca.Function("fallback", [x], [ca.vertcat(x[0] * ca.cos(x[1]), x[1] ** 3)])
    agree(plain, function, np.random.default_rng(5))


def test_a_flat_solve_keeps_its_check_point_functions_and_a_fresh_build_reuses_them(tmp_path, monkeypatch):
    """The check-point rows, Jacobian and Hessian and the re-integration's ODE land in the
    cache; with the in-process caches emptied (as in a new process) the same solve loads
    them and gives the same payload."""
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(points, "_POINTS", {})
    monkeypatch.setattr(flat, "_CACHE", {})
    monkeypatch.setattr(flat_verify, "_VERIFIERS", {})
    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 20, "solver.refine": False})
    first = dlcc.solve(problem, scheme="flat", sensitivities=False)
    assert first.success, first.status
    names = sorted(p.name.split("-")[0] for p in tmp_path.glob("*.so"))
    assert names == ["flat_point", "flat_point_hess", "flat_point_jac", "verify_ode"], names
    monkeypatch.setattr(points, "_POINTS", {})
    monkeypatch.setattr(flat, "_CACHE", {})
    monkeypatch.setattr(flat_verify, "_VERIFIERS", {})

    def no_build(*args):
        raise AssertionError("built again")

    monkeypatch.setattr(compiled_module, "_build", no_build)
    second = dlcc.solve(problem, scheme="flat", sensitivities=False)
    assert second.success and second.payload == pytest.approx(first.payload, rel=1e-12)


def test_ipopt_evaluates_the_compiled_rows_and_casadi_differentiates_the_plain_copy(tmp_path, monkeypatch):
    """IPOPT's nlp_g calls the compiled rows; the lam_p that CasADi derives from the plain
    copy gives the same sensitivities as a solve where nothing is compiled (where CasADi
    differentiates the rows it evaluates)."""
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(points, "_POINTS", {})
    monkeypatch.setattr(flat, "_CACHE", {})
    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 20, "solver.refine": False})
    first = dlcc.solve(problem, scheme="flat")
    assert first.success, first.status
    tr = list(flat._CACHE.values())[-1]  # the last NLP (after the dense-check round)
    solver = tr.nlp_solver.solver
    evaluated = {f.name(): f.class_name() for f in solver.get_function("nlp_g").find_functions()}
    assert evaluated.get("flat_point") == "External", evaluated
    differentiated = {f.name(): f.class_name() for f in solver.get_function("nlp_grad").find_functions()}
    assert differentiated.get("flat_point_plain") == "SXFunction", differentiated
    assert "flat_point" not in differentiated, differentiated

    monkeypatch.setattr(points, "JIT", False)
    monkeypatch.setattr(points, "_POINTS", {})
    monkeypatch.setattr(flat, "_CACHE", {})
    plain = dlcc.solve(problem, scheme="flat")
    assert plain.payload == pytest.approx(first.payload, rel=1e-12)
    values = {k: v for k, v in first.sensitivities.items() if v is not None}
    assert len(values) >= 10
    for key, value in values.items():
        assert value == pytest.approx(plain.sensitivities[key], rel=1e-9, abs=1e-12), key


def test_parameter_multipliers_equal_ipopts_lam_p(monkeypatch):
    """The flat NLPs leave lam_p to FlatTranscription.parameter_multipliers; at the last NLP's
    solution it equals the lam_p that CasADi's IPOPT interface returns for the same NLP."""
    seen = {}
    solve = flat.FlatTranscription.solve

    def recording(self, params, *args, **kwargs):
        sol, stats = solve(self, params, *args, **kwargs)
        seen.update(tr=self, params=params, sol={k: np.array(v) for k, v in sol.items()})
        return sol, stats

    monkeypatch.setattr(flat.FlatTranscription, "solve", recording)
    problem = dlcc.load_problem(TWO_LINK).with_values({"solver.nodes": 20, "solver.refine": False})
    result = dlcc.solve(problem, scheme="flat")
    assert result.success, result.status
    tr, params, sol = seen["tr"], seen["params"], seen["sol"]
    assert np.all(np.isnan(sol["lam_p"]))  # IPOPT was not asked for it
    options = {k: v for k, v in tr.nlp_solver._opts.items() if k != "iteration_callback"}
    check = ca.nlpsol("check", "ipopt", tr.nlp, {**options, "calc_lam_p": True})
    again = check(
        x0=sol["x"], p=params, lbx=tr.lbx, ubx=tr.ubx, lbg=tr.lbg, ubg=tr.ubg, lam_x0=sol["lam_x"], lam_g0=sol["lam_g"]
    )
    expected = np.asarray(again["lam_p"]).ravel()
    assert np.all(np.isfinite(expected)) and np.abs(expected).max() > 0
    mine = tr.parameter_multipliers(np.asarray(again["x"]).ravel(), params, np.asarray(again["lam_g"]).ravel())
    assert np.allclose(mine, expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())


def test_two_builds_of_the_same_library_at_once_compile_it_once(tmp_path, monkeypatch):
    """Two callers that need the same new library at once (as the workers of a sweep): the
    first builds under the lock, the second waits and loads what the first built."""
    import threading
    import time

    monkeypatch.setenv(compiled_module.CACHE_ENV, str(tmp_path))
    build = compiled_module._build
    builds = []

    def slow_build(*args):
        builds.append(threading.get_ident())
        time.sleep(0.5)
        build(*args)

    monkeypatch.setattr(compiled_module, "_build", slow_build)
    results, errors = [], []

    def worker():
        try:
            results.append(compiled(hessian_like(), ["-O1"]))
        except Exception as exc:  # reported below, not lost in the thread
            errors.append(exc)

    threads = [threading.Thread(target=worker) for _ in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors, errors
    assert len(builds) == 1, builds
    assert len(results) == 2
    for function in results:
        agree(hessian_like(), function, np.random.default_rng(7))


def test_a_build_held_too_long_by_another_process_is_not_waited_for(tmp_path, monkeypatch):
    """Past BUILD_WAIT a caller stops waiting for the lock holder and builds the library itself."""
    import fcntl
    import time

    monkeypatch.setenv(compiled_module.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(compiled_module, "BUILD_WAIT", 0.3)
    function = hessian_like()
    library = tmp_path / f"h-{library_key(function, ['-O1'])}.so"
    holder = os.open(library.with_suffix(".lock"), os.O_RDWR | os.O_CREAT, 0o600)
    fcntl.flock(holder, fcntl.LOCK_EX)  # a build that never finishes
    try:
        start = time.monotonic()
        built = compiled(function, ["-O1"])
        assert time.monotonic() - start >= 0.3
    finally:
        os.close(holder)
    assert built.class_name() == "External"
    agree(function, built, np.random.default_rng(8))


def slow_compiler(tmp_path, seconds):
    """A compiler that waits ``seconds`` before it runs gcc (a long first build)."""
    script = tmp_path / "slow-gcc"
    script.write_text(f'#!/bin/sh\n[ "$1" = --version ] || sleep {seconds}\nexec gcc "$@"\n')
    script.chmod(0o755)
    return str(script)


def test_a_build_past_the_deadline_stops_the_caller_and_completes_the_cache(tmp_path, monkeypatch):
    """At the budget's deadline the caller gets TimeLimit at once; gcc goes on holding the
    build lock, so the next caller waits for it instead of compiling again and loads what it
    moved into the cache; nothing else is left behind."""
    import time

    from dlcc.budget import Budget, TimeLimit

    cache = tmp_path / "cache"
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(cache))
    monkeypatch.setattr(compiled_module, "COMPILER", slow_compiler(tmp_path, 1.5))
    function = hessian_like()
    start = time.monotonic()
    with pytest.raises(TimeLimit, match="gcc compiled h .*background"):
        compiled(function, ["-O1"], Budget(0.3))
    assert time.monotonic() - start < 1.2
    library = cache / f"h-{library_key(function, ['-O1'])}.so"
    assert not library.exists()

    def no_build(*args):
        raise AssertionError("built again")

    monkeypatch.setattr(compiled_module, "_build", no_build)
    agree(function, compiled(hessian_like(), ["-O1"], Budget(60.0)), np.random.default_rng(9))
    assert library.exists()
    for _ in range(50):  # the build removes the source, the log and the partial output
        if sorted(p.suffix for p in cache.iterdir()) == [".json", ".lock", ".so"]:
            break
        time.sleep(0.1)
    assert sorted(p.suffix for p in cache.iterdir()) == [".json", ".lock", ".so"]


def test_ctrl_c_during_a_build_stops_gcc_and_leaves_nothing(tmp_path, monkeypatch):
    """Ctrl-C (the flag dlcc's SIGINT handler sets) ends a build: KeyboardInterrupt, the
    compiler's process group killed, no library and no temporary file left."""
    import threading
    import time

    from dlcc import budget

    cache = tmp_path / "cache"
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(cache))
    monkeypatch.setattr(compiled_module, "COMPILER", slow_compiler(tmp_path, 1.0))
    timer = threading.Timer(0.3, budget._INTERRUPT.set)
    timer.start()
    try:
        start = time.monotonic()
        with pytest.raises(KeyboardInterrupt):
            compiled(hessian_like(), ["-O1"])
        assert time.monotonic() - start < 0.9
    finally:
        timer.cancel()
        budget._INTERRUPT.clear()
    time.sleep(1.5)  # a surviving compiler would have written its library by now
    assert sorted(p.suffix for p in cache.iterdir()) == [".lock"]


def test_a_flat_solve_whose_first_build_outlasts_max_time_stops_with_time_limit(tmp_path, monkeypatch):
    """solver.max_time bounds a model's first solve on a machine too: gcc past the deadline
    gives status time_limit, no payload, and a message naming the build."""
    import time

    monkeypatch.setenv(compiled_module.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setattr(compiled_module, "COMPILER", slow_compiler(tmp_path, 3.0))
    points._POINTS.clear()
    flat._CACHE.clear()
    problem = dlcc.load_problem(TWO_LINK)
    start = time.monotonic()
    result = dlcc.solve(problem, scheme="flat", nodes=20, max_time=1.0)
    assert time.monotonic() - start < 2.5
    assert not result.success and result.status == "time_limit"
    assert np.isnan(result.payload)
    assert any("gcc compiled flat_point" in message for message in result.warnings), result.warnings
    points._POINTS.clear()
    flat._CACHE.clear()
