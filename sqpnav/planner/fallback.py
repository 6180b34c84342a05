"""What the planner returns when no QP gave a usable plan.

:func:`fallback_plan`: the previous plan shifted by one step when it still
satisfies every chance constraint (``FALLBACK_SHIFTED``), else braking within
the acceleration limits (``FALLBACK_BRAKE``). Both are rollouts of finite
controls projected onto the bounds and rate limits from ``u_{−1}``: a solver
failure never reaches the robot as NaN or outside its limits.
"""

from __future__ import annotations

import numpy as np

from sqpnav.config import PlannerConfig
from sqpnav.models.base import DynamicsModel
from sqpnav.planner.limits import ControlLimits
from sqpnav.planner.result import PlanResult, PlanStatus, split_margins
from sqpnav.sqp import ConstraintData, SQPOutcome, plan_cost
from sqpnav.terms import Objective, TermContext

__all__ = ["fallback_plan"]


def fallback_plan(
    x0: np.ndarray,
    obstacles: ConstraintData,
    deltas: np.ndarray,
    outcome: SQPOutcome,
    previous_control: np.ndarray,
    previous_controls: np.ndarray | None,
    model: DynamicsModel,
    config: PlannerConfig,
    limits: ControlLimits,
    solver: str,
    objective: Objective,
    context: TermContext,
) -> PlanResult:
    """The shifted previous plan if it still satisfies the constraints, else braking.

    Parameters
    ----------
    x0 : (nx,)
        Current state.
    obstacles : ConstraintData
        Every obstacle of the request (``M``).
    deltas : (N, M)
        Risk levels used.
    outcome : SQPOutcome
        The failed run (its iterations, timings, QP and QP status are reported).
    previous_control : (2,)
        ``u_{−1}`` [m/s, rad/s].
    previous_controls : (N, 2) or None
        The last returned plan's controls.
    model : DynamicsModel
    config : PlannerConfig
    limits : ControlLimits
    solver : str
        Backend name.
    objective : Objective
        The QP's terms (every constraint term's margins are checked).
    context : TermContext
        This request's reference, goal and obstacles (all of them).
    """
    N, M = config.horizon, obstacles.num_obstacles
    status = PlanStatus.FALLBACK_BRAKE
    controls = None
    if previous_controls is not None:
        shifted = np.concatenate([previous_controls[1:], previous_controls[-1:]])
        shifted = limits.project(shifted, previous_control, x0)  # within the limits from u_{−1}
        if np.all(np.isfinite(shifted)):
            states = model.rollout(x0, shifted, config.dt)
            marg = _all_margins(objective, states, context)
            if marg.min(initial=0.0) >= -config.sqp.margin_tolerance:
                controls, status = shifted, PlanStatus.FALLBACK_SHIFTED
    if controls is None:
        controls = limits.brake(N, previous_control, x0)
    states = model.rollout(x0, controls, config.dt)
    marg = _all_margins(objective, states, context)
    extras: dict = {}
    raw = getattr(outcome.qp_result, "raw_status", "")
    if raw:
        extras["qp_error"] = str(raw)
    return PlanResult(
        control=controls[0].copy(),
        states=states,
        controls=controls,
        status=status,
        iterations=outcome.iterations,
        solver=solver,
        timings=dict(outcome.timings),
        margins=split_margins(marg, objective),
        deltas=deltas,
        slacks=np.zeros((N, M)),
        cost=float(
            plan_cost(
                states,
                controls,
                np.broadcast_to(x0[:2], (N, 2)),
                x0[:2],
                previous_control,
                config.weights,
                heading_index=model.heading_index,
            )
        ),
        converged=False,
        start=status.value,
        qp_status=outcome.qp_status,
        qp=outcome.qp,
        extras=extras,
        cost_source=(objective, context),
    )


def _all_margins(objective: Objective, states: np.ndarray, context: TermContext) -> np.ndarray:
    """Every constraint term's margins (N, Σm) of ``states`` (N+1, nx), side by side."""
    parts = objective.margins(states, context)
    if not parts:
        return np.zeros((states.shape[0] - 1, 0))
    return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=-1)
