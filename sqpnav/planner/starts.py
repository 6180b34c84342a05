"""Initial nominal control sequences for SQP.

The first SQP run of a step starts from the previous plan shifted by one step
(``"warm"``) or, without one, from a pure-pursuit rollout toward the goal
(``"rollout"``). When that run violates a chance constraint, the alternatives
are topologically different: stop, and pass left or right of the most
conflicting obstacle (:func:`alternative_starts`).
"""

from __future__ import annotations

import numpy as np

from sqpnav.planner.limits import ControlLimits
from sqpnav.planner.no_safe_plan import escape_controls
from sqpnav.sqp import ConstraintData

__all__ = [
    "Start",
    "alternative_starts",
    "first_start",
    "goal_rollout",
    "pass_points",
    "reference_rollout",
    "stalled_starts",
    "steer_rollout",
]

#: a named initial nominal: ``(name, controls (N, 2))``
Start = tuple[str, np.ndarray]


def steer_rollout(
    x0: np.ndarray,
    targets: list[np.ndarray],
    previous_control: np.ndarray,
    speed: float,
    limits: ControlLimits,
    horizon: int,
    dt: float,
) -> np.ndarray:
    """Controls (N, nu) of the model's pursuit rollout through ``targets`` (2,) [m] at ``speed``.

    The model's :meth:`~sqpnav.models.DynamicsModel.steer` (the unicycles: heading
    gain 2 /s, speed reduced by ``cos`` of the heading error, then the rate
    limits and bounds; a target counts as passed within 0.3 m). ``dt`` must be
    the limits' step.
    """
    assert dt == limits.dt
    return limits.steer(x0, targets, previous_control, speed, horizon)


def goal_rollout(
    x0: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    limits: ControlLimits,
    horizon: int,
    dt: float,
) -> np.ndarray:
    """Controls (N, 2) steering straight for ``goal`` (2,) [m] at the top speed."""
    return steer_rollout(x0, [goal], previous_control, limits.speed, limits, horizon, dt)


def reference_rollout(
    x0: np.ndarray,
    reference: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    limits: ControlLimits,
    horizon: int,
    dt: float,
) -> np.ndarray:
    """Controls (N, 2) steering through the reference stages (N, 2) [m], then ``goal`` (2,) [m].

    At the top speed. Without a reference of its own the planner's reference is
    the goal at every stage, and this is :func:`goal_rollout`. With a route's
    reference (a corridor, a door) the rollout turns toward the route instead of
    driving straight at a goal behind a wall: a robot stopped beside a door,
    facing the wall, gets a restart that turns round and heads for the door
    (at ``v = 0`` turning has no first-order effect, so a warm start at rest
    cannot find that turn by itself).
    """
    targets = [*np.asarray(reference, dtype=np.float64), np.asarray(goal, dtype=np.float64)]
    return steer_rollout(x0, targets, previous_control, limits.speed, limits, horizon, dt)


def first_start(
    previous_controls: np.ndarray | None,
    control_from_memory: bool,
    x0: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    limits: ControlLimits,
    horizon: int,
    dt: float,
) -> Start:
    """The previous plan (N, 2) shifted by one step (``"warm"``), else the goal rollout.

    With a measured ``previous_control`` (``control_from_memory`` false) the
    shifted plan is projected onto the rate limits from it.
    """
    if previous_controls is None:
        return ("rollout", goal_rollout(x0, goal, previous_control, limits, horizon, dt))
    shifted = np.concatenate([previous_controls[1:], previous_controls[-1:]])
    if not control_from_memory:
        shifted = limits.project(shifted, previous_control, x0)
    return ("warm", shifted)


def alternative_starts(
    x0: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    obstacles: ConstraintData,
    margins: np.ndarray,
    limits: ControlLimits,
    dt: float,
) -> list[Start]:
    """Stop, and pass left / right of the most conflicting obstacle.

    Parameters
    ----------
    x0 : (3,)
        Current state.
    goal : (2,)
        [m].
    previous_control : (2,)
        ``u_{−1}`` [m/s, rad/s].
    obstacles : ConstraintData
        The constrained obstacles.
    margins : (N, M)
        Nonlinear margins [m] of the first run; the smallest picks the obstacle
        and stage to pass.
    limits : ControlLimits
    dt : float
        [s].
    """
    N = margins.shape[0]
    alts: list[Start] = [("stop", limits.brake(N, previous_control, x0))]
    speed = limits.speed
    for name, way in pass_points(x0, goal, obstacles, margins, limits):
        alts.append((name, steer_rollout(x0, [way, goal], previous_control, speed, limits, N, dt)))
    return alts


def pass_points(
    x0: np.ndarray,
    goal: np.ndarray,
    obstacles: ConstraintData,
    margins: np.ndarray,
    limits: ControlLimits,
) -> list[tuple[str, np.ndarray]]:
    """``("left", p), ("right", p)``: points (2,) [m] beside the most conflicting obstacle.

    The obstacle and stage of the smallest margin in ``margins`` (N, M); the
    points lie across the direction to the goal (the robot's heading at the
    goal), its safety radius plus ``z·σ_max`` plus 0.3 m from its mean. Empty
    without obstacles.
    """
    if not obstacles.num_obstacles:
        return []
    k, j = np.unravel_index(int(np.argmin(margins)), margins.shape)
    mu = obstacles.means[j, k]
    heading = goal - x0[:2]
    norm = float(np.linalg.norm(heading))
    h = limits.model.heading_index
    if norm > 1e-9:
        heading = heading / norm
    else:  # at the goal: the robot's heading (or +x without one)
        heading = np.array([np.cos(x0[h]), np.sin(x0[h])]) if h is not None else np.eye(2)[0]
    left = np.array([-heading[1], heading[0]])
    s_max = float(np.sqrt(np.linalg.eigvalsh(obstacles.covariances[j, k]).max()))
    clearance = float(obstacles.safety_radii[j] + obstacles.z[k, j] * s_max + 0.3)
    return [(name, mu + sign * clearance * left) for name, sign in (("left", 1.0), ("right", -1.0))]


def stalled_starts(
    x0: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    obstacles: ConstraintData,
    margins: np.ndarray,
    limits: ControlLimits,
    dt: float,
) -> list[Start]:
    """Ways out of a plan at rest: turn on the spot toward a pass point, then drive.

    For a velocity unicycle (controls ``[v, ω]``, a heading, no velocity
    states): ``turn_left`` / ``turn_right`` turn at rest at ``ω_max`` until the
    heading points at the :func:`pass_points` point, then go straight at the top
    speed (projected on the rate limits). A robot stopped face to face with a
    person cannot move forward at any heading within 90° of them without closing
    in, so the pursuit starts of :func:`alternative_starts` (which move while
    they turn) start with a violated constraint; turning first does not. Other
    models get the pursuit starts ``left`` / ``right``. Arguments as for
    :func:`alternative_starts`.
    """
    N = margins.shape[0]
    model = limits.model
    h = model.heading_index
    if h is None or model.integrators:
        return alternative_starts(x0, goal, previous_control, obstacles, margins, limits, dt)[1:]
    w_max = float(min(-limits.lower[1], limits.upper[1]))
    out: list[Start] = []
    for name, way in pass_points(x0, goal, obstacles, margins, limits):
        d = way - x0[:2]
        turn = float(np.angle(np.exp(1j * (np.arctan2(d[1], d[0]) - x0[h]))))
        controls = escape_controls(turn, N, dt, 0.0, limits.speed, w_max)
        out.append((f"turn_{name}", limits.project(controls, previous_control, x0)))
    return out
