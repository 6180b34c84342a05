"""Drive a planner offline from a recording's odometry and tracked people (docs/ros2.md).

At every ``/odom`` message (time ``t_k``, step ``k``) :func:`replay_recording`
builds the :class:`~sqpnav.sim.policy.Observation` a live robot would have
had: the robot pose and velocity from the odometry, the latest
``/tracked_people`` message at or before ``t_k`` (positions, velocities,
radii, static discs), the goal (``--goal``, else the last pose of ``/plan``,
else ``/goal_pose``) and a constant-velocity Gaussian prediction of the
people exactly as the simulator's ``ground_truth`` sensing makes it
(:class:`~sqpnav.sim.sensing.GroundTruthSensor` with the recording's
sensing settings). The policy acts on it, and its command is compared with
the recorded ``/cmd_vel`` of the same stamp.

For a recording made by sqpnav with ``ground_truth`` sensing, the replayed
commands equal the recorded ones (the planner is deterministic); with
``tracker`` sensing the recorded people are the tracker's estimates but their
covariances are not recorded, so the prediction differs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.errors import ConfigError, InputError
from sqpnav.ros.read import Recording
from sqpnav.ros.record import command_twist
from sqpnav.sim.policy import Observation, RobotPolicy
from sqpnav.sim.scenarios import Scenario, get_scenario
from sqpnav.sim.sensing import GroundTruthSensor, SensingConfig

__all__ = ["ReplayResult", "recording_scenario", "recording_sensing", "replay_recording"]

_SCENARIO_KEYS = ("robot_radius", "v_max", "w_max", "dt")


@dataclass(frozen=True, eq=False)
class ReplayResult:
    """The commands a policy computes along a recording, next to the recorded ones.

    Attributes
    ----------
    times : ndarray, shape (T,)
        Odometry stamps the policy ran at [s].
    commands : ndarray, shape (T, 3)
        ``[linear.x, linear.y, angular.z]`` the policy would send (base frame)
        [m/s, m/s, rad/s].
    recorded : ndarray, shape (T, 3)
        The recorded ``/cmd_vel`` at the same stamp (NaN where there is none).
    statuses : list of (str or None)
        Planner status per step.
    planner : str
    """

    times: FloatArray
    commands: FloatArray
    recorded: FloatArray
    statuses: list[str | None] = field(default_factory=list)
    planner: str = ""

    @property
    def differences(self) -> FloatArray:
        """``commands − recorded`` (T, 3) (NaN where nothing was recorded)."""
        return np.asarray(self.commands - self.recorded)

    @property
    def max_abs_difference(self) -> float:
        """Largest ``|command − recorded|`` over the compared steps (NaN if none)."""
        d = np.abs(self.differences)
        d = d[np.all(np.isfinite(d), axis=1)]
        return float(d.max()) if d.size else math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: planner, max_abs_difference and one row per step."""
        rows = []
        for t, c, r, s in zip(self.times, self.commands, self.recorded, self.statuses, strict=True):
            rows.append(
                {
                    "time": float(t),
                    "command": [float(v) for v in c],
                    "recorded": None if not np.all(np.isfinite(r)) else [float(v) for v in r],
                    "status": s,
                }
            )
        mad = self.max_abs_difference
        return {
            "planner": self.planner,
            "steps": len(rows),
            "compared": int(np.sum(np.all(np.isfinite(self.recorded), axis=1))),
            "max_abs_difference": None if math.isnan(mad) else mad,
            "rows": rows,
        }


def recording_scenario(recording: Recording, **overrides: Any) -> Scenario:
    """The scenario of an sqpnav recording.

    From its metadata, else ``circle_crossing``'s robot with the recording's step;
    ``overrides`` (``robot_radius``, ``v_max``, ``w_max``, ``dt``) win.
    """
    meta = recording.metadata.get("scenario")
    over = {k: v for k, v in overrides.items() if v is not None}
    bad = sorted(set(over) - set(_SCENARIO_KEYS))
    if bad:
        raise ConfigError(f"unknown scenario override(s) {bad}; allowed: {list(_SCENARIO_KEYS)}")
    if isinstance(meta, dict):
        try:
            scenario = Scenario(**meta)
        except TypeError as exc:
            raise InputError(f"metadata.scenario: not a scenario of this sqpnav ({exc})") from None
    else:
        scenario = get_scenario("circle_crossing")
        t = recording.odom_times
        if t.size >= 2 and "dt" not in over:
            step = float(np.median(np.diff(t)))
            if step > 0:
                over["dt"] = step
    if over:
        scenario = scenario.with_overrides(**over)
    return scenario


def recording_sensing(recording: Recording) -> SensingConfig:
    """The sensing settings of an sqpnav recording, as ground truth.

    ``ground_truth`` defaults when the recording has none: the replay predicts from the
    recorded people.
    """
    meta = recording.metadata.get("sensing")
    kw = dict(meta) if isinstance(meta, dict) else {}
    kw["mode"] = "ground_truth"
    fields = SensingConfig().to_dict()
    return SensingConfig(**{k: v for k, v in kw.items() if k in fields})


def replay_recording(
    recording: Recording,
    policy: RobotPolicy,
    scenario: Scenario | None = None,
    sensing: SensingConfig | None = None,
    goal: FloatArray | None = None,
    time_tolerance: float = 1e-6,
) -> ReplayResult:
    """Run ``policy`` at every odometry stamp of ``recording`` (see the module docstring).

    Parameters
    ----------
    recording : Recording
    policy : RobotPolicy
        Reset first; e.g. ``make_policy("sqp", recording_scenario(recording))``.
    scenario : Scenario, optional
        Robot radius, limits and step of the observations (default
        :func:`recording_scenario`).
    sensing : SensingConfig, optional
        Prediction settings (default :func:`recording_sensing`).
    goal : ndarray, shape (2,), optional
        [m]; default the recording's goal.
    time_tolerance : float
        A recorded ``/cmd_vel`` matches an odometry stamp within this many seconds.

    Raises
    ------
    InputError
        No goal anywhere, or a malformed goal.
    """
    sc = scenario if scenario is not None else recording_scenario(recording)
    sens = sensing if sensing is not None else recording_sensing(recording)
    if goal is None:
        goal = recording.goal
    if goal is None:
        raise InputError("goal: the recording has no /plan or /goal_pose; pass a goal")
    g = np.asarray(goal, dtype=np.float64).reshape(-1)
    if g.shape != (2,) or not np.all(np.isfinite(g)):
        raise InputError(f"goal must be 2 finite numbers [m], got {goal!r}")
    sensor = GroundTruthSensor(sens)
    policy.reset()
    times = recording.odom_times
    t0 = float(times[0])
    out = np.zeros((times.size, 3))
    rec = np.full((times.size, 3), np.nan)
    statuses: list[str | None] = []
    empty2, empty1 = np.zeros((0, 2)), np.zeros(0)
    for k, t in enumerate(times):
        state = recording.robot_states[k]
        frame = recording.people_at(float(t))
        pos = frame.positions if frame is not None else empty2
        vel = frame.velocities if frame is not None else empty2
        rad = frame.radii if frame is not None else empty1
        discs = frame.static_discs if frame is not None else np.zeros((0, 3))
        sensed = sensor.observe(pos, vel, rad, state[:2], discs)
        obs = Observation(
            time=float(t) - t0,
            step=k,
            dt=sc.dt,
            robot_state=state.copy(),
            robot_velocity=recording.robot_velocities[k].copy(),
            robot_radius=sc.robot_radius,
            v_max=sc.v_max,
            w_max=sc.w_max,
            goal=g.copy(),
            human_positions=sensed.positions,
            human_velocities=sensed.velocities,
            human_radii=sensed.radii,
            static_discs=sensed.static_discs,
            predictor=sensed.predictor,
        )
        decision = policy.act(obs)
        out[k] = command_twist(decision.command, float(state[2]))
        statuses.append(decision.status)
        if recording.cmd_times.size:
            j = int(np.argmin(np.abs(recording.cmd_times - t)))
            if abs(recording.cmd_times[j] - t) <= time_tolerance:
                rec[k] = recording.commands[j]
    return ReplayResult(times, out, rec, statuses, getattr(policy, "name", ""))
