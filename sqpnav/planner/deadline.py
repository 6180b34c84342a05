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

__all__ = [
    "FIRST_PLAN_RESERVE",
    "Clock",
    "Deadline",
    "WorkEstimates",
    "cpu_clock",
    "is_wall_clock",
    "wall_clock",
]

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


#: the fraction of the budget a plan holds back from its QP solver's time limit while
#: nothing has been measured yet (a new or reset planner's first plan): the first plan
#: also pays one-off costs (a solver workspace's setup, first calls of code paths),
#: so its finish cannot be estimated from history; 5 ms of a 20 ms budget
FIRST_PLAN_RESERVE = 0.25


class WorkEstimates:
    """Estimated durations [s] of the pieces of work a deadline plans around.

    Each estimate is a decaying maximum of the measured durations: a new
    measurement above it replaces it, and it decays by a factor per
    measurement toward smaller ones, so one slow step makes the next steps
    careful without making them timid for good. The durations held back from
    a solver's time limit (:attr:`finish`, :attr:`after_solve`,
    :attr:`overrun`) decay slowly (``hold_decay``): they are a high quantile
    of the recent measurements rather than their running value, so that one
    slow finish a few steps after another cannot push a plan past its budget.

    Parameters
    ----------
    decay : float
        In (0, 1]: factor per measurement of :attr:`iteration` toward a smaller
        duration.
    hold_decay : float
        In (0, 1]: the same for :attr:`finish`, :attr:`after_solve` and
        :attr:`overrun` (0.98: a measurement's weight halves in 34 more).

    Attributes
    ----------
    iteration : float
        One SQP iteration (linearization, assembly, QP solve, line search) [s].
    finish : float
        Result assembly, limits and the no-safe-plan rule after the last solve [s].
    after_solve : float
        The rest of an SQP iteration once its QP solve returned (verification of
        the solution, line search) [s]: held back from a solver's time limit.
    overrun : float
        How long a QP solve that used up its time limit ran past it [s] (a
        solver checks its limit between iterations, and some of its work, e.g.
        OSQP's refactorization after a ρ update, runs after the last check):
        held back from the next limits.
    """

    __slots__ = ("after_solve", "decay", "finish", "hold_decay", "iteration", "overrun")

    def __init__(self, decay: float = 0.9, hold_decay: float = 0.98) -> None:
        self.decay = float(decay)
        self.hold_decay = float(hold_decay)
        self.iteration = 0.0
        self.finish = 0.0
        self.after_solve = 0.0
        self.overrun = 0.0

    def reset(self) -> None:
        """Forget every measurement (a new planner's estimates)."""
        self.iteration = self.finish = self.after_solve = self.overrun = 0.0

    @property
    def measured(self) -> bool:
        """Whether a plan has finished since the last :meth:`reset` (:attr:`finish` measured)."""
        return self.finish > 0.0

    def state(self) -> tuple[float, float, float, float]:
        """``(iteration, finish, after_solve, overrun)`` [s] (for a planner's memory)."""
        return (self.iteration, self.finish, self.after_solve, self.overrun)

    def load(self, state: tuple[float, ...]) -> None:
        """Set the estimates [s] from :meth:`state` (three values: an overrun of 0)."""
        values = [float(v) for v in state]
        self.iteration, self.finish, self.after_solve = values[:3]
        self.overrun = values[3] if len(values) > 3 else 0.0

    def record_iteration(self, seconds: float) -> None:
        """Update :attr:`iteration` with a measured duration [s]."""
        self.iteration = max(float(seconds), self.decay * self.iteration)

    def record_finish(self, seconds: float) -> None:
        """Update :attr:`finish` with a measured duration [s]."""
        self.finish = max(float(seconds), self.hold_decay * self.finish)

    def record_after_solve(self, seconds: float) -> None:
        """Update :attr:`after_solve` with a measured duration [s]."""
        self.after_solve = max(float(seconds), self.hold_decay * self.after_solve)

    def record_overrun(self, seconds: float) -> None:
        """Update :attr:`overrun` with how long [s] a limited solve ran past its limit (≥ 0)."""
        self.overrun = max(max(float(seconds), 0.0), self.hold_decay * self.overrun)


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

    def held_back(self) -> float:
        """What a solver's time limit leaves of the remaining time [s].

        The work after the solve (:attr:`WorkEstimates.after_solve`,
        :attr:`WorkEstimates.finish`) and how far a limited solve may run past
        its limit (:attr:`WorkEstimates.overrun`); while nothing has been
        measured (:attr:`WorkEstimates.measured`), at least
        :data:`FIRST_PLAN_RESERVE` of the budget.
        """
        est = self.estimates
        held = est.finish + est.after_solve + est.overrun
        if not est.measured and self.budget is not None:
            held = max(held, FIRST_PLAN_RESERVE * self.budget)
        return held

    def solver_limit(self, floor: float = 1e-3) -> float | None:
        """Time limit [s] for the next QP solve: what remains, less :meth:`held_back`, ≥ ``floor``.

        ``None`` without a deadline, and when the clock is not real time
        (:func:`is_wall_clock`: a fake or simulated clock's seconds mean nothing
        to a solver). The floor keeps a solve that starts at the deadline from
        being refused outright (the first QP of a plan always runs).
        """
        if self.budget is None or not self.realtime:
            return None
        return max(self.remaining() - self.held_back(), floor)

    def solve_overran(self, seconds: float, limit: float) -> None:
        """A solve given ``limit`` [s] took ``seconds`` [s] and used its limit up.

        Records how far it ran past the limit (:meth:`WorkEstimates.record_overrun`).
        """
        self.estimates.record_overrun(seconds - limit)
