"""A data-driven mean prediction of people: constant velocity plus fitted corrections.

Constant velocity (CV) predicts a person at ``p + ℓ·dt·v``. Recorded people
slow down, speed up, turn and keep their distance from each other, and a
tracker's velocity is noisy. :class:`FittedMotion` keeps CV's form and adds
corrections whose weights are fitted **per horizon step** ``ℓ`` by least
squares on recorded trajectories (:func:`fit_motion`):

``μ_ℓ = p + Σ_f c_{ℓ,f} F_f``, with the rotation-equivariant vector features
(:func:`motion_features`)

- ``F_0 = v`` (CV: ``c_{ℓ,0} = ℓ·dt``, the fit may shrink a noisy velocity);
- ``F_1 = (a·u) u`` and ``F_2 = (a·w) w``: the recent acceleration
  ``a = (v − v_prev)/(lag·dt)`` along the walking direction ``u = v/‖v‖``
  (slowing down, speeding up) and across it (``w = u`` turned by +90°:
  turning); ``v_prev`` is the same track's velocity ``lag`` steps earlier
  (``a = 0`` for a track younger than that);
- ``F_3 = Σ_j φ(d_ij) e_ji``: a social-force-style repulsion from the
  other people ``j`` at distance ``d_ij`` (``e_ji`` the unit vector from
  ``j`` to ``i``), ``φ(d) = exp(−(d − 2r)/B)`` for ``d < cutoff`` weighted by
  ``λ + (1 − λ)(1 + cos θ_ij)/2`` (``θ_ij`` between ``u_i`` and the direction
  to ``j``: people react more to those ahead), as in the exponential
  interaction force of D. Helbing, P. Molnár, *Social force model for
  pedestrian dynamics*, Phys. Rev. E 51, 1995, with the anisotropy of
  D. Helbing, I. Farkas, T. Vicsek, *Simulating dynamical features of escape
  panic*, Nature 407, 2000 (there the force is integrated by a simulator,
  here its effect on the displacement at each step is a fitted weight).

CV is the special case ``c = [ℓ·dt, 0, 0, 0]`` (:meth:`FittedMotion.constant_velocity`),
and the least-squares fit contains it, so on the data it is fitted to the
fitted model's mean squared error is never larger than CV's. Whether it is
better on *other* data is a measurement: ``benchmarks/bench_prediction.py``
(ADE/FDE per scene, leave-one-scene-out, and the calibration of its
residuals), reported in ``docs/recorded_people.md``. The covariance of the
prediction is a separate fit of the residuals
(:func:`sqpnav.prediction.calibration.fit_step_noise`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sqpnav._validation import FloatArray, as_array, in_range, positive, positive_int
from sqpnav.errors import InputError

__all__ = [
    "FEATURE_NAMES",
    "FittedMotion",
    "VelocityHistory",
    "displacement_error",
    "fit_motion",
    "motion_features",
]

#: the features of :func:`motion_features`, in order
FEATURE_NAMES: tuple[str, ...] = ("velocity", "accel_along", "accel_across", "social")


def motion_features(
    positions: FloatArray,
    velocities: FloatArray,
    previous_velocities: FloatArray,
    lag_time: float,
    radius: float = 0.3,
    social_range: float = 0.5,
    social_cutoff: float = 3.0,
    anisotropy: float = 0.5,
    still_speed: float = 0.2,
) -> FloatArray:
    """The vector features of every person (see the module docstring).

    Parameters
    ----------
    positions, velocities : ndarray, shape (M, 2)
        Estimated positions [m] and velocities [m/s] of the people seen at one time.
    previous_velocities : ndarray, shape (M, 2)
        Each person's velocity estimate ``lag_time`` earlier [m/s]; NaN rows
        (track too young) give a zero acceleration.
    lag_time : float
        [s], > 0.
    radius : float
        Person radius ``r`` [m] of the repulsion ``exp(−(d − 2r)/B)``.
    social_range : float
        ``B`` [m], > 0.
    social_cutoff : float
        Neighbours farther than this [m] are ignored.
    anisotropy : float
        ``λ`` in [0, 1]: weight of a neighbour straight behind (1 ahead).
    still_speed : float
        Below this speed [m/s] the walking direction is the x axis (a
        standing person's velocity direction is noise).

    Returns
    -------
    ndarray, shape (M, 4, 2)
        ``F_f`` per person, in the order of :data:`FEATURE_NAMES` [m/s, m/s², m/s², 1].
    """
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    v = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
    vp = np.asarray(previous_velocities, dtype=np.float64).reshape(-1, 2)
    m = p.shape[0]
    if v.shape[0] != m or vp.shape[0] != m:
        raise InputError(
            f"positions, velocities and previous_velocities must have M rows, got "
            f"{m}, {v.shape[0]}, {vp.shape[0]}"
        )
    lag = positive("lag_time", lag_time)
    out = np.zeros((m, len(FEATURE_NAMES), 2))
    if m == 0:
        return out
    speed = np.hypot(v[:, 0], v[:, 1])
    moving = speed >= still_speed
    u = np.where(moving[:, None], v / np.where(moving, speed, 1.0)[:, None], [1.0, 0.0])
    w = np.stack([-u[:, 1], u[:, 0]], axis=1)
    acc = np.where(np.isfinite(vp), (v - vp) / lag, 0.0)
    out[:, 0] = v
    out[:, 1] = np.sum(acc * u, axis=1)[:, None] * u
    out[:, 2] = np.sum(acc * w, axis=1)[:, None] * w
    if m > 1:
        diff = p[:, None, :] - p[None, :, :]  # from j to i
        d = np.hypot(diff[..., 0], diff[..., 1])
        np.fill_diagonal(d, np.inf)
        near = d < social_cutoff
        e = diff / np.where(near, d, 1.0)[..., None]
        cos = -np.einsum("ijd,id->ij", e, u)  # direction to j against i's heading
        weight = anisotropy + (1.0 - anisotropy) * 0.5 * (1.0 + cos)
        mag = np.where(near, np.exp(-(d - 2.0 * radius) / social_range) * weight, 0.0)
        out[:, 3] = np.einsum("ij,ijd->id", mag, e)
    return out


@dataclass(frozen=True, eq=False)
class FittedMotion:
    """Per-step weights of the features (see the module docstring).

    Attributes
    ----------
    dt : float
        Prediction step [s].
    coefficients : ndarray, shape (N+1, 4)
        ``c_{ℓ,f}`` for steps ``ℓ = 0..N`` (row 0 is zero: the mean starts at the
        estimate) [s, s², s², m].
    lag : int
        Steps between the velocity and the previous velocity of the acceleration feature.
    radius, social_range, social_cutoff, anisotropy, still_speed : float
        Feature parameters of :func:`motion_features`.
    """

    dt: float
    coefficients: FloatArray
    lag: int = 2
    radius: float = 0.3
    social_range: float = 0.5
    social_cutoff: float = 3.0
    anisotropy: float = 0.5
    still_speed: float = 0.2

    def __post_init__(self) -> None:
        positive("dt", self.dt)
        c = as_array("coefficients", self.coefficients, (None, len(FEATURE_NAMES)))
        if c.shape[0] < 2:
            raise InputError(f"coefficients must cover at least steps 0..1, got {c.shape[0]}")
        c.setflags(write=False)
        object.__setattr__(self, "coefficients", c)
        positive_int("lag", self.lag)
        positive("social_range", self.social_range)
        positive("social_cutoff", self.social_cutoff)
        in_range("anisotropy", self.anisotropy, 0.0, 1.0, low_open=False, high_open=False)

    @classmethod
    def constant_velocity(cls, dt: float, horizon: int, lag: int = 2) -> FittedMotion:
        """The CV model in this form: ``c_ℓ = [ℓ·dt, 0, 0, 0]``."""
        c = np.zeros((positive_int("horizon", horizon) + 1, len(FEATURE_NAMES)))
        c[:, 0] = np.arange(horizon + 1) * dt
        return cls(dt, c, lag)

    @property
    def horizon(self) -> int:
        """Steps ``N`` covered."""
        return int(self.coefficients.shape[0]) - 1

    def features(
        self, positions: FloatArray, velocities: FloatArray, previous_velocities: FloatArray
    ) -> FloatArray:
        """:func:`motion_features` with this model's parameters, shape (M, 4, 2)."""
        return motion_features(
            positions,
            velocities,
            previous_velocities,
            self.lag * self.dt,
            self.radius,
            self.social_range,
            self.social_cutoff,
            self.anisotropy,
            self.still_speed,
        )

    def means(
        self,
        positions: FloatArray,
        velocities: FloatArray,
        previous_velocities: FloatArray,
        horizon: int | None = None,
    ) -> FloatArray:
        """Mean positions (M, N+1, 2) [m] over ``horizon`` steps (default: all fitted).

        Beyond the fitted steps the last step's displacement is extended at the
        velocity of the last fitted step (``c_N − c_{N−1}`` per step).
        """
        n = self.horizon if horizon is None else int(horizon)
        p = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        f = self.features(p, velocities, previous_velocities)
        c = self.coefficients
        if n > self.horizon:
            extra = np.arange(1, n - self.horizon + 1)[:, None] * (c[-1] - c[-2])[None, :]
            c = np.vstack([c, c[-1] + extra])
        disp = np.einsum("lf,mfd->mld", c[: n + 1], f)
        return np.asarray(p[:, None, :] + disp)


def fit_motion(
    features: FloatArray,
    displacements: FloatArray,
    dt: float,
    lag: int = 2,
    ridge: float = 1e-6,
    **feature_parameters: float,
) -> FittedMotion:
    """Least-squares weights per step from recorded displacements.

    Per step ``ℓ ≥ 1``: ``min_c Σ_s ‖y_sℓ − Σ_f c_f F_sf‖² + ridge·S_ℓ‖c − c_CV‖²``
    over the samples ``s`` whose displacement at ``ℓ`` is known (``S_ℓ`` of
    them); the small ridge pulls towards CV (``c_CV = [ℓ·dt, 0, 0, 0]``) only
    where a feature is absent from the data.

    Parameters
    ----------
    features : ndarray, shape (S, 4, 2)
        :func:`motion_features` of each sample (computed with ``lag`` and
        ``feature_parameters``).
    displacements : ndarray, shape (S, N+1, 2)
        True position at ``ℓ`` steps minus the estimated position [m]; NaN where unknown.
    dt : float
        Step [s].
    lag : int
        The features' lag (recorded in the model).
    ridge : float
        Relative ridge weight (>= 0).
    **feature_parameters
        ``radius``, ``social_range``, ``social_cutoff``, ``anisotropy``,
        ``still_speed`` of the features (recorded in the model).

    Returns
    -------
    FittedMotion
    """
    f = np.asarray(features, dtype=np.float64)
    y = np.asarray(displacements, dtype=np.float64)
    k = len(FEATURE_NAMES)
    if f.ndim != 3 or f.shape[1:] != (k, 2):
        raise InputError(f"features must have shape (S, {k}, 2), got {f.shape}")
    if y.ndim != 3 or y.shape[0] != f.shape[0] or y.shape[2] != 2 or y.shape[1] < 2:
        raise InputError(f"displacements must have shape ({f.shape[0]}, N+1, 2), got {y.shape}")
    if not np.all(np.isfinite(f)):
        raise InputError("features must be finite")
    dt = positive("dt", dt)
    n = y.shape[1] - 1
    c = np.zeros((n + 1, k))
    for ell in range(1, n + 1):
        ok = np.all(np.isfinite(y[:, ell]), axis=1)
        s = int(ok.sum())
        prior = np.zeros(k)
        prior[0] = ell * dt
        if s == 0:
            c[ell] = prior
            continue
        fo = f[ok]
        gram = np.einsum("sfd,sgd->fg", fo, fo)
        rhs = np.einsum("sfd,sd->f", fo, y[ok, ell])
        lam = ridge * max(float(np.trace(gram)) / k, 1e-12)
        c[ell] = np.linalg.solve(gram + lam * np.eye(k), rhs + lam * prior)
    return FittedMotion(dt, c, lag, **feature_parameters)


class VelocityHistory:
    """Each track's velocity ``lag`` steps ago, for the acceleration features.

    Call :meth:`update` once per step with the tracks seen at that step; it
    returns, per track, the velocity recorded ``lag`` calls earlier (NaN when
    the track was not seen then) and records the current ones. Tracks not
    seen for more than ``lag`` steps are forgotten.

    Parameters
    ----------
    lag : int
        Steps back (> 0).
    """

    def __init__(self, lag: int = 2) -> None:
        self.lag = positive_int("lag", lag)
        self._step = 0
        self._seen: dict[int, dict[int, FloatArray]] = {}

    def reset(self) -> None:
        """Forget every track."""
        self._step = 0
        self._seen.clear()

    def update(self, ids: np.ndarray, velocities: FloatArray) -> FloatArray:
        """Previous velocities (M, 2) [m/s] of tracks ``ids`` (M,) with velocities (M, 2)."""
        v = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
        keys = [int(i) for i in np.asarray(ids).reshape(-1)]
        if len(keys) != v.shape[0]:
            raise InputError(f"ids and velocities must have M rows, got {len(keys)}, {v.shape[0]}")
        out = np.full((len(keys), 2), np.nan)
        past = self._step - self.lag
        for a, key in enumerate(keys):
            rec = self._seen.get(key)
            if rec is not None and past in rec:
                out[a] = rec[past]
        for a, key in enumerate(keys):
            self._seen.setdefault(key, {})[self._step] = v[a].copy()
        for key in list(self._seen):
            rec = self._seen[key]
            for step in [k for k in rec if k <= past]:
                del rec[step]
            if not rec:
                del self._seen[key]
        self._step += 1
        return out


def displacement_error(errors: FloatArray) -> tuple[float, float]:
    """ADE and FDE [m] of prediction errors (S, N+1, 2) (steps 1..N; NaN skipped).

    ADE: mean Euclidean error over the known steps ``1..N`` of all samples;
    FDE: mean Euclidean error at step ``N`` over the samples where it is known.
    """
    e = np.asarray(errors, dtype=np.float64)
    d = np.hypot(e[:, 1:, 0], e[:, 1:, 1])
    ade = float(np.nanmean(d)) if np.any(np.isfinite(d)) else float("nan")
    last = d[:, -1]
    fde = float(np.nanmean(last)) if np.any(np.isfinite(last)) else float("nan")
    return ade, fde
