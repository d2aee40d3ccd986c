"""The assembled NLP derivatives against CasADi's own automatic differentiation.

Each transcription hands IPOPT a constraint Jacobian and a Lagrangian Hessian
assembled from the derivatives of one point and one interval (mapped over the
mesh). Here CasADi differentiates the whole NLP graph instead (``ca.jacobian``,
``ca.hessian`` of ``lam_f f + lam_g' g``) and both are compared at random
points, random multipliers and the problem's parameters.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import dlcc
from dlcc.model import build_model
from dlcc.solvers.collocation import Mesh, make_scheme, transcription
from dlcc.solvers.collocation.flat import points
from dlcc.solvers.collocation.flat.transcription import flat_transcription, uniform_checks
from dlcc.solvers.collocation.flat.refine import first_spline
from dlcc.solvers.collocation.setup import cube_axes_of, exact_tracking_guess, scales_of
from dlcc.trajectory import build_path

TWO_LINK = Path(__file__).resolve().parent.parent / "problems" / "two_link_elastic.toml"
CASES = [
    ("hermite-simpson", 3, "tracking"),
    ("radau", 3, "tracking"),
    ("radau", 2, "tracking"),
    ("hermite-simpson", 3, "point-to-point"),
    ("radau", 3, "point-to-point"),
]


def built_transcription(scheme_name, degree, mode, nodes=6):
    problem = dlcc.load_problem(TWO_LINK).with_values(
        {
            "solver.scheme": scheme_name,
            "solver.degree": degree,
            "solver.mode": mode,
            "robot.joints[1].drive.torque_limit": 25.0,
        }
    )
    model = build_model(problem)
    path = build_path(problem, model)
    scheme = make_scheme(scheme_name, degree)
    mesh = Mesh(np.linspace(0.0, 1.0, nodes + 1), scheme.local)
    duration = problem.trajectory.duration
    axes = cube_axes_of(model, path, problem) if mode == "tracking" else ()
    z, m, _ = exact_tracking_guess(model, path, mesh.points * duration)
    scales = scales_of(model, problem, path, (z, m))
    tr = transcription(model, problem, mesh, scheme, axes, scales)
    params = tr.parameters(model, problem, path, duration, mesh.points * duration)
    return tr, tr.pack(z, m), params


@pytest.mark.parametrize("scheme_name, degree, mode", CASES)
def test_assembled_jacobian_and_hessian_match_automatic_differentiation(scheme_name, degree, mode):
    tr, w_guess, params = built_transcription(scheme_name, degree, mode)
    x, p, f, g = tr.nlp["x"], tr.nlp["p"], tr.nlp["f"], tr.nlp["g"]
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", g.numel())
    reference_jac = ca.Function("reference_jac", [x, p], [ca.jacobian(g, x)])
    hessian = ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0]
    reference_hess = ca.Function("reference_hess", [x, p, lam_f, lam_g], [ca.triu(hessian)])
    rng = np.random.default_rng(7)
    for _ in range(3):
        w = w_guess * (1 + 0.1 * rng.standard_normal(w_guess.size)) + 0.05 * rng.standard_normal(w_guess.size)
        lg = rng.standard_normal(g.numel())
        lf = float(rng.uniform(0.5, 2.0))
        _, jac = tr.derivatives["nlp_jac_g"](w, params)
        expected = reference_jac(w, params)
        jac, expected = np.asarray(ca.DM(jac)), np.asarray(ca.DM(expected))
        assert jac.shape == expected.shape
        assert np.max(np.abs(jac - expected)) <= 1e-9 * max(1.0, np.max(np.abs(expected)))
        hess = np.asarray(ca.DM(tr.derivatives["nlp_hess_l"](w, params, lf, lg)))
        expected_h = np.asarray(ca.DM(reference_hess(w, params, lf, lg)))
        assert np.max(np.abs(hess - expected_h)) <= 1e-9 * max(1.0, np.max(np.abs(expected_h)))


FLAT_CASES = [("tracking", False), ("tracking", True), ("point-to-point", False)]


@pytest.mark.parametrize("mode, settle", FLAT_CASES)
def test_flat_assembled_jacobian_and_hessian_match_automatic_differentiation(mode, settle, monkeypatch):
    """The flat NLP: one check point's derivatives times the B-spline basis rows, against AD
    (uncompiled point functions, so that CasADi can differentiate through them)."""
    monkeypatch.setattr(points, "JIT", False)
    problem = dlcc.load_problem(TWO_LINK).with_values(
        {
            "solver.mode": mode,
            "constraints.settle": settle,
            "solver.nodes": 8,
            "robot.joints[1].drive.torque_limit": 25.0,
        }
    )
    model = build_model(problem)
    path = build_path(problem, model)
    duration = problem.trajectory.duration
    breakpoints = np.linspace(0.0, 1.0, 9)
    # an added (non-uniform) check point, as the dense check adds them
    checks = np.unique(np.concatenate([uniform_checks(breakpoints), [0.3141]]))
    axes = cube_axes_of(model, path, problem) if mode == "tracking" else ()
    z, m, _ = exact_tracking_guess(model, path, checks * duration)
    scales = scales_of(model, problem, path, (z, m))
    tr = flat_transcription(model, problem, breakpoints, checks, axes, scales)
    params = tr.parameters(model, problem, path, duration)
    spline = first_spline(model, problem, path, breakpoints, duration)
    w_guess = tr.pack(spline.control, m)
    x, p, f, g = tr.nlp["x"], tr.nlp["p"], tr.nlp["f"], tr.nlp["g"]
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", g.numel())
    reference_jac = ca.Function("reference_jac", [x, p], [ca.jacobian(g, x)])
    reference_hess = ca.Function(
        "reference_hess", [x, p, lam_f, lam_g], [ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])]
    )
    rng = np.random.default_rng(11)
    for _ in range(3):
        w = w_guess * (1 + 0.1 * rng.standard_normal(w_guess.size)) + 0.05 * rng.standard_normal(w_guess.size)
        lg = rng.standard_normal(g.numel())
        lf = float(rng.uniform(0.5, 2.0))
        _, jac = tr.derivatives["nlp_jac_g"](w, params)
        jac, expected = np.asarray(ca.DM(jac)), np.asarray(ca.DM(reference_jac(w, params)))
        assert jac.shape == expected.shape
        assert np.max(np.abs(jac - expected)) <= 1e-9 * max(1.0, np.max(np.abs(expected)))
        hess = np.asarray(ca.DM(tr.derivatives["nlp_hess_l"](w, params, lf, lg)))
        expected_h = np.asarray(ca.DM(reference_hess(w, params, lf, lg)))
        assert np.max(np.abs(hess - expected_h)) <= 1e-9 * max(1.0, np.max(np.abs(expected_h)))
