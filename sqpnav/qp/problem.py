"""The QP of one SQP iteration, in a solver-neutral form."""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sp

from sqpnav import kernels
from sqpnav.errors import InputError
from sqpnav.kernels import csc_arrays, plain
from sqpnav.kernels.checks import assembled_values_ok, csc_product
from sqpnav.qp.layout import QPLayout

__all__ = ["QuadraticProgram", "read_only", "writeable"]


@dataclass(frozen=True, eq=False)
class QuadraticProgram:
    """A convex QP in the planner's variable layout.

    ``min ½ zᵀ P z + qᵀ z + constant`` subject to::

        A z = b                    (dynamics, n_eq rows)
        c_lower ≤ C z ≤ c_upper    (chance + rate rows; ±inf where one-sided)
        lb ≤ z ≤ ub                (control bounds, σ ≥ 0; ±inf where free)

    All matrices are ``scipy.sparse.csc_matrix`` with a sparsity pattern that
    depends only on the :class:`QPLayout` (explicit zeros kept), so solver
    sessions can update values in place. ``P`` is stored in full (symmetric).
    The builder shares its constant ``P``, ``lb`` and ``ub`` between QPs as
    read-only arrays (see :func:`read_only`); pass :func:`writeable` copies to
    bindings that refuse read-only memory. The index arrays (``indices``,
    ``indptr``) of ``A`` and ``C`` are shared by every QP of one builder and
    stay writeable for those bindings: treat them as read-only (copy the
    matrix before changing its structure).
    ``constant`` makes ``objective(z)`` equal the planner cost of
    :class:`~sqpnav.config.CostWeights`.

    Construction (``dataclasses.replace`` included) validates the fields (see
    :meth:`validate`), so that no backend is handed a malformed QP: a wrongly
    sized vector reaching a solver's C++ code can crash the process. The
    builder's QPs (:meth:`assembled`) are validated once, by the backend,
    right before the solve.
    """

    P: sp.csc_matrix
    q: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    C: sp.csc_matrix
    c_lower: np.ndarray
    c_upper: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    layout: QPLayout
    constant: float = 0.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("P", "A", "C"):
            set_(self, name, _csc(name, getattr(self, name)))
        for name in _VECTORS:
            set_(self, name, _float_vector(name, getattr(self, name)))
        if isinstance(self.constant, bool) or not isinstance(
            self.constant, int | float | np.number
        ):
            raise InputError(f"QuadraticProgram.constant must be a number, got {self.constant!r}")
        if not np.isfinite(self.constant):
            raise InputError(f"QuadraticProgram.constant must be finite, got {self.constant!r}")
        set_(self, "constant", float(self.constant))
        self.validate()

    def validate(self) -> None:
        """Check shapes, dtypes and values; raise :class:`~sqpnav.errors.InputError` if malformed.

        ``P`` (n, n), ``A`` (n_eq, n), ``C`` (m, n) CSC float64 with finite
        data; ``q`` (n,), ``b`` (n_eq,), ``c_lower`` / ``c_upper`` (m,),
        ``lb`` / ``ub`` (n,) float64; ``q`` and ``b`` finite; bounds without
        NaN and without a lower side of ``+inf`` or an upper side of ``−inf``;
        ``n`` equal to ``layout.n_variables``; ``P`` symmetric with a
        non-negative diagonal (a necessary condition for convexity). Called on
        construction and by every backend before a solve (values written into
        the arrays in place are checked again; O(nnz), a few µs at N = 25).

        A QP of :meth:`assembled` whose shared ``P`` and bounds passed once has its
        values checked by the compiled tests of :mod:`sqpnav.kernels.checks` (its
        types and shapes hold by construction); when one fails, the checks below
        run and name the bad entry.
        """
        if self.__dict__.get("_assembled") and kernels.ENABLED and self._assembled_values_ok():
            return
        for name in ("P", "A", "C", *_VECTORS):
            value = getattr(self, name)
            check = _csc if name in ("P", "A", "C") else _float_vector
            if check(name, value) is not value:
                raise InputError(f"QuadraticProgram.{name} must be float64, got {value.dtype}")
        if not isinstance(self.layout, QPLayout):
            raise InputError(
                f"QuadraticProgram.layout must be a QPLayout, got {type(self.layout).__name__}"
            )
        n = self.q.shape[0]
        if n != self.layout.n_variables:
            raise InputError(
                f"QuadraticProgram.q must have shape ({self.layout.n_variables},) for its "
                f"layout, got {self.q.shape}"
            )
        n_eq, m = self.A.shape[0], self.C.shape[0]
        want = {
            "P": (n, n),
            "A": (n_eq, n),
            "C": (m, n),
            "b": (n_eq,),
            "c_lower": (m,),
            "c_upper": (m,),
            "lb": (n,),
            "ub": (n,),
        }
        for name, shape in want.items():
            have = getattr(self, name).shape
            if have != shape:
                raise InputError(f"QuadraticProgram.{name} must have shape {shape}, got {have}")
        for name in ("P", "A", "C"):
            mat = getattr(self, name)
            if not _known(mat) and not np.isfinite(mat.data).all():
                raise InputError(f"QuadraticProgram.{name} must have finite entries")
        for name in ("q", "b"):
            v = getattr(self, name)
            if not _known(v) and not np.isfinite(v).all():
                i = int(np.flatnonzero(~np.isfinite(v))[0])
                raise InputError(f"QuadraticProgram.{name}[{i}] must be finite, got {v[i]}")
        # a lower side must be < +inf and an upper side > −inf (NaN fails both)
        for name, lower in (("c_lower", True), ("c_upper", False), ("lb", True), ("ub", False)):
            v = getattr(self, name)
            if _known(v):
                continue
            ok = v < np.inf if lower else v > -np.inf
            if not ok.all():
                i = int(np.flatnonzero(~ok)[0])
                raise InputError(
                    f"QuadraticProgram.{name}[{i}] must be a number or "
                    f"{'-' if lower else '+'}inf, got {v[i]}"
                )
        for v in (self.lb, self.ub):
            _remember(v)
        _check_P(self.P)

    def _assembled_values_ok(self) -> bool:
        """The value checks of :meth:`validate` for a QP of :meth:`assembled`, compiled."""
        f8 = np.float64
        A, C = self.A, self.C
        return bool(
            A.data.dtype == f8
            and C.data.dtype == f8
            and self.q.dtype == f8
            and self.b.dtype == f8
            and self.c_lower.dtype == f8
            and self.c_upper.dtype == f8
            and _known(self.P)
            and _known(self.lb)
            and _known(self.ub)
            and assembled_values_ok(
                plain(A.data),
                plain(C.data),
                plain(self.q),
                plain(self.b),
                plain(self.c_lower),
                plain(self.c_upper),
            )
        )

    @classmethod
    def assembled(cls, **fields: Any) -> QuadraticProgram:
        """A QP from fields that are float64 CSC matrices and vectors of consistent shapes.

        For :class:`~sqpnav.qp.QPBuilder`, whose patterns and arrays have those
        types and shapes by construction: the checks of construction are left to
        the one before the solve (every backend calls :meth:`validate`, through
        :func:`~sqpnav.solvers.base.check_qp`, which also catches non-finite
        values), instead of running twice per QP (≈50 µs at N = 25, M = 10).
        ``fields`` are those of the class (``constant`` a float, default 0).
        """
        qp = object.__new__(cls)
        set_ = object.__setattr__
        for name in _FIELDS:
            set_(qp, name, fields.pop(name))
        set_(qp, "constant", float(fields.pop("constant", 0.0)))
        qp.__dict__["_assembled"] = True  # (not a field: replace() gives a checked QP)
        if fields:
            raise TypeError(f"unexpected QuadraticProgram fields {sorted(fields)}")
        return qp

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.q.size)

    def objective(self, z: np.ndarray) -> float:
        """Objective value ``½ zᵀPz + qᵀz + constant`` at ``z``.

        With the compiled kernels, ``P z`` of a float64 vector ``z`` (n,) is
        :func:`~sqpnav.kernels.checks.csc_product` (scipy's product, summed in the
        same order: the same value), the dot products numpy's.
        """
        P = self.P
        if (
            kernels.ENABLED
            and isinstance(z, np.ndarray)
            and z.dtype == np.float64
            and z.shape == (P.shape[1],)
        ):
            pz = np.empty(P.shape[0])
            csc_product(*csc_arrays(P), plain(z), pz)
        else:
            pz = P @ z
        return self.objective_from_product(z, pz)

    def objective_from_product(self, z: np.ndarray, pz: np.ndarray) -> float:
        """:meth:`objective` at ``z`` (n,) given ``pz = P z`` (n,): ``½ zᵀ(Pz) + qᵀz + c``."""
        return float(0.5 * z @ pz + self.q @ z + self.constant)

    def primal_residual(self, z: np.ndarray) -> float:
        """Max-norm violation of all constraints at ``z``."""
        r_eq = np.abs(self.A @ z - self.b).max(initial=0.0)
        cz = self.C @ z
        r_in = np.maximum(self.c_lower - cz, cz - self.c_upper).max(initial=0.0)
        r_box = np.maximum(self.lb - z, z - self.ub).max(initial=0.0)
        return float(max(r_eq, r_in, r_box, 0.0))

    def stacked(self) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
        """All constraints as one OSQP-style ``l ≤ K z ≤ u`` (equalities, C, identity)."""
        K = sp.vstack([self.A, self.C, sp.identity(self.n, format="csc")], format="csc")
        lo = np.concatenate([self.b, self.c_lower, self.lb])
        hi = np.concatenate([self.b, self.c_upper, self.ub])
        return K, lo, hi

    def to_qpsolvers(self) -> qpsolvers.Problem:
        """The QP as a :class:`qpsolvers.Problem` (``G z ≤ h`` from the finite sides of ``C``).

        The constant term is dropped (qpsolvers has none); infinite bounds are
        passed as ``±inf`` in ``lb``/``ub``.
        """
        up = np.isfinite(self.c_upper)
        lo = np.isfinite(self.c_lower)
        G = sp.vstack([self.C[up], -self.C[lo]], format="csc")
        h = np.concatenate([self.c_upper[up], -self.c_lower[lo]])
        return qpsolvers.Problem(
            P=writeable(self.P),
            q=self.q,
            G=G,
            h=h,
            A=self.A,
            b=self.b,
            lb=writeable(self.lb),
            ub=writeable(self.ub),
        )


def read_only(value: Any) -> bool:
    """Whether an array (or a sparse matrix's ``data``) is read-only.

    A session may skip re-sending such an array when it is the very object of
    the previous QP: its values cannot have changed.
    """
    data = value.data if sp.issparse(value) else value
    return not data.flags.writeable


def writeable(value: Any) -> Any:
    """``value`` itself when writeable, else a copy (arrays and sparse matrices).

    Some bindings (PIQP, ProxSuite) refuse read-only arrays.
    """
    return value.copy() if read_only(value) else value


_VECTORS = ("q", "b", "c_lower", "c_upper", "lb", "ub")
_FIELDS = ("P", "q", "A", "b", "C", "c_lower", "c_upper", "lb", "ub", "layout")

#: read-only arrays and matrices already checked (their values cannot change): the
#: builder shares its constant ``P``, ``lb`` and ``ub`` between QPs
_CHECKED: dict[int, weakref.ref[Any]] = {}


def _known(value: Any) -> bool:
    """Whether ``value`` is a read-only array or matrix that passed its checks already."""
    ref = _CHECKED.get(id(value))
    return ref is not None and ref() is value


def _remember(value: Any) -> None:
    """Remember a checked ``value`` when it is read-only."""
    if read_only(value) and not _known(value):
        key = id(value)
        _CHECKED[key] = weakref.ref(value, lambda _ref: _CHECKED.pop(key, None))


def _csc(name: str, value: Any) -> Any:
    """``value`` as a float64 CSC matrix (itself when it already is one)."""
    if not sp.issparse(value) or value.format != "csc":
        raise InputError(
            f"QuadraticProgram.{name} must be a scipy.sparse CSC matrix, got {type(value).__name__}"
        )
    if value.dtype != np.float64:
        if value.dtype.kind not in "iuf":
            raise InputError(f"QuadraticProgram.{name} must be real, got dtype {value.dtype}")
        value = value.astype(np.float64)
    if value.ndim != 2:
        raise InputError(f"QuadraticProgram.{name} must be 2-D, got shape {value.shape}")
    return value


def _float_vector(name: str, value: Any) -> np.ndarray:
    """``value`` as a float64 numpy vector (itself when it already is one)."""
    if not isinstance(value, np.ndarray):
        raise InputError(
            f"QuadraticProgram.{name} must be a numpy array, got {type(value).__name__}"
        )
    if value.dtype != np.float64:
        if value.dtype.kind not in "iuf":
            raise InputError(f"QuadraticProgram.{name} must be real, got dtype {value.dtype}")
        value = value.astype(np.float64)
    if value.ndim != 1:
        raise InputError(f"QuadraticProgram.{name} must be 1-D, got shape {value.shape}")
    return value


def _check_P(P: Any) -> None:
    """``P`` symmetric with a non-negative diagonal (read-only ones checked once)."""
    if _known(P):
        return
    d = P.diagonal()
    if (d < 0).any():
        i = int(np.flatnonzero(d < 0)[0])
        raise InputError(
            f"QuadraticProgram.P must be positive semidefinite, got P[{i}, {i}] = {d[i]}"
        )
    asym = abs(P - P.T)
    scale = max(1.0, float(abs(P).max()))
    if asym.nnz and float(asym.max()) > 1e-9 * scale:
        raise InputError("QuadraticProgram.P must be symmetric (it is stored in full)")
    _remember(P)
