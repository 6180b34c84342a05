"""When a planning step tries other initial nominals, in which order, and the backoff.

:func:`needs_multistart` decides from the first SQP run whether the
alternatives of :func:`~sqpnav.planner.starts.alternative_starts` are worth
their cost; :class:`StartSchedule` orders them under a time budget (most
promising first, those the deadline cut in the last step next);
:class:`MultistartBackoff` spaces out multistarts that keep finding nothing
better (``SQPSettings.multistart_backoff``).
"""

from __future__ import annotations

import numpy as np

from sqpnav.config import PlannerConfig, SQPSettings
from sqpnav.models.base import DynamicsModel, planned_speeds
from sqpnav.sqp import SQPOutcome

__all__ = [
    "MultistartBackoff",
    "StartSchedule",
    "arriving",
    "needs_multistart",
    "rest_or_failed",
    "rollout_is_better",
    "stalled",
    "waits_at_rest",
    "worst_margin",
]


def worst_margin(outcome: SQPOutcome) -> float:
    """Smallest nonlinear margin [m] of ``outcome`` (0 without obstacles)."""
    return float(outcome.margins.min(initial=0.0))


def needs_multistart(outcome: SQPOutcome, config: PlannerConfig) -> bool:
    """Whether the first run calls for other topologies (before any backoff).

    A failed QP always does; a violated constraint does when SQP has stopped
    on it. In real-time iteration (one QP per step) only a violation deeper
    than ``multistart_margin`` counts, as the next steps' iterations may close a
    small one.
    """
    sqp = config.sqp
    worst = worst_margin(outcome)
    rti = config.max_iterations == 1
    stuck = not rti or outcome.converged or worst < -sqp.multistart_margin
    violated = (not outcome.qp_ok) or (worst < -sqp.margin_tolerance and stuck)
    return violated and sqp.multistart


class MultistartBackoff:
    """Exponential backoff of fruitless multistarts [control steps].

    After a multistart in which no alternative beat the first run, the next
    ``1, 2, 4, …`` (at most ``SQPSettings.multistart_backoff``) multistarts are
    skipped while every violated stage lies at least
    ``multistart_backoff_lead`` [s] ahead. A multistart that helps, or a plan
    that meets its constraints, ends the backoff.

    Attributes
    ----------
    length : int
        Current backoff length [control steps] (0: none).
    steps_to_skip : int
        Multistarts still to skip.
    """

    def __init__(self, length: int = 0, steps_to_skip: int = 0) -> None:
        self.length = length
        self.steps_to_skip = steps_to_skip

    def reset(self) -> None:
        """No backoff."""
        self.length = self.steps_to_skip = 0

    def state(self) -> tuple[int, int]:
        """``(length, steps_to_skip)``."""
        return (self.length, self.steps_to_skip)

    def skips(self, outcome: SQPOutcome, settings: SQPSettings, dt: float) -> bool:
        """Whether to skip this multistart (consumes one skipped step when so).

        Never skips while a violation is imminent (a violated stage sooner than
        ``multistart_backoff_lead``) or when the first run's QP failed.
        """
        if not outcome.qp_ok or self.steps_to_skip <= 0:
            return False
        stages = np.flatnonzero((outcome.margins < -settings.margin_tolerance).any(axis=1))
        if stages.size and (stages[0] + 1) * dt >= settings.multistart_backoff_lead:
            self.steps_to_skip -= 1
            return True
        return False

    def record(
        self, tried: bool, improved: bool, outcome: SQPOutcome, settings: SQPSettings
    ) -> None:
        """Update after a step.

        Parameters
        ----------
        tried : bool
            Whether the alternatives were solved.
        improved : bool
            Whether one of them replaced the first run.
        outcome : SQPOutcome
            The first run.
        settings : SQPSettings
        """
        if tried and not improved and outcome.qp_ok:
            self.length = min(max(1, 2 * self.length), settings.multistart_backoff)
            self.steps_to_skip = self.length
        elif tried or worst_margin(outcome) >= -settings.margin_tolerance:
            self.reset()


def rest_or_failed(
    outcome: SQPOutcome, restart_speed: float, model: DynamicsModel | None = None
) -> bool:
    """Whether ``outcome`` plans no speed above ``restart_speed`` [m/s], or its QP failed.

    A warm start at rest can stall (at ``v = 0`` turning has no first-order
    effect): such a run is worth retrying from the goal rollout. The speeds
    are the model's (:func:`~sqpnav.models.planned_speeds`; ``|v_k|`` of the
    velocity unicycles when ``model`` is ``None``).
    """
    speeds = (
        np.abs(outcome.controls[:, 0])
        if model is None
        else planned_speeds(model, outcome.states, outcome.controls)
    )
    at_rest = float(speeds.max(initial=0.0)) < restart_speed
    return at_rest or not outcome.qp_ok


def waits_at_rest(
    outcome: SQPOutcome,
    previous_control: np.ndarray,
    restart_speed: float,
    model: DynamicsModel | None = None,
) -> bool:
    """Whether a robot at rest is told to stay at rest for this step, with motion planned later.

    ``previous_control`` (nu,) is ``u_{−1}``; yes when its speed and the plan's first
    speed are both below ``restart_speed`` [m/s] (``|v|`` of the velocity unicycles,
    ``‖u‖`` without a heading; never for a model with velocity states, whose control
    is not its speed). A plan that moves later but not now is re-planned the same way
    every step from a warm start (the shifted plan again waits one step), and at
    ``v = 0`` turning has no first-order effect on the next position: such a run is as
    stalled as a plan at rest throughout.
    """
    if model is not None and model.integrators:
        return False
    holonomic = model is not None and model.heading_index is None
    u = np.asarray(outcome.controls, dtype=np.float64)
    if not len(u):
        return False
    if holonomic:
        now, first = float(np.hypot(*previous_control[:2])), float(np.hypot(*u[0, :2]))
    else:
        now, first = abs(float(previous_control[0])), abs(float(u[0, 0]))
    return now < restart_speed and first < restart_speed


def stalled(
    outcome: SQPOutcome,
    x0: np.ndarray,
    goal: np.ndarray,
    num_obstacles: int,
    config: PlannerConfig,
) -> bool:
    """Whether a plan at rest that meets its constraints calls for the pass-left / right starts.

    Call it for a warm-started run that :func:`rest_or_failed` found at rest.
    Yes when ``SQPSettings.stall_multistart`` is on, the QP solved, every
    margin is satisfied, there is an obstacle to pass and the goal (2,) [m] is
    farther from ``x0`` than ``restart_speed·N·dt`` (what the plan at rest
    could cover: beyond it the robot is not simply arriving).
    """
    sqp = config.sqp
    if not (sqp.stall_multistart and sqp.multistart and outcome.qp_ok and num_obstacles > 0):
        return False
    if worst_margin(outcome) < -sqp.margin_tolerance:
        return False
    return not arriving(x0, goal, config)


def arriving(x0: np.ndarray, goal: np.ndarray, config: PlannerConfig) -> bool:
    """Whether the goal (2,) [m] is within ``restart_speed·N·dt`` of the robot state ``x0``.

    That is what a plan at rest (speeds below ``SQPSettings.restart_speed``)
    could cover: a robot at rest that near its goal is arriving, not stalled,
    so neither the rollout retry nor the stall starts are worth their solves.
    """
    reach = config.sqp.restart_speed * config.horizon * config.dt
    return float(np.hypot(*(np.asarray(goal[:2]) - x0[:2]))) <= reach


def rollout_is_better(outcome: SQPOutcome, rollout_merit: float) -> bool:
    """Whether to retry a stalled warm start from the goal rollout of merit ``rollout_merit``.

    Yes when the first run's QP failed, or when the rollout alone (not yet
    optimized) has a lower merit than the run's result.
    """
    return not outcome.qp_ok or rollout_merit < outcome.merit - 1e-6 * (1.0 + abs(rollout_merit))


class StartSchedule:
    """The order in which a step's alternative initial nominals are solved under a deadline.

    Most promising first: the start that gave the plan in the last step, then
    the starts the deadline cut in the last step (so every start is tried
    within a few steps although one step has time for few), then by a cheap
    score (the merit of the start's rollout, lower first). Without a deadline
    every start is solved and the order cannot change the plan (the best run
    by :func:`~sqpnav.planner.solve.better` is kept).

    Attributes
    ----------
    winner : str or None
        Name of the start that gave the last plan, when it was an alternative.
    pending : tuple of str
        Names of the starts the deadline cut in the last step.
    """

    __slots__ = ("pending", "winner")

    def __init__(self) -> None:
        self.winner: str | None = None
        self.pending: tuple[str, ...] = ()

    def reset(self) -> None:
        """No history (a new planner's schedule)."""
        self.winner = None
        self.pending = ()

    def order(self, names: list[str], scores: np.ndarray) -> list[int]:
        """Indices of ``names`` in the order to solve them; ``scores`` (n,): lower is better."""

        def key(i: int) -> tuple[int, float, int]:
            name = names[i]
            rank = 0 if name == self.winner else 1 if name in self.pending else 2
            score = float(scores[i])
            return (rank, score if np.isfinite(score) else np.inf, i)

        return sorted(range(len(names)), key=key)

    def record(self, winner: str, skipped: list[str]) -> None:
        """After a step: the start that gave the plan and the starts the deadline cut."""
        self.winner = None if winner == "warm" else winner
        self.pending = tuple(skipped)
