"""Gaussian predictions of obstacle positions over the planning horizon."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from sqpnav._validation import (
    MAX_COORDINATE,
    MAX_DT,
    MAX_VARIANCE,
    FloatArray,
    as_array,
    check_psd,
    check_psd_2x2,
    finite,
    nonnegative,
    nonnegative_int,
    positive,
    positive_int,
    radii_array,
    set_frozen_arrays,
)
from sqpnav.errors import ConfigError, InputError

__all__ = ["GaussianPrediction", "cv_process_noise_diag", "cv_transition"]

#: magnitude bounds of a prediction's means [m] and covariance entries [m²]: 1000x the
#: input bounds, so that constant-velocity predictions over long horizons still pass
_MAX_MEAN = 1e3 * MAX_COORDINATE
_MAX_COV = 1e6 * MAX_VARIANCE


def cv_transition(dt: float) -> FloatArray:
    """Constant-velocity transition matrix ``F`` (4, 4) for state ``[x, y, vx, vy]``.

    ``dt`` [s] is the (finite) step; ``F = [[I, dt·I], [0, I]]``.
    """
    dt = finite("dt", dt)
    if abs(dt) > MAX_DT:
        raise ConfigError(f"dt must be within ±{MAX_DT:g} s, got {dt!r}")
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    return F


def cv_process_noise_diag(q_pos: float, q_vel: float) -> FloatArray:
    """The diagonal per-step process noise ``Q = diag(q_pos², q_pos², q_vel², q_vel²)`` (4, 4).

    ``q_pos`` [m] and ``q_vel`` [m/s] are per-step standard deviations (finite, ≥ 0).
    """
    q_pos = nonnegative("q_pos", q_pos, MAX_COORDINATE)
    q_vel = nonnegative("q_vel", q_vel, MAX_COORDINATE)
    return np.diag([q_pos**2, q_pos**2, q_vel**2, q_vel**2])


@dataclass(frozen=True, eq=False)
class GaussianPrediction:
    """Predicted obstacle positions as independent Gaussians per obstacle and stage.

    Stage ``k`` is time ``t0 + k·dt``; stage 0 is the current estimate.

    Attributes
    ----------
    means : ndarray, shape (M, N+1, 2)
        Predicted mean positions [m].
    covariances : ndarray, shape (M, N+1, 2, 2)
        Predicted position covariances [m²], full (correlated) 2×2 blocks.
    radii : ndarray, shape (M,)
        Obstacle radii [m].

    The constructor copies and validates its inputs: finite values, matching
    shapes, symmetric positive semidefinite covariances, non-negative radii.
    An :class:`~sqpnav.errors.InputError` names the field and obstacle.
    """

    means: FloatArray
    covariances: FloatArray
    radii: FloatArray

    def __init__(self, means: ArrayLike, covariances: ArrayLike, radii: ArrayLike) -> None:
        mu = as_array("means", means, bound=_MAX_MEAN)
        if mu.ndim != 3 or mu.shape[2] != 2 or mu.shape[1] < 1:
            raise InputError(f"means must have shape (M, N+1, 2), got {mu.shape}")
        m, n1 = mu.shape[0], mu.shape[1]
        cov = as_array("covariances", covariances, (m, n1, 2, 2), bound=_MAX_COV)
        check_psd_2x2("covariances", cov)
        r = radii_array("radii", radii, m)
        cov = 0.5 * (cov + np.swapaxes(cov, -1, -2))
        set_frozen_arrays(self, means=mu, covariances=cov, radii=r)

    @property
    def num_obstacles(self) -> int:
        """Number of obstacles ``M``."""
        return int(self.means.shape[0])

    @property
    def horizon(self) -> int:
        """Number of predicted steps ``N`` (the arrays hold ``N + 1`` stages)."""
        return int(self.means.shape[1]) - 1

    def __setstate__(self, state: dict) -> None:
        """Unpickling and :func:`copy.deepcopy` keep the arrays read-only."""
        restore_frozen(self, state)

    @classmethod
    def empty(cls, horizon: int) -> GaussianPrediction:
        """A prediction with no obstacles over ``horizon`` steps."""
        n1 = positive_int("horizon", horizon) + 1
        return cls(np.zeros((0, n1, 2)), np.zeros((0, n1, 2, 2)), np.zeros(0))

    @classmethod
    def constant_velocity(
        cls,
        states: ArrayLike,
        covariances: ArrayLike,
        radii: ArrayLike,
        horizon: int,
        dt: float,
        q_pos: float = 0.05,
        q_vel: float = 0.2,
        process_noise: ArrayLike | None = None,
    ) -> GaussianPrediction:
        """Closed-form constant-velocity prediction (docs/theory.md), vectorized.

        ``μ_ℓ = F^ℓ μ_0`` and ``P_ℓ = F^ℓ P_0 F^ℓᵀ + Σ_{i<ℓ} F^i Q F^iᵀ`` for
        ``ℓ = 0..N``, equal to ``ℓ`` steps of the one-step recursion.

        Parameters
        ----------
        states : array, shape (M, 4)
            Track means ``[x, y, vx, vy]`` [m, m, m/s, m/s].
        covariances : array, shape (M, 4, 4)
            Track covariances (symmetric PSD).
        radii : array, shape (M,)
            Obstacle radii [m].
        horizon : int
            Number of steps ``N``.
        dt : float
            Step length [s].
        q_pos, q_vel : float
            Per-step process-noise standard deviations [m], [m/s] of the
            diagonal ``Q``; ignored when ``process_noise`` is given.
        process_noise : array, shape (4, 4), optional
            A full per-step process-noise covariance ``Q`` (symmetric PSD).

        Returns
        -------
        GaussianPrediction
            Means (M, N+1, 2) [m], covariances (M, N+1, 2, 2) [m²], radii (M,) [m];
            ``M = 0`` tracks give an empty prediction.
        """
        n = positive_int("horizon", horizon)
        dt = positive("dt", dt, MAX_DT)
        x0 = as_array("states", states, (None, 4), bound=MAX_COORDINATE)
        m = x0.shape[0]
        p0 = as_array("covariances", covariances, (m, 4, 4), bound=MAX_VARIANCE)
        check_psd("covariances", p0)
        if process_noise is None:
            Q = cv_process_noise_diag(q_pos, q_vel)
        else:
            Q = as_array("process_noise", process_noise, (4, 4), bound=MAX_VARIANCE)
            check_psd("process_noise", Q[None])
        r = radii_array("radii", radii, m)
        # F^ℓ = [[I, t I], [0, I]] with t = ℓ·dt, so the position block of a
        # congruence F^ℓ S F^ℓᵀ is S_pp + t (S_pv + S_vp) + t² S_vv, and
        # Σ_{i<ℓ} F^i Q F^iᵀ needs only Σ_{i<ℓ} 1, i·dt, (i·dt)² (closed forms):
        # both are a (N+1, 3) basis times three 2×2 blocks
        p0 = 0.5 * (p0 + np.swapaxes(p0, -1, -2))
        Q = 0.5 * (Q + Q.T)
        ell = np.arange(n + 1, dtype=np.float64)
        t = ell * dt
        means = x0[:, None, :2] + t[None, :, None] * x0[:, None, 2:]  # (M, N+1, 2)
        basis_p = np.column_stack([np.ones(n + 1), t, t * t])  # (N+1, 3)
        basis_q = np.column_stack(
            [ell, 0.5 * ell * (ell - 1.0) * dt, (ell - 1.0) * ell * (2.0 * ell - 1.0) / 6.0 * dt**2]
        )
        blocks_p = np.stack(
            [p0[:, :2, :2], p0[:, :2, 2:] + p0[:, 2:, :2], p0[:, 2:, 2:]], axis=1
        ).reshape(m, 3, 4)
        blocks_q = np.stack([Q[:2, :2], Q[:2, 2:] + Q[2:, :2], Q[2:, 2:]]).reshape(3, 4)
        covs = (basis_p @ blocks_p + basis_q @ blocks_q).reshape(m, n + 1, 2, 2)
        # exactly symmetric: p0 and Q are symmetrized first and every (a, b)
        # entry is computed like its (b, a) twin
        # PSD by construction (congruences and sums of PSD matrices): no re-validation
        return cls._trusted(means, covs, r)

    @classmethod
    def _trusted(
        cls, means: FloatArray, covariances: FloatArray, radii: FloatArray
    ) -> GaussianPrediction:
        """Wrap arrays already known to be valid (internal fast path; takes ownership)."""
        obj = object.__new__(cls)
        c = np.ascontiguousarray
        set_frozen_arrays(
            obj,
            means=c(means, dtype=np.float64),
            covariances=c(covariances, dtype=np.float64),
            radii=c(radii, dtype=np.float64),
        )
        return obj

    def with_robot_uncertainty(self, robot_covariance: ArrayLike) -> GaussianPrediction:
        """Add the robot's position covariance (2, 2) or (N+1, 2, 2) [m²] to every obstacle.

        The relative position ``p − o`` of an uncertain robot and an independent
        obstacle has covariance ``Σ_o + Σ_p``. Returns a new prediction; the
        robot covariance must be symmetric PSD.
        """
        rc = as_array("robot_covariance", robot_covariance)
        if rc.shape == (2, 2):
            rc = np.broadcast_to(rc, (self.horizon + 1, 2, 2))
        elif rc.shape != (self.horizon + 1, 2, 2):
            raise InputError(
                f"robot_covariance must have shape (2, 2) or ({self.horizon + 1}, 2, 2), "
                f"got {rc.shape}"
            )
        check_psd_2x2("robot_covariance", rc)
        return GaussianPrediction(self.means, self.covariances + rc[None], self.radii)

    def truncated(self, horizon: int) -> GaussianPrediction:
        """The first ``horizon + 1`` stages (an integer ``0 <= horizon <= self.horizon``)."""
        horizon = check_truncation(horizon, self.horizon)
        return GaussianPrediction._trusted(
            self.means[:, : horizon + 1].copy(),
            self.covariances[:, : horizon + 1].copy(),
            self.radii.copy(),
        )

    def subset(self, index: ArrayLike) -> GaussianPrediction:
        """The obstacles selected by ``index``: integer indices (M',) or a boolean mask (M,).

        An empty index gives a prediction without obstacles; indices may repeat.
        """
        idx = obstacle_index(index, self.num_obstacles)
        return GaussianPrediction._trusted(self.means[idx], self.covariances[idx], self.radii[idx])

    def sample(self, rng: np.random.Generator, n: int) -> FloatArray:
        """Draw ``n`` independent position samples per obstacle and stage.

        Returns an array of shape (n, M, N+1, 2) [m]. Stages are sampled
        independently (the per-stage marginals, which is what per-stage chance
        constraints speak about). ``rng`` is a :class:`numpy.random.Generator`,
        ``n >= 0`` an integer.
        """
        n = check_sample_args(rng, n)
        chol = _psd_sqrt(self.covariances)  # (M, N+1, 2, 2)
        z = rng.standard_normal((n, *self.means.shape))
        return self.means[None] + np.einsum("mkab,smkb->smka", chol, z)


def restore_frozen(obj: object, state: dict) -> None:
    """Set a frozen prediction's attributes from ``state``, arrays read-only (internal)."""
    for key, value in state.items():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
        object.__setattr__(obj, key, value)


def check_truncation(horizon: int, available: int) -> int:
    """Validate the ``horizon`` of ``truncated`` against the ``available`` steps (internal)."""
    if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer):
        raise InputError(f"horizon must be an integer, got {horizon!r}")
    if not 0 <= horizon <= available:
        raise InputError(
            f"horizon must be in [0, {available}] (the prediction covers {available} steps), "
            f"got {horizon}"
        )
    return int(horizon)


def check_sample_args(rng: object, n: int) -> int:
    """Validate ``sample``'s generator and sample count (internal)."""
    if not isinstance(rng, np.random.Generator):
        raise InputError(
            f"rng must be a numpy.random.Generator (np.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )
    try:
        return nonnegative_int("n", n)
    except ConfigError as exc:
        raise InputError(str(exc)) from None


def obstacle_index(index: ArrayLike, m: int) -> np.ndarray:
    """Validated obstacle selection: int indices in ``[-m, m)`` or a boolean mask (m,)."""
    idx = np.asarray(index)
    if idx.ndim == 0 and idx.dtype.kind in "iu":
        idx = idx.reshape(1)
    if idx.size == 0:
        return np.zeros(0, dtype=np.intp)
    if idx.ndim != 1 or idx.dtype.kind not in "biu":
        raise InputError(
            f"index must be integer obstacle indices or a boolean mask of shape ({m},), "
            f"got {index!r}"
        )
    if idx.dtype.kind == "b":
        if idx.shape != (m,):
            raise InputError(f"a boolean index must have shape ({m},), got {idx.shape}")
        return idx
    out_of_range = (idx < -m) | (idx >= m)
    if np.any(out_of_range):
        bad = int(idx[np.argmax(out_of_range)])
        raise InputError(f"index {bad} is out of range for {m} obstacles")
    return idx


def _psd_sqrt(covs: FloatArray) -> FloatArray:
    """A matrix square root ``L`` with ``L Lᵀ = Σ`` for PSD (possibly singular) 2×2 blocks."""
    w, v = np.linalg.eigh(covs)
    return v * np.sqrt(np.clip(w, 0.0, None))[..., None, :]
