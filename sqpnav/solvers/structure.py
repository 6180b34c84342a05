"""What a kept solver workspace depends on, and the check that a new QP still fits it."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from sqpnav import kernels
from sqpnav.kernels import plain
from sqpnav.kernels.checks import same_finiteness
from sqpnav.qp.problem import QuadraticProgram

__all__ = ["QPStructure", "marked", "stack_marked", "upper_triangle"]


def marked(mat: sp.spmatrix, start: int = 0) -> sp.csr_matrix:
    """``mat``'s pattern (explicit zeros kept) with data ``start + 1 … start + nnz``.

    The marks are 1-based positions of ``mat``'s CSC data in a source vector
    whose entries ``start … start + nnz − 1`` hold that data. Returned as CSR,
    so that rows can be selected (``marked(C)[rows]``) before stacking.
    """
    m = sp.csc_matrix(mat)
    out = sp.csc_matrix(
        (np.arange(start + 1.0, start + m.nnz + 1.0), m.indices, m.indptr), shape=m.shape
    )
    return out.tocsr()


def stack_marked(
    blocks: list[sp.spmatrix],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, int]]:
    """CSC structure of ``vstack(blocks)`` of :func:`marked` blocks, and its value map.

    Returns ``(perm, indices, indptr, shape)``: the stacked matrix for given
    values is ``csc_matrix((source[perm], indices, indptr), shape)``, where
    ``source`` is the vector the marks point into. Computed once per pattern;
    a session then writes new values with one gather.
    """
    stacked = sp.vstack(blocks, format="csc")
    stacked.sort_indices()
    perm = np.asarray(stacked.data, dtype=np.int64) - 1
    return (
        perm,
        stacked.indices.astype(np.int32),
        stacked.indptr.astype(np.int32),
        (int(stacked.shape[0]), int(stacked.shape[1])),
    )


def upper_triangle(P: sp.csc_matrix) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The upper triangle of a CSC matrix with sorted indices, as a value map.

    Returns ``(keep, indices, indptr)``: ``csc_matrix((P.data[keep], indices,
    indptr))`` is ``triu(P)`` for any values in ``P``'s pattern (the form OSQP
    and Clarabel take).
    """
    n = P.shape[1]
    cols = np.repeat(np.arange(n), np.diff(P.indptr))
    keep = np.flatnonzero(P.indices <= cols)
    counts = np.bincount(cols[keep], minlength=n)
    indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    return keep, P.indices[keep].astype(np.int32), indptr


class QPStructure:
    """The structure of a :class:`~sqpnav.qp.QuadraticProgram`.

    Layout, shapes, the CSC patterns of ``P``, ``A`` and ``C`` and which
    constraint and bound sides are finite: a session may update values in
    place exactly while all of these stay equal. :meth:`matches` checks array
    identity first (the planner's builder reuses its pattern arrays), then
    equality.
    """

    def __init__(self, qp: QuadraticProgram) -> None:
        self.layout = qp.layout
        self.n = qp.n
        self.shapes = (qp.P.shape, qp.A.shape, qp.C.shape)
        self.patterns = [(m.indptr, m.indices) for m in (qp.P, qp.A, qp.C)]
        self.sides = (qp.c_lower, qp.c_upper, qp.lb, qp.ub)
        self.finite = [np.isfinite(v) for v in self.sides]

    def matches(self, qp: QuadraticProgram) -> bool:
        """Whether ``qp`` has exactly this structure.

        A read-only side that is the very array seen at construction (the
        builder's shared bounds) cannot have changed and is not compared again.
        """
        if (qp.layout is not self.layout and qp.layout != self.layout) or qp.n != self.n:
            return False
        if (qp.P.shape, qp.A.shape, qp.C.shape) != self.shapes:
            return False
        for mat, (indptr, indices) in zip((qp.P, qp.A, qp.C), self.patterns, strict=True):
            if mat.indptr is indptr and mat.indices is indices:
                continue
            if not (np.array_equal(mat.indptr, indptr) and np.array_equal(mat.indices, indices)):
                return False
        sides = (qp.c_lower, qp.c_upper, qp.lb, qp.ub)
        for v, seen, f in zip(sides, self.sides, self.finite, strict=True):
            if v is seen and not v.flags.writeable:
                continue
            if kernels.ENABLED and v.dtype == np.float64 and v.ndim == 1:  # compiled
                if not same_finiteness(plain(v), f):
                    return False
            elif not np.array_equal(np.isfinite(v), f):
                return False
        return True
