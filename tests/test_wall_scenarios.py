"""Wall scenarios: maps, geometry, occlusion, routes and the wall metrics.

Everything is checked against independent computations: brute-force sampling of
the geometry, exact cell squares, closed forms of the time to collision and of the
turning of hand-made paths, the shipped map file against the polygons drawn in code.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from sqpnav.errors import ConfigError
from sqpnav.maps import OccupancyGrid, load_map_server
from sqpnav.sim.geometry import point_to_segment_distance
from sqpnav.sim.metrics import TTC_CAP, episode_metrics, path_turning
from sqpnav.sim.planners import make_policy
from sqpnav.sim.policy import Observation
from sqpnav.sim.routing import RouteCarrot
from sqpnav.sim.scenarios import EpisodeInit, get_scenario
from sqpnav.sim.wall_scenarios import (
    OFFICE_BOUNDS,
    WALL_RESOLUTION,
    map_path,
    office_polygons,
    scenario_wall_map,
)
from sqpnav.sim.walls import WallMap, grid_rectangles, points_in_polygons, rectangle
from sqpnav.sim.world import Simulation, run_episode, time_to_collision

WALL_SCENES = ("hallway", "doorway", "blind_corner", "office", "narrow_passage")


def _edge_distance(points: np.ndarray, polygons) -> np.ndarray:
    """Distance of points (P, 2) to the polygons' boundaries (exact point-to-edge, all edges)."""
    edges = [(a, b) for p in polygons for a, b in zip(p, np.roll(p, -1, axis=0), strict=True)]
    a = np.array([e[0] for e in edges])
    b = np.array([e[1] for e in edges])
    return point_to_segment_distance(points[:, None, :], a[None], b[None]).min(axis=1)


def _winding_inside(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Inside test by the winding number (sum of signed angles), not the even-odd rule."""
    d = poly[None, :, :] - points[:, None, :]
    e = np.roll(d, -1, axis=1)
    ang = np.arctan2(d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0], np.sum(d * e, axis=-1))
    return np.abs(np.sum(ang, axis=1)) > math.pi


# ------------------------------------------------------------------ scenarios


@pytest.mark.parametrize("name", WALL_SCENES)
def test_wall_scenarios_are_deterministic_per_seed(name):
    sc = get_scenario(name)
    a, b, c = sc.generate(3), sc.generate(3), sc.generate(4)
    for field in ("robot_start", "robot_goal", "human_positions", "robot_route"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    for wa, wb in zip(a.human_waypoints, b.human_waypoints, strict=True):
        np.testing.assert_array_equal(wa, wb)
    assert not np.array_equal(a.human_positions, c.human_positions)
    assert a.static_map is not None and len(a.walls) == len(a.static_map.polygons)


@pytest.mark.parametrize("name", WALL_SCENES)
def test_starts_goals_and_routes_keep_clear_of_the_walls(name):
    """Exact polygon geometry (not the distance field the routes were planned on)."""
    sc = get_scenario(name)
    for i in range(2):
        init = sc.generate(i)
        wm = init.static_map
        pts = np.vstack([init.robot_start[None, :2], init.robot_goal[None], init.human_positions])
        radii = np.concatenate([[sc.robot_radius] * 2, init.human_radii])
        assert np.all(wm.clearance(pts) >= radii - 1e-9)
        assert not wm.inside(pts).any()
        goals = np.array([w[-1] for w in init.human_waypoints])
        assert np.all(wm.clearance(goals) >= init.human_radii)
        # the robot's route, densely sampled, keeps its radius from every wall edge
        r = init.robot_route
        np.testing.assert_allclose(r[0], init.robot_start[:2])
        np.testing.assert_allclose(r[-1], init.robot_goal)
        t = np.linspace(0, 1, 50)[:, None]
        samples = np.vstack([a + t * (b - a) for a, b in itertools.pairwise(r)])
        assert np.all(wm.clearance(samples) >= sc.robot_radius)
        for j, wps in enumerate(init.human_waypoints):
            path = np.vstack([init.human_positions[j], wps])
            hs = np.vstack([a + t * (b - a) for a, b in itertools.pairwise(path)])
            assert np.all(wm.clearance(hs) >= init.human_radii[j])


def test_office_map_file_equals_the_polygons_drawn_in_code():
    grid = load_map_server(map_path("office"))
    ref = OccupancyGrid.from_polygons(office_polygons(), WALL_RESOLUTION, OFFICE_BOUNDS)
    assert grid.resolution == ref.resolution
    np.testing.assert_allclose(grid.origin, ref.origin)
    np.testing.assert_array_equal(grid.data, ref.data)
    wm = scenario_wall_map(get_scenario("office"))
    assert wm is not None and wm.grid.data.shape == ref.data.shape


def test_narrow_passage_is_a_map_and_discs_only_on_request():
    plain = get_scenario("narrow_passage").generate(0)
    assert plain.wall_discs.shape == (0, 3) and plain.static_map is not None
    discs = get_scenario("narrow_passage", walls_as_discs=True).generate(0)
    assert discs.wall_discs.shape[0] > 0
    np.testing.assert_array_equal(plain.human_positions, discs.human_positions)
    # the discs cover the wall polygons' centre line
    assert np.all(plain.static_map.clearance(discs.wall_discs[:, :2]) < 0)


def test_map_layout_needs_a_map_file():
    with pytest.raises(ConfigError, match="map_file"):
        get_scenario("office", map_file="")
    with pytest.raises(Exception, match="map_file"):
        get_scenario("office", map_file="/nonexistent/map.yaml").generate(0)


@pytest.mark.parametrize("name", ["hallway", "doorway", "blind_corner", "office"])
def test_orca_humans_never_enter_the_walls(name):
    sc = get_scenario(name, time_limit=12.0)
    policy = make_policy("orca", sc)
    for i in range(2):
        log = run_episode(sc, i, policy)
        wm = sc.generate(i).static_map
        pos = log.human_positions.reshape(-1, 2)
        assert not wm.inside(pos).any()
        # centre distance to every wall edge ≥ the radius (ORCA pads it by 0.01 m)
        r = np.tile(log.human_radii, log.human_positions.shape[0])
        assert np.all(wm.clearance(pos) >= r - 1e-3)


# ------------------------------------------------------------------ geometry


def test_swept_clearance_matches_brute_force():
    rng = np.random.default_rng(5)
    polys = [rectangle(-1.0, -0.2, 1.0, 0.2), np.array([[2.0, 1.0], [3.0, 2.5], [1.5, 2.0]])]
    wm = WallMap.from_polygons(polys, 0.05)
    for _ in range(40):
        a = rng.uniform(-2.5, 3.5, 2)
        b = a + rng.uniform(-1.0, 1.0, 2)
        radius = 0.3
        got = wm.swept_clearance(a, b, radius)
        t = np.linspace(0.0, 1.0, 2001)[:, None]
        seg = a + t * (b - a)
        inside = np.zeros(len(seg), dtype=bool)
        for p in polys:
            inside |= _winding_inside(seg, p)
        d = _edge_distance(seg, polys)
        if _winding_inside(a[None], polys[0])[0] or _winding_inside(a[None], polys[1])[0]:
            assert got < 0
        elif inside.any():
            assert got == pytest.approx(-radius, abs=1e-9)  # crosses an edge: distance 0
        else:
            assert got == pytest.approx(float(d.min()) - radius, abs=1e-3)


def test_inside_and_clearance_against_winding_number():
    rng = np.random.default_rng(0)
    poly = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [1.0, 0.8], [0.0, 2.0]])  # concave
    wm = WallMap.from_polygons([poly])
    pts = rng.uniform(-0.5, 2.5, (400, 2))
    np.testing.assert_array_equal(wm.inside(pts), _winding_inside(pts, wm.polygons[0]))
    np.testing.assert_array_equal(points_in_polygons(pts, [poly]), _winding_inside(pts, poly))
    c = wm.clearance(pts)
    np.testing.assert_allclose(np.abs(c), _edge_distance(pts, [poly]), atol=1e-12)


def test_grid_rectangles_cover_exactly_the_occupied_cells():
    rng = np.random.default_rng(1)
    mask = rng.random((23, 31)) < 0.3
    grid = OccupancyGrid.from_mask(mask, 0.1, (1.0, -2.0, 0.4))
    rects = grid_rectangles(grid)
    centres = grid.cell_centers().reshape(-1, 2)
    covered = np.zeros(len(centres), dtype=int)
    for r in rects:
        covered += points_in_polygons(centres, [r])
    np.testing.assert_array_equal(covered.reshape(mask.shape) > 0, mask)
    assert covered.max() == 1  # disjoint

    def area(r):  # shoelace
        return 0.5 * abs(
            float(np.sum(r[:, 0] * np.roll(r[:, 1], -1) - np.roll(r[:, 0], -1) * r[:, 1]))
        )

    total = sum(area(r) for r in rects)
    assert total == pytest.approx(mask.sum() * 0.01)


def test_line_of_sight_hand_built_case():
    wm = WallMap.from_polygons([rectangle(-0.5, -0.5, 0.5, 0.5)])
    robot = np.array([-2.0, 0.0])
    targets = np.array(
        [
            [2.0, 0.0],  # behind the block
            [2.0, 2.0],  # line passes above the block's corner (0.5, 0.5)? y at x=-0.5 is 0.75
            [0.0, 2.0],  # line y = 0.5 + ... passes (-0.5, 0.75): above, visible
            [2.0, 1.0],  # line y = (x + 2)/4: at x = −0.5, y = 0.375 < 0.5: hidden
            [2.0, 1.5],  # line y = 3(x + 2)/8: at x = −0.5, y = 0.5625 > 0.5: visible
            [2.0, 0.5],  # line y = (x + 2)/8: at x = −0.5, y = 0.1875: hidden
            [np.nan, np.nan],  # absent
            [0.0, 0.0],  # inside the wall
        ]
    )
    np.testing.assert_array_equal(
        wm.line_of_sight(robot, targets), [False, True, True, False, True, False, False, False]
    )


def test_occluded_people_are_not_sensed():
    wm = WallMap.from_polygons([rectangle(-0.5, -0.5, 0.5, 0.5)])
    init = EpisodeInit(
        seed=0,
        robot_start=np.array([-2.0, 0.0, 0.0]),
        robot_goal=np.array([3.0, 3.0]),
        human_positions=np.array([[2.0, 0.0], [2.0, 2.0]]),
        human_velocities=np.zeros((2, 2)),
        human_waypoints=[np.array([[2.0, 0.0]]), np.array([[2.0, 2.0]])],
        human_radii=np.full(2, 0.3),
        human_v_pref=np.ones(2),
        walls=list(wm.polygons),
        static_map=wm,
    )
    seen = Simulation(get_scenario("hallway"), init).observation()
    np.testing.assert_allclose(seen.human_positions, [[2.0, 2.0]])
    assert seen.static_map is wm
    everyone = Simulation(get_scenario("hallway", occlusion=False), init).observation()
    assert everyone.human_positions.shape == (2, 2)


def test_blind_corner_hides_people_in_the_branch_at_the_start():
    sc = get_scenario("blind_corner")
    hidden = 0
    for i in range(5):
        init = sc.generate(i)
        sim = Simulation(sc, init)
        obs = sim.observation()
        in_branch = init.human_positions[:, 1] > 2.0
        hidden += int(in_branch.sum())
        assert obs.human_positions.shape[0] == int((~in_branch).sum())
    assert hidden > 0


def test_wall_collision_is_detected_and_counted():
    sc = get_scenario("doorway")
    log = run_episode(sc, 1, make_policy("straight", sc))  # goal across the wall, no door
    m = episode_metrics(log)
    assert log.outcome == "collision" and log.collision == "wall"
    assert m["wall_collision"] and not m["avoidable_collision"]
    assert m["min_wall_distance"] < 0
    # the robot is still outside the wall when the collision is called (checked before moving)
    wm = sc.generate(1).static_map
    assert not wm.inside(log.robot_states[:-1, :2]).any()


# ------------------------------------------------------------------ metrics


def test_time_to_collision_closed_forms_and_brute_force():
    r = np.array([[5.0, 0.0], [5.0, 0.0], [0.5, 0.0], [5.0, 3.0], [5.0, 1.0], [np.nan, 0.0]])
    v = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, 0.0], [-1.0, 0.0], [-2.0, 0.0], [0.0, 0.0]])
    R = np.full(6, 1.0)
    t = time_to_collision(r, v, R)
    assert t[0] == pytest.approx(4.0)  # head-on: 5 − 1 = 4 m at 1 m/s
    assert t[1] == math.inf  # moving apart
    assert t[2] == 0.0  # already overlapping
    assert t[3] == math.inf  # passes 3 m away
    assert t[4] == pytest.approx((5.0 - 0.0) / 2.0)  # tangent at y = 1: touches at x = 0
    assert t[5] == math.inf  # absent
    rng = np.random.default_rng(2)
    rr = rng.uniform(-4, 4, (80, 2))
    vv = rng.uniform(-2, 2, (80, 2))
    rad = rng.uniform(0.3, 1.0, 80)
    got = time_to_collision(rr, vv, rad)
    ts = np.linspace(0, 20, 10001)
    d = np.linalg.norm(rr[:, None, :] + ts[None, :, None] * vv[:, None, :], axis=-1)
    first = np.where(
        (d <= rad[:, None]).any(axis=1), ts[np.argmax(d <= rad[:, None], axis=1)], np.inf
    )
    finite = np.isfinite(first) & (got < 19.0)
    np.testing.assert_allclose(got[finite], first[finite], atol=2.5e-3)
    assert np.all(np.isinf(got[~np.isfinite(first)]) | (got[~np.isfinite(first)] > 19.9))


def test_path_turning_and_irregularity_on_hand_made_paths():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    assert path_turning(square, 0.0) == pytest.approx(math.pi)  # two left turns of 90°
    assert path_turning(square, math.pi / 2) == pytest.approx(1.5 * math.pi)
    zigzag = np.array([[0, 0], [1, 1], [2, 0], [3, 1], [4, 0]], float)
    assert path_turning(zigzag, 0.0) == pytest.approx(math.pi / 4 + 3 * math.pi / 2)
    # stationary steps are skipped
    assert path_turning(np.array([[0, 0], [0, 0], [1, 0]], float), 0.0) == 0.0


def _log(states, route=None, ttc=None, walls=None):
    from sqpnav.sim.world import EpisodeLog

    states = np.asarray(states, float)
    t = len(states) - 1
    return EpisodeLog(
        outcome="success",
        time=float(t),
        steps=t,
        robot_states=states,
        robot_velocities=np.diff(states[:, :2], axis=0),
        human_positions=np.zeros((t + 1, 0, 2)),
        human_radii=np.zeros(0),
        clearances=np.full(t, np.inf),
        plan_ms=np.ones(t),
        statuses=[None] * t,
        fallbacks=np.zeros(t, dtype=bool),
        goal=states[-1, :2].copy(),
        start=states[0].copy(),
        robot_radius=0.3,
        dt=1.0,
        ttc=np.full(t, np.inf) if ttc is None else np.asarray(ttc, float),
        wall_clearances=np.full(t, np.inf) if walls is None else np.asarray(walls, float),
        route=route,
    )


def test_episode_wall_metrics_against_closed_forms():
    zig = [[0, 0, 0], [1, 1, 0], [2, 0, 0], [3, 1, 0], [4, 0, 0]]
    m = episode_metrics(_log(zig, ttc=[5.0, 2.5, np.inf, 30.0], walls=[0.4, 0.2, 0.3, 0.5]))
    length = 4 * math.sqrt(2)
    assert m["path_irregularity"] == pytest.approx((math.pi / 4 + 3 * math.pi / 2) / length)
    assert m["min_ttc"] == 2.5
    assert m["min_wall_distance"] == pytest.approx(0.2)
    assert not m["wall_collision"]
    # driving exactly the route's corner costs nothing; no one on a collision course: the cap
    corner = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 1, 0], [2, 2, 0]]
    route = np.array([[0, 0], [2, 0], [2, 2]], float)
    m = episode_metrics(_log(corner, route=route))
    assert m["path_irregularity"] == 0.0 and m["min_ttc"] == TTC_CAP
    assert m["min_wall_distance"] == math.inf


# ------------------------------------------------------------------ baselines on maps


def test_route_carrot_is_lookahead_ahead_on_the_route():
    route = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 3.0]])
    carrot = RouteCarrot(lookahead=1.5)

    def obs(x, y):
        return Observation(
            time=0.0,
            step=0,
            dt=0.25,
            robot_state=np.array([x, y, 0.0]),
            robot_velocity=np.zeros(2),
            robot_radius=0.3,
            v_max=1.0,
            w_max=1.0,
            goal=np.array([2.0, 3.0]),
            human_positions=np.zeros((0, 2)),
            human_velocities=np.zeros((0, 2)),
            human_radii=np.zeros(0),
            route=route,
        )

    np.testing.assert_allclose(carrot.goal(obs(0.0, 0.1)), [1.5, 0.0])
    np.testing.assert_allclose(carrot.goal(obs(1.5, -0.2)), [2.0, 1.0])  # 0.5 m round the corner
    np.testing.assert_allclose(carrot.goal(obs(2.1, 2.0)), [2.0, 3.0])  # near the end: the goal


def test_sampling_planner_with_the_map_avoids_a_wall_it_would_hit():
    from sqpnav.baselines.sampling import SamplingConfig, SamplingMPCPlanner
    from sqpnav.prediction import GaussianPrediction
    from sqpnav.sim.walls import WallMap

    wm = WallMap.from_polygons([rectangle(1.0, -1.0, 1.3, 1.0)], 0.05)
    cfg = SamplingConfig(dt=0.25, horizon=10, robot_radius=0.3, v_range=(0.0, 1.0))
    planner = SamplingMPCPlanner(cfg)
    pred = GaussianPrediction.empty(10)
    state, goal = np.zeros(3), np.array([3.0, 0.0])
    blind = planner.plan(state, goal, pred)
    assert np.min(wm.clearance(blind.states[:, :2])) < cfg.robot_radius  # drives into it
    planner.set_static_map(wm.grid)
    seeing = planner.plan(state, goal, pred)
    assert np.min(wm.clearance(seeing.states[:, :2])) >= cfg.robot_radius
    # the map cost is the documented penalty, on a field built independently from the grid
    pos = seeing.states[None, 1:, :2]
    d = wm.sdf.values(pos)
    eps = wm.sdf.error_bound
    want = cfg.w_static * np.sum(
        np.maximum(0.0, 0.3 + cfg.static_margin + eps - d) ** 2 + (d < 0.3 + eps), axis=1
    )
    np.testing.assert_allclose(planner.map_costs(pos), want, rtol=1e-12)
    planner.set_static_map(None)
    assert planner.plan(state, goal, pred).control.tolist() == blind.control.tolist()


def test_bench_crowd_reports_the_wall_metrics_in_json_and_markdown(tmp_path):
    import argparse
    import json

    from sqpnav.cli.sim import register_crowd

    parser = argparse.ArgumentParser()
    register_crowd(parser.add_subparsers())
    out, md = tmp_path / "w.json", tmp_path / "w.md"
    args = parser.parse_args(
        [
            "crowd",
            "--scenario",
            "doorway",
            "--planner",
            "straight",
            "--episodes",
            "3",
            "--workers",
            "1",
            "--no-progress",
            "--json",
            str(out),
            "--markdown",
            str(md),
        ]
    )
    assert args.func(args) == 0
    report = json.loads(out.read_text())
    rows = report["episodes"]
    s = report["summary"][0]
    walls = sum(r["wall_collision"] for r in rows)
    assert s["wall_collision"] == pytest.approx(walls / 3) and walls >= 1
    assert s["min_ttc"] == pytest.approx(np.mean([r["min_ttc"] for r in rows]))
    assert {"path_irregularity", "min_wall_distance", "intrusion_time"} <= set(s)
    text = md.read_text()
    assert "| straight | `doorway` | 5 | 3 |" in text and "wall coll." in text


def test_route_reference_follows_the_route_and_hands_the_map_to_the_planner():
    from sqpnav.sim.adapters import sqp_policy
    from sqpnav.sim.routing import RouteReference

    sc = get_scenario("hallway", humans=0, time_limit=6.0)
    init = sc.generate(0)
    obs = Simulation(sc, init).observation()
    rr = RouteReference(speed=1.0, horizon=10, dt=0.25, lookahead=1.0)
    ref, carrot = rr.reference(obs)
    # the hallway's route is the straight segment (-7, 0) -> (7, 0): closed form
    want = np.column_stack([-7.0 + 0.25 * np.arange(1, 11), np.zeros(10)])
    np.testing.assert_allclose(ref, want, atol=1e-9)
    np.testing.assert_allclose(carrot, [-7.0 + 2.5 + 1.0, 0.0], atol=1e-9)
    # without a route: no reference, the goal
    bare = Simulation(get_scenario("circle_crossing"), get_scenario("circle_crossing").generate(0))
    ref0, goal0 = rr.reference(bare.observation())
    assert ref0 is None
    np.testing.assert_allclose(goal0, bare.init.robot_goal)
    policy = sqp_policy(sc.dt, sc.robot_radius, sc.v_max, sc.w_max)
    log = run_episode(sc, 0, policy)
    assert policy.planner.static_map is not None  # the map reached the planner
    assert log.outcome == "timeout" and log.robot_states[-1, 0] > -2.0  # drove along the route
    assert np.all(log.wall_clearances > 0.0)


def test_route_reference_takes_a_wide_route_where_the_map_allows_one():
    from sqpnav.sim.adapters import WALL_PASSING_ROOM, sqp_policy
    from sqpnav.sim.routing import RouteReference

    def walls_within(route: np.ndarray, grid) -> float:
        """Least distance [m] from the route (every cm) to an occupied cell's centre."""
        dense = np.concatenate(
            [
                np.linspace(a, b, max(int(np.hypot(*(b - a)) / 0.01), 2))
                for a, b in itertools.pairwise(route)
            ]
        )
        occ = grid.cell_centers()[grid.occupied_mask()]
        near = occ[np.linalg.norm(occ - dense.mean(axis=0), axis=1) < 20.0]
        return float(np.min(np.linalg.norm(dense[:, None] - near[None], axis=2)))

    sc = get_scenario("blind_corner", humans=0)
    obs = Simulation(sc, sc.generate(0)).observation()
    wide = RouteReference(speed=1.0, horizon=10, dt=0.25, wide_clearance=0.7)
    wide.reference(obs)
    grid = obs.static_map.grid
    own = wide.follower.route
    # the route round the corner keeps 0.7 m from every wall cell (less half a cell's
    # diagonal: cell centres), the observation's comes to its radius + 0.1 m
    assert walls_within(own, grid) >= 0.7 - 0.05
    assert walls_within(np.asarray(obs.route), grid) < 0.6
    np.testing.assert_allclose(own[0], obs.robot_state[:2])
    np.testing.assert_allclose(own[-1], obs.goal)
    # a door narrower than twice that: the observation's route, as it is
    door = get_scenario("doorway", humans=0)
    dobs = Simulation(door, door.generate(0)).observation()
    narrow = RouteReference(speed=1.0, horizon=10, dt=0.25, wide_clearance=0.7)
    narrow.reference(dobs)
    np.testing.assert_array_equal(narrow.follower.route, dobs.route)
    # the SQP policy's default, and its checks
    pol = sqp_policy(sc.dt, sc.robot_radius, sc.v_max, sc.w_max)
    assert pol.route_reference.wide_clearance == pytest.approx(sc.robot_radius + WALL_PASSING_ROOM)
    assert (
        sqp_policy(sc.dt, 0.3, 1.0, 1.8, wide_clearance=None).route_reference.wide_clearance is None
    )
    with pytest.raises(ConfigError, match="wide_clearance"):
        sqp_policy(sc.dt, 0.3, 1.0, 1.8, wide_clearance=-1.0)
