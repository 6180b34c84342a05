"""Small input-validation helpers shared by constructors (internal)."""

from __future__ import annotations

import numbers
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sqpnav.errors import ConfigError, InputError

FloatArray = NDArray[np.float64]


#: largest magnitude of a coordinate, velocity or standard deviation an input may have
#: [m], [m/s]: far beyond any map, and far from where squares and covariance
#: propagation overflow (1e18 squared is 1e36)
MAX_COORDINATE = 1e9
#: largest magnitude of a covariance entry [m²] (``MAX_COORDINATE`` squared)
MAX_VARIANCE = MAX_COORDINATE**2
#: largest step length [s] (an hour: ``dt³`` terms of the process noise stay finite)
MAX_DT = 3600.0

#: array kinds :func:`as_array` converts (signed/unsigned integers, floats, objects such
#: as Python numbers); booleans, complex numbers, strings and dates are rejected
_NUMERIC_KINDS = frozenset("iufO")


def as_array(
    name: str,
    value: ArrayLike,
    shape: Sequence[int | None] | None = None,
    bound: float | None = None,
) -> FloatArray:
    """Return ``value`` as a new finite float64 array, checking its shape (and magnitude).

    ``shape`` entries that are ``None`` match any size. Raises :class:`InputError`
    naming ``name`` when the value is not numeric (booleans, complex numbers and
    strings are not), has the wrong shape, is not finite, or (with ``bound``)
    has an entry beyond ``±bound``. The result is always a writable copy, so
    callers' arrays (read-only ones included) are never aliased or mutated.
    """
    try:
        raw = value if isinstance(value, np.ndarray) else np.asarray(value)
        if raw.dtype.kind not in _NUMERIC_KINDS:
            raise TypeError(f"dtype {raw.dtype}")
        arr = np.array(raw, dtype=np.float64, copy=True)
    except OverflowError:  # a Python integer beyond the float range, e.g. 10**400
        raise InputError(f"{name} must be finite, got a number too large for a float") from None
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be numeric, got {_short(value)}") from exc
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
    if bound is not None:
        check_bound(name, arr, bound)
    return arr


def check_bound(name: str, arr: FloatArray, bound: float) -> None:
    """Raise :class:`InputError` naming ``name`` when the finite ``arr`` exceeds ``±bound``."""
    if arr.size and np.abs(arr).max() > bound:
        big = tuple(int(i) for i in np.argwhere(np.abs(arr) > bound)[0])
        raise InputError(f"{name} must be within ±{bound:g}, got {arr[big]:g} at index {big}")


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
    big = np.abs(covs).max(axis=(-1, -2))
    scale = np.maximum(1.0, big)
    bad = asym > tol * scale
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"{name}{list(idx)} must be symmetric, got {covs[idx].tolist()}")
    # the determinant of the matrix divided by its largest entry: a·d − b² of 1e200
    # entries overflows to inf − inf = NaN, which no comparison catches
    unit = covs / np.where(big > 0, big, 1.0)[..., None, None]
    a, b, d = unit[..., 0, 0], unit[..., 0, 1], unit[..., 1, 1]
    det = a * d - b * b
    rel = tol * scale / np.where(big > 0, big, 1.0)  # the same tolerance, relative to big
    bad = (a < -rel) | (d < -rel) | (det < -rel * np.maximum(1.0, rel))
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
    # eigenvalues of the matrices divided by their largest entry (no overflow near
    # 1.8e308), scaled back for the check and the message
    big = np.abs(flat).max(axis=1, initial=0.0)
    div = np.where(big > 0, big, 1.0)
    unit = mats.reshape(-1, n, n) / div[:, None, None]
    unit = 0.5 * (unit + np.swapaxes(unit, -1, -2))
    low = np.linalg.eigvalsh(unit)[:, 0] * div  # ascending order
    bad = low < -tol * scale
    if bad.any():
        k = int(np.argmax(bad))
        idx = np.unravel_index(k, lead)
        raise InputError(
            f"{name}{[int(i) for i in idx]} must be positive semidefinite, "
            f"smallest eigenvalue {low[k]:.3g}"
        )


def positive(name: str, value: float, high: float = float("inf")) -> float:
    """``value`` as float; :class:`ConfigError` unless finite, > 0 and <= ``high``."""
    v = _finite(name, value)
    if not v > 0:
        raise ConfigError(f"{name} must be > 0, got {value!r}")
    if v > high:
        raise ConfigError(f"{name} must be <= {high:g}, got {value!r}")
    return v


def nonnegative(name: str, value: float, high: float = float("inf")) -> float:
    """``value`` as float; :class:`ConfigError` unless finite, >= 0 and <= ``high``."""
    v = _finite(name, value)
    if v < 0:
        raise ConfigError(f"{name} must be >= 0, got {value!r}")
    if v > high:
        raise ConfigError(f"{name} must be <= {high:g}, got {value!r}")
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
    try:
        v = float(value)
    except OverflowError:  # an integer beyond the float range, e.g. 10**400
        raise ConfigError(f"{name} must be finite, got {_short(value)}") from None
    if not np.isfinite(v):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    return v


def _short(value: object) -> str:
    """``repr(value)``, cut to 60 characters (a 400-digit integer stays readable)."""
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:28]}...{text[-28:]} ({len(text)} characters)"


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


def bounds_pair(
    name: str, value: Sequence[float], limit: float = float("inf")
) -> tuple[float, float]:
    """Validate a ``(low, high)`` pair, ``low <= high``, both within ``±limit``; returns floats."""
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
    if max(abs(lo), abs(hi)) > limit:
        raise ConfigError(f"{name} must be within ±{limit:g}, got {value!r}")
    return lo, hi


#: largest integer a count field accepts unless it sets its own bound: beyond it an
#: array of that many elements cannot be allocated on any machine
MAX_INT = 2**53


def positive_int(name: str, value: int, high: int = MAX_INT) -> int:
    """Validate an integer in ``[1, high]`` (booleans are not integers here); returns an ``int``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ConfigError(f"{name} must be a positive integer, got {_short(value)}")
    if value > high:
        raise ConfigError(f"{name} must be <= {high}, got {_short(value)}")
    return int(value)


def nonnegative_int(name: str, value: int, high: int = MAX_INT) -> int:
    """Validate an integer in ``[0, high]`` (booleans are not integers here); returns an ``int``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise ConfigError(f"{name} must be an integer >= 0, got {_short(value)}")
    if value > high:
        raise ConfigError(f"{name} must be <= {high}, got {_short(value)}")
    return int(value)
