"""Validation of one planning request, before anything is built or solved.

:func:`validate_request` turns the arguments of
:meth:`~sqpnav.planner.Planner.plan` into a :class:`PlanRequest` of fresh,
finite, correctly shaped arrays, or raises :class:`~sqpnav.errors.InputError`
naming the first bad argument. The checks run in the order of the arguments,
so a request with several faults always reports the same one.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from sqpnav._validation import (
    MAX_COORDINATE,
    MAX_VARIANCE,
    as_array,
    check_bound,
    check_psd_2x2,
)
from sqpnav.config import PlannerConfig
from sqpnav.errors import InputError
from sqpnav.models.base import DynamicsModel
from sqpnav.prediction.gaussian import GaussianPrediction
from sqpnav.prediction.mixture import MixturePrediction
from sqpnav.prediction.source import ConstraintRows, ConstraintSource

__all__ = ["MAX_HEADING", "PlanRequest", "constraint_rows", "validate_request"]

#: largest accepted ``|θ|`` [rad] of the robot state. The model does not wrap
#: headings; beyond about 1e15 rad one float step exceeds a control step's turn
#: (and the cost overflows near 1e154), so such a heading is rejected, not planned with.
MAX_HEADING = 1e9


@dataclass(frozen=True)
class PlanRequest:
    """A validated planning request (every array the request's own).

    Attributes
    ----------
    state : (nx,)
        Robot state, e.g. ``[x, y, θ]`` [m, m, rad] (the model's).
    goal : (2,)
        Goal position [m].
    reference : (N, 2)
        Position reference for stages ``1..N`` [m] (the goal when none was given).
    previous_control : (2,)
        ``u_{−1}`` [m/s, rad/s]: the given one, else the planner's last control.
    control_from_memory : bool
        ``True`` when ``previous_control`` is the planner's last returned control
        (so the previous plan and the solver's warm start still apply as they are).
    prediction : GaussianPrediction
        The obstacles as Gaussians over at least ``N`` steps (empty without obstacles).
    report : callable or None
        The prediction's report of what it constrained (``extras["mixture"]``).
    robot_covariance : (N, 2, 2) or None
        Robot position covariance [m²] for stages ``1..N``.
    deltas : (N, M) or None
        Per-constraint risk levels in (0, 0.5] (the argument, else those the
        prediction carries); ``None``: the configured allocation.
    """

    state: np.ndarray
    goal: np.ndarray
    reference: np.ndarray
    previous_control: np.ndarray
    control_from_memory: bool
    prediction: GaussianPrediction
    robot_covariance: np.ndarray | None
    deltas: np.ndarray | None
    report: Callable[[np.ndarray], dict[str, Any]] | None = None


def validate_request(
    config: PlannerConfig,
    last_control: np.ndarray,
    state: ArrayLike,
    goal: ArrayLike,
    prediction: GaussianPrediction | MixturePrediction | ConstraintSource | None,
    reference: ArrayLike | None,
    previous_control: ArrayLike | None,
    robot_covariance: ArrayLike | None,
    deltas: ArrayLike | None,
    model: DynamicsModel | None = None,
) -> PlanRequest:
    """Check the arguments of :meth:`~sqpnav.planner.Planner.plan` (see there).

    Parameters
    ----------
    config : PlannerConfig
    last_control : (2,)
        The planner's last returned control [m/s, rad/s] (used when
        ``previous_control`` is ``None``).
    model : DynamicsModel, optional
        The planner's model: ``state`` must have shape ``(model.nx,)``, and its
        heading (``model.heading_index``) be within :data:`MAX_HEADING`
        (default: the unicycle's ``(3,)`` with the heading at index 2).

    Raises
    ------
    InputError
        Naming the first malformed argument and its value.
    """
    N = config.horizon
    nx, h = (3, 2) if model is None else (model.nx, model.heading_index)
    x0 = _checked_vector(state, _state_limits(nx, h))
    if x0 is None:  # some check fails (or an input type the fast test does not take)
        x0 = as_array("state", state, (nx,))
        if h is not None and abs(x0[h]) > MAX_HEADING:
            raise InputError(
                f"state[{h}] (heading) must be within ±{MAX_HEADING:g} rad, got {x0[h]:g}; "
                "wrap it, e.g. with sqpnav.models.unicycle.wrap_angle"
            )
        check_bound("state[:2] (position)", x0[:2], MAX_COORDINATE)  # x0 is finite
    g = _checked_vector(goal, _GOAL_LIMITS)
    if g is None:
        g = as_array("goal", goal, (2,), bound=MAX_COORDINATE)
    if reference is None:
        ref = _goal_rows(g, N)
    else:
        ref = as_array("reference", reference, bound=MAX_COORDINATE)
        if ref.shape == (N + 1, 2):
            ref = ref[1:]
        elif ref.shape != (N, 2):
            raise InputError(f"reference must have shape ({N}, 2) or ({N + 1}, 2), got {ref.shape}")
    if previous_control is not None:
        u_prev = as_array("previous_control", previous_control, (2,), bound=MAX_COORDINATE)
        from_memory = False
    else:
        u_prev = last_control
        from_memory = True
    rows = constraint_rows(prediction, config)
    pred = rows.gaussians
    rc = None if robot_covariance is None else _robot_covariance(robot_covariance, N)
    return PlanRequest(
        state=x0,
        goal=g,
        reference=ref,
        previous_control=u_prev,
        control_from_memory=from_memory,
        prediction=pred,
        robot_covariance=rc,
        deltas=_risk_levels(rows, deltas, N),
        report=rows.report,
    )


def _goal_rows(goal: np.ndarray, N: int) -> np.ndarray:
    """``np.broadcast_to(goal, (N, 2))`` of a float64 goal (2,) [m]: a read-only view (N, 2).

    Made with the ``ndarray`` constructor (0.9 µs instead of broadcast_to's 3.3 µs).
    """
    if goal.dtype != np.float64 or goal.shape != (2,) or not goal.flags.c_contiguous:
        return np.broadcast_to(goal, (N, 2))
    rows = np.ndarray((N, 2), np.float64, goal, 0, (0, goal.itemsize))
    rows.flags.writeable = False
    return rows


#: the limits of :func:`_checked_vector` for a goal: a position
_GOAL_LIMITS = (MAX_COORDINATE, MAX_COORDINATE)


@functools.cache
def _state_limits(nx: int, heading: int | None) -> tuple[float, ...]:
    """Per-entry limits of a state (nx,): position, heading, the rest finite (``inf``)."""
    limits = [math.inf] * nx
    limits[:2] = [MAX_COORDINATE] * min(nx, 2)
    if heading is not None:
        limits[heading] = MAX_HEADING
    return tuple(limits)


def _checked_vector(value: object, limits: tuple[float, ...]) -> np.ndarray | None:
    """A new float64 copy of ``value`` when it passes every check, else ``None``.

    The fast test of the common input types — a float64 ``numpy`` vector, or a tuple
    or list of Python floats, of ``len(limits)`` entries — with Python's float
    comparisons: every entry finite and within ``±limits[i]`` (``inf``: finite
    only). These are the checks of :func:`~sqpnav._validation.as_array` (with the
    request's bounds); ``None`` hands the value to them, which then name what fails
    (or accept an input type this test does not take, e.g. integers).
    """
    n = len(limits)
    if type(value) is np.ndarray:
        if value.dtype != np.float64 or value.shape != (n,):
            return None
        out = value.copy()
        entries: Any = out.tolist()
    elif type(value) in (tuple, list) and len(value) == n:  # type: ignore[arg-type]
        entries = value
        for v in entries:
            if type(v) is not float:
                return None
        out = None
    else:
        return None
    for v, limit in zip(entries, limits, strict=True):
        a = abs(v)
        if not (a <= limit and a < math.inf):  # NaN fails both
            return None
    return out if out is not None else np.array(entries, dtype=np.float64)


def constraint_rows(
    prediction: GaussianPrediction | ConstraintSource | None, config: PlannerConfig
) -> ConstraintRows:
    """The rows to constrain: a Gaussian prediction as it is, a source's rows, or none.

    Raises
    ------
    InputError
        Not a prediction, or one shorter than the horizon.
    """
    N = config.horizon
    if prediction is None:
        rows = ConstraintRows(GaussianPrediction.empty(N))
    elif isinstance(prediction, GaussianPrediction):
        rows = ConstraintRows(prediction)
    elif isinstance(prediction, ConstraintSource):
        rows = prediction.constraint_rows(config)
    else:
        raise InputError(
            "prediction must be a GaussianPrediction or a ConstraintSource (e.g. a "
            f"MixturePrediction), got {type(prediction).__name__}"
        )
    if rows.gaussians.horizon < N:
        raise InputError(f"prediction covers {rows.gaussians.horizon} steps but the horizon is {N}")
    return rows


def _robot_covariance(value: ArrayLike, N: int) -> np.ndarray:
    """Robot position covariance (N, 2, 2) [m²] for stages 1..N, checked PSD."""
    rc = as_array("robot_covariance", value, bound=MAX_VARIANCE)
    if rc.shape == (2, 2):
        rc = np.broadcast_to(rc, (N, 2, 2))
    elif rc.shape == (N + 1, 2, 2):
        rc = rc[1:]
    else:
        raise InputError(
            f"robot_covariance must have shape (2, 2) or ({N + 1}, 2, 2), got {rc.shape}"
        )
    check_psd_2x2("robot_covariance", rc)
    return rc


def _risk_levels(rows: ConstraintRows, argument: ArrayLike | None, N: int) -> np.ndarray | None:
    """The per-constraint risk levels (N, M): the argument, else the prediction's own."""
    M = rows.gaussians.num_obstacles
    carried = argument is None
    value = rows.deltas if carried else argument
    if value is None:
        return None
    name = "prediction.deltas" if carried else "deltas"
    if carried and np.shape(value)[:1] != (N,):
        raise InputError(
            f"prediction.deltas must have shape ({N}, {M}) for the horizon {N}, got "
            f"{np.shape(value)} (built for another horizon? call as_constraints "
            "with this planner's config)"
        )
    deltas = as_array(name, value, (N, M))
    bad = ~((deltas > 0.0) & (deltas <= 0.5))
    if np.any(bad):
        k, j = (int(i) for i in np.argwhere(bad)[0])
        raise InputError(
            f"{name}[{k}, {j}] (stage {k + 1}, obstacle {j}) must be in (0, 0.5], "
            f"got {deltas[k, j]}"
        )
    return deltas
