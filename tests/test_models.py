"""Unicycle dynamics and exact Jacobians against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav.models import DynamicsModel, Unicycle, wrap_angle


@pytest.mark.parametrize("seed", range(10))
def test_jacobians_match_central_differences(seed):
    rng = np.random.default_rng(seed)
    m = Unicycle()
    dt = rng.uniform(0.05, 0.5)
    x = rng.normal(size=(7, 3)) * [2, 2, 3]
    u = rng.normal(size=(7, 2))
    A, B = m.jacobians(x, u, dt)
    h = 1e-6
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        fd = (m.step(x + e, u, dt) - m.step(x - e, u, dt)) / (2 * h)
        np.testing.assert_allclose(A[:, :, i], fd, atol=1e-8)
    for i in range(2):
        e = np.zeros(2)
        e[i] = h
        fd = (m.step(x, u + e, dt) - m.step(x, u - e, dt)) / (2 * h)
        np.testing.assert_allclose(B[:, :, i], fd, atol=1e-8)


def test_jacobians_equal_the_closed_form():
    m = Unicycle()
    dt, th, v = 0.1, 0.7, 1.3
    A, B = m.jacobians(np.array([1.0, 2.0, th]), np.array([v, 0.4]), dt)
    A_ref = np.array([[1, 0, -dt * v * np.sin(th)], [0, 1, dt * v * np.cos(th)], [0, 0, 1]])
    B_ref = np.array([[dt * np.cos(th), 0], [dt * np.sin(th), 0], [0, dt]])
    np.testing.assert_allclose(A, A_ref)
    np.testing.assert_allclose(B, B_ref)


def test_sparsity_pattern_covers_all_nonzeros():
    m = Unicycle()
    rng = np.random.default_rng(0)
    A, B = m.jacobians(rng.normal(size=(50, 3)), rng.normal(size=(50, 2)), 0.2)
    a_mask = np.zeros((3, 3), bool)
    for r, c in m.a_pattern():
        a_mask[r, c] = True
    b_mask = np.zeros((3, 2), bool)
    for r, c in m.b_pattern():
        b_mask[r, c] = True
    assert np.all(A[:, ~a_mask] == 0) and np.all(B[:, ~b_mask] == 0)


def test_rollout_equals_step_recursion_and_protocol():
    m = Unicycle()
    assert isinstance(m, DynamicsModel)
    rng = np.random.default_rng(3)
    x0 = rng.normal(size=3)
    U = rng.normal(size=(12, 2))
    X = m.rollout(x0, U, 0.15)
    x = x0
    for k in range(12):
        np.testing.assert_allclose(X[k], x, atol=1e-12)
        x = m.step(x, U[k], 0.15)
    np.testing.assert_allclose(X[12], x, atol=1e-12)


def test_wrap_angle_range():
    a = np.linspace(-20, 20, 1001)
    w = wrap_angle(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-12)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-12)
