"""The SQP policy in the crowd benchmark: its motion model and a closed-loop regression."""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav.sim import get_scenario, make_policy, make_tasks, run_sweep
from sqpnav.sim.adapters import CrowdMotionModel
from sqpnav.sim.geometry import swept_clearance
from sqpnav.sim.policy import Observation


def _observation(positions, velocities, radii=None, discs=None, step=1) -> Observation:
    pos = np.asarray(positions, float).reshape(-1, 2)
    return Observation(
        time=0.25 * step,
        step=step,
        dt=0.25,
        robot_state=np.array([0.0, -4.0, np.pi / 2]),
        robot_velocity=np.zeros(2),
        robot_radius=0.3,
        v_max=1.0,
        w_max=1.8,
        goal=np.array([0.0, 4.0]),
        human_positions=pos,
        human_velocities=np.asarray(velocities, float).reshape(-1, 2),
        human_radii=np.full(pos.shape[0], 0.3) if radii is None else np.asarray(radii, float),
        static_discs=np.zeros((0, 3)) if discs is None else np.asarray(discs, float),
    )


def test_motion_model_velocity_random_walk_covariance():
    """Walking: P_ℓ = pos² + (ℓ·dt·vel)² + dt²·q²·Σ_{j≤ℓ} j² per axis; standing: small."""
    mm = CrowdMotionModel(
        accel_std=0.1, pos_std=0.05, vel_std=0.1, still_std=0.01, start_vel_std=None
    )
    dt, n = 0.25, 10
    obs = _observation([[1.0, 0.0], [3.0, 3.0]], [[1.0, 0.0], [0.0, 0.0]])
    pred = mm(obs, n, dt)
    ell = np.arange(n + 1)
    walk = 0.05**2 + (ell * dt * 0.1) ** 2 + dt**2 * 0.1**2 * np.cumsum(ell**2)
    np.testing.assert_allclose(pred.covariances[0, :, 0, 0], walk, rtol=1e-12)
    np.testing.assert_allclose(pred.covariances[0, :, 0, 1], 0.0, atol=1e-15)
    stand = 0.05**2 + (ell * dt * 0.01) ** 2 + dt**2 * 0.01**2 * np.cumsum(ell**2)
    np.testing.assert_allclose(pred.covariances[1, :, 1, 1], stand, rtol=1e-12)
    np.testing.assert_allclose(pred.means[0, :, 0], 1.0 + ell * dt)
    np.testing.assert_allclose(pred.means[1], np.broadcast_to([3.0, 3.0], (n + 1, 2)))
    # at step 0 a zero velocity is the initial value: walking uncertainty
    first = mm(_observation([[3.0, 3.0]], [[0.0, 0.0]], step=0), n, dt)
    np.testing.assert_allclose(first.covariances[0, :, 1, 1], walk, rtol=1e-12)
    # the default start_vel_std: everyone's initial velocity spread is 0.5 m/s at step 0
    # (a walking person's too), from step 1 on the walking/standing rule again
    mm0 = CrowdMotionModel(accel_std=0.1, pos_std=0.05, vel_std=0.1, still_std=0.01)
    start = 0.05**2 + (ell * dt * 0.5) ** 2 + dt**2 * 0.1**2 * np.cumsum(ell**2)
    at0 = mm0(_observation([[3.0, 3.0], [1.0, 0.0]], [[0.0, 0.0], [1.0, 0.0]], step=0), n, dt)
    np.testing.assert_allclose(at0.covariances[:, :, 1, 1], [start, start], rtol=1e-12)
    np.testing.assert_allclose(mm0(obs, n, dt).covariances[0, :, 0, 0], walk, rtol=1e-12)


def test_motion_model_static_discs_and_empty():
    mm = CrowdMotionModel()
    pred = mm(_observation(np.zeros((0, 2)), np.zeros((0, 2)), discs=[[1.0, 2.0, 0.15]]), 4, 0.25)
    assert pred.num_obstacles == 1
    np.testing.assert_allclose(pred.covariances[0], np.broadcast_to(0.02**2 * np.eye(2), (5, 2, 2)))
    assert pred.radii[0] > 0.15
    assert mm(_observation(np.zeros((0, 2)), np.zeros((0, 2))), 4, 0.25).num_obstacles == 0


def test_inflation_keeps_the_swept_segment_clear():
    """Both ends ≥ R + a from the person ⇒ CrowdNav's swept clearance ≥ 0 in between."""
    mm = CrowdMotionModel(robot_radius=0.3, robot_speed=1.0)
    rng = np.random.default_rng(0)
    dt, r_h = 0.25, 0.3
    R = r_h + 0.3
    for _ in range(2000):
        v_h = rng.uniform(-1, 1, 2)
        v_h *= min(1.0, 1.0 / np.linalg.norm(v_h))
        v_r = rng.uniform(-1, 1, 2)
        v_r *= min(1.0, 1.0 / np.linalg.norm(v_r))
        a = float(mm.inflation(np.array([r_h]), np.array([np.linalg.norm(v_h)]), dt)[0])
        rel_v = v_h - v_r
        # start on the circle R + a, moving across it: the end must stay outside too
        ang = rng.uniform(0, 2 * np.pi)
        rel = (R + a) * np.array([np.cos(ang), np.sin(ang)])
        end = rel + rel_v * dt
        if np.linalg.norm(end) < R + a:
            continue
        c = swept_clearance(rel[None], rel_v[None], dt, np.array([R]))
        assert c[0] >= -1e-12


@pytest.mark.parametrize("planner", ["sqp"])
def test_sqp_circle_crossing_regression(planner):
    """Ten seeded circle-crossing episodes (seeds 3000..3009, not the test seeds) all succeed."""
    pytest.importorskip("sqpnav.planner")
    pytest.importorskip("pyrvo")
    sc = get_scenario("circle_crossing")
    rows = run_sweep(make_tasks([sc], [planner], 10, seed_offset=2000), workers=1)
    assert [r["outcome"] for r in rows] == ["success"] * 10
    assert all(r["fallbacks"] == 0 for r in rows)


def test_sqp_policy_motion_model_options():
    pytest.importorskip("sqpnav.planner")
    sc = get_scenario("circle_crossing")
    assert isinstance(make_policy("sqp", sc).predictor, CrowdMotionModel)
    assert make_policy("sqp", sc, {"motion_model": "sensing"}).predictor is None
