"""A Nav2-style robot-stack adapter: controller plugin interface, goal checker, messages.

:class:`SQPController` is sqpnav's planner behind ``nav2_core::Controller``'s
interface, :class:`SimpleGoalChecker` Nav2's goal checker, and
:mod:`sqpnav.nav2.messages` dataclasses with the ROS 2 message field names;
:func:`load_controller_server` reads a Nav2 parameter file. Plain Python: a
ROS 2 node is a thin wrapper (docs/nav2.md).
"""

from sqpnav.nav2.controller import (
    ControllerException,
    ControllerParams,
    ControllerServerParams,
    SQPController,
    load_controller_server,
)
from sqpnav.nav2.goal_checker import GoalCheckerParams, SimpleGoalChecker
from sqpnav.nav2.messages import (
    Header,
    Path,
    Point,
    Pose,
    PoseStamped,
    Quaternion,
    Time,
    Twist,
    TwistStamped,
    Vector3,
    path_from_xy,
    pose_from_xyyaw,
    quaternion_from_yaw,
    yaw_from_quaternion,
)

__all__ = [
    "ControllerException",
    "ControllerParams",
    "ControllerServerParams",
    "GoalCheckerParams",
    "Header",
    "Path",
    "Point",
    "Pose",
    "PoseStamped",
    "Quaternion",
    "SQPController",
    "SimpleGoalChecker",
    "Time",
    "Twist",
    "TwistStamped",
    "Vector3",
    "load_controller_server",
    "path_from_xy",
    "pose_from_xyyaw",
    "quaternion_from_yaw",
    "yaw_from_quaternion",
]
