"""The SQP solve of one planning step, shielded from solver failures.

:class:`GuardedBackend` turns every backend failure into a status and verifies
every solution before SQP uses it;
:func:`solve_from` runs SQP (:func:`~sqpnav.sqp.run_sqp`) from one initial
nominal; :func:`better` ranks two runs.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import replace
from typing import Any

import numpy as np

from sqpnav.config import PlannerConfig
from sqpnav.models.base import DynamicsModel
from sqpnav.planner.deadline import Deadline
from sqpnav.qp.builder import QPBuilder
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.base import WarmStart
from sqpnav.solvers.inexact import inexact_solution
from sqpnav.solvers.status import QPResult, SolveStatus
from sqpnav.solvers.tolerances import PRESETS
from sqpnav.solvers.verification import VERIFICATION_FACTOR, finite_vector
from sqpnav.sqp import ConstraintData, SQPOutcome, run_sqp

__all__ = ["GuardedBackend", "better", "solve_from", "verification_tolerance"]


class GuardedBackend:
    """Calls ``backend.solve`` and verifies what it returns before anything uses it.

    An exception from the backend becomes a ``NUMERICAL_ERROR`` result (and the
    backend is reset). A result that claims success (``SolveStatus.ok``) is
    checked by :meth:`~sqpnav.solvers.status.QPResult.verify` — a finite float64
    solution of the right size, primal residuals of every row group within
    ``tolerance`` (relative), a finite objective —; one that fails, or that is
    not a :class:`QPResult` with a :class:`SolveStatus`, becomes a ``REJECTED``
    result without a solution, whatever status the backend reported. A failed
    result keeps its status, and its arrays only where they are finite float64
    vectors of the right size (they may serve as a warm start). Verified
    results pass through as they are (same object), so the planner's numbers
    do not change.

    Parameters
    ----------
    backend : SolverBackend
        Any object with ``solve(qp, warm)`` and ``reset()`` (``name`` and
        ``persistent`` optional).
    tolerance : float
        Relative primal tolerance of the check (see :func:`verification_tolerance`).
    deadline : Deadline, optional
        The plan's deadline: before every solve, a backend with
        ``set_time_limit(seconds)`` (OSQP, Clarabel) gets the time left
        (:meth:`~sqpnav.planner.deadline.Deadline.solver_limit`), and a solve
        that used its limit up is measured against it
        (:meth:`~sqpnav.planner.deadline.Deadline.solve_overran`); after it, a
        deadline clock with ``charge_solve(qp, result)``
        (:class:`~sqpnav.planner.work_clock.WorkClock`) is charged the solve's work.

    Attributes
    ----------
    errors : list of str
        Why each failed solve failed (exception text, rejection, status), in order.
    verify_s : float
        Time spent in the checks [s].
    """

    __slots__ = (
        "backend",
        "charge_solve",
        "deadline",
        "errors",
        "name",
        "persistent",
        "set_time_limit",
        "tolerance",
        "verify_s",
    )

    def __init__(self, backend: object, tolerance: float, deadline: Deadline | None = None) -> None:
        self.backend = backend
        self.tolerance = float(tolerance)
        self.deadline = deadline if deadline is not None and deadline.budget is not None else None
        self.set_time_limit = getattr(backend, "set_time_limit", None)
        # a clock of estimated work (sqpnav.planner.work_clock) is charged every solve
        self.charge_solve = (
            getattr(self.deadline.clock, "charge_solve", None)
            if self.deadline is not None
            else None
        )
        self.name: str = str(getattr(backend, "name", type(backend).__name__))
        self.persistent: bool = bool(getattr(backend, "persistent", False))
        self.errors: list[str] = []
        self.verify_s = 0.0

    def solve(self, qp: QuadraticProgram, warm: WarmStart | None = None) -> QPResult:
        """``backend.solve(qp, warm)`` when verified, else a failed result saying why."""
        try:
            deadline = self.deadline
            limit = None
            if deadline is not None and self.set_time_limit is not None:
                limit = deadline.solver_limit()
                if limit is not None:
                    self.set_time_limit(limit)
            t_solve = deadline.now() if limit is not None and deadline is not None else 0.0
            res = self.backend.solve(qp, warm)  # type: ignore[attr-defined]
            if self.charge_solve is not None:
                self.charge_solve(qp, res)
            if deadline is not None:
                deadline.solve_returned()
                if limit is not None:  # a solve that used its limit up: how far past it
                    took = deadline.now() - t_solve
                    if took >= limit or getattr(res, "status", None) is SolveStatus.TIME_LIMIT:
                        deadline.solve_overran(took, limit)
        except Exception as exc:  # a solver failure is a status, never a crash
            self.reset()
            out = QPResult.crashed(self.name, exc)
            self.errors.append(out.raw_status)
            return out
        if not isinstance(res, QPResult):
            return self._rejected(f"backend returned {type(res).__name__}, not a QPResult")
        t0 = time.perf_counter()
        if self.deadline is not None and res.status is SolveStatus.TIME_LIMIT:
            res = self._inexact(res, qp)
        why = res.verify_objective(qp, self.tolerance)
        self.verify_s += time.perf_counter() - t0
        if not why:
            return res if _well_formed_duals(res, qp) else replace(res, **_clean_duals(res, qp))
        raw = res.raw_status if isinstance(res.raw_status, str) else ""
        if isinstance(res.status, SolveStatus) and not res.status.ok:  # a failure, as it is
            self.errors.append(raw or res.status.value)
            z = res.z if _vector_or_none(res.z, qp.n) else None
            if z is res.z and _well_formed_duals(res, qp):
                return res
            return replace(res, z=z, **_clean_duals(res, qp))
        status = res.status.value if isinstance(res.status, SolveStatus) else repr(res.status)
        return self._rejected(f"{raw or status} with {why}", res.iterations)

    def _inexact(self, res: QPResult, qp: QuadraticProgram) -> QPResult:
        """A time-limited iterate as an inexact solution when the rule allows it.

        :func:`~sqpnav.solvers.inexact.inexact_solution` (bounds and slacks
        completed, every row group within :attr:`tolerance`); the deadline
        records ``"qp_time_limit"``. Else ``res`` as it is.
        """
        out = inexact_solution(res, qp, self.tolerance)
        if out is None:
            return res
        assert self.deadline is not None
        self.deadline.skip("qp_time_limit")
        return out

    def _rejected(self, why: str, iterations: object = None) -> QPResult:
        self.errors.append(why)
        return QPResult(
            None,
            SolveStatus.REJECTED,
            self.name,
            iterations=iterations if isinstance(iterations, int) else None,
            raw_status=why,
        )

    def reset(self) -> None:
        """``backend.reset()``; a backend that raises there is left as it is."""
        with contextlib.suppress(Exception):  # a broken backend must not break the fallback
            self.backend.reset()  # type: ignore[attr-defined]


def verification_tolerance(config: PlannerConfig) -> float:
    """The relative primal tolerance every QP solution is checked against.

    :data:`~sqpnav.solvers.verification.VERIFICATION_FACTOR` times the ε of
    ``config.tolerance`` (see ``docs/solvers.md``, "Verification of every solution").
    """
    return VERIFICATION_FACTOR * PRESETS[config.tolerance]


def _vector_or_none(v: object, n: int) -> bool:
    """Whether ``v`` is ``None`` or a finite float64 vector of shape (n,)."""
    return v is None or finite_vector(v, n)


def _dual_sizes(qp: QuadraticProgram) -> dict[str, int]:
    return {"y_eq": qp.A.shape[0], "y_ineq": qp.C.shape[0], "y_box": qp.n}


def _well_formed_duals(res: QPResult, qp: QuadraticProgram) -> bool:
    return (
        _vector_or_none(res.y_eq, qp.A.shape[0])
        and _vector_or_none(res.y_ineq, qp.C.shape[0])
        and _vector_or_none(res.y_box, qp.q.shape[0])
    )


def _clean_duals(res: QPResult, qp: QuadraticProgram) -> dict[str, Any]:
    """The multipliers of ``res`` that are well-formed (the others ``None``)."""
    return {
        k: (getattr(res, k) if _vector_or_none(getattr(res, k), n) else None)
        for k, n in _dual_sizes(qp).items()
    }


def solve_from(
    nominal_controls: np.ndarray,
    x0: np.ndarray,
    obstacles: ConstraintData,
    reference: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    model: DynamicsModel,
    config: PlannerConfig,
    builder: QPBuilder,
    backend: object,
    warm: WarmStart | None,
    deadline: Deadline | None = None,
    *,
    heading: float | None = None,
) -> SQPOutcome:
    """Run SQP from ``nominal_controls`` (N, 2) through the guarded ``backend``.

    ``backend`` is used as it is when it is a :class:`GuardedBackend` (so one
    planning step collects every failure), else wrapped in one.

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
    model : DynamicsModel
    config : PlannerConfig
    builder : QPBuilder
    backend : GuardedBackend or SolverBackend
    warm : WarmStart or None
        Warm start for the first QP.
    deadline : Deadline, optional
        The plan's deadline (further SQP iterations run only while they fit).
    heading : float, optional
        The heading term's target [rad] (default:
        :func:`~sqpnav.sqp.heading_reference` of ``x0``, ``goal``, ``reference``).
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
        (
            backend
            if isinstance(backend, GuardedBackend)
            else GuardedBackend(backend, verification_tolerance(config))
        ),
        config.sqp,
        config.max_iterations,
        warm,
        deadline if deadline is not None and deadline.budget is not None else None,
        heading=heading,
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
