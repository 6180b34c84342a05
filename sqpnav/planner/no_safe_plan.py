"""What the planner does when no plan meets every chance constraint.

With ``PlannerConfig.no_safe_plan = "least_risk"``, a plan whose margins are
not all ≥ 0 (status ``constraints_violated``: slack active) is never executed
as is, and never faster than ``slack_speed``. The planner rolls out a few
emergency manoeuvres from the current state instead, each a constant command
projected onto the rate limits from the last control, and keeps the one of
least risk:

``brake``
    slow to the lowest non-negative speed, stop turning (``limits.brake``);
``slow_plan``
    the QP's plan with its speeds clipped to ``±slack_speed``;
``yield_left``, ``yield_right``
    ``v = slack_speed`` turning at ``±ω_max`` (moving aside slowly);
``back_off``, ``back_left``, ``back_right``
    only with ``v_min < 0``: ``v = max(v_min, −slack_speed)`` straight or
    turning at ``±ω_max``;
``escape_<φ>`` for ``φ`` in ``0, ±45, ±90, ±135, 180`` degrees
    turn at ``ω_max`` (at ``slack_speed``) until the heading is ``θ_0 + φ``,
    then drive straight at ``v_max``: a fast straight line out of a person's
    path. An arc at ``ω_max`` comes back round within the horizon (a full
    circle takes ``2π/ω_max`` ≈ 3.5 s at 1.8 rad/s); against a person closing
    in from behind or from the side, a straight line across or away from their
    path is what opens the gap. (The constant arcs at ``v_max``, ``dodge_*``,
    are not candidates for these robots since session 10: without them, on the
    recorded people's development episodes 2000..2079, 4 of 240 episodes
    changed, all for the better — 3 collisions and a timeout became
    successes — and square crossing 20, 5000..5059, was unchanged in total,
    ``docs/recorded_people.md``);
``sprint_<φ>`` for the same ``φ`` but ``0``
    the same lines with the turn made at ``v_max`` (an arc at ``ω_max`` into
    the straight line): the fastest way sideways out of the path of a person
    closing in from behind or from the side, where turning on the spot first
    leaves the robot in their path for the whole turn (about 0.9 s for 90° at
    1.8 rad/s).

These are ``[v, ω]`` commands of the velocity unicycles. For any other model
(no heading, e.g. :class:`~sqpnav.models.Holonomic`, or velocity states, e.g.
:class:`~sqpnav.models.AccelerationUnicycle`) the candidates are ``brake``
and the model's own pursuit rollouts (``limits.steer``) toward points 10 m
to the left, right and (with ``v_min < 0`` or without a heading) rear of the
robot's heading (holonomic: of its direction to the plan's end), at
``slack_speed`` (``yield_*``, ``back_off``) and at the top speed (``dodge_*``).

Risk of a candidate (the documented rule): per stage ``k`` and obstacle
``j``, the half-space bound on the collision probability at the candidate's
own positions, ``p_kj = Φ(−(nᵀ(p_k − μ_kj) − R_j) / sqrt(nᵀΣ_kj n))`` with
``n`` along ``p_k − μ_kj`` (the chance constraint's geometry: ``p_kj ≤ δ``
is exactly a zero-slack constraint); the candidate's risk is
``max_k γ^(k−1) max_j p_kj`` with ``γ = risk_discount`` (a risk later in the
horizon weighs less: the robot replans before it comes). The candidates
within :data:`RISK_TOLERANCE` (relative) of the least risk ``r*`` (risk ≤
``(1 + 0.25) r* + 1e-9``) are equally good. That worst term saturates (at
about Φ(1) and above as soon as the robot is inside somebody's ellipse at
stage 1, every candidate among three people within a metre scores about the
same), so among the equally good ones only those within the same tolerance of
the least **union bound** ``Σ_k γ^(k−1) Σ_j p_kj`` (:func:`union_risk`: it
keeps counting how many stages and people a manoeuvre stays in conflict
with) stay. Among those, the one whose first command is closest to the last
control wins (``|Δv|/v_range + |Δω|/ω_range``: the manoeuvre under way is
kept instead of flip-flopping between left and right from one step to the
next), then the slower first command, then the order above.

**When waiting stops paying.** At rest (last speed ≤ :data:`REST_SPEED`) the
closest command to the last control is always ``brake``: with that tie rule
alone a stopped robot never leaves a tie, and it waits while people walk
into it. So at rest, among the equally good candidates, those whose rollout
ends nearer the goal (by more than one slow step, ``slack_speed·dt``) come
first: waiting is chosen only when it is less risky, beyond the tolerance,
than every manoeuvre that makes progress.

The result keeps the status ``constraints_violated``; its ``start`` is
``"least_risk:<name>"``, ``extras["no_safe_plan"]`` maps every candidate to
its risk and ``extras["no_safe_plan_union"]`` the equally good ones to their
union bound.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
from scipy.stats import norm

from sqpnav.config import PlannerConfig
from sqpnav.models.base import DynamicsModel
from sqpnav.planner.limits import ControlLimits
from sqpnav.planner.result import PlanResult
from sqpnav.risk.chance import stage_directions
from sqpnav.sqp import ConstraintData, nonlinear_margins

__all__ = [
    "ESCAPE_HEADINGS",
    "NO_SAFE_PLAN_RULES",
    "REST_SPEED",
    "RISK_TOLERANCE",
    "candidate_risk",
    "escape_controls",
    "least_risk_plan",
    "union_risk",
]

#: Values of ``PlannerConfig.no_safe_plan``.
NO_SAFE_PLAN_RULES = ("keep", "least_risk")
#: Relative risk within which candidates count as equally good (module docstring).
RISK_TOLERANCE = 0.25
#: Last speed [m/s] at or below which the robot is at rest (the waiting rule).
REST_SPEED = 0.05
#: Heading changes [deg] of the ``escape_<φ>`` candidates.
ESCAPE_HEADINGS = (0, 45, -45, 90, -90, 135, -135, 180)


def escape_controls(
    turn: float, horizon: int, dt: float, turn_speed: float, speed: float, w_max: float
) -> np.ndarray:
    """Controls (N, 2) that turn by ``turn`` [rad] at ``w_max``, then drive straight.

    While turning the speed is ``turn_speed`` [m/s]; the last turning step
    turns by what is left (``|ω| ≤ w_max``); then ``[speed, 0]``.
    """
    out = np.zeros((horizon, 2))
    left = float(turn)
    for k in range(horizon):
        if abs(left) > 1e-12:
            w = float(np.clip(left / dt, -w_max, w_max))
            out[k] = (turn_speed, w)
            left -= w * dt
        else:
            out[k] = (speed, 0.0)
    return out


def _stage_bounds(
    states: np.ndarray, obstacles: ConstraintData, x0_pos: np.ndarray, discount: float
) -> np.ndarray:
    """Discounted half-space bounds ``γ^(k−1) p_kj`` (N, M) of a rollout's stages."""
    if obstacles.num_obstacles == 0:
        return np.zeros((states.shape[0] - 1, 0))
    mu, cov = obstacles.stage_major()
    _, _, spread, proj, _ = stage_directions(states[1:, :2], mu, cov, x0_pos)
    zhat = (proj - obstacles.safety_radii) / np.maximum(spread, 1e-12)
    p = norm.sf(zhat)  # (N, M)
    return np.asarray(discount ** np.arange(p.shape[0]))[:, None] * p


def candidate_risk(
    states: np.ndarray, obstacles: ConstraintData, x0_pos: np.ndarray, discount: float
) -> float:
    """Discounted worst per-constraint collision bound of a rollout (see the module docstring).

    Parameters
    ----------
    states : ndarray, shape (N+1, nx)
        Rollout, positions first [m] (stage 0 is the current state).
    obstacles : ConstraintData
        The request's obstacles (``M`` of them).
    x0_pos : ndarray, shape (2,)
        Current position [m] (the degenerate-direction rule).
    discount : float
        ``γ`` in (0, 1].

    Returns
    -------
    float
        ``max_k γ^(k−1) max_j p_kj`` in [0, 1].
    """
    return float(_stage_bounds(states, obstacles, x0_pos, discount).max(initial=0.0))


def union_risk(
    states: np.ndarray, obstacles: ConstraintData, x0_pos: np.ndarray, discount: float
) -> float:
    """Discounted union bound ``Σ_k γ^(k−1) Σ_j p_kj`` of a rollout (the tie measure).

    Same parameters as :func:`candidate_risk`. Undiscounted it bounds the
    probability of any collision over the horizon; it is ≥ the worst term and
    may exceed 1: it keeps counting the stages and people a manoeuvre stays in
    conflict with when the worst term saturates.
    """
    return float(_stage_bounds(states, obstacles, x0_pos, discount).sum())


def least_risk_plan(
    result: PlanResult,
    x0: np.ndarray,
    obstacles: ConstraintData,
    previous_control: np.ndarray,
    model: DynamicsModel,
    config: PlannerConfig,
    limits: ControlLimits,
    walls: Callable[[np.ndarray], np.ndarray] | None = None,
    goal: np.ndarray | None = None,
) -> PlanResult:
    """The least-risk emergency manoeuvre for a plan with active slack (module docstring).

    ``walls``: with a map, the static margins (N,) [m] of stage positions (N, 2)
    [m] (the static-obstacle term's exact margins). A manoeuvre that comes closer
    to a wall than allowed (and than the robot is now) is dropped: walls are
    never traded against people. When every manoeuvre does, the QP's plan
    (which keeps the walls first) is kept as it is.

    ``goal``: the goal (2,) [m] for the waiting rule at rest (``None``: no
    progress preference).
    """
    if model.heading_index is not None and not model.integrators:
        cands = _unicycle_candidates(result, previous_control, x0, config, limits)
    else:
        cands = _pursuit_candidates(result, previous_control, x0, model, config, limits)
    risks: dict[str, float] = {}
    rolled: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    bounds: dict[str, np.ndarray] = {}  # each candidate's stage bounds, for both measures
    for name, controls in cands.items():
        u = limits.project(controls, previous_control, x0)
        states = model.rollout(x0, u, config.dt)
        rolled[name] = (u, states)
        bounds[name] = _stage_bounds(states, obstacles, x0[:2], config.risk_discount)
        risks[name] = float(bounds[name].max(initial=0.0))  # candidate_risk
    order = list(cands)
    if walls is not None:
        now = min(0.0, float(walls(x0[None, :2]).min()))
        order = [n for n in order if float(walls(rolled[n][1][1:, :2]).min()) >= now - 1e-6]
        if not order:
            return result
        risks = {n: risks[n] for n in order}
    least = min(risks.values())
    good = [n for n in order if risks[n] <= (1.0 + RISK_TOLERANCE) * least + 1e-9]
    union = {n: float(bounds[n].sum()) for n in good}  # union_risk
    u_least = min(union.values())
    good = [n for n in good if union[n] <= (1.0 + RISK_TOLERANCE) * u_least + 1e-9]
    span = np.maximum(limits.upper - limits.lower, 1e-9)

    def change(name: str) -> float:
        return float(np.sum(np.abs(rolled[name][0][0] - previous_control) / span))

    at_rest = abs(float(previous_control[0])) <= REST_SPEED

    def waits(name: str) -> bool:
        if goal is None or not at_rest:
            return False
        g = np.asarray(goal, dtype=np.float64)[:2]
        end = rolled[name][1][-1, :2]
        progress = float(np.hypot(*(x0[:2] - g)) - np.hypot(*(end - g)))
        return progress <= config.slack_speed * config.dt

    best = min(
        good,
        key=lambda n: (waits(n), round(change(n), 9), abs(rolled[n][0][0, 0]), order.index(n)),
    )
    u, states = rolled[best]
    extras = dict(result.extras)
    extras["no_safe_plan"] = dict(risks)
    extras["no_safe_plan_union"] = dict(union)
    return replace(
        result,
        control=u[0].copy(),
        states=states,
        controls=u,
        margins=nonlinear_margins(states[1:, :2], obstacles, x0[:2]),
        start=f"least_risk:{best}",
        extras=extras,
    )


def _unicycle_candidates(
    result: PlanResult,
    previous_control: np.ndarray,
    x0: np.ndarray,
    config: PlannerConfig,
    limits: ControlLimits,
) -> dict[str, np.ndarray]:
    """The constant ``[v, ω]`` manoeuvres (N, 2) of a velocity unicycle, by name."""
    N = config.horizon
    v_lo, v_hi = float(limits.lower[0]), float(limits.upper[0])
    w_hi = float(min(-limits.lower[1], limits.upper[1]))
    slow = min(config.slack_speed, v_hi)
    cands: dict[str, np.ndarray] = {
        "brake": limits.brake(N, previous_control, x0),
        "slow_plan": np.column_stack(
            [np.clip(result.controls[:, 0], max(v_lo, -slow), slow), result.controls[:, 1]]
        ),
    }
    if slow > 0:
        cands["yield_left"] = np.tile([slow, w_hi], (N, 1))
        cands["yield_right"] = np.tile([slow, -w_hi], (N, 1))
    if v_hi > slow and w_hi > 0:
        for deg in ESCAPE_HEADINGS:
            cands[f"escape_{deg}"] = escape_controls(
                np.deg2rad(deg), N, config.dt, slow, v_hi, w_hi
            )
        for deg in ESCAPE_HEADINGS:
            if deg != 0:
                cands[f"sprint_{deg}"] = escape_controls(
                    np.deg2rad(deg), N, config.dt, v_hi, v_hi, w_hi
                )
    if v_lo < 0:
        back = max(v_lo, -config.slack_speed)
        cands["back_off"] = np.tile([back, 0.0], (N, 1))
        cands["back_left"] = np.tile([back, w_hi], (N, 1))
        cands["back_right"] = np.tile([back, -w_hi], (N, 1))
    return cands


def _pursuit_candidates(
    result: PlanResult,
    previous_control: np.ndarray,
    x0: np.ndarray,
    model: DynamicsModel,
    config: PlannerConfig,
    limits: ControlLimits,
) -> dict[str, np.ndarray]:
    """Braking and pursuit rollouts (N, nu) aside and back, for any other model, by name."""
    N = config.horizon
    h = model.heading_index
    if h is not None:
        heading = float(x0[h])
    else:
        d = np.asarray(result.states[-1][:2] - x0[:2], dtype=np.float64)
        heading = float(np.arctan2(d[1], d[0])) if float(np.hypot(d[0], d[1])) > 1e-9 else 0.0
    v_hi = float(limits.speed)
    slow = min(config.slack_speed, v_hi)

    def toward(angle: float, speed: float) -> np.ndarray:
        target = x0[:2] + 10.0 * np.array([np.cos(heading + angle), np.sin(heading + angle)])
        return limits.steer(x0, [target], previous_control, speed, N)

    cands: dict[str, np.ndarray] = {"brake": limits.brake(N, previous_control, x0)}
    if slow > 0:
        cands["yield_left"] = toward(0.5 * np.pi, slow)
        cands["yield_right"] = toward(-0.5 * np.pi, slow)
    if v_hi > slow:
        cands["dodge_left"] = toward(0.5 * np.pi, v_hi)
        cands["dodge_right"] = toward(-0.5 * np.pi, v_hi)
    if slow > 0 and (h is None or config.v_bounds[0] < 0):
        cands["back_off"] = toward(np.pi, slow)
    return cands
