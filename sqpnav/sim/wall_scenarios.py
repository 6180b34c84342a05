"""Scenarios with walls: hallway, doorway, blind corner, and maps from files (the office).

Every layout here builds a :class:`~sqpnav.sim.walls.WallMap` (polygons and their
occupancy grid), draws the robot's start and goal and the humans' starts and goals
in free space with :class:`numpy.random.RandomState` seeded by the episode's seed
(a draw closer than ``r_i + r_j + discomfort_dist`` to an existing agent's start or
goal, robot included, is rejected, as in CrowdNav), and routes every human through
the map: its waypoints are :func:`sqpnav.maps.plan_route` on the map inflated by
its radius + 0.05 m. The robot's own global route (clearance ``robot_radius`` +
0.1 m) is in :attr:`EpisodeInit.robot_route`; a map-based planner gets it with the
map in every observation.

``hallway``
    A straight corridor 2.4 m wide (walls 0.2 m thick along y = ±1.2 … ±1.4, x in
    [−9, 9], open ends). Robot (−7, 0) facing +x → (7, 0). Each human walks towards
    the robot (probability 0.75: start x in [1, 8], goal x in [−8, −1]) or the same
    way (start x in [−5, 1], goal x in [3, 8.5]), y uniform in [−0.8, 0.8].
``doorway``
    Two 10 × 4 m rooms inside a closed box (x in [−5, 5], y in [−4.2, 4.2]) joined by
    a 1.2 m door at x in [−0.6, 0.6] in the 0.2 m wall along y = 0; one person fits
    through at a time. Robot from (U(−3, 3), −2.5) facing +y to (U(−3, 3), 2.5);
    humans start in one room (side sign per human) and walk to the other.
``blind_corner``
    A T junction of two 2.4 m corridors: the main one along x (x in [−8, 8]), a
    branch going up (+y) from its middle. Robot (−6.5, 0) facing +x → (0, 6.5): it
    turns left round a corner it cannot see past; with ``occlusion`` people in the
    branch are sensed only once the line from the robot to them is clear. Humans
    start in the branch (probability 0.6; goal in the main corridor's left or right
    arm) or in the main corridor's right arm (goal in the left arm or up the branch).
``office`` (layout ``map``)
    The office map shipped as ``sqpnav/data/maps/office.yaml`` + ``office.pgm``
    (map_server format; 16 × 12 m, 0.05 m cells, drawn for the project: a corridor
    with six rooms, 1 m doors, furniture). Robot start and goal drawn in free space
    (clearance 0.6 m) with a route of at least ``crossing_length`` [m]; humans drawn
    in free space with routes of at least 3 m. Any other map_server file works the
    same way through ``map_file`` (``Scenario(layout="map", map_file=path)``).
"""

from __future__ import annotations

import math
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.maps import NoRouteError, load_map_server
from sqpnav.sim.episode import EpisodeInit, ScenarioError
from sqpnav.sim.walls import WallMap, rectangle

if TYPE_CHECKING:  # the scenarios module imports this one
    from sqpnav.sim.scenarios import Scenario

__all__ = [
    "BUILTIN_MAPS",
    "blind_corner_polygons",
    "doorway_polygons",
    "generate_wall_episode",
    "hallway_polygons",
    "map_path",
    "office_polygons",
    "passage_discs",
    "passage_walls",
    "scenario_wall_map",
]

#: maps shipped in ``sqpnav/data/maps`` (name → YAML file name)
BUILTIN_MAPS = {"office": "office.yaml"}
#: grid resolution of the maps built from polygons [m]
WALL_RESOLUTION = 0.05
_MAX_DRAWS = 2000
#: added to a human's radius for its route [m]
HUMAN_ROUTE_MARGIN = 0.05
#: added to the robot's radius for its global route [m]
ROBOT_ROUTE_MARGIN = 0.1

Region = tuple[float, float, float, float]


# ------------------------------------------------------------------ geometry of the scenes

PASSAGE_HALF_GAP = 0.7
PASSAGE_HALF_THICKNESS = 0.1
PASSAGE_HALF_LENGTH = 6.0
PASSAGE_DISC_RADIUS = 0.15
PASSAGE_DISC_SPACING = 0.2


def passage_walls() -> list[FloatArray]:
    """The two wall rectangles of ``narrow_passage`` (counter-clockwise vertices) [m]."""
    g, t, length = PASSAGE_HALF_GAP, PASSAGE_HALF_THICKNESS, PASSAGE_HALF_LENGTH
    left = np.array([[-length, -t], [-g, -t], [-g, t], [-length, t]])
    right = np.array([[g, -t], [length, -t], [length, t], [g, t]])
    return [left, right]


def passage_discs() -> FloatArray:
    """Discs ``[x, y, r]`` (K, 3) covering the passage walls [m]."""
    xs = np.arange(
        PASSAGE_HALF_GAP + PASSAGE_DISC_RADIUS - PASSAGE_HALF_THICKNESS,
        PASSAGE_HALF_LENGTH + 1e-9,
        PASSAGE_DISC_SPACING,
    )
    xs = np.concatenate([-xs[::-1], xs])
    return np.column_stack([xs, np.zeros_like(xs), np.full_like(xs, PASSAGE_DISC_RADIUS)])


def hallway_polygons() -> list[FloatArray]:
    """The two walls of ``hallway`` (counter-clockwise rectangles) [m]."""
    return [rectangle(-9.0, 1.2, 9.0, 1.4), rectangle(-9.0, -1.4, 9.0, -1.2)]


def doorway_polygons() -> list[FloatArray]:
    """The box and the wall with the 1.2 m door of ``doorway`` [m]."""
    return [
        rectangle(-5.2, -4.4, 5.2, -4.2),  # bottom
        rectangle(-5.2, 4.2, 5.2, 4.4),  # top
        rectangle(-5.2, -4.2, -5.0, 4.2),  # left
        rectangle(5.0, -4.2, 5.2, 4.2),  # right
        rectangle(-5.0, -0.1, -0.6, 0.1),  # dividing wall, left of the door
        rectangle(0.6, -0.1, 5.0, 0.1),  # right of the door
    ]


def blind_corner_polygons() -> list[FloatArray]:
    """The walls of the ``blind_corner`` T junction [m] (two L-shaped corners and the far wall)."""
    w, t = 1.2, 0.2
    left = np.array([[-8.0, w], [-w, w], [-w, 8.0], [-w - t, 8.0], [-w - t, w + t], [-8.0, w + t]])
    right = np.array([[w, w], [8.0, w], [8.0, w + t], [w + t, w + t], [w + t, 8.0], [w, 8.0]])
    return [left, right, rectangle(-8.0, -w - t, 8.0, -w)]


def office_polygons() -> list[FloatArray]:
    """The office map as drawn (the shipped PGM is these polygons at 0.05 m) [m].

    A 16 × 12 m floor (outer walls 0.2 m), a 2 m corridor along y in [5, 7] (walls
    0.15 m), three rooms on each side (walls at x = 5.3 and 10.6), one 1 m door
    per room, a desk, a meeting table and a cabinet.
    """
    t = 0.15
    polys = [
        rectangle(0.0, 0.0, 16.0, 0.2),
        rectangle(0.0, 11.8, 16.0, 12.0),
        rectangle(0.0, 0.2, 0.2, 11.8),
        rectangle(15.8, 0.2, 16.0, 11.8),
    ]
    for x0, x1 in ((0.2, 2.2), (3.2, 7.5), (8.5, 12.8), (13.8, 15.8)):  # south corridor wall
        polys.append(rectangle(x0, 5.0 - t, x1, 5.0))
    for x0, x1 in ((0.2, 3.5), (4.5, 9.0), (10.0, 12.0), (13.0, 15.8)):  # north corridor wall
        polys.append(rectangle(x0, 7.0, x1, 7.0 + t))
    for x in (5.3, 10.6):  # walls between rooms
        polys.append(rectangle(x, 0.2, x + t, 5.0 - t))
        polys.append(rectangle(x, 7.0 + t, x + t, 11.8))
    polys += [
        rectangle(1.5, 1.5, 3.5, 2.5),  # desk
        rectangle(6.6, 8.8, 8.8, 10.0),  # meeting table
        rectangle(14.9, 1.0, 15.8, 3.5),  # cabinet
    ]
    return polys


OFFICE_BOUNDS = (-0.5, -0.5, 16.5, 12.5)


@lru_cache(maxsize=16)
def _polygon_map(layout: str) -> WallMap:
    build = {
        "hallway": hallway_polygons,
        "doorway": doorway_polygons,
        "blind_corner": blind_corner_polygons,
        "narrow_passage": passage_walls,
    }[layout]
    bounds = (-7.0, -5.5, 7.0, 5.5) if layout == "narrow_passage" else None
    return WallMap.from_polygons(build(), WALL_RESOLUTION, margin=1.0, name=layout, bounds=bounds)


@lru_cache(maxsize=16)
def _file_map(path: str, name: str) -> WallMap:
    return WallMap.from_grid(load_map_server(path), name=name)


def map_path(map_file: str) -> str:
    """Path of a map_server YAML: a built-in name (:data:`BUILTIN_MAPS`) or a file path."""
    if map_file in BUILTIN_MAPS:
        ref = resources.files("sqpnav.data").joinpath("maps", BUILTIN_MAPS[map_file])
        return str(ref)
    if not Path(map_file).is_file():
        raise ScenarioError(
            f"map_file must be one of {', '.join(sorted(BUILTIN_MAPS))} or a map_server YAML "
            f"file, got {map_file!r}"
        )
    return str(Path(map_file).resolve())


def scenario_wall_map(sc: Scenario) -> WallMap | None:
    """The walls of a scenario (cached per layout / map file), ``None`` without walls."""
    if sc.layout in ("hallway", "doorway", "blind_corner"):
        return _polygon_map(sc.layout)
    if sc.layout == "map":
        return _file_map(map_path(sc.map_file), sc.map_file)
    if sc.layout == "narrow_passage":
        return _polygon_map("narrow_passage")
    return None


# ------------------------------------------------------------------ drawing agents


class _Draw:
    """Rejection sampling of starts and goals against the agents placed so far."""

    def __init__(self, sc: Scenario, wm: WallMap, rs: np.random.RandomState) -> None:
        self.sc, self.wm, self.rs = sc, wm, rs
        self.points: list[tuple[FloatArray, float]] = []  # starts and goals with radii

    def free(self, p: FloatArray, radius: float, wall_clearance: float) -> bool:
        if float(self.wm.clearance(p[None])[0]) < wall_clearance:
            return False
        if float(self.wm.sdf.values(p)) < wall_clearance:
            return False
        d = self.sc.discomfort_dist
        return all(math.hypot(*(p - q)) >= radius + r + d for q, r in self.points)

    def point(self, region: Region, radius: float, wall_clearance: float) -> FloatArray | None:
        x0, y0, x1, y1 = region
        rs = self.rs
        p = np.array([x0 + (x1 - x0) * rs.random_sample(), y0 + (y1 - y0) * rs.random_sample()])
        return p if self.free(p, radius, wall_clearance) else None

    def add(self, p: FloatArray, radius: float) -> None:
        self.points.append((p, radius))


def _route_length(route: FloatArray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(route, axis=0), axis=1)))


def _human(
    draw: _Draw,
    regions: list[tuple[Region, Region]],
    weights: list[float],
    radius: float,
    min_route: float = 0.0,
) -> tuple[FloatArray, FloatArray]:
    """Start (2,) and waypoints (K, 2) of one human: a region pair by weight, then points."""
    rs = draw.rs
    cum = np.cumsum(weights) / np.sum(weights)
    for _ in range(_MAX_DRAWS):
        k = int(np.searchsorted(cum, rs.random_sample(), side="right"))
        k = min(k, len(regions) - 1)
        start = draw.point(regions[k][0], radius, radius + 0.1)
        goal = draw.point(regions[k][1], radius, radius + 0.3)
        if start is None or goal is None:
            continue
        try:
            route = draw.wm.route(start, goal, radius + HUMAN_ROUTE_MARGIN, coarse=True)
        except NoRouteError:
            continue
        if _route_length(route) < min_route:
            continue
        draw.add(start, radius)
        draw.add(goal, radius)
        return start, route[1:]
    raise ScenarioError(
        f"{draw.sc.name}: could not place human {len(draw.points) // 2} after {_MAX_DRAWS} "
        f"draws (humans={draw.sc.humans}); use fewer humans"
    )


def _episode(
    sc: Scenario,
    seed: int,
    wm: WallMap,
    start: FloatArray,
    goal: FloatArray,
    humans: list[tuple[FloatArray, FloatArray]],
) -> EpisodeInit:
    m = len(humans)
    try:
        robot_route = wm.route(start[:2], goal, sc.robot_radius + ROBOT_ROUTE_MARGIN)
    except NoRouteError as exc:
        raise ScenarioError(f"{sc.name}: no route for the robot: {exc}") from None
    return EpisodeInit(
        seed=seed,
        robot_start=np.asarray(start, dtype=np.float64),
        robot_goal=np.asarray(goal, dtype=np.float64),
        human_positions=np.array([h[0] for h in humans], dtype=np.float64).reshape(m, 2),
        human_velocities=np.zeros((m, 2)),
        human_waypoints=[np.asarray(h[1], dtype=np.float64).reshape(-1, 2) for h in humans],
        human_radii=np.full(m, sc.human_radius),
        human_v_pref=np.full(m, sc.human_v_pref),
        walls=[p.copy() for p in wm.polygons],
        static_map=wm,
        robot_route=robot_route,
    )


def _hallway(sc: Scenario, seed: int, wm: WallMap) -> EpisodeInit:
    rs = np.random.RandomState(seed)
    draw = _Draw(sc, wm, rs)
    start, goal = np.array([-7.0, 0.0, 0.0]), np.array([7.0, 0.0])
    draw.add(start[:2], sc.robot_radius)
    draw.add(goal, sc.robot_radius)
    y = 0.8
    oncoming = ((1.0, -y, 8.0, y), (-8.0, -y, -1.0, y))
    same_way = ((-5.0, -y, 1.0, y), (3.0, -y, 8.5, y))
    humans = [
        _human(draw, [oncoming, same_way], [0.75, 0.25], sc.human_radius) for _ in range(sc.humans)
    ]
    return _episode(sc, seed, wm, start, goal, humans)


def _doorway(sc: Scenario, seed: int, wm: WallMap) -> EpisodeInit:
    rs = np.random.RandomState(seed)
    draw = _Draw(sc, wm, rs)
    start = np.array([-3.0 + 6.0 * rs.random_sample(), -2.5, math.pi / 2])
    goal = np.array([-3.0 + 6.0 * rs.random_sample(), 2.5])
    draw.add(start[:2], sc.robot_radius)
    draw.add(goal, sc.robot_radius)
    south, north = (-4.6, -3.8, 4.6, -0.8), (-4.6, 0.8, 4.6, 3.8)
    humans = [
        _human(draw, [(north, south), (south, north)], [0.5, 0.5], sc.human_radius)
        for _ in range(sc.humans)
    ]
    return _episode(sc, seed, wm, start, goal, humans)


def _blind_corner(sc: Scenario, seed: int, wm: WallMap) -> EpisodeInit:
    rs = np.random.RandomState(seed)
    draw = _Draw(sc, wm, rs)
    start, goal = np.array([-6.5, 0.0, 0.0]), np.array([0.0, 6.5])
    draw.add(start[:2], sc.robot_radius)
    draw.add(goal, sc.robot_radius)
    y = 0.7
    branch = (-0.7, 3.0, 0.7, 7.5)
    left, right = (-7.5, -y, -2.5, y), (2.5, -y, 7.5, y)
    pairs = [(branch, left), (branch, right), (right, left), (right, branch)]
    humans = [
        _human(draw, pairs, [0.35, 0.25, 0.25, 0.15], sc.human_radius) for _ in range(sc.humans)
    ]
    return _episode(sc, seed, wm, start, goal, humans)


def _from_map(sc: Scenario, seed: int, wm: WallMap) -> EpisodeInit:
    rs = np.random.RandomState(seed)
    draw = _Draw(sc, wm, rs)
    region = wm.bounds
    for _ in range(_MAX_DRAWS):
        a = draw.point(region, sc.robot_radius, 0.6)
        b = draw.point(region, sc.robot_radius, 0.6)
        if a is None or b is None:
            continue
        try:  # the length test on the coarse field; the robot's route on the fine one
            route = wm.route(a, b, sc.robot_radius + ROBOT_ROUTE_MARGIN, coarse=True)
        except NoRouteError:
            continue
        if _route_length(route) >= sc.crossing_length:
            break
    else:
        raise ScenarioError(
            f"{sc.name}: no robot start/goal with a route of {sc.crossing_length} m "
            f"after {_MAX_DRAWS} draws"
        )
    d = route[1] - route[0]
    start = np.array([a[0], a[1], math.atan2(d[1], d[0])])
    draw.add(a, sc.robot_radius)
    draw.add(b, sc.robot_radius)
    humans = [
        _human(draw, [(region, region)], [1.0], sc.human_radius, min_route=3.0)
        for _ in range(sc.humans)
    ]
    return _episode(sc, seed, wm, start, b, humans)


def generate_wall_episode(sc: Scenario, seed: int) -> EpisodeInit:
    """Initial conditions of one episode of a wall layout (see the module docstring)."""
    wm = scenario_wall_map(sc)
    if wm is None:
        raise ScenarioError(f"layout {sc.layout!r} has no walls")
    build = {
        "hallway": _hallway,
        "doorway": _doorway,
        "blind_corner": _blind_corner,
        "map": _from_map,
    }[sc.layout]
    return build(sc, seed, wm)
