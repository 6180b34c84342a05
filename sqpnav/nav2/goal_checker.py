"""A goal checker with the interface and semantics of Nav2's ``SimpleGoalChecker``.

``is_goal_reached(query_pose, goal_pose, velocity)`` is true when the robot
is within ``xy_goal_tolerance`` [m] of the goal position and its heading
within ``yaw_goal_tolerance`` [rad] of the goal's. With ``stateful`` (Nav2's
default) the position is checked only until it has once been met: a robot
that then turns in place to the goal heading is not sent back by a small
localization jump. ``reset()`` (Nav2 calls it for each new goal) starts over.
With ``symmetric_yaw_tolerance`` the goal heading plus π is accepted too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from sqpnav._validation import flag, nonnegative
from sqpnav.nav2.messages import Pose, Quaternion, Twist, Vector3, yaw_from_quaternion

__all__ = ["GoalCheckerParams", "SimpleGoalChecker"]


@dataclass(frozen=True)
class GoalCheckerParams:
    """Parameters of :class:`SimpleGoalChecker` (Nav2's names and defaults).

    Attributes
    ----------
    plugin : str
        The plugin name in the parameter file (informational).
    xy_goal_tolerance : float
        [m], ≥ 0.
    yaw_goal_tolerance : float
        [rad], ≥ 0.
    stateful : bool
    symmetric_yaw_tolerance : bool
    """

    plugin: str = "nav2_controller::SimpleGoalChecker"
    xy_goal_tolerance: float = 0.25
    yaw_goal_tolerance: float = 0.25
    stateful: bool = True
    symmetric_yaw_tolerance: bool = False

    def __post_init__(self) -> None:
        for name in ("xy_goal_tolerance", "yaw_goal_tolerance"):
            object.__setattr__(self, name, nonnegative(name, getattr(self, name)))
        for name in ("stateful", "symmetric_yaw_tolerance"):
            object.__setattr__(self, name, flag(name, getattr(self, name)))


def _angle_difference(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2.0 * math.pi) - math.pi)


class SimpleGoalChecker:
    """Nav2's ``SimpleGoalChecker`` in Python (see the module docstring).

    Parameters
    ----------
    params : GoalCheckerParams, optional
    """

    def __init__(self, params: GoalCheckerParams | None = None) -> None:
        self.params = params if params is not None else GoalCheckerParams()
        self._check_xy = True

    def initialize(self, params: GoalCheckerParams | None = None, **_: Any) -> None:
        """Nav2's ``initialize``: take new parameters (when given) and reset."""
        if params is not None:
            self.params = params
        self.reset()

    def reset(self) -> None:
        """Check the position again (a new goal)."""
        self._check_xy = True

    def is_goal_reached(self, query_pose: Pose, goal_pose: Pose, velocity: Twist) -> bool:
        """Whether ``query_pose`` meets the tolerances around ``goal_pose`` (velocity unused)."""
        p = self.params
        if self._check_xy:
            dx = query_pose.position.x - goal_pose.position.x
            dy = query_pose.position.y - goal_pose.position.y
            if dx * dx + dy * dy > p.xy_goal_tolerance**2:
                return False
            if p.stateful:
                self._check_xy = False
        yaw = yaw_from_quaternion(query_pose.orientation)
        goal_yaw = yaw_from_quaternion(goal_pose.orientation)
        err = _angle_difference(yaw, goal_yaw)
        if p.symmetric_yaw_tolerance:
            err = min(err, _angle_difference(yaw, goal_yaw + math.pi))
        return err <= p.yaw_goal_tolerance

    def get_tolerances(self) -> tuple[Pose, Twist]:
        """``(pose_tolerance, velocity_tolerance)`` as Nav2's ``getTolerances`` fills them.

        The pose tolerance has ``position.x = position.y = xy_goal_tolerance`` and
        the orientation of a ``yaw_goal_tolerance`` rotation; the velocity
        tolerance is unbounded (``-inf`` fields: this checker ignores velocity).
        """
        p = self.params
        half = 0.5 * p.yaw_goal_tolerance
        pose = Pose()
        pose.position.x = pose.position.y = p.xy_goal_tolerance
        pose.orientation = Quaternion(0.0, 0.0, math.sin(half), math.cos(half))
        low = -math.inf
        return pose, Twist(Vector3(low, low, low), Vector3(low, low, low))
