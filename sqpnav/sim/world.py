"""The episode loop: robot kinematics, crowd stepping, CrowdNav's checks.

One control step at time ``t = k·dt`` (CrowdNav's ``CrowdSim.step`` order):

1. the policy gets an :class:`~sqpnav.sim.policy.Observation` (sensing mode)
   and returns a command; commands are clipped to the robot's limits and a
   non-finite command is replaced by a stop (counted as a fallback); the robot
   moves with the scenario's ``robot_model`` kinematics (:func:`apply_command`);
2. every human decides its next velocity from the current state;
3. collision check *before moving*: for each human, the distance from the
   robot to the segment swept by the human's relative position over the
   step, using the human's current velocity and the robot's commanded
   velocity, minus both radii; below zero is a collision (walls: distance
   of the robot's swept segment to each wall edge minus its radius, or a start
   inside a wall polygon: a ``wall`` collision);
4. the robot's end position is within its radius of the goal → success;
5. outcome priority as in CrowdNav: timeout (``t ≥ time_limit −
   timeout_margin``), then collision, then success;
6. robot and humans move; ``t ← t + dt``. The episode ends at the first
   outcome; its time is the time after that last move.

Absent people (NaN positions, recorded people outside the scene) are not
sensed and not checked. With ``Scenario.occlusion`` the walls occlude: a person
is sensed only when the segment from the robot's centre to the person's crosses
no wall (:meth:`~sqpnav.sim.walls.WallMap.line_of_sight`); hidden people are
handed to the sensor as absent. Collisions and metrics always use everyone.
A collision is classified (:func:`collision_kind`):
``appeared`` when the person was absent at the previous step (a recorded
person whose annotation starts, or resumes after a gap, at this step) and
already overlaps the robot (centre distance below the sum of the radii) at
the start of the step: no sensor saw them before, and no command can undo an
overlap that is there before the robot moves;
``at_rest`` when the robot's commanded speed is below ``REST_SPEED``;
``from_behind`` when the person is behind the robot (relative position
against the robot's heading ``≤ 0``) and closes in faster than the robot's
top speed ``v_max`` (speed component towards the robot); else ``avoidable``.
The first three (:data:`UNAVOIDABLE_KINDS`) are the collisions that a robot
which cannot move backwards or sideways cannot avoid by itself against people
who do not react to it; the benchmark counts them apart (``unavoidable``). A
collision with a wall is of kind ``wall`` (a person collision in the same step
takes precedence).

Each step also records the time to collision (:func:`time_to_collision`) of
the robot with every person at their current velocities (minimum over the
people, ``inf`` when no one is on a collision course) and the robot's surface
clearance to the walls over the step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.errors import ConfigError
from sqpnav.sim.crowd import (
    CrowdModel,
    CrowdState,
    OrcaParams,
    ReplayCrowd,
    RobotAgent,
    make_crowd,
)
from sqpnav.sim.geometry import swept_clearance
from sqpnav.sim.policy import (
    Command,
    Decision,
    HolonomicCommand,
    Observation,
    RobotPolicy,
    UnicycleCommand,
)
from sqpnav.sim.scenarios import EpisodeInit, Scenario
from sqpnav.sim.sensing import SensingConfig, make_sensor
from sqpnav.sim.walls import WallMap

__all__ = [
    "COLLISION_KINDS",
    "REST_SPEED",
    "UNAVOIDABLE_KINDS",
    "EpisodeLog",
    "Outcome",
    "Simulation",
    "apply_command",
    "collision_kind",
    "run_episode",
    "time_to_collision",
]

Outcome = str  # "success" | "collision" | "timeout"

#: Robot speed below which a collision counts as ``at_rest`` [m/s].
REST_SPEED = 0.05
#: Classification of a collision (see the module docstring).
COLLISION_KINDS = ("appeared", "at_rest", "from_behind", "avoidable", "wall")
#: The kinds of :data:`COLLISION_KINDS` counted as unavoidable (module docstring).
UNAVOIDABLE_KINDS = ("appeared", "at_rest", "from_behind")


def collision_kind(
    robot_state: FloatArray,
    robot_velocity: FloatArray,
    human_position: FloatArray,
    human_velocity: FloatArray,
    v_max: float,
    appeared_in_contact: bool = False,
) -> str:
    """Classify a collision (see the module docstring).

    Parameters
    ----------
    robot_state : ndarray, shape (3,)
        ``[x, y, θ]`` [m, m, rad] before the step.
    robot_velocity : ndarray, shape (2,)
        Commanded world velocity [m/s].
    human_position, human_velocity : ndarray, shape (2,)
        The colliding person [m], [m/s].
    v_max : float
        Robot top speed [m/s].
    appeared_in_contact : bool
        The person was absent at the previous step and already overlaps the
        robot at the start of this one (decided by the caller, which knows
        the previous step and the radii).

    Returns
    -------
    str
        ``appeared``, ``at_rest``, ``from_behind`` or ``avoidable``.
    """
    if appeared_in_contact:
        return "appeared"
    if math.hypot(*robot_velocity) < REST_SPEED:
        return "at_rest"
    rel = np.asarray(human_position, dtype=np.float64) - robot_state[:2]
    dist = math.hypot(*rel)
    heading = np.array([math.cos(robot_state[2]), math.sin(robot_state[2])])
    closing = -float(np.dot(human_velocity, rel)) / dist if dist > 0 else 0.0
    if float(np.dot(rel, heading)) <= 0.0 and closing > v_max:
        return "from_behind"
    return "avoidable"


#: how a :class:`UnicycleCommand` moves each robot model (see :func:`apply_command`)
_UNICYCLE_STEP = {
    "unicycle": "move_then_turn",
    "crowdnav_unicycle": "rotate_then_move",
    "arc_unicycle": "arc",
    "unicycle_accel": "rotate_then_move",
    "holonomic": "rotate_then_move",
}


def time_to_collision(
    relative_position: FloatArray, relative_velocity: FloatArray, radii_sum: FloatArray
) -> FloatArray:
    """Time [s] until two discs at constant velocities touch, per pair (M,).

    The smallest ``t ≥ 0`` with ``‖r + t·v‖ = R`` for relative position ``r``
    (M, 2) [m], relative velocity ``v`` (M, 2) [m/s] and radii sum ``R`` (M,) [m]:
    ``t = (−r·v − sqrt((r·v)² − ‖v‖²(‖r‖² − R²))) / ‖v‖²``; ``0`` when the
    discs already overlap, ``inf`` when they never touch (moving apart, parallel,
    or ``‖v‖ = 0``). NaN inputs (absent people) give ``inf``.
    """
    r = np.asarray(relative_position, dtype=np.float64).reshape(-1, 2)
    v = np.asarray(relative_velocity, dtype=np.float64).reshape(-1, 2)
    big_r = np.asarray(radii_sum, dtype=np.float64).reshape(-1)
    rr = np.sum(r * r, axis=1)
    rv = np.sum(r * v, axis=1)
    vv = np.sum(v * v, axis=1)
    c = rr - big_r * big_r
    disc = rv * rv - vv * c
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (-rv - np.sqrt(np.maximum(disc, 0.0))) / np.where(vv > 0, vv, 1.0)
    ttc = np.where((vv > 0) & (disc >= 0) & (t >= 0), t, np.inf)
    ttc = np.where(c <= 0, 0.0, ttc)
    return np.asarray(np.where(np.isfinite(rr + rv), ttc, np.inf))


def apply_command(
    state: FloatArray,
    command: Command,
    dt: float,
    v_max: float,
    w_max: float,
    robot_model: str = "unicycle",
) -> tuple[FloatArray, FloatArray, bool]:
    """Move the robot one step with the kinematics of ``robot_model``.

    A :class:`UnicycleCommand` ``(v, ω)`` is clipped to ``[−v_max, v_max]`` and
    ``[−w_max, w_max]``, then moves the robot by the model's discretization
    (``docs/models.md``):

    - ``"unicycle"`` (sqpnav's): move along ``θ``, then turn;
    - ``"crowdnav_unicycle"`` (CrowdNav's ``ActionRot`` robot), ``"unicycle_accel"``
      (its velocity commands are the planned velocity states) and ``"holonomic"``:
      turn by ``dt·ω``, then move along the new heading;
    - ``"arc_unicycle"``: along the exact arc of constant ``(v, ω)``.

    The heading is wrapped to ``[−π, π)``. A :class:`HolonomicCommand` moves every
    robot by ``dt·(vx, vy)`` with the speed clipped to ``v_max`` (beyond a
    relative 1e-6 slack, so ORCA's float32 output at exactly ``v_max`` passes
    unchanged) and ``θ`` set to the motion direction when moving.

    Returns
    -------
    next_state : ndarray, shape (3,)
    velocity : ndarray, shape (2,)
        World-frame velocity over the step [m/s]: the displacement over ``dt``
        (for the rotate-first robot ``v·(cos θ', sin θ')``, as CrowdNav's
        collision check uses).
    replaced : bool
        True when a non-finite command was replaced by a stop.
    """
    x, y, th = (float(v) for v in state)
    if isinstance(command, UnicycleCommand):
        kind = _UNICYCLE_STEP.get(robot_model)
        if kind is None:
            raise ConfigError(
                f"robot_model must be one of {', '.join(_UNICYCLE_STEP)}, got {robot_model!r}"
            )
        v, w = float(command.v), float(command.w)
        bad = not (math.isfinite(v) and math.isfinite(w))
        if bad:
            v = w = 0.0
        v = min(max(v, -v_max), v_max)
        w = min(max(w, -w_max), w_max)
        th_raw = th + dt * w
        if kind == "move_then_turn":
            vel = np.array([v * math.cos(th), v * math.sin(th)])
        elif kind == "rotate_then_move":
            vel = np.array([v * math.cos(th_raw), v * math.sin(th_raw)])
        else:  # the arc's chord over dt: length dt·v·sin(φ)/φ along the mean heading
            phi = 0.5 * dt * w
            speed = v * (math.sin(phi) / phi if phi != 0.0 else 1.0)
            vel = np.array([speed * math.cos(th + phi), speed * math.sin(th + phi)])
        th_next = (th_raw + math.pi) % (2.0 * math.pi) - math.pi
        return np.array([x + dt * vel[0], y + dt * vel[1], th_next]), vel, bad
    if isinstance(command, HolonomicCommand):
        vx, vy = float(command.vx), float(command.vy)
        bad = not (math.isfinite(vx) and math.isfinite(vy))
        if bad:
            vx = vy = 0.0
        sp = math.hypot(vx, vy)
        if sp > v_max * (1.0 + 1e-6):
            vx, vy = vx * v_max / sp, vy * v_max / sp
        th_next = math.atan2(vy, vx) if sp > 1e-9 else th
        return np.array([x + vx * dt, y + vy * dt, th_next]), np.array([vx, vy]), bad
    raise ConfigError(f"command must be a UnicycleCommand or HolonomicCommand, got {command!r}")


@dataclass(eq=False)
class EpisodeLog:
    """Everything recorded about one episode.

    Attributes
    ----------
    outcome : str
        ``success``, ``collision`` or ``timeout``.
    time : float
        Episode time at the end [s].
    steps : int
        Control steps taken.
    robot_states : ndarray, shape (T+1, 3)
        ``[x, y, θ]`` at every step [m, m, rad].
    robot_velocities : ndarray, shape (T, 2)
        Velocity applied over each step [m/s].
    human_positions : ndarray, shape (T+1, M, 2)
        [m].
    clearances : ndarray, shape (T,)
        Minimum swept surface clearance to the humans per step [m]
        (``inf`` without humans); CrowdNav's ``closest_dist``.
    ttc : ndarray, shape (T,)
        Minimum time to collision with the humans at the start of each step [s]
        (:func:`time_to_collision`; ``inf`` when no one is on a collision course).
    wall_clearances : ndarray, shape (T,)
        The robot's swept surface clearance to the walls per step [m] (``inf``
        without walls; negative at a wall collision).
    route : ndarray, shape (K, 2), optional
        The robot's global route on the map (wall scenarios) [m].
    in_sight : ndarray of bool, shape (T, M)
        Whether each person was in the robot's line of sight at each step
        (present and, with ``Scenario.occlusion``, not hidden by a wall).
    plan_ms : ndarray, shape (T,)
        Wall time of each ``policy.act`` call [ms].
    plan_cpu_ms : ndarray, shape (T,)
        CPU time of the calling thread in each ``policy.act`` call [ms]
        (``time.thread_time``): the clock the crowd policy's time budget is
        measured on, so it can be compared with the budget whatever the load.
    statuses : list of (str or None)
        Planner status per step.
    fallbacks : ndarray of bool, shape (T,)
        Fallback flag per step (planner fallback or replaced command).
    goal, start : ndarray
        Robot goal (2,) and start (3,).
    decisions : list of Decision
        Per-step decisions (only with ``record_decisions=True``).
    collision : str or None
        Kind of the collision (:data:`COLLISION_KINDS`) when the outcome is one.
    """

    outcome: Outcome
    time: float
    steps: int
    robot_states: FloatArray
    robot_velocities: FloatArray
    human_positions: FloatArray
    human_radii: FloatArray
    clearances: FloatArray
    plan_ms: FloatArray
    statuses: list[str | None]
    fallbacks: np.ndarray
    goal: FloatArray
    start: FloatArray
    robot_radius: float
    dt: float
    walls: list[FloatArray] = field(default_factory=list)
    decisions: list[Decision] = field(default_factory=list)
    collision: str | None = None
    ttc: FloatArray = field(default_factory=lambda: np.zeros(0))
    wall_clearances: FloatArray = field(default_factory=lambda: np.zeros(0))
    route: FloatArray | None = None
    in_sight: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool))
    plan_cpu_ms: FloatArray = field(default_factory=lambda: np.zeros(0))


class Simulation:
    """One episode's world: robot, crowd model, sensing (see module docstring).

    Parameters
    ----------
    scenario : Scenario
    init : EpisodeInit
        From ``scenario.generate(index)``.
    sensing : SensingConfig, optional
    orca : OrcaParams, optional
        ORCA parameters of the humans (CrowdNav's by default).
    collision_velocity : "current" or "displacement"
        Human motion used in the swept collision check: CrowdNav's current
        velocity (default) or the human's actual displacement over the step.
    """

    def __init__(
        self,
        scenario: Scenario,
        init: EpisodeInit,
        sensing: SensingConfig | None = None,
        orca: OrcaParams | None = None,
        collision_velocity: str = "current",
        crowd: CrowdModel | None = None,
    ) -> None:
        if collision_velocity not in ("current", "displacement"):
            raise ConfigError(
                "collision_velocity must be 'current' or 'displacement', "
                f"got {collision_velocity!r}"
            )
        self.scenario = scenario
        self.init = init
        self.collision_velocity = collision_velocity
        self.sensing = sensing if sensing is not None else SensingConfig()
        rng = np.random.default_rng(np.random.SeedSequence([init.seed, 7]))
        if crowd is None and init.human_trajectories is not None:
            crowd = ReplayCrowd(init.human_trajectories, init.human_trajectory_velocities)
        self.crowd = (
            crowd
            if crowd is not None
            else make_crowd(
                scenario.human_model, orca=orca, q_pos=scenario.q_pos, q_vel=scenario.q_vel
            )
        )
        self.collision: str | None = None
        self.state = CrowdState(
            positions=init.human_positions.copy(),
            velocities=init.human_velocities.copy(),
            radii=init.human_radii.copy(),
            v_pref=init.human_v_pref.copy(),
            waypoints=[w.copy() for w in init.human_waypoints],
            walls=[w.copy() for w in init.walls],
        )
        self.crowd.reset(self.state, scenario.dt, rng)
        self.sensor = make_sensor(self.sensing)
        self.sensor.reset(
            scenario.dt, np.random.default_rng(np.random.SeedSequence([init.seed, 11]))
        )
        self.robot_state = init.robot_start.astype(np.float64).copy()
        self.robot_velocity = np.zeros(2)
        self.step_index = 0
        # who was present at the previous step (the ``appeared`` kind); everyone at the start
        self._was_present = np.ones(self.state.positions.shape[0], dtype=bool)
        if init.static_map is not None:
            self.walls: WallMap | None = init.static_map
        elif init.walls:
            self.walls = WallMap.from_polygons(init.walls)
        else:
            self.walls = None
        self.last_ttc = math.inf
        self.last_wall_clearance = math.inf
        self.last_in_sight: np.ndarray = np.ones(init.human_positions.shape[0], dtype=bool)

    @property
    def time(self) -> float:
        """Current time ``k·dt`` [s]."""
        return self.step_index * self.scenario.dt

    def observation(self) -> Observation:
        """Sense and package what the policy sees now."""
        sc = self.scenario
        positions = self.state.positions
        self.last_in_sight = np.asarray(np.isfinite(positions).all(axis=1))
        if sc.occlusion and self.walls is not None and positions.shape[0]:
            self.last_in_sight = self.walls.line_of_sight(self.robot_state[:2], positions)
            positions = np.where(self.last_in_sight[:, None], positions, np.nan)
        sensed = self.sensor.observe(
            positions,
            self.state.velocities,
            self.state.radii,
            self.robot_state[:2],
            self.init.wall_discs,
        )
        return Observation(
            time=self.time,
            step=self.step_index,
            dt=sc.dt,
            robot_state=self.robot_state.copy(),
            robot_velocity=self.robot_velocity.copy(),
            robot_radius=sc.robot_radius,
            v_max=sc.v_max,
            w_max=sc.w_max,
            goal=self.init.robot_goal.copy(),
            human_positions=sensed.positions,
            human_velocities=sensed.velocities,
            human_radii=sensed.radii,
            static_discs=sensed.static_discs,
            walls=tuple(self.init.walls),
            static_map=self.init.static_map,
            route=None if self.init.robot_route is None else self.init.robot_route.copy(),
            predictor=sensed.predictor,
            human_ids=sensed.ids,
            human_covariances=sensed.covariances,
            detections=sensed.detections,
            tentative_states=sensed.tentative_states,
            tentative_covariances=sensed.tentative_covariances,
            tentative_radii=sensed.tentative_radii,
        )

    def step(self, command: Command) -> tuple[Outcome | None, float, bool]:
        """Apply ``command`` for one step.

        Returns
        -------
        outcome : str or None
            ``success``/``collision``/``timeout`` when the episode ends.
        clearance : float
            Minimum swept clearance to the humans this step [m].
        replaced : bool
            Whether a non-finite command was replaced by a stop.
        """
        sc = self.scenario
        dt = sc.dt
        robot = None
        if sc.robot_visible:
            robot = RobotAgent(
                self.robot_state[:2].copy(), self.robot_velocity.copy(), sc.robot_radius
            )
        next_pos, next_vel = self.crowd.propose(self.state, robot, self.step_index)
        next_robot, vel, replaced = apply_command(
            self.robot_state, command, dt, sc.v_max, sc.w_max, sc.robot_model
        )
        # collision check before moving (CrowdNav)
        clearance = math.inf
        collision = False
        self.last_ttc = math.inf
        if self.state.num:
            ttc = time_to_collision(
                self.state.positions - self.robot_state[None, :2],
                self.state.velocities - vel[None, :],
                self.state.radii + sc.robot_radius,
            )
            self.last_ttc = float(np.min(ttc))
            rel = self.state.positions - self.robot_state[None, :2]
            if self.collision_velocity == "current":
                rel_v = self.state.velocities - vel[None, :]
            else:
                rel_v = (next_pos - self.state.positions) / dt - vel[None, :]
            c = swept_clearance(rel, rel_v, dt, self.state.radii + sc.robot_radius)
            c = np.where(np.isfinite(c), c, np.inf)  # absent people (NaN)
            clearance = float(np.min(c))
            collision = bool(np.any(c < 0.0))
            if collision:
                j = int(np.argmin(c))
                overlap = math.hypot(*rel[j]) < self.state.radii[j] + sc.robot_radius
                self.collision = collision_kind(
                    self.robot_state,
                    vel,
                    self.state.positions[j],
                    self.state.velocities[j],
                    sc.v_max,
                    appeared_in_contact=overlap and not bool(self._was_present[j]),
                )
        self.last_wall_clearance = math.inf
        if self.walls is not None:
            dw = self.walls.swept_clearance(self.robot_state[:2], next_robot[:2], sc.robot_radius)
            self.last_wall_clearance = dw
            if dw < 0.0:
                if not collision:
                    self.collision = "wall"
                collision = True
        reached = math.hypot(*(next_robot[:2] - self.init.robot_goal)) < sc.robot_radius
        outcome: Outcome | None = None
        if self.time >= sc.time_limit - sc.timeout_margin - 1e-9:
            outcome = "timeout"
        elif collision:
            outcome = "collision"
        elif reached:
            outcome = "success"
        # move everyone
        self.robot_state = next_robot
        self.robot_velocity = vel
        self._was_present = np.isfinite(self.state.positions[:, 0])
        self.state.positions = next_pos
        self.state.velocities = next_vel
        self.step_index += 1
        return outcome, clearance, replaced


def run_episode(
    scenario: Scenario,
    index: int,
    policy: RobotPolicy,
    sensing: SensingConfig | None = None,
    record_decisions: bool = False,
    orca: OrcaParams | None = None,
    collision_velocity: str = "current",
    crowd: CrowdModel | None = None,
) -> EpisodeLog:
    """Run episode ``index`` of ``scenario`` with ``policy`` and return its log.

    Deterministic given ``(scenario, index, policy configuration, sensing)``
    except for the wall-clock ``plan_ms``.
    """
    init = scenario.generate(index)
    sim = Simulation(scenario, init, sensing, orca, collision_velocity, crowd)
    policy.reset()
    states = [sim.robot_state.copy()]
    humans = [sim.state.positions.copy()]
    vels: list[FloatArray] = []
    clear: list[float] = []
    ttcs: list[float] = []
    wall_clear: list[float] = []
    sight: list[np.ndarray] = []
    plan_ms: list[float] = []
    plan_cpu_ms: list[float] = []
    statuses: list[str | None] = []
    fallbacks: list[bool] = []
    decisions: list[Decision] = []
    outcome: Outcome | None = None
    for _ in range(scenario.max_steps + 1):
        obs = sim.observation()
        sight.append(sim.last_in_sight.copy())
        t0, c0 = time.perf_counter(), time.thread_time()
        decision = policy.act(obs)
        plan_ms.append((time.perf_counter() - t0) * 1e3)
        plan_cpu_ms.append((time.thread_time() - c0) * 1e3)
        outcome, c, replaced = sim.step(decision.command)
        states.append(sim.robot_state.copy())
        humans.append(sim.state.positions.copy())
        vels.append(sim.robot_velocity.copy())
        clear.append(c)
        ttcs.append(sim.last_ttc)
        wall_clear.append(sim.last_wall_clearance)
        statuses.append(decision.status)
        fallbacks.append(bool(decision.fallback or replaced))
        if record_decisions:
            decisions.append(decision)
        if outcome is not None:
            break
    if outcome is None:  # pragma: no cover - max_steps guarantees a timeout
        outcome = "timeout"
    m = init.human_positions.shape[0]
    return EpisodeLog(
        outcome=outcome,
        time=sim.time,
        steps=sim.step_index,
        robot_states=np.array(states),
        robot_velocities=np.array(vels).reshape(-1, 2),
        human_positions=np.array(humans).reshape(len(humans), m, 2),
        human_radii=init.human_radii.copy(),
        clearances=np.array(clear),
        plan_ms=np.array(plan_ms),
        plan_cpu_ms=np.array(plan_cpu_ms),
        statuses=statuses,
        fallbacks=np.array(fallbacks, dtype=bool),
        goal=init.robot_goal.copy(),
        start=init.robot_start.copy(),
        robot_radius=scenario.robot_radius,
        dt=scenario.dt,
        walls=list(init.walls),
        decisions=decisions,
        collision=sim.collision if outcome == "collision" else None,
        ttc=np.array(ttcs),
        wall_clearances=np.array(wall_clear),
        route=None if init.robot_route is None else init.robot_route.copy(),
        in_sight=np.array(sight, dtype=bool).reshape(len(sight), m),
    )
