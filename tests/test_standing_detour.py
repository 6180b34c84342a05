"""People who stand still between the robot and its goal: the route round them.

:class:`sqpnav.sim.standing.StandingDetour` turns standing people into static discs
and hands the planner a reference along the shortest route round them; closed loop,
a robot facing a row of standing people waits in front of it for ever without the
route and gets round the row's end with it.
"""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav.errors import ConfigError
from sqpnav.maps import PathReference
from sqpnav.models import make_model
from sqpnav.sim.adapters import sqp_policy
from sqpnav.sim.policy import Observation
from sqpnav.sim.standing import StandingDetour, blocking_people, disc_field

DT, N = 0.25, 10
ROW = np.array([[x, 0.0] for x in np.arange(-1.8, 1.81, 0.6)])  # 7 people, shoulder to shoulder


def observation(robot, goal, people, velocities=None, step=0):
    people = np.asarray(people, dtype=float).reshape(-1, 2)
    vel = np.zeros_like(people) if velocities is None else np.asarray(velocities, dtype=float)
    return Observation(
        time=step * DT,
        step=step,
        dt=DT,
        robot_state=np.asarray(robot, dtype=float),
        robot_velocity=np.zeros(2),
        robot_radius=0.3,
        v_max=1.0,
        w_max=1.0,
        goal=np.asarray(goal, dtype=float),
        human_positions=people,
        human_velocities=vel,
        human_radii=np.full(len(people), 0.3),
    )


def test_disc_field_is_the_distance_to_the_nearest_disc_at_the_cell_centres():
    rng = np.random.default_rng(3)
    centres = rng.uniform(-2.0, 2.0, (5, 2))
    radii = rng.uniform(0.2, 0.4, 5)
    field = disc_field(centres, radii, np.array([-3.0, -2.5]), np.array([3.0, 2.0]), 0.1)
    h, w = field.values_grid.shape
    assert (h, w) == (45, 60)
    i, j = rng.integers(0, h, 50), rng.integers(0, w, 50)
    p = np.stack([-3.0 + (j + 0.5) * 0.1, -2.5 + (i + 0.5) * 0.1], axis=-1)
    want = (np.linalg.norm(p[:, None] - centres[None], axis=-1) - radii).min(axis=1)
    np.testing.assert_allclose(field.values_grid[i, j], want, atol=1e-12)
    # the field's own evaluation at a cell centre reads the same cell (rows along y)
    np.testing.assert_allclose(field.values(p), want, atol=1e-9)
    assert float(field.values(centres[0])) < 0.0  # inside a disc: negative


def test_blocking_people_is_the_point_to_segment_distance():
    rng = np.random.default_rng(5)
    start, goal = np.array([0.0, -3.0]), np.array([1.0, 3.0])
    centres = rng.uniform(-3.0, 3.0, (200, 2))
    clearance = np.full(200, 0.8)
    s = np.linspace(0.0, 1.0, 4001)[:, None]
    pts = start + s * (goal - start)
    dist = np.linalg.norm(centres[:, None] - pts[None], axis=-1).min(axis=1)
    got = blocking_people(start, goal, centres, clearance)
    sure = np.abs(dist - 0.8) > 5e-3  # away from the sampling resolution
    np.testing.assert_array_equal(got[sure], dist[sure] < 0.8)
    # a zero-length segment is a point
    np.testing.assert_array_equal(
        blocking_people(start, start, centres, clearance),
        np.linalg.norm(centres - start, axis=1) < 0.8,
    )


def test_nobody_standing_in_the_way_leaves_the_goal():
    det = StandingDetour(1.0, N, DT, standing_time=0.0)
    goal = np.array([0.3, 2.5])
    walking = np.tile([1.0, 0.0], (len(ROW), 1))  # the same row, walking at 1 m/s
    for obs in (
        observation([0.3, -2.5, 0.0], goal, ROW, walking),  # they walk: the prediction's job
        observation([4.0, -2.5, 0.0], [4.0, 2.5], ROW),  # they stand, off the straight line
        observation([0.3, -2.5, 0.0], goal, np.zeros((0, 2))),  # nobody
    ):
        ref, g = det.reference(obs)
        assert ref is None and det.route is None
        np.testing.assert_array_equal(g, obs.goal)


def test_goal_inside_a_standing_group_leaves_the_goal():
    det = StandingDetour(1.0, N, DT, standing_time=0.0)
    ref, g = det.reference(observation([0.3, -2.5, 0.0], [0.0, 0.1], ROW))
    assert ref is None
    np.testing.assert_array_equal(g, [0.0, 0.1])


@pytest.mark.parametrize("robot_x", [0.3, -0.9])
def test_the_route_goes_round_the_row_keeping_the_clearance(robot_x):
    det = StandingDetour(1.0, N, DT, standing_time=0.0, margin=0.25, resolution=0.1)
    robot, goal = np.array([robot_x, -2.5, np.pi / 2]), np.array([robot_x, 2.5])
    ref, carrot = det.reference(observation(robot, goal, ROW))
    assert ref is not None and det.route is not None
    route = det.route
    np.testing.assert_allclose(route[0], robot[:2])
    np.testing.assert_allclose(route[-1], goal)
    # every point of it keeps robot radius + person radius + margin from each person,
    # up to the grid's error bound: it goes round an end of the row (no gap in it)
    path = PathReference(route)
    pts = path.point_at(np.linspace(0.0, path.length, 2000))
    clear = (np.linalg.norm(pts[:, None] - ROW[None], axis=-1) - 0.3).min()
    assert clear >= 0.3 + 0.25 - 0.1 * np.sqrt(2.0)
    # the reference: stage k at arc length k·speed·dt along the route, the carrot beyond
    np.testing.assert_allclose(ref, path.point_at(np.arange(1, N + 1) * 1.0 * DT), atol=1e-12)
    np.testing.assert_allclose(carrot, path.point_at(N * DT + 1.0), atol=1e-12)


def test_people_count_as_standing_after_standing_time_at_rest():
    det = StandingDetour(1.0, N, DT, standing_time=1.0)
    robot, goal = [0.3, -2.5, np.pi / 2], [0.3, 2.5]
    walking = np.tile([0.0, 0.5], (len(ROW), 1))
    # at rest from step 0 (an episode's start, a new track): not yet standing
    for k in range(4):
        assert det.reference(observation(robot, goal, ROW, step=k))[0] is None
    assert det.reference(observation(robot, goal, ROW, step=4))[0] is not None  # 1 s at rest
    # a person who walks again starts over; the others keep their time
    vel = np.zeros_like(ROW)
    vel[3] = [0.0, 0.5]
    det.reference(observation(robot, goal, ROW, vel, step=5))
    assert not det.standing(observation(robot, goal, ROW, step=6))[3]
    assert det.standing(observation(robot, goal, ROW, step=7))[[0, 1, 2, 4, 5, 6]].all()
    assert det.standing(observation(robot, goal, ROW, step=10))[3]
    det.reset()
    assert not det.standing(observation(robot, goal, ROW, walking, step=11)).any()
    assert not det.standing(observation(robot, goal, ROW, step=12)).any()


@pytest.mark.parametrize("speed", [0.05, 0.15, 0.2, 0.3, 0.6])
def test_a_person_who_stays_in_place_is_standing_whatever_the_tracked_speed(speed):
    """Creeping at ``speed`` [m/s] along x, tracked at that speed (above 0.1 m/s but for
    0.05): standing once seen for ``stay_time`` iff every position of the window is within
    ``stay_radius`` of the one now, i.e. ``speed·stay_time ≤ stay_radius`` (closed form)."""
    radius, window = 0.5, 2.0
    det = StandingDetour(1.0, N, DT, standing_time=1.0, stay_radius=radius, stay_time=window)
    robot, goal = [0.0, -2.5, np.pi / 2], [0.0, 2.5]
    vel = np.array([[speed, 0.0]])
    got = []
    for k in range(20):
        person = np.array([[-1.0 + speed * k * DT, 0.0]])
        got.append(bool(det.standing(observation(robot, goal, person, vel, step=k))[0]))
    covered = round(window / DT)  # the first step whose window reaches back to step 0
    by_speed = speed < det.standing_speed  # the speed rule, from standing_time on
    first = round(det.standing_time / DT) if by_speed else covered
    assert not any(got[:first])  # seen for less than stay_time: not by this test
    stays = speed * window <= radius + 1e-12
    assert all(got[first:]) == (stays or by_speed)
    assert any(got[first:]) == (stays or by_speed)
    # without the position test, only the speed rule
    off = StandingDetour(1.0, N, DT, standing_time=1.0, stay_radius=None)
    flags = [
        bool(off.standing(observation(robot, goal, [[-1.0 + speed * k * DT, 0.0]], vel, step=k))[0])
        for k in range(20)
    ]
    assert any(flags) == by_speed


def test_a_person_pacing_back_and_forth_in_place_is_standing_and_forgotten_when_unseen():
    det = StandingDetour(1.0, N, DT, stay_radius=0.4, stay_time=2.0)
    robot, goal = [0.3, -2.5, np.pi / 2], [0.3, 2.5]
    rng = np.random.default_rng(5)
    row_vel = np.tile([0.3, 0.0], (len(ROW), 1))  # tracked at 0.3 m/s, above standing_speed
    for k in range(12):
        jitter = 0.15 * np.sin(k * 1.3 + np.arange(len(ROW)))[:, None] * [1.0, 0.0]
        people = ROW + jitter + rng.normal(0.0, 0.01, ROW.shape)
        flags = det.standing(observation(robot, goal, people, row_vel * np.sign(jitter), step=k))
    assert flags.all()
    assert det.reference(observation(robot, goal, ROW, row_vel, step=12))[0] is not None
    # the people leave sight and come back: seen for less than stay_time again
    det.standing(observation(robot, goal, np.zeros((0, 2)), np.zeros((0, 2)), step=13))
    assert not det.standing(observation(robot, goal, ROW, row_vel, step=14)).any()
    det.reset()
    assert not det.standing(observation(robot, goal, ROW, row_vel, step=15)).any()


def test_bad_settings_name_the_field():
    with pytest.raises(ConfigError, match="speed"):
        StandingDetour(0.0, N, DT)
    with pytest.raises(ConfigError, match="horizon"):
        StandingDetour(1.0, 0, DT)
    with pytest.raises(ConfigError, match="margin"):
        StandingDetour(1.0, N, DT, margin=-0.1)
    with pytest.raises(ConfigError, match="stay_radius"):
        StandingDetour(1.0, N, DT, stay_radius=0.0)
    with pytest.raises(ConfigError, match="stay_time"):
        StandingDetour(1.0, N, DT, stay_time=-1.0)
    with pytest.raises(ConfigError, match="standing_detour"):
        sqp_policy(DT, 0.3, 1.0, 1.0, standing_detour="yes")


def pacing_row(k: int) -> tuple[np.ndarray, np.ndarray]:
    """The row shuffling ±0.12 m along itself at step ``k``: positions, velocities (7, 2).

    Tracked speeds up to 0.43 m/s, above ``standing_speed`` most of the time; each
    person's positions stay within 0.24 m of each other."""
    phase = 0.9 * k + np.arange(len(ROW))
    shift = 0.12 * np.sin(phase)
    speed = 0.12 * 0.9 / DT * np.cos(phase)
    return ROW + shift[:, None] * [1.0, 0.0], speed[:, None] * [1.0, 0.0]


def closed_loop(detour, steps: int = 60, people=lambda k: (ROW, None)):
    """The SQP crowd policy in front of the row ``people(k)``; its positions (K, 3)."""
    policy = sqp_policy(DT, 0.3, 1.0, 1.0, standing_detour=detour, time_budget_ms=None)
    policy.reset()
    model = make_model("crowdnav_unicycle")
    x, goal = np.array([0.3, -2.5, np.pi / 2]), np.array([0.3, 2.5])
    xs = [x]
    for k in range(steps):
        d = policy.act(observation(x, goal, *people(k), step=k))
        x = model.rollout(x, np.array([[d.command.v, d.command.w]]), DT)[1]
        xs.append(x)
        if np.hypot(*(goal - x[:2])) < 0.3:
            break
    return np.array(xs), goal


def test_closed_loop_the_robot_goes_round_a_row_of_standing_people():
    xs_on, goal = closed_loop(True)
    xs_off, _ = closed_loop(False, steps=24)
    gap = lambda xs: (np.linalg.norm(xs[:, None, :2] - ROW[None], axis=-1) - 0.6).min()  # noqa: E731
    # without the route: 6 s in front of the row, never past it
    assert xs_off[:, 1].max() < -0.5
    assert np.hypot(*(goal - xs_off[-1, :2])) > 2.5
    # with it: at the goal within 15 s, never touching anybody
    assert np.hypot(*(goal - xs_on[-1, :2])) < 0.3
    assert len(xs_on) - 1 < 60
    assert gap(xs_on) > 0.0
    assert gap(xs_off) > 0.0


def test_closed_loop_the_robot_goes_round_a_row_of_people_shuffling_in_place():
    speed_only = StandingDetour(1.0, N, DT, stay_radius=None)
    xs_off, goal = closed_loop(speed_only, steps=24, people=pacing_row)
    xs_on, _ = closed_loop(True, people=pacing_row)
    rows = np.array([pacing_row(k)[0] for k in range(len(xs_on))])
    gap = (np.linalg.norm(xs_on[:, None, :2] - rows[:, :, :], axis=-1) - 0.6).min()
    # by the tracked speed alone nobody stands: 6 s in front of the row
    assert xs_off[:, 1].max() < -0.5
    # by their positions they do: round the row's end to the goal, touching nobody
    assert np.hypot(*(goal - xs_on[-1, :2])) < 0.3
    assert len(xs_on) - 1 < 60
    assert gap > 0.0


def test_the_policy_options_take_true_false_none_or_an_instance():
    args = {"dt": 0.25, "robot_radius": 0.3, "v_max": 1.0, "w_max": 1.5}
    own = StandingDetour(1.0, 10, 0.25)
    for value, want in ((True, StandingDetour), (False, None), (None, None), (own, own)):
        got = sqp_policy(**args, standing_detour=value).detour
        assert got is want if want is None or want is own else isinstance(got, want)
    with pytest.raises(
        ConfigError, match="standing_detour must be True, False, None or a StandingDetour, got 'x'"
    ):
        sqp_policy(**args, standing_detour="x")
    with pytest.raises(
        ConfigError, match="tentative_people must be True, False, None or a TentativePeople, got 3"
    ):
        sqp_policy(**args, tentative_people=3)
