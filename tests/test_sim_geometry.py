"""Swept collision clearance (CrowdNav's check) against hand-computed distances."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sqpnav.errors import ConfigError
from sqpnav.models import wrap_angle
from sqpnav.sim.crowd import ReplayCrowd
from sqpnav.sim.geometry import (
    point_to_segment_distance,
    segment_segment_distance,
    swept_clearance,
)
from sqpnav.sim.policy import HolonomicCommand, UnicycleCommand
from sqpnav.sim.scenarios import EpisodeInit, get_scenario
from sqpnav.sim.world import Simulation, apply_command

R2 = 0.6  # two radii of 0.3 m


@pytest.mark.parametrize(
    ("rel", "vel", "expected"),
    [
        # approaching head-on, stops 1 m short: closest point is the segment end (1, 0)
        ((2.0, 0.0), (-4.0, 0.0), 1.0 - R2),
        # passing by at lateral offset 1: closest point (1, 0) in the middle of the segment
        ((1.0, 1.0), (0.0, -8.0), 1.0 - R2),
        # passing straight through the robot's centre
        ((0.5, 0.0), (-4.0, 0.0), 0.0 - R2),
        # not moving relative to the robot: plain distance 5
        ((3.0, 4.0), (0.0, 0.0), 5.0 - R2),
        # moving away: closest point is the start (3, 4)
        ((3.0, 4.0), (0.0, 4.0), 5.0 - R2),
        # moving closer but ending at (3, 2): projection beyond the end
        ((3.0, 4.0), (0.0, -8.0), math.sqrt(13.0) - R2),
    ],
)
def test_swept_clearance_hand_computed(rel, vel, expected):
    c = swept_clearance(np.array([rel]), np.array([vel]), 0.25, np.array([R2]))
    assert c[0] == pytest.approx(expected, abs=1e-12)


def test_point_to_segment_zero_length_and_broadcast():
    d = point_to_segment_distance(
        np.zeros((3, 2)),
        np.array([[1.0, 0], [0, 2], [3, 4]]),
        np.array([[1.0, 0], [0, -2], [3, 4]]),
    )
    np.testing.assert_allclose(d, [1.0, 0.0, 5.0])


def test_segment_segment_distance():
    # crossing segments
    assert segment_segment_distance([-1, 0], [1, 0], [0, -1], [0, 1]) == 0.0
    # parallel, 0.5 apart
    assert segment_segment_distance([0, 0], [1, 0], [0, 0.5], [1, 0.5]) == pytest.approx(0.5)
    # end point to end point
    assert segment_segment_distance([0, 0], [1, 0], [2, 1], [3, 1]) == pytest.approx(math.sqrt(2))


def _static_human_sim(human_xy, human_vel=(0.0, 0.0)):
    sc = get_scenario("circle_crossing", humans=1)
    init = EpisodeInit(
        seed=0,
        robot_start=np.array([0.0, -4.0, math.pi / 2]),
        robot_goal=np.array([0.0, 4.0]),
        human_positions=np.array([human_xy], dtype=float),
        human_velocities=np.array([human_vel], dtype=float),
        human_waypoints=[np.array([human_xy], dtype=float)],
        human_radii=np.array([0.3]),
        human_v_pref=np.array([1.0]),
    )
    traj = np.repeat(np.array(human_xy, dtype=float)[None, None, :], 200, axis=1)
    return Simulation(sc, init, crowd=ReplayCrowd(traj))


def test_world_detects_collision_within_the_step_before_moving():
    # robot at (0,-4) moving +y at 1 m/s for 0.25 s; human 0.5 m ahead, still:
    # relative segment (0,0.5)→(0,0.25): clearance 0.25 − 0.6 < 0
    sim = _static_human_sim((0.0, -3.5))
    outcome, clearance, _ = sim.step(UnicycleCommand(1.0, 0.0))
    assert outcome == "collision"
    assert clearance == pytest.approx(0.25 - 0.6)


def test_world_uses_the_humans_current_velocity():
    # Human 1.5 m ahead walking toward the robot at 1 m/s (current velocity), robot still:
    # segment (0,1.5)→(0,1.25): clearance 1.25 − 0.6. The replay moves it nowhere, but the
    # check follows CrowdNav and uses the current velocity.
    sim = _static_human_sim((0.0, -2.5), human_vel=(0.0, -1.0))
    outcome, clearance, _ = sim.step(UnicycleCommand(0.0, 0.0))
    assert outcome is None
    assert clearance == pytest.approx(1.25 - 0.6)


def test_apply_command_clips_and_replaces_nan():
    s, v, bad = apply_command(np.array([0.0, 0.0, 0.0]), UnicycleCommand(5.0, 9.0), 0.5, 1.0, 2.0)
    np.testing.assert_allclose(s, [0.5, 0.0, 1.0])
    np.testing.assert_allclose(v, [1.0, 0.0])
    assert not bad
    s, v, bad = apply_command(
        np.array([1.0, 1.0, 0.3]), UnicycleCommand(math.nan, 0.0), 0.5, 1.0, 2.0
    )
    assert bad and np.allclose(s, [1.0, 1.0, 0.3]) and np.allclose(v, 0.0)
    s, v, bad = apply_command(np.zeros(3), HolonomicCommand(3.0, 4.0), 0.5, 1.0, 2.0)
    np.testing.assert_allclose(v, [0.6, 0.8])
    assert s[2] == pytest.approx(math.atan2(4, 3))


@pytest.mark.parametrize(
    ("robot_model", "model_cls"),
    [
        ("unicycle", "Unicycle"),
        ("crowdnav_unicycle", "RotateThenMoveUnicycle"),
        ("arc_unicycle", "ArcUnicycle"),
        ("unicycle_accel", "RotateThenMoveUnicycle"),
    ],
)
def test_apply_command_moves_like_the_robot_model(robot_model, model_cls):
    """The simulated robot takes the model's step; its velocity is the displacement over dt."""
    import sqpnav.models as models

    model = getattr(models, model_cls)()
    rng = np.random.default_rng(4)
    for _ in range(20):
        state = np.array([*rng.normal(size=2), rng.uniform(-np.pi, np.pi)])
        v, w, dt = rng.uniform(0, 1), rng.uniform(-1.8, 1.8), 0.25
        s, vel, bad = apply_command(state, UnicycleCommand(v, w), dt, 1.0, 1.8, robot_model)
        ref = model.step(state, np.array([v, w]), dt)
        np.testing.assert_allclose(s[:2], ref[:2], atol=1e-12)
        assert s[2] == pytest.approx(float(wrap_angle(ref[2])), abs=1e-12)
        np.testing.assert_allclose(vel, (s[:2] - state[:2]) / dt, atol=1e-12)
        assert not bad


def test_crowdnav_robot_checks_collisions_with_the_turned_velocity():
    """CrowdNav's check uses v·(cos(θ + r), sin(θ + r)): a quarter turn moves along +y."""
    s, vel, _ = apply_command(
        np.zeros(3),
        UnicycleCommand(1.0, (math.pi / 2) / 0.25),
        0.25,
        1.0,
        7.0,
        "crowdnav_unicycle",
    )
    np.testing.assert_allclose(vel, [0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(s, [0.0, 0.25, math.pi / 2], atol=1e-15)
    with pytest.raises(ConfigError, match="robot_model must be one of"):
        apply_command(np.zeros(3), UnicycleCommand(1.0, 0.0), 0.25, 1.0, 1.8, "bike")


def test_scenario_robot_model_default_and_validation():

    assert get_scenario("circle_crossing").robot_model == "crowdnav_unicycle"
    assert get_scenario("square_crossing", robot_model="holonomic").robot_model == "holonomic"
    with pytest.raises(ConfigError, match="robot_model must be one of .*got 'bike'"):
        get_scenario("circle_crossing", robot_model="bike")
