"""Young tracks in the recorded-people prediction: the velocity-uncertainty excess.

``CalibratedCrowdModel(velocity_reference=σ_ref)`` adds ``t² (σ_v² − σ_ref²)_+ I`` to a
track's stage covariance when its own velocity variance ``σ_v²`` exceeds the reference:
checked in closed form, and by Monte Carlo on people whose true velocity is off by
the track's own velocity error (the fitted noise being right for settled tracks only).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from sqpnav.errors import ConfigError
from sqpnav.prediction.calibration import StepNoise
from sqpnav.sim.calibrated import CalibratedCrowdModel
from sqpnav.sim.policy import Observation

DT = 0.25
N = 10
REF = 0.3  # settled tracks' velocity std per axis [m/s]


def _settled_noise() -> StepNoise:
    # the constant-velocity error of a settled track: position 0.05 m and a velocity off by REF
    t = np.arange(N + 1) * DT
    sd = np.sqrt(0.05**2 + (REF * t) ** 2)
    return StepNoise(DT, sd, sd)


def _observation(vel_std: np.ndarray) -> Observation:
    m = vel_std.size
    covs = np.zeros((m, 4, 4))
    covs[:, 0, 0] = covs[:, 1, 1] = 0.05**2
    covs[:, 2, 2] = covs[:, 3, 3] = vel_std**2
    return Observation(
        time=1.0,
        step=4,
        dt=DT,
        robot_state=np.zeros(3),
        robot_velocity=np.zeros(2),
        robot_radius=0.3,
        v_max=1.0,
        w_max=1.8,
        goal=np.array([5.0, 0.0]),
        human_positions=np.column_stack([np.arange(m, dtype=float), np.ones(m)]),
        human_velocities=np.tile([1.0, 0.0], (m, 1)),
        human_radii=np.full(m, 0.3),
        human_ids=np.arange(m),
        human_covariances=covs,
    )


def test_the_excess_is_the_velocity_variance_above_the_reference_times_t_squared() -> None:
    noise = _settled_noise()
    vel_std = np.array([0.2, REF, 0.5, 0.8])
    obs = _observation(vel_std)
    plain = CalibratedCrowdModel(noise, online=False)(obs, N, DT)
    young = CalibratedCrowdModel(noise, online=False, velocity_reference=REF)(obs, N, DT)
    t = np.arange(N + 1) * DT
    excess = np.maximum(vel_std**2 - REF**2, 0.0)
    expected = plain.covariances + (excess[:, None] * t[None, :] ** 2)[:, :, None, None] * np.eye(2)
    np.testing.assert_allclose(young.covariances, expected, atol=1e-12)
    np.testing.assert_allclose(young.means, plain.means, atol=1e-12)
    # at or below the reference nothing changes; the input is not mutated
    np.testing.assert_array_equal(young.covariances[:2], plain.covariances[:2])
    assert obs.human_covariances is not None
    assert obs.human_covariances[2, 2, 2] == 0.5**2


def test_without_covariances_or_reference_the_prediction_is_unchanged() -> None:
    noise = _settled_noise()
    obs = _observation(np.array([0.8]))
    bare = Observation(**{**obs.__dict__, "human_covariances": None})
    plain = CalibratedCrowdModel(noise, online=False)(obs, N, DT)
    young = CalibratedCrowdModel(noise, online=False, velocity_reference=REF)(bare, N, DT)
    np.testing.assert_array_equal(young.covariances, plain.covariances)


def test_young_tracks_keep_the_tail_frequency_at_delta_monte_carlo() -> None:
    """People whose velocity error has the track's std: the δ-tail along a direction.

    No measurement noise (``measurement_std=0``): the errors are the motion's alone.
    """
    rng = np.random.default_rng(7)
    noise = _settled_noise()
    delta = 0.01
    z = norm.ppf(1.0 - delta)
    t = np.arange(N + 1) * DT
    for vel_std, widened in ((REF, False), (0.6, True)):
        obs = _observation(np.array([vel_std]))
        plain = CalibratedCrowdModel(noise, online=False, measurement_std=0.0)(obs, N, DT)
        young = CalibratedCrowdModel(
            noise, online=False, measurement_std=0.0, velocity_reference=REF
        )(obs, N, DT)
        s = 100_000
        err = rng.standard_normal((s, 1, 2)) * 0.05 + t[None, :, None] * (
            rng.standard_normal((s, 1, 2)) * vel_std
        )  # true minus predicted position (s, N+1, 2)
        n = rng.standard_normal((s, 2))
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        proj = np.einsum("sld,sd->sl", err, n)
        for pred, ok in ((young, True), (plain, not widened)):
            sd = np.sqrt(np.einsum("sd,lde,se->sl", n, pred.covariances[0], n))
            tail = np.mean(proj[:, 1:] > z * sd[:, 1:], axis=0)  # per stage 1..N
            if ok:
                assert np.all(tail <= 1.3 * delta), (vel_std, tail)
                assert np.all(tail >= 0.7 * delta), (vel_std, tail)
            else:  # the settled fit alone is over-confident for the young track
                assert np.all(tail[3:] > 3 * delta), (vel_std, tail)


def test_a_bad_reference_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="velocity_reference"):
        CalibratedCrowdModel(_settled_noise(), velocity_reference=-0.1)
