"""The SQP solve of one planning step, shielded from solver failures.

:class:`GuardedBackend` turns every backend failure into a status;
:func:`solve_from` runs SQP (:func:`~sqpnav.sqp.run_sqp`) from one initial
nominal; :func:`better` ranks two runs.
"""

from __future__ import annotations

import contextlib

import numpy as np

from sqpnav.config import PlannerConfig
from sqpnav.models.unicycle import Unicycle
from sqpnav.qp.builder import QPBuilder
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.base import WarmStart
from sqpnav.solvers.status import QPResult, SolveStatus
from sqpnav.sqp import ConstraintData, SQPOutcome, run_sqp

__all__ = ["GuardedBackend", "better", "solve_from"]


class GuardedBackend:
    """Calls ``backend.solve`` so that no solver failure escapes a planning step.

    An exception from the backend becomes a ``NUMERICAL_ERROR`` result (and the
    backend is reset); so does a result that claims success with a missing,
    wrongly sized or non-finite solution. Usable results pass through as they
    are (same object), so the planner's numbers do not change.

    Parameters
    ----------
    backend : SolverBackend
        Any object with ``solve(qp, warm)`` and ``reset()`` (``name`` and
        ``persistent`` optional).
    """

    __slots__ = ("backend", "name", "persistent")

    def __init__(self, backend: object) -> None:
        self.backend = backend
        self.name: str = str(getattr(backend, "name", type(backend).__name__))
        self.persistent: bool = bool(getattr(backend, "persistent", False))

    def solve(self, qp: QuadraticProgram, warm: WarmStart | None = None) -> QPResult:
        """``backend.solve(qp, warm)``, or a ``NUMERICAL_ERROR`` result saying what went wrong."""
        try:
            res = self.backend.solve(qp, warm)  # type: ignore[attr-defined]
        except Exception as exc:  # a solver failure is a status, never a crash
            self.reset()
            return QPResult.crashed(self.name, exc)
        if not isinstance(res, QPResult):
            return QPResult(
                None,
                SolveStatus.NUMERICAL_ERROR,
                self.name,
                raw_status=f"backend returned {type(res).__name__}, not a QPResult",
            )
        if res.status.ok:  # claims success: the solution must be there, sized and finite
            z = res.z
            why = ""
            if z is None:
                why = "no solution"
            elif not isinstance(z, np.ndarray) or z.shape != (qp.n,):
                why = f"a solution of shape {np.shape(z)}, expected ({qp.n},)"
            elif not np.isfinite(z).all():
                why = "a non-finite solution"
            if why:
                return QPResult(
                    None,
                    SolveStatus.NUMERICAL_ERROR,
                    res.solver,
                    iterations=res.iterations,
                    setup_ms=res.setup_ms,
                    solve_ms=res.solve_ms,
                    raw_status=f"{res.raw_status or res.status.value} with {why}",
                )
        return res

    def reset(self) -> None:
        """``backend.reset()``; a backend that raises there is left as it is."""
        with contextlib.suppress(Exception):  # a broken backend must not break the fallback
            self.backend.reset()  # type: ignore[attr-defined]


def solve_from(
    nominal_controls: np.ndarray,
    x0: np.ndarray,
    obstacles: ConstraintData,
    reference: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    model: Unicycle,
    config: PlannerConfig,
    builder: QPBuilder,
    backend: object,
    warm: WarmStart | None,
) -> SQPOutcome:
    """Run SQP from ``nominal_controls`` (N, 2) through the guarded ``backend``.

    Parameters
    ----------
    nominal_controls : (N, 2)
        Initial nominal [m/s, rad/s].
    x0 : (3,)
        Current state.
    obstacles : ConstraintData
        The constrained obstacles.
    reference : (N, 2)
        [m].
    goal : (2,)
        [m].
    previous_control : (2,)
        ``u_{−1}`` [m/s, rad/s].
    model : Unicycle
    config : PlannerConfig
    builder : QPBuilder
    backend : SolverBackend
    warm : WarmStart or None
        Warm start for the first QP.
    """
    return run_sqp(
        x0,
        nominal_controls,
        obstacles,
        reference,
        goal,
        previous_control,
        model,
        config.dt,
        builder,
        GuardedBackend(backend),
        config.sqp,
        config.max_iterations,
        warm,
    )


def better(candidate: SQPOutcome, best: SQPOutcome, tol: float) -> bool:
    """Whether ``candidate`` beats ``best``: usable, then constraint-satisfying, then cheaper.

    Among plans that violate a constraint (margin below ``−tol`` [m]) the
    lower merit wins; among plans that meet them all, the lower cost.
    """
    if not candidate.qp_ok:
        return False
    if not best.qp_ok:
        return True
    cf = candidate.margins.min(initial=0.0) >= -tol
    bf = best.margins.min(initial=0.0) >= -tol
    if cf != bf:
        return cf
    return candidate.merit < best.merit if not cf else candidate.cost < best.cost
