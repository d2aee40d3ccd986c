"""Direct-collocation DLCC: maximise the payload mass over states and controls.

The package is split by topic:

* :mod:`.mesh` -- interval fractions, Lagrange polynomials, mesh refinement;
* :mod:`.hermite_simpson`, :mod:`.radau` -- the schemes (interval conditions and
  interpolants) of the state transcription :mod:`.transcription`;
* :mod:`.flat` -- the flat pipeline, a package: the NLP over a quintic spline of ``q``
  (DESIGN section 7), its check points, splines, solve (dense check, knot refinement,
  warm starts), re-integration and compiled derivatives;
* :mod:`.ratings` -- the drive ratings' rows of the state transcriptions;
* :mod:`.scenarios` -- ``[[scenarios]]``: one command for every scenario;
* :mod:`.layout` -- the NLP parameter vector and the cache key, by name;
* :mod:`.nlp` -- IPOPT (options, warm start, fallback), binding and sensitivities;
* :mod:`.sensitivity` -- dm*/dp of the model's constants and the torque caps at the
  fixed optimum (the envelope theorem), for every transcription;
* :mod:`.verify` -- CVODES re-integration of the optimal control;
* :mod:`.guards` -- the answers given without an NLP and the memory and time guards;
* :mod:`.exact` -- ``R_p = 0``, exact tracking in closed form;
* :mod:`.setup` -- settings, cube axes, scales and first guesses;
* :mod:`.driver` -- :func:`solve_collocation`: solve, verify, refine.

``R_p``, the stall torques, no-load speeds, stiffnesses, ``T`` and the desired
tool points are NLP parameters, so the multipliers give ``dm*/dp`` (the
envelope theorem) and a solver built once serves a whole sweep; the model's
constants (inertias, frictions, link masses, tool) get theirs from the constraint
rows that hold them, evaluated at the fixed optimum with the constant moved.
"""

from dlcc.solvers.collocation.driver import make_scheme, resolved_scheme, solve_collocation, transcription
from dlcc.solvers.collocation.exact import solve_exact_tracking
from dlcc.solvers.collocation.layout import ParameterLayout, TranscriptionKey
from dlcc.solvers.collocation.mesh import Mesh
from dlcc.solvers.collocation.setup import PAYLOAD_UPPER_BOUND
from dlcc.solvers.collocation.transcription import Transcription
from dlcc.solvers.collocation.verify import verify

__all__ = [
    "PAYLOAD_UPPER_BOUND",
    "Mesh",
    "ParameterLayout",
    "Transcription",
    "TranscriptionKey",
    "make_scheme",
    "resolved_scheme",
    "solve_collocation",
    "solve_exact_tracking",
    "transcription",
    "verify",
]
