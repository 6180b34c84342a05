"""The backend protocol every solver module implements."""

from __future__ import annotations

from typing import Protocol

import numpy as np

from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.status import QPResult, SolveStatus

__all__ = ["SolverBackend", "WarmStart", "map_status_text"]


class WarmStart:
    """Primal/dual guesses for a solve (any may be ``None``).

    ``z`` (n,), ``y_eq`` (n_eq,), ``y_ineq`` (n_ineq,), ``y_box`` (n,), in the
    conventions of :class:`~sqpnav.solvers.status.QPResult`.
    """

    __slots__ = ("y_box", "y_eq", "y_ineq", "z")

    def __init__(
        self,
        z: np.ndarray | None = None,
        y_eq: np.ndarray | None = None,
        y_ineq: np.ndarray | None = None,
        y_box: np.ndarray | None = None,
    ) -> None:
        self.z, self.y_eq, self.y_ineq, self.y_box = z, y_eq, y_ineq, y_box


class SolverBackend(Protocol):
    """Solves :class:`~sqpnav.qp.QuadraticProgram` instances.

    A *session* backend keeps a workspace between calls for QPs of the same
    pattern; a *one-shot* backend builds the solver every call.
    """

    name: str
    persistent: bool

    def solve(self, qp: QuadraticProgram, warm: WarmStart | None = None) -> QPResult:
        """Solve ``qp``; never raises for solver failures (they become a status)."""
        ...

    def reset(self) -> None:
        """Forget any kept workspace (the next solve builds it anew)."""
        ...


def map_status_text(text: str, found: bool) -> SolveStatus:
    """Map a solver's status text to :class:`SolveStatus` (used by several backends)."""
    t = text.lower().replace("_", " ")
    if "inaccurate" in t or "almost" in t or "reduced accuracy" in t:
        return SolveStatus.SOLVED_INACCURATE
    if "dual infeasible" in t or "unbounded" in t:
        return SolveStatus.DUAL_INFEASIBLE
    if "primal infeasible" in t or "infeasible" in t:
        return SolveStatus.PRIMAL_INFEASIBLE
    if "max" in t and "iter" in t:
        return SolveStatus.MAX_ITERATIONS
    if "time" in t and "limit" in t:
        return SolveStatus.TIME_LIMIT
    if "solved" in t or "optimal" in t or t.strip() == "success":
        return SolveStatus.SOLVED
    if "numer" in t or "error" in t or "nan" in t:
        return SolveStatus.NUMERICAL_ERROR
    return SolveStatus.SOLVED if found else SolveStatus.UNKNOWN
