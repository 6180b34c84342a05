"""A time limit for a solver that only takes an iteration cap (ProxQP).

The planner hands every backend with a ``set_time_limit(seconds)`` method the
time left in its budget before each solve
(:class:`~sqpnav.planner.solve.GuardedBackend`). OSQP and Clarabel take that
limit themselves; ProxQP has no time limit, only ``max_iter`` (its outer
iterations). :class:`IterationCap` turns the limit into an iteration cap from
the measured time per iteration of the session's previous solves (a decaying
maximum, so one slow solve makes the next caps careful), and a solve stopped
by such a cap reports :attr:`~sqpnav.solvers.status.SolveStatus.TIME_LIMIT`, as
OSQP's and Clarabel's do: no solution, the planner's fallback, no session reset.

ProxQP's iterations are expensive on the planner's QPs (a cold solve's first
outer iteration alone took about 100 ms of CPU at N = 25, M = 10 on the shared
2-core VM, a warm solve 5–25 ms): under a 20 ms budget it mostly returns
``TIME_LIMIT`` and the planner falls back (``docs/planner.md``, "Deadline per
backend"). PIQP keeps its fixed cap: its solves take 1–2 ms there, and a
cap from the time left would cut the first QP of a plan on a loaded machine
(where the planner's design lets the first QP run).
"""

from __future__ import annotations

import math

from sqpnav.solvers.status import QPResult, SolveStatus

__all__ = ["IterationCap"]


class IterationCap:
    """An iteration cap for the next solve from a time limit and the measured time per iteration.

    Solves are of two kinds, measured apart: ``"setup"`` (the workspace is
    built, or re-initialized for a cold start) and ``"update"`` (values updated
    in a kept workspace, warm-started where the solver takes it); ProxQP's first
    iteration after an ``init`` costs several times a warm one.

    Parameters
    ----------
    cap : int
        The configured ``max_iter`` (never exceeded; the sessions set it from
        their solver's settings at setup).
    decay : float
        In (0, 1]: per solve, factor of the per-iteration estimate toward a
        smaller measurement.
    safety : float
        ≥ 1: the cap assumes iterations ``safety`` times as long as estimated
        (ProxQP's outer iterations vary by a factor of about 2 within a solve,
        with their number of inner iterations).

    Attributes
    ----------
    limit : float or None
        Time limit [s] of the next solves (``None``: none).
    per_iteration : dict of str to float
        Estimated time of one iteration [s] per kind of solve (0 until one was
        measured: the first solve of a kind runs with ``cap``).
    """

    __slots__ = ("cap", "decay", "limit", "per_iteration", "safety")

    KINDS = ("setup", "update")

    def __init__(self, cap: int, decay: float = 0.9, safety: float = 1.0) -> None:
        self.cap = max(int(cap), 1)
        self.decay = float(decay)
        self.safety = max(float(safety), 1.0)
        self.limit: float | None = None
        self.per_iteration = dict.fromkeys(self.KINDS, 0.0)

    def reset(self) -> None:
        """Forget the limit and the measurements (a new session's state)."""
        self.limit = None
        self.per_iteration = dict.fromkeys(self.KINDS, 0.0)

    def set_limit(self, seconds: float | None) -> None:
        """Time limit [s] of the next solves (``None``: only the configured cap)."""
        self.limit = None if seconds is None else max(float(seconds), 0.0)

    def iterations(self, kind: str, spent: float = 0.0) -> int:
        """``max_iter`` for the next solve of ``kind``, ``spent`` [s] of the limit already used.

        ``cap`` without a limit or before a measurement of ``kind``, else
        ``⌊(limit − spent) / (safety·per_iteration)⌋`` capped at ``cap``; 0 when
        not one iteration fits (the solve should not run).
        """
        per = self.per_iteration[kind] * self.safety
        if self.limit is None or per <= 0.0:
            return self.cap
        room = (self.limit - spent) / per
        if not math.isfinite(room):
            return self.cap
        return int(min(self.cap, max(0, math.floor(room))))

    def record(self, kind: str, seconds: float, iterations: int | None) -> None:
        """A solve of ``kind`` took ``seconds`` [s] for ``iterations`` iterations."""
        if iterations is None or iterations <= 0 or not math.isfinite(seconds):
            return
        per = max(float(seconds), 0.0) / int(iterations)
        self.per_iteration[kind] = max(per, self.decay * self.per_iteration[kind])

    def status(self, status: SolveStatus, used_cap: int) -> SolveStatus:
        """``TIME_LIMIT`` for a solve stopped by a cap below the configured one, else ``status``."""
        if status is SolveStatus.MAX_ITERATIONS and used_cap < self.cap:
            return SolveStatus.TIME_LIMIT
        return status

    def skipped(self, solver: str, kind: str, setup_ms: float = 0.0) -> QPResult:
        """The result of a solve not run because not one iteration fits in the limit."""
        per = self.per_iteration[kind] * 1e3
        return QPResult(
            None,
            SolveStatus.TIME_LIMIT,
            solver,
            iterations=0,
            setup_ms=setup_ms,
            raw_status=f"time limit: not run (one {kind} iteration takes about {per:.3g} ms)",
        )
