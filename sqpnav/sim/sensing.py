"""Sensing modes: what the robot's policy gets to see of the humans.

``ground_truth``
    True human positions and velocities; the prediction is
    ``GaussianPrediction.constant_velocity`` from those states with initial
    covariance ``diag(pos_std², pos_std², vel_std², vel_std²)`` and the
    predictor's per-step process noise ``q_pos``, ``q_vel``.
``tracker``
    Noisy position detections (true position + N(0, detection_std² I)) fed
    each step to ``sqpnav.tracking.Tracker``; the observation holds the
    confirmed tracks' estimates and the prediction is ``Tracker.predict``.

Both modes see only the people within ``detection_range`` [m] of the robot
(centre distance; default: everyone); the tracker mode also misses each of
those independently with probability ``miss_probability`` per step. People
with NaN positions (absent from a recording) are never seen.

Static obstacle discs (walls) within ``static_range`` of the robot, nearest
``max_static`` first, are appended to every prediction as zero-velocity
obstacles with covariance ``static_std² I`` at every stage.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sqpnav._validation import FloatArray, nonnegative, positive
from sqpnav.errors import ConfigError
from sqpnav.prediction import GaussianPrediction
from sqpnav.sim.tentative import append_obstacles

__all__ = [
    "SENSING_MODES",
    "GroundTruthSensor",
    "Sensed",
    "SensingConfig",
    "TrackerSensor",
    "make_sensor",
]

SENSING_MODES = ("ground_truth", "tracker")


@dataclass(frozen=True)
class SensingConfig:
    """Sensing settings (frozen, validated).

    Attributes
    ----------
    mode : str
        ``ground_truth`` or ``tracker``.
    pos_std, vel_std : float
        Initial standard deviations of the ground-truth prediction [m], [m/s].
    q_pos, q_vel : float
        Per-step process noise of the prediction [m], [m/s] (defaults
        0.05, 0.2).
    detection_std : float
        Detection noise of the tracker mode [m].
    static_range : float
        Static discs farther than this from the robot are not reported [m].
    max_static : int
        At most this many (nearest) static discs are reported.
    static_std : float
        Position standard deviation given to static discs [m].
    detection_range : float
        People farther than this from the robot are not detected [m] (inf: no limit).
    miss_probability : float
        Tracker mode: probability, in [0, 1), that a person in range is not
        detected in a step (independent per person and step).
    """

    mode: str = "ground_truth"
    pos_std: float = 0.05
    vel_std: float = 0.1
    q_pos: float = 0.05
    q_vel: float = 0.2
    detection_std: float = 0.1
    static_range: float = 3.0
    max_static: int = 8
    static_std: float = 0.02
    detection_range: float = float("inf")
    miss_probability: float = 0.0

    def __post_init__(self) -> None:
        if self.mode not in SENSING_MODES:
            raise ConfigError(f"mode must be one of {', '.join(SENSING_MODES)}, got {self.mode!r}")
        for name in ("pos_std", "vel_std", "q_pos", "q_vel", "detection_std", "static_std"):
            nonnegative(name, getattr(self, name))
        positive("static_range", self.static_range)
        if not (isinstance(self.detection_range, (int, float)) and self.detection_range > 0):
            raise ConfigError(f"detection_range must be > 0, got {self.detection_range!r}")
        mp = self.miss_probability
        if not (isinstance(mp, (int, float)) and 0.0 <= mp < 1.0):
            raise ConfigError(f"miss_probability must be in [0, 1), got {mp!r}")
        if (
            isinstance(self.max_static, bool)
            or not isinstance(self.max_static, int)
            or self.max_static < 0
        ):
            raise ConfigError(f"max_static must be a non-negative integer, got {self.max_static!r}")

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form."""
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class Sensed:
    """One step's sensed crowd.

    Positions (M, 2) [m], velocities (M, 2) [m/s], radii (M,) [m], static discs (K, 3),
    a predictor ``(horizon, dt) → prediction``, identities (M,) (track ids; person
    indices in ground truth), state covariances (M, 4, 4) or None, this step's raw
    detections (D, 2) [m] (the true positions in ground truth), and the tracker's
    tentative (not yet confirmed) tracks: states ``[x, y, vx, vy]`` (T, 4), covariances
    (T, 4, 4), radii (T,) (``None`` in ground truth, where nobody is unconfirmed).
    """

    positions: FloatArray
    velocities: FloatArray
    radii: FloatArray
    static_discs: FloatArray
    predictor: Callable[[int, float], GaussianPrediction]
    ids: np.ndarray | None = None
    covariances: FloatArray | None = None
    detections: FloatArray | None = None
    tentative_states: FloatArray | None = None
    tentative_covariances: FloatArray | None = None
    tentative_radii: FloatArray | None = None


def _visible(positions: FloatArray, robot_xy: FloatArray, cfg: SensingConfig) -> np.ndarray:
    """Indices of the people present (finite) and within ``detection_range``."""
    d = np.hypot(positions[:, 0] - robot_xy[0], positions[:, 1] - robot_xy[1])
    return np.flatnonzero(np.isfinite(d) & (d <= cfg.detection_range))


def _nearby_discs(discs: FloatArray, robot_xy: FloatArray, cfg: SensingConfig) -> FloatArray:
    if discs.shape[0] == 0 or cfg.max_static == 0:
        return np.zeros((0, 3))
    d = np.hypot(discs[:, 0] - robot_xy[0], discs[:, 1] - robot_xy[1]) - discs[:, 2]
    idx = np.flatnonzero(d <= cfg.static_range)
    idx = idx[np.argsort(d[idx], kind="stable")][: cfg.max_static]
    return np.asarray(discs[idx])


def _with_static(pred: GaussianPrediction, discs: FloatArray, std: float) -> GaussianPrediction:
    if discs.shape[0] == 0:
        return pred
    n1 = pred.horizon + 1
    k = discs.shape[0]
    means = np.broadcast_to(discs[:, None, :2], (k, n1, 2))
    covs = np.broadcast_to(std**2 * np.eye(2), (k, n1, 2, 2))
    return append_obstacles(pred, GaussianPrediction(means, covs, discs[:, 2]))


class GroundTruthSensor:
    """Ground-truth constant-velocity states → Gaussian prediction (see module docstring)."""

    def __init__(self, config: SensingConfig) -> None:
        self.config = config

    def reset(self, dt: float, rng: np.random.Generator) -> None:
        """Start an episode (no state)."""

    def observe(
        self,
        positions: FloatArray,
        velocities: FloatArray,
        radii: FloatArray,
        robot_xy: FloatArray,
        static_discs: FloatArray,
    ) -> Sensed:
        """Sense the crowd at the start of a step."""
        cfg = self.config
        idx = _visible(positions, robot_xy, cfg)
        positions, velocities, radii = positions[idx], velocities[idx], radii[idx]
        states = np.hstack([positions, velocities]).reshape(-1, 4)
        p0 = np.diag([cfg.pos_std**2, cfg.pos_std**2, cfg.vel_std**2, cfg.vel_std**2])
        covs = np.broadcast_to(p0, (states.shape[0], 4, 4)).copy()
        discs = _nearby_discs(static_discs, robot_xy, cfg)
        r = radii.copy()

        def predictor(horizon: int, dt: float) -> GaussianPrediction:
            if states.shape[0] == 0:
                pred = GaussianPrediction.empty(horizon)
            else:
                pred = GaussianPrediction.constant_velocity(
                    states, covs, r, horizon, dt, q_pos=cfg.q_pos, q_vel=cfg.q_vel
                )
            return _with_static(pred, discs, cfg.static_std)

        return Sensed(
            positions.copy(),
            velocities.copy(),
            r,
            discs,
            predictor,
            ids=idx.copy(),
            covariances=covs,
            detections=positions.copy(),
        )


class TrackerSensor:
    """Noisy detections through ``sqpnav.tracking.Tracker`` (see module docstring).

    Parameters
    ----------
    config : SensingConfig
    tracker_options : dict, optional
        Keyword overrides passed to ``Tracker(dt=..., **options)``; the
        measurement noise defaults to ``config.detection_std``.
    """

    def __init__(
        self, config: SensingConfig, tracker_options: dict[str, Any] | None = None
    ) -> None:
        try:
            from sqpnav.tracking import Tracker
        except ImportError as exc:  # pragma: no cover - depends on the checkout
            raise ConfigError("sensing mode 'tracker' needs sqpnav.tracking.Tracker") from exc
        self._tracker_cls = Tracker
        self.config = config
        self.options = dict(tracker_options or {})
        self.options.setdefault("measurement_std", max(config.detection_std, 1e-6))
        self._tracker: Any = None
        self._rng: np.random.Generator | None = None

    def reset(self, dt: float, rng: np.random.Generator) -> None:
        """Start an episode with a fresh tracker and the episode's noise generator."""
        self._tracker = self._tracker_cls(dt=dt, **self.options)
        self._rng = rng

    def observe(
        self,
        positions: FloatArray,
        velocities: FloatArray,
        radii: FloatArray,
        robot_xy: FloatArray,
        static_discs: FloatArray,
    ) -> Sensed:
        """Detect, update the tracker and sense its confirmed tracks."""
        if self._tracker is None or self._rng is None:
            raise ConfigError("TrackerSensor.observe called before reset")
        cfg = self.config
        noise = self._rng.standard_normal(positions.shape) * cfg.detection_std
        idx = _visible(positions, robot_xy, cfg)
        if cfg.miss_probability > 0.0:  # no extra draw otherwise: same noise as without misses
            hit = np.asarray(self._rng.random(positions.shape[0])) >= cfg.miss_probability
            idx = idx[hit[idx]]
        detections = positions[idx] + noise[idx]
        tracks = self._tracker.update(detections, radii[idx])
        m = len(tracks)
        pos = np.array([t.mean[:2] for t in tracks]).reshape(m, 2)
        vel = np.array([t.mean[2:] for t in tracks]).reshape(m, 2)
        rad = np.array([t.radius for t in tracks], dtype=np.float64).reshape(m)
        ids = np.array([t.id for t in tracks], dtype=np.int64).reshape(m)
        covs = np.array([t.covariance for t in tracks], dtype=np.float64).reshape(m, 4, 4)
        discs = _nearby_discs(static_discs, robot_xy, cfg)
        tracker = self._tracker
        cache: dict[tuple[int, float], GaussianPrediction] = {}

        def predictor(horizon: int, dt: float) -> GaussianPrediction:
            key = (horizon, dt)
            if key not in cache:
                cache[key] = _with_static(tracker.predict(horizon, dt), discs, cfg.static_std)
            return cache[key]

        tent = self._tracker.tentative_tracks
        t = len(tent)
        return Sensed(
            pos,
            vel,
            rad,
            discs,
            predictor,
            ids=ids,
            covariances=covs,
            detections=detections,
            tentative_states=np.array([tr.mean for tr in tent], dtype=np.float64).reshape(t, 4),
            tentative_covariances=np.array(
                [tr.covariance for tr in tent], dtype=np.float64
            ).reshape(t, 4, 4),
            tentative_radii=np.array([tr.radius for tr in tent], dtype=np.float64).reshape(t),
        )


def make_sensor(config: SensingConfig) -> GroundTruthSensor | TrackerSensor:
    """The sensor for ``config.mode``."""
    if config.mode == "tracker":
        return TrackerSensor(config)
    return GroundTruthSensor(config)
