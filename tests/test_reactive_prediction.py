"""Interaction-aware prediction (sqpnav.prediction.reactive, sqpnav.sim.reactive).

The avoidance feature against brute-force geometry, the online gain estimator on synthetic
reactive and non-reactive people and on recorded ETH/UCY people (who cannot see a robot),
the deflected prediction's mean and covariance, and reset() == a fresh predictor.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from sqpnav.errors import ConfigError, InputError
from sqpnav.prediction import GaussianPrediction
from sqpnav.prediction.reactive import (
    AvoidanceModel,
    ReactivityEstimator,
    deflect,
    deflection,
)
from sqpnav.sim.reactive import ReactiveCrowdModel, robot_path

TAU = 5.0
DT = 0.25


def _min_distance(d: np.ndarray, rv: np.ndarray, tau: float) -> float:
    """Brute force: min over t in [0, tau] of |d - t rv| (robot relative to the person)."""
    t = np.linspace(0.0, tau, 4001)[:, None]
    return float(np.min(np.hypot(*(d - t * rv).T)))


def test_feature_is_zero_outside_and_reaches_the_boundary_inside():
    rng = np.random.default_rng(0)
    model = AvoidanceModel(TAU)
    r = 0.6
    inside_seen = 0
    for _ in range(600):
        p = rng.uniform(-4, 4, 2)
        v = rng.uniform(-1.2, 1.2, 2)
        q = rng.uniform(-4, 4, 2)
        w = rng.uniform(-1.2, 1.2, 2)
        d, rv = q - p, v - w
        if np.hypot(*d) < r + 0.05:
            continue
        u = model.feature(p, v, q, w, r, DT)
        md = _min_distance(d, rv, TAU)
        if md >= r + 1e-3:
            assert np.allclose(u, 0.0)
            continue
        if md > r - 1e-3:
            continue  # on the boundary: either answer
        inside_seen += 1
        # the changed relative velocity is on the velocity obstacle's boundary ...
        assert _min_distance(d, rv + u, TAU) == pytest.approx(r, abs=2e-3)
        # ... and no shorter change leaves it (directions sampled)
        n = np.linalg.norm(u)
        ang = np.linspace(0, 2 * np.pi, 360, endpoint=False)
        shorter = 0.97 * n * np.stack([np.cos(ang), np.sin(ang)], 1)
        assert all(_min_distance(d, rv + s, TAU) < r for s in shorter[::9])
    assert inside_seen > 30


def test_feature_when_overlapping_pushes_apart_within_one_step():
    model = AvoidanceModel(TAU)
    u = model.feature([0.0, 0.0], [0.0, 0.0], [0.3, 0.0], [0.0, 0.0], 0.6, DT)
    # the person moves away from the robot (along -x) by the overlap 0.3 m in one step
    assert u[0] == pytest.approx(-0.3 / DT)
    assert u[1] == pytest.approx(0.0, abs=1e-12)


def _simulate(gain: float, seed: int, steps: int = 400, noise: float = 0.03):
    """People walking past a robot, changing velocity by gain·u + noise each step.

    A person who has passed the robot's beat starts again at the far end (a new conflict).
    """
    rng = np.random.default_rng(seed)
    model = AvoidanceModel(TAU)
    m = 6
    pos = np.column_stack([rng.uniform(4, 12, m), rng.uniform(-0.8, 0.8, m)])
    vel = np.column_stack([-rng.uniform(0.6, 1.1, m), np.zeros(m)])
    robot = np.array([-2.0, 0.0])
    rvel = np.array([0.8, 0.0])
    radii = np.full(m, 0.6)
    frames = []
    for _ in range(steps):
        frames.append((pos.copy(), vel.copy(), robot.copy(), rvel.copy()))
        u = model.feature(pos, vel, robot, rvel, radii, DT)
        vel = vel + gain * u + rng.normal(0.0, noise, (m, 2))
        pos = pos + vel * DT
        gone = pos[:, 0] < -5.0
        pos[gone] = np.column_stack([np.full(gone.sum(), 12.0), rng.uniform(-0.8, 0.8, gone.sum())])
        vel[gone] = np.column_stack([-rng.uniform(0.6, 1.1, gone.sum()), np.zeros(gone.sum())])
        robot = robot + rvel * DT
        if robot[0] > 10:
            rvel = -rvel
        if robot[0] < -4:
            rvel = -rvel
    return frames, radii


@pytest.mark.parametrize("gain", [0.3, 0.5, 0.8])
def test_estimator_recovers_a_known_gain(gain):
    frames, radii = _simulate(gain, seed=int(gain * 10))
    est = ReactivityEstimator(prior_weight=1e-3, population_weight=1e-3)
    ids = np.arange(len(radii))
    for pos, vel, robot, rvel in frames:
        est.update(ids, pos, vel, radii, robot, rvel, DT)
    g, var = est.gains(ids)
    # every person's estimate within 4 of its own standard deviations
    assert np.all(np.abs(g - gain) < 4 * np.sqrt(var))
    assert est.population_gain() == pytest.approx(gain, abs=0.08)


def test_estimator_gives_about_zero_to_people_who_do_not_react():
    frames, radii = _simulate(0.0, seed=3)
    est = ReactivityEstimator()
    ids = np.arange(len(radii))
    for pos, vel, robot, rvel in frames:
        est.update(ids, pos, vel, radii, robot, rvel, DT)
    g, var = est.gains(ids)
    assert est.population_gain() < 0.05
    assert np.all(g < 0.08)
    assert np.all(var > 0)


def test_estimator_without_evidence_is_zero_and_a_gap_breaks_the_pair():
    est = ReactivityEstimator()
    g, _ = est.gains([1, 2])
    assert np.all(g == 0.0)
    # seen once, then absent, then seen again: no (u, dv) pair is formed across the gap
    est.update([1], [[1.0, 0.0]], [[-1.0, 0.0]], [0.6], [0.0, 0.0], [1.0, 0.0], DT)
    est.update([], np.zeros((0, 2)), np.zeros((0, 2)), [], [0.0, 0.0], [1.0, 0.0], DT)
    est.update([1], [[0.5, 0.5]], [[0.0, 1.0]], [0.6], [0.0, 0.0], [1.0, 0.0], DT)
    assert est.gains([1])[0][0] == 0.0


def test_recorded_people_who_cannot_see_a_robot_get_about_zero_gain():
    """ETH/UCY hotel with a virtual robot walking up and down the scene at 1 m/s."""
    from sqpnav.sim.recorded import load_scene

    scene = load_scene("hotel", DT)
    lo, hi = scene.bounds()
    est = ReactivityEstimator()
    robot = lo.copy()
    direction = (hi - lo) / np.linalg.norm(hi - lo)
    rvel = direction * 1.0
    present = scene.present
    n_pairs = 0
    for t in range(min(scene.num_steps, 1200)):
        idx = np.flatnonzero(present[:, t])
        est.update(
            idx,
            scene.positions[idx, t],
            scene.velocities[idx, t],
            np.full(idx.size, 0.6),
            robot,
            rvel,
            DT,
        )
        robot = robot + rvel * DT
        if np.any(robot > hi) or np.any(robot < lo):
            rvel = -rvel
        n_pairs += idx.size
    sff = sum(t.sff for t in est._tracks.values())
    assert sff > 1.0  # the virtual robot did come into conflict with people
    assert est.population_gain() < 0.1


def _prediction(m: int, n: int) -> GaussianPrediction:
    rng = np.random.default_rng(1)
    p0 = rng.uniform(-3, 3, (m, 2))
    v0 = rng.uniform(-1, 1, (m, 2))
    means = p0[:, None] + np.arange(n + 1)[None, :, None] * DT * v0[:, None]
    covs = np.broadcast_to(0.05 * np.eye(2), (m, n + 1, 2, 2)).copy()
    return GaussianPrediction(means, covs, np.full(m, 0.3))


def test_deflection_is_zero_at_zero_gain_and_matches_the_stage_recursion():
    pred = _prediction(3, 10)
    model = AvoidanceModel(TAU)
    vel = np.gradient(pred.means, DT, axis=1)
    path = np.column_stack([np.linspace(-2, 2, 11), np.zeros(11)])
    pvel = np.tile([1.6, 0.0], (11, 1))
    radii = np.full(3, 0.6)
    assert np.allclose(deflection(model, pred.means, vel, path, pvel, radii, np.zeros(3), DT), 0)
    g = np.array([0.5, 0.2, 1.0])
    out = deflection(model, pred.means, vel, path, pvel, radii, g, DT)
    # the recursion written per person, per stage
    for j in range(3):
        dp, dv = np.zeros(2), np.zeros(2)
        for k in range(10):
            u = model.feature(pred.means[j, k] + dp, vel[j, k] + dv, path[k], pvel[k], 0.6, DT)
            dv = dv + g[j] * u
            dp = dp + dv * DT
            assert np.allclose(out[j, k + 1], dp)


def test_a_fully_reactive_person_ends_up_clear_of_the_robot_path():
    """Head-on, slightly offset: with g = 1 the deflected mean keeps >= R from the robot."""
    model = AvoidanceModel(TAU)
    n = 20
    t = np.arange(n + 1) * DT
    means = np.column_stack([4.0 - 1.0 * t, np.full(n + 1, 0.1)])[None]
    vel = np.tile([-1.0, 0.0], (1, n + 1, 1))
    path = np.column_stack([-1.0 + 1.0 * t, np.zeros(n + 1)])
    pvel = np.tile([1.0, 0.0], (n + 1, 1))
    out = deflection(model, means, vel, path, pvel, [0.6], [1.0], DT)
    gap = np.hypot(*(means[0] + out[0] - path).T)
    assert np.min(np.hypot(*(means[0] - path).T)) < 0.2  # undeflected: collision
    assert np.min(gap) > 0.6 - 0.05
    assert out[0, -1, 1] > 0  # the person steps to the side it was already on


def test_deflect_mean_and_covariance_and_inputs_untouched():
    pred = _prediction(2, 5)
    m0, c0 = pred.means.copy(), pred.covariances.copy()
    rng = np.random.default_rng(4)
    shift = rng.normal(0, 0.2, (2, 6, 2))
    shift[:, 0] = 0
    g = np.array([0.4, 0.0])
    var = np.array([0.04, 0.3])
    out = deflect(pred, shift, g, var)
    assert np.allclose(out.means, m0 + shift)
    # person 0: var/g^2 = 0.25 of the deflection's outer product; person 1 (g = 0): unchanged
    outer = shift[0][..., :, None] * shift[0][..., None, :]
    assert np.allclose(out.covariances[0], c0[0] + 0.25 * outer)
    assert np.allclose(out.covariances[1], c0[1])
    assert np.array_equal(pred.means, m0) and np.array_equal(pred.covariances, c0)
    # capped at the deflection itself
    big = deflect(pred, shift, g, np.array([10.0, 0.0]))
    assert np.allclose(big.covariances[0], c0[0] + outer)
    # Monte Carlo of the secant model: g ~ N(0.4, 0.04), displacement (g/0.4)·shift
    gs = rng.normal(0.4, 0.2, 200000)
    samples = (gs / 0.4)[:, None] * shift[0, 3][None]
    assert np.allclose(np.cov(samples.T), 0.25 * outer[3], atol=2e-4)


def test_bad_inputs_are_named():
    pred = _prediction(2, 5)
    with pytest.raises(InputError, match="displacement"):
        deflect(pred, np.zeros((2, 4, 2)), [0.1, 0.1], [0.0, 0.0])
    with pytest.raises(InputError, match="gains"):
        deflect(pred, np.zeros((2, 6, 2)), [-0.1, 0.1], [0.0, 0.0])
    with pytest.raises(ConfigError, match="reactive.time_horizon"):
        AvoidanceModel(0.0)
    with pytest.raises(ConfigError, match="reactive.prior_weight"):
        ReactivityEstimator(prior_weight=-1.0)


def test_robot_path_shifts_the_previous_plan_by_one_stage():
    plan = np.column_stack([np.arange(6) * 0.25, np.zeros(6), np.zeros(6)])
    path, vel = robot_path(plan, np.array([0.3, 0.0]), np.array([1.0, 0.0]), 5, DT)
    assert path.shape == (6, 2)
    assert np.allclose(path[0], [0.3, 0.0])
    assert np.allclose(path[1:5, 0], plan[2:6, 0])
    assert path[5, 0] == pytest.approx(plan[5, 0] + 0.25)
    assert np.allclose(vel[1:, 0], 1.0)
    path2, _vel2 = robot_path(None, np.array([1.0, 2.0]), np.array([0.0, 0.5]), 3, DT)
    assert np.allclose(path2[:, 1], 2.0 + 0.5 * DT * np.arange(4))


class _Obs:
    def __init__(self, step, pos, vel, robot):
        self.step = step
        self.dt = DT
        self.human_positions = pos
        self.human_velocities = vel
        self.human_radii = np.full(len(pos), 0.3)
        self.human_ids = np.arange(len(pos))
        self.robot_radius = 0.3
        self.robot_state = np.array([robot[0], robot[1], 0.0])
        self.robot_velocity = np.array([1.0, 0.0])


def _base(obs, horizon, dt):
    p = np.asarray(obs.human_positions)
    v = np.asarray(obs.human_velocities)
    means = p[:, None] + np.arange(horizon + 1)[None, :, None] * dt * v[:, None]
    covs = np.broadcast_to(0.01 * np.eye(2), (*means.shape, 2)).copy()
    return GaussianPrediction(means, covs, obs.human_radii)


def _episode(model: ReactiveCrowdModel):
    frames, _ = _simulate(0.5, seed=7, steps=80)
    out = []
    for k, (pos, vel, robot, _rv) in enumerate(frames):
        pred = model(_Obs(k, pos, vel, robot), 10, DT)
        out.append((pred.means.copy(), pred.covariances.copy()))
        model.observe_plan(np.column_stack([robot[0] + np.arange(11) * 0.25, np.zeros(11)]))
    return out


def test_reset_gives_a_fresh_model_and_reactive_people_are_deflected():
    used = ReactiveCrowdModel(_base)
    first = _episode(used)
    used.reset()
    again = _episode(used)
    fresh = _episode(ReactiveCrowdModel(_base))
    for a, b, c in zip(first, again, fresh, strict=True):
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[0], c[0])
        assert np.array_equal(a[1], b[1])
    assert used.estimator.population_gain() > 0.1
    base_last = _base(_Obs(0, *_simulate(0.5, seed=7, steps=80)[0][-1][:2], [0, 0]), 10, DT)
    assert not np.allclose(first[-1][0], base_last.means) or np.all(used.last_gains == 0)


def test_conditioned_on_the_reference_people_avoid_where_the_robot_means_to_go():
    """A person heading along the robot's reference is deflected; along its plan, not."""
    person = (np.array([[3.0, 0.05]]), np.array([[-0.8, 0.0]]))
    n = 10
    stop_plan = np.tile([-3.0, 0.0, 0.0], (n + 1, 1))  # the previous plan: wait far away
    go = np.column_stack([-3.0 + np.arange(1, n + 1) * 0.25, np.zeros(n)])
    est = ReactivityEstimator()
    # evidence for a gain of about 0.5: a synthetic reactive population
    frames, radii = _simulate(0.5, seed=11)
    for pos, vel, robot, rvel in frames:
        est.update(np.arange(6) + 10, pos, vel, radii, robot, rvel, DT)
    for mode, expect_shift in (("plan", False), ("reference", True)):
        model = ReactiveCrowdModel(_base, est, conditioned_on=mode)
        model.observe_plan(stop_plan)
        model.observe_reference(go)
        obs = _Obs(5, *person, [-3.0, 0.0])
        obs.robot_velocity = np.array([0.0, 0.0])
        shift = model(obs, n, DT).means - _base(obs, n, DT).means
        moved = float(np.max(np.abs(shift)))
        assert (moved > 0.05) == expect_shift, (mode, moved)
    with pytest.raises(ConfigError, match="conditioned_on"):
        ReactiveCrowdModel(_base, conditioned_on="intent")


def test_the_reactive_prediction_is_an_option_and_off_by_default_everywhere():
    from sqpnav.sim import get_scenario, make_policy
    from sqpnav.sim.adapters import WALL_REACTIVE

    assert WALL_REACTIVE is False  # lost on the benchmark episodes: docs/walls.md, session 12
    wall: Any = make_policy("sqp", get_scenario("hallway"))
    assert not isinstance(wall.predictor, ReactiveCrowdModel)
    on: Any = make_policy("sqp", get_scenario("hallway"), {"reactive": "plan"})
    assert isinstance(on.predictor, ReactiveCrowdModel)
    assert on.predictor.conditioned_on == "plan"
    for name in ("circle_crossing", "square_crossing"):
        policy: Any = make_policy("sqp", get_scenario(name))
        assert not isinstance(policy.predictor, ReactiveCrowdModel)
    det: Any = make_policy("deterministic", get_scenario("hallway"))
    assert not isinstance(det.predictor, ReactiveCrowdModel)
    with pytest.raises(ConfigError, match="reactive"):
        make_policy("sqp", get_scenario("hallway"), {"reactive": "always"})
