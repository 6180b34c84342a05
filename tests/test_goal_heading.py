"""A robot that has reached its goal stays still: it does not spin on the spot.

The heading term aims at the direction from the robot to its goal
(:func:`sqpnav.sqp.heading_reference`). A robot micrometres from its goal would
chase a direction that turns with every micrometre it moves, and spun at about
1.4 rad/s at rest on the goal before the hold rule: within
:data:`sqpnav.sqp.HEADING_HOLD_DISTANCE` the target is the current heading.
"""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav import Planner, PlannerConfig
from sqpnav.models import make_model
from sqpnav.sqp import HEADING_HOLD_DISTANCE, heading_reference


def test_a_target_within_the_hold_distance_keeps_the_heading():
    x0 = np.array([1.0, -2.0, 7.0])  # heading not wrapped: the hold returns it as it is
    for r in (0.0, 1e-6, 0.5 * HEADING_HOLD_DISTANCE, 0.99 * HEADING_HOLD_DISTANCE):
        for ang in np.linspace(-np.pi, np.pi, 7):
            goal = x0[:2] + r * np.array([np.cos(ang), np.sin(ang)])
            assert heading_reference(x0, goal) == 7.0


def test_a_target_beyond_the_hold_distance_is_its_direction_next_to_the_heading():
    x0 = np.array([1.0, -2.0, 7.0])
    for r in (1.01 * HEADING_HOLD_DISTANCE, 0.3, 5.0):
        for ang in np.linspace(-3.0, 3.0, 7):
            goal = x0[:2] + r * np.array([np.cos(ang), np.sin(ang)])
            th = heading_reference(x0, goal)
            assert abs(th - 7.0) <= np.pi + 1e-12  # unwrapped next to the heading
            assert np.cos(th - ang) == pytest.approx(1.0, abs=1e-12)


def test_heading_without_a_heading_state_is_zero():
    assert heading_reference(np.array([0.0, 0.0]), np.array([1.0, 1.0]), None) == 0.0


@pytest.mark.parametrize("model_name", ["unicycle", "crowdnav_unicycle", "arc_unicycle"])
def test_a_robot_at_its_goal_does_not_spin(model_name):
    model = make_model(model_name)
    cfg = PlannerConfig(horizon=20, dt=0.1)
    planner = Planner(cfg, model=model)
    x = np.array([0.0, 0.0, 0.3])
    goal = np.array([2.0, 0.6])
    turn_rates, dists = [], []
    for _ in range(90):
        u = planner.plan(x, goal).control
        x = model.step(x, u, cfg.dt)
        turn_rates.append(float(u[1]))
        dists.append(float(np.hypot(*(x[:2] - goal))))
    arrived = int(np.argmax(np.asarray(dists) < 0.02))
    assert dists[arrived] < 0.02, "the robot never reached its goal"
    assert arrived < 60, "the robot reached its goal too late to watch it rest there"
    later = np.abs(np.asarray(turn_rates[arrived + 10 :]))
    # at rest on its goal: no turning (before the hold rule: about 1.4 rad/s, every step)
    assert later.max() < 0.05
    assert max(dists[arrived:]) < HEADING_HOLD_DISTANCE
