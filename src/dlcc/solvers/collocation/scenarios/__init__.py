"""``[[scenarios]]``: one motor command for every scenario (DESIGN section 9).

``transcription`` holds the NLP with a state block per distinct dynamics
(:class:`RobustTranscription`), ``solve`` the verified, refined solve
(:func:`solve_robust`).
"""

from dlcc.solvers.collocation.scenarios.solve import solve_robust
from dlcc.solvers.collocation.scenarios.transcription import RobustTranscription

__all__ = ["RobustTranscription", "solve_robust"]
