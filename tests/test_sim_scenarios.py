# ruff: noqa: NPY002  (the reference deliberately uses CrowdNav's global legacy RNG calls)
"""Scenario generation: CrowdNav's draws, determinism, rejection distances, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sqpnav.errors import ConfigError
from sqpnav.sim.scenarios import SCENARIOS, ScenarioError, get_scenario, scenario_names


def crowdnav_circle_reference(seed, humans=5, radius=4.0, v_pref=1.0, r=0.3, disc=0.2):
    """CrowdNav's circle crossing draws, written independently with the global legacy RNG."""
    np.random.seed(seed)
    agents = [(0.0, -radius, 0.0, radius, 0.3)]  # robot: px, py, gx, gy, radius
    out = []
    for _ in range(humans):
        while True:
            angle = np.random.random() * np.pi * 2
            nx = (np.random.random() - 0.5) * v_pref
            ny = (np.random.random() - 0.5) * v_pref
            px = radius * np.cos(angle) + nx
            py = radius * np.sin(angle) + ny
            bad = False
            for ax, ay, gx, gy, ar in agents:
                md = r + ar + disc
                if (
                    np.linalg.norm((px - ax, py - ay)) < md
                    or np.linalg.norm((px - gx, py - gy)) < md
                ):
                    bad = True
                    break
            if not bad:
                break
        agents.append((px, py, -px, -py, r))
        out.append((px, py))
    return np.array(out)


def crowdnav_square_reference(seed, humans=5, width=10.0, r=0.3, disc=0.2):
    np.random.seed(seed)
    agents = [(0.0, -4.0, 0.0, 4.0, 0.3)]
    starts, goals = [], []
    for _ in range(humans):
        sign = -1 if np.random.random() > 0.5 else 1
        while True:
            px = np.random.random() * width * 0.5 * sign
            py = (np.random.random() - 0.5) * width
            if all(np.linalg.norm((px - a[0], py - a[1])) >= r + a[4] + disc for a in agents):
                break
        while True:
            gx = np.random.random() * width * 0.5 * -sign
            gy = (np.random.random() - 0.5) * width
            if all(np.linalg.norm((gx - a[2], gy - a[3])) >= r + a[4] + disc for a in agents):
                break
        agents.append((px, py, gx, gy, r))
        starts.append((px, py))
        goals.append((gx, gy))
    return np.array(starts), np.array(goals)


@pytest.mark.parametrize("index", [0, 1, 7, 123, 499])
def test_circle_crossing_matches_crowdnav_draws(index):
    init = get_scenario("circle_crossing").generate(index)
    assert init.seed == 1000 + index
    ref = crowdnav_circle_reference(1000 + index)
    np.testing.assert_array_equal(init.human_positions, ref)
    np.testing.assert_array_equal(init.human_goals, -ref)
    np.testing.assert_array_equal(init.robot_start, [0.0, -4.0, math.pi / 2])
    np.testing.assert_array_equal(init.robot_goal, [0.0, 4.0])


@pytest.mark.parametrize("index", [0, 3, 42])
@pytest.mark.parametrize("humans", [5, 10, 20])
def test_square_crossing_matches_crowdnav_draws(index, humans):
    init = get_scenario("square_crossing", humans=humans).generate(index)
    starts, goals = crowdnav_square_reference(1000 + index, humans)
    np.testing.assert_array_equal(init.human_positions, starts)
    np.testing.assert_array_equal(init.human_goals, goals)
    # start and goal on opposite sides of the y axis
    assert np.all(np.sign(init.human_positions[:, 0]) != np.sign(init.human_goals[:, 0]))


def test_generation_is_deterministic_and_seeded_per_episode():
    for name in scenario_names():
        sc = get_scenario(name)
        a, b, c = sc.generate(3), sc.generate(3), sc.generate(4)
        np.testing.assert_array_equal(a.human_positions, b.human_positions)
        np.testing.assert_array_equal(a.human_velocities, b.human_velocities)
        assert not np.array_equal(a.human_positions, c.human_positions)


def test_circle_crossing_rejection_distances():
    sc = get_scenario("circle_crossing")
    for i in range(200):
        init = sc.generate(i)
        starts = np.vstack([init.robot_start[:2], init.human_positions])
        goals = np.vstack([init.robot_goal, init.human_goals])
        radii = np.concatenate([[sc.robot_radius], init.human_radii])
        for k in range(1, starts.shape[0]):  # each human's start vs every earlier agent
            md = radii[k] + radii[:k] + sc.discomfort_dist
            assert np.all(np.hypot(*(starts[k] - starts[:k]).T) >= md)
            assert np.all(np.hypot(*(starts[k] - goals[:k]).T) >= md)
        # start within ±0.5·v_pref of the radius-4 circle in x and y
        r = np.hypot(init.human_positions[:, 0], init.human_positions[:, 1])
        assert np.all(np.abs(r - 4.0) <= 0.5 * math.sqrt(2) + 1e-12)


def test_narrow_passage_and_corridor_layouts():
    init = get_scenario("narrow_passage", walls_as_discs=True).generate(0)
    assert len(init.walls) == 2 and init.wall_discs.shape[1] == 3
    # discs cover the wall band |y| <= 0.1 away from the gap, none inside the gap
    assert np.all(np.abs(init.wall_discs[:, 0]) - init.wall_discs[:, 2] >= 0.7 - 0.1 - 1e-9)
    for wps in init.human_waypoints:
        assert wps.shape == (3, 2) and wps[0, 0] == 0.0 and wps[1, 0] == 0.0
    cor = get_scenario("corridor").generate(0)
    assert cor.human_positions.shape == (2, 2)
    np.testing.assert_array_equal(cor.robot_goal, [6.0, 0.0])


def test_scenario_errors_name_the_field():
    with pytest.raises(ConfigError, match="unknown scenario 'nope'"):
        get_scenario("nope")
    with pytest.raises(ConfigError, match="human_model must be one of"):
        get_scenario("circle_crossing", human_model="teleport")
    with pytest.raises(ConfigError, match="dt must be > 0"):
        get_scenario("circle_crossing", dt=0.0)
    with pytest.raises(ConfigError, match="unknown scenario field"):
        get_scenario("circle_crossing", colour="red")
    with pytest.raises(ScenarioError, match="could not place"):
        get_scenario("circle_crossing", humans=12, circle_radius=0.6).generate(0)
    assert set(SCENARIOS) == {
        "circle_crossing",
        "square_crossing",
        "corridor",
        "narrow_passage",
        "hallway",
        "doorway",
        "blind_corner",
        "office",
        "eth",
        "hotel",
        "zara1",
    }
    assert get_scenario("circle_crossing").max_steps == 97  # t = 0, 0.25, …, 24
