"""Compiled kernels of the planner's hot path (optional: numba, the ``fast`` extra).

Each kernel computes exactly what a numpy function of the library computes (the
reference, which stays the path without numba and is what the tests compare
against: ``tests/test_kernels.py``), fused into one pass without temporaries:

- :mod:`sqpnav.kernels.merit`: the SQP merit function of the default terms with
  :class:`~sqpnav.models.Unicycle` — rollout, costs, chance margins and
  penalty (:func:`~sqpnav.sqp.merit`).

Without numba, or with the environment variable ``SQPNAV_KERNELS=0`` (read at
import), :data:`ENABLED` is ``False`` and every caller takes the numpy path.
The kernels are compiled on first use (``cache=True``: once per machine, then
loaded from numba's cache); the planner triggers that at construction
(:func:`~sqpnav.kernels.warmup.warm_up`), so no plan's deadline pays for a
compilation. numba compiles one version per argument type, and an array's type
includes its memory layout and whether it is read-only: every caller hands the
kernels :func:`plain` arrays (writeable, C-contiguous), so each kernel has the one
version the warm-up compiled and none is compiled in the middle of a plan.
"""

from __future__ import annotations

import os
import weakref
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, DTypeLike

__all__ = ["ENABLED", "csc_arrays", "jit", "plain"]


def _numba_jit() -> Callable[..., Any] | None:
    if os.environ.get("SQPNAV_KERNELS", "1").strip() in ("0", "false", "no", "off"):
        return None
    try:
        import numba
    except ImportError:  # the pure-numpy path
        return None
    return numba.njit


_NJIT = _numba_jit()

#: whether the compiled kernels are used (numba importable and not disabled)
ENABLED: bool = _NJIT is not None


def jit(func: Callable[..., Any]) -> Callable[..., Any]:
    """``numba.njit(cache=True, nogil=True)`` of ``func``; ``func`` itself without numba.

    The plain-Python function is what runs (slowly) when numba is missing; the
    callers only use the kernels when :data:`ENABLED`. Where numba finds no
    writeable cache directory (a read-only installation without a home
    directory) it refuses ``cache=True``: the kernel is then compiled in every
    process instead.
    """
    if _NJIT is None:
        return func
    try:
        return _NJIT(cache=True, nogil=True)(func)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return _NJIT(cache=False, nogil=True)(func)


def plain(value: ArrayLike, dtype: DTypeLike = np.float64) -> np.ndarray:
    """``value`` as a writeable C-contiguous array of ``dtype`` (itself when it is one).

    A read-only array, a strided view or another dtype is copied: the kernels are
    compiled for this one array type (see the module docstring). The copy of a
    read-only C-contiguous array that owns its memory (the builder's shared bounds,
    the risk table's ``z``: their values cannot change) is made once and kept
    while the array lives.
    """
    if isinstance(value, np.ndarray) and value.dtype == dtype and value.flags.c_contiguous:
        if value.flags.writeable:
            return value
        if value.base is None:
            return _kept_copy(value)
    return np.array(value, dtype=dtype, order="C")


#: writeable copies of read-only arrays, by the identity of the array
_COPIES: dict[int, tuple[Any, np.ndarray]] = {}


def _kept_copy(value: np.ndarray) -> np.ndarray:
    """A writeable copy of the read-only ``value``, made once while ``value`` lives."""
    key = id(value)
    hit = _COPIES.get(key)
    if hit is not None and hit[0]() is value:
        return hit[1]
    copy = np.array(value, order="C")
    _COPIES[key] = (weakref.ref(value, lambda _ref: _COPIES.pop(key, None)), copy)
    return copy


#: the plain copies of read-only CSC arrays, by the identity of the matrix's ``data``
_CSC: dict[int, tuple[Any, Any, Any, tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}


def csc_arrays(matrix: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``data`` (float64), ``indices``, ``indptr`` (int32) of a CSC matrix, :func:`plain`.

    A read-only matrix (the builder's shared ``P``) has its copies made once and
    kept while its three arrays live (their values cannot change); a writeable
    one's arrays are passed through :func:`plain` as they are.
    """
    data, indices, indptr = matrix.data, matrix.indices, matrix.indptr
    if data.flags.writeable:
        return plain(data), plain(indices, np.int32), plain(indptr, np.int32)
    hit = _CSC.get(id(data))
    if hit is not None and hit[0]() is data and hit[1]() is indices and hit[2]() is indptr:
        return hit[3]
    arrays = (plain(data), plain(indices, np.int32), plain(indptr, np.int32))
    key = id(data)
    _CSC[key] = (
        weakref.ref(data, lambda _ref: _CSC.pop(key, None)),
        weakref.ref(indices),
        weakref.ref(indptr),
        arrays,
    )
    return arrays
