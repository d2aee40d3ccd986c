"""Numeric evaluation of CasADi functions on numpy arrays without converting them.

Calling a ``casadi.Function`` with numpy arguments converts every element to
and from CasADi's ``DM``: at a thousand sampled points that costs more than the
evaluation. :func:`call` hands CasADi the arrays' memory instead
(``Function.buffer``), several times faster on the check-point rows.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def call(function: ca.Function, inputs) -> list:
    """``function`` at ``inputs``, every input and output given by its columns.

    Parameters
    ----------
    function : casadi.Function
        One with a sparse input or output is called the ordinary way (its
        outputs densified).
    inputs : sequence of array_like
        Input ``i`` of ``function`` (``r x c``) as an array of shape ``(c, r)``
        (or anything of ``c * r`` elements in that order): row ``j`` holds
        column ``j``, the memory order CasADi reads.

    Returns
    -------
    list of numpy.ndarray
        Output ``i`` (``r x c``) as an array of shape ``(c, r)``: row ``j`` is
        column ``j``.

    Raises
    ------
    ValueError
        When an input does not have its size.
    """
    arrays = []
    for i, a in enumerate(inputs):
        a = np.ascontiguousarray(a, dtype=float).reshape(-1)
        if a.size != function.numel_in(i):
            raise ValueError(f"{function.name()}: input {i} has {a.size} elements, expected {function.numel_in(i)}")
        arrays.append(a)
    if len(arrays) != function.n_in():
        raise ValueError(f"{function.name()}: {len(arrays)} inputs, expected {function.n_in()}")
    if not _dense(function):
        out = function(*(a.reshape(function.size2_in(i), function.size1_in(i)).T for i, a in enumerate(arrays)))
        out = out if isinstance(out, (list, tuple)) else [out]
        return [np.asarray(ca.densify(o)).T.copy() for o in out]
    results = [np.empty((function.size2_out(i), function.size1_out(i))) for i in range(function.n_out())]
    buffer, evaluate = function.buffer()
    for i, a in enumerate(arrays):
        buffer.set_arg(i, memoryview(a))
    for i, r in enumerate(results):
        buffer.set_res(i, memoryview(r.reshape(-1)))
    evaluate()
    if buffer.ret() != 0:
        raise RuntimeError(f"{function.name()}: evaluation failed (CasADi returned {buffer.ret()})")
    return results


_DENSE: dict = {}


def _dense(function: ca.Function) -> bool:
    """Whether every input and output of ``function`` is dense (kept per function)."""
    found = _DENSE.get(id(function))
    if found is None or found[0] is not function:
        if len(_DENSE) >= 512:
            _DENSE.clear()
        dense = all(function.sparsity_in(i).is_dense() for i in range(function.n_in())) and all(
            function.sparsity_out(i).is_dense() for i in range(function.n_out())
        )
        found = _DENSE[id(function)] = (function, dense)
    return found[1]
