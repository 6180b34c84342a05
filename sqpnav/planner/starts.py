"""Initial nominal control sequences for SQP.

The first SQP run of a step starts from the previous plan shifted by one step
(``"warm"``) or, without one, from a pure-pursuit rollout toward the goal
(``"rollout"``). When that run violates a chance constraint, the alternatives
are topologically different: stop, and pass left or right of the most
conflicting obstacle (:func:`alternative_starts`).
"""

from __future__ import annotations

import math

import numpy as np

from sqpnav.planner.limits import ControlLimits
from sqpnav.sqp import ConstraintData

__all__ = ["Start", "alternative_starts", "first_start", "goal_rollout", "steer_rollout"]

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
    """Controls (N, 2) of a pure-pursuit rollout through ``targets`` (2,) [m] at ``speed`` [m/s].

    Heading gain 2 /s, speed reduced by ``cos`` of the heading error, then the
    rate limits and bounds; a target counts as passed within 0.3 m. Scalar
    Python arithmetic: this runs every step, and numpy on 2-vectors is slower.
    """
    px, py, th = float(x0[0]), float(x0[1]), float(x0[2])
    lv, lw = float(previous_control[0]), float(previous_control[1])
    rv, rw = float(limits.rate[0]), float(limits.rate[1])
    vlo, wlo = float(limits.lower[0]), float(limits.lower[1])
    vhi, whi = float(limits.upper[0]), float(limits.upper[1])
    pts = [(float(t[0]), float(t[1])) for t in targets]
    out = np.empty((horizon, 2))
    ti = 0
    for k in range(horizon):
        while ti < len(pts) - 1 and math.hypot(pts[ti][0] - px, pts[ti][1] - py) < 0.3:
            ti += 1
        dx, dy = pts[ti][0] - px, pts[ti][1] - py
        err = (math.atan2(dy, dx) - th + math.pi) % (2.0 * math.pi) - math.pi
        v = min(speed, math.hypot(dx, dy) / dt) * max(0.0, math.cos(err))
        v = min(max(min(max(v, lv - rv), lv + rv), vlo), vhi)
        w = min(max(min(max(2.0 * err, lw - rw), lw + rw), wlo), whi)
        out[k, 0], out[k, 1] = lv, lw = v, w
        px += dt * v * math.cos(th)
        py += dt * v * math.sin(th)
        th += dt * w
    return out


def goal_rollout(
    x0: np.ndarray,
    goal: np.ndarray,
    previous_control: np.ndarray,
    limits: ControlLimits,
    horizon: int,
    dt: float,
) -> np.ndarray:
    """Controls (N, 2) steering straight for ``goal`` (2,) [m] at the top speed."""
    return steer_rollout(x0, [goal], previous_control, float(limits.upper[0]), limits, horizon, dt)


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
        shifted = limits.project(shifted, previous_control)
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
    alts: list[Start] = [("stop", limits.brake(N, previous_control))]
    if obstacles.num_obstacles:
        k, j = np.unravel_index(int(np.argmin(margins)), margins.shape)
        mu = obstacles.means[j, k]
        heading = goal - x0[:2]
        norm = float(np.linalg.norm(heading))
        heading = heading / norm if norm > 1e-9 else np.array([np.cos(x0[2]), np.sin(x0[2])])
        left = np.array([-heading[1], heading[0]])
        s_max = float(np.sqrt(np.linalg.eigvalsh(obstacles.covariances[j, k]).max()))
        clearance = float(obstacles.safety_radii[j] + obstacles.z[k, j] * s_max + 0.3)
        speed = float(limits.upper[0])
        for name, sign in (("left", 1.0), ("right", -1.0)):
            way = mu + sign * clearance * left
            alts.append(
                (name, steer_rollout(x0, [way, goal], previous_control, speed, limits, N, dt))
            )
    return alts
