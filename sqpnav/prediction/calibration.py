"""Calibrated constant-velocity predictions: a per-step noise fit and online conformal scaling.

Two pieces, both about the covariance that the chance constraints use (see
``docs/recorded_people.md`` for the measurements):

:class:`StepNoise` and :func:`fit_step_noise`
    The constant-velocity mean ``μ_ℓ = p + ℓ·dt·v`` from a person's estimated
    state, with a covariance fitted **per horizon step** ``ℓ = 0..N`` to
    observed prediction errors: standard deviations along and across the
    person's velocity (people change speed more than heading), and, for the
    chance constraints' δ, a tail factor per step so that the fitted
    Gaussian's ``(1 − δ)``-quantile along a random direction matches the
    data's (recorded people have heavier tails than a Gaussian).
:class:`ConformalScale`
    Online calibration that needs no data set: per horizon step, a scale
    ``s_ℓ`` on the predicted standard deviation, updated from the errors the
    robot observes on the way (a prediction made ``ℓ`` steps ago against
    this step's detection), by quantile tracking,
    ``s ← max(s_min, s + γ (1[score > z_δ s] − δ))`` — the online
    quantile update of adaptive conformal inference (I. Gibbs, E. Candès,
    *Adaptive conformal inference under distribution shift*, NeurIPS 2021)
    in the form of A. Angelopoulos, E. Candès, R. Tibshirani, *Conformal PID
    control for time series prediction*, NeurIPS 2023: whatever the
    sequence of scores, the long-run exceedance frequency is within
    ``(s_max − s_0 + γ)/(γ T)`` of δ after ``T`` updates, where ``s_max``
    bounds the scale reached (no distributional assumption).

The score of a prediction ``(μ, C)`` against a detection ``z`` is
``nᵀ(z − μ) / sqrt(nᵀ (C + R) n)`` for a random unit direction ``n`` (the
chance constraint holds for any fixed direction, so the tail that matters is
the one along a direction); ``R = σ_det² I`` is the detection noise. The
calibrated position covariance is ``s_ℓ² (C_ℓ + R)``: it covers the
detections, and so, conservatively by the detection noise, the true positions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import norm

from sqpnav._validation import FloatArray, as_array, in_range, positive
from sqpnav.errors import ConfigError, InputError

__all__ = [
    "ConformalScale",
    "StepNoise",
    "direction_scores",
    "fit_step_noise",
    "random_directions",
    "tail_frequency",
]


def random_directions(rng: np.random.Generator, shape: tuple[int, ...]) -> FloatArray:
    """Unit vectors ``shape + (2,)`` with angles uniform in [0, 2π)."""
    a = rng.uniform(0.0, 2.0 * np.pi, size=shape)
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def direction_scores(
    errors: FloatArray, covariances: FloatArray, directions: FloatArray
) -> FloatArray:
    """Normalized projected errors ``nᵀe / sqrt(nᵀ C n)``.

    Parameters
    ----------
    errors : ndarray, shape (..., 2)
        Observed minus predicted position [m].
    covariances : ndarray, shape (..., 2, 2)
        Predicted covariance [m²].
    directions : ndarray, shape (..., 2)
        Unit directions.

    Returns
    -------
    ndarray, shape (...)
        Scores (NaN where the error is NaN).
    """
    proj = np.sum(directions * errors, axis=-1)
    var = np.einsum("...i,...ij,...j->...", directions, covariances, directions)
    return np.asarray(proj / np.sqrt(np.maximum(var, 1e-18)))


def tail_frequency(
    errors: FloatArray,
    covariances: FloatArray,
    delta: float,
    rng: np.random.Generator,
) -> FloatArray:
    """Empirical frequency, per horizon step, of an error beyond the δ-quantile along a direction.

    Parameters
    ----------
    errors : ndarray, shape (S, N+1, 2)
        True minus predicted position for ``S`` predictions [m] (NaN: no truth).
    covariances : ndarray, shape (S, N+1, 2, 2)
        Predicted covariances [m²].
    delta : float
        Tail probability in (0, 0.5).
    rng : numpy Generator
        Draws one uniform direction per prediction and step.

    Returns
    -------
    ndarray, shape (N+1,)
        ``mean(nᵀe > Φ⁻¹(1 − δ) sqrt(nᵀ C n))`` over the predictions with a truth
        (NaN for a step without any); a calibrated model gives δ.
    """
    d = in_range("delta", delta, 0.0, 0.5, low_open=True, high_open=True)
    e = np.asarray(errors, dtype=np.float64)
    n = random_directions(rng, e.shape[:-1])
    s = direction_scores(e, covariances, n)
    valid = np.isfinite(s)
    hit = np.where(valid, s > norm.ppf(1.0 - d), False)
    count = valid.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.asarray(np.where(count > 0, hit.sum(axis=0) / count, np.nan))


@dataclass(frozen=True, eq=False)
class StepNoise:
    """Constant-velocity prediction error per horizon step, along / across the velocity.

    Attributes
    ----------
    dt : float
        Prediction step [s].
    along, cross : ndarray, shape (N+1,)
        Error standard deviations at steps ``ℓ = 0..N`` along the person's
        velocity and across it [m] (tail factors included).
    still_speed : float
        Below this estimated speed [m/s] the direction is not trusted: the
        covariance is isotropic with variance ``(along² + cross²)/2``.
    """

    dt: float
    along: FloatArray
    cross: FloatArray
    still_speed: float = 0.2

    def __post_init__(self) -> None:
        positive("dt", self.dt)
        a = as_array("along", self.along, (None,))
        c = as_array("cross", self.cross, (a.shape[0],))
        if a.shape[0] < 2:
            raise InputError(f"along must have at least 2 steps (0..N), got {a.shape[0]}")
        if np.any(a < 0) or np.any(c < 0):
            raise InputError("along and cross must be >= 0")
        a.setflags(write=False)
        c.setflags(write=False)
        object.__setattr__(self, "along", a)
        object.__setattr__(self, "cross", c)

    @property
    def horizon(self) -> int:
        """Steps ``N`` covered."""
        return int(self.along.shape[0]) - 1

    def covariances(self, velocities: FloatArray, horizon: int | None = None) -> FloatArray:
        """Position covariances (M, N+1, 2, 2) [m²] for estimated velocities (M, 2) [m/s]."""
        n = self.horizon if horizon is None else int(horizon)
        if n > self.horizon:
            raise ConfigError(f"horizon must be <= {self.horizon} (fitted steps), got {n}")
        v = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
        speed = np.hypot(v[:, 0], v[:, 1])
        moving = speed >= self.still_speed
        u = np.where(moving[:, None], v / np.where(moving, speed, 1.0)[:, None], [1.0, 0.0])
        w = np.stack([-u[:, 1], u[:, 0]], axis=1)
        a2, c2 = self.along[: n + 1] ** 2, self.cross[: n + 1] ** 2
        iso = 0.5 * (a2 + c2)
        va = np.where(moving[:, None], a2[None, :], iso[None, :])  # (M, N+1)
        vc = np.where(moving[:, None], c2[None, :], iso[None, :])
        uu = u[:, None, :, None] * u[:, None, None, :]
        ww = w[:, None, :, None] * w[:, None, None, :]
        return np.asarray(va[..., None, None] * uu + vc[..., None, None] * ww)

    def to_dict(self) -> dict[str, object]:
        """Plain-dict form (JSON)."""
        return {
            "dt": self.dt,
            "along": self.along.tolist(),
            "cross": self.cross.tolist(),
            "still_speed": self.still_speed,
        }


def fit_step_noise(
    errors: FloatArray,
    velocities: FloatArray,
    dt: float,
    tail_delta: float | None = 0.01,
    still_speed: float = 0.2,
    seed: int = 0,
) -> StepNoise:
    """Fit :class:`StepNoise` to observed constant-velocity prediction errors.

    Per step ``ℓ``: the root-mean-square error along and across the
    estimated velocity (over the predictions of people moving at least
    ``still_speed``; all predictions for the isotropic part of still ones).
    With ``tail_delta``, both are then multiplied by the tail factor
    ``κ_ℓ = max(1, q_{1−δ}(score) / Φ⁻¹(1 − δ))``, ``score`` the projected
    error along a random direction divided by the fitted standard deviation
    along it, so that the fitted Gaussian's δ-tail along a direction has the
    data's frequency.

    Parameters
    ----------
    errors : ndarray, shape (S, N+1, 2)
        True minus predicted (constant-velocity) position [m]; NaN where unknown.
    velocities : ndarray, shape (S, 2)
        Estimated velocity each prediction was made with [m/s].
    dt : float
        Prediction step [s].
    tail_delta : float or None
        δ of the tail factor, in (0, 0.5); None: no tail factor (plain RMS).
    still_speed : float
        [m/s], see :class:`StepNoise`.
    seed : int
        Seed of the random directions of the tail factor.

    Returns
    -------
    StepNoise
    """
    e = np.asarray(errors, dtype=np.float64)
    v = np.asarray(velocities, dtype=np.float64)
    if e.ndim != 3 or e.shape[2] != 2 or e.shape[1] < 2:
        raise InputError(f"errors must have shape (S, N+1, 2) with N >= 1, got {e.shape}")
    if v.shape != (e.shape[0], 2):
        raise InputError(f"velocities must have shape ({e.shape[0]}, 2), got {v.shape}")
    speed = np.hypot(v[:, 0], v[:, 1])
    moving = speed >= still_speed
    if not np.any(moving):
        raise InputError("fit_step_noise needs predictions of moving people (speed >= still_speed)")
    u = v[moving] / speed[moving, None]
    w = np.stack([-u[:, 1], u[:, 0]], axis=1)
    em = e[moving]
    ea = np.einsum("sld,sd->sl", em, u)
    ec = np.einsum("sld,sd->sl", em, w)
    along = np.sqrt(np.nanmean(ea**2, axis=0))
    cross = np.sqrt(np.nanmean(ec**2, axis=0))
    if not (np.all(np.isfinite(along)) and np.all(np.isfinite(cross))):
        raise InputError("errors must have at least one finite value at every step")
    fitted = StepNoise(dt, along, cross, still_speed)
    if tail_delta is not None:
        d = in_range("tail_delta", tail_delta, 0.0, 0.5, low_open=True, high_open=True)
        covs = fitted.covariances(v)
        rng = np.random.default_rng(seed)
        s = direction_scores(e, covs, random_directions(rng, e.shape[:-1]))
        q = np.array([np.nanquantile(s[:, k], 1.0 - d) for k in range(e.shape[1])])
        kappa = np.maximum(1.0, q / norm.ppf(1.0 - d))
        fitted = StepNoise(dt, along * kappa, cross * kappa, still_speed)
    return fitted


class ConformalScale:
    """Online per-step scale on the predicted standard deviation (see the module docstring).

    Parameters
    ----------
    steps : int
        Number of scales (horizon steps ``ℓ = 0..N``: ``N + 1``).
    delta : float
        Target tail frequency in (0, 0.5).
    gain : float
        Step size γ of the update (> 0) [scale units].
    initial : float
        Initial scale ``s_0`` (> 0).
    min_scale : float
        Lower bound on the scale (> 0).
    """

    def __init__(
        self,
        steps: int,
        delta: float = 0.01,
        gain: float = 0.05,
        initial: float = 1.0,
        min_scale: float = 0.25,
    ) -> None:
        if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
            raise ConfigError(f"steps must be a positive integer, got {steps!r}")
        self.delta = in_range("delta", delta, 0.0, 0.5, low_open=True, high_open=True)
        self.gain = positive("gain", gain)
        self.initial = positive("initial", initial)
        self.min_scale = positive("min_scale", min_scale)
        self.z = float(norm.ppf(1.0 - self.delta))
        self.scale = np.full(int(steps), self.initial)
        self.updates = np.zeros(int(steps), dtype=np.int64)
        self.exceedances = np.zeros(int(steps), dtype=np.int64)

    def reset(self) -> None:
        """Back to the initial scales and no history."""
        self.scale[:] = self.initial
        self.updates[:] = 0
        self.exceedances[:] = 0

    def update(self, step: int, scores: FloatArray) -> None:
        """Process scores of step ``step`` in order (NaN scores are skipped)."""
        s = float(self.scale[step])
        for x in np.asarray(scores, dtype=np.float64).ravel():
            if not np.isfinite(x):
                continue
            err = x > self.z * s
            s = max(self.min_scale, s + self.gain * ((1.0 if err else 0.0) - self.delta))
            self.updates[step] += 1
            self.exceedances[step] += int(err)
        self.scale[step] = s

    def frequency(self) -> FloatArray:
        """Exceedance frequency per step so far (NaN before any update)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.asarray(
                np.where(self.updates > 0, self.exceedances / np.maximum(self.updates, 1), np.nan)
            )
