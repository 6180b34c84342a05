"""GaussianPrediction: closed-form CV prediction, validation, sampling."""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav import GaussianPrediction, InputError
from sqpnav.prediction import cv_process_noise_diag, cv_transition


def _random_psd(rng, n):
    A = rng.normal(size=(n, n))
    return A @ A.T / n + 0.01 * np.eye(n)


@pytest.mark.parametrize("seed", range(5))
def test_closed_form_equals_one_step_recursion(seed):
    rng = np.random.default_rng(seed)
    M, N, dt = 4, 17, rng.uniform(0.05, 0.3)
    states = rng.normal(size=(M, 4))
    covs = np.stack([_random_psd(rng, 4) for _ in range(M)])
    Q = _random_psd(rng, 4) * 0.1  # full, correlated process noise
    pred = GaussianPrediction.constant_velocity(states, covs, np.ones(M), N, dt, process_noise=Q)
    # exactly symmetric blocks (the planner reads the (0, 1) entry only)
    assert np.array_equal(pred.covariances, np.swapaxes(pred.covariances, -1, -2))
    F = cv_transition(dt)
    for j in range(M):
        mu, P = states[j].copy(), covs[j].copy()
        for k in range(N + 1):
            np.testing.assert_allclose(pred.means[j, k], mu[:2], atol=1e-12)
            np.testing.assert_allclose(pred.covariances[j, k], P[:2, :2], atol=1e-12)
            mu, P = F @ mu, F @ P @ F.T + Q


def test_seed_diagonal_noise_matches_recursion():
    dt, qp, qv = 0.1, 0.05, 0.2
    P0 = np.diag([0.15**2, 0.15**2, 0.3**2, 0.3**2])
    x0 = np.array([3.0, 1.0, 0.0, -0.6])
    pred = GaussianPrediction.constant_velocity(x0[None], P0[None], [0.35], 25, dt, qp, qv)
    F, Q = cv_transition(dt), cv_process_noise_diag(qp, qv)
    mu, P = x0, P0
    for _ in range(25):
        mu, P = F @ mu, F @ P @ F.T + Q
    np.testing.assert_allclose(pred.means[0, 25], mu[:2])
    np.testing.assert_allclose(pred.covariances[0, 25], P[:2, :2])


def test_inputs_are_copied_not_mutated():
    means = np.zeros((1, 3, 2))
    covs = np.tile(np.eye(2), (1, 3, 1, 1))
    radii = np.array([0.3])
    pred = GaussianPrediction(means, covs, radii)
    means[0, 0, 0] = 99.0
    assert pred.means[0, 0, 0] == 0.0
    with pytest.raises(ValueError):
        pred.means[0, 0, 0] = 1.0  # read-only


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"means": np.zeros((2, 3))}, "means must have shape"),
        ({"covariances": np.zeros((1, 4, 2, 2))}, "covariances must have shape"),
        ({"radii": [-0.1]}, r"radii\[0\] \(obstacle 0\) must be >= 0, got -0.1"),
        ({"means": np.full((1, 3, 2), np.nan)}, "means must be finite"),
        ({"covariances": np.tile([[1.0, 0.5], [0.4, 1.0]], (1, 3, 1, 1))}, "symmetric"),
        ({"covariances": np.tile([[1.0, 2.0], [2.0, 1.0]], (1, 3, 1, 1))}, "positive semidefinite"),
        ({"radii": ["a"]}, "radii must be numeric"),
    ],
)
def test_constructor_rejects_bad_input(kwargs, match):
    args = {
        "means": np.zeros((1, 3, 2)),
        "covariances": np.tile(np.eye(2), (1, 3, 1, 1)),
        "radii": [0.3],
    }
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        GaussianPrediction(**args)


def test_constant_velocity_rejects_bad_input():
    P = np.eye(4)[None]
    with pytest.raises(InputError, match="states must have shape"):
        GaussianPrediction.constant_velocity(np.zeros((1, 3)), P, [0.3], 5, 0.1)
    with pytest.raises(ValueError, match="dt must be > 0"):
        GaussianPrediction.constant_velocity(np.zeros((1, 4)), P, [0.3], 5, -0.1)
    with pytest.raises(ValueError, match="horizon must be a positive integer"):
        GaussianPrediction.constant_velocity(np.zeros((1, 4)), P, [0.3], 0, 0.1)
    bad = np.eye(4)[None].copy()
    bad[0, 0, 0] = -1.0
    with pytest.raises(InputError, match=r"covariances\[0\] must be positive semidefinite"):
        GaussianPrediction.constant_velocity(np.zeros((1, 4)), bad, [0.3], 5, 0.1)


def test_sampling_matches_moments(rng):
    from conftest import random_covariances

    covs = random_covariances(rng, (2, 4), scale=0.5)
    means = rng.normal(size=(2, 4, 2))
    pred = GaussianPrediction(means, covs, [0.2, 0.3])
    s = pred.sample(rng, 40000)
    assert s.shape == (40000, 2, 4, 2)
    np.testing.assert_allclose(s.mean(axis=0), means, atol=0.02)
    d = s - means
    emp = np.einsum("smka,smkb->mkab", d, d) / s.shape[0]
    np.testing.assert_allclose(emp, covs, atol=0.01)


def test_robot_uncertainty_adds_to_covariance():
    pred = GaussianPrediction(np.zeros((2, 3, 2)), np.tile(np.eye(2), (2, 3, 1, 1)), [0.1, 0.2])
    out = pred.with_robot_uncertainty(np.diag([0.5, 0.25]))
    np.testing.assert_allclose(out.covariances[1, 2], np.diag([1.5, 1.25]))
    with pytest.raises(InputError, match="robot_covariance must have shape"):
        pred.with_robot_uncertainty(np.eye(3))
