"""Small input-validation helpers shared by constructors (internal)."""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sqpnav.errors import ConfigError, InputError

FloatArray = NDArray[np.float64]


#: array kinds :func:`as_array` converts (signed/unsigned integers, floats, objects such
#: as Python numbers); booleans, complex numbers, strings and dates are rejected
_NUMERIC_KINDS = frozenset("iufO")


def as_array(name: str, value: ArrayLike, shape: Sequence[int | None] | None = None) -> FloatArray:
    """Return ``value`` as a new finite float64 array, checking its shape.

    ``shape`` entries that are ``None`` match any size. Raises :class:`InputError`
    naming ``name`` when the value is not numeric (booleans, complex numbers and
    strings are not), has the wrong shape, or is not finite. The result is
    always a writable copy, so callers' arrays (read-only ones included) are
    never aliased or mutated.
    """
    try:
        raw = value if isinstance(value, np.ndarray) else np.asarray(value)
        if raw.dtype.kind not in _NUMERIC_KINDS:
            raise TypeError(f"dtype {raw.dtype}")
        arr = np.array(raw, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric, got {value!r}") from exc
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            want is None or have == want for have, want in zip(arr.shape, shape, strict=False)
        )
        if not ok:
            dims = ["*" if s is None else str(s) for s in shape]
            want_s = "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"
            raise InputError(f"{name} must have shape {want_s}, got {arr.shape}")
    if not np.isfinite(arr).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise InputError(f"{name} must be finite, got {arr[bad]} at index {bad}")
    return arr


def set_frozen_arrays(obj: object, **arrays: FloatArray) -> None:
    """Store ``arrays`` as read-only attributes of the frozen dataclass instance ``obj``."""
    for name, arr in arrays.items():
        arr.setflags(write=False)
        object.__setattr__(obj, name, arr)


def radii_array(name: str, value: ArrayLike, m: int) -> FloatArray:
    """Validated obstacle radii (m,) [m]: finite, non-negative; errors name the obstacle."""
    r = as_array(name, value, (m,))
    if np.any(r < 0):
        j = int(np.argmin(r))
        raise InputError(f"{name}[{j}] (obstacle {j}) must be >= 0, got {r[j]}")
    return r


def check_psd_2x2(name: str, covs: FloatArray, tol: float = 1e-9) -> None:
    """Check that ``covs`` (..., 2, 2) are symmetric positive semidefinite.

    Raises :class:`InputError` naming the first offending index.
    """
    asym = np.abs(covs[..., 0, 1] - covs[..., 1, 0])
    scale = np.maximum(1.0, np.abs(covs).max(axis=(-1, -2)))
    bad = asym > tol * scale
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"{name}{list(idx)} must be symmetric, got {covs[idx].tolist()}")
    a, b, d = covs[..., 0, 0], covs[..., 0, 1], covs[..., 1, 1]
    det = a * d - b * b
    bad = (a < -tol * scale) | (d < -tol * scale) | (det < -tol * scale**2)
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(
            f"{name}{list(idx)} must be positive semidefinite, got {covs[idx].tolist()}"
        )


def check_psd(name: str, mats: FloatArray, tol: float = 1e-9) -> None:
    """Check that square matrices ``mats`` (..., n, n) are symmetric PSD.

    Raises :class:`InputError` naming the first offending index (none for a
    single (n, n) matrix).
    """
    if mats.ndim == 2:
        try:
            check_psd(name, mats[None], tol)
        except InputError as exc:
            raise InputError(str(exc).replace(f"{name}[0]", name, 1)) from None
        return
    sym = np.swapaxes(mats, -1, -2)
    lead, n = mats.shape[:-2], mats.shape[-1]
    flat = mats.reshape(-1, n * n)  # one reduction axis: cheaper than axis=(-1, -2)
    scale = np.maximum(1.0, np.abs(flat).max(axis=1, initial=0.0))
    asym = np.abs(flat - sym.reshape(-1, n * n)).max(axis=1, initial=0.0)
    bad = asym > tol * scale
    if bad.any():
        idx = np.unravel_index(int(np.argmax(bad)), lead)
        raise InputError(f"{name}{[int(i) for i in idx]} must be symmetric")
    low = np.linalg.eigvalsh(0.5 * (mats + sym)).reshape(-1, n)[:, 0]  # ascending order
    bad = low < -tol * scale
    if bad.any():
        k = int(np.argmax(bad))
        idx = np.unravel_index(k, lead)
        raise InputError(
            f"{name}{[int(i) for i in idx]} must be positive semidefinite, "
            f"smallest eigenvalue {low[k]:.3g}"
        )


def positive(name: str, value: float) -> float:
    """Return ``value`` as float, raising :class:`ConfigError` unless it is finite and > 0."""
    v = _finite(name, value)
    if not v > 0:
        raise ConfigError(f"{name} must be > 0, got {value!r}")
    return v


def nonnegative(name: str, value: float) -> float:
    """Return ``value`` as float, raising :class:`ConfigError` unless finite and >= 0."""
    v = _finite(name, value)
    if v < 0:
        raise ConfigError(f"{name} must be >= 0, got {value!r}")
    return v


def finite(name: str, value: float) -> float:
    """Return ``value`` as a Python float, raising :class:`ConfigError` unless it is finite.

    Accepts real numbers (``int``, ``float``, numpy integer and floating scalars,
    0-d real arrays); rejects booleans, strings, complex numbers and NaN/inf.
    """
    return _finite(name, value)


def _finite(name: str, value: float) -> float:
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        value = value.item()
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not np.isfinite(v):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    return v


def in_range(
    name: str, value: float, low: float, high: float, *, low_open: bool, high_open: bool
) -> float:
    """Return ``value`` as float, raising :class:`ConfigError` unless it lies in the interval.

    The message spells the interval, e.g. ``delta must be in (0, 0.5], got 0.7``.
    """
    try:
        v = _finite(name, value)
    except ConfigError:
        v = float("nan")
    ok = (v > low if low_open else v >= low) and (v < high if high_open else v <= high)
    if not ok:
        lo_b, hi_b = "(" if low_open else "[", ")" if high_open else "]"
        raise ConfigError(f"{name} must be in {lo_b}{low:g}, {high:g}{hi_b}, got {value!r}")
    return v


def flag(name: str, value: bool) -> bool:
    """Return ``value`` as a Python bool, raising :class:`ConfigError` unless it is a bool."""
    if not isinstance(value, bool | np.bool_):
        raise ConfigError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def bounds_pair(name: str, value: Sequence[float]) -> tuple[float, float]:
    """Validate a ``(low, high)`` pair with ``low <= high``, both finite; returns floats."""
    try:
        lo_v, hi_v = value
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{name} must be a (low, high) pair, got {value!r}") from exc
    try:
        lo, hi = _finite(name, lo_v), _finite(name, hi_v)
    except ConfigError as exc:
        if "finite" in str(exc):
            raise ConfigError(f"{name} must be finite, got {value!r}") from None
        raise ConfigError(f"{name} must be a (low, high) pair of numbers, got {value!r}") from None
    if lo > hi:
        raise ConfigError(f"{name} must have low <= high, got {value!r}")
    return lo, hi


def positive_int(name: str, value: int) -> int:
    """Validate a positive integer (booleans are not integers here); returns an ``int``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ConfigError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def nonnegative_int(name: str, value: int) -> int:
    """Validate an integer >= 0 (booleans are not integers here); returns an ``int``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise ConfigError(f"{name} must be an integer >= 0, got {value!r}")
    return int(value)
