"""The QP of one SQP iteration, in a solver-neutral form."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import qpsolvers
import scipy.sparse as sp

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

    @property
    def n(self) -> int:
        """Number of variables."""
        return int(self.q.size)

    def objective(self, z: np.ndarray) -> float:
        """Objective value ``½ zᵀPz + qᵀz + constant`` at ``z``."""
        return float(0.5 * z @ (self.P @ z) + self.q @ z + self.constant)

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
