"""CrowdMotionModel(growth_time=): the people's covariances stop growing after a lead time.

The rule and its risk argument: docs/theory.md, "Risk over the horizon when replanning".
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm
from test_sim_sqp_crowd import _observation as observation

from sqpnav.errors import ConfigError
from sqpnav.sim import get_scenario, make_policy
from sqpnav.sim.adapters import WALL_CROSS_RATIO, WALL_GROWTH_TIME, CrowdMotionModel
from sqpnav.sim.policy import Observation


def _observation() -> Observation:
    """Three people (walking, standing, slow) and one static disc, at step 3."""
    pos = [[1.0, 0.5], [3.0, -1.0], [-2.0, 2.0]]
    vel = [[0.9, 0.3], [0.0, 0.0], [-0.2, 0.4]]
    return observation(pos, vel, discs=[[0.0, 3.0, 0.2]], step=3)


@pytest.mark.parametrize(("growth", "ratio"), [(1.0, 1.0), (0.6, WALL_CROSS_RATIO), (0.0, 1.0)])
def test_covariances_held_after_growth_time(growth: float, ratio: float) -> None:
    """Up to ⌊growth/dt⌋ the prediction is the growing one; after it, that stage's covariance."""
    dt, n = 0.25, 10
    obs = _observation()
    full = CrowdMotionModel(cross_ratio=ratio)(obs, n, dt)
    held_model = CrowdMotionModel(cross_ratio=ratio, growth_time=growth)
    held = held_model(obs, n, dt)
    k = held_model.growth_stage(dt)
    assert k == math.floor(growth / dt + 1e-9)
    np.testing.assert_array_equal(held.means, full.means)
    np.testing.assert_array_equal(held.radii, full.radii)
    np.testing.assert_array_equal(held.covariances[:, : k + 1], full.covariances[:, : k + 1])
    for stage in range(k + 1, n + 1):
        np.testing.assert_array_equal(held.covariances[:3, stage], full.covariances[:3, k])
    # the static disc is not a person: its covariance is the model's static one throughout
    np.testing.assert_array_equal(held.covariances[3], full.covariances[3])
    # held covariances never exceed the growing ones (the variance grows along every direction)
    for stage in range(n + 1):
        for j in range(3):
            gap = full.covariances[j, stage] - held.covariances[j, stage]
            assert np.linalg.eigvalsh(gap).min() >= -1e-15
    # the input observation is not changed
    np.testing.assert_array_equal(obs.human_velocities, _observation().human_velocities)


def test_held_half_space_risk_under_the_full_model_monte_carlo() -> None:
    """A half-space built with the held spread s_c bounds the full model's risk by 1 − Φ(z s_c/s_k).

    Sampled from the growing prediction at the last stage: the share of person
    positions beyond ``μ + (R + z s_c) n`` (towards the robot, for a robot on that
    half-space's boundary) is ``1 − Φ(z s_c / s_k)``: above δ, below 0.5.
    """
    dt, n, delta = 0.25, 10, 0.01
    z = norm.ppf(1.0 - delta)
    obs = _observation()
    full = CrowdMotionModel()(obs, n, dt)
    held = CrowdMotionModel(growth_time=1.0)(obs, n, dt)
    direction = np.array([0.6, -0.8])
    cov_k, cov_c = full.covariances[0, n], held.covariances[0, n]
    s_k = math.sqrt(direction @ cov_k @ direction)
    s_c = math.sqrt(direction @ cov_c @ direction)
    assert s_c < s_k
    rng = np.random.default_rng(3)
    samples = rng.multivariate_normal(np.zeros(2), cov_k, 200_000)
    beyond = np.mean(samples @ direction >= z * s_c)
    expect = 1.0 - norm.cdf(z * s_c / s_k)
    assert abs(beyond - expect) <= 5.0 * math.sqrt(expect * (1 - expect) / samples.shape[0])
    assert delta < expect < 0.5


@pytest.mark.parametrize("bad", [-0.1, float("nan"), float("inf"), "1"])
def test_growth_time_rejected(bad: object) -> None:
    with pytest.raises(ConfigError, match="growth_time"):
        CrowdMotionModel(growth_time=bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="growth_time"):
        CrowdMotionModel().growth_stage(0.25)


def test_wall_scenes_hold_the_growth_open_scenes_do_not() -> None:
    pytest.importorskip("sqpnav.planner")
    assert make_policy("sqp", get_scenario("square_crossing")).predictor.growth_time is None
    for name in ("hallway", "doorway", "blind_corner", "office"):
        for planner in ("sqp", "deterministic"):
            pol = make_policy(planner, get_scenario(name))
            model = getattr(pol.predictor, "base", pol.predictor)  # sqp: ReactiveCrowdModel
            assert model.growth_time == WALL_GROWTH_TIME
