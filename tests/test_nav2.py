"""The Nav2-style adapter: drives the demo scenario, speed limits, goal checker, parameter file."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sqpnav.config import PlannerConfig
from sqpnav.demo import DEMO_TRACK_COV, demo_scenario
from sqpnav.errors import ConfigError, InputError
from sqpnav.models.unicycle import Unicycle
from sqpnav.nav2 import (
    ControllerException,
    ControllerParams,
    GoalCheckerParams,
    Path,
    Pose,
    SimpleGoalChecker,
    SQPController,
    Time,
    Twist,
    load_controller_server,
    path_from_xy,
    pose_from_xyyaw,
    quaternion_from_yaw,
    yaw_from_quaternion,
)

PARAMS = """\
controller_server:
  ros__parameters:
    controller_frequency: 10.0
    controller_plugins: ["FollowPath"]
    goal_checker_plugins: ["general_goal_checker"]
    general_goal_checker:
      plugin: "nav2_controller::SimpleGoalChecker"
      xy_goal_tolerance: 0.1
      yaw_goal_tolerance: 0.25
      stateful: true
    FollowPath:
      plugin: "sqpnav::SQPController"
      q_pos: 0.05
      q_vel: 0.05
      horizon: 25
      dt: 0.1
      delta: 0.01
      robot_radius: 0.25
      v_bounds: [0.0, 1.2]
      weights:
        terminal: 5.0
"""


def _drive(ctrl, checker, path, max_steps=200, people=True):
    """The demo scenario, closed loop: the robot follows the commands, the people walk straight."""
    sc = demo_scenario()
    x, peds, radii = sc["state"].copy(), sc["pedestrians"].copy(), sc["radii"]
    model, dt, twist = Unicycle(), ctrl.planner_config.dt, Twist()
    clearances, speeds, plans = [], [], []
    for k in range(max_steps):
        if people:
            ctrl.set_tracks(peds[:, :2], peds[:, 2:], radii, np.stack([DEMO_TRACK_COV] * 2))
        pose = pose_from_xyyaw(*x, stamp=k * dt)
        cmd = ctrl.compute_velocity_commands(pose, twist, checker)
        if checker.is_goal_reached(pose.pose, path.poses[-1].pose, twist):
            assert cmd.twist.linear.x == 0.0 and cmd.twist.angular.z == 0.0
            return True, x, np.array(clearances), np.array(speeds), plans
        assert cmd.header.stamp == pose.header.stamp and cmd.header.frame_id == "map"
        u = np.array([cmd.twist.linear.x, cmd.twist.angular.z])
        speeds.append(u[0])
        if ctrl.last_result is not None:
            plans.append(ctrl.last_result.controls[:, 0].max())
        x = model.step(x, u, dt)
        peds[:, :2] += dt * peds[:, 2:]
        twist = cmd.twist
        clearances.append(np.min(np.linalg.norm(peds[:, :2] - x[:2], axis=1) - radii - 0.25))
    return False, x, np.array(clearances), np.array(speeds), plans


def _controller():
    ctrl = SQPController()
    ctrl.configure(ControllerParams(), PlannerConfig())
    ctrl.activate()
    return ctrl


def test_adapter_drives_the_demo_scenario_to_its_goal_without_collision(tmp_path):
    path_file = tmp_path / "nav2_params.yaml"
    path_file.write_text(PARAMS)
    server = load_controller_server(path_file)
    ctrl = SQPController.from_parameter_file(path_file)
    ctrl.activate()
    checker = SimpleGoalChecker(server.goal_checker)
    path = path_from_xy(np.linspace([0.0, 0.0], [6.0, 0.0], 61))
    ctrl.set_plan(path)
    reached, x, clearance, speeds, _ = _drive(ctrl, checker, path)
    assert reached
    assert math.hypot(x[0] - 6.0, x[1]) <= 0.1
    assert clearance.min() > 0.0  # no collision at any step
    assert clearance.min() < 1.0  # and the people were really in the way
    assert speeds.max() > 1.0  # it drove, not crawled


@pytest.mark.parametrize(("limit", "percentage", "cap"), [(50.0, True, 0.6), (0.4, False, 0.4)])
def test_speed_limit_is_respected_by_commands_and_plans(limit, percentage, cap):
    ctrl = _controller()
    ctrl.set_speed_limit(limit, percentage)
    assert ctrl.speed_limit == pytest.approx(cap)
    path = path_from_xy(np.linspace([0.0, 0.0], [6.0, 0.0], 61))
    ctrl.set_plan(path)
    reached, _, clearance, speeds, plans = _drive(
        ctrl, SimpleGoalChecker(GoalCheckerParams(xy_goal_tolerance=0.1)), path, max_steps=250
    )
    assert reached and clearance.min() > 0.0
    assert speeds.max() <= cap + 1e-9 and speeds.max() > 0.9 * cap
    assert max(plans) <= cap + 1e-6  # the planned speeds too, not only the clipped command
    ctrl.set_speed_limit(0.0, False)  # Nav2's NO_SPEED_LIMIT
    assert ctrl.speed_limit is None and ctrl.planner.config.v_bounds == (0.0, 1.2)
    with pytest.raises(ConfigError, match="speed_limit must be >= 0"):
        ctrl.set_speed_limit(-1.0, False)


def test_follows_a_bent_path_with_the_carrot():
    ctrl = _controller()
    pts = np.vstack([np.linspace([0, 0], [4, 0], 41), np.linspace([4, 0], [4, 4], 41)[1:]])
    path = path_from_xy(pts)
    ctrl.set_plan(path)
    checker, model, x, twist = SimpleGoalChecker(), Unicycle(), np.zeros(3), Twist()
    worst = 0.0
    for _ in range(200):
        pose = pose_from_xyyaw(*x)
        cmd = ctrl.compute_velocity_commands(pose, twist, checker)
        if checker.is_goal_reached(pose.pose, path.poses[-1].pose, twist):
            break
        x = model.step(x, np.array([cmd.twist.linear.x, cmd.twist.angular.z]), 0.1)
        twist = cmd.twist
        worst = max(worst, float(np.min(np.linalg.norm(pts - x[:2], axis=1))))
    else:
        pytest.fail("goal not reached")
    assert math.hypot(x[0] - 4.0, x[1] - 4.0) <= 0.25
    assert abs(x[2] - math.pi / 2) <= 0.25  # the final pose faces along the last segment
    assert worst < 0.4  # corner cut by at most 0.4 m


def test_goal_checker_matches_nav2_simple_goal_checker():
    goal = pose_from_xyyaw(1.0, 2.0, 0.5).pose
    twist = Twist()
    near_wrong_yaw = pose_from_xyyaw(1.1, 2.1, 1.0).pose
    near_good_yaw = pose_from_xyyaw(1.1, 2.1, 0.6).pose
    far_good_yaw = pose_from_xyyaw(1.5, 2.0, 0.5).pose
    checker = SimpleGoalChecker()  # xy 0.25 m, yaw 0.25 rad, stateful
    assert not checker.is_goal_reached(far_good_yaw, goal, twist)
    assert not checker.is_goal_reached(near_wrong_yaw, goal, twist)
    # stateful: once the position was met, a later jump outside it does not count
    assert checker.is_goal_reached(far_good_yaw, goal, twist)
    checker.reset()
    assert not checker.is_goal_reached(far_good_yaw, goal, twist)
    stateless = SimpleGoalChecker(GoalCheckerParams(stateful=False))
    assert not stateless.is_goal_reached(near_wrong_yaw, goal, twist)
    assert not stateless.is_goal_reached(far_good_yaw, goal, twist)
    assert stateless.is_goal_reached(near_good_yaw, goal, twist)
    flipped = pose_from_xyyaw(1.0, 2.0, 0.5 + math.pi).pose
    assert not stateless.is_goal_reached(flipped, goal, twist)
    sym = SimpleGoalChecker(GoalCheckerParams(stateful=False, symmetric_yaw_tolerance=True))
    assert sym.is_goal_reached(flipped, goal, twist)
    pose_tol, vel_tol = checker.get_tolerances()
    assert pose_tol.position.x == pose_tol.position.y == 0.25
    assert yaw_from_quaternion(pose_tol.orientation) == pytest.approx(0.25)
    assert vel_tol.linear.x == -math.inf


def test_turns_in_place_to_the_goal_heading():
    ctrl = _controller()
    path = path_from_xy(np.array([[0.0, 0.0], [0.0, 1.0]]))  # final heading +π/2
    ctrl.set_plan(path)
    checker = SimpleGoalChecker()
    cmd = ctrl.compute_velocity_commands(pose_from_xyyaw(0.0, 1.05, 0.0), Twist(), checker)
    assert cmd.twist.linear.x == 0.0 and cmd.twist.angular.z == pytest.approx(1.8)  # w_max
    fine = SimpleGoalChecker(GoalCheckerParams(yaw_goal_tolerance=0.05))
    cmd = ctrl.compute_velocity_commands(pose_from_xyyaw(0.0, 1.05, 1.5), Twist(), fine)
    assert cmd.twist.angular.z == pytest.approx((math.pi / 2 - 1.5) / 0.1)  # one step there
    cmd = ctrl.compute_velocity_commands(pose_from_xyyaw(0.0, 1.05, 1.5), Twist(), checker)
    assert cmd.twist.angular.z == 0.0  # within 0.25 rad: reached


def test_parameter_file_errors_name_the_key(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text(PARAMS.replace("delta: 0.01", "delta: 0.7"))
    with pytest.raises(ConfigError) as err:
        load_controller_server(f)
    assert "controller_server.ros__parameters.FollowPath.delta: must be in (0, 0.5]" in str(
        err.value
    )
    f.write_text(PARAMS.replace("lookahead", "x").replace("q_pos: 0.05", "lookahed_dist: 2.0"))
    with pytest.raises(ConfigError, match=r"did you mean '.*FollowPath.lookahead_dist'\?"):
        load_controller_server(f)
    f.write_text(PARAMS.replace("xy_goal_tolerance: 0.1", "xy_goal_tolerance: -1"))
    with pytest.raises(ConfigError, match="general_goal_checker.xy_goal_tolerance: must be >= 0"):
        load_controller_server(f)
    server = load_controller_server({"controller_server": {"ros__parameters": {"FollowPath": {}}}})
    assert server.controller_frequency == 20.0 and server.planner == PlannerConfig()
    assert server.goal_checker == GoalCheckerParams()


def test_lifecycle_and_bad_input():
    ctrl = SQPController()
    pose = pose_from_xyyaw(0.0, 0.0, 0.0)
    with pytest.raises(ControllerException, match="activate"):
        ctrl.activate()
    ctrl.configure()
    with pytest.raises(ControllerException, match="while inactive"):
        ctrl.compute_velocity_commands(pose, Twist())
    ctrl.activate()
    with pytest.raises(ControllerException, match="no plan"):
        ctrl.compute_velocity_commands(pose, Twist())
    with pytest.raises(InputError, match="at least one pose"):
        ctrl.set_plan(Path())
    ctrl.set_plan(path_from_xy(np.array([[0.0, 0.0], [2.0, 0.0]])))
    bad = pose_from_xyyaw(float("nan"), 0.0, 0.0)
    with pytest.raises(InputError, match="pose must be finite"):
        ctrl.compute_velocity_commands(bad, Twist())
    with pytest.raises(InputError, match="velocities must have shape"):
        ctrl.set_tracks(np.zeros((2, 2)), np.zeros((3, 2)), np.ones(2))
    cmd = ctrl.compute_velocity_commands(pose, Twist())
    assert 0.0 < cmd.twist.linear.x <= 1.2
    ctrl.deactivate()
    assert ctrl.state == "inactive"
    ctrl.cleanup()
    assert ctrl.state == "unconfigured" and ctrl.planner is None


def test_messages():
    for yaw in (-3.0, -0.5, 0.0, 1.2, 3.1):
        assert yaw_from_quaternion(quaternion_from_yaw(yaw)) == pytest.approx(yaw)
    t = Time.from_seconds(12.25)
    assert (t.sec, t.nanosec) == (12, 250_000_000) and t.to_seconds() == 12.25
    path = path_from_xy(np.array([[0.0, 0.0], [1.0, 1.0]]))
    assert path.xy().tolist() == [[0.0, 0.0], [1.0, 1.0]]
    assert yaw_from_quaternion(path.poses[-1].pose.orientation) == pytest.approx(math.pi / 4)
    assert Pose().orientation.w == 1.0
