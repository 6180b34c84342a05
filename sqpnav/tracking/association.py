"""Gating and global-nearest-neighbour (GNN) data association.

A detection ``z_k`` is a candidate for track ``t`` when its squared
Mahalanobis distance ``d²_tk = (z_k − ẑ_t)ᵀ S_t⁻¹ (z_k − ẑ_t)`` lies inside the
chi-square gate ``d² ≤ chi2.ppf(p, m)``. Among the gated pairs, GNN picks the
one-to-one assignment that first maximizes the number of pairs and then
minimizes the summed cost (``scipy.optimize.linear_sum_assignment``).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import linear_sum_assignment
from scipy.stats import chi2

from sqpnav._validation import FloatArray, as_array, check_psd, in_range
from sqpnav.errors import ConfigError, InputError

__all__ = ["Association", "gate_threshold", "gnn_associate", "mahalanobis_sq"]

IntArray = NDArray[np.intp]


class Association(NamedTuple):
    """Result of :func:`gnn_associate`.

    Attributes
    ----------
    rows : ndarray of int, shape (P,)
        Track indices of the assigned pairs (ascending).
    cols : ndarray of int, shape (P,)
        Detection indices of the assigned pairs (``cols[i]`` goes with ``rows[i]``).
    unassigned_rows : ndarray of int
        Tracks without a detection.
    unassigned_cols : ndarray of int
        Detections without a track.
    """

    rows: IntArray
    cols: IntArray
    unassigned_rows: IntArray
    unassigned_cols: IntArray


def gate_threshold(probability: float, dof: int = 2) -> float:
    """Chi-square gate ``chi2.ppf(probability, dof)`` on the squared Mahalanobis distance.

    A detection of a consistently tracked target falls inside the gate with
    the given ``probability`` (e.g. 0.99 → 9.21 for 2 dof).
    """
    p = in_range("gate_probability", probability, 0.0, 1.0, low_open=True, high_open=True)
    if isinstance(dof, bool) or not isinstance(dof, int | np.integer) or dof < 1:
        raise ConfigError(f"dof must be a positive integer, got {dof!r}")
    return float(chi2.ppf(p, int(dof)))


def mahalanobis_sq(
    predicted: ArrayLike, innovation_covariance: ArrayLike, detections: ArrayLike
) -> FloatArray:
    """Squared Mahalanobis distances between every track and every detection.

    Parameters
    ----------
    predicted : array, shape (T, m)
        Predicted measurements ``ẑ_t = H μ_t⁻`` [m].
    innovation_covariance : array, shape (T, m, m)
        ``S_t = H P_t⁻ Hᵀ + R`` [m²], positive definite.
    detections : array, shape (K, m)
        Detections [m].

    Returns
    -------
    ndarray, shape (T, K)
        ``d²_tk``.
    """
    zh = as_array("predicted", predicted)
    if zh.ndim != 2:
        raise InputError(f"predicted must have shape (T, m), got {zh.shape}")
    t, m = zh.shape
    S = as_array("innovation_covariance", innovation_covariance, (t, m, m))
    check_psd("innovation_covariance", S)
    z = as_array("detections", detections, (None, m))
    try:
        S_inv = np.linalg.inv(S).astype(np.float64, copy=False)
        return _mahalanobis_sq(zh, S_inv, z)
    except np.linalg.LinAlgError as exc:
        raise InputError("innovation_covariance must be positive definite") from exc


def _mahalanobis_sq(zh: FloatArray, S_inv: FloatArray, z: FloatArray) -> FloatArray:
    diff = z[None, :, :] - zh[:, None, :]  # (T, K, m)
    return np.sum((diff @ S_inv) * diff, axis=-1)


def _mahalanobis_sq_2d(
    zh: FloatArray, S: FloatArray, z: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``d²`` (T, K) and ``det S`` (T,) for 2-D measurements, by the closed-form 2×2 inverse."""
    a, b, d = S[:, 0, 0, None], S[:, 0, 1, None], S[:, 1, 1, None]
    det = a * d - b * b  # (T, 1)
    dx = z[None, :, 0] - zh[:, 0, None]  # (T, K)
    dy = z[None, :, 1] - zh[:, 1, None]
    return (d * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / det, det[:, 0]


def gnn_associate(cost: ArrayLike, gated: ArrayLike | None = None) -> Association:
    """Global-nearest-neighbour assignment restricted to gated pairs.

    Parameters
    ----------
    cost : array, shape (T, K)
        Assignment cost of each (track, detection) pair (any finite values,
        e.g. ``d²`` or the negative log-likelihood ``d² + ln det S``).
    gated : bool array, shape (T, K), optional
        Which pairs are admissible (default: all).

    Returns
    -------
    Association
        The assignment with the largest number of admissible pairs and, among
        those, the smallest total cost.
    """
    c = as_array("cost", cost)
    if c.ndim != 2:
        raise InputError(f"cost must have shape (T, K), got {c.shape}")
    if gated is None:
        g = np.ones(c.shape, dtype=bool)
    else:
        g = np.asarray(gated)
        if g.shape != c.shape or g.dtype != np.bool_:
            raise InputError(
                f"gated must be a boolean array of shape {c.shape}, "
                f"got {g.dtype} of shape {g.shape}"
            )
    return _gnn(c, g)


def _gnn(cost: FloatArray, gated: NDArray[np.bool_]) -> Association:
    t, k = cost.shape
    rows_any = np.flatnonzero(gated.any(axis=1))
    cols_any = np.flatnonzero(gated.any(axis=0))
    if rows_any.size == 0:
        empty = np.zeros(0, dtype=np.intp)
        return Association(empty, empty, np.arange(t), np.arange(k))
    sub_g = gated[np.ix_(rows_any, cols_any)]
    sub = cost[np.ix_(rows_any, cols_any)]
    feas = sub[sub_g]
    # Shift admissible costs to [0, span]; an inadmissible pair costs more than any
    # complete set of admissible ones, so the optimum maximizes the number of
    # admissible pairs first and their total cost second.
    lo = float(feas.min())
    span = float(feas.max()) - lo
    big = (span + 1.0) * (min(sub.shape) + 1)
    work = np.where(sub_g, sub - lo, big)
    r, c = linear_sum_assignment(work)
    keep = sub_g[r, c]
    rows = rows_any[r[keep]]
    cols = cols_any[c[keep]]
    order = np.argsort(rows)
    rows, cols = rows[order], cols[order]
    free_r = np.ones(t, dtype=bool)
    free_r[rows] = False
    free_c = np.ones(k, dtype=bool)
    free_c[cols] = False
    return Association(rows, cols, np.flatnonzero(free_r), np.flatnonzero(free_c))
