"""The flat pipeline (DESIGN section 7): the NLP over a quintic spline of ``q`` and ``m``.

``transcription`` holds the NLP of one knot structure (:class:`FlatTranscription`),
``points`` one check point's rows and derivatives, ``assembly`` their scatter into the
NLP's sparse Jacobian and Hessian, ``ratings`` the cycle rules' quadrature,
``sensitivity`` the model-constant rows of the report, ``refine`` the solve that
dense-checks, refines the knots and verifies (:func:`solve_flat`), ``verify`` the
re-integration, ``bspline`` the spline handed on and ``compiled`` the on-disk cache of
compiled check-point functions.
"""

from dlcc.solvers.collocation.flat.refine import solve_flat
from dlcc.solvers.collocation.flat.transcription import NAME, Flat, FlatTranscription

__all__ = ["NAME", "Flat", "FlatTranscription", "solve_flat"]
