"""The errors and warnings of problem input, below every other package of dlcc.

``dlcc.model`` and ``dlcc.problem`` both raise these; neither imports the other for them.
"""


class ProblemError(ValueError):
    """Invalid problem input: one line naming the file, the key path and the bad value."""


class ProblemWarning(UserWarning):
    """Suspicious but accepted problem input (for example, an inertia that
    violates the triangle inequality): one line naming the key path and the value."""
