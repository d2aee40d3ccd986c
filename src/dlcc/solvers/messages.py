"""Messages that several solvers give: the drive ratings a motion breaks with no payload."""

from __future__ import annotations

import numpy as np

from dlcc.labels import binding_text, joint_label, rating_key
from dlcc.model.drives import RATING_KINDS


def violated_ratings(problem, kinds, joints, violated, t, cycle) -> list:
    """One warning per drive rating that the motion breaks without payload, naming the joint and
    the rating's key (the envelope's own violations are not repeated here)."""
    lines, seen = [], set()
    for k in np.flatnonzero(violated):
        kind, joint = kinds[k], int(joints[k])
        if kind in RATING_KINDS and (kind, joint) not in seen:
            seen.add((kind, joint))
            lines.append(
                f"{joint_label(problem, joint)}: even without payload the motion breaks its "
                f"{binding_text(kind, None)} ({rating_key(problem, joint, kind)}) at t = {t[k]:.4g} s"
            )
    for entry in cycle:
        if entry["violated"]:
            lines.append(
                f"{joint_label(problem, entry['joint'])}: even without payload the cycle breaks "
                f"its {binding_text(entry['kind'], None)} "
                f"({rating_key(problem, entry['joint'], entry['kind'])})"
            )
    return lines
