"""Record crowd-simulator episodes as ROS 2 MCAP files (docs/ros2.md).

:class:`RecordingPolicy` wraps any :class:`~sqpnav.sim.policy.RobotPolicy`
and keeps what it saw and decided at every step; :func:`write_recording`
turns that into an MCAP file with ROS 2 CDR messages on the topics a
navigation stack uses, stamped with the simulation clock;
:func:`record_episode` runs one episode and does both.

Topics (frames: ``map`` = ``odom`` = the simulator's world frame, ``base_link``
on the robot):

=====================  ======================================  ====================================
topic                  type                                    when
=====================  ======================================  ====================================
``/tf_static``         ``tf2_msgs/msg/TFMessage``              once: ``map → odom`` identity
``/map``               ``nav_msgs/msg/OccupancyGrid``          once, when the scenario has walls
``/goal_pose``         ``geometry_msgs/msg/PoseStamped``       once, in ``map``
``/plan``              ``nav_msgs/msg/Path``                   once: straight start → goal
``/odom``              ``nav_msgs/msg/Odometry``               every step and the final state
``/tf``                ``tf2_msgs/msg/TFMessage``              with ``/odom``: ``odom → base_link``
``/tracked_people``    ``visualization_msgs/msg/MarkerArray``  every step: what the policy saw
``/predicted_people``  ``visualization_msgs/msg/MarkerArray``  every step with a prediction
``/local_plan``        ``nav_msgs/msg/Path``                   every step with a planned trajectory
``/cmd_vel``           ``geometry_msgs/msg/Twist``             every step: the policy's command
=====================  ======================================  ====================================
"""

from __future__ import annotations

import contextlib
import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sqpnav import __version__
from sqpnav._validation import FloatArray
from sqpnav.errors import ConfigError
from sqpnav.prediction import GaussianPrediction
from sqpnav.ros import cdr
from sqpnav.ros.definitions import full_definition
from sqpnav.sim.policy import (
    Decision,
    HolonomicCommand,
    Kinematics,
    Observation,
    RobotPolicy,
    UnicycleCommand,
)
from sqpnav.sim.runner import EpisodeTask
from sqpnav.sim.scenarios import Scenario
from sqpnav.sim.sensing import SensingConfig
from sqpnav.sim.world import EpisodeLog, run_episode

__all__ = [
    "MARKER_NAMESPACES",
    "TOPICS",
    "RecordOptions",
    "RecordingPolicy",
    "StepRecord",
    "command_twist",
    "ellipse_points",
    "occupancy_from_walls",
    "record_episode",
    "record_task",
    "recording_name",
    "write_recording",
    "yaw_quaternion",
]

#: Topic → ROS 2 type of every topic sqpnav writes.
TOPICS: dict[str, str] = {
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/map": "nav_msgs/msg/OccupancyGrid",
    "/goal_pose": "geometry_msgs/msg/PoseStamped",
    "/plan": "nav_msgs/msg/Path",
    "/odom": "nav_msgs/msg/Odometry",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tracked_people": "visualization_msgs/msg/MarkerArray",
    "/predicted_people": "visualization_msgs/msg/MarkerArray",
    "/local_plan": "nav_msgs/msg/Path",
    "/cmd_vel": "geometry_msgs/msg/Twist",
}

#: Marker namespaces: person bodies (CYLINDER, id = person), their velocities (ARROW whose
#: pose is the person's position and whose points are (0, 0, 0) and (vx, vy, 0) [m/s × 1 s]),
#: static obstacle discs (CYLINDER), predicted 2σ ellipses (LINE_LIST per person).
MARKER_NAMESPACES = {
    "people": "people",
    "velocity": "people_velocity",
    "static": "static_obstacles",
    "prediction": "prediction_2sigma",
}

_CYLINDER, _ARROW, _LINE_LIST, _DELETEALL = 3, 0, 5, 3
_PERSON_COLOR = (0.12, 0.47, 0.71, 0.8)
_STATIC_COLOR = (0.4, 0.4, 0.4, 0.9)
_ELLIPSE_COLOR = (0.84, 0.15, 0.16, 0.8)
_IDENTITY_Q = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class RecordOptions:
    """How episodes are written (frozen, validated).

    Attributes
    ----------
    map_frame, odom_frame, base_frame : str
        Frame ids (``map`` and ``odom`` coincide: an identity ``/tf_static``).
    ellipse_fractions : tuple of float
        Horizon fractions in (0, 1] whose predicted 2σ ellipses are drawn (stage
        ``max(1, round(N·f))``; the renderer's default stages).
    ellipse_segments : int
        Segments per ellipse (>= 3).
    person_height : float
        Height of the person cylinders [m] (display only).
    map_resolution : float
        Cell size of ``/map`` when the scenario has walls [m].
    plan_spacing : float
        Pose spacing of the straight ``/plan`` [m].
    start_time_ns : int
        Time stamp of simulation time 0 [ns] (default 0: stamps are the sim clock).
    compression : str
        MCAP chunk compression: ``zstd``, ``lz4`` or ``none``.
    """

    map_frame: str = "map"
    odom_frame: str = "odom"
    base_frame: str = "base_link"
    ellipse_fractions: tuple[float, ...] = (0.25, 0.5, 0.75, 1.0)
    ellipse_segments: int = 16
    person_height: float = 1.7
    map_resolution: float = 0.05
    plan_spacing: float = 0.1
    start_time_ns: int = 0
    compression: str = "lz4"

    def __post_init__(self) -> None:
        for name in ("map_frame", "odom_frame", "base_frame"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value:
                raise ConfigError(f"{name} must be a non-empty string, got {value!r}")
        fr = tuple(self.ellipse_fractions)
        if not fr or any(not (0.0 < float(f) <= 1.0) for f in fr):
            raise ConfigError(f"ellipse_fractions must be in (0, 1], got {self.ellipse_fractions}")
        if isinstance(self.ellipse_segments, bool) or int(self.ellipse_segments) < 3:
            raise ConfigError(f"ellipse_segments must be >= 3, got {self.ellipse_segments!r}")
        for name in ("person_height", "map_resolution", "plan_spacing"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.compression not in ("zstd", "lz4", "none"):
            raise ConfigError(
                f"compression must be 'zstd', 'lz4' or 'none', got {self.compression!r}"
            )

    def stages(self, horizon: int) -> list[int]:
        """Prediction stages drawn for a horizon of ``horizon`` steps (sorted, unique)."""
        return sorted({max(1, min(horizon, round(horizon * f))) for f in self.ellipse_fractions})


@dataclass(frozen=True, eq=False)
class StepRecord:
    """What a policy saw and decided at one step (copies, never the policy's arrays).

    Attributes
    ----------
    time : float
        Simulation time [s].
    robot_state : ndarray, shape (3,)
        ``[x, y, θ]`` [m, m, rad].
    robot_velocity : ndarray, shape (2,)
        World-frame velocity over the previous step [m/s].
    goal : ndarray, shape (2,)
        [m].
    human_positions, human_velocities : ndarray, shape (M, 2)
        What the policy saw [m], [m/s].
    human_radii : ndarray, shape (M,)
        [m].
    static_discs : ndarray, shape (K, 3)
        ``[x, y, r]`` [m].
    command : UnicycleCommand or HolonomicCommand
    planned_states : ndarray, shape (N+1, 3), optional
    prediction : GaussianPrediction, optional
    """

    time: float
    robot_state: FloatArray
    robot_velocity: FloatArray
    goal: FloatArray
    human_positions: FloatArray
    human_velocities: FloatArray
    human_radii: FloatArray
    static_discs: FloatArray
    command: UnicycleCommand | HolonomicCommand
    planned_states: FloatArray | None = None
    prediction: GaussianPrediction | None = None


class RecordingPolicy:
    """A policy wrapper that records every observation and decision (see :class:`StepRecord`).

    Parameters
    ----------
    policy : RobotPolicy
        The wrapped policy; its decisions pass through unchanged.
    """

    def __init__(self, policy: RobotPolicy) -> None:
        self.policy = policy
        self.name: str = policy.name
        self.kinematics: Kinematics = policy.kinematics
        self.steps: list[StepRecord] = []

    def reset(self) -> None:
        """Reset the wrapped policy and forget the recorded steps."""
        self.policy.reset()
        self.steps = []

    def act(self, observation: Observation) -> Decision:
        """Ask the wrapped policy, record, and return its decision."""
        decision = self.policy.act(observation)
        o = observation
        planned = decision.planned_states
        self.steps.append(
            StepRecord(
                time=float(o.time),
                robot_state=np.array(o.robot_state, dtype=np.float64),
                robot_velocity=np.array(o.robot_velocity, dtype=np.float64),
                goal=np.array(o.goal, dtype=np.float64),
                human_positions=np.array(o.human_positions, dtype=np.float64).reshape(-1, 2),
                human_velocities=np.array(o.human_velocities, dtype=np.float64).reshape(-1, 2),
                human_radii=np.array(o.human_radii, dtype=np.float64).reshape(-1),
                static_discs=np.array(o.static_discs, dtype=np.float64).reshape(-1, 3),
                command=decision.command,
                planned_states=None if planned is None else np.array(planned, dtype=np.float64),
                prediction=decision.prediction,
            )
        )
        return decision


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion ``(x, y, z, w)`` of a rotation by ``yaw`` [rad] about z."""
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))


def ellipse_points(mean: FloatArray, cov: FloatArray, segments: int) -> FloatArray:
    """Vertices of the 2σ ellipse of ``N(mean, cov)`` at ``segments`` equally spaced angles.

    Parameters
    ----------
    mean : ndarray, shape (..., 2)
        [m].
    cov : ndarray, shape (..., 2, 2)
        [m²].
    segments : int

    Returns
    -------
    ndarray, shape (..., segments, 2)
        ``mean + 2 L (cos a, sin a)`` with ``L Lᵀ = cov`` (``L`` the Cholesky factor), so
        the vertices' sample covariance about ``mean`` is exactly ``2·cov`` and every vertex
        is at Mahalanobis distance 2 (docs/ros2.md).
    """
    a = cov[..., 0, 0]
    b = 0.5 * (cov[..., 0, 1] + cov[..., 1, 0])
    c = cov[..., 1, 1]
    l11 = np.sqrt(np.clip(a, 0.0, None))  # Cholesky factor of the 2×2 blocks, closed form
    l21 = np.divide(b, l11, out=np.zeros_like(b), where=l11 > 0.0)
    l22 = np.sqrt(np.clip(c - l21 * l21, 0.0, None))
    ang = 2.0 * math.pi * np.arange(segments) / segments
    cs, sn = np.cos(ang), np.sin(ang)
    x = mean[..., 0, None] + 2.0 * l11[..., None] * cs
    y = mean[..., 1, None] + 2.0 * (l21[..., None] * cs + l22[..., None] * sn)
    return np.stack([x, y], axis=-1)


def _stamp(t: float, options: RecordOptions) -> int:
    return options.start_time_ns + round(t * 1e9)


def _people_markers(step: StepRecord, options: RecordOptions) -> list[cdr.MarkerSpec]:
    h = options.person_height
    out = [cdr.MarkerSpec("", 0, 0, action=_DELETEALL)]
    for j, (p, v, r) in enumerate(
        zip(step.human_positions, step.human_velocities, step.human_radii, strict=True)
    ):
        pos = (float(p[0]), float(p[1]), 0.5 * h)
        out.append(
            cdr.MarkerSpec(
                MARKER_NAMESPACES["people"], j, _CYLINDER, pos, _IDENTITY_Q,
                (2.0 * float(r), 2.0 * float(r), h), _PERSON_COLOR,
            )
        )  # fmt: skip
        pts = np.array([[0.0, 0.0, 0.0], [float(v[0]), float(v[1]), 0.0]])
        out.append(
            cdr.MarkerSpec(
                MARKER_NAMESPACES["velocity"], j, _ARROW, (pos[0], pos[1], 0.0), _IDENTITY_Q,
                (0.05, 0.1, 0.1), _PERSON_COLOR, points=pts,
            )
        )  # fmt: skip
    for j, d in enumerate(step.static_discs):
        out.append(
            cdr.MarkerSpec(
                MARKER_NAMESPACES["static"], j, _CYLINDER, (float(d[0]), float(d[1]), 0.25),
                _IDENTITY_Q, (2.0 * float(d[2]), 2.0 * float(d[2]), 0.5), _STATIC_COLOR,
            )
        )  # fmt: skip
    return out


def _prediction_markers(
    pred: GaussianPrediction, stages: Sequence[int], segments: int
) -> list[cdr.MarkerSpec]:
    out = [cdr.MarkerSpec("", 0, 0, action=_DELETEALL)]
    if pred.num_obstacles == 0:
        return out
    idx = list(stages)
    verts = ellipse_points(pred.means[:, idx], pred.covariances[:, idx], segments)  # (M,K,S,2)
    nxt = np.roll(verts, -1, axis=2)
    seg = np.stack([verts, nxt], axis=3).reshape(verts.shape[0], -1, 2)  # (M, K·S·2, 2)
    pts = np.concatenate([seg, np.zeros((*seg.shape[:2], 1))], axis=2)
    for j in range(pts.shape[0]):
        out.append(
            cdr.MarkerSpec(
                MARKER_NAMESPACES["prediction"], j, _LINE_LIST, scale=(0.02, 0.0, 0.0),
                color=_ELLIPSE_COLOR, points=pts[j],
            )
        )  # fmt: skip
    return out


def _path_message(stamp: int, frame: str, states: FloatArray) -> bytes:
    s = np.asarray(states, dtype=np.float64).reshape(-1, 3)
    pos = np.column_stack([s[:, :2], np.zeros(s.shape[0])])
    half = 0.5 * s[:, 2]
    quat = np.column_stack([np.zeros((s.shape[0], 2)), np.sin(half), np.cos(half)])
    return cdr.encode_path(stamp, frame, pos, quat)


def _straight_plan(start: FloatArray, goal: FloatArray, spacing: float) -> FloatArray:
    d = goal - start[:2]
    n = max(1, math.ceil(float(np.hypot(*d)) / spacing))
    s = np.linspace(0.0, 1.0, n + 1)[:, None]
    xy = start[None, :2] + s * d[None]
    yaw = math.atan2(float(d[1]), float(d[0])) if np.any(d) else float(start[2])
    return np.column_stack([xy, np.full(n + 1, yaw)])


def occupancy_from_walls(
    walls: Sequence[FloatArray], resolution: float, margin: float = 0.5
) -> tuple[np.ndarray, tuple[float, float]]:
    """Rasterize wall polygons: cells whose centre is inside a polygon are 100, others 0.

    Returns
    -------
    cells : ndarray of int8, shape (H, W)
        Row 0 at the lowest y.
    origin : (float, float)
        World position of cell (0, 0)'s lower-left corner [m].
    """
    pts = np.vstack([np.asarray(w, dtype=np.float64) for w in walls])
    lo = np.floor((pts.min(axis=0) - margin) / resolution) * resolution
    hi = pts.max(axis=0) + margin
    shape = np.ceil((hi - lo) / resolution).astype(int)
    xs = lo[0] + (np.arange(shape[0]) + 0.5) * resolution
    ys = lo[1] + (np.arange(shape[1]) + 0.5) * resolution
    gx, gy = np.meshgrid(xs, ys)  # (H, W)
    inside = np.zeros(gx.shape, dtype=bool)
    for poly in walls:
        p = np.asarray(poly, dtype=np.float64)
        q = np.roll(p, -1, axis=0)
        crossings = np.zeros(gx.shape, dtype=bool)
        for (x1, y1), (x2, y2) in zip(p, q, strict=True):  # even-odd rule
            if y1 == y2:
                continue
            straddles = (y1 > gy) != (y2 > gy)
            x_cross = x1 + (gy - y1) * (x2 - x1) / (y2 - y1)
            crossings ^= straddles & (gx < x_cross)
        inside |= crossings
    return np.where(inside, 100, 0).astype(np.int8), (float(lo[0]), float(lo[1]))


def recording_name(planner: str, scenario: Scenario, index: int) -> str:
    """File name of one episode: ``<planner>_<scenario>_h<M>_ep<index>.mcap``."""
    return f"{planner}_{scenario.name}_h{scenario.humans}_ep{index:04d}.mcap"


class _Channels:
    """Schemas and channels of one MCAP writer, registered on first use."""

    def __init__(self, writer: Any) -> None:
        self.writer = writer
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}

    def write(self, topic: str, data: bytes, stamp: int) -> None:
        ch = self.channels.get(topic)
        if ch is None:
            type_name = TOPICS[topic]
            sid = self.schemas.get(type_name)
            if sid is None:
                sid = self.writer.register_schema(
                    type_name, "ros2msg", full_definition(type_name).encode()
                )
                self.schemas[type_name] = sid
            # empty QoS: every rosbag2 version plays the topic with its default profile
            ch = self.writer.register_channel(topic, "cdr", sid, {"offered_qos_profiles": ""})
            self.channels[topic] = ch
        self.writer.add_message(ch, log_time=stamp, data=data, publish_time=stamp)


def command_twist(
    command: UnicycleCommand | HolonomicCommand, yaw: float
) -> tuple[float, float, float]:
    """``/cmd_vel`` of a command at heading ``yaw`` [rad]: ``(linear.x, linear.y, angular.z)``.

    Unicycle: ``(v, 0, ω)``. Holonomic: the world-frame ``(vx, vy)`` rotated into
    ``base_link`` (by ``−yaw``), no turn rate [m/s, m/s, rad/s].
    """
    if isinstance(command, UnicycleCommand):
        return float(command.v), 0.0, float(command.w)
    c, s = math.cos(yaw), math.sin(yaw)  # world → base_link
    vx, vy = float(command.vx), float(command.vy)
    return c * vx + s * vy, -s * vx + c * vy, 0.0


def write_recording(
    path: str | Path,
    steps: Sequence[StepRecord],
    log: EpisodeLog,
    metadata: dict[str, Any] | None = None,
    options: RecordOptions | None = None,
) -> Path:
    """Write one episode as an MCAP file (ROS 2 profile, CDR messages; see module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        Output ``.mcap`` file; written to a temporary file beside it, then renamed.
    steps : sequence of StepRecord
        From :class:`RecordingPolicy` (one per control step).
    log : EpisodeLog
        The episode's log: the final state after the last step, walls, start, goal.
    metadata : dict, optional
        Extra entries of the ``sqpnav`` metadata record (values JSON-encoded).
    options : RecordOptions, optional
    """
    from mcap.writer import CompressionType, Writer

    opt = options if options is not None else RecordOptions()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    compression = {
        "zstd": CompressionType.ZSTD,
        "lz4": CompressionType.LZ4,
        "none": CompressionType.NONE,
    }[opt.compression]
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")  # same directory: atomic rename
    try:
        with open(tmp, "wb") as f:
            writer = Writer(f, compression=compression)
            writer.start(profile="ros2", library=f"sqpnav {__version__}")
            ch = _Channels(writer)
            _write_messages(ch, steps, log, opt)
            meta = {
                "format": "sqpnav-mcap-1",
                "dt": log.dt,
                "robot_radius": log.robot_radius,
                "outcome": log.outcome,
                "time": log.time,
                "steps": log.steps,
                "goal": [float(v) for v in log.goal],
                "start": [float(v) for v in log.start],
                "map_frame": opt.map_frame,
                "odom_frame": opt.odom_frame,
                "base_frame": opt.base_frame,
                "ellipse_stages": _stages_used(steps, opt),
                "start_time_ns": opt.start_time_ns,
            }
            meta.update(metadata or {})
            writer.add_metadata("sqpnav", {k: json.dumps(v) for k, v in meta.items()})
            writer.finish()
        os.replace(tmp, out)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return out


def _stages_used(steps: Sequence[StepRecord], opt: RecordOptions) -> list[int]:
    for s in steps:
        if s.prediction is not None:
            return opt.stages(s.prediction.horizon)
    return []


def _write_messages(
    ch: _Channels, steps: Sequence[StepRecord], log: EpisodeLog, opt: RecordOptions
) -> None:
    t0 = _stamp(0.0, opt)
    ch.write(
        "/tf_static",
        cdr.encode_tf(
            [cdr.Transform(t0, opt.map_frame, opt.odom_frame, (0.0, 0.0, 0.0), _IDENTITY_Q)]
        ),
        t0,
    )
    if log.walls:
        cells, origin = occupancy_from_walls(log.walls, opt.map_resolution)
        ch.write(
            "/map",
            cdr.encode_occupancy_grid(
                t0, opt.map_frame, opt.map_resolution, (*origin, 0.0), _IDENTITY_Q, cells
            ),
            t0,
        )
    goal = np.asarray(log.goal, dtype=np.float64)
    plan = _straight_plan(np.asarray(log.start, dtype=np.float64), goal, opt.plan_spacing)
    ch.write(
        "/goal_pose",
        cdr.encode_pose_stamped(
            t0, opt.map_frame, (float(goal[0]), float(goal[1]), 0.0), yaw_quaternion(plan[-1, 2])
        ),
        t0,
    )
    ch.write("/plan", _path_message(t0, opt.map_frame, plan), t0)
    prev_yaw: float | None = None
    dt = float(log.dt)
    for step in steps:
        stamp = _stamp(step.time, opt)
        _write_odom(ch, stamp, step.robot_state, step.robot_velocity, prev_yaw, dt, opt)
        prev_yaw = float(step.robot_state[2])
        ch.write(
            "/tracked_people",
            cdr.encode_marker_array(stamp, opt.odom_frame, _people_markers(step, opt)),
            stamp,
        )
        if step.prediction is not None:
            markers = _prediction_markers(
                step.prediction, opt.stages(step.prediction.horizon), opt.ellipse_segments
            )
            ch.write(
                "/predicted_people", cdr.encode_marker_array(stamp, opt.odom_frame, markers), stamp
            )
        if step.planned_states is not None:
            plan_msg = _path_message(stamp, opt.odom_frame, step.planned_states)
            ch.write("/local_plan", plan_msg, stamp)
        vx, vy, wz = command_twist(step.command, float(step.robot_state[2]))
        ch.write("/cmd_vel", cdr.encode_twist((vx, vy, 0.0), (0.0, 0.0, wz)), stamp)
    final = np.asarray(log.robot_states[-1], dtype=np.float64)
    vel = np.asarray(log.robot_velocities[-1] if len(log.robot_velocities) else np.zeros(2))
    _write_odom(ch, _stamp(log.time, opt), final, vel, prev_yaw, dt, opt)


def _write_odom(
    ch: _Channels,
    stamp: int,
    state: FloatArray,
    velocity: FloatArray,
    prev_yaw: float | None,
    dt: float,
    opt: RecordOptions,
) -> None:
    x, y, yaw = (float(v) for v in state)
    c, s = math.cos(yaw), math.sin(yaw)
    vx, vy = float(velocity[0]), float(velocity[1])
    lin = (c * vx + s * vy, -s * vx + c * vy, 0.0)  # world → base_link
    wz = 0.0
    if prev_yaw is not None:
        wz = ((yaw - prev_yaw + math.pi) % (2.0 * math.pi) - math.pi) / dt
    q = yaw_quaternion(yaw)
    ch.write(
        "/odom",
        cdr.encode_odometry(
            stamp, opt.odom_frame, opt.base_frame, (x, y, 0.0), q, lin, (0.0, 0.0, wz)
        ),
        stamp,
    )
    tf = cdr.Transform(stamp, opt.odom_frame, opt.base_frame, (x, y, 0.0), q)
    ch.write("/tf", cdr.encode_tf([tf]), stamp)


def record_task(task: EpisodeTask, policy: RobotPolicy) -> EpisodeLog:
    """Run a benchmark task with ``policy`` and write it to ``task.record_dir``.

    The recorder :func:`sqpnav.sim.runner.make_tasks` takes for ``record_dir``:
    the file is ``record_dir/`` :func:`recording_name` (see :func:`record_episode`).
    """
    assert task.record_dir is not None
    path = Path(task.record_dir) / recording_name(task.planner, task.scenario, task.index)
    return record_episode(
        task.scenario, task.index, policy, path, task.sensing, planner=task.planner
    )


def record_episode(
    scenario: Scenario,
    index: int,
    policy: RobotPolicy,
    path: str | Path,
    sensing: SensingConfig | None = None,
    options: RecordOptions | None = None,
    planner: str | None = None,
    record_decisions: bool = False,
) -> EpisodeLog:
    """Run episode ``index`` of ``scenario`` with ``policy`` and write it to ``path`` as MCAP.

    The episode is the same as :func:`~sqpnav.sim.world.run_episode`'s (the
    policy is only wrapped); the metadata record names the planner
    (``planner`` or ``policy.name``), scenario, episode index, seed and sensing,
    so :func:`sqpnav.ros.replay.replay_recording` can rebuild the policy.

    Returns
    -------
    EpisodeLog
    """
    sens = sensing if sensing is not None else SensingConfig()
    rec = RecordingPolicy(policy)
    log = run_episode(scenario, index, rec, sens, record_decisions=record_decisions)
    meta = {
        "planner": planner or policy.name,
        "kinematics": policy.kinematics,
        "scenario": scenario.to_dict(),
        "episode": index,
        "seed": scenario.seed(index),
        "sensing": sens.to_dict(),
        "v_max": scenario.v_max,
        "w_max": scenario.w_max,
    }
    write_recording(path, rec.steps, log, meta, options)
    return log
