"""The SQP policy in the crowd benchmark: its motion model and a closed-loop regression."""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav.errors import ConfigError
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


def test_motion_model_across_velocity_narrowing_monte_carlo():
    """cross_ratio r: the velocity random walk with across-velocity spreads scaled by r.

    Sampled: initial velocity and per-step changes with standard deviations (σ, rσ)
    along / across the person's velocity, position moved with the new velocity each
    step. The model's covariances must match the samples' (Monte Carlo), be the
    isotropic ones along the velocity, and ``pos² + r²(σ² − pos²)`` across it.
    """
    mm = CrowdMotionModel(start_vel_std=None, cross_ratio=0.3, cross_speeds=(0.4, 0.8))
    iso = CrowdMotionModel(start_vel_std=None)
    dt, n = 0.25, 10
    heading = np.deg2rad(35.0)
    u = np.array([np.cos(heading), np.sin(heading)])
    perp = np.array([-u[1], u[0]])
    speeds = (1.2, 0.6, 0.2)  # ratio 0.3, halfway (0.65), isotropic (1)
    pos = [[0.0, 0.0], [5.0, 0.0], [-5.0, 0.0]]
    obs = _observation(pos, [s * u for s in speeds])
    pred, ref = mm(obs, n, dt), iso(obs, n, dt)
    np.testing.assert_allclose(mm.cross_ratios(np.array(speeds)), [0.3, 0.65, 1.0])
    rng = np.random.default_rng(7)
    samples = 40000
    for j, (s, r) in enumerate(zip(speeds, (0.3, 0.65, 1.0), strict=True)):

        def draw(std: float, shape: tuple[int, ...], r: float = r) -> np.ndarray:
            a = rng.normal(0.0, std, shape)
            c = rng.normal(0.0, r * std, shape)
            return a[..., None] * u + c[..., None] * perp

        p = np.asarray(pos[j]) + rng.normal(0.0, mm.pos_std, (samples, 2))
        v = s * u + draw(mm.vel_std, (samples,))
        for ell in range(1, n + 1):
            v = v + draw(mm.accel_std, (samples,))
            p = p + dt * v
            if ell in (3, n):
                cov = np.cov((p - pred.means[j, ell]).T)
                want = pred.covariances[j, ell]
                d = np.sqrt(np.diag(want))
                # the sample covariance's standard error per entry, 5 of them
                tol = 5.0 * np.sqrt((np.outer(d, d) ** 2 + want**2) / samples)
                assert np.all(np.abs(cov - want) <= tol), (cov, want)
        c_mm, c_iso = pred.covariances[j], ref.covariances[j]
        along = np.einsum("i,kij,j->k", u, c_mm, u)
        across = np.einsum("i,kij,j->k", perp, c_mm, perp)
        np.testing.assert_allclose(along, c_iso[:, 0, 0], rtol=1e-12)
        expect = mm.pos_std**2 + r**2 * (c_iso[:, 0, 0] - mm.pos_std**2)
        np.testing.assert_allclose(across, expect, rtol=1e-12)
        np.testing.assert_allclose(pred.means[j], ref.means[j])
    # a standing person is not narrowed (no direction), and the default is isotropic
    standing = _observation([[1.0, 1.0]], [[0.0, 0.0]])
    np.testing.assert_allclose(mm(standing, n, dt).covariances, iso(standing, n, dt).covariances)
    with pytest.raises(ConfigError, match="cross_ratio"):
        CrowdMotionModel(cross_ratio=1.5)
    with pytest.raises(ConfigError, match="cross_speeds"):
        CrowdMotionModel(cross_speeds=(0.9, 0.5))


def test_sqp_policy_wall_scenes_narrow_across():
    """The SQP policy's default prediction: isotropic in open crowds, narrowed on wall scenes."""
    pytest.importorskip("sqpnav.planner")
    from sqpnav.sim.adapters import WALL_CROSS_RATIO

    assert make_policy("sqp", get_scenario("circle_crossing")).predictor.cross_ratio == 1.0
    for name in ("hallway", "office"):
        pol = make_policy("sqp", get_scenario(name))
        assert pol.predictor.cross_ratio == WALL_CROSS_RATIO
        reactive = make_policy("sqp", get_scenario(name), {"reactive": "plan"})
        assert reactive.predictor.base.cross_ratio == WALL_CROSS_RATIO  # ReactiveCrowdModel
        assert make_policy("deterministic", get_scenario(name)).predictor.cross_ratio < 1.0
    opts = {"motion_model": "sensing", "reactive": False}
    assert make_policy("sqp", get_scenario("hallway"), opts).predictor is None
    sensing = make_policy("sqp", get_scenario("hallway"), {"motion_model": "sensing"})
    assert sensing.predictor is None
    opts = {"motion_model": "sensing", "reactive": "plan"}
    sensing_reactive = make_policy("sqp", get_scenario("hallway"), opts)
    assert not isinstance(sensing_reactive.predictor.base, CrowdMotionModel)  # the observation's


def test_sqp_policy_motion_model_options():
    pytest.importorskip("sqpnav.planner")
    sc = get_scenario("circle_crossing")
    assert isinstance(make_policy("sqp", sc).predictor, CrowdMotionModel)
    assert make_policy("sqp", sc, {"motion_model": "sensing"}).predictor is None


def test_motion_model_still_pos_std_only_changes_standing_people():
    """still_pos_std: a standing person's initial position spread; walkers keep pos_std."""
    kw = {"accel_std": 0.1, "pos_std": 0.05, "vel_std": 0.1, "still_std": 0.01}
    base, tight = CrowdMotionModel(**kw), CrowdMotionModel(**kw, still_pos_std=0.02)
    dt, n = 0.25, 10
    obs = _observation([[1.0, 0.0], [3.0, 3.0]], [[1.0, 0.0], [0.0, 0.0]])
    a, b = base(obs, n, dt), tight(obs, n, dt)
    ell = np.arange(n + 1)
    stand = 0.02**2 + (ell * dt * 0.01) ** 2 + dt**2 * 0.01**2 * np.cumsum(ell**2)
    np.testing.assert_allclose(b.covariances[1, :, 0, 0], stand, rtol=1e-12)
    np.testing.assert_allclose(b.covariances[1, :, 1, 1], stand, rtol=1e-12)
    np.testing.assert_array_equal(b.covariances[0], a.covariances[0])  # the walker
    np.testing.assert_array_equal(b.means, a.means)
    # at step 0 nobody counts as standing: pos_std for all
    first = tight(_observation([[3.0, 3.0]], [[0.0, 0.0]], step=0), n, dt)
    assert first.covariances[0, 0, 0, 0] == pytest.approx(0.05**2)
    with pytest.raises(ConfigError, match="still_pos_std"):
        CrowdMotionModel(still_pos_std=-0.01)
