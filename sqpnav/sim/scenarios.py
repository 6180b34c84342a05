"""Benchmark scenarios: frozen parameter sets plus a seed rule per episode.

Built-in scenarios (:data:`SCENARIOS`, :func:`get_scenario`):

``circle_crossing``
    CrowdNav's test scenario (``crowd_sim/envs/crowd_sim.py``,
    ``crowd_nav/configs/env.config``): 5 humans of radius 0.3 m and preferred
    speed 1 m/s start on a circle of radius 4 m (angle uniform in [0, 2π),
    plus uniform noise ±0.5·v_pref on x and y) and walk to the antipode; a
    draw is rejected when it is closer than ``r_i + r_j + 0.2`` m to any
    existing agent's start or goal (robot included). Robot radius 0.3 m,
    v_max 1 m/s, start (0, −4) facing +y, goal (0, 4); dt 0.25 s; time limit
    25 s with CrowdNav's timeout at ``time ≥ time_limit − 1``; invisible robot;
    ORCA humans. Episode ``i`` seeds numpy's legacy ``RandomState(1000 + i)``
    and draws in CrowdNav's order, so the episodes are CrowdNav's test cases.
``square_crossing``
    CrowdNav's square crossing: a side sign (``random() > 0.5`` → left), the
    start uniform in the 10 m square's half on that side (rejected against
    existing starts), the goal uniform in the other half (rejected against
    existing goals). Same robot, timing and seeds. Use ``humans`` 5, 10, 20
    for the density sweep.
``corridor``
    The demo scenario (``sqpnav demo``): robot at the origin facing +x, goal (6, 0), radius
    0.25 m, two pedestrians (radius 0.35 m) crossing the corridor from
    (3, 1) at (0, −0.6) m/s and (4, −1.2) at (0, 0.7) m/s. Episode ``i``
    draws the pedestrians' true initial states from the demo's track
    Gaussians (position σ 0.15 m, velocity σ 0.3 m/s) with
    ``default_rng(seed)``, and they move as the predictor's constant-velocity
    model with the default diagonal process noise (q_pos 0.05 m, q_vel 0.2 m/s per
    step); dt 0.1 s, time limit 15 s, timeout at the limit. No walls.
``narrow_passage``
    A 12 m wall across y = 0 (0.2 m thick) with a 1.4 m gap at x = 0. Robot
    (0, −4) → (0, 4). 4 ORCA humans cross the other way or the same way (side
    sign per human), each routed through the gap by two waypoints
    (0, ±0.8); the robot is visible (humans yield to it in the gap), time
    limit 30 s. The walls are a map (:class:`~sqpnav.sim.walls.WallMap`):
    ORCA obstacles (polygons) for the humans and the ORCA robot, collision
    geometry for the robot, an occupancy grid for map-based planners. With
    ``walls_as_discs`` they are also stationary discs (radius 0.15 m every
    0.2 m along the wall's centre line, which covers the wall's thickness) for
    the prediction-based planners, as before maps existed: the sensing step
    hands the discs within ``static_range`` of the robot to the planner as
    zero-velocity obstacles with a fixed small covariance.
``hallway``, ``doorway``, ``blind_corner``, ``office`` (layouts with walls)
    Visible robot, ORCA humans that see the walls as ORCA obstacles and walk
    routes through the map, walls that occlude (``occlusion``): see
    :mod:`sqpnav.sim.wall_scenarios` and ``docs/walls.md``.
``eth``, ``hotel``, ``zara1`` (layout ``replay``)
    Recorded people of the ETH and UCY data sets, replayed (they do not react
    to the robot); the robot crosses the busy part of the scene over 8 m
    (seeded start/goal pairs, :mod:`sqpnav.sim.replay`); episode ``i`` uses
    seed ``i``. :func:`replay_scenario` builds the same over any file in the
    ETH/UCY format. See ``docs/recorded_people.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from sqpnav._validation import FloatArray, nonnegative, positive
from sqpnav.errors import ConfigError
from sqpnav.models import model_names
from sqpnav.sim.episode import EpisodeInit, ScenarioError
from sqpnav.sim.wall_scenarios import (
    PASSAGE_HALF_GAP,
    generate_wall_episode,
    passage_discs,
    passage_walls,
    scenario_wall_map,
)
from sqpnav.sim.walls import WallMap

__all__ = [
    "SCENARIOS",
    "EpisodeInit",
    "Scenario",
    "ScenarioError",
    "get_scenario",
    "replay_scenario",
    "scenario_names",
]

HUMAN_MODELS = ("orca", "social_force", "cv_noise", "replay")
LAYOUTS = (
    "circle_crossing",
    "square_crossing",
    "corridor",
    "narrow_passage",
    "replay",
    "hallway",
    "doorway",
    "blind_corner",
    "map",
)
#: layouts with walls built by :mod:`sqpnav.sim.wall_scenarios`
WALL_LAYOUTS = ("hallway", "doorway", "blind_corner", "map")


@dataclass(frozen=True)
class Scenario:
    """A frozen, validated benchmark scenario (see the module docstring).

    Attributes
    ----------
    name : str
        Registry name.
    layout : str
        Generator: ``circle_crossing``, ``square_crossing``, ``corridor`` or
        ``narrow_passage``.
    humans : int
        Number of humans ``M``.
    human_radius, human_v_pref : float
        [m], [m/s].
    randomize_attributes : bool
        CrowdNav's option: draw each human's v_pref ~ U(0.5, 1.5) and radius
        ~ U(0.3, 0.5) before its position (off in CrowdNav's tests).
    circle_radius, square_width : float
        Layout sizes [m] (4, 10).
    discomfort_dist : float
        Extra rejection distance between agents' starts/goals [m] (0.2).
    robot_radius, v_max, w_max : float
        Robot radius [m], speed limit [m/s], turn-rate limit [rad/s].
    robot_visible : bool
        Whether humans react to the robot (CrowdNav: invisible).
    robot_model : str
        The robot's kinematics, a :data:`sqpnav.models.MODELS` name
        (``docs/models.md``): ``crowdnav_unicycle`` (default: CrowdNav's unicycle
        robot, which turns, then moves), ``unicycle`` (sqpnav's: moves, then
        turns), ``arc_unicycle``, ``holonomic`` or ``unicycle_accel``. The SQP
        policy plans with the matching model.
    human_model : str
        ``orca``, ``social_force``, ``cv_noise`` or ``replay``.
    q_pos, q_vel : float
        Per-step noise [m], [m/s] of the ``cv_noise`` humans.
    dt : float
        Simulation and control step [s].
    time_limit : float
        [s].
    timeout_margin : float
        The episode times out once ``time ≥ time_limit − timeout_margin``
        (CrowdNav: 1 s).
    seed_base : int
        Episode ``i`` uses seed ``seed_base + i`` (CrowdNav test: 1000).
    replay_scene : str
        ``replay`` layout: a built-in recorded scene (``eth``, ``hotel``,
        ``zara1``) or the path of an ETH/UCY-format file (see
        :mod:`sqpnav.sim.replay`).
    crossing_length : float
        ``replay`` layout: start-to-goal distance of the robot [m].
    busy_window : float
        ``replay`` layout: start times are drawn in proportion to the
        person-samples in this many seconds after them [s].
    occlusion : bool
        Walls occlude: a person is sensed only when the line from the robot's
        centre to theirs crosses no wall (:meth:`WallMap.line_of_sight`).
    walls_as_discs : bool
        ``narrow_passage``: also hand the walls to prediction-based planners as
        rows of zero-velocity discs (the representation before maps).
    map_file : str
        ``map`` layout: a built-in map name (``office``) or the path of a
        map_server YAML file.
    """

    name: str
    layout: str
    humans: int = 5
    human_radius: float = 0.3
    human_v_pref: float = 1.0
    randomize_attributes: bool = False
    circle_radius: float = 4.0
    square_width: float = 10.0
    discomfort_dist: float = 0.2
    robot_radius: float = 0.3
    v_max: float = 1.0
    w_max: float = 1.8
    robot_visible: bool = False
    robot_model: str = "crowdnav_unicycle"
    human_model: str = "orca"
    q_pos: float = 0.05
    q_vel: float = 0.2
    dt: float = 0.25
    time_limit: float = 25.0
    timeout_margin: float = 1.0
    seed_base: int = 1000
    description: str = ""
    replay_scene: str = ""
    crossing_length: float = 8.0
    busy_window: float = 8.0
    occlusion: bool = False
    walls_as_discs: bool = False
    map_file: str = ""

    def __post_init__(self) -> None:
        if self.layout not in LAYOUTS:
            raise ConfigError(f"layout must be one of {', '.join(LAYOUTS)}, got {self.layout!r}")
        if not isinstance(self.robot_model, str) or self.robot_model not in model_names():
            raise ConfigError(
                f"robot_model must be one of {', '.join(model_names())}, got {self.robot_model!r}"
            )
        if self.human_model not in HUMAN_MODELS:
            raise ConfigError(
                f"human_model must be one of {', '.join(HUMAN_MODELS)}, got {self.human_model!r}"
            )
        if isinstance(self.humans, bool) or not isinstance(self.humans, int) or self.humans < 0:
            raise ConfigError(f"humans must be a non-negative integer, got {self.humans!r}")
        for name in ("human_radius", "human_v_pref", "circle_radius", "square_width", "v_max"):
            positive(name, getattr(self, name))
        for name in ("discomfort_dist", "robot_radius", "w_max", "q_pos", "q_vel"):
            nonnegative(name, getattr(self, name))
        positive("dt", self.dt)
        positive("time_limit", self.time_limit)
        tm = nonnegative("timeout_margin", self.timeout_margin)
        if tm >= self.time_limit:
            raise ConfigError(
                f"timeout_margin must be < time_limit ({self.time_limit}), "
                f"got {self.timeout_margin!r}"
            )
        if isinstance(self.seed_base, bool) or not isinstance(self.seed_base, int):
            raise ConfigError(f"seed_base must be an integer, got {self.seed_base!r}")
        positive("crossing_length", self.crossing_length)
        positive("busy_window", self.busy_window)
        if self.layout == "replay" and self.human_model != "replay":
            raise ConfigError(
                f"the replay layout needs human_model 'replay', got {self.human_model!r}"
            )
        if self.layout == "replay" and self.humans != 0:
            raise ConfigError(
                "humans must be 0 for the replay layout (the recording sets them), "
                f"got {self.humans}"
            )
        if self.layout == "replay" and not self.replay_scene:
            raise ConfigError("replay_scene must name a scene or a file for the replay layout")
        if self.layout == "map" and not self.map_file:
            raise ConfigError("map_file must name a built-in map or a map_server YAML file")
        for name in ("occlusion", "walls_as_discs"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.layout == "corridor" and self.humans != 2:
            raise ConfigError(f"humans must be 2 for the corridor layout, got {self.humans}")

    def seed(self, index: int) -> int:
        """Seed of episode ``index``: ``seed_base + index``."""
        return self.seed_base + int(index)

    @property
    def max_steps(self) -> int:
        """Upper bound on the number of steps of an episode."""
        return math.floor((self.time_limit - self.timeout_margin) / self.dt + 1e-9) + 1

    def with_overrides(self, **changes: Any) -> Scenario:
        """A copy with some fields replaced (validated again)."""
        known = {f.name for f in fields(self)}
        bad = sorted(set(changes) - known)
        if bad:
            raise ConfigError(f"unknown scenario field(s) {bad}; known: {sorted(known)}")
        return replace(self, **changes)

    def generate(self, index: int) -> EpisodeInit:
        """Initial conditions of episode ``index`` (deterministic in ``seed(index)``)."""
        seed = self.seed(index)
        if self.layout in ("circle_crossing", "square_crossing"):
            return _crowdnav_layout(self, seed)
        if self.layout == "corridor":
            return _corridor_layout(self, seed)
        if self.layout == "replay":
            return _replay_layout(self, seed)
        if self.layout in WALL_LAYOUTS:
            return generate_wall_episode(self, seed)
        return _narrow_passage_layout(self, seed)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (for JSON reports)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


# ------------------------------------------------------------------ CrowdNav layouts

_MAX_DRAWS = 100_000


class _Agent:
    __slots__ = ("gx", "gy", "px", "py", "radius")

    def __init__(self, px: float, py: float, gx: float, gy: float, radius: float) -> None:
        self.px, self.py, self.gx, self.gy, self.radius = px, py, gx, gy, radius


def _dist(x: float, y: float) -> float:
    return math.sqrt(x * x + y * y)


def _crowdnav_layout(sc: Scenario, seed: int) -> EpisodeInit:
    """CrowdNav's reset(): robot first, then humans drawn with ``RandomState(seed)``."""
    rs = np.random.RandomState(seed)
    robot = _Agent(0.0, -sc.circle_radius, 0.0, sc.circle_radius, sc.robot_radius)
    agents: list[_Agent] = [robot]
    humans: list[_Agent] = []
    v_prefs: list[float] = []
    for _ in range(sc.humans):
        radius, v_pref = sc.human_radius, sc.human_v_pref
        if sc.randomize_attributes:
            v_pref = float(rs.uniform(0.5, 1.5))
            radius = float(rs.uniform(0.3, 0.5))
        if sc.layout == "circle_crossing":
            h = _circle_human(rs, sc, radius, v_pref, agents)
        else:
            h = _square_human(rs, sc, radius, agents)
        agents.append(h)
        humans.append(h)
        v_prefs.append(v_pref)
    return _init_from_agents(sc, seed, robot, humans, v_prefs, theta=math.pi / 2)


def _circle_human(
    rs: np.random.RandomState, sc: Scenario, radius: float, v_pref: float, agents: list[_Agent]
) -> _Agent:
    for _ in range(_MAX_DRAWS):
        angle = rs.random_sample() * np.pi * 2
        px_noise = (rs.random_sample() - 0.5) * v_pref
        py_noise = (rs.random_sample() - 0.5) * v_pref
        px = sc.circle_radius * np.cos(angle) + px_noise
        py = sc.circle_radius * np.sin(angle) + py_noise
        collide = False
        for a in agents:
            min_dist = radius + a.radius + sc.discomfort_dist
            if _dist(px - a.px, py - a.py) < min_dist or _dist(px - a.gx, py - a.gy) < min_dist:
                collide = True
                break
        if not collide:
            return _Agent(float(px), float(py), float(-px), float(-py), radius)
    raise ScenarioError(
        f"circle_crossing could not place human {len(agents)} after {_MAX_DRAWS} draws "
        f"(humans={sc.humans}, circle_radius={sc.circle_radius}); use fewer humans, a larger "
        "circle_radius, or square_crossing for dense crowds"
    )


def _square_human(
    rs: np.random.RandomState, sc: Scenario, radius: float, agents: list[_Agent]
) -> _Agent:
    sign = -1.0 if rs.random_sample() > 0.5 else 1.0
    w = sc.square_width
    for _ in range(_MAX_DRAWS):
        px = rs.random_sample() * w * 0.5 * sign
        py = (rs.random_sample() - 0.5) * w
        if all(
            _dist(px - a.px, py - a.py) >= radius + a.radius + sc.discomfort_dist for a in agents
        ):
            break
    else:
        raise ScenarioError(f"square_crossing could not place a start after {_MAX_DRAWS} draws")
    for _ in range(_MAX_DRAWS):
        gx = rs.random_sample() * w * 0.5 * -sign
        gy = (rs.random_sample() - 0.5) * w
        if all(
            _dist(gx - a.gx, gy - a.gy) >= radius + a.radius + sc.discomfort_dist for a in agents
        ):
            break
    else:
        raise ScenarioError(f"square_crossing could not place a goal after {_MAX_DRAWS} draws")
    return _Agent(float(px), float(py), float(gx), float(gy), radius)


def _init_from_agents(
    sc: Scenario,
    seed: int,
    robot: _Agent,
    humans: list[_Agent],
    v_prefs: list[float],
    theta: float,
    waypoints: list[list[tuple[float, float]]] | None = None,
    walls: list[FloatArray] | None = None,
    wall_discs: FloatArray | None = None,
    static_map: WallMap | None = None,
) -> EpisodeInit:
    m = len(humans)
    wps = []
    for i, h in enumerate(humans):
        pts = [*(waypoints[i] if waypoints else []), (h.gx, h.gy)]
        wps.append(np.array(pts, dtype=np.float64).reshape(-1, 2))
    return EpisodeInit(
        seed=seed,
        robot_start=np.array([robot.px, robot.py, theta]),
        robot_goal=np.array([robot.gx, robot.gy]),
        human_positions=np.array([[h.px, h.py] for h in humans], dtype=np.float64).reshape(m, 2),
        human_velocities=np.zeros((m, 2)),
        human_waypoints=wps,
        human_radii=np.array([h.radius for h in humans], dtype=np.float64),
        human_v_pref=np.array(v_prefs, dtype=np.float64),
        walls=walls or [],
        wall_discs=wall_discs if wall_discs is not None else np.zeros((0, 3)),
        static_map=static_map,
        robot_route=(
            static_map.route((robot.px, robot.py), (robot.gx, robot.gy), sc.robot_radius + 0.1)
            if static_map is not None
            else None
        ),
    )


# ---------------------- the demo scenario (``sqpnav demo``, docs/crowd_benchmark.md)

CORRIDOR_TRACKS = ((3.0, 1.0, 0.0, -0.6), (4.0, -1.2, 0.0, 0.7))


def _corridor_layout(sc: Scenario, seed: int) -> EpisodeInit:
    rng = np.random.default_rng(seed)
    mean = np.array(CORRIDOR_TRACKS)
    std = np.array([0.15, 0.15, 0.3, 0.3])
    states = mean + std * rng.standard_normal(mean.shape)
    pos, vel = states[:, :2], states[:, 2:]
    goals = pos + 10.0 * mean[:, 2:]  # far along the nominal crossing direction
    return EpisodeInit(
        seed=seed,
        robot_start=np.zeros(3),
        robot_goal=np.array([6.0, 0.0]),
        human_positions=pos.copy(),
        human_velocities=vel.copy(),
        human_waypoints=[g[None, :].copy() for g in goals],
        human_radii=np.full(2, sc.human_radius),
        human_v_pref=np.hypot(mean[:, 2], mean[:, 3]),
    )


# ------------------------------------------------------------------ narrow passage


def _narrow_passage_layout(sc: Scenario, seed: int) -> EpisodeInit:
    rs = np.random.RandomState(seed)
    robot = _Agent(0.0, -4.0, 0.0, 4.0, sc.robot_radius)
    agents: list[_Agent] = [robot]
    humans: list[_Agent] = []
    wps: list[list[tuple[float, float]]] = []
    gap = PASSAGE_HALF_GAP + 0.1
    for _ in range(sc.humans):
        sign = -1.0 if rs.random_sample() > 0.5 else 1.0
        r = sc.human_radius
        for _ in range(_MAX_DRAWS):
            px = (rs.random_sample() - 0.5) * 6.0
            py = sign * (1.5 + 3.0 * rs.random_sample())
            gx = (rs.random_sample() - 0.5) * 6.0
            gy = -sign * (1.5 + 3.0 * rs.random_sample())
            ok = all(
                _dist(px - a.px, py - a.py) >= r + a.radius + sc.discomfort_dist
                and _dist(gx - a.gx, gy - a.gy) >= r + a.radius + sc.discomfort_dist
                for a in agents
            )
            if ok:
                break
        else:
            raise ScenarioError(f"narrow_passage could not place a human after {_MAX_DRAWS} draws")
        h = _Agent(float(px), float(py), float(gx), float(gy), r)
        agents.append(h)
        humans.append(h)
        wps.append([(0.0, sign * gap), (0.0, -sign * gap)])
    return _init_from_agents(
        sc,
        seed,
        robot,
        humans,
        [sc.human_v_pref] * sc.humans,
        theta=math.pi / 2,
        waypoints=wps,
        walls=passage_walls(),
        wall_discs=passage_discs() if sc.walls_as_discs else None,
        static_map=scenario_wall_map(sc),
    )


# ------------------------------------------------------------------ recorded people


def _replay_layout(sc: Scenario, seed: int) -> EpisodeInit:
    from sqpnav.sim.replay import draw_replay_crossing

    draw = draw_replay_crossing(
        sc.replay_scene,
        sc.dt,
        sc.max_steps + 2,
        sc.robot_radius + sc.human_radius + sc.discomfort_dist,
        sc.crossing_length,
        sc.busy_window,
        seed,
    )
    if draw is None:
        raise ScenarioError(
            f"replay scene {sc.replay_scene!r}: no start/goal pair found "
            f"(crossing_length={sc.crossing_length} m may not fit the scene, or it has no people)"
        )
    pos, vel = draw.positions, draw.velocities
    m = pos.shape[0]
    last = [pos[i, np.flatnonzero(np.isfinite(pos[i, :, 0]))[-1]][None, :] for i in range(m)]
    return EpisodeInit(
        seed=seed,
        robot_start=draw.start,
        robot_goal=draw.goal,
        human_positions=pos[:, 0].copy(),
        human_velocities=vel[:, 0].copy(),
        human_waypoints=[w.copy() for w in last],
        human_radii=np.full(m, sc.human_radius),
        human_v_pref=np.full(m, sc.human_v_pref),
        human_trajectories=pos,
        human_trajectory_velocities=vel,
    )


# ------------------------------------------------------------------ registry

SCENARIOS: dict[str, Scenario] = {
    "circle_crossing": Scenario(
        name="circle_crossing",
        layout="circle_crossing",
        description="CrowdNav circle crossing (5 ORCA humans, invisible robot, seeds 1000+i)",
    ),
    "square_crossing": Scenario(
        name="square_crossing",
        layout="square_crossing",
        description="CrowdNav square crossing (10 m square, invisible robot, seeds 1000+i)",
    ),
    "corridor": Scenario(
        name="corridor",
        layout="corridor",
        humans=2,
        human_radius=0.35,
        robot_radius=0.25,
        v_max=1.2,
        w_max=1.8,
        human_model="cv_noise",
        dt=0.1,
        time_limit=15.0,
        timeout_margin=0.0,
        seed_base=0,
        description="sqpnav demo's scenario: two pedestrians crossing, CV + diagonal process noise",
    ),
    "narrow_passage": Scenario(
        name="narrow_passage",
        layout="narrow_passage",
        humans=4,
        robot_visible=True,
        time_limit=30.0,
        description="1.4 m gap in a wall; ORCA humans routed through the gap",
    ),
    "hallway": Scenario(
        name="hallway",
        layout="hallway",
        humans=4,
        robot_visible=True,
        occlusion=True,
        time_limit=30.0,
        description="2.4 m wide corridor, people mostly oncoming; ORCA humans see the walls",
    ),
    "doorway": Scenario(
        name="doorway",
        layout="doorway",
        humans=5,
        robot_visible=True,
        occlusion=True,
        time_limit=30.0,
        description="two rooms joined by a 1.2 m door (one person at a time); people cross",
    ),
    "blind_corner": Scenario(
        name="blind_corner",
        layout="blind_corner",
        humans=4,
        robot_visible=True,
        occlusion=True,
        time_limit=30.0,
        description="T junction, robot turns a blind corner; people sensed in line of sight only",
    ),
    "office": Scenario(
        name="office",
        layout="map",
        map_file="office",
        humans=6,
        robot_visible=True,
        occlusion=True,
        time_limit=45.0,
        crossing_length=8.0,
        description="office map from the shipped YAML + PGM (corridor, six rooms, 1 m doors)",
    ),
}
for _scene in ("eth", "hotel", "zara1"):
    SCENARIOS[_scene] = Scenario(
        name=_scene,
        layout="replay",
        humans=0,
        human_model="replay",
        replay_scene=_scene,
        seed_base=0,
        description=f"recorded people of the {_scene} scene (ETH/UCY), robot crossing 8 m",
    )


def replay_scenario(path: str, **overrides: Any) -> Scenario:
    """A replay scenario over any ETH/UCY-format file (``frame pedestrian x y``) [m]."""
    from pathlib import Path

    kw: dict[str, Any] = {
        "name": Path(path).stem,
        "layout": "replay",
        "humans": 0,
        "human_model": "replay",
        "replay_scene": str(path),
        "seed_base": 0,
        "description": f"recorded people of {path}",
    }
    kw.update(overrides)
    return Scenario(**kw)


def scenario_names() -> list[str]:
    """Names of the built-in scenarios."""
    return sorted(SCENARIOS)


def get_scenario(name: str, **overrides: Any) -> Scenario:
    """A built-in scenario by name, with optional field overrides (e.g. ``humans=10``)."""
    if name not in SCENARIOS:
        raise ConfigError(f"unknown scenario {name!r}; available: {', '.join(scenario_names())}")
    sc = SCENARIOS[name]
    return sc.with_overrides(**overrides) if overrides else sc
