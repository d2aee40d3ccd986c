"""Warm starts between collocation solves of the same problem at another duration."""

from __future__ import annotations

import numpy as np

from dlcc.result import DLCCResult


def retimed_warm_start(guess, duration: float):
    """A collocation result's warm start re-timed to ``duration`` (s): rates scale by ``T_old / T``.

    ``guess`` is a :class:`~dlcc.result.DLCCResult` of a collocation solve (any scheme) or
    of a robust solve over ``[[scenarios]]``; the result returned holds its stored motion
    on the new duration, for ``dlcc.solve(..., initial_guess=...)`` (what the studies do
    between evaluations). ``None`` when ``guess`` has no stored motion. The multipliers
    belong to the old timing and are dropped (the NLP then starts from the primal
    guess alone, which measured as fast).
    """
    if guess is None:
        return None
    q = (guess.get("trajectory") or {}).get("q")
    name = "_collocation" if guess.get("_collocation") is not None else "_robust"
    warm = guess.get(name)
    if warm is None or q is None:
        return None
    warm = dict(warm)
    old = float(warm["t"][-1])
    if not old > 0 or abs(old / duration - 1) < 1e-12:
        return guess
    n = np.shape(q)[1]
    ratio = old / duration

    def retime(block, controls):
        # rows: x = (q, theta_e, q', theta_e') (2 na), then ``controls`` rows of u, then a (na)
        block = np.array(block, dtype=float, copy=True)
        na = (block.shape[0] - controls) // 3
        block[na : 2 * na] *= ratio
        block[2 * na + controls :] *= ratio**2
        return block

    if name == "_collocation":
        warm["z"] = retime(warm["z"], n)
    else:
        warm["states"] = [retime(block, 0) for block in warm["states"]]
    warm.update(t=np.asarray(warm["t"], dtype=float) * duration / old, lam_x=None, lam_g=None)
    out = DLCCResult(guess)
    out[name] = warm
    return out
