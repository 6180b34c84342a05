"""Message-shaped dataclasses with the field names of the ROS 2 messages.

``builtin_interfaces/Time``, ``std_msgs/Header``, ``geometry_msgs/Point``,
``Quaternion``, ``Pose``, ``PoseStamped``, ``Vector3``, ``Twist``,
``TwistStamped`` and ``nav_msgs/Path``: the same fields (``header.stamp.sec``,
``pose.orientation.w``, ``twist.linear.x``, ``poses``), mutable and defaulting
to zero like the generated Python classes, so that code written against
:mod:`sqpnav.nav2` reads like an rclpy node, and a node converts field by field.
Units as in ROS (REP 103): [m], [rad], [m/s], [rad/s], frames right-handed,
``z`` up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sqpnav._validation import FloatArray

__all__ = [
    "Header",
    "Path",
    "Point",
    "Pose",
    "PoseStamped",
    "Quaternion",
    "Time",
    "Twist",
    "TwistStamped",
    "Vector3",
    "path_from_xy",
    "pose_from_xyyaw",
    "quaternion_from_yaw",
    "yaw_from_quaternion",
]


@dataclass
class Time:
    """``builtin_interfaces/Time``: ``sec`` [s] and ``nanosec`` [ns]."""

    sec: int = 0
    nanosec: int = 0

    @classmethod
    def from_seconds(cls, t: float) -> Time:
        """The stamp of ``t`` seconds (``nanosec`` in [0, 1e9))."""
        sec, nanosec = divmod(round(t * 1e9), 1_000_000_000)
        return cls(int(sec), int(nanosec))

    def to_seconds(self) -> float:
        """``sec + nanosec·1e-9`` [s]."""
        return self.sec + self.nanosec * 1e-9


@dataclass
class Header:
    """``std_msgs/Header``: ``stamp`` and ``frame_id``."""

    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Point:
    """``geometry_msgs/Point`` [m]."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


@dataclass
class Quaternion:
    """``geometry_msgs/Quaternion`` (identity by default)."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    w: float = 1.0


@dataclass
class Pose:
    """``geometry_msgs/Pose``: ``position`` [m], ``orientation``."""

    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseStamped:
    """``geometry_msgs/PoseStamped``."""

    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class Vector3:
    """``geometry_msgs/Vector3``."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


@dataclass
class Twist:
    """``geometry_msgs/Twist``: ``linear`` [m/s] and ``angular`` [rad/s] (body frame)."""

    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistStamped:
    """``geometry_msgs/TwistStamped``."""

    header: Header = field(default_factory=Header)
    twist: Twist = field(default_factory=Twist)


@dataclass
class Path:
    """``nav_msgs/Path``: ``header`` and ``poses`` (a list of :class:`PoseStamped`)."""

    header: Header = field(default_factory=Header)
    poses: list[PoseStamped] = field(default_factory=list)

    def xy(self) -> FloatArray:
        """The positions of the poses, (K, 2) [m]."""
        return np.array([[p.pose.position.x, p.pose.position.y] for p in self.poses]).reshape(-1, 2)


def quaternion_from_yaw(yaw: float) -> Quaternion:
    """The rotation by ``yaw`` [rad] about ``z``."""
    return Quaternion(0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def yaw_from_quaternion(q: Quaternion) -> float:
    """The yaw [rad] in (−π, π] of ``q`` (its rotation about ``z``; ``q`` need not be unit)."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def pose_from_xyyaw(
    x: float, y: float, yaw: float, frame_id: str = "map", stamp: float = 0.0
) -> PoseStamped:
    """A :class:`PoseStamped` at ``(x, y)`` [m] with heading ``yaw`` [rad]."""
    return PoseStamped(
        Header(Time.from_seconds(stamp), frame_id),
        Pose(Point(float(x), float(y), 0.0), quaternion_from_yaw(float(yaw))),
    )


def path_from_xy(points: FloatArray, frame_id: str = "map", stamp: float = 0.0) -> Path:
    """A :class:`Path` through ``points`` (K, 2) [m], each pose facing the next point."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    poses = []
    for i, p in enumerate(pts):
        d = pts[min(i + 1, len(pts) - 1)] - pts[max(i - 1, 0) if i == len(pts) - 1 else i]
        yaw = math.atan2(d[1], d[0]) if np.any(d) else 0.0
        poses.append(pose_from_xyyaw(p[0], p[1], yaw, frame_id, stamp))
    return Path(Header(Time.from_seconds(stamp), frame_id), poses)
