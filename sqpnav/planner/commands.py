"""Commands valid by construction: every returned plan lies exactly within the limits.

Solvers meet the control bounds and rate limits only to their tolerance (OSQP
and ProxQP by up to a few 1e-6 on ordinary plans), so a plan built from a QP
solution can lie just outside them. :func:`enforce_limits` clips such a plan
(:meth:`~sqpnav.planner.limits.ControlLimits.project`), rolls the states out
through the planner's model, recomputes the margins and the cost from those
states, and sets the status from the new margins. A plan already within its
limits is returned as it is (no copy, the same numbers).
"""

from __future__ import annotations

import numpy as np

from sqpnav.config import PlannerConfig
from sqpnav.models.base import DynamicsModel
from sqpnav.planner.limits import ControlLimits
from sqpnav.planner.result import PlanResult, PlanStatus, split_margins
from sqpnav.sqp import ConstraintData, nonlinear_margins, plan_cost

__all__ = ["enforce_limits"]


def enforce_limits(
    result: PlanResult,
    x0: np.ndarray,
    obstacles: ConstraintData,
    reference: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    model: DynamicsModel,
    config: PlannerConfig,
    limits: ControlLimits,
) -> PlanResult:
    """``result`` with its controls within ``limits`` (changed in place when they were not).

    Parameters
    ----------
    result : PlanResult
        The assembled plan (solved or fallback).
    x0 : (nx,)
        Current state.
    obstacles : ConstraintData
        Every obstacle of the request (``M``), for the margins.
    reference : (N, 2)
        Position reference [m] (for the cost).
    goal : (2,)
        [m].
    previous_control : (nu,)
        ``u_{−1}`` [m/s, rad/s]: the rate window of ``u_0``.
    model : DynamicsModel
        The planner's model; the states are ``model.rollout(x0, controls, dt)``.
    config : PlannerConfig
    limits : ControlLimits

    Returns
    -------
    PlanResult
        ``result``; when it was outside its limits: ``controls`` projected,
        ``control = controls[0]``, ``states`` rolled out, ``margins`` and ``cost``
        recomputed, and a non-fallback status ``SOLVED`` exactly when every
        margin is ≥ ``−config.sqp.margin_tolerance`` (else ``CONSTRAINTS_VIOLATED``).
    """
    if limits.within(result.controls, previous_control, x0):
        return result
    controls = limits.project(np.asarray(result.controls, dtype=np.float64), previous_control, x0)
    states = model.rollout(x0, controls, config.dt)
    result.controls = controls
    result.control = controls[0].copy()
    result.states = states
    if result.cost_source is not None:  # every constraint term's margins, by name
        objective, context = result.cost_source
        parts = objective.margins(states, context)
        if len(parts) == 1:
            marg = parts[0]
        elif parts:
            marg = np.concatenate(parts, axis=-1)
        else:
            marg = np.zeros((states.shape[0] - 1, 0))
        result.margins = split_margins(marg, objective)
        result.__dict__.pop("_costs", None)  # the breakdown follows the new plan
    else:
        result.margins = nonlinear_margins(states[1:, :2], obstacles, x0[:2])
    result.cost = float(
        plan_cost(
            states,
            controls,
            reference,
            goal,
            previous_control,
            config.weights,
            heading_index=model.heading_index,
        )
    )
    if not result.status.is_fallback:
        ok = result.margins.min(initial=0.0) >= -config.sqp.margin_tolerance
        safe = PlanStatus.DEADLINE if result.status is PlanStatus.DEADLINE else PlanStatus.SOLVED
        result.status = safe if ok else PlanStatus.CONSTRAINTS_VIOLATED
    return result
