"""Constant-velocity Kalman filter for moving obstacles, vectorized over tracks.

State ``x = [x, y, vx, vy]`` [m, m, m/s, m/s], position measurements
``z = H x + v`` with ``H = [I 0]`` and ``v ~ N(0, R)``.

Every function takes a batch of ``T`` tracks: means (T, n), covariances
(T, n, n), measurements (T, m). A single track may also be passed unbatched
(means (n,), covariances (n, n)); the results are then unbatched too.

The public functions validate shapes and finiteness and never modify their
inputs; the underscore helpers are the unchecked kernels the tracker uses on
its hot path.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike
from scipy.stats import chi2

from sqpnav._validation import (
    MAX_COORDINATE,
    MAX_DT,
    MAX_VARIANCE,
    FloatArray,
    as_array,
    check_psd,
    in_range,
    nonnegative,
    positive,
)
from sqpnav.errors import ConfigError, InputError
from sqpnav.prediction.gaussian import cv_process_noise_diag, cv_transition

__all__ = [
    "POSITION_H",
    "ConstantVelocityKF",
    "KalmanUpdate",
    "ProcessNoise",
    "chi2_interval",
    "innovation",
    "kf_predict",
    "kf_update",
    "nees",
    "nis",
    "white_acceleration_noise",
]

POSITION_H: FloatArray = np.hstack([np.eye(2), np.zeros((2, 2))])
"""Measurement matrix ``H`` (2, 4) that observes the position of ``[x, y, vx, vy]``."""
POSITION_H.setflags(write=False)

NoiseModel = Literal["white_acceleration", "diagonal"]
_NOISE_MODELS = ("white_acceleration", "diagonal")


def white_acceleration_noise(q: float, dt: float) -> FloatArray:
    """Discretized continuous white-acceleration process noise ``Q`` (4, 4).

    For ``ẍ = w(t)`` per axis with white noise of spectral density ``q``
    [m²/s³], integrating over one step of length ``dt`` [s] gives::

        Q = q · [[dt³/3 · I, dt²/2 · I],
                 [dt²/2 · I, dt    · I]]

    in the state order ``[x, y, vx, vy]``.
    """
    q = nonnegative("q", q, MAX_VARIANCE)
    dt = positive("dt", dt, MAX_DT)
    Q = np.zeros((4, 4))
    i = np.arange(2)
    Q[i, i] = dt**3 / 3.0
    Q[i + 2, i + 2] = dt
    Q[i, i + 2] = Q[i + 2, i] = dt**2 / 2.0
    return q * Q


@dataclass(frozen=True)
class ProcessNoise:
    """Process-noise model of the constant-velocity filter.

    Parameters
    ----------
    model : {"white_acceleration", "diagonal"}
        ``"white_acceleration"`` (default): the discretized continuous
        white-acceleration model with spectral density ``q``; its per-step
        ``Q`` scales consistently with the step length. ``"diagonal"``: the
        diagonal per-step ``Q = diag(q_pos², q_pos², q_vel², q_vel²)``, fixed per step
        whatever the step length.
    q : float
        Acceleration spectral density [m²/s³] (``model="white_acceleration"``).
        The velocity variance grows by ``q`` per second.
    q_pos, q_vel : float
        Per-step standard deviations [m] and [m/s] (``model="diagonal"``).
    """

    model: NoiseModel = "white_acceleration"
    q: float = 0.25  # [m²/s³]
    q_pos: float = 0.05  # [m]
    q_vel: float = 0.2  # [m/s]

    def __post_init__(self) -> None:
        if self.model not in _NOISE_MODELS:
            raise ConfigError(
                f"process_noise.model must be one of {_NOISE_MODELS}, got {self.model!r}"
            )
        for name in ("q", "q_pos", "q_vel"):
            object.__setattr__(
                self,
                name,
                nonnegative(f"process_noise.{name}", getattr(self, name), MAX_COORDINATE),
            )

    @classmethod
    def white_acceleration(cls, q: float) -> ProcessNoise:
        """White-acceleration noise of spectral density ``q`` [m²/s³]."""
        return cls(model="white_acceleration", q=q)

    @classmethod
    def diagonal(cls, q_pos: float, q_vel: float) -> ProcessNoise:
        """The diagonal per-step noise with std-devs ``q_pos`` [m], ``q_vel`` [m/s]."""
        return cls(model="diagonal", q_pos=q_pos, q_vel=q_vel)

    def matrix(self, dt: float) -> FloatArray:
        """Per-step process-noise covariance ``Q`` (4, 4) for a step of ``dt`` [s]."""
        if self.model == "white_acceleration":
            return white_acceleration_noise(self.q, dt)
        positive("dt", dt, MAX_DT)
        return cv_process_noise_diag(self.q_pos, self.q_vel)


class KalmanUpdate(NamedTuple):
    """Result of a measurement update (batched like the inputs).

    Attributes
    ----------
    mean : ndarray, shape (T, n)
        Posterior means.
    covariance : ndarray, shape (T, n, n)
        Posterior covariances (Joseph form, symmetric PSD).
    innovation : ndarray, shape (T, m)
        Innovations ``y = z − H μ⁻`` [m].
    innovation_covariance : ndarray, shape (T, m, m)
        ``S = H P⁻ Hᵀ + R`` [m²].
    nis : ndarray, shape (T,)
        Normalized innovation squared ``yᵀ S⁻¹ y`` (chi-square with m dof
        when the filter is consistent).
    gain : ndarray, shape (T, n, m)
        Kalman gains ``K = P⁻ Hᵀ S⁻¹``.
    """

    mean: FloatArray
    covariance: FloatArray
    innovation: FloatArray
    innovation_covariance: FloatArray
    nis: FloatArray
    gain: FloatArray


# ----------------------------------------------------------------------------------------------
# unchecked kernels (batched only)


def _sym(P: FloatArray) -> FloatArray:
    return 0.5 * (P + np.swapaxes(P, -1, -2))


def _predict(
    mean: FloatArray, cov: FloatArray, F: FloatArray, Q: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """``μ⁺ = F μ``, ``P⁺ = F P Fᵀ + Q`` for (T, n) / (T, n, n)."""
    return mean @ F.T, _sym(F @ cov @ F.T + Q)


def _innovation(
    mean: FloatArray, cov: FloatArray, z: FloatArray, H: FloatArray, R: FloatArray
) -> tuple[FloatArray, FloatArray]:
    return z - mean @ H.T, _sym(H @ cov @ H.T + R)


def _update(
    mean: FloatArray, cov: FloatArray, z: FloatArray, H: FloatArray, R: FloatArray
) -> KalmanUpdate:
    """Joseph-form update ``P = (I−KH) P⁻ (I−KH)ᵀ + K R Kᵀ`` for a batch."""
    y, S = _innovation(mean, cov, z, H, R)
    HP = H @ cov  # (T, m, n) = (P Hᵀ)ᵀ
    try:
        K = np.swapaxes(np.linalg.solve(S, HP), -1, -2)  # (T, n, m) = P Hᵀ S⁻¹
        Sinv_y = np.linalg.solve(S, y[..., None])[..., 0]
    except np.linalg.LinAlgError as exc:
        raise InputError(
            "innovation covariance S is singular; R must be positive definite"
        ) from exc
    n = mean.shape[-1]
    A = np.eye(n) - K @ H
    P = _sym(A @ cov @ np.swapaxes(A, -1, -2) + K @ R @ np.swapaxes(K, -1, -2))
    new_mean = mean + (K @ y[..., None])[..., 0]
    nis_ = np.einsum("ti,ti->t", y, Sinv_y)
    return KalmanUpdate(new_mean, P, y, S, nis_, K)


# ----------------------------------------------------------------------------------------------
# validated public functions


def _batch(
    mean: ArrayLike, cov: ArrayLike, mean_name: str = "mean", cov_name: str = "covariance"
) -> tuple[FloatArray, FloatArray, bool]:
    m = as_array(mean_name, mean, bound=MAX_COORDINATE)
    single = m.ndim == 1
    if single:
        m = m[None]
    if m.ndim != 2 or m.shape[1] < 1:
        raise InputError(f"{mean_name} must have shape (T, n) or (n,), got {m.shape}")
    t, n = m.shape
    P = as_array(cov_name, cov, bound=MAX_VARIANCE)
    if single and P.shape == (n, n):
        P = P[None]
    if P.shape != (t, n, n):
        want = f"({n}, {n})" if single else f"({t}, {n}, {n})"
        raise InputError(f"{cov_name} must have shape {want}, got {P.shape}")
    check_psd(cov_name, P[0] if single else P)
    return m, P, single


def _measurements(z: ArrayLike, t: int, m: int, single: bool, name: str = "z") -> FloatArray:
    arr = as_array(name, z, bound=MAX_COORDINATE)
    if single and arr.shape == (m,):
        arr = arr[None]
    if arr.shape != (t, m):
        want = f"({m},)" if single else f"({t}, {m})"
        raise InputError(f"{name} must have shape {want}, got {arr.shape}")
    return arr


def _square(name: str, value: ArrayLike, size: int) -> FloatArray:
    arr = as_array(name, value, (size, size), bound=MAX_VARIANCE)
    if np.abs(arr - arr.T).max() > 1e-9 * max(1.0, float(np.abs(arr).max())):
        raise InputError(f"{name} must be symmetric, got {arr.tolist()}")
    check_psd(name, arr)
    return arr


def _measurement_matrix(H: ArrayLike | None, n: int) -> FloatArray:
    if H is None:
        if n != 4:
            raise InputError(f"H is required unless the state has 4 entries, got state size {n}")
        return POSITION_H
    h = as_array("H", H)
    if h.ndim != 2 or h.shape[1] != n:
        raise InputError(f"H must have shape (m, {n}), got {h.shape}")
    return h


def _noise_R(R: ArrayLike, t: int, m: int) -> FloatArray:
    r = as_array("R", R, bound=MAX_VARIANCE)
    if r.shape not in ((m, m), (t, m, m)):
        raise InputError(f"R must have shape ({m}, {m}) or ({t}, {m}, {m}), got {r.shape}")
    if np.abs(r - np.swapaxes(r, -1, -2)).max() > 1e-9 * max(1.0, float(np.abs(r).max())):
        raise InputError("R must be symmetric")
    check_psd("R", r)
    return r


def kf_predict(
    mean: ArrayLike, covariance: ArrayLike, F: ArrayLike, Q: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Kalman time update ``μ⁺ = F μ``, ``P⁺ = F P Fᵀ + Q``.

    Parameters
    ----------
    mean : array, shape (T, n) or (n,)
        Track means.
    covariance : array, shape (T, n, n) or (n, n)
        Track covariances (symmetric PSD).
    F : array, shape (n, n)
        Transition matrix (see :func:`sqpnav.prediction.cv_transition`).
    Q : array, shape (n, n)
        Per-step process-noise covariance (symmetric PSD).

    Returns
    -------
    mean, covariance : ndarray
        Predicted means and (symmetrized) covariances, same shapes as the inputs.
    """
    m, P, single = _batch(mean, covariance)
    n = m.shape[1]
    Fm = as_array("F", F, (n, n))
    Qm = _square("Q", Q, n)
    out_m, out_P = _predict(m, P, Fm, Qm)
    return (out_m[0], out_P[0]) if single else (out_m, out_P)


def innovation(
    mean: ArrayLike,
    covariance: ArrayLike,
    z: ArrayLike,
    R: ArrayLike,
    H: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Innovation ``y = z − H μ`` and its covariance ``S = H P Hᵀ + R``.

    Parameters
    ----------
    mean, covariance : array, shape (T, n), (T, n, n)
        Predicted track means and covariances (symmetric PSD).
    z : array, shape (T, m)
        One measurement per track [m].
    R : array, shape (m, m) or (T, m, m)
        Measurement-noise covariance [m²] (symmetric PSD).
    H : array, shape (m, n), optional
        Measurement matrix; defaults to :data:`POSITION_H` for 4-dim states.

    Returns
    -------
    y : ndarray, shape (T, m)
    S : ndarray, shape (T, m, m)
    """
    mu, P, single = _batch(mean, covariance)
    h = _measurement_matrix(H, mu.shape[1])
    zz = _measurements(z, mu.shape[0], h.shape[0], single)
    y, S = _innovation(mu, P, zz, h, _noise_R(R, mu.shape[0], h.shape[0]))
    return (y[0], S[0]) if single else (y, S)


def kf_update(
    mean: ArrayLike,
    covariance: ArrayLike,
    z: ArrayLike,
    R: ArrayLike,
    H: ArrayLike | None = None,
) -> KalmanUpdate:
    """Kalman measurement update in Joseph form.

    ``K = P⁻ Hᵀ S⁻¹``, ``μ = μ⁻ + K y``,
    ``P = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ``. The Joseph form equals the
    textbook ``(I − K H) P⁻`` for the optimal gain, but stays symmetric and
    positive semidefinite under rounding.

    Parameters
    ----------
    mean, covariance : array, shape (T, n), (T, n, n)
        Predicted (prior) means and covariances (symmetric PSD).
    z : array, shape (T, m)
        One measurement per track [m].
    R : array, shape (m, m) or (T, m, m)
        Measurement-noise covariance [m²], positive definite.
    H : array, shape (m, n), optional
        Measurement matrix; defaults to :data:`POSITION_H` for 4-dim states.

    Returns
    -------
    KalmanUpdate
        Posterior, innovation, ``S``, NIS and gain (unbatched for unbatched input).
    """
    mu, P, single = _batch(mean, covariance)
    h = _measurement_matrix(H, mu.shape[1])
    zz = _measurements(z, mu.shape[0], h.shape[0], single)
    res = _update(mu, P, zz, h, _noise_R(R, mu.shape[0], h.shape[0]))
    if single:
        return KalmanUpdate(*(a[0] for a in res))
    return res


def nis(innovation: ArrayLike, innovation_covariance: ArrayLike) -> FloatArray:
    """Normalized innovation squared ``yᵀ S⁻¹ y``.

    Parameters
    ----------
    innovation : array, shape (T, m) or (m,)
        Innovations ``y`` [m].
    innovation_covariance : array, shape (T, m, m) or (m, m)
        ``S`` [m²], symmetric positive definite.

    Returns
    -------
    ndarray, shape (T,) (or a 0-d array for unbatched input)
        Chi-square distributed with ``m`` degrees of freedom for a consistent filter.
    """
    y, S, single = _batch(innovation, innovation_covariance, "innovation", "innovation_covariance")
    out = _quad(y, S, "innovation_covariance")
    return out[0] if single else out


def nees(truth: ArrayLike, mean: ArrayLike, covariance: ArrayLike) -> FloatArray:
    """Normalized estimation error squared ``(x − μ)ᵀ P⁻¹ (x − μ)``.

    Parameters
    ----------
    truth : array, shape (T, n) or (n,)
        True states.
    mean, covariance : array, shape (T, n), (T, n, n)
        Filter estimates (covariances symmetric positive definite).

    Returns
    -------
    ndarray, shape (T,) (or a 0-d array for unbatched input)
        Chi-square distributed with ``n`` degrees of freedom for a consistent filter.
    """
    mu, P, single = _batch(mean, covariance)
    x = _measurements(truth, mu.shape[0], mu.shape[1], single, "truth")
    out = _quad(x - mu, P, "covariance")
    return out[0] if single else out


def _quad(e: FloatArray, P: FloatArray, name: str) -> FloatArray:
    try:
        sol = np.linalg.solve(P, e[..., None])[..., 0]
    except np.linalg.LinAlgError as exc:
        raise InputError(f"{name} must be positive definite (a matrix is singular)") from exc
    return np.einsum("ti,ti->t", e, sol)


def chi2_interval(dof: int, runs: int = 1, confidence: float = 0.95) -> tuple[float, float]:
    """Two-sided acceptance interval for the average of ``runs`` iid chi-square(dof) values.

    The sum of ``runs`` independent NEES (NIS) values of a consistent filter is
    chi-square with ``runs·dof`` degrees of freedom, so the average lies in
    ``[chi2.ppf(α/2, runs·dof), chi2.ppf(1 − α/2, runs·dof)] / runs`` with
    probability ``confidence = 1 − α``.
    """
    if isinstance(dof, bool) or not isinstance(dof, int | np.integer) or dof < 1:
        raise ConfigError(f"dof must be a positive integer, got {dof!r}")
    if isinstance(runs, bool) or not isinstance(runs, int | np.integer) or runs < 1:
        raise ConfigError(f"runs must be a positive integer, got {runs!r}")
    c = in_range("confidence", confidence, 0.0, 1.0, low_open=True, high_open=True)
    a = 0.5 * (1.0 - c)
    k = int(dof) * int(runs)
    return float(chi2.ppf(a, k)) / runs, float(chi2.ppf(1.0 - a, k)) / runs


# ----------------------------------------------------------------------------------------------
# model object


@dataclass(frozen=True, eq=False)
class ConstantVelocityKF:
    """Constant-velocity Kalman filter with position measurements.

    Parameters
    ----------
    dt : float
        Filter step [s].
    process_noise : ProcessNoise
        Process-noise model (default: white acceleration, ``q = 0.25`` m²/s³).
    measurement_std : float
        Isotropic position-measurement standard deviation [m]; ``R = σ² I``.

    Attributes
    ----------
    F : ndarray, shape (4, 4)
        Transition matrix for ``dt``.
    Q : ndarray, shape (4, 4)
        Per-step process-noise covariance for ``dt``.
    R : ndarray, shape (2, 2)
        Measurement-noise covariance [m²].
    H : ndarray, shape (2, 4)
        Measurement matrix (:data:`POSITION_H`).
    """

    dt: float
    process_noise: ProcessNoise = field(default_factory=ProcessNoise)
    measurement_std: float = 0.1  # [m]
    F: FloatArray = field(init=False, repr=False)
    Q: FloatArray = field(init=False, repr=False)
    R: FloatArray = field(init=False, repr=False)
    H: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        dt = positive("dt", self.dt, MAX_DT)
        if not isinstance(self.process_noise, ProcessNoise):
            raise ConfigError(
                f"process_noise must be a ProcessNoise, got {type(self.process_noise).__name__}"
            )
        std = positive("measurement_std", self.measurement_std, MAX_COORDINATE)
        F = cv_transition(dt)
        Q = self.process_noise.matrix(dt)
        R = std**2 * np.eye(2)
        for arr in (F, Q, R):
            arr.setflags(write=False)
        object.__setattr__(self, "dt", dt)
        object.__setattr__(self, "measurement_std", std)
        object.__setattr__(self, "F", F)
        object.__setattr__(self, "Q", Q)
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "H", POSITION_H)

    def transition(self, dt: float | None = None) -> tuple[FloatArray, FloatArray]:
        """``(F, Q)`` for a step of ``dt`` [s] (default: the filter's ``dt``)."""
        if dt is None:
            return self.F, self.Q
        step = positive("dt", dt, MAX_DT)
        if step == self.dt:
            return self.F, self.Q
        return cv_transition(step), self.process_noise.matrix(step)

    def initiate(
        self, z: ArrayLike, velocity_std: float = 1.0, position_std: float | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """New tracks at measured positions with zero velocity.

        Parameters
        ----------
        z : array, shape (K, 2)
            Measured positions [m].
        velocity_std : float
            Initial velocity standard deviation [m/s] per axis.
        position_std : float, optional
            Initial position standard deviation [m]; defaults to ``measurement_std``.

        Returns
        -------
        mean : ndarray, shape (K, 4)
        covariance : ndarray, shape (K, 4, 4)
            ``diag(σ_p², σ_p², σ_v², σ_v²)`` per track.
        """
        zz = as_array("z", z, (None, 2), bound=MAX_COORDINATE)
        sv = nonnegative("velocity_std", velocity_std, MAX_COORDINATE)
        sp = (
            self.measurement_std
            if position_std is None
            else positive("position_std", position_std, MAX_COORDINATE)
        )
        return _initiate(zz, sp, sv)

    def predict(
        self, mean: ArrayLike, covariance: ArrayLike, dt: float | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Time update over ``dt`` [s] (default: the filter's ``dt``); see :func:`kf_predict`."""
        F, Q = self.transition(dt)
        return kf_predict(mean, covariance, F, Q)

    def innovation(
        self, mean: ArrayLike, covariance: ArrayLike, z: ArrayLike
    ) -> tuple[FloatArray, FloatArray]:
        """Innovation ``y`` (T, 2) and ``S`` (T, 2, 2); see :func:`innovation`."""
        return innovation(mean, covariance, z, self.R, self.H)

    def update(self, mean: ArrayLike, covariance: ArrayLike, z: ArrayLike) -> KalmanUpdate:
        """Joseph-form measurement update with position ``z`` (T, 2) [m]; see :func:`kf_update`."""
        return kf_update(mean, covariance, z, self.R, self.H)


def _initiate(z: FloatArray, pos_std: float, vel_std: float) -> tuple[FloatArray, FloatArray]:
    k = z.shape[0]
    mean = np.zeros((k, 4))
    mean[:, :2] = z
    cov = np.zeros((k, 4, 4))
    i = np.arange(4)
    cov[:, i, i] = np.array([pos_std**2, pos_std**2, vel_std**2, vel_std**2])
    return mean, cov
