"""The vectorized sampling MPC baseline on the demo scenario (docs/references.md).

The reference below is an independent, deliberately plain loop
implementation of that sampling MPC (loops and the math module only):
one-step track prediction before each evaluation, constant-control unicycle
rollout with its angle wrap, goal + control + squared chance-penalty
cost with its eps terms and z table (all restated in docs/references.md).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sqpnav import GaussianPrediction
from sqpnav.baselines.sampling import (
    SamplingConfig,
    SamplingMPCPlanner,
    control_grid,
    rollout_constant_controls,
    tabulated_z_value,
    track_covariance_prediction,
    wrap_angle,
)
from sqpnav.errors import ConfigError, InputError

# ---------------------------------------------------------------- reference (loops, math)

Z_REF = {
    0.1: 1.281551565545,
    0.05: 1.644853626951,
    0.02: 2.053748910631,
    0.01: 2.326347874041,
    0.005: 2.575829303549,
    0.001: 3.090232306168,
}


def ref_z(delta):
    if delta in Z_REF:
        return Z_REF[delta]
    keys = sorted(Z_REF)
    d = min(max(delta, keys[0]), keys[-1])
    lo = keys[0]
    hi = keys[-1]
    for k in keys:
        if k <= d:
            lo = k
    for k in reversed(keys):
        if k >= d:
            hi = k
    if lo == hi:
        return Z_REF[lo]
    t = (math.log10(d) - math.log10(lo)) / (math.log10(hi) - math.log10(lo))
    return (1 - t) * Z_REF[lo] + t * Z_REF[hi]


def ref_wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def ref_track(px, py, vx, vy, pos_sigma, vel_sigma, radius):
    mean = [px, py, vx, vy]
    cov = [[0.0] * 4 for _ in range(4)]
    cov[0][0] = cov[1][1] = pos_sigma**2
    cov[2][2] = cov[3][3] = vel_sigma**2
    return {"mean": mean, "cov": cov, "r": radius}


def ref_predict(track, dt, q_pos=0.05, q_vel=0.2):
    F = [[1.0, 0.0, dt, 0.0], [0.0, 1.0, 0.0, dt], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    Q = [q_pos**2, q_pos**2, q_vel**2, q_vel**2]
    m = track["mean"]
    P = track["cov"]
    new_m = [sum(F[i][j] * m[j] for j in range(4)) for i in range(4)]
    FP = [[sum(F[i][k] * P[k][j] for k in range(4)) for j in range(4)] for i in range(4)]
    new_P = [[sum(FP[i][k] * F[j][k] for k in range(4)) for j in range(4)] for i in range(4)]
    for i in range(4):
        new_P[i][i] += Q[i]
    return {"mean": new_m, "cov": new_P, "r": track["r"]}


def ref_penalty(px, py, track, r_safe, delta, eps=1e-9):
    mx = px - track["mean"][0]
    my = py - track["mean"][1]
    dist = math.sqrt(mx * mx + my * my) + eps
    nx, ny = mx / dist, my / dist
    S = track["cov"]
    s2 = nx * (S[0][0] * nx + S[0][1] * ny) + ny * (S[1][0] * nx + S[1][1] * ny)
    s = math.sqrt(max(s2, 0.0) + eps)
    viol = max(0.0, ref_z(delta) * s - (dist - r_safe))
    return viol * viol


def ref_rollout_cost(x0, v, w, goal, tracks0, dt, n_steps, delta, robot_radius):
    x, y, th = x0
    tracks = [dict(t) for t in tracks0]
    cost = 0.0
    for _ in range(n_steps):
        tracks = [ref_predict(t, dt) for t in tracks]
        x, y, th = x + dt * v * math.cos(th), y + dt * v * math.sin(th), ref_wrap(th + dt * w)
        cost += 1.0 * ((x - goal[0]) ** 2 + (y - goal[1]) ** 2)
        cost += 0.05 * (v * v + w * w)
        risk = 0.0
        for t in tracks:
            risk += ref_penalty(x, y, t, robot_radius + t["r"], delta)
        cost += 10.0 * risk
    return cost


def ref_plan(x0, goal, tracks, dt, n_steps, v_range, w_range, n_v, n_w, delta, robot_radius):
    best = None
    best_j = float("inf")
    for i in range(n_v):
        v = v_range[0] + (v_range[1] - v_range[0]) * (i / (n_v - 1))
        for j in range(n_w):
            w = w_range[0] + (w_range[1] - w_range[0]) * (j / (n_w - 1))
            cost = ref_rollout_cost(x0, v, w, goal, tracks, dt, n_steps, delta, robot_radius)
            if cost < best_j:
                best_j = cost
                best = (v, w)
    return best, best_j


# ------------------------------------------------- the demo scenario (``sqpnav demo``)

DEMO_TRACKS = [(3.0, 1.0, 0.0, -0.6), (4.0, -1.2, 0.0, 0.7)]
POS_SIGMA, VEL_SIGMA, OBS_R = 0.15, 0.3, 0.35


def demo_prediction(horizon=25, dt=0.1):
    states = np.array(DEMO_TRACKS)
    covs = np.stack([np.diag([POS_SIGMA**2, POS_SIGMA**2, VEL_SIGMA**2, VEL_SIGMA**2])] * 2)
    return track_covariance_prediction(states, covs, [OBS_R, OBS_R], horizon, dt)


@pytest.fixture(scope="module")
def reference():
    tracks = [ref_track(*t, POS_SIGMA, VEL_SIGMA, OBS_R) for t in DEMO_TRACKS]
    return ref_plan(
        (0.0, 0.0, 0.0), (6.0, 0.0), tracks, 0.1, 25, (0.0, 1.2), (-1.8, 1.8), 13, 31, 0.01, 0.25
    )


def test_corridor_demo_reproduced(reference):
    (v_ref, w_ref), j_ref = reference
    # The published result of this demo (docs/references.md).
    assert v_ref == pytest.approx(1.2, abs=1e-12)
    assert w_ref == pytest.approx(1.08, abs=1e-12)
    assert j_ref == pytest.approx(760.41, abs=0.005)

    planner = SamplingMPCPlanner(SamplingConfig())
    res = planner.plan(np.zeros(3), np.array([6.0, 0.0]), demo_prediction())
    assert res.status.value == "solved"
    np.testing.assert_allclose(res.control, [v_ref, w_ref], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res.control, [1.2, 1.08], rtol=1e-9)
    assert res.cost == pytest.approx(j_ref, rel=1e-9)
    assert res.cost == pytest.approx(760.41, rel=1e-5)
    assert res.states.shape == (26, 3)


def test_every_candidate_cost_matches_loop_reference():
    cfg = SamplingConfig(n_v=4, n_w=7)
    planner = SamplingMPCPlanner(cfg)
    res = planner.plan(np.array([0.3, -0.2, 0.4]), np.array([6.0, 0.5]), demo_prediction())
    tracks = [ref_track(*t, POS_SIGMA, VEL_SIGMA, OBS_R) for t in DEMO_TRACKS]
    for idx, (v, w) in enumerate(planner.candidates):
        j = ref_rollout_cost((0.3, -0.2, 0.4), v, w, (6.0, 0.5), tracks, 0.1, 25, 0.01, 0.25)
        assert res.costs[idx] == pytest.approx(j, rel=1e-9)


def test_rollout_matches_sequential_wrap():
    controls = np.array([[1.0, 3.0], [0.5, -2.0]])
    out = rollout_constant_controls(np.array([0.0, 0.0, 3.0]), controls, 0.25, 12)
    for c, (v, w) in enumerate(controls):
        x, y, th = 0.0, 0.0, 3.0
        for k in range(12):
            x, y, th = (
                x + 0.25 * v * math.cos(th),
                y + 0.25 * v * math.sin(th),
                ref_wrap(th + 0.25 * w),
            )
            assert out[c, k + 1, 0] == pytest.approx(x, abs=1e-12)
            assert out[c, k + 1, 1] == pytest.approx(y, abs=1e-12)
            assert out[c, k + 1, 2] == pytest.approx(th, abs=1e-9)
    assert np.all(out[..., 2] >= -np.pi) and np.all(out[..., 2] < np.pi)


@pytest.mark.parametrize("delta", [0.1, 0.05, 0.01, 0.001, 0.03, 0.007, 0.5, 1e-5])
def test_z_table_semantics(delta):
    assert tabulated_z_value(delta) == pytest.approx(ref_z(delta), rel=1e-15)


def test_z_interpolation_is_log_linear_and_clamped():
    assert tabulated_z_value(0.5) == tabulated_z_value(0.1)
    assert tabulated_z_value(1e-6) == tabulated_z_value(0.001)
    mid = math.sqrt(0.01 * 0.02)  # halfway in log10 between 0.01 and 0.02
    assert tabulated_z_value(mid) == pytest.approx(
        0.5 * (2.326347874041 + 2.053748910631), rel=1e-12
    )


def test_wrap_angle_range():
    a = np.array([-np.pi, np.pi, 3 * np.pi, -0.1, 7.0])
    w = wrap_angle(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)


def test_grid_order_is_v_outer_w_inner():
    g = control_grid((0.0, 1.0), (-1.0, 1.0), 2, 3)
    np.testing.assert_allclose(g, [[0, -1], [0, 0], [0, 1], [1, -1], [1, 0], [1, 1]])


def test_no_obstacles_and_errors():
    planner = SamplingMPCPlanner(SamplingConfig(horizon=5, n_v=3, n_w=5))
    res = planner.plan(np.zeros(3), np.array([1.0, 0.0]), GaussianPrediction.empty(5))
    assert res.control.shape == (2,)
    with pytest.raises(InputError, match="prediction covers 5 steps"):
        SamplingMPCPlanner(SamplingConfig(horizon=6)).plan(
            np.zeros(3), np.zeros(2), GaussianPrediction.empty(5)
        )
    with pytest.raises(InputError, match="state"):
        planner.plan(np.zeros(2), np.zeros(2), GaussianPrediction.empty(5))
    with pytest.raises(ConfigError, match="delta must be in"):
        SamplingConfig(delta=1.5)
    with pytest.raises(ConfigError, match="n_v"):
        SamplingConfig(n_v=0)
