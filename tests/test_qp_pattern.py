"""The fixed CSC sparsity pattern the builder writes values into."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from sqpnav.qp.pattern import SparsePattern


def _pattern(seed: int = 0) -> tuple[SparsePattern, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    flat = rng.choice(7 * 9, size=20, replace=False)
    rows, cols = np.divmod(flat, 9)
    return SparsePattern(rows, cols, (7, 9)), rows, cols


def test_csc_scatters_triplet_values_like_scipy_coo() -> None:
    pat, rows, cols = _pattern()
    vals = np.arange(1.0, 21.0)
    ref = sp.coo_matrix((vals, (rows, cols)), shape=(7, 9)).toarray()
    np.testing.assert_array_equal(pat.csc(vals).toarray(), ref)


def test_with_data_shares_the_pattern_and_keeps_data_separate() -> None:
    pat, rows, cols = _pattern(1)
    a_vals, b_vals = np.arange(20.0), -(np.arange(20.0) ** 2)
    a, b = pat.with_data(pat.data(a_vals)), pat.with_data(pat.data(b_vals))
    for m, v in ((a, a_vals), (b, b_vals)):
        assert isinstance(m, sp.csc_matrix) and m.shape == (7, 9)
        ref = sp.coo_matrix((v, (rows, cols)), shape=(7, 9)).toarray()
        np.testing.assert_array_equal(m.toarray(), ref)
        np.testing.assert_array_equal(m @ np.ones(9), ref.sum(axis=1))
        np.testing.assert_array_equal(m.indices, pat.indices)
        np.testing.assert_array_equal(m.indptr, pat.indptr)
    # one set of index arrays for all (a session's pattern check is then an identity test)
    assert a.indices is b.indices and a.indptr is b.indptr
    assert a.data is not b.data
    a.data[:] = 0.0  # writing one matrix's values leaves the other alone
    assert b.toarray().any()


def test_with_data_rejects_a_wrong_length() -> None:
    pat, _, _ = _pattern()
    with pytest.raises(ValueError, match=r"data must have shape \(20,\), got \(19,\)"):
        pat.with_data(np.zeros(19))


def test_duplicate_entries_are_refused() -> None:
    with pytest.raises(ValueError, match="duplicate"):
        SparsePattern(np.array([0, 1, 0]), np.array([2, 2, 2]), (3, 3))
