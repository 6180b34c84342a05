"""Calibration: the per-step noise fit recovers known parameters; conformal scaling covers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from sqpnav.errors import ConfigError, InputError
from sqpnav.prediction.calibration import (
    ConformalScale,
    StepNoise,
    fit_step_noise,
    tail_frequency,
)


def _cv_walkers(rng, s, n, dt, sigma_v, sigma_p0, accel):
    """Errors of a CV prediction of people whose velocity random-walks with std ``accel``
    per step, predicted from a state with position error σ_p0 and velocity error σ_v."""
    heading = rng.uniform(0, 2 * np.pi, s)
    v = 1.3 * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    dv = accel * rng.standard_normal((s, n, 2))
    vel = v[:, None, :] + np.cumsum(dv, axis=1)
    true = np.concatenate([np.zeros((s, 1, 2)), np.cumsum(vel * dt, axis=1)], axis=1)
    p_err = sigma_p0 * rng.standard_normal((s, 2))
    v_err = sigma_v * rng.standard_normal((s, 2))
    t = np.arange(n + 1) * dt
    pred = p_err[:, None, :] + t[None, :, None] * (v + v_err)[:, None, :]
    return true - pred, v + v_err


def test_fit_recovers_known_noise_parameters() -> None:
    rng = np.random.default_rng(3)
    dt, n, sp, sv, q = 0.25, 10, 0.08, 0.15, 0.1
    errors, vel = _cv_walkers(rng, 40_000, n, dt, sv, sp, q)
    fit = fit_step_noise(errors, vel, dt, tail_delta=None)
    ell = np.arange(n + 1)
    # closed form per axis: σ_p0² + (ℓ dt σ_v)² + dt² q² Σ_{i=1..ℓ} i²
    sum_i2 = ell * (ell + 1) * (2 * ell + 1) / 6.0
    expected = np.sqrt(sp**2 + (ell * dt * sv) ** 2 + dt**2 * q**2 * sum_i2)
    np.testing.assert_allclose(fit.along, expected, rtol=0.03)
    np.testing.assert_allclose(fit.cross, expected, rtol=0.03)
    # Gaussian data: the tail factor stays ~1 and the δ-tail along a direction is δ
    tailed = fit_step_noise(errors, vel, dt, tail_delta=0.01)
    np.testing.assert_allclose(tailed.along, fit.along, rtol=0.06)
    freq = tail_frequency(errors, tailed.covariances(vel), 0.01, np.random.default_rng(9))
    assert np.all(np.abs(freq[1:] - 0.01) < 0.003)


def test_fit_is_anisotropic_and_its_tail_factor_fixes_heavy_tails() -> None:
    rng = np.random.default_rng(4)
    s, n, dt = 30_000, 6, 0.25
    v = np.tile([1.0, 0.0], (s, 1))
    t = np.arange(n + 1) * dt
    # along-track errors 3x the cross-track ones; Student-t (3 dof) tails
    along = 0.3 * t[None, :] * rng.standard_t(3, (s, 1))
    cross = 0.1 * t[None, :] * rng.standard_normal((s, 1))
    errors = np.stack([along, cross], axis=-1)
    errors[:, 0] = 0.01 * rng.standard_normal((s, 2))
    plain = fit_step_noise(errors, v, dt, tail_delta=None)
    assert np.all(plain.along[1:] > 2.0 * plain.cross[1:])
    cov = plain.covariances(v)
    assert cov[0, 3, 0, 0] == pytest.approx(plain.along[3] ** 2)
    assert cov[0, 3, 1, 1] == pytest.approx(plain.cross[3] ** 2)
    heavy = tail_frequency(errors, cov, 0.001, np.random.default_rng(1))
    assert np.all(heavy[1:] > 0.003)  # plain RMS: too often beyond the 0.1 % quantile
    fixed = fit_step_noise(errors, v, dt, tail_delta=0.001)
    freq = tail_frequency(errors, fixed.covariances(v), 0.001, np.random.default_rng(1))
    assert np.all(freq[1:] <= 0.002)  # 30 expected exceedances per step: ±0.0002 noise


def test_step_noise_rotates_with_the_velocity_and_is_isotropic_when_still() -> None:
    sn = StepNoise(0.25, np.array([0.1, 0.4]), np.array([0.1, 0.2]))
    c = sn.covariances(np.array([[0.0, 1.0], [0.0, 0.05]]))
    np.testing.assert_allclose(c[0, 1], np.diag([0.04, 0.16]), atol=1e-15)
    np.testing.assert_allclose(c[1, 1], np.eye(2) * 0.5 * (0.16 + 0.04), atol=1e-15)
    with pytest.raises(ConfigError, match="horizon must be <= 1"):
        sn.covariances(np.zeros((1, 2)), horizon=2)
    with pytest.raises(InputError, match="velocities must have shape"):
        fit_step_noise(np.zeros((3, 2, 2)), np.zeros((2, 2)), 0.25)


@pytest.mark.parametrize("true_std", [0.6, 2.0])
def test_conformal_scale_coverage_when_the_model_is_wrong(true_std: float) -> None:
    # scores of a model whose std is off by true_std: the right scale is true_std
    rng = np.random.default_rng(0)
    delta, gain, t = 0.01, 0.05, 200_000
    cs = ConformalScale(1, delta=delta, gain=gain)
    scores = true_std * rng.standard_normal(t)
    cs.update(0, scores)
    freq = cs.exceedances[0] / t
    # long-run guarantee: |freq − δ| ≤ (s_max − s_0 + γ) / (γ T); s_max ≤ a few units here
    assert abs(freq - delta) <= (10.0 + gain) / (gain * t)
    assert cs.scale[0] == pytest.approx(true_std, rel=0.15)


def test_conformal_scale_follows_a_shift_and_resets() -> None:
    rng = np.random.default_rng(1)
    cs = ConformalScale(2, delta=0.05, gain=0.05)
    cs.update(1, rng.standard_normal(20_000))
    assert cs.scale[1] == pytest.approx(norm.ppf(0.95) / norm.ppf(0.95), rel=0.15)
    cs.update(1, 3.0 * rng.standard_normal(20_000))  # the crowd becomes 3x less predictable
    assert cs.scale[1] == pytest.approx(3.0, rel=0.15)
    recent = 3.0 * rng.standard_normal(20_000)
    before = cs.exceedances[1]
    cs.update(1, recent)
    assert (cs.exceedances[1] - before) / 20_000 == pytest.approx(0.05, abs=0.01)
    assert cs.scale[0] == 1.0  # other steps untouched
    cs.reset()
    assert np.all(cs.scale == 1.0) and cs.updates.sum() == 0
    with pytest.raises(ConfigError, match="delta"):
        ConformalScale(3, delta=0.7)
