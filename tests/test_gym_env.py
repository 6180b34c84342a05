"""sqpnav/Crowd-v0: check_env, CrowdNav's test cases and reward, the benchmark's episodes."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402
from test_sim_scenarios import crowdnav_circle_reference, crowdnav_square_reference  # noqa: E402

import sqpnav.gym  # noqa: E402  (registers sqpnav/Crowd-v0)
from sqpnav.errors import ConfigError  # noqa: E402
from sqpnav.gym import CrowdEnv, RewardConfig, run_policy  # noqa: E402
from sqpnav.sim.planners import make_policy  # noqa: E402
from sqpnav.sim.runner import EpisodeTask, run_tasks_chunk  # noqa: E402
from sqpnav.sim.scenarios import get_scenario  # noqa: E402
from sqpnav.sim.world import run_episode  # noqa: E402


def _quiet_check(env):
    with warnings.catch_warnings():  # unbounded positions, non-normalized actions: advice only
        warnings.simplefilter("ignore")
        check_env(env)


@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"kinematics": "holonomic", "scenario": "square_crossing", "humans": 3},
        {"scenario": "corridor", "max_humans": 4},
    ],
)
def test_passes_check_env(kwargs):
    _quiet_check(CrowdEnv(render_mode="rgb_array", **kwargs))


def test_registered_and_made_through_gymnasium():
    assert sqpnav.gym.ENV_ID in gymnasium.registry
    env = gymnasium.make("sqpnav/Crowd-v0", humans=3, render_mode="rgb_array")
    _quiet_check(env)
    assert env.unwrapped.scenario.humans == 3
    assert gymnasium.make("sqpnav.gym:sqpnav/Crowd-v0").unwrapped.scenario.name == "circle_crossing"


@pytest.mark.parametrize("i", [0, 7, 499])
def test_reset_seed_1000_plus_i_is_crowdnav_test_case_i(i):
    env = CrowdEnv()
    obs, info = env.reset(seed=1000 + i)
    assert info["index"] == i
    ref = crowdnav_circle_reference(1000 + i)
    got = obs["humans"][obs["humans_mask"] == 1, :2]
    np.testing.assert_array_equal(np.sort(got, axis=0), np.sort(ref, axis=0))
    robot = obs["robot"]  # px, py, vx, vy, radius, gx, gy, v_pref, theta
    np.testing.assert_array_equal(robot, [0, -4, 0, 0, 0.3, 0, 4, 1.0, math.pi / 2])
    same, _ = env.reset(options={"index": i})
    np.testing.assert_array_equal(same["humans"], obs["humans"])
    square = CrowdEnv("square_crossing", humans=4)
    obs, _ = square.reset(seed=1000 + i)
    starts, _ = crowdnav_square_reference(1000 + i, 4)
    got = obs["humans"][:, :2]
    np.testing.assert_array_equal(np.sort(got, axis=0), np.sort(starts, axis=0))


def test_observation_layout_and_padding():
    env = CrowdEnv(humans=3, max_humans=6)
    obs, _ = env.reset(seed=1002)
    assert obs["humans"].shape == (6, 5) and obs["humans_mask"].tolist() == [1, 1, 1, 0, 0, 0]
    assert not obs["humans"][3:].any()
    d = np.hypot(*(obs["humans"][:3, :2] - obs["robot"][:2]).T)
    assert np.all(np.diff(d) >= 0)  # nearest first
    obs, *_ = env.step(np.array([0.5, 0.2]))
    # the velocity over the step: CrowdNav's unicycle (the scenarios' default robot
    # model) turns first, then moves v along the new heading
    th = math.pi / 2 + 0.25 * 0.2
    np.testing.assert_allclose(obs["robot"][2:4], [0.5 * math.cos(th), 0.5 * math.sin(th)])
    np.testing.assert_allclose(obs["robot"][8], th)
    # sqpnav's unicycle (scenario_overrides) moves along the heading before the turn
    env = CrowdEnv(humans=3, max_humans=6, scenario_overrides={"robot_model": "unicycle"})
    env.reset(seed=1002)
    obs, *_ = env.step(np.array([0.5, 0.2]))
    np.testing.assert_allclose(obs["robot"][2:4], [0.5 * math.cos(math.pi / 2), 0.5], atol=1e-12)
    np.testing.assert_allclose(obs["robot"][8], th)
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize(
    ("planner", "kinematics", "index"),
    [("straight", "unicycle", 3), ("orca", "holonomic", 3), ("sqp", "unicycle", 5)],
)
def test_identical_episodes_through_the_env_and_the_benchmark(planner, kinematics, index):
    if planner == "orca":
        pytest.importorskip("pyrvo")
    env = CrowdEnv(kinematics=kinematics)
    episode = run_policy(env, make_policy(planner, env.scenario), seed=1000 + index)
    log = run_episode(env.scenario, index, make_policy(planner, env.scenario))
    assert episode.outcome == log.outcome and episode.steps == log.steps
    np.testing.assert_array_equal(episode.robot_states, log.robot_states)
    np.testing.assert_array_equal(episode.human_positions, log.human_positions)
    (row,) = run_tasks_chunk([EpisodeTask(env.scenario, planner, index)])  # the runner's row
    assert row["outcome"] == episode.outcome and row["steps"] == episode.steps
    assert row["nav_time"] == pytest.approx(episode.time) or row["outcome"] != "success"


def test_crowdnav_reward():
    cfg = RewardConfig()
    assert cfg.reward("success", 0.5, 0.25) == 1.0
    assert cfg.reward("collision", -0.1, 0.25) == -0.25
    assert cfg.reward("timeout", 0.05, 0.25) == 0.0
    assert cfg.reward(None, 0.1, 0.25) == pytest.approx((0.1 - 0.2) * 0.5 * 0.25)
    assert cfg.reward(None, 0.2, 0.25) == 0.0 and cfg.reward(None, math.inf, 0.25) == 0.0
    # in an episode: every step's reward is the formula at the step's clearance
    env = CrowdEnv()
    env.reset(seed=1003)
    straight = make_policy("straight", env.scenario)
    rewards, outcome = [], None
    while outcome is None:
        action = np.array([straight.act(env.last_observation).command.v, 0.0])
        _, r, terminated, truncated, info = env.step(action)
        rewards.append((r, info["outcome"], info["clearance"]))
        if terminated or truncated:
            outcome = info["outcome"]
            assert terminated and not truncated
    assert outcome == "collision" and rewards[-1][0] == -0.25
    for r, out, c in rewards[:-1]:
        assert out is None and r == pytest.approx(min(0.0, (c - 0.2) * 0.5 * 0.25))
    assert any(r < 0 for r, _, _ in rewards[:-1])  # it passed close to someone first


def test_timeout_truncates_with_zero_reward():
    env = CrowdEnv(humans=0, scenario_overrides={"time_limit": 2.0})
    env.reset(seed=1000)
    steps = 0
    while True:
        _, r, terminated, truncated, info = env.step(np.zeros(2))
        steps += 1
        if terminated or truncated:
            break
    assert truncated and not terminated and r == 0.0 and info["outcome"] == "timeout"
    assert steps == env.scenario.max_steps
    with pytest.raises(ConfigError, match="episode has ended"):
        env.step(np.zeros(2))


def test_render_modes():
    env = CrowdEnv(render_mode="rgb_array")
    env.reset(seed=1000)
    first = env.render()
    assert first.shape == (400, 400, 3) and first.dtype == np.uint8
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 5  # drawn, not blank
    env.step(np.array([1.0, 0.0]))
    assert not np.array_equal(env.render(), first)  # the robot moved
    human = CrowdEnv(render_mode="human")  # draws into a matplotlib figure (Agg here)
    human.reset(seed=1000)
    human.step(np.array([1.0, 0.0]))
    assert human.render() is None and human._figure is not None
    human.close()


def test_bad_arguments():
    with pytest.raises(ConfigError, match="kinematics must be"):
        CrowdEnv(kinematics="diff")
    with pytest.raises(ConfigError, match="render_mode must be"):
        CrowdEnv(render_mode="video")
    with pytest.raises(ConfigError, match="humans must be 2 for the corridor"):
        CrowdEnv("corridor", humans=3)
    env = CrowdEnv()
    with pytest.raises(ConfigError, match="reset"):
        env.step(np.zeros(2))
    env.reset(seed=1000)
    with pytest.raises(ConfigError, match="action must have 2 entries"):
        env.step(np.zeros(3))
    with pytest.raises(ConfigError, match="holonomic"):
        run_policy(env, make_policy("orca", get_scenario("circle_crossing")))
