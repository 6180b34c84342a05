"""Multi-target tracker: CV Kalman filters, chi-square gating, GNN association.

One call of :meth:`Tracker.update` processes one frame of detections:

1. predict every track (tentative and confirmed) by one step;
2. gate detections by squared Mahalanobis distance ``d² ≤ chi2.ppf(p, 2)``;
3. associate by global nearest neighbour with cost ``d² + ln det S`` (the
   negative log-likelihood up to a constant), confirmed tracks first, then
   tentative tracks on the detections that are left;
4. Joseph-form update of the assigned tracks; the others coast (miss);
5. delete tracks after too many consecutive misses;
6. start a tentative track at every unassigned detection;
7. confirm tentative tracks that reached ``confirm_hits`` hits.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sqpnav._validation import (
    MAX_COORDINATE,
    MAX_DT,
    FloatArray,
    as_array,
    in_range,
    nonnegative,
    positive,
    positive_int,
)
from sqpnav.errors import ConfigError, InputError
from sqpnav.prediction.gaussian import GaussianPrediction
from sqpnav.tracking.association import _gnn, _mahalanobis_sq_2d, gate_threshold
from sqpnav.tracking.kalman import ConstantVelocityKF, ProcessNoise, _initiate, _predict, _update

__all__ = ["Track", "Tracker", "TrackerConfig"]

IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class TrackerConfig:
    """Settings of :class:`Tracker` (frozen, validated on construction).

    Parameters
    ----------
    process_noise : ProcessNoise
        Motion noise of the constant-velocity model (default white
        acceleration with ``q = 0.25`` m²/s³).
    measurement_std : float
        Position-measurement standard deviation [m] (``R = σ² I``).
    gate_probability : float
        Probability mass of the chi-square gate, in (0, 1).
    confirm_hits : int
        Hits (associated detections, the birth included) after which a
        tentative track is confirmed.
    max_misses : int
        A confirmed track is deleted after this many consecutive misses.
    tentative_max_misses : int
        A tentative track is deleted after this many consecutive misses
        (default 1: at its first miss).
    init_velocity_std : float
        Initial velocity standard deviation [m/s] per axis of a new track
        (its velocity mean is zero).
    init_position_std : float or None
        Initial position standard deviation [m]; ``None`` uses ``measurement_std``.
    default_radius : float
        Radius [m] of tracks whose detections carry no radius.
    """

    process_noise: ProcessNoise = field(default_factory=ProcessNoise)
    measurement_std: float = 0.1  # [m]
    gate_probability: float = 0.99
    confirm_hits: int = 3
    max_misses: int = 5
    tentative_max_misses: int = 1
    init_velocity_std: float = 1.0  # [m/s]
    init_position_std: float | None = None  # [m]
    default_radius: float = 0.3  # [m]

    def __post_init__(self) -> None:
        if not isinstance(self.process_noise, ProcessNoise):
            raise ConfigError(
                f"process_noise must be a ProcessNoise, got {type(self.process_noise).__name__}"
            )
        set_ = object.__setattr__
        set_(
            self,
            "measurement_std",
            positive("measurement_std", self.measurement_std, MAX_COORDINATE),
        )
        p = in_range("gate_probability", self.gate_probability, 0, 1, low_open=True, high_open=True)
        set_(self, "gate_probability", p)
        for name in ("confirm_hits", "max_misses", "tentative_max_misses"):
            set_(self, name, positive_int(name, getattr(self, name)))
        set_(
            self,
            "init_velocity_std",
            nonnegative("init_velocity_std", self.init_velocity_std, MAX_COORDINATE),
        )
        if self.init_position_std is not None:
            set_(
                self,
                "init_position_std",
                positive("init_position_std", self.init_position_std, MAX_COORDINATE),
            )
        set_(
            self,
            "default_radius",
            nonnegative("default_radius", self.default_radius, MAX_COORDINATE),
        )


@dataclass(frozen=True, eq=False, slots=True)
class Track:
    """Snapshot of one track after a frame (confirmed, or tentative with ``id = -1``).

    Attributes
    ----------
    id : int
        Stable identifier, assigned at confirmation (0, 1, 2, ... per tracker);
        ``-1`` for a tentative track.
    mean : ndarray, shape (4,)
        State estimate ``[x, y, vx, vy]`` [m, m, m/s, m/s] (read-only).
    covariance : ndarray, shape (4, 4)
        State covariance (read-only).
    radius : float
        Obstacle radius [m].
    hits : int
        Number of frames with an associated detection (birth included).
    misses : int
        Consecutive frames without a detection, up to now.
    age : int
        Frames since birth (1 in the frame of birth).
    """

    id: int
    mean: FloatArray
    covariance: FloatArray
    radius: float
    hits: int
    misses: int
    age: int

    @property
    def position(self) -> FloatArray:
        """Estimated position (2,) [m]."""
        return self.mean[:2]

    @property
    def velocity(self) -> FloatArray:
        """Estimated velocity (2,) [m/s]."""
        return self.mean[2:]

    @property
    def position_covariance(self) -> FloatArray:
        """Position covariance (2, 2) [m²]."""
        return self.covariance[:2, :2]


class Tracker:
    """Multi-target tracker for moving obstacles (see the module docstring).

    Parameters
    ----------
    dt : float
        Frame period [s].
    config : TrackerConfig, optional
        Settings; defaults to ``TrackerConfig()``.
    **options
        Field overrides of ``config``, e.g. ``Tracker(dt=0.1, max_misses=8)``.

    Examples
    --------
    >>> trk = Tracker(dt=0.1, confirm_hits=2)
    >>> for k in range(3):
    ...     tracks = trk.update([[0.1 * k, 0.0]])
    >>> [t.id for t in tracks]
    [0]
    >>> trk.predict(horizon=10).means.shape
    (1, 11, 2)
    """

    def __init__(self, dt: float, config: TrackerConfig | None = None, **options: Any) -> None:
        cfg = TrackerConfig() if config is None else config
        if not isinstance(cfg, TrackerConfig):
            raise ConfigError(f"config must be a TrackerConfig, got {type(cfg).__name__}")
        if options:
            names = {f.name for f in dataclasses.fields(TrackerConfig)}
            unknown = sorted(set(options) - names)
            if unknown:
                raise ConfigError(
                    f"unknown Tracker option(s) {unknown}; valid options: {sorted(names)}"
                )
            cfg = dataclasses.replace(cfg, **options)
        self._config = cfg
        self._filter = ConstantVelocityKF(
            dt=dt, process_noise=cfg.process_noise, measurement_std=cfg.measurement_std
        )
        self._gate = gate_threshold(cfg.gate_probability, 2)
        self._init_pos_std = (
            cfg.measurement_std if cfg.init_position_std is None else cfg.init_position_std
        )
        self.reset()

    # ------------------------------------------------------------------ properties

    @property
    def dt(self) -> float:
        """Frame period [s]."""
        return self._filter.dt

    @property
    def config(self) -> TrackerConfig:
        """The tracker's settings."""
        return self._config

    @property
    def filter(self) -> ConstantVelocityKF:
        """The constant-velocity Kalman filter (``F``, ``Q``, ``R`` for ``dt``)."""
        return self._filter

    @property
    def gate(self) -> float:
        """Chi-square gate on ``d²`` (``chi2.ppf(gate_probability, 2)``)."""
        return self._gate

    @property
    def tracks(self) -> list[Track]:
        """Confirmed tracks after the last frame, sorted by id."""
        return list(self._snapshot)

    @property
    def tentative_tracks(self) -> list[Track]:
        """Tentative (not yet confirmed) tracks after the last frame, oldest first.

        Their ``id`` is ``-1`` (ids are assigned at confirmation). A person
        who has just come into view is one of these for ``confirm_hits − 1``
        frames: a planner that must not ignore them can constrain them with
        their (wide) state covariance, see :class:`sqpnav.sim.tentative.TentativePeople`.
        """
        return list(self._tentative_snapshot)

    @property
    def num_tentative(self) -> int:
        """Number of tentative (not yet confirmed) tracks."""
        return int(np.count_nonzero(~self._confirmed))

    @property
    def frame(self) -> int:
        """Number of frames processed since construction or :meth:`reset`."""
        return self._frame

    def reset(self) -> None:
        """Forget every track and restart ids at 0."""
        self._mean: FloatArray = np.zeros((0, 4))
        self._cov: FloatArray = np.zeros((0, 4, 4))
        self._hits: IntArray = np.zeros(0, dtype=np.int64)
        self._misses: IntArray = np.zeros(0, dtype=np.int64)
        self._age: IntArray = np.zeros(0, dtype=np.int64)
        self._ids: IntArray = np.zeros(0, dtype=np.int64)  # -1 while tentative
        self._confirmed: NDArray[np.bool_] = np.zeros(0, dtype=bool)
        self._rad_sum: FloatArray = np.zeros(0)
        self._rad_n: IntArray = np.zeros(0, dtype=np.int64)
        self._next_id = 0
        self._frame = 0
        self._snapshot: tuple[Track, ...] = ()
        self._tentative_snapshot: tuple[Track, ...] = ()

    # ------------------------------------------------------------------ main loop

    def update(
        self,
        detections: ArrayLike,
        radii: ArrayLike | None = None,
        dt: float | None = None,
    ) -> list[Track]:
        """Process one frame of detections.

        Parameters
        ----------
        detections : array, shape (K, 2)
            Detected positions [m]; ``K`` may be 0 (an empty list is accepted).
        radii : array, shape (K,), optional
            Per-detection radii [m]. A track's radius is the mean of the radii
            of its detections; tracks never given one use ``default_radius``.
        dt : float, optional
            Time since the previous frame [s] (default: the tracker's ``dt``).

        Returns
        -------
        list of Track
            The confirmed tracks, sorted by id (same as :attr:`tracks`).
        """
        z = _as_detections(detections)
        k = z.shape[0]
        r = None if radii is None else _as_radii(radii, k)
        F, Q = self._filter.transition(dt)
        cfg = self._config

        if self._mean.shape[0]:
            self._mean, self._cov = _predict(self._mean, self._cov, F, Q)
        self._age += 1

        rows, cols = self._associate(z)
        if rows.size:
            res = _update(
                self._mean[rows], self._cov[rows], z[cols], self._filter.H, self._filter.R
            )
            self._mean[rows] = res.mean
            self._cov[rows] = res.covariance
            if r is not None:
                self._rad_sum[rows] += r[cols]
                self._rad_n[rows] += 1
        hit = np.zeros(self._mean.shape[0], dtype=bool)
        hit[rows] = True
        self._hits[hit] += 1
        self._misses[hit] = 0
        self._misses[~hit] += 1

        limit = np.where(self._confirmed, cfg.max_misses, cfg.tentative_max_misses)
        self._keep(self._misses < limit)

        free = np.ones(k, dtype=bool)
        free[cols] = False
        if np.any(free):
            self._birth(z[free], None if r is None else r[free])

        new = ~self._confirmed & (self._hits >= cfg.confirm_hits)
        n_new = int(np.count_nonzero(new))
        if n_new:
            self._ids[new] = np.arange(self._next_id, self._next_id + n_new)
            self._next_id += n_new
            self._confirmed[new] = True

        self._frame += 1
        self._snapshot = self._make_snapshot(self._confirmed_index())
        self._tentative_snapshot = self._make_snapshot(np.flatnonzero(~self._confirmed))
        return list(self._snapshot)

    def _associate(self, z: FloatArray) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Cascaded GNN: confirmed tracks first, then tentative tracks on the rest."""
        t, k = self._mean.shape[0], z.shape[0]
        empty = np.zeros(0, dtype=np.intp)
        if t == 0 or k == 0:
            return empty, empty
        S = self._cov[:, :2, :2] + self._filter.R
        d2, det = _mahalanobis_sq_2d(self._mean[:, :2], S, z)  # (T, K), (T,)
        cost = d2 + np.log(det)[:, None]
        gated = d2 <= self._gate
        rows_out: list[NDArray[np.intp]] = []
        cols_out: list[NDArray[np.intp]] = []
        free_cols = np.arange(k)
        for group in (np.flatnonzero(self._confirmed), np.flatnonzero(~self._confirmed)):
            if group.size == 0 or free_cols.size == 0:
                continue
            sub = np.ix_(group, free_cols)
            res = _gnn(cost[sub], gated[sub])
            rows_out.append(group[res.rows])
            cols_out.append(free_cols[res.cols])
            free_cols = free_cols[res.unassigned_cols]
        if not rows_out:
            return empty, empty
        return np.concatenate(rows_out), np.concatenate(cols_out)

    def _keep(self, mask: NDArray[np.bool_]) -> None:
        if mask.all():
            return
        self._mean = self._mean[mask]
        self._cov = self._cov[mask]
        self._hits = self._hits[mask]
        self._misses = self._misses[mask]
        self._age = self._age[mask]
        self._ids = self._ids[mask]
        self._confirmed = self._confirmed[mask]
        self._rad_sum = self._rad_sum[mask]
        self._rad_n = self._rad_n[mask]

    def _birth(self, z: FloatArray, r: FloatArray | None) -> None:
        n = z.shape[0]
        mean, cov = _initiate(z, self._init_pos_std, self._config.init_velocity_std)
        ones = np.ones(n, dtype=np.int64)
        self._mean = np.concatenate([self._mean, mean])
        self._cov = np.concatenate([self._cov, cov])
        self._hits = np.concatenate([self._hits, ones])
        self._misses = np.concatenate([self._misses, 0 * ones])
        self._age = np.concatenate([self._age, ones])
        self._ids = np.concatenate([self._ids, -ones])
        self._confirmed = np.concatenate([self._confirmed, np.zeros(n, dtype=bool)])
        self._rad_sum = np.concatenate([self._rad_sum, np.zeros(n) if r is None else r])
        self._rad_n = np.concatenate([self._rad_n, 0 * ones if r is None else ones])

    def _confirmed_index(self) -> NDArray[np.intp]:
        idx = np.flatnonzero(self._confirmed)
        return idx[np.argsort(self._ids[idx], kind="stable")]

    def _radii(self, idx: NDArray[np.intp]) -> FloatArray:
        n = self._rad_n[idx]
        return np.where(
            n > 0, self._rad_sum[idx] / np.maximum(n, 1), self._config.default_radius
        ).astype(np.float64)

    def _make_snapshot(self, idx: NDArray[np.intp]) -> tuple[Track, ...]:
        if idx.size == 0:
            return ()
        mean = self._mean[idx]
        cov = self._cov[idx]
        mean.setflags(write=False)
        cov.setflags(write=False)
        rad = self._radii(idx).tolist()
        ids = self._ids[idx].tolist()
        hits = self._hits[idx].tolist()
        misses = self._misses[idx].tolist()
        age = self._age[idx].tolist()
        return tuple(
            Track(ids[i], mean[i], cov[i], rad[i], hits[i], misses[i], age[i])
            for i in range(idx.size)
        )

    # ------------------------------------------------------------------ prediction

    def predict(self, horizon: int, dt: float | None = None) -> GaussianPrediction:
        """Constant-velocity prediction of the confirmed tracks.

        Obstacle ``j`` of the result is ``tracks[j]`` (sorted by id). The
        process noise is the filter's, discretized for the prediction step:
        with the white-acceleration model the per-step ``Q`` follows ``dt``;
        with the diagonal model it is the same per step whatever ``dt``.

        Parameters
        ----------
        horizon : int
            Number of steps ``N``.
        dt : float, optional
            Prediction step [s] (default: the tracker's ``dt``).

        Returns
        -------
        GaussianPrediction
            Means (M, N+1, 2) [m], covariances (M, N+1, 2, 2) [m²], radii (M,) [m];
            stage 0 is the current estimate.
        """
        n = positive_int("horizon", horizon)
        _, Q = self._filter.transition(dt)
        step = self.dt if dt is None else positive("dt", dt, MAX_DT)
        idx = self._confirmed_index()
        if idx.size == 0:
            return GaussianPrediction.empty(n)
        return GaussianPrediction.constant_velocity(
            self._mean[idx], self._cov[idx], self._radii(idx), n, step, process_noise=Q
        )


def _as_detections(detections: ArrayLike) -> FloatArray:
    z = as_array("detections", detections, bound=MAX_COORDINATE)
    if z.size == 0 and z.shape in ((0,), (0, 2)):
        return np.zeros((0, 2))
    if z.ndim != 2 or z.shape[1] != 2:
        raise InputError(f"detections must have shape (K, 2), got {z.shape}")
    return z


def _as_radii(radii: ArrayLike, k: int) -> FloatArray:
    r = as_array("radii", radii, bound=MAX_COORDINATE)
    if r.shape == (0,) and k == 0:
        return r
    if r.shape != (k,):
        raise InputError(f"radii must have shape ({k},) to match detections, got {r.shape}")
    if np.any(r < 0):
        j = int(np.argmin(r))
        raise InputError(f"radii[{j}] must be >= 0, got {r[j]}")
    return r
