"""The flat NLP's Jacobian and Hessian assembled from one check point's derivatives.

Every check point's rows depend on the ``6 n + 1`` variables of its knot
interval only, so the NLP's derivatives are one point's (compiled, mapped over
the points) scattered into the columns of the decision vector: the Jacobian by
a gather of the mapped nonzeros, the Hessian by a constant 0/1 sparse matrix
that adds the points of one interval
(:class:`~dlcc.solvers.collocation.flat.transcription.FlatTranscription`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import scipy.sparse as sp


def sparse_dm(matrix) -> ca.DM:
    """A SciPy sparse matrix as a CasADi DM of the same sparsity."""
    m = sp.csc_matrix(matrix)
    return ca.DM(ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist()), m.data)


def assembled(
    block: ca.Sparsity,
    local: np.ndarray,
    nw: int,
    nonzeros,
    column_block,
    column_local,
    hessian: bool,
    dropped=None,
    below=None,
):
    """``blkdiag(B_j) S`` (``hessian`` false) or ``triu(S^T blkdiag(B_j) S)`` (true) as a sparse MX.

    ``B_j`` are one block of sparsity ``block`` per check point ``j``, in its
    interval's variables ``z``, whose nonzeros, block after block, are
    ``nonzeros`` (a mapped function's output); ``S`` is the 0/1 selection of
    every check point's ``z`` from ``w`` (``nw`` entries): entry ``i`` of the
    ``z`` of point ``j`` is column ``local[j, i]`` of ``w``. ``dropped``
    (bool, one per nonzero; the Jacobian only) marks nonzeros known to vanish,
    left out of the pattern (a Jacobian's entries at the knots). ``below`` (a
    constant DM with ``nw`` columns; the Jacobian only) is stacked under the
    product: the Jacobian of the linear rows, in the same gather, so that no
    evaluation recomputes it or concatenates. The Jacobian's
    nonzeros are ``nonzeros`` gathered (one each), the Hessian's a constant 0/1
    sparse matrix times ``nonzeros`` (the Hessians of points on one interval
    add up), built here once. Every block touches the columns of one knot
    interval only (column ``c`` of ``w`` is number ``column_local[c]`` of the
    ``width`` columns of interval ``column_block[c]``), so that an entry of the product is found by a key
    into a table of rows times ``width`` (or intervals times ``width^2``)
    instead of by sorting all its contributions. A Hessian block given as its
    upper triangle gives the upper triangle of the product because ``local``
    keeps the order of the columns within each block (``z`` is ordered as ``w``).
    """
    rows_b, cols_b = (np.asarray(v, dtype=np.int64) for v in block.get_triplet())
    count, width = local.shape
    nb = rows_b.size
    source = np.arange(count * nb)
    point = source // nb
    r, c = rows_b[source % nb], cols_b[source % nb]
    out_cols = local[point, c]
    if hessian:
        out_rows = local[point, r]
        shape = (nw, nw)
        key = (column_block[out_rows] * width + column_local[out_rows]) * width + column_local[out_cols]
        size = (int(column_block.max()) + 1) * width * width
    else:
        out_rows = point * block.size1() + r
        if dropped is not None:
            source, out_rows, out_cols = source[~dropped], out_rows[~dropped], out_cols[~dropped]
        shape = (count * block.size1(), nw)
        key = out_rows * width + column_local[out_cols]
        size = shape[0] * width
    present = np.zeros(size, dtype=bool)
    present[key] = True
    keys = np.flatnonzero(present)
    row_of, col_of = np.empty(size, dtype=np.int64), np.empty(size, dtype=np.int64)
    row_of[key], col_of[key] = out_rows, out_cols
    entry_rows, entry_cols = row_of[keys], col_of[keys]
    order = np.lexsort((entry_rows, entry_cols))  # column-major, as CasADi stores
    index_of = np.empty(size, dtype=np.int64)
    index_of[keys[order]] = np.arange(keys.size)
    pattern = ca.Sparsity.triplet(shape[0], shape[1], entry_rows[order].tolist(), entry_cols[order].tolist())
    values = ca.vec(nonzeros)  # a 1-row block maps to a row of nonzeros
    if not hessian:
        # one contribution per entry: a gather, not a product
        source_of = np.empty(keys.size, dtype=np.int64)
        source_of[index_of[key]] = source
        if below is None:
            return ca.MX(pattern, values[source_of.tolist()])
        rows_c, cols_c = (np.asarray(v, dtype=np.int64) for v in below.sparsity().get_triplet())
        rows = np.concatenate([entry_rows[order], shape[0] + rows_c])
        cols = np.concatenate([entry_cols[order], cols_c])
        sources = np.concatenate([source_of, count * nb + np.arange(rows_c.size)])
        stacked = np.lexsort((rows, cols))
        pattern = ca.Sparsity.triplet(
            shape[0] + below.size1(), shape[1], rows[stacked].tolist(), cols[stacked].tolist()
        )
        constants = ca.DM(np.asarray(below.nonzeros(), dtype=float))
        return ca.MX(pattern, ca.vertcat(values, constants)[sources[stacked].tolist()])
    mapping = sp.csc_matrix((np.ones(source.size), (index_of[key], source)), shape=(keys.size, count * nb))
    mapping.sort_indices()
    return ca.MX(pattern, ca.mtimes(sparse_dm(mapping), values))
