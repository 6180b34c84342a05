"""Dynamics models: exact Jacobians against finite differences, closed forms, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sqpnav.config import PlannerConfig
from sqpnav.errors import ConfigError
from sqpnav.models import (
    MODELS,
    AccelerationUnicycle,
    ArcUnicycle,
    DynamicsModel,
    Holonomic,
    RotateThenMoveUnicycle,
    Unicycle,
    check_model,
    make_model,
    speed_polygon,
    wrap_angle,
)
from sqpnav.models.arc import sinc, sinc_derivative

ALL = [
    Unicycle(),
    RotateThenMoveUnicycle(),
    ArcUnicycle(),
    Holonomic(),
    AccelerationUnicycle(),
    AccelerationUnicycle(Unicycle()),
    AccelerationUnicycle(ArcUnicycle()),
]
IDS = [repr(m) for m in ALL]


def _sample(m, rng, n):
    x = rng.normal(size=(n, m.nx)) * 2.0
    u = rng.normal(size=(n, m.nu))
    return x, u


def _fd_jacobians(m, x, u, dt, h=1e-6):
    A = np.empty((x.shape[0], m.nx, m.nx))
    B = np.empty((x.shape[0], m.nx, m.nu))
    for i in range(m.nx):
        e = np.zeros(m.nx)
        e[i] = h
        A[:, :, i] = (m.step(x + e, u, dt) - m.step(x - e, u, dt)) / (2 * h)
    for i in range(m.nu):
        e = np.zeros(m.nu)
        e[i] = h
        B[:, :, i] = (m.step(x, u + e, dt) - m.step(x, u - e, dt)) / (2 * h)
    return A, B


@pytest.mark.parametrize("m", ALL, ids=IDS)
@pytest.mark.parametrize("seed", range(4))
def test_jacobians_match_central_differences(m, seed):
    rng = np.random.default_rng(seed)
    dt = rng.uniform(0.05, 0.5)
    x, u = _sample(m, rng, 9)
    A, B = m.jacobians(x, u, dt)
    A_fd, B_fd = _fd_jacobians(m, x, u, dt)
    np.testing.assert_allclose(A, A_fd, atol=1e-8)
    np.testing.assert_allclose(B, B_fd, atol=1e-8)


@pytest.mark.parametrize("m", ALL, ids=IDS)
def test_sparsity_pattern_covers_all_nonzeros(m):
    rng = np.random.default_rng(0)
    x, u = _sample(m, rng, 50)
    A, B = m.jacobians(x, u, 0.2)
    a_mask = np.zeros((m.nx, m.nx), bool)
    for r, c in m.a_pattern():
        a_mask[r, c] = True
    b_mask = np.zeros((m.nx, m.nu), bool)
    for r, c in m.b_pattern():
        b_mask[r, c] = True
    assert np.all(A[:, ~a_mask] == 0) and np.all(B[:, ~b_mask] == 0)
    assert len(set(m.a_pattern())) == len(m.a_pattern())  # no duplicate entries


@pytest.mark.parametrize("m", ALL, ids=IDS)
def test_rollout_equals_step_recursion_and_protocol(m):
    assert isinstance(m, DynamicsModel)
    check_model(m, PlannerConfig())
    rng = np.random.default_rng(3)
    x0 = rng.normal(size=(4, m.nx))
    U = rng.normal(size=(4, 12, m.nu))
    X = m.rollout(x0, U, 0.15)
    assert X.shape == (4, 13, m.nx)
    x = x0
    for k in range(12):
        np.testing.assert_allclose(X[:, k], x, atol=1e-12)
        x = m.step(x, U[:, k], 0.15)
    np.testing.assert_allclose(X[:, 12], x, atol=1e-12)


def test_unicycle_jacobians_closed_form():
    m = Unicycle()
    dt, th, v = 0.1, 0.7, 1.3
    A, B = m.jacobians(np.array([1.0, 2.0, th]), np.array([v, 0.4]), dt)
    A_ref = np.array([[1, 0, -dt * v * np.sin(th)], [0, 1, dt * v * np.cos(th)], [0, 0, 1]])
    B_ref = np.array([[dt * np.cos(th), 0], [dt * np.sin(th), 0], [0, dt]])
    np.testing.assert_allclose(A, A_ref)
    np.testing.assert_allclose(B, B_ref)


def test_move_then_turn_versus_rotate_then_move():
    """A quarter turn in one step: sqpnav's unicycle moves along x, CrowdNav's along y."""
    dt = 0.25
    u = np.array([1.0, (math.pi / 2) / dt])
    x0 = np.array([0.0, 0.0, 0.0])
    np.testing.assert_allclose(Unicycle().step(x0, u, dt), [dt, 0.0, math.pi / 2], atol=1e-15)
    np.testing.assert_allclose(
        RotateThenMoveUnicycle().step(x0, u, dt), [0.0, dt, math.pi / 2], atol=1e-15
    )


def test_rotate_then_move_is_crowdnav_action_rot():
    """CrowdNav's ActionRot(v, r): θ' = θ + r, p' = p + dt·v·(cos θ', sin θ'), with r = ω·dt."""
    rng = np.random.default_rng(5)
    m = RotateThenMoveUnicycle()
    for _ in range(20):
        px, py, th = rng.normal(size=3)
        v, r = rng.uniform(0, 1), rng.uniform(-math.pi / 4, math.pi / 4)
        dt = 0.25
        theta = th + r
        ref = [px + math.cos(theta) * v * dt, py + math.sin(theta) * v * dt, theta]
        np.testing.assert_allclose(m.step(np.array([px, py, th]), np.array([v, r / dt]), dt), ref)


def test_arc_stays_on_the_circle_of_constant_controls():
    """Constant v, ω: every arc step lands on the circle of radius v/ω about the centre."""
    m = ArcUnicycle()
    v, w, dt, th0 = 0.8, 1.3, 0.3, 0.4
    x0 = np.array([1.0, -2.0, th0])
    X = m.rollout(x0, np.tile([v, w], (17, 1)), dt)
    R = v / w
    centre = x0[:2] + R * np.array([-math.sin(th0), math.cos(th0)])
    np.testing.assert_allclose(np.linalg.norm(X[:, :2] - centre, axis=1), R, atol=1e-13)
    th = th0 + w * dt * np.arange(18)
    np.testing.assert_allclose(X[:, :2], centre + R * np.stack([np.sin(th), -np.cos(th)], 1))


def test_arc_equals_the_ode_integrated_finely():
    """The arc step is the limit of ever finer rotate-then-move and Euler sub-steps."""
    rng = np.random.default_rng(1)
    arc = ArcUnicycle()
    for _ in range(5):
        x0 = rng.normal(size=3)
        u = np.array([rng.uniform(0, 1.5), rng.uniform(-2, 2)])
        dt = 0.4
        exact = arc.step(x0, u, dt)
        n = 20000
        fine = Unicycle().rollout(x0, np.tile(u, (n, 1)), dt / n)[-1]
        np.testing.assert_allclose(fine, exact, atol=5e-5)


@pytest.mark.parametrize("w", [0.0, 1e-300, 1e-12, 1e-6, 1e-3, 0.00999, 0.01001, -0.5])
def test_arc_small_turn_rate_is_finite_and_continuous(w):
    """ω → 0: no division by zero; the straight line at ω = 0; Jacobians against FD."""
    m = ArcUnicycle()
    dt = 2.0  # φ = ω·dt/2 = ω: exercises both sides of the series threshold
    x = np.array([[0.3, -0.2, 0.9]])
    u = np.array([[1.1, w]])
    nxt = m.step(x, u, dt)
    A, B = m.jacobians(x, u, dt)
    assert np.all(np.isfinite(nxt)) and np.all(np.isfinite(A)) and np.all(np.isfinite(B))
    if w == 0.0:
        np.testing.assert_array_equal(nxt, Unicycle().step(x, u, dt))
    A_fd, B_fd = _fd_jacobians(m, x, u, dt, h=1e-6)
    np.testing.assert_allclose(A, A_fd, atol=1e-8)
    np.testing.assert_allclose(B, B_fd, atol=1e-8)
    # the ω-derivative at ω → 0 is the rotate-by-half-step value dt²·v/2·(−sin θ, cos θ)
    if abs(w) < 1e-6:
        ref = 0.5 * dt * dt * 1.1 * np.array([-math.sin(0.9), math.cos(0.9)])
        np.testing.assert_allclose(B[0, :2, 1], ref, atol=1e-9)


def test_sinc_derivative_series_matches_closed_form_and_limit():
    phi = np.array([0.0, 1e-8, 0.005, 0.0099999, 0.0100001, 0.3, -2.0])
    d = sinc_derivative(phi)
    # closed form in extended precision where it is accurate
    ref = np.array(
        [(p * math.cos(p) - math.sin(p)) / (p * p) if abs(p) > 1e-3 else -p / 3 for p in phi]
    )
    np.testing.assert_allclose(d, ref, rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(sinc(phi), [math.sin(p) / p if p else 1.0 for p in phi])


def test_holonomic_speed_polygon_is_an_inner_approximation():
    G, h = speed_polygon(1.3, 16)
    rng = np.random.default_rng(0)
    u = rng.uniform(-1.5, 1.5, size=(20000, 2))
    inside = np.all(u @ G.T <= h, axis=1)
    speed = np.linalg.norm(u, axis=1)
    assert np.all(speed[inside] <= 1.3 + 1e-12)  # inner: never above the limit
    assert np.all(inside[speed <= 1.3 * math.cos(math.pi / 16)])  # the inscribed disc is allowed
    ang = 2 * np.pi * np.arange(16) / 16  # vertices on the circle
    verts = 1.3 * np.stack([np.cos(ang), np.sin(ang)], 1)
    assert np.all(verts @ G.T <= h + 1e-12)


def test_holonomic_moves_like_crowdnav_action_xy_and_reads_its_limits():
    m = Holonomic()
    np.testing.assert_allclose(
        m.step(np.array([1.0, 2.0]), np.array([0.5, -0.4]), 0.25), [1.125, 1.9]
    )
    lim = m.limits(PlannerConfig(v_bounds=(0.0, 1.0), a_max=2.0, dt=0.25))
    assert lim.n_polygon == 16 and np.allclose(lim.rate, 0.5) and np.allclose(lim.u_upper, 1.0)
    with pytest.raises(ConfigError, match="v_bounds"):
        m.limits(PlannerConfig(v_bounds=(-1.0, 0.0)))
    with pytest.raises(ConfigError, match="sides"):
        Holonomic(sides=3)


def test_acceleration_model_integrates_velocities_first():
    m = AccelerationUnicycle()
    x0 = np.array([0.0, 0.0, 0.3, 0.5, -0.2])
    U = np.tile([0.4, 0.6], (8, 1))
    X = m.rollout(x0, U, 0.1)
    k = np.arange(9)
    np.testing.assert_allclose(X[:, 3], 0.5 + 0.04 * k)
    np.testing.assert_allclose(X[:, 4], -0.2 + 0.06 * k)
    # the pose is the base model driven by the new velocities
    np.testing.assert_allclose(X[:, :3], RotateThenMoveUnicycle().rollout(x0[:3], X[1:, 3:], 0.1))
    lim = m.limits(PlannerConfig(a_max=2.0, alpha_max=6.0, v_bounds=(0.0, 1.0)))
    np.testing.assert_allclose(lim.u_upper, [2.0, 6.0])
    np.testing.assert_allclose(lim.x_upper[3:], [1.0, 1.8])
    assert m.integrators == ((3, 0), (4, 1))


def _states_within(m, x0, U, lim, dt, tol=1e-12):
    X = m.rollout(x0, U, dt)
    lo, hi = lim.stage_state_bounds(x0, U.shape[0], dt, m.integrators)
    return bool(np.all(X[1:] >= lo - tol) and np.all(X[1:] <= hi + tol))


def _within(U, u_prev, lim, tol=1e-12):
    ok = np.all(U >= lim.u_lower - tol) and np.all(U <= lim.u_upper + tol)
    if lim.n_polygon:
        ok = ok and np.all(U @ lim.polygon_normals.T <= lim.polygon_offsets + tol)
    d = np.diff(np.vstack([u_prev, U]), axis=0)
    return bool(ok and np.all(np.abs(d) <= lim.rate + tol))


@pytest.mark.parametrize("m", ALL, ids=IDS)
def test_project_brake_and_steer_respect_the_limits(m):
    cfg = PlannerConfig(dt=0.25, v_bounds=(0.0, 1.0), a_max=2.0)
    lim = m.limits(cfg)
    rng = np.random.default_rng(2)
    x0 = np.zeros(m.nx)
    if m.nx == 5:
        x0[3:] = [0.8, 0.5]
    u_prev = np.zeros(m.nu)
    N = 12
    for U in (
        m.project(x0, rng.normal(size=(N, m.nu)) * 3, u_prev, cfg.dt, lim),
        m.brake(x0, u_prev, cfg.dt, N, lim),
        m.steer(x0, [np.array([3.0, 2.0]), np.array([5.0, -1.0])], 1.0, u_prev, cfg.dt, N, lim),
    ):
        assert U.shape == (N, m.nu) and np.all(np.isfinite(U))
        assert _within(U, u_prev, lim)
        assert _states_within(m, x0, U, lim, cfg.dt)


@pytest.mark.parametrize("m", ALL, ids=IDS)
def test_brake_comes_to_rest_and_steer_approaches_the_goal(m):
    cfg = PlannerConfig(dt=0.25, v_bounds=(0.0, 1.0), a_max=2.0)
    lim = m.limits(cfg)
    x0 = np.zeros(m.nx)
    moving = np.array([1.0, 0.0]) if m.nx != 5 else np.zeros(2)
    if m.nx == 5:
        x0[3] = 1.0
    N = 12
    U = m.brake(x0, moving, cfg.dt, N, lim)
    X = m.rollout(x0, U, cfg.dt)
    step = np.linalg.norm(np.diff(X[:, :2], axis=0), axis=1)
    assert step[-1] == 0.0  # at rest by the end: 1 m/s at 2 m/s² takes 0.5 s
    assert np.all(np.diff(step) <= 1e-12)  # never speeding up
    goal = np.array([3.0, 1.0])
    U = m.steer(x0, [goal], 1.0, moving, cfg.dt, 20, lim)
    X = m.rollout(x0, U, cfg.dt)
    assert np.linalg.norm(X[-1, :2] - goal) < 0.3


def test_state_bounds_relax_when_the_measured_velocity_is_outside():
    m = AccelerationUnicycle()
    cfg = PlannerConfig(dt=0.1, a_max=2.0, v_bounds=(0.0, 1.0))
    lim = m.limits(cfg)
    x0 = np.array([0.0, 0.0, 0.0, 1.5, 0.0])
    lo, hi = lim.stage_state_bounds(x0, 5, 0.1, m.integrators)
    np.testing.assert_allclose(hi[:, 3], [1.3, 1.1, 1.0, 1.0, 1.0])  # max(1, 1.5 − 0.2k)
    np.testing.assert_allclose(lo[:, 3], 0.0)
    U = m.project(x0, np.zeros((5, 2)), np.zeros(2), 0.1, lim)
    X = m.rollout(x0, U, 0.1)
    np.testing.assert_allclose(X[1:, 3], [1.3, 1.1, 1.0, 1.0, 1.0])


def test_check_model_names_what_does_not_fit():
    cfg = PlannerConfig()
    with pytest.raises(ConfigError, match="must be a DynamicsModel.*without"):
        check_model(object(), cfg)

    class ThreeInputs(Unicycle):
        nu = 3

    with pytest.raises(ConfigError, match="model.nu must be 2"):
        check_model(ThreeInputs(), cfg)

    class BadPattern(Unicycle):
        def a_pattern(self):
            return ((0, 5),)

    with pytest.raises(ConfigError, match="a_pattern"):
        check_model(BadPattern(), cfg)


def test_registry():
    assert set(MODELS) == {
        "unicycle",
        "crowdnav_unicycle",
        "arc_unicycle",
        "holonomic",
        "unicycle_accel",
    }
    for name in MODELS:
        assert make_model(name).name == name
    with pytest.raises(ConfigError, match="unknown robot model 'bike'"):
        make_model("bike")


def test_wrap_angle_range():
    a = np.linspace(-20, 20, 1001)
    w = wrap_angle(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)


def test_a_subclass_of_velocity_unicycle_needs_only_step_and_jacobians():
    """The default rollout and advance run the step recursion: same numbers as a shipped model."""
    from sqpnav.models import VelocityUnicycle

    class MyRotateFirst(VelocityUnicycle):
        name = "my_rotate_first"
        step = RotateThenMoveUnicycle.step
        jacobians = RotateThenMoveUnicycle.jacobians
        a_pattern = RotateThenMoveUnicycle.a_pattern
        b_pattern = RotateThenMoveUnicycle.b_pattern

    mine, ref = MyRotateFirst(), RotateThenMoveUnicycle()
    check_model(mine, PlannerConfig())
    rng = np.random.default_rng(8)
    x0, U = rng.normal(size=(3, 3)), rng.normal(size=(3, 9, 2))
    np.testing.assert_allclose(mine.rollout(x0, U, 0.2), ref.rollout(x0, U, 0.2), atol=1e-12)
    np.testing.assert_allclose(
        mine.advance(0.1, 0.2, 0.3, 0.9, -1.1, 0.2),
        ref.advance(0.1, 0.2, 0.3, 0.9, -1.1, 0.2),
        atol=1e-15,
    )
    lim = mine.limits(PlannerConfig(dt=0.2))
    goal = [np.array([2.0, 1.0])]
    np.testing.assert_allclose(
        mine.steer(x0[0], goal, 1.0, np.zeros(2), 0.2, 10, lim),
        ref.steer(x0[0], goal, 1.0, np.zeros(2), 0.2, 10, lim),
        atol=1e-12,
    )
