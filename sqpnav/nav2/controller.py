"""sqpnav's planner behind the interface of a Nav2 controller plugin.

:class:`SQPController` follows ``nav2_core::Controller``: the lifecycle
(``configure`` → ``activate`` → ``deactivate`` → ``cleanup``),
``set_plan(path)`` with the global plan, ``compute_velocity_commands(pose,
velocity, goal_checker) → TwistStamped`` once per control period, and
``set_speed_limit(speed_limit, percentage)``. People come in through
:meth:`SQPController.set_tracks` (positions, velocities, radii and optional
covariances, predicted with the constant-velocity model) or
:meth:`SQPController.set_prediction` (any prediction the planner takes).
Parameters come from a parameter file in Nav2's layout
(:func:`load_controller_server`; see docs/nav2.md), so a ROS 2 node is a
thin wrapper that converts messages and calls these methods.

**Following the global path.** Each call projects the robot onto the path
(the nearest point at or after the previous projection, so the robot never
jumps back along a path that crosses itself), then takes the *carrot* — the
path point ``lookahead_dist`` further along (default ``v_max·N·dt``, the
distance the robot can drive in one horizon) — as the planner's goal, and as
its position reference the path points ``k·v_max·dt`` ahead of the projection
(``k = 1..N``), both clipped at the end of the path. ``v_max`` is the speed
limit in force. Near the end both become the final pose's position; once the
position is within the goal checker's ``xy_goal_tolerance`` the controller
turns in place to the final heading (``ω = clip(yaw error / dt)``) and, when
the checker reports the goal reached, returns a zero twist.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from sqpnav._validation import FloatArray, as_array, nonnegative, positive, radii_array
from sqpnav.config import PlannerConfig
from sqpnav.config_files import config_from_dict, load_parameters
from sqpnav.errors import ConfigError, InputError, SqpnavError
from sqpnav.nav2.goal_checker import GoalCheckerParams, SimpleGoalChecker
from sqpnav.nav2.messages import (
    Header,
    Path,
    PoseStamped,
    Twist,
    TwistStamped,
    Vector3,
    yaw_from_quaternion,
)
from sqpnav.planner import Planner, PlanResult
from sqpnav.prediction import GaussianPrediction

__all__ = [
    "ControllerException",
    "ControllerParams",
    "ControllerServerParams",
    "SQPController",
    "load_controller_server",
]


class ControllerException(SqpnavError):
    """A call the controller cannot serve (not active, no plan).

    The counterpart of ``nav2_core::ControllerException``.
    """


@dataclass(frozen=True)
class ControllerParams:
    """The adapter's own parameters (the planner's are :class:`~sqpnav.config.PlannerConfig`).

    Attributes
    ----------
    plugin : str
        Plugin name in the parameter file (informational).
    lookahead_dist : float or None
        Carrot distance along the path [m], > 0; ``None``: ``v_max·N·dt``.
    position_std, velocity_std : float
        Standard deviations of a track without covariance [m], [m/s].
    q_pos, q_vel : float
        Per-step process noise of the constant-velocity prediction [m], [m/s].
    """

    plugin: str = "sqpnav::SQPController"
    lookahead_dist: float | None = None
    position_std: float = 0.15
    velocity_std: float = 0.3
    q_pos: float = 0.05
    q_vel: float = 0.05

    def __post_init__(self) -> None:
        if self.lookahead_dist is not None:
            object.__setattr__(
                self, "lookahead_dist", positive("lookahead_dist", self.lookahead_dist)
            )
        for name in ("position_std", "velocity_std", "q_pos", "q_vel"):
            object.__setattr__(self, name, nonnegative(name, getattr(self, name)))


@dataclass(frozen=True)
class ControllerServerParams:
    """What :func:`load_controller_server` read from a Nav2 parameter file.

    Attributes
    ----------
    controller_frequency : float
        [Hz] (Nav2's default 20).
    controller : ControllerParams
    planner : PlannerConfig
    goal_checker : GoalCheckerParams
    """

    controller_frequency: float
    controller: ControllerParams
    planner: PlannerConfig
    goal_checker: GoalCheckerParams


_CONTROLLER_KEYS = {"plugin", "lookahead_dist", "position_std", "velocity_std", "q_pos", "q_vel"}


def load_controller_server(
    source: str | FilePath | Mapping[str, Any],
    controller: str = "FollowPath",
    goal_checker: str | None = None,
) -> ControllerServerParams:
    """Read ``controller_server: ros__parameters:`` from a Nav2-style YAML file (or mapping).

    The ``controller`` section (``FollowPath``) holds the
    :class:`ControllerParams` keys and every :class:`~sqpnav.config.PlannerConfig`
    field (nested ``weights`` and ``sqp``); the goal checker section is
    ``goal_checker`` or the first of ``goal_checker_plugins`` (default
    ``general_goal_checker``; absent: Nav2's defaults). Raises
    :class:`~sqpnav.errors.ConfigError` with one line naming the key.
    """
    doc = load_parameters(source) if not isinstance(source, Mapping) else dict(source)
    root = "controller_server.ros__parameters"
    params = doc.get("controller_server", {})
    params = params.get("ros__parameters") if isinstance(params, Mapping) else None
    if not isinstance(params, Mapping):
        raise ConfigError(f"{root}: missing (a Nav2 parameter file has controller_server:)")
    frequency = positive(f"{root}.controller_frequency", params.get("controller_frequency", 20.0))
    section = params.get(controller)
    if not isinstance(section, Mapping):
        raise ConfigError(f"{root}.{controller}: missing or not a mapping")
    key = f"{root}.{controller}"
    own = {k: v for k, v in section.items() if k in _CONTROLLER_KEYS}
    rest = {k: v for k, v in section.items() if k not in _CONTROLLER_KEYS}
    try:
        planner = config_from_dict(PlannerConfig, rest, key)
    except ConfigError as exc:
        if "unknown key" in str(exc):  # suggest from both sets of keys
            import difflib

            bad = str(exc).split("'")[1].rsplit(".", 1)[-1]
            names = sorted(_CONTROLLER_KEYS | set(PlannerConfig.__dataclass_fields__))
            close = difflib.get_close_matches(bad, names, n=1, cutoff=0.6)
            hint = f" (did you mean '{key}.{close[0]}'?)" if close else ""
            raise ConfigError(f"unknown key '{key}.{bad}'{hint}") from None
        raise
    ctrl = config_from_dict(ControllerParams, own, key)
    names = params.get("goal_checker_plugins") or ["general_goal_checker"]
    checker_name = goal_checker or (names[0] if isinstance(names, list) and names else "")
    checker_data = params.get(checker_name, {})
    checker = config_from_dict(GoalCheckerParams, checker_data, f"{root}.{checker_name}")
    return ControllerServerParams(float(frequency), ctrl, planner, checker)


class SQPController:
    """The chance-constrained SQP planner as a Nav2-style controller (see the module docstring).

    Parameters
    ----------
    name : str
        The plugin's name (``FollowPath``).
    """

    def __init__(self, name: str = "FollowPath") -> None:
        self.name = name
        self.state = "unconfigured"  # unconfigured -> inactive -> active
        self.params = ControllerParams()
        self.planner_config = PlannerConfig()
        self.planner: Planner | None = None
        self.last_result: PlanResult | None = None
        self._path_xy: FloatArray = np.zeros((0, 2))
        self._path: Path | None = None
        self._arc: FloatArray = np.zeros(0)
        self._progress = 0.0
        self._prediction: GaussianPrediction | Any | None = None
        self._tracks: tuple[FloatArray, FloatArray, FloatArray, FloatArray | None] | None = None
        self._speed_limit: float | None = None  # [m/s]

    # ------------------------------------------------------------ lifecycle

    def configure(
        self, params: ControllerParams | None = None, planner: PlannerConfig | None = None
    ) -> None:
        """Take the parameters and build the planner (state ``inactive``)."""
        if params is not None and not isinstance(params, ControllerParams):
            raise ConfigError(f"params must be a ControllerParams, got {params!r}")
        if planner is not None and not isinstance(planner, PlannerConfig):
            raise ConfigError(f"planner must be a PlannerConfig, got {planner!r}")
        self.params = params if params is not None else ControllerParams()
        self.planner_config = planner if planner is not None else PlannerConfig()
        self._speed_limit = None
        self._build_planner()
        self.state = "inactive"

    @classmethod
    def from_parameter_file(
        cls, source: str | FilePath | Mapping[str, Any], name: str = "FollowPath"
    ) -> SQPController:
        """A configured controller from a Nav2 parameter file (:func:`load_controller_server`)."""
        server = load_controller_server(source, name)
        ctrl = cls(name)
        ctrl.configure(server.controller, server.planner)
        return ctrl

    def activate(self) -> None:
        """Start serving :meth:`compute_velocity_commands` (state ``active``)."""
        if self.state == "unconfigured":
            raise ControllerException(f"{self.name}: activate() before configure()")
        self.state = "active"

    def deactivate(self) -> None:
        """Stop serving commands (state ``inactive``); the plan and tracks are kept."""
        if self.state == "active":
            self.state = "inactive"

    def cleanup(self) -> None:
        """Drop the planner, the plan and the obstacles (state ``unconfigured``)."""
        self.planner = None
        self.last_result = None
        self._path = None
        self._path_xy = np.zeros((0, 2))
        self._arc = np.zeros(0)
        self._prediction = None
        self._tracks = None
        self.state = "unconfigured"

    def _build_planner(self) -> None:
        cfg = self.planner_config
        if self._speed_limit is not None:
            lo, hi = cfg.v_bounds
            cap = min(hi, self._speed_limit)
            cfg = cfg.replace(v_bounds=(max(lo, -cap), cap))
        self.planner = Planner(cfg)

    # ------------------------------------------------------------ inputs

    def set_plan(self, path: Path) -> None:
        """The global plan to follow (``nav_msgs/Path``; at least one pose, finite positions)."""
        if not isinstance(path, Path):
            raise InputError(f"path must be a nav2 Path, got {type(path).__name__}")
        xy = as_array("path.poses positions", path.xy(), (None, 2))
        if xy.shape[0] == 0:
            raise InputError("path.poses must hold at least one pose, got 0")
        seg = np.hypot(*np.diff(xy, axis=0).T) if xy.shape[0] > 1 else np.zeros(0)
        self._path = path
        self._path_xy = xy
        self._arc = np.concatenate([[0.0], np.cumsum(seg)])
        self._progress = 0.0
        if self.planner is not None:
            self.planner.reset()

    def set_tracks(
        self,
        positions: ArrayLike,
        velocities: ArrayLike,
        radii: ArrayLike,
        covariances: ArrayLike | None = None,
    ) -> None:
        """People (or other moving obstacles) now, predicted with constant velocity.

        Parameters
        ----------
        positions, velocities : (M, 2)
            [m] in the path's frame, [m/s].
        radii : (M,)
            [m].
        covariances : (M, 4, 4), optional
            Of ``[x, y, vx, vy]``; default ``diag(position_std², …, velocity_std², …)``.
        """
        pos = as_array("positions", positions, (None, 2))
        m = pos.shape[0]
        vel = as_array("velocities", velocities, (m, 2))
        rad = radii_array("radii", radii, m)
        cov = None if covariances is None else as_array("covariances", covariances, (m, 4, 4))
        self._tracks = (pos, vel, rad, cov)
        self._prediction = None

    def set_prediction(self, prediction: Any) -> None:
        """A prediction used as is (``GaussianPrediction``, mixtures); replaces the tracks."""
        self._prediction = prediction
        self._tracks = None

    def clear_obstacles(self) -> None:
        """No people or obstacles."""
        self._prediction = None
        self._tracks = None

    def set_speed_limit(self, speed_limit: float, percentage: bool) -> None:
        """Limit the speed: ``speed_limit`` [m/s], or [%] of the configured maximum.

        ``0`` removes the limit (Nav2's ``NO_SPEED_LIMIT``). The planner is rebuilt
        with the tighter speed bound, so the plans respect it, not only the commands.
        """
        limit = nonnegative("speed_limit", speed_limit)
        if limit == 0.0:
            self._speed_limit = None
        else:
            v_max = max(abs(b) for b in self.planner_config.v_bounds)
            self._speed_limit = v_max * limit / 100.0 if percentage else limit
        if self.planner is not None:
            self._build_planner()

    @property
    def speed_limit(self) -> float | None:
        """The speed limit in force [m/s] (``None``: the configured bounds)."""
        return self._speed_limit

    # ------------------------------------------------------------ the control step

    def _v_max(self) -> float:
        hi = max(abs(b) for b in self.planner_config.v_bounds)
        return hi if self._speed_limit is None else min(hi, self._speed_limit)

    def _along(self, s: Any) -> FloatArray:
        """Path points at arc lengths ``s`` (clipped to the path) (len(s), 2) [m]."""
        s = np.clip(s, 0.0, self._arc[-1])
        if self._path_xy.shape[0] == 1:
            return np.repeat(self._path_xy, len(s), axis=0)
        x = np.interp(s, self._arc, self._path_xy[:, 0])
        y = np.interp(s, self._arc, self._path_xy[:, 1])
        return np.stack([x, y], axis=1)

    def _project(self, p: FloatArray) -> float:
        """Arc length of the nearest path point at or after the previous projection [m]."""
        xy, arc = self._path_xy, self._arc
        if xy.shape[0] == 1:
            return 0.0
        a, b = xy[:-1], xy[1:]
        d = b - a
        length2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
        t = np.clip(np.einsum("ij,ij->i", p - a, d) / length2, 0.0, 1.0)
        s = arc[:-1] + t * np.sqrt(length2)
        dist = np.hypot(*(a + t[:, None] * d - p).T)
        dist = np.where(s >= self._progress - 1e-9, dist, np.inf)
        k = int(np.argmin(dist))
        return float(max(self._progress, s[k]))

    def _obstacles(self) -> Any:
        if self._prediction is not None:
            return self._prediction
        if self._tracks is None:
            return None
        pos, vel, rad, cov = self._tracks
        p = self.params
        if cov is None:
            one = np.diag([p.position_std**2] * 2 + [p.velocity_std**2] * 2)
            cov = np.broadcast_to(one, (pos.shape[0], 4, 4))
        cfg = self.planner_config
        return GaussianPrediction.constant_velocity(
            np.hstack([pos, vel]), cov, rad, cfg.horizon, cfg.dt, p.q_pos, p.q_vel
        )

    def compute_velocity_commands(
        self, pose: PoseStamped, velocity: Twist, goal_checker: SimpleGoalChecker | None = None
    ) -> TwistStamped:
        """The command for the next control period (``geometry_msgs/TwistStamped``).

        ``pose`` is the robot's pose in the path's frame, ``velocity`` its
        measured twist (given to the goal checker; the planner warm-starts from its
        own last command). With a ``goal_checker``: a zero twist once it reports
        the goal reached, a turn in place once within its position tolerance.
        The header is the pose's. The plan is kept in :attr:`last_result`.

        Raises :class:`ControllerException` when not active or without a plan,
        :class:`~sqpnav.errors.InputError` for a non-finite pose.
        """
        if self.state != "active" or self.planner is None:
            raise ControllerException(f"{self.name}: compute_velocity_commands while {self.state}")
        if self._path is None:
            raise ControllerException(f"{self.name}: no plan (call set_plan first)")
        yaw = yaw_from_quaternion(pose.pose.orientation)
        state = as_array(
            "pose", [pose.pose.position.x, pose.pose.position.y, yaw], (3,)
        )  # finite, or InputError
        header = Header(pose.header.stamp, pose.header.frame_id)
        goal_pose = self._path.poses[-1].pose
        if goal_checker is not None:
            if goal_checker.is_goal_reached(pose.pose, goal_pose, velocity):
                return TwistStamped(header, Twist())
            tol = goal_checker.params.xy_goal_tolerance
            if math.hypot(*(state[:2] - self._path_xy[-1])) <= tol:
                return TwistStamped(
                    header, self._turn_to(yaw_from_quaternion(goal_pose.orientation), yaw)
                )
        cfg = self.planner_config
        self._progress = self._project(state[:2])
        v_max = self._v_max()
        lookahead = self.params.lookahead_dist or max(v_max * cfg.horizon * cfg.dt, 1e-3)
        steps = self._progress + v_max * cfg.dt * np.arange(1.0, cfg.horizon + 1.0)
        reference = self._along(steps)
        carrot = self._along(np.array([self._progress + lookahead]))[0]
        res = self.planner.plan(state, carrot, self._obstacles(), reference=reference)
        self.last_result = res
        v, w = (float(c) for c in res.control)
        lo, hi = cfg.v_bounds
        v = min(max(v, max(lo, -v_max)), min(hi, v_max))
        w = min(max(w, cfg.w_bounds[0]), cfg.w_bounds[1])
        return TwistStamped(header, Twist(Vector3(v, 0.0, 0.0), Vector3(0.0, 0.0, w)))

    def _turn_to(self, goal_yaw: float, yaw: float) -> Twist:
        cfg = self.planner_config
        err = (goal_yaw - yaw + math.pi) % (2.0 * math.pi) - math.pi
        w = min(max(err / cfg.dt, cfg.w_bounds[0]), cfg.w_bounds[1])
        return Twist(Vector3(), Vector3(0.0, 0.0, w))
