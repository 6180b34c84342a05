"""Policy adapters, baselines and sensing modes inside the simulator."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
import pytest

from sqpnav.errors import ConfigError
from sqpnav.sim import SensingConfig, get_scenario, make_policy, run_episode
from sqpnav.sim.adapters import PlannerPolicy
from sqpnav.sim.planners import available_planners, parse_planners
from sqpnav.sim.world import Simulation


class _Status(Enum):
    SOLVED = "solved"
    FALLBACK_BRAKE = "fallback_brake"

    @property
    def is_fallback(self):
        return self is _Status.FALLBACK_BRAKE


@dataclass
class _Result:
    control: np.ndarray
    status: _Status
    states: np.ndarray
    timings: dict


class _FakePlanner:
    """Returns scripted results; records what it was given."""

    def __init__(self, script):
        self.script = list(script)
        self.calls = []
        self.resets = 0

    def reset(self):
        self.resets += 1

    def plan(self, state, goal, prediction):
        self.calls.append((state, goal, prediction))
        u, st = self.script.pop(0)
        return _Result(np.array(u, float), st, np.zeros((5, 3)), {"total": 1.5})


def _obs():
    sc = get_scenario("circle_crossing")
    return Simulation(sc, sc.generate(0)).observation()


def test_planner_policy_maps_status_fallback_and_nan():
    fp = _FakePlanner(
        [
            ([0.5, 0.1], _Status.SOLVED),
            ([0.0, 0.0], _Status.FALLBACK_BRAKE),
            ([math.nan, 0.0], _Status.SOLVED),
        ]
    )
    pol = PlannerPolicy(fp, "fake", horizon=4, dt=0.25)
    pol.reset()
    assert fp.resets == 1
    obs = _obs()
    d = pol.act(obs)
    assert d.status == "solved" and not d.fallback
    assert d.command.v == 0.5 and d.command.w == 0.1
    assert d.timings == {"total": 1.5}
    state, goal, pred = fp.calls[0]
    np.testing.assert_array_equal(goal, obs.goal)
    np.testing.assert_array_equal(state, obs.robot_state)
    assert pred.horizon == 4 and pred.num_obstacles == 5
    d = pol.act(obs)
    assert d.status == "fallback_brake" and d.fallback
    d = pol.act(obs)
    assert d.fallback and d.command.v == 0.0


def test_ground_truth_prediction_is_the_cv_closed_form():
    obs = _obs()
    pred = obs.predict(6, 0.25)
    np.testing.assert_allclose(pred.means[:, 0], obs.human_positions)
    np.testing.assert_allclose(
        pred.covariances[:, 0], np.broadcast_to(0.05**2 * np.eye(2), (5, 2, 2)), atol=1e-15
    )
    # position variance after 6 steps: σp² + (6·dt·σv)² + 6 q_pos² + Σ_{i<6} (i·dt·q_vel)²
    var = (
        0.05**2 + (6 * 0.25 * 0.1) ** 2 + 6 * 0.05**2 + sum((i * 0.25 * 0.2) ** 2 for i in range(6))
    )
    np.testing.assert_allclose(pred.covariances[:, 6, 0, 0], var, rtol=1e-12)


def test_static_discs_enter_the_prediction_near_the_robot():
    sc = get_scenario("narrow_passage", walls_as_discs=True)
    sim = Simulation(sc, sc.generate(0))
    sim.robot_state = np.array([0.0, -0.5, math.pi / 2])
    obs = sim.observation()
    assert 0 < obs.static_discs.shape[0] <= 8
    pred = obs.predict(3, 0.25)
    assert pred.num_obstacles == sc.humans + obs.static_discs.shape[0]
    np.testing.assert_allclose(pred.means[sc.humans :, 3], obs.static_discs[:, :2])
    assert len(obs.walls) == 2


def test_tracker_sensing_runs_and_is_deterministic():
    pytest.importorskip("sqpnav.tracking")
    sc = get_scenario("corridor", time_limit=1.5)
    sens = SensingConfig(mode="tracker")
    a = run_episode(sc, 0, make_policy("sampling", sc), sens)
    b = run_episode(sc, 0, make_policy("sampling", sc), sens)
    np.testing.assert_array_equal(a.robot_states, b.robot_states)


def test_straight_and_orca_reach_the_goal_without_humans():
    sc = get_scenario("circle_crossing", humans=0)
    for name in ("straight", "orca", "sampling"):
        log = run_episode(sc, 0, make_policy(name, sc))
        assert log.outcome == "success", name
        assert 7.5 <= log.time <= 10.0  # 8 m at <= 1 m/s, plus slowing near the goal


def test_registry_errors_list_available_planners():
    assert {"sampling", "orca", "straight"} <= set(available_planners())
    with pytest.raises(ConfigError, match="available planners: .*orca"):
        parse_planners("orca,nope")
    with pytest.raises(ConfigError, match="planner 'nope' is unknown"):
        make_policy("nope", get_scenario("circle_crossing"))


def test_sqp_adapter_one_step():
    pytest.importorskip("sqpnav.planner")
    sc = get_scenario("circle_crossing")
    for name in ("sqp", "deterministic"):
        pol = make_policy(name, sc)
        pol.reset()
        d = pol.act(_obs())
        assert d.status is not None
        assert np.isfinite(d.command.v) and np.isfinite(d.command.w)
        assert d.planned_states is not None and d.planned_states.shape[1] == 3
    assert make_policy("deterministic", sc).planner.config.delta == 0.5
