"""GiveWay: narrow sections of a route (shortest free chords) and waiting beside a door."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from sqpnav.errors import ConfigError, InputError
from sqpnav.maps import (
    GiveWay,
    OccupancyGrid,
    PathReference,
    RouteFollower,
    SignedDistanceField,
    free_widths,
    narrow_sections,
)

RES = 0.05


def _door_map(door: tuple[float, float], wall_tilt: float = 0.0) -> SignedDistanceField:
    """A 0.2 m wall through the origin, tilted by ``wall_tilt`` [rad], with a door [lo, hi]."""
    c, s = np.cos(wall_tilt), np.sin(wall_tilt)
    rot = np.array([[c, -s], [s, c]])
    polys = []
    for a, b in ((-6.0, door[0]), (door[1], 6.0)):
        rect = np.array([(a, -0.1), (b, -0.1), (b, 0.1), (a, 0.1)])
        polys.append(rect @ rot.T)
    grid = OccupancyGrid.from_polygons(polys, RES, (-6.0, -6.0, 6.0, 6.0))
    return SignedDistanceField.from_grid(grid)


def _corridor_map(width: float) -> SignedDistanceField:
    """A corridor of ``width`` [m] along x (walls 0.2 m thick)."""
    h = width / 2
    polys = [
        [(-6.0, h), (6.0, h), (6.0, h + 0.2), (-6.0, h + 0.2)],
        [(-6.0, -h - 0.2), (6.0, -h - 0.2), (6.0, -h), (-6.0, -h)],
    ]
    return SignedDistanceField.from_grid(OccupancyGrid.from_polygons(polys, RES, (-6, -3, 6, 3)))


@pytest.mark.parametrize("width", [1.0, 1.6, 2.4])
def test_free_width_in_a_corridor_is_its_width(width):
    field = _corridor_map(width)
    path = PathReference(np.array([[-4.0, 0.3], [4.0, -0.2]]))  # slanted across the corridor
    s, pts, chords, widths = free_widths(path, field, sample=0.25)
    # exact shortest chord of a point between two parallel walls: the perpendicular one;
    # marched in steps of the resolution and measured to the rasterized walls
    assert np.all(np.abs(widths - width) <= 3 * RES)
    np.testing.assert_allclose(np.abs(chords[:, 1]), 1.0, atol=0.05)  # across the corridor
    assert s[0] == 0.0 and s[-1] == pytest.approx(path.length)
    np.testing.assert_allclose(pts, path.point_at(s))


@pytest.mark.parametrize("tilt", [0.0, 0.5])
def test_a_door_crossed_at_a_slant_is_one_narrow_section_of_its_width(tilt):
    field = _door_map((-0.6, 0.6), wall_tilt=tilt)
    # a route crossing the door at 55 degrees to the wall's normal
    through = np.array([np.cos(tilt + 1.0), np.sin(tilt + 1.0)])
    path = PathReference(np.array([-3.0 * through, 3.0 * through]))
    secs = narrow_sections(path, field, narrow_width=1.5)
    assert len(secs) == 1
    sec = secs[0]
    assert sec.half_width == pytest.approx(0.6, abs=2 * RES)
    assert np.linalg.norm(sec.centre) <= 0.15  # in the door
    normal = np.array([-np.sin(tilt), np.cos(tilt)])  # the wall's normal, the route's way
    assert sec.axis @ normal == pytest.approx(1.0, abs=0.03)
    assert sec.start <= path.length / 2 <= sec.end + 0.1
    # a wide corridor has none, and a threshold below the door's width finds none
    assert narrow_sections(path, field, narrow_width=1.0) == []
    wide = PathReference(np.array([[-4.0, 0.0], [4.0, 0.0]]))
    assert narrow_sections(wide, _corridor_map(2.4), narrow_width=1.5) == []


def _rule(**kw):
    return GiveWay(robot_radius=0.3, person_radius=0.3, **kw)


def _door_setup():
    field = _door_map((-0.6, 0.6))
    path = PathReference(np.array([[0.0, -3.0], [0.0, 3.0]]))
    return field, path


def test_waits_beside_the_door_while_a_person_comes_through_then_goes():
    field, path = _door_setup()
    rule = _rule()
    robot = np.array([0.0, -1.5])
    s = path.project(robot)
    person = np.array([[0.0, 2.0]])
    towards = np.array([[0.0, -1.0]])
    place = rule.hold(path, field, robot, s, 0.25, person, towards)
    assert place is not None
    # out of the door's way: before the wall, to the side of the door's axis, clear of walls
    assert place[1] < -0.1 - 0.5
    assert abs(place[0]) >= 0.9 - 1e-9
    assert float(field.values(place)) >= rule.wait_clearance
    # the same place while the person walks through
    for y in (1.0, 0.5, 0.0):
        again = rule.hold(path, field, robot, s, 0.25, np.array([[0.0, y]]), towards)
        assert again is not None
        np.testing.assert_array_equal(again, place)
    # once the person is out of the door and walking away from it: clear_steps, then go
    gone = np.array([[0.0, -3.5]])
    assert rule.hold(path, field, robot, s, 0.25, gone, towards) is not None
    assert rule.hold(path, field, robot, s, 0.25, gone, towards) is None
    assert rule.waits == 1


def test_no_wait_for_people_walking_the_robots_way_far_away_or_absent():
    field, path = _door_setup()
    robot = np.array([0.0, -1.5])
    s = path.project(robot)
    cases = [
        (np.array([[0.0, -0.8]]), np.array([[0.0, 1.0]])),  # ahead, walking through the robot's way
        (np.array([[0.0, 5.0]]), np.array([[0.0, -0.3]])),  # coming, but far beyond the crossing
        (np.array([[3.0, 1.0]]), np.array([[1.0, 0.0]])),  # walking along the wall, away
        (np.array([[np.nan, np.nan]]), np.array([[np.nan, np.nan]])),  # absent
        (np.zeros((0, 2)), np.zeros((0, 2))),
    ]
    for pos, vel in cases:
        assert _rule().hold(path, field, robot, s, 0.25, pos, vel) is None, (pos, vel)
    # the robot already in the door does not back out of it
    inside = np.array([0.0, 0.0])
    came = _rule().hold(
        path,
        field,
        inside,
        path.project(inside),
        0.25,
        np.array([[0.0, 1.5]]),
        np.array([[0.0, -1.0]]),
    )
    assert came is None


def test_a_person_who_stays_standing_in_the_far_mouth_is_waited_for_once():
    field, path = _door_setup()
    rule = _rule(standing_wait=1.5)
    robot = np.array([0.0, -1.2])
    s = path.project(robot)
    standing = (np.array([[0.1, 0.6]]), np.zeros((1, 2)))
    held = [rule.hold(path, field, robot, s, 0.25, *standing) is not None for _ in range(30)]
    # waited for 1.5 s (6 steps after the first; the 2nd clear step goes), then never again
    assert held[:7] == [True] * 7
    assert not any(held[7:])
    # someone else standing elsewhere in the mouth is waited for
    other = (np.array([[-0.4, 0.7]]), np.zeros((1, 2)))
    assert rule.hold(path, field, robot, s, 0.25, *other) is not None
    # and a person walking towards the door from there is, as always
    walking = (np.array([[0.1, 0.6]]), np.array([[0.0, -0.8]]))
    assert _rule().hold(path, field, robot, s, 0.25, *walking) is not None


def test_a_person_standing_in_the_far_mouth_is_waited_for_at_most_max_wait():
    field, path = _door_setup()
    rule = _rule(max_wait=2.0, commit_time=3.0, standing_wait=30.0)
    robot = np.array([0.0, -1.2])
    s = path.project(robot)
    standing = (np.array([[0.1, 0.6]]), np.zeros((1, 2)))
    held = [rule.hold(path, field, robot, s, 0.25, *standing) is not None for _ in range(30)]
    # 2 s of waiting (8 steps and the first), then 3 s committed to going, then waiting again
    first_go = held.index(False)
    assert all(held[:first_go]) and first_go == 9
    assert not any(held[first_go : first_go + 12])
    assert held[first_go + 12]


def test_follower_holds_every_stage_at_the_waiting_place_without_replanning():
    field, _ = _door_setup()
    follower = RouteFollower(
        field,
        (0.0, 3.0),
        0.4,
        route=np.array([[0.0, -3.0], [0.0, 3.0]]),
        horizon=6,
        blocked_time=1.0,
        give_way=_rule(max_wait=30.0, standing_wait=30.0),
    )
    people = (np.array([[0.1, 0.6]]), np.zeros((1, 2)))  # standing in the far mouth
    for _ in range(40):  # 10 s at rest: far beyond blocked_time
        ref, carrot = follower.reference((0.0, -1.5), 0.25, people)
    assert follower.replans == 0
    waiting = follower.give_way.waiting
    assert waiting is not None
    np.testing.assert_array_equal(ref, np.repeat(waiting[None], 6, axis=0))
    np.testing.assert_array_equal(carrot, waiting)
    # without the people the route is followed again (clear_steps later)
    for _ in range(2):
        ref, carrot = follower.reference((0.0, -1.5), 0.25)
    assert ref[-1][1] > ref[0][1] > -1.5
    with pytest.raises(InputError, match="give_way"):
        RouteFollower(field, (0.0, 3.0), 0.4, give_way="yes")  # type: ignore[arg-type]


def _stuck_steps(rule, robot_at, person, steps, dt=0.25, go_to_place=False, velocity=None):
    """The rule's answer at each of ``steps`` calls, the robot at ``robot_at(k)``.

    ``go_to_place``: while the rule holds, the robot is at its waiting place.
    ``velocity``: the person's (1, 2) [m/s] (default: standing).
    """
    field, path = _door_setup()
    vel = np.zeros((1, 2)) if velocity is None else velocity
    out: list = []
    for k in range(steps):
        p = np.asarray(robot_at(k), dtype=float)
        if go_to_place and out and out[-1] is not None:
            p = out[-1]
        out.append(rule.hold(path, field, p, path.project(p), dt, person, vel))
    return out


def test_stuck_in_the_mouth_with_someone_beside_the_far_side_gives_way():
    field, _ = _door_setup()
    rule = _rule()
    beside = np.array([[0.9, 0.6]])  # standing beside the door on the far side
    mouth = np.array([0.0, -0.5])  # stopped in the near mouth
    held = _stuck_steps(rule, lambda k: mouth, beside, 60, go_to_place=True)
    on = [h is not None for h in held]
    # nobody is on a path into the door nor in its far mouth: only the rest rule holds,
    # after stuck_time = 1 s at rest (the 5th call of 0.25 s: watched over 1 s)
    assert on[:4] == [False] * 4 and on[4]
    place = held[4]
    assert place[1] < -0.1 - 0.5 and abs(place[0]) >= 0.9 - 1e-9  # beside, before the door
    assert float(field.values(place)) >= rule.wait_clearance
    # yield_time = 3 s with the person still there (12 steps from the start), then
    # clear_steps; back in the mouth and at rest there for 1 s, the robot waits once
    # more, and never a third time
    first = on.index(False, 4)
    assert all(on[4:first]) and first - 4 == 12 + rule.clear_steps - 1
    assert sum(1 for a, b in itertools.pairwise([False, *on]) if b and not a) == rule.max_yields
    assert not any(on[-20:])
    assert rule.waits == rule.max_yields


def test_no_stuck_wait_while_moving_with_nobody_beyond_or_before_stuck_time():
    beside = np.array([[0.9, 0.6]])
    # moving 0.2 m/s through the mouth: more than rest_distance a second
    moving = _stuck_steps(_rule(), lambda k: (0.0, -0.95 + 0.05 * k), beside, 12)
    assert all(h is None for h in moving)
    # at rest in the mouth, the person on the robot's side of the wall
    near = _stuck_steps(_rule(), lambda k: (0.0, -0.5), np.array([[0.9, -0.6]]), 20)
    assert all(h is None for h in near)
    # at rest, but well before the mouth
    back = _stuck_steps(_rule(), lambda k: (0.0, -2.0), beside, 20)
    assert all(h is None for h in back)
    # the rule switched off
    off = _stuck_steps(_rule(max_yields=0), lambda k: (0.0, -0.5), beside, 20)
    assert all(h is None for h in off)
    # a longer stuck_time waits longer
    late = [
        h is not None
        for h in _stuck_steps(_rule(stuck_time=2.0), lambda k: (0.0, -0.5), beside, 12)
    ]
    assert late.index(True) == 8


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("robot_radius", 0.0),
        ("max_wait", -1.0),
        ("clear_steps", 0),
        ("narrow_width", -0.5),
        ("stuck_time", 0.0),
        ("yield_time", -1.0),
        ("max_yields", -1),
        ("back_out_time", 0.0),
    ],
)
def test_bad_parameters_name_the_field(field, value):
    kw = {"robot_radius": 0.3, field: value}
    with pytest.raises((ConfigError, InputError), match=field):
        GiveWay(**kw)


def _pressed_steps(rule, robot_at, person, velocity, steps, go_to_place=False):
    """``_stuck_steps`` with the person's velocity given."""
    return _stuck_steps(rule, robot_at, person, steps, go_to_place=go_to_place, velocity=velocity)


@pytest.mark.parametrize("robot_y", [-0.05, 0.1, 0.3])
def test_stuck_in_the_door_with_people_pressing_on_its_far_side_backs_out(robot_y):
    field, path = _door_setup()
    (sec,) = narrow_sections(path, field, _rule().width)
    rule = _rule()
    inside = np.array([0.0, robot_y])  # in the door (its body still in it at y = 0.3)
    along = float(sec.coordinates(inside[None])[0, 0])
    assert sec.lo <= along <= sec.hi + rule.robot_radius
    pressing = np.array([[0.1, 0.75]])  # against the robot on the far side
    held = _pressed_steps(rule, lambda k: inside, pressing, np.array([[0.0, -0.1]]), 60, True)
    on = [h is not None for h in held]
    # watched back_out_time = 2 s at rest: the 9th call of 0.25 s
    assert on.index(True) == int(rule.back_out_time / 0.25)
    place = held[on.index(True)]
    # the waiting place is before the door, beside it, clear of the walls
    assert float(sec.coordinates(place[None])[0, 0]) < sec.lo - 0.5
    assert abs(place[0]) >= 0.9 - 1e-9
    assert float(field.values(place)) >= rule.wait_clearance
    # held there for at least yield_time, at most max_yields back-outs
    start = on.index(True)
    assert all(on[start : start + int(rule.yield_time / 0.25)])
    # (the harness puts the robot back in the door once the rule lets go)
    assert 1 <= rule.back_outs <= rule.max_yields and rule.waits >= 1


def test_no_back_out_when_moving_past_alone_or_people_walking_away():
    inside = np.array([0.0, 0.0])
    far = np.array([[0.1, 0.75]])
    coming = np.array([[0.0, -0.1]])
    # moving on through the door at 0.1 m/s (0.2 m in back_out_time)
    moving = _pressed_steps(_rule(), lambda k: (0.0, 0.025 * k), far, coming, 12)
    assert all(h is None for h in moving)
    # the person on the far side walks away from the door
    away = _pressed_steps(_rule(), lambda k: inside, far, np.array([[0.0, 1.0]]), 20)
    assert all(h is None for h in away)
    # nobody beyond: the person is behind the robot, on its side of the wall
    behind = _pressed_steps(_rule(), lambda k: inside, np.array([[0.3, -1.0]]), coming, 20)
    assert all(h is None for h in behind)
    # the robot out of the door on the far side (more than its radius past the section)
    beyond = _pressed_steps(_rule(), lambda k: (0.0, 0.6), np.array([[0.6, 1.2]]), coming, 20)
    assert all(h is None for h in beyond)
    # the stuck rules off
    off = _pressed_steps(_rule(max_yields=0), lambda k: inside, far, coming, 20)
    assert all(h is None for h in off)
    # a longer back_out_time waits longer
    late = [
        h is not None
        for h in _pressed_steps(_rule(back_out_time=3.0), lambda k: inside, far, coming, 16)
    ]
    assert late.index(True) == 12


def test_back_outs_are_limited_per_section_and_reset_forgets_them():
    rule = _rule(max_yields=2)
    inside = np.array([0.0, 0.0])
    far = np.array([[0.1, 0.75]])
    coming = np.array([[0.0, -0.1]])
    # the robot never gets out (held in the door): it backs out twice, then stays
    held = _pressed_steps(rule, lambda k: inside, far, coming, 80)
    starts = sum(1 for a, b in itertools.pairwise([None, *held]) if b is not None and a is None)
    assert rule.back_outs == 2 and starts >= 1
    assert all(h is None for h in held[-10:])
    rule.reset()
    assert rule.back_outs == 0 and rule.waits == 0


def test_the_follower_backs_out_of_a_door_with_the_rule():
    field, path = _door_setup()
    follower = RouteFollower(field, (0.0, 3.0), 0.4, route=path.path, horizon=10, give_way=_rule())
    inside = np.array([0.0, 0.0])
    people = (np.array([[0.1, 0.75]]), np.array([[0.0, -0.1]]))
    for _ in range(8):
        ref, carrot = follower.reference(inside, 0.25, people)
        assert ref[-1][1] > 0.5  # along the route through the door
    ref, carrot = follower.reference(inside, 0.25, people)
    # every stage and the carrot at the waiting place before the door
    assert np.all(ref[:, 1] < -0.6) and np.ptp(ref, axis=0).max() == 0.0
    np.testing.assert_array_equal(carrot, ref[0])
