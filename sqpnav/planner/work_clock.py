"""A deterministic clock for the time budget: estimated work instead of measured time.

A plan's :class:`~sqpnav.planner.deadline.Deadline` reads its planner's clock. On
:func:`~sqpnav.planner.deadline.wall_clock` or
:func:`~sqpnav.planner.deadline.cpu_clock` the same inputs can give other plans on
another machine, or under another load, whenever the budget binds (an SQP
iteration or an alternative start that fitted on one machine does not on the
other). :class:`WorkClock` makes a benchmark reproducible: its reading advances
only when the planner charges it, by a fixed estimate of each QP solve's work
(:meth:`WorkClock.charge_solve`, called by
:class:`~sqpnav.planner.solve.GuardedBackend` after every solve), computed from
the solver's iteration count and the QP's size, so the same seeds give the same
episodes on any machine. It is for simulation: a robot's planner keeps a real
clock (the solvers' own time limits are not set on this clock, see
:func:`~sqpnav.planner.deadline.is_wall_clock`).
"""

from __future__ import annotations

from typing import Any

__all__ = ["ITERATION_S_PER_ROW", "SOLVE_S_PER_ROW", "WorkClock"]

#: [s] Python work around one QP solve (linearization, assembly, checks, line search)
#: per QP variable and constraint row: 0.75 ms at N = 25, M = 10 (about 760 rows, the
#: RTI step of ``benchmarks/bench_overhead_cpu.py`` on the 2-core VM)
SOLVE_S_PER_ROW = 1.0e-6
#: [s] one interior-point / ADMM iteration per QP variable and constraint row: PIQP's
#: ~1.1 ms for a median of 14 iterations at N = 25, M = 10 (750 rows) on the same machine
ITERATION_S_PER_ROW = 1.1e-7


class WorkClock:
    """A clock [s] that advances by the estimated work charged to it, and only then.

    Parameters
    ----------
    solve_s_per_row : float
        Seconds charged per QP solve and per variable + constraint row (≥ 0).
    iteration_s_per_row : float
        Seconds charged per solver iteration and per row (≥ 0).
    default_iterations : int
        Iterations charged for a solve whose result reports none (≥ 0).

    Attributes
    ----------
    seconds : float
        The reading: the work charged so far [s].
    solves : int
        How many solves were charged.
    """

    def __init__(
        self,
        solve_s_per_row: float = SOLVE_S_PER_ROW,
        iteration_s_per_row: float = ITERATION_S_PER_ROW,
        default_iterations: int = 10,
    ) -> None:
        from sqpnav.errors import ConfigError

        for name, value in (
            ("solve_s_per_row", solve_s_per_row),
            ("iteration_s_per_row", iteration_s_per_row),
            ("default_iterations", default_iterations),
        ):
            if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
                raise ConfigError(f"WorkClock {name} must be a number >= 0, got {value!r}")
        self.solve_s_per_row = float(solve_s_per_row)
        self.iteration_s_per_row = float(iteration_s_per_row)
        self.default_iterations = int(default_iterations)
        self.seconds = 0.0
        self.solves = 0

    def __call__(self) -> float:
        """The work charged so far [s]."""
        return self.seconds

    def charge(self, seconds: float) -> None:
        """Advance the reading by ``seconds`` (≥ 0) [s]."""
        self.seconds += max(float(seconds), 0.0)

    def solve_cost(self, qp: Any, result: Any) -> float:
        """The estimated work [s] of one solve of ``qp`` that gave ``result``.

        ``(solve_s_per_row + iterations · iteration_s_per_row) · rows``, where rows
        counts the QP's variables and its equality and inequality rows, and the
        iterations are ``result.iterations`` (``default_iterations`` when it is not
        a non-negative integer).
        """
        try:
            rows = int(qp.q.shape[0]) + int(qp.A.shape[0]) + int(qp.C.shape[0])
        except (AttributeError, IndexError, TypeError):
            rows = 0
        its = getattr(result, "iterations", None)
        if isinstance(its, bool) or not isinstance(its, int) or its < 0:
            its = self.default_iterations
        return (self.solve_s_per_row + its * self.iteration_s_per_row) * rows

    def charge_solve(self, qp: Any, result: Any) -> None:
        """Charge one solve of ``qp`` that gave ``result`` (see :meth:`solve_cost`)."""
        self.solves += 1
        self.charge(self.solve_cost(qp, result))
