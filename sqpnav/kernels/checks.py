"""The QP checks of every solve, compiled: finite values, bound sides, the worst primal residual.

:func:`all_finite` and :func:`sides_ok` are the value tests of
:meth:`QuadraticProgram.validate <sqpnav.qp.QuadraticProgram.validate>` (which
still runs its own, naming the bad entry, whenever one of these fails);
:func:`worst_violation` is the largest violation of all rows of
:func:`~sqpnav.solvers.verification.check_solution`'s first test, with the
products ``A z`` and ``C z`` summed column by column as scipy's CSC product
does (so the same number), and :func:`objective_finite` whether
``½ zᵀPz + qᵀz`` is finite. :func:`verified_product` fuses what the verification
of a solution needs in one call (finiteness, the worst violation, ``P z``).
"""

from __future__ import annotations

import math

import numpy as np

from sqpnav.kernels import jit

__all__ = [
    "all_finite",
    "assembled_values_ok",
    "csc_product",
    "objective_finite",
    "same_finiteness",
    "sides_ok",
    "verified_product",
    "worst_violation",
]


@jit
def all_finite(v: np.ndarray) -> bool:
    """Whether every entry of the 1-D ``v`` is finite."""
    for i in range(v.shape[0]):
        if not math.isfinite(v[i]):
            return False
    return True


@jit
def sides_ok(lower: np.ndarray, upper: np.ndarray) -> bool:
    """Whether every ``lower < +inf`` and every ``upper > −inf`` (NaN fails both)."""
    for i in range(lower.shape[0]):
        if not lower[i] < math.inf:
            return False
    for i in range(upper.shape[0]):
        if not upper[i] > -math.inf:
            return False
    return True


@jit
def assembled_values_ok(
    a_data: np.ndarray,
    c_data: np.ndarray,
    q: np.ndarray,
    b: np.ndarray,
    c_lower: np.ndarray,
    c_upper: np.ndarray,
) -> bool:
    """:func:`all_finite` of ``a_data``, ``c_data``, ``q``, ``b``; :func:`sides_ok` of the sides."""
    return (
        all_finite(a_data)
        and all_finite(c_data)
        and all_finite(q)
        and all_finite(b)
        and sides_ok(c_lower, c_upper)
    )


@jit
def same_finiteness(v: np.ndarray, finite: np.ndarray) -> bool:
    """Whether ``isfinite(v)`` equals the boolean ``finite`` entry by entry (same length)."""
    if v.shape[0] != finite.shape[0]:
        return False
    for i in range(v.shape[0]):
        if math.isfinite(v[i]) != finite[i]:
            return False
    return True


@jit
def csc_product(
    data: np.ndarray, indices: np.ndarray, indptr: np.ndarray, z: np.ndarray, out: np.ndarray
) -> None:
    """``out = M z`` for the CSC matrix ``(data, indices, indptr)``, column by column.

    The products are summed in the order of scipy's CSC product (``M @ z``), so
    ``out`` equals it bit for bit.
    """
    out[:] = 0.0
    for j in range(indptr.shape[0] - 1):
        zj = z[j]
        for p in range(indptr[j], indptr[j + 1]):
            out[indices[p]] += data[p] * zj


@jit
def worst_violation(
    a_data: np.ndarray,
    a_indices: np.ndarray,
    a_indptr: np.ndarray,
    b: np.ndarray,
    c_data: np.ndarray,
    c_indices: np.ndarray,
    c_indptr: np.ndarray,
    c_lower: np.ndarray,
    c_upper: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    z: np.ndarray,
) -> float:
    """``max(‖Az − b‖_∞, max(l − Cz, Cz − u)⁺, max(lb − z, z − ub)⁺)``; NaN when one is NaN."""
    worst = 0.0
    az = np.empty(b.shape[0])
    csc_product(a_data, a_indices, a_indptr, z, az)
    for i in range(b.shape[0]):
        r = abs(az[i] - b[i])
        if r != r:
            return math.nan
        worst = max(worst, r)
    cz = np.empty(c_lower.shape[0])
    csc_product(c_data, c_indices, c_indptr, z, cz)
    for i in range(cz.shape[0]):
        r1 = c_lower[i] - cz[i]
        r2 = cz[i] - c_upper[i]
        if r1 != r1 or r2 != r2:
            return math.nan
        worst = max(worst, r1, r2)
    for i in range(z.shape[0]):
        r1 = lb[i] - z[i]
        r2 = z[i] - ub[i]
        if r1 != r1 or r2 != r2:
            return math.nan
        worst = max(worst, r1, r2)
    return worst


@jit
def objective_finite(
    p_data: np.ndarray, p_indices: np.ndarray, p_indptr: np.ndarray, q: np.ndarray, z: np.ndarray
) -> bool:
    """Whether ``½ zᵀPz + qᵀz`` is finite (``P`` CSC)."""
    pz = np.empty(z.shape[0])
    csc_product(p_data, p_indices, p_indptr, z, pz)
    total = 0.0
    for i in range(z.shape[0]):
        total += 0.5 * z[i] * pz[i] + q[i] * z[i]
    return math.isfinite(total)


@jit
def verified_product(
    a_data: np.ndarray,
    a_indices: np.ndarray,
    a_indptr: np.ndarray,
    b: np.ndarray,
    c_data: np.ndarray,
    c_indices: np.ndarray,
    c_indptr: np.ndarray,
    c_lower: np.ndarray,
    c_upper: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    p_data: np.ndarray,
    p_indices: np.ndarray,
    p_indptr: np.ndarray,
    z: np.ndarray,
    pz: np.ndarray,
) -> float:
    """:func:`worst_violation` of ``z`` (n,), and ``pz = P z`` (:func:`csc_product`).

    Returns ``−1.0`` (and leaves ``pz`` unwritten) when ``z`` has a non-finite
    entry; else the worst violation (NaN when one is NaN), ``pz`` holding ``P z``
    summed in scipy's order.
    """
    if not all_finite(z):
        return -1.0
    worst = worst_violation(
        a_data, a_indices, a_indptr, b, c_data, c_indices, c_indptr, c_lower, c_upper, lb, ub, z
    )
    csc_product(p_data, p_indices, p_indptr, z, pz)
    return worst
