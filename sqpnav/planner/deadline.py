"""The wall-time budget of one planning step: :class:`Deadline` and :class:`WorkEstimates`.

A plan starts its :class:`Deadline` when :meth:`~sqpnav.planner.Planner.plan`
is called. Work is anytime: before each further SQP iteration and each further
initial nominal the planner asks :meth:`Deadline.allows` whether the
estimated duration of that work (:class:`WorkEstimates`, learnt from the
durations measured in the previous steps) still fits, with the estimated time
of the result assembly held back; the QP solver itself gets the remaining time
as its own time limit where the backend takes one
(:meth:`Deadline.solver_limit`). So a plan ends within its budget unless one
piece of work runs longer than its estimate (at most one QP solve, for the
backends without a time limit).

The clock is injectable (``Planner(config, clock=...)``): tests drive the
deadline with a fake clock, never with wall time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

__all__ = ["Clock", "Deadline", "WorkEstimates", "cpu_clock", "is_wall_clock", "wall_clock"]

#: a monotonic clock [s], e.g. :func:`time.perf_counter`
Clock = Callable[[], float]


def wall_clock() -> float:
    """The planner's default clock: :func:`time.perf_counter` [s]."""
    return time.perf_counter()


def cpu_clock() -> float:
    """CPU time of the calling thread, :func:`time.thread_time` [s].

    A budget on this clock bounds the planner's own work as on a dedicated
    core, whatever else the machine runs: the crowd benchmark's planners use
    it, so that a loaded machine does not change the episodes' outcomes.
    """
    return time.thread_time()


_WALL_CLOCK = wall_clock  # the original, also when a test session replaces the module's name


def is_wall_clock(clock: Clock) -> bool:
    """Whether ``clock`` reads real time (:func:`wall_clock`, ``perf_counter``, ``monotonic``).

    The QP solvers' own time limits are in real seconds: a deadline passes them
    only when it is measured on such a clock.
    """
    return clock is _WALL_CLOCK or clock in (time.perf_counter, time.monotonic)


class WorkEstimates:
    """Estimated durations [s] of one SQP iteration and of the result assembly.

    Each estimate is a decaying maximum of the measured durations: a new
    measurement above it replaces it, and it decays by ``decay`` per
    measurement toward smaller ones, so one slow step makes the next steps
    careful without making them timid for good.

    Parameters
    ----------
    decay : float
        In (0, 1]: factor per measurement toward a smaller duration.

    Attributes
    ----------
    iteration : float
        One SQP iteration (linearization, assembly, QP solve, line search) [s].
    finish : float
        Result assembly, limits and the no-safe-plan rule after the last solve [s].
    after_solve : float
        The rest of an SQP iteration once its QP solve returned (verification of
        the solution, line search) [s]: held back from a solver's time limit.
    """

    __slots__ = ("after_solve", "decay", "finish", "iteration")

    def __init__(self, decay: float = 0.9) -> None:
        self.decay = float(decay)
        self.iteration = 0.0
        self.finish = 0.0
        self.after_solve = 0.0

    def reset(self) -> None:
        """Forget every measurement (a new planner's estimates)."""
        self.iteration = self.finish = self.after_solve = 0.0

    def state(self) -> tuple[float, float, float]:
        """``(iteration, finish, after_solve)`` [s] (for a planner's memory)."""
        return (self.iteration, self.finish, self.after_solve)

    def load(self, state: tuple[float, float, float]) -> None:
        """Set the three estimates [s] from :meth:`state`."""
        self.iteration, self.finish, self.after_solve = (float(v) for v in state)

    def record_iteration(self, seconds: float) -> None:
        """Update :attr:`iteration` with a measured duration [s]."""
        self.iteration = max(float(seconds), self.decay * self.iteration)

    def record_finish(self, seconds: float) -> None:
        """Update :attr:`finish` with a measured duration [s]."""
        self.finish = max(float(seconds), self.decay * self.finish)

    def record_after_solve(self, seconds: float) -> None:
        """Update :attr:`after_solve` with a measured duration [s]."""
        self.after_solve = max(float(seconds), self.decay * self.after_solve)


class Deadline:
    """The budget of one plan, measured on ``clock`` from its construction.

    Parameters
    ----------
    budget : float or None
        Wall-time budget [s] (``None``: no deadline, every check passes).
    clock : Clock
        Monotonic clock [s].
    estimates : WorkEstimates, optional
        Durations used by :meth:`allows_iteration` (default: fresh ones, all zero).

    Attributes
    ----------
    budget : float or None
        [s].
    start : float
        Clock reading at construction [s].
    hit : bool
        Whether some work was skipped because it did not fit (set by the checks).
    skipped : list of str
        What was skipped, in order (``"sqp_iterations"``, ``"start:<name>"``;
        ``"starts"``: the alternative starts were not even built, no SQP
        iteration being left to run them).
    """

    __slots__ = ("budget", "clock", "estimates", "hit", "realtime", "skipped", "solved_at", "start")

    def __init__(
        self, budget: float | None, clock: Clock, estimates: WorkEstimates | None = None
    ) -> None:
        self.budget = None if budget is None else float(budget)
        self.clock = clock
        self.estimates = estimates if estimates is not None else WorkEstimates()
        self.start = float(clock())
        self.realtime = is_wall_clock(clock)
        self.hit = False
        self.skipped: list[str] = []
        self.solved_at: float | None = None

    def now(self) -> float:
        """Clock reading [s]."""
        return float(self.clock())

    def record_iteration(self, seconds: float) -> None:
        """One SQP iteration took ``seconds`` [s] (:meth:`WorkEstimates.record_iteration`).

        When a QP solve returned during it (:meth:`solve_returned`), the time
        from then to now is the iteration's work after its solve
        (:meth:`WorkEstimates.record_after_solve`).
        """
        self.estimates.record_iteration(seconds)
        if self.solved_at is not None:
            self.estimates.record_after_solve(self.now() - self.solved_at)
            self.solved_at = None

    def solve_returned(self) -> None:
        """A QP solve has just returned (the start of the iteration's work after it)."""
        self.solved_at = self.now()

    def elapsed(self) -> float:
        """Time since the start [s]."""
        return float(self.clock()) - self.start

    def remaining(self) -> float:
        """Budget left [s] (``inf`` without a deadline; negative once overrun)."""
        if self.budget is None:
            return math.inf
        return self.budget - self.elapsed()

    def fits(self, seconds: float) -> bool:
        """Whether work of ``seconds`` [s] fits before the deadline, the finish held back."""
        return self.budget is None or self.remaining() - self.estimates.finish >= seconds

    def allows(self, seconds: float, what: str) -> bool:
        """Whether work of ``seconds`` [s] fits before the deadline, the finish held back.

        A refusal is recorded (:attr:`hit`, :attr:`skipped` gets ``what``).
        """
        if self.fits(seconds):
            return True
        self.skip(what)
        return False

    def skip(self, what: str) -> None:
        """Record that ``what`` was skipped for lack of time."""
        self.hit = True
        if what not in self.skipped:
            self.skipped.append(what)

    def allows_iteration(self, what: str = "sqp_iterations") -> bool:
        """:meth:`allows` for one more SQP iteration (:attr:`WorkEstimates.iteration`)."""
        return self.allows(self.estimates.iteration, what)

    def solver_limit(self, floor: float = 1e-3) -> float | None:
        """Time limit [s] for the next QP solve: what remains, less the work after it, ≥ ``floor``.

        The work after it: the rest of its SQP iteration
        (:attr:`WorkEstimates.after_solve`) and the result assembly
        (:attr:`WorkEstimates.finish`).

        ``None`` without a deadline, and when the clock is not real time
        (:func:`is_wall_clock`: a fake or simulated clock's seconds mean nothing
        to a solver). The floor keeps a solve that starts at the deadline from
        being refused outright (the first QP of a plan always runs).
        """
        if self.budget is None or not self.realtime:
            return None
        held_back = self.estimates.finish + self.estimates.after_solve
        return max(self.remaining() - held_back, floor)
