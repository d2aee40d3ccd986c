"""The sensitivity report: dm*/dp for every design parameter, elasticities, ranking.

A solver reports ``result.sensitivities`` (key path of
:meth:`dlcc.Problem.with_values` -> dm*/dp, kg per unit of the parameter) for

* ``constraints.deflection`` (R_p, m; tracking) and ``constraints.orientation``
  (theta_p, rad; where set),
* every drive field of the model: ``stall_torque``, ``no_load_speed``,
  ``torque_limit`` (where given), ``stiffness`` and ``damping`` (elastic
  joints), ``rotor_inertia`` and ``friction``, under the key of
  ``model.drive_keys`` (``robot.joints[i].drive`` for DH robots),
* every link mass ``robot.joints[i].link.mass`` (DH robots),
* the load at the tip (:func:`load_keys`): the tool point ``payload.tool[0..2]``
  for a problem in the old form (a point payload at the tool point, no tool),
  else ``tool.tcp[0..2]``, ``tool.mass``, ``tool.cog[0..2]`` (a tool with a
  mass) and ``payload.cog[0..2]``,
* ``trajectory.duration``,

and ``result.elasticities`` (the same keys -> ``(p / m*) dm*/dp``,
dimensionless: per cent of payload per per cent of parameter). A value that is
not defined is ``None`` and ``result.extra["sensitivity_notes"]`` (key path ->
reason) says why; a parameter in no active constraint has a true 0.

This module is what every method imports; it holds no code of its own but the
names of the modules by topic:

* :mod:`dlcc.sensitivity.parameters`: the parameter list with values and units
  (:func:`parameters`, :func:`load_keys`, :func:`sensitivity_unit`) and the data
  sheets' form of a drive's derivatives (:func:`catalogue_fields`,
  :func:`catalogue_form`),
* :mod:`dlcc.sensitivity.variants`: problem variants with one parameter moved
  (:func:`variant`; models cached apart from :func:`dlcc.model.build_model`, so a
  report never evicts the solver's model) and the difference steps (:func:`step_of`),
* :mod:`dlcc.sensitivity.affine`: the derivative of an affine binding constraint
  (pointwise algorithm and exact tracking, where torque and motor speed are affine
  in the payload: :func:`affine_binding`, :func:`affine_sensitivities`),
* :mod:`dlcc.sensitivity.report`: the elasticities and the report
  (:func:`complete`, :func:`result_fields`) and the ranked table (:func:`table`).
"""

from __future__ import annotations

from dlcc.sensitivity.affine import (
    ENVELOPE_FIELDS,
    TIE_TOLERANCE,
    affine_binding,
    affine_sensitivities,
    agree,
    describe,
    envelope_pieces,
    rating_pieces,
)
from dlcc.sensitivity.parameters import (
    catalogue_fields,
    catalogue_form,
    field_of,
    load_keys,
    parameters,
    sensitivity_unit,
)
from dlcc.sensitivity.report import complete, ranked, result_fields, table, undefined
from dlcc.sensitivity.variants import (
    AFFINE_FIELDS,
    AFFINE_STEP,
    CENTRAL_STEP,
    KINEMATIC_PREFIXES,
    MODEL_CACHE,
    invalid_variant,
    step_of,
    variant,
)

_MODEL_CACHE = MODEL_CACHE  # the same dict: benchmarks/bench_sensitivities.py clears dlcc.sensitivity._MODEL_CACHE

__all__ = [
    "AFFINE_FIELDS",
    "AFFINE_STEP",
    "CENTRAL_STEP",
    "ENVELOPE_FIELDS",
    "KINEMATIC_PREFIXES",
    "MODEL_CACHE",
    "TIE_TOLERANCE",
    "affine_binding",
    "affine_sensitivities",
    "agree",
    "catalogue_fields",
    "catalogue_form",
    "complete",
    "describe",
    "envelope_pieces",
    "field_of",
    "invalid_variant",
    "load_keys",
    "parameters",
    "ranked",
    "rating_pieces",
    "result_fields",
    "sensitivity_unit",
    "step_of",
    "table",
    "undefined",
    "variant",
]
