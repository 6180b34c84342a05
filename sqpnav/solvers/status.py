"""Solver-neutral QP status and result types."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING

import numpy as np

from sqpnav.solvers.verification import (
    Residuals,
    check_solution,
    checked_objective,
    finite_vector,
    solution_residuals,
)

if TYPE_CHECKING:
    from sqpnav.qp.problem import QuadraticProgram

__all__ = ["QPResult", "SolveStatus"]


class SolveStatus(Enum):
    """Outcome of one QP solve, mapped from each backend's own status."""

    SOLVED = "solved"
    SOLVED_INACCURATE = "solved_inaccurate"
    PRIMAL_INFEASIBLE = "primal_infeasible"
    DUAL_INFEASIBLE = "dual_infeasible"
    MAX_ITERATIONS = "max_iterations"
    TIME_LIMIT = "time_limit"
    NUMERICAL_ERROR = "numerical_error"
    UNKNOWN = "unknown"
    #: the backend returned a solution that failed sqpnav's verification
    #: (:meth:`QPResult.verify`): wrong type, size or dtype, non-finite, or primal
    #: residuals beyond the tolerance, whatever status the backend reported
    REJECTED = "rejected"

    @property
    def ok(self) -> bool:
        """Whether the solution can be used (solved, possibly to lower accuracy)."""
        return self in (SolveStatus.SOLVED, SolveStatus.SOLVED_INACCURATE)


@dataclass
class QPResult:
    """Result of one QP solve.

    Attributes
    ----------
    z : ndarray (n,) or None
        Primal solution (``None`` when the solver returned nothing usable).
    status : SolveStatus
    solver : str
    iterations : int or None
    setup_ms, solve_ms : float
        Workspace build/update time and solve time [ms].
    y_eq, y_ineq, y_box : ndarray or None
        Dual multipliers of ``A z = b``, of ``C z`` and of the bounds, in the
        sign convention ``∇f + Aᵀy_eq + Cᵀy_ineq + y_box = 0`` when available.
    raw_status : str
        The backend's own status text.
    extras : dict
        Backend-specific details.
    objective : float or None
        ``½ zᵀPz + qᵀz + constant`` of the solved QP at ``z``, when the planner's
        verification (:func:`~sqpnav.solvers.verification.checked_objective`)
        computed it; ``None`` otherwise.

    The residual methods mirror qpsolvers' ``Solution`` (``primal_residual``,
    ``dual_residual``, ``duality_gap``, ``is_optimal``); their definitions are
    in :mod:`sqpnav.solvers.verification`.
    """

    z: np.ndarray | None
    status: SolveStatus
    solver: str
    iterations: int | None = None
    setup_ms: float = 0.0
    solve_ms: float = 0.0
    y_eq: np.ndarray | None = None
    y_ineq: np.ndarray | None = None
    y_box: np.ndarray | None = None
    raw_status: str = ""
    extras: dict = field(default_factory=dict)
    objective: float | None = None

    @classmethod
    def crashed(
        cls, solver: str, exc: BaseException, setup_ms: float = 0.0, solve_ms: float = 0.0
    ) -> QPResult:
        """The result of a solver that raised ``exc``: no solution, ``NUMERICAL_ERROR``."""
        return cls(
            None,
            SolveStatus.NUMERICAL_ERROR,
            solver,
            setup_ms=setup_ms,
            solve_ms=solve_ms,
            raw_status=f"{type(exc).__name__}: {exc}",
        )

    @property
    def usable(self) -> bool:
        """True when ``z`` is finite and the status is solved (possibly inaccurate)."""
        z = self.z
        if not self.status.ok or z is None:
            return False
        if isinstance(z, np.ndarray) and z.ndim == 1 and z.dtype == np.float64:
            return finite_vector(z, z.shape[0])  # compiled with the kernels
        return bool(np.all(np.isfinite(z)))

    def residuals(self, qp: QuadraticProgram) -> Residuals:
        """Primal and dual residuals, duality gap and their scales on ``qp`` (max-norm)."""
        return solution_residuals(qp, self.z, self.y_eq, self.y_ineq, self.y_box)

    def primal_residual(self, qp: QuadraticProgram) -> float:
        """``max(|Az − b|, (l − Cz)⁺, (Cz − u)⁺, (lb − z)⁺, (z − ub)⁺)`` (``inf`` without ``z``)."""
        return self.residuals(qp).primal

    def dual_residual(self, qp: QuadraticProgram) -> float:
        """``‖Pz + q + Aᵀy_eq + Cᵀy_ineq + y_box‖∞`` (``inf`` without multipliers)."""
        return self.residuals(qp).dual

    def duality_gap(self, qp: QuadraticProgram) -> float:
        """``|zᵀPz + qᵀz + bᵀy_eq + Σ (u·y⁺ − l·y⁻)|`` (``inf`` without multipliers)."""
        return self.residuals(qp).gap

    def is_optimal(self, qp: QuadraticProgram, eps: float) -> bool:
        """Whether the status is ``SOLVED`` and all three residuals are within ``eps``.

        Relative to the size of their terms (:meth:`Residuals.within`), where
        qpsolvers' ``is_optimal`` uses an absolute ``eps``; ``SOLVED_INACCURATE``
        does not count (as qpsolvers' ``found``).
        """
        return self.status is SolveStatus.SOLVED and self.residuals(qp).within(eps)

    def verify(self, qp: QuadraticProgram, tolerance: float) -> str:
        """Why this solution must not be used (``""`` when it may); see :func:`check_solution`.

        Fails for a status that is not a :class:`SolveStatus` or not
        :attr:`SolveStatus.ok`, and for a ``z`` that fails :func:`check_solution`.
        """
        if not isinstance(self.status, SolveStatus):
            return f"a status of type {type(self.status).__name__}, not a SolveStatus"
        if not self.status.ok:
            return f"status {self.status.value}"
        return check_solution(qp, self.z, tolerance)

    def verify_objective(self, qp: QuadraticProgram, tolerance: float) -> str:
        """:meth:`verify`, keeping the objective the check computed in :attr:`objective`.

        :attr:`objective` is set when the solution passes (``""``), else left as it is.
        """
        if not isinstance(self.status, SolveStatus):
            return f"a status of type {type(self.status).__name__}, not a SolveStatus"
        if not self.status.ok:
            return f"status {self.status.value}"
        why, obj = checked_objective(qp, self.z, tolerance)
        if not why:
            self.objective = obj
        return why
