"""Design studies: the fastest motion and the smallest motors that carry a payload.

``core`` holds the studies (:func:`fastest`, :func:`size_motors`, which also picks
motors and gears from a catalogue through :mod:`dlcc.catalogue`); ``search`` the
bracketed search on verified solves, the result (:class:`StudyResult`) and the problem
variants (:func:`retimed`, :func:`scaled_motors`); ``sets`` the exact pointwise sets.
"""

from dlcc.studies.core import fastest, size_motors
from dlcc.studies.search import (
    CARRY_TOLERANCE,
    COLLOCATION_TOLERANCE,
    MAX_DURATION_FACTOR,
    MAX_SCALE_FACTOR,
    MOTOR_FIELDS,
    POINTWISE_TOLERANCE,
    StudyResult,
    check_motor_keys,
    motor_fields,
    retimed,
    scaled_motors,
    with_rated,
)

__all__ = [
    "CARRY_TOLERANCE",
    "COLLOCATION_TOLERANCE",
    "MAX_DURATION_FACTOR",
    "MAX_SCALE_FACTOR",
    "MOTOR_FIELDS",
    "POINTWISE_TOLERANCE",
    "StudyResult",
    "check_motor_keys",
    "fastest",
    "motor_fields",
    "retimed",
    "scaled_motors",
    "size_motors",
    "with_rated",
]
