"""Read ROS 2 MCAP recordings (sqpnav's, or a robot's with the same message types).

:func:`read_recording` decodes the messages with ``mcap_ros2`` (from the
schemas stored in the file, so any ROS 2 MCAP file with these types reads)
and returns a :class:`Recording`: robot odometry, commands, tracked people,
plans, predictions, the map and sqpnav's metadata (docs/ros2.md).

What is read:

* ``/odom`` (``nav_msgs/msg/Odometry``): robot pose ``[x, y, yaw]`` and
  velocity; the twist is in the child frame (``base_link``) and is rotated
  into the odometry frame.
* ``/tracked_people`` (``visualization_msgs/msg/MarkerArray``): each ADD
  marker of namespace ``people`` (any CYLINDER or SPHERE when no marker
  uses that namespace) is a person: position = marker position, radius =
  ``scale.x / 2``, id = marker id; an ARROW of namespace ``people_velocity``
  with the same id gives the velocity (its second point, or the difference
  of its two points); without one, the velocity is the finite difference of
  the person's positions between consecutive messages. CYLINDERs of
  namespace ``static_obstacles`` are static discs.
* ``/cmd_vel`` (``geometry_msgs/msg/Twist``): ``linear.x``, ``linear.y``, ``angular.z``.
* ``/plan`` (``nav_msgs/msg/Path``): its last pose is the goal; ``/local_plan``;
  ``/predicted_people`` (LINE_LIST ellipses); ``/map`` (``nav_msgs/msg/OccupancyGrid``).

Times are the header stamps [s] (the simulation clock in sqpnav's recordings).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.errors import InputError
from sqpnav.ros.record import MARKER_NAMESPACES
from sqpnav.sim.world import EpisodeLog

__all__ = [
    "OccupancyGridData",
    "PeopleFrame",
    "Recording",
    "quaternion_yaw",
    "read_recording",
    "recording_to_log",
]

_ADD = 0
_ARROW, _CUBE, _SPHERE, _CYLINDER, _LINE_LIST = 0, 1, 2, 3, 5


def quaternion_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad] (rotation about z) of a quaternion ``(x, y, z, w)``, in ``(−π, π]``."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@dataclass(frozen=True, eq=False)
class PeopleFrame:
    """The tracked people of one message.

    Attributes
    ----------
    time : float
        Stamp [s].
    ids : ndarray of int, shape (M,)
    positions, velocities : ndarray, shape (M, 2)
        [m], [m/s].
    radii : ndarray, shape (M,)
        [m].
    static_discs : ndarray, shape (K, 3)
        ``[x, y, r]`` [m].
    """

    time: float
    ids: np.ndarray
    positions: FloatArray
    velocities: FloatArray
    radii: FloatArray
    static_discs: FloatArray


@dataclass(frozen=True, eq=False)
class OccupancyGridData:
    """A decoded ``nav_msgs/OccupancyGrid``.

    ``cells`` (H, W) int8, ``resolution`` [m], ``origin`` ``[x, y, yaw]`` of cell
    (0, 0)'s corner, ``frame_id``.
    """

    cells: np.ndarray
    resolution: float
    origin: FloatArray
    frame_id: str


@dataclass(frozen=True, eq=False)
class Recording:
    """Everything :func:`read_recording` decodes from one MCAP file.

    Attributes
    ----------
    path : Path
    metadata : dict
        The ``sqpnav`` metadata record (JSON values decoded); empty for other files.
    topics : dict[str, str]
        Topic → schema (type) name.
    schemas : dict[str, str]
        Type name → the schema text stored in the file.
    log_times : dict[str, ndarray]
        Topic → message log times [ns], in file order.
    odom_times : ndarray, shape (T,)
        [s].
    robot_states : ndarray, shape (T, 3)
        ``[x, y, yaw]`` [m, m, rad].
    robot_velocities : ndarray, shape (T, 2)
        Linear velocity in the odometry frame [m/s].
    yaw_rates : ndarray, shape (T,)
        ``twist.angular.z`` [rad/s].
    cmd_times : ndarray, shape (C,)
        [s].
    commands : ndarray, shape (C, 3)
        ``[linear.x, linear.y, angular.z]`` of ``/cmd_vel`` [m/s, m/s, rad/s] (base frame).
    people : list of PeopleFrame
    local_plans : list of (float, ndarray (N+1, 3))
        ``(time, [x, y, yaw] per pose)``.
    predictions : list of (float, dict[int, ndarray (P, 2)])
        ``(time, {person id: LINE_LIST points})``.
    plan : ndarray, shape (P, 3), optional
        The first ``/plan``'s poses ``[x, y, yaw]``.
    goal : ndarray, shape (2,), optional
        The last pose of the first ``/plan`` (else ``/goal_pose``) [m].
    map : OccupancyGridData, optional
    """

    path: Path
    metadata: dict[str, Any]
    topics: dict[str, str]
    schemas: dict[str, str]
    log_times: dict[str, np.ndarray]
    odom_times: FloatArray
    robot_states: FloatArray
    robot_velocities: FloatArray
    yaw_rates: FloatArray
    cmd_times: FloatArray
    commands: FloatArray
    people: list[PeopleFrame] = field(default_factory=list)
    local_plans: list[tuple[float, FloatArray]] = field(default_factory=list)
    predictions: list[tuple[float, dict[int, FloatArray]]] = field(default_factory=list)
    plan: FloatArray | None = None
    goal: FloatArray | None = None
    map: OccupancyGridData | None = None

    def people_at(self, time: float) -> PeopleFrame | None:
        """The latest people message stamped at or before ``time`` [s] (None if none)."""
        best = None
        for frame in self.people:
            if frame.time <= time + 1e-9:
                best = frame
            else:
                break
        return best


def _stamp(header: Any) -> float:
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def _pose_xyyaw(pose: Any) -> tuple[float, float, float]:
    q = pose.orientation
    return float(pose.position.x), float(pose.position.y), quaternion_yaw(q.x, q.y, q.z, q.w)


def _path_states(msg: Any) -> FloatArray:
    return np.array([_pose_xyyaw(p.pose) for p in msg.poses], dtype=np.float64).reshape(-1, 3)


def _people(msg: Any, previous: PeopleFrame | None) -> PeopleFrame:
    markers = [m for m in msg.markers if m.action == _ADD]
    ns_people = MARKER_NAMESPACES["people"]
    if any(m.ns == ns_people for m in markers):
        bodies = [m for m in markers if m.ns == ns_people]
    else:
        bodies = [
            m
            for m in markers
            if m.type in (_CYLINDER, _SPHERE) and m.ns != MARKER_NAMESPACES["static"]
        ]
    arrows = {
        m.id: m for m in markers if m.ns == MARKER_NAMESPACES["velocity"] and m.type == _ARROW
    }
    statics = [m for m in markers if m.ns == MARKER_NAMESPACES["static"]]
    time = _stamp(msg.markers[0].header) if msg.markers else math.nan
    ids = np.array([int(m.id) for m in bodies], dtype=np.int64)
    pos = np.array(
        [[m.pose.position.x, m.pose.position.y] for m in bodies], dtype=np.float64
    ).reshape(-1, 2)
    rad = np.array([0.5 * m.scale.x for m in bodies], dtype=np.float64)
    vel = np.zeros_like(pos)
    for j, m in enumerate(bodies):
        a = arrows.get(m.id)
        if a is not None and len(a.points) >= 2:
            p0, p1 = a.points[0], a.points[1]
            vel[j] = (p1.x - p0.x, p1.y - p0.y)
        elif previous is not None and time > previous.time:
            hit = np.flatnonzero(previous.ids == m.id)
            if hit.size:
                vel[j] = (pos[j] - previous.positions[hit[0]]) / (time - previous.time)
    discs = np.array(
        [[m.pose.position.x, m.pose.position.y, 0.5 * m.scale.x] for m in statics],
        dtype=np.float64,
    ).reshape(-1, 3)
    return PeopleFrame(time, ids, pos, vel, rad, discs)


def _metadata(reader: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for record in reader.iter_metadata():
        if record.name != "sqpnav":
            continue
        for key, value in record.metadata.items():
            try:
                out[key] = json.loads(value)
            except json.JSONDecodeError:
                out[key] = value
    return out


def read_recording(
    path: str | Path,
    odom_topic: str = "/odom",
    people_topic: str = "/tracked_people",
    cmd_topic: str = "/cmd_vel",
    plan_topic: str = "/plan",
) -> Recording:
    """Decode a ROS 2 MCAP file (see the module docstring for what is read).

    Raises
    ------
    InputError
        The file cannot be read as MCAP, a topic has an unexpected type, or
        there is no odometry.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    p = Path(path)
    expected = {
        odom_topic: "nav_msgs/msg/Odometry",
        people_topic: "visualization_msgs/msg/MarkerArray",
        cmd_topic: "geometry_msgs/msg/Twist",
        plan_topic: "nav_msgs/msg/Path",
        "/local_plan": "nav_msgs/msg/Path",
        "/predicted_people": "visualization_msgs/msg/MarkerArray",
        "/map": "nav_msgs/msg/OccupancyGrid",
        "/goal_pose": "geometry_msgs/msg/PoseStamped",
    }
    odom: list[tuple[float, float, float, float, float, float, float]] = []
    cmds: list[tuple[float, float, float, float]] = []
    people: list[PeopleFrame] = []
    local_plans: list[tuple[float, FloatArray]] = []
    predictions: list[tuple[float, dict[int, FloatArray]]] = []
    plan: FloatArray | None = None
    goal_pose: FloatArray | None = None
    grid: OccupancyGridData | None = None
    log_times: dict[str, list[int]] = {}
    try:
        with open(p, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            topics: dict[str, str] = {}
            schemas: dict[str, str] = {}
            if summary is not None:
                for c in summary.channels.values():
                    s = summary.schemas.get(c.schema_id)
                    topics[c.topic] = s.name if s is not None else ""
                    if s is not None:
                        schemas[s.name] = s.data.decode()
            for topic, type_name in expected.items():
                if topic in topics and topics[topic] != type_name:
                    raise InputError(
                        f"topic {topic}: expected type {type_name}, the file has {topics[topic]!r}"
                    )
            wanted = [t for t in expected if t in topics]
            for _schema, channel, message, msg in reader.iter_decoded_messages(topics=wanted):
                topic = channel.topic
                log_times.setdefault(topic, []).append(int(message.log_time))
                if topic == odom_topic:
                    x, y, yaw = _pose_xyyaw(msg.pose.pose)
                    lin = msg.twist.twist.linear
                    cy, sy = math.cos(yaw), math.sin(yaw)
                    vx, vy = cy * lin.x - sy * lin.y, sy * lin.x + cy * lin.y  # base → odom
                    odom.append((_stamp(msg.header), x, y, yaw, vx, vy, msg.twist.twist.angular.z))
                elif topic == cmd_topic:
                    # Twist has no header: the log time
                    cmds.append(
                        (message.log_time * 1e-9, msg.linear.x, msg.linear.y, msg.angular.z)
                    )
                elif topic == people_topic:
                    people.append(_people(msg, people[-1] if people else None))
                elif topic == plan_topic:
                    if plan is None:
                        plan = _path_states(msg)
                elif topic == "/local_plan":
                    local_plans.append((_stamp(msg.header), _path_states(msg)))
                elif topic == "/predicted_people":
                    pts = {
                        int(m.id): np.array([[q.x, q.y] for q in m.points]).reshape(-1, 2)
                        for m in msg.markers
                        if m.action == _ADD and m.type == _LINE_LIST
                    }
                    stamp = (
                        _stamp(msg.markers[0].header) if msg.markers else message.log_time * 1e-9
                    )
                    predictions.append((stamp, pts))
                elif topic == "/map" and grid is None:
                    info = msg.info
                    cells = np.frombuffer(bytes(msg.data), dtype=np.int8).reshape(
                        info.height, info.width
                    )
                    grid = OccupancyGridData(
                        cells.copy(),
                        float(info.resolution),
                        np.array(_pose_xyyaw(info.origin)),
                        msg.header.frame_id,
                    )
                elif topic == "/goal_pose" and goal_pose is None:
                    goal_pose = np.array(_pose_xyyaw(msg.pose)[:2])
            meta = _metadata(reader)
    except OSError as exc:
        raise InputError(f"path: cannot read {str(p)!r}: {exc}") from None
    except (McapError, ValueError, KeyError, EOFError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"path: {str(p)!r} is not a readable ROS 2 MCAP file: {exc}") from None
    if not odom:
        raise InputError(f"path: {str(p)!r} has no {odom_topic} messages (nav_msgs/msg/Odometry)")
    od = np.array(odom, dtype=np.float64)
    cm = np.array(cmds, dtype=np.float64).reshape(-1, 4)
    goal = plan[-1, :2].copy() if plan is not None and len(plan) else goal_pose
    return Recording(
        path=p,
        metadata=meta,
        topics=topics,
        schemas=schemas,
        log_times={k: np.array(v, dtype=np.int64) for k, v in log_times.items()},
        odom_times=od[:, 0],
        robot_states=od[:, 1:4],
        robot_velocities=od[:, 4:6],
        yaw_rates=od[:, 6],
        cmd_times=cm[:, 0],
        commands=cm[:, 1:],
        people=people,
        local_plans=local_plans,
        predictions=predictions,
        plan=plan,
        goal=goal,
        map=grid,
    )


def recording_to_log(recording: Recording) -> EpisodeLog:
    """An :class:`~sqpnav.sim.world.EpisodeLog` of a recording, for :func:`render_episode`.

    One frame per ``/odom`` message: robot states, the people of the latest
    ``/tracked_people`` message (by id; a person missing from a message keeps its
    nearest known position), and per step a :class:`~sqpnav.sim.policy.Decision`
    with the ``/local_plan`` and the prediction rebuilt from the ``/predicted_people``
    ellipses (mean and covariance of each ellipse's vertices; only the recorded
    stages, ``metadata["ellipse_stages"]``, are meaningful). Commands are the
    recorded ``/cmd_vel`` (``linear.x``, ``angular.z``).
    """
    from sqpnav.prediction import GaussianPrediction
    from sqpnav.sim.policy import Decision, UnicycleCommand

    t = recording.odom_times
    n_frames = t.size
    ids = sorted({int(i) for f in recording.people for i in f.ids})
    col = {pid: j for j, pid in enumerate(ids)}
    humans = np.full((n_frames, len(ids), 2), np.nan)
    radii = np.full(len(ids), 0.3)
    seen_radius = np.zeros(len(ids), dtype=bool)
    for k, tk in enumerate(t):
        frame = recording.people_at(float(tk))
        if frame is None:
            continue
        for pid, p, r in zip(frame.ids, frame.positions, frame.radii, strict=True):
            j = col[int(pid)]
            humans[k, j] = p
            if not seen_radius[j]:
                radii[j], seen_radius[j] = r, True
    for j in range(len(ids)):  # fill gaps with the nearest known position
        known = np.flatnonzero(np.isfinite(humans[:, j, 0]))
        if known.size == 0:
            humans[:, j] = recording.robot_states[0, :2]
            continue
        nearest = known[np.argmin(np.abs(np.arange(n_frames)[:, None] - known[None]), axis=1)]
        humans[:, j] = humans[nearest, j]
    stages = [int(s) for s in recording.metadata.get("ellipse_stages", [])]
    plans = dict(recording.local_plans)
    preds = dict(recording.predictions)
    decisions = []
    for k in range(max(n_frames - 1, 0)):
        tk = float(t[k])
        j = int(np.argmin(np.abs(recording.cmd_times - tk))) if recording.cmd_times.size else -1
        cmd = recording.commands[j] if j >= 0 else np.zeros(3)
        decisions.append(
            Decision(
                UnicycleCommand(float(cmd[0]), float(cmd[2])),
                planned_states=plans.get(tk),
                prediction=_prediction(preds.get(tk), stages, GaussianPrediction),
            )
        )
    dt = float(recording.metadata.get("dt", np.median(np.diff(t)) if n_frames > 1 else 0.25))
    goal = recording.goal if recording.goal is not None else recording.robot_states[-1, :2]
    walls: list[FloatArray] = []
    return EpisodeLog(
        outcome=str(recording.metadata.get("outcome", "recorded")),
        time=float(t[-1] - t[0]),
        steps=n_frames - 1,
        robot_states=recording.robot_states.copy(),
        robot_velocities=recording.robot_velocities[1:].copy(),
        human_positions=humans,
        human_radii=radii,
        clearances=np.full(max(n_frames - 1, 0), np.inf),
        plan_ms=np.zeros(max(n_frames - 1, 0)),
        statuses=[None] * max(n_frames - 1, 0),
        fallbacks=np.zeros(max(n_frames - 1, 0), dtype=bool),
        goal=np.asarray(goal, dtype=np.float64),
        start=recording.robot_states[0].copy(),
        robot_radius=float(recording.metadata.get("robot_radius", 0.3)),
        dt=dt,
        walls=walls,
        decisions=decisions,
    )


def _prediction(ellipses: dict[int, FloatArray] | None, stages: list[int], cls: Any) -> Any:
    """A GaussianPrediction from LINE_LIST ellipse points at ``stages`` (None if unknown)."""
    if not ellipses or not stages:
        return None
    n = max(stages)
    m = len(ellipses)
    means = np.zeros((m, n + 1, 2))
    covs = np.zeros((m, n + 1, 2, 2))
    for row, pid in enumerate(sorted(ellipses)):
        pts = ellipses[pid]
        starts = pts[0::2]  # LINE_LIST: (start, end) per segment
        if starts.shape[0] % len(stages):
            return None
        verts = starts.reshape(len(stages), -1, 2)
        c = verts.mean(axis=1)
        d = verts - c[:, None]
        cov = np.einsum("ksi,ksj->kij", d, d) / (2.0 * verts.shape[1])
        idx = np.searchsorted(stages, np.arange(n + 1)).clip(0, len(stages) - 1)
        means[row], covs[row] = c[idx], cov[idx]
    return cls(means, covs, np.zeros(m))
