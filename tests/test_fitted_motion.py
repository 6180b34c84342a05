"""The fitted mean prediction: features, least-squares fit, velocity history, closed forms."""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav.errors import InputError
from sqpnav.prediction.fitted import (
    FEATURE_NAMES,
    FittedMotion,
    VelocityHistory,
    displacement_error,
    fit_motion,
    motion_features,
)


def _walkers(rng, s, n, dt, lag, decel, turn):
    """People with a constant acceleration: ``decel`` along the heading (m/s²) and ``turn``
    across it (m/s², a first-order turn); the current velocity and the one ``lag`` steps
    ago are known exactly. Returns features, displacements and the closed-form weights."""
    heading = rng.uniform(0, 2 * np.pi, s)
    u = np.stack([np.cos(heading), np.sin(heading)], axis=1)
    w = np.stack([-u[:, 1], u[:, 0]], axis=1)
    speed = rng.uniform(0.8, 1.6, s)
    v = speed[:, None] * u
    a = decel[:, None] * u + turn[:, None] * w
    v_prev = v - a * lag * dt
    # far apart: no social feature
    p = 100.0 * np.stack([np.arange(s), np.zeros(s)], axis=1)
    t = np.arange(n + 1) * dt
    disp = t[None, :, None] * v[:, None, :] + 0.5 * t[None, :, None] ** 2 * a[:, None, :]
    feats = motion_features(p, v, v_prev, lag * dt)
    expected = np.stack([t, 0.5 * t**2, 0.5 * t**2, np.zeros_like(t)], axis=1)
    return feats, disp, expected, p, v, v_prev


def test_fit_recovers_the_closed_form_weights_of_accelerating_walkers() -> None:
    rng = np.random.default_rng(5)
    dt, n, lag, s = 0.25, 8, 2, 600
    decel = rng.uniform(-0.6, 0.3, s)
    turn = rng.uniform(-0.5, 0.5, s)
    feats, disp, expected, p, v, v_prev = _walkers(rng, s, n, dt, lag, decel, turn)
    model = fit_motion(feats, disp + 0.01 * rng.standard_normal(disp.shape), dt, lag=lag)
    np.testing.assert_allclose(model.coefficients[:, :3], expected[:, :3], atol=3e-3)
    assert np.all(model.coefficients[0] == 0.0)
    # the fitted means are the exact kinematics (up to the noise)
    means = model.means(p, v, v_prev)
    assert np.max(np.abs(means - (p[:, None, :] + disp))) < 0.02


def test_constant_velocity_is_the_special_case_and_least_squares_never_loses_in_sample() -> None:
    rng = np.random.default_rng(6)
    dt, n, s = 0.25, 6, 600
    p = rng.uniform(-5, 5, (s, 2))
    v = rng.normal(0, 1, (s, 2))
    v_prev = v + rng.normal(0, 0.2, (s, 2))
    cv = FittedMotion.constant_velocity(dt, n)
    t = np.arange(n + 1) * dt
    np.testing.assert_allclose(
        cv.means(p, v, v_prev), p[:, None, :] + t[None, :, None] * v[:, None, :], atol=1e-12
    )
    # noisy velocity estimates of people who keep their true velocity: the fit shrinks
    true_v = v - 0.5 * (v - v_prev)  # the estimate overshoots by half its recent change
    truth = t[None, :, None] * true_v[:, None, :] + 0.05 * rng.standard_normal((s, n + 1, 2))
    feats = cv.features(p, v, v_prev)
    model = fit_motion(feats, truth, dt)
    err_cv = truth - np.einsum("lf,sfd->sld", cv.coefficients, feats)
    err_fit = truth - np.einsum("lf,sfd->sld", model.coefficients, feats)
    assert np.mean(err_fit**2) <= np.mean(err_cv**2)
    ade_cv, fde_cv = displacement_error(err_cv)
    ade_fit, fde_fit = displacement_error(err_fit)
    assert ade_fit < 0.8 * ade_cv and fde_fit < 0.8 * fde_cv
    # closed form: v − 0.5 (v − v_prev) = v − 0.5·lag·dt·a, i.e. weight −0.5·lag·dt·t on a
    np.testing.assert_allclose(model.coefficients[:, 1], -0.5 * 2 * dt * t, atol=0.01)


def test_social_feature_closed_form_and_anisotropy() -> None:
    p = np.array([[0.0, 0.0], [1.0, 0.0]])
    v = np.array([[1.0, 0.0], [1.0, 0.0]])
    f = motion_features(p, v, np.full((2, 2), np.nan), 0.5, radius=0.3, social_range=0.5)
    mag = np.exp(-(1.0 - 0.6) / 0.5)
    # person 0 has person 1 straight ahead (weight 1), person 1 has 0 straight behind (λ)
    np.testing.assert_allclose(f[0, 3], [-mag, 0.0], atol=1e-12)
    np.testing.assert_allclose(f[1, 3], [0.5 * mag, 0.0], atol=1e-12)
    # no previous velocity: no acceleration; the velocity feature is v
    np.testing.assert_allclose(f[:, 1:3], 0.0)
    np.testing.assert_allclose(f[:, 0], v)
    far = motion_features(p * 10, v, v, 0.5, social_cutoff=3.0)
    np.testing.assert_allclose(far[:, 3], 0.0)
    assert f.shape == (2, len(FEATURE_NAMES), 2)


def test_velocity_history_returns_the_lagged_velocity_and_forgets() -> None:
    h = VelocityHistory(lag=2)
    v = lambda x: np.array([[x, 0.0]])  # noqa: E731
    assert np.all(np.isnan(h.update(np.array([7]), v(1.0))))
    assert np.all(np.isnan(h.update(np.array([7]), v(2.0))))
    np.testing.assert_allclose(h.update(np.array([7]), v(3.0)), v(1.0))
    # a track absent two steps ago has no lagged velocity; a new id neither
    out = h.update(np.array([8, 7]), np.array([[0.0, 1.0], [4.0, 0.0]]))
    assert np.all(np.isnan(out[0])) and np.allclose(out[1], [2.0, 0.0])
    h.reset()
    assert np.all(np.isnan(h.update(np.array([7]), v(1.0))))
    with pytest.raises(InputError, match="ids and velocities"):
        h.update(np.array([1, 2]), v(1.0))


def test_means_beyond_the_fitted_horizon_extend_the_last_step() -> None:
    cv = FittedMotion.constant_velocity(0.25, 4)
    p, v = np.zeros((1, 2)), np.array([[1.0, 0.5]])
    m = cv.means(p, v, np.full((1, 2), np.nan), horizon=7)
    t = np.arange(8) * 0.25
    np.testing.assert_allclose(m[0], t[:, None] * v, atol=1e-12)


def test_bad_inputs_name_the_field() -> None:
    with pytest.raises(InputError, match="features"):
        fit_motion(np.zeros((3, 2, 2)), np.zeros((3, 4, 2)), 0.25)
    with pytest.raises(InputError, match="displacements"):
        fit_motion(np.zeros((3, 4, 2)), np.zeros((2, 4, 2)), 0.25)
    with pytest.raises(InputError, match="coefficients"):
        FittedMotion(0.25, np.zeros((1, 4)))
    with pytest.raises(InputError, match="positions, velocities"):
        motion_features(np.zeros((2, 2)), np.zeros((3, 2)), np.zeros((2, 2)), 0.5)


def test_calibrated_model_with_a_cv_motion_matches_the_cv_model() -> None:
    from sqpnav.prediction.calibration import StepNoise
    from sqpnav.sim.calibrated import CalibratedCrowdModel
    from sqpnav.sim.policy import Observation

    noise = StepNoise(0.25, np.linspace(0.05, 0.5, 11), np.linspace(0.05, 0.3, 11))
    obs = Observation(
        time=0.0,
        step=3,
        dt=0.25,
        robot_state=np.zeros(3),
        robot_velocity=np.zeros(2),
        robot_radius=0.3,
        v_max=1.0,
        w_max=1.0,
        goal=np.zeros(2),
        human_positions=np.array([[1.0, 2.0], [3.0, -1.0]]),
        human_velocities=np.array([[1.0, 0.0], [0.0, -1.2]]),
        human_radii=np.full(2, 0.3),
        human_ids=np.array([4, 9]),
    )
    plain = CalibratedCrowdModel(noise, online=False)(obs, 10, 0.25)
    cv = FittedMotion.constant_velocity(0.25, 10)
    same = CalibratedCrowdModel(noise, online=False, motion=cv)(obs, 10, 0.25)
    np.testing.assert_allclose(same.means, plain.means, atol=1e-12)
    np.testing.assert_allclose(same.covariances, plain.covariances, atol=1e-12)
    c = np.array(cv.coefficients)
    c[:, 1] = -0.1 * np.arange(11)
    model = CalibratedCrowdModel(noise, online=False, motion=FittedMotion(0.25, c))
    model(obs, 10, 0.25)
    model(obs, 10, 0.25)
    slowed = dict(obs.__dict__)
    slowed["human_velocities"] = np.array([[0.5, 0.0], [0.0, -1.2]])
    third = model(Observation(**slowed), 10, 0.25)
    # person 4 slowed from 1.0 to 0.5 over 2 steps: a = −1 m/s² along; weight −0.1 ℓ
    ell = np.arange(11)
    expected = np.array([1.0, 2.0]) + ell[:, None] * (
        0.25 * np.array([0.5, 0.0]) - 0.1 * np.array([-1.0, 0.0])
    )
    np.testing.assert_allclose(third.means[0], expected, atol=1e-12)
