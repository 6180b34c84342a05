"""RouteFollower: the planner's per-stage reference along a route, replanned when blocked."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sqpnav import Planner, PlannerConfig
from sqpnav.errors import ConfigError, InputError
from sqpnav.maps import ObstacleCells, OccupancyGrid, RouteFollower, SignedDistanceField
from sqpnav.models import Unicycle

R = 0.25


def _wall(doors: list[tuple[float, float]]) -> OccupancyGrid:
    """A 0.2 m wall along y = 0 across x ∈ [−6, 6] with doors [x_lo, x_hi] [m]."""
    edges = [-6.0] + [v for d in sorted(doors) for v in d] + [6.0]
    polys = [
        [(a, -0.1), (b, -0.1), (b, 0.1), (a, 0.1)]
        for a, b in zip(edges[::2], edges[1::2], strict=True)
        if b > a
    ]
    return OccupancyGrid.from_polygons(polys, 0.05, (-6.0, -6.0, 6.0, 6.0))


def test_reference_runs_along_the_route_at_the_given_speed():
    sdf = SignedDistanceField.from_grid(_wall([(2.0, 3.4)]))
    f = RouteFollower(sdf, (0.0, 4.0), clearance=0.35, speed=0.8, horizon=10, lookahead=0.5)
    ref, carrot = f.reference((0.0, -4.0), 0.1)
    route = f.route
    # the route keeps its clearance and passes the door
    assert sdf.values(route).min() >= 0.35 - 1e-9
    dense = np.concatenate([np.linspace(a, b, 50) for a, b in itertools.pairwise(route)])
    crossing = dense[np.argmin(np.abs(dense[:, 1]))]
    assert 2.0 + 0.35 <= crossing[0] <= 3.4 - 0.35
    # stages are speed·dt apart along the route; the carrot lookahead beyond the last
    path = f.path
    assert path is not None
    s = np.array([path.project(p) for p in ref])
    path.progress = 0.0
    np.testing.assert_allclose(np.diff(np.concatenate([[0.0], s])), 0.08, atol=1e-9)
    np.testing.assert_allclose(carrot, path.point_at(10 * 0.08 + 0.5), atol=1e-12)


def test_the_planner_follows_the_route_through_a_door_off_the_straight_line():
    grid = _wall([(2.0, 3.4)])
    sdf = SignedDistanceField.from_grid(grid)
    cells = ObstacleCells(sdf)
    cfg = PlannerConfig(max_iterations=1, robot_radius=R)
    model = Unicycle()
    goal = np.array([0.0, 4.0])
    reached = {}
    for use_route in (True, False):
        planner = Planner(cfg, static_map=cells)
        follower = RouteFollower(sdf, goal, clearance=R + 0.1, speed=1.0, horizon=cfg.horizon)
        x = np.array([0.0, -4.0, np.pi / 2])
        reached[use_route] = None
        for step in range(200):
            if use_route:
                ref, carrot = follower.reference(x[:2], cfg.dt)
                r = planner.plan(x, carrot, reference=ref)
            else:
                r = planner.plan(x, goal)
            x = model.step(x, r.control, cfg.dt)
            assert cells.clearance(x[:2]) >= R  # never in a wall
            if np.hypot(*(x[:2] - goal)) < 0.3:
                reached[use_route] = step
                break
    # straight at the goal, the robot stays stuck at the wall; along the route it gets there
    assert reached[False] is None
    assert reached[True] is not None and reached[True] < 150


def test_a_blocked_robot_gets_a_route_through_the_other_door():
    sdf = SignedDistanceField.from_grid(_wall([(-1.0, 0.4), (3.0, 4.4)]))
    f = RouteFollower(sdf, (0.0, 3.0), clearance=0.35, blocked_time=2.0, progress_epsilon=0.2)
    stuck = np.array([-0.3, -0.8])  # in front of the near door, not moving
    ref, _ = f.reference(stuck, 0.1)
    first = f.route
    assert np.abs(first[:, 0]).max() < 1.5  # through the near door
    for _ in range(19):
        f.reference(stuck, 0.1)
    assert f.replans == 0  # 2 s are not over yet
    f.reference(stuck, 0.1)
    assert f.replans == 1
    assert np.hypot(*(f.blocked_at[0] - np.array([-0.3, 0.0]))) < 0.8
    dense = np.concatenate([np.linspace(a, b, 50) for a, b in itertools.pairwise(f.route)])
    crossing = dense[np.argmin(np.abs(dense[:, 1]))]
    assert 3.0 < crossing[0] < 4.4  # now through the far door
    # progress resumes: no further replanning while the robot moves along the new route
    p = stuck.copy()
    for _ in range(40):
        ref, _ = f.reference(p, 0.1)
        p = ref[0]
    assert f.replans == 1
    f.reset()
    np.testing.assert_array_equal(f.route, np.zeros((0, 2)))
    f.reference(stuck, 0.1)
    np.testing.assert_allclose(f.route, first)


def test_a_blocked_robot_keeps_its_way_when_the_other_one_is_far_longer():
    # the other door is 5.75 m away: going round is 8 m longer than the way through the near one
    sdf = SignedDistanceField.from_grid(_wall([(-1.0, 0.4), (5.0, 5.9)]))
    stuck = np.array([-0.3, -0.8])
    for detour, through_far_door in ((6.0, False), (10.0, True)):
        f = RouteFollower(sdf, (0.0, 3.0), clearance=0.35, blocked_time=2.0, max_detour=detour)
        for _ in range(21):
            f.reference(stuck, 0.1)
        assert f.replans == 1
        route = f.route
        length = np.linalg.norm(np.diff(route, axis=0), axis=1).sum()
        direct = np.hypot(0.3, 0.8) + 3.0
        if through_far_door:
            assert 6.0 < length - direct < 10.0 and f.blocked_at
        else:  # a fresh route from the robot through the same door, nothing marked
            assert length < 1.2 * direct and not f.blocked_at
            dense = np.concatenate([np.linspace(a, b, 50) for a, b in itertools.pairwise(route)])
            assert -1.0 < dense[np.argmin(np.abs(dense[:, 1])), 0] < 0.4
    with pytest.raises(ConfigError, match="max_detour"):
        RouteFollower(sdf, (0.0, 3.0), clearance=0.35, max_detour=-1.0)


def test_a_robot_pressed_against_a_wall_still_gets_a_new_route():
    # yielding, the robot stopped 0.05 m from the wall, inside the route's clearance
    sdf = SignedDistanceField.from_grid(_wall([(-0.6, 0.6)]))
    f = RouteFollower(sdf, (0.0, 3.0), clearance=0.4, blocked_time=1.0)
    stuck = np.array([1.5, -0.1 - R - 0.05])
    assert float(sdf.values(stuck)) < 0.4
    for _ in range(11):
        ref, _ = f.reference(stuck, 0.1)
    assert f.replans == 1
    route = f.route
    np.testing.assert_allclose(route[0], stuck)
    # the new route leads from the robot to the door (not the first one from elsewhere)
    dense = np.concatenate([np.linspace(a, b, 50) for a, b in itertools.pairwise(route)])
    assert -0.6 < dense[np.argmin(np.abs(dense[:, 1])), 0] < 0.6
    assert np.linalg.norm(ref[0] - stuck) < 0.5


def test_a_given_route_is_followed_as_it_is_and_inputs_are_checked():
    sdf = SignedDistanceField.from_grid(_wall([(2.0, 3.4)]))
    route = np.array([[0.0, -4.0], [2.7, -1.0], [2.7, 1.0], [0.0, 4.0]])
    f = RouteFollower(sdf, (0.0, 4.0), clearance=0.35, route=route)
    f.reference((0.0, -4.0), 0.1)
    np.testing.assert_array_equal(f.route, route)
    with pytest.raises(ConfigError, match="clearance"):
        RouteFollower(sdf, (0.0, 4.0), clearance=0.0)
    with pytest.raises(InputError, match="horizon"):
        RouteFollower(sdf, (0.0, 4.0), clearance=0.3, horizon=0)
    with pytest.raises(InputError, match="field must be"):
        RouteFollower(np.zeros((3, 3)), (0.0, 4.0), clearance=0.3)  # type: ignore[arg-type]


def test_heading_reference_aims_at_the_first_reference_stage_a_lookahead_away():
    from sqpnav.sqp import HEADING_LOOKAHEAD, heading_reference

    x0 = np.array([1.5, -0.45, np.pi / 2])  # beside a door at x in [-0.6, 0.6], facing the wall
    goal = np.array([-1.0, 3.0])  # the carrot behind the wall
    ref = np.stack([np.linspace(1.3, -0.1, 10), np.full(10, -0.45)], axis=1)
    ref[6:, 1] = np.linspace(-0.2, 1.0, 4)
    far = np.hypot(*(ref - x0[:2]).T) >= HEADING_LOOKAHEAD
    target = ref[int(np.argmax(far))]
    expected = np.arctan2(*(target - x0[:2])[::-1])
    assert heading_reference(x0, goal, 2, ref) == pytest.approx(expected)
    assert heading_reference(x0, goal, 2) == pytest.approx(np.arctan2(3.45, -2.5))
    # the planner's own reference (the goal at every stage) aims at the goal, as before
    assert heading_reference(x0, goal, 2, np.tile(goal, (10, 1))) == heading_reference(x0, goal, 2)
    # all stages within the lookahead: the goal
    near = np.tile(x0[:2] + 0.1, (10, 1))
    assert heading_reference(x0, goal, 2, near) == heading_reference(x0, goal, 2)
    # unwrapped next to the current heading
    x1 = np.array([0.0, 0.0, 3.0 * np.pi])
    assert abs(heading_reference(x1, np.array([-5.0, -0.1]), 2) - 3.0 * np.pi) < np.pi


def test_a_robot_stopped_facing_the_wall_beside_the_door_turns_and_goes_through():
    # yielding beside the door left the robot at rest, 0.05 m from the wall, facing it: at
    # v = 0 turning has no first-order effect, the restart along the route turns it round
    grid = _wall([(-0.6, 0.6)])
    sdf = SignedDistanceField.from_grid(grid)
    cells = ObstacleCells(sdf)
    cfg = PlannerConfig(robot_radius=R, dt=0.25, horizon=10, time_budget_ms=None)
    model = Unicycle()
    goal = np.array([-1.0, 3.0])
    planner = Planner(cfg, static_map=cells)
    follower = RouteFollower(sdf, goal, clearance=R + 0.1, speed=1.0, horizon=cfg.horizon)
    x = np.array([1.5, -0.1 - R - 0.05, np.pi / 2])
    reached = None
    for step in range(80):
        ref, carrot = follower.reference(x[:2], cfg.dt)
        r = planner.plan(x, carrot, reference=ref)
        x = model.step(x, r.control, cfg.dt)
        assert cells.clearance(x[:2]) >= R - 1e-9  # never in the wall
        if np.hypot(*(x[:2] - goal)) < 0.3:
            reached = step
            break
    assert reached is not None and reached * cfg.dt < 12.0


def test_stages_hidden_behind_a_wall_are_held_at_the_last_one_in_sight():
    # the robot below the wall beside the door; the route goes right, up through the door
    # and back left above the wall: the stages above the wall are out of its sight
    sdf = SignedDistanceField.from_grid(_wall([(0.6, 1.6)]))
    p = np.array([-0.2, -0.45])
    route = np.array([p, [1.1, -0.45], [1.1, 0.45], [-1.5, 0.45]])
    seen_all = RouteFollower(sdf, (-1.5, 0.45), clearance=0.35, route=route, horizon=10)
    held = RouteFollower(
        sdf, (-1.5, 0.45), clearance=0.35, route=route, horizon=10, sight_clearance=R
    )
    ref0, carrot0 = seen_all.reference(p, 0.25)
    ref, carrot = held.reference(p, 0.25)

    def in_sight(q: np.ndarray) -> bool:
        s = np.linspace(0.0, 1.0, 400)[:, None]
        return bool(sdf.values(p + s * (q - p)).min() >= R)

    sight = [in_sight(q) for q in ref0]
    k = sight.index(False)  # the first stage hidden behind the wall
    assert k >= 1 and not in_sight(carrot0)
    np.testing.assert_allclose(ref[:k], ref0[:k])  # the stages in sight are kept
    np.testing.assert_allclose(ref[k:], np.broadcast_to(ref0[k - 1], ref[k:].shape))
    np.testing.assert_allclose(carrot, ref0[k - 1])
    # with everything in sight nothing changes
    p2 = np.array([1.1, -0.7])
    straight = np.array([p2, [1.1, 0.45], [-1.5, 0.45]])
    f2 = RouteFollower(sdf, (-1.5, 0.45), clearance=0.35, route=straight, sight_clearance=R)
    f3 = RouteFollower(sdf, (-1.5, 0.45), clearance=0.35, route=straight)
    r2, _ = f2.reference(p2, 0.05)
    r3, _ = f3.reference(p2, 0.05)
    p = p2
    assert all(in_sight(q) for q in r3[:5])
    np.testing.assert_allclose(r2[:5], r3[:5])


def _corner_map() -> OccupancyGrid:
    """Open floor with a block whose corner (−0.5, 0.5) hides the way up x = 0 from y = 0."""
    return OccupancyGrid.from_polygons(
        [[(-3.0, 0.5), (-0.5, 0.5), (-0.5, 3.0), (-3.0, 3.0)]], 0.05, (-5.0, -2.0, 3.0, 5.0)
    )


@pytest.mark.parametrize("x0", [-2.0, -1.5, -1.2, -0.8])
def test_sight_time_limits_the_reference_speed_by_the_free_distance_in_sight(x0):
    grid = _corner_map()
    sdf = SignedDistanceField.from_grid(grid)
    route = np.array([[x0, 0.0], [0.0, 0.0], [0.0, 4.5]])
    speed, dt, n, T = 1.0, 0.25, 10, 4.0
    f = RouteFollower(
        sdf, (0.0, 4.5), 0.3, route=route, speed=speed, horizon=n, lookahead=1.0, sight_time=T
    )
    p = np.array([x0, 0.0])
    ref, _ = f.reference(p, dt)
    # brute force on the exact block (x in [-3, -0.5], y in [0.5, 3]), grown and shrunk
    # by a cell for the rasterization: the first route point (every cm of arc) whose
    # segment from the robot enters it
    s0 = f.path.project(p)
    reach = speed * dt * n + 1.0

    def first_hidden(grow: float) -> float:
        for s in s0 + np.arange(0.01, reach, 0.01):
            seg = p + np.linspace(0.0, 1.0, 400)[:, None] * (f.path.point_at(s) - p)
            x, y = seg[:, 0], seg[:, 1]
            if np.any((x >= -3 - grow) & (x <= -0.5 + grow) & (y >= 0.5 - grow) & (y <= 3 + grow)):
                return float(s - s0)
        return reach

    d_lo, d_hi = first_hidden(0.05), first_hidden(-0.05)

    def limit(d: float) -> float:
        return min(speed, max(f.sight_speed, d / T))

    assert d_hi < reach and limit(d_hi) < speed  # the corner hides the way up within reach
    # (before the corner the route is straight: stage 1 is v·dt from the robot; d is
    # sampled every two cells)
    got = float(np.linalg.norm(ref[0] - p)) / dt
    assert limit(d_lo) - 0.1 / T - 1e-9 <= got <= limit(d_hi) + 1e-9
    np.testing.assert_allclose(ref, f.path.point_at(s0 + got * dt * np.arange(1, n + 1)), atol=1e-9)
    # without the limit, the full speed
    plain = RouteFollower(sdf, (0.0, 4.5), 0.3, route=route, speed=speed, horizon=n)
    ref_plain, _ = plain.reference(p, dt)
    assert float(np.linalg.norm(ref_plain[0] - p)) / dt == pytest.approx(speed)


def test_sight_time_keeps_the_speed_in_the_open_and_checks_its_inputs():
    sdf = SignedDistanceField.from_grid(_corner_map())
    route = np.array([[-4.5, -1.5], [2.5, -1.5]])  # along the open floor below the block
    f = RouteFollower(sdf, (2.5, -1.5), 0.3, route=route, speed=0.8, horizon=8, sight_time=1.0)
    ref, _ = f.reference((-4.0, -1.5), 0.25)
    np.testing.assert_allclose(np.diff(ref[:, 0]), 0.8 * 0.25, atol=1e-9)
    for bad in ({"sight_time": 0.0}, {"sight_speed": -0.1}):
        with pytest.raises((ConfigError, InputError), match=next(iter(bad))):
            RouteFollower(sdf, (2.5, -1.5), 0.3, route=route, **bad)
