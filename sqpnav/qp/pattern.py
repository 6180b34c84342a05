"""Fixed sparsity patterns whose values are rewritten in place (internal)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["SparsePattern"]


class SparsePattern:
    """A CSC sparsity pattern built once from ``(row, col)`` triplets.

    The triplets are given in the order the assembly computes their values
    (a "triplet order"); :meth:`csc` scatters values given in that order into
    the CSC data array. Entries are kept even when their value is zero, so the
    pattern never changes between planning steps (solver sessions rely on it).
    Duplicate ``(row, col)`` pairs are not allowed.
    """

    def __init__(self, rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> None:
        rows = np.asarray(rows, dtype=np.int64)
        cols = np.asarray(cols, dtype=np.int64)
        if rows.shape != cols.shape:
            raise ValueError("rows and cols must have the same shape")
        order = np.lexsort((rows, cols))  # CSC order: by column, then row
        r_sorted, c_sorted = rows[order], cols[order]
        if r_sorted.size > 1:
            dup = (np.diff(r_sorted) == 0) & (np.diff(c_sorted) == 0)
            if np.any(dup):
                raise ValueError("duplicate entries in sparsity pattern")
        self.shape = shape
        self.nnz = int(rows.size)
        self.indices = r_sorted.astype(np.int32)
        counts = np.bincount(c_sorted, minlength=shape[1])
        self.indptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
        #: position in the CSC data array of each triplet
        self.position = np.empty(self.nnz, dtype=np.int64)
        self.position[order] = np.arange(self.nnz)
        self.rows = rows
        self.cols = cols
        self._template: sp.csc_matrix | None = None

    def data(self, values: np.ndarray) -> np.ndarray:
        """CSC data array for triplet-ordered ``values`` (nnz,)."""
        out = np.empty(self.nnz)
        out[self.position] = values
        return out

    def with_data(self, data: np.ndarray) -> sp.csc_matrix:
        """A CSC matrix of this pattern holding ``data`` (nnz,), in CSC order, not copied.

        Every such matrix shares one pair of ``indices`` and ``indptr`` arrays
        (writeable, because PIQP's and ProxSuite's bindings refuse read-only
        index arrays; do not write them).
        scipy's constructor (≈10 µs of index checks) runs once; later matrices
        are shallow copies of that first one with their own ``data``.
        """
        if data.shape != (self.nnz,):
            raise ValueError(f"data must have shape ({self.nnz},), got {data.shape}")
        if self._template is None:
            self._template = sp.csc_matrix(
                (np.zeros(self.nnz), self.indices, self.indptr), shape=self.shape
            )
        # copy.copy's result, without its __reduce_ex__ round trip (≈5 µs of ≈7)
        template = self._template
        out = object.__new__(type(template))
        out.__dict__.update(template.__dict__)
        out.data = data
        return out

    def csc(self, values: np.ndarray) -> sp.csc_matrix:
        """A CSC matrix with this pattern and triplet-ordered ``values`` (see :meth:`with_data`)."""
        return self.with_data(self.data(values))

    def upper_triangular(self) -> np.ndarray:
        """Mask (nnz,) over CSC data of entries with ``row <= col``."""
        cols_csc = np.repeat(np.arange(self.shape[1]), np.diff(self.indptr))
        return np.asarray(self.indices <= cols_csc)
