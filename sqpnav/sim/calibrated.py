"""A policy-side prediction of recorded people, fitted per horizon step and calibrated online.

:class:`CalibratedCrowdModel` is a drop-in for
:class:`~sqpnav.sim.adapters.CrowdMotionModel` (``sqp_policy(...,
motion_model=...)``): constant-velocity means from the sensed states, the
per-step covariance of a :class:`~sqpnav.prediction.calibration.StepNoise`
(along / across each person's velocity), scaled per step by an online
:class:`~sqpnav.prediction.calibration.ConformalScale` that learns, during the
episode, from the errors of its own earlier predictions against this step's
detections (matched to the track by its id and the nearest detection within
``gate`` of the track's estimate). With ``online=False`` the scales stay 1.

:func:`scene_prediction_errors` runs the tracker over a whole recorded scene
(noisy detections, misses) and collects the constant-velocity prediction
errors against the recording's true positions: the data that
:func:`~sqpnav.prediction.calibration.fit_step_noise` fits and the calibration
table (``benchmarks/bench_calibration.py``) evaluates.
:func:`recorded_step_noise` fits it on the shipped scenes except one
(leave-one-scene-out).
"""

from __future__ import annotations

import functools
from collections import deque
from dataclasses import dataclass

import numpy as np

from sqpnav._validation import FloatArray, nonnegative, positive
from sqpnav.prediction import GaussianPrediction
from sqpnav.prediction.calibration import (
    ConformalScale,
    StepNoise,
    direction_scores,
    fit_step_noise,
    random_directions,
)
from sqpnav.sim.policy import Observation
from sqpnav.sim.recorded import BUILTIN_SCENES, RecordedScene, load_scene
from sqpnav.sim.sensing import SensingConfig, TrackerSensor

__all__ = [
    "CalibratedCrowdModel",
    "PredictionErrors",
    "recorded_step_noise",
    "scene_prediction_errors",
]


@dataclass(frozen=True, eq=False)
class PredictionErrors:
    """Constant-velocity predictions from tracker estimates against the truth.

    Attributes
    ----------
    errors : ndarray, shape (S, N+1, 2)
        True minus predicted position at steps ``0..N`` [m] (NaN: person absent).
    velocities : ndarray, shape (S, 2)
        The estimated velocity of each prediction [m/s].
    track_covariances : ndarray, shape (S, 4, 4)
        The tracker's state covariance at prediction time.
    times : ndarray of int, shape (S,)
        Scene step of each prediction.
    """

    errors: FloatArray
    velocities: FloatArray
    track_covariances: FloatArray
    times: np.ndarray


def scene_prediction_errors(
    scene: RecordedScene,
    horizon: int,
    sensing: SensingConfig | None = None,
    seed: int = 0,
    match_distance: float = 0.5,
) -> PredictionErrors:
    """Track a whole recorded scene and collect the CV prediction errors (see the module docstring).

    Each confirmed track is matched to the nearest true person within
    ``match_distance`` [m] of its estimate (one person per track, nearest
    first); unmatched tracks are skipped.

    Parameters
    ----------
    scene : RecordedScene
    horizon : int
        Steps ``N`` of the scene's ``dt``.
    sensing : SensingConfig, optional
        Detection noise and misses (default: tracker, 0.1 m, 5 % misses; no range limit).
    seed : int
        Seeds the detection noise and the misses.
    match_distance : float
        [m].
    """
    cfg = sensing or SensingConfig(mode="tracker", detection_std=0.1, miss_probability=0.05)
    sensor = TrackerSensor(cfg)
    sensor.reset(scene.dt, np.random.default_rng(seed))
    n = int(horizon)
    pos, vel = scene.positions, scene.velocities
    p_count, t_count = pos.shape[0], pos.shape[1]
    radii = np.full(p_count, 0.3)
    ell = np.arange(n + 1) * scene.dt
    errs: list[FloatArray] = []
    vels: list[FloatArray] = []
    covs: list[FloatArray] = []
    times: list[np.ndarray] = []
    for t in range(t_count):
        sensed = sensor.observe(pos[:, t], vel[:, t], radii, np.zeros(2), np.zeros((0, 3)))
        m = sensed.positions.shape[0]
        if m == 0:
            continue
        truth_now = pos[:, t]
        d = np.hypot(*(sensed.positions[:, None, :] - truth_now[None, :, :]).transpose(2, 0, 1))
        d = np.where(np.isfinite(d), d, np.inf)
        person = np.full(m, -1)
        used: set[int] = set()
        for flat in np.argsort(d, axis=None):
            i, j = divmod(int(flat), p_count)
            if d[i, j] > match_distance:
                break
            if person[i] >= 0 or j in used:
                continue
            person[i] = j
            used.add(j)
        ok = np.flatnonzero(person >= 0)
        if ok.size == 0:
            continue
        steps = t + np.arange(n + 1)
        inside = steps < t_count
        fut = np.full((ok.size, n + 1, 2), np.nan)
        fut[:, inside] = pos[person[ok]][:, steps[inside]]
        mean = sensed.positions[ok, None, :] + ell[None, :, None] * sensed.velocities[ok, None, :]
        errs.append(fut - mean)
        vels.append(sensed.velocities[ok])
        assert sensed.covariances is not None
        covs.append(sensed.covariances[ok])
        times.append(np.full(ok.size, t))
    if not errs:
        z = np.zeros((0, n + 1, 2))
        return PredictionErrors(z, np.zeros((0, 2)), np.zeros((0, 4, 4)), np.zeros(0, dtype=int))
    return PredictionErrors(
        np.concatenate(errs), np.concatenate(vels), np.concatenate(covs), np.concatenate(times)
    )


@functools.lru_cache(maxsize=8)
def recorded_step_noise(
    exclude: str = "", dt: float = 0.25, horizon: int = 10, tail_delta: float = 0.01
) -> StepNoise:
    """:class:`StepNoise` fitted on the shipped scenes except ``exclude`` (tracker, 0.1 m, 5 %).

    Cached per arguments (a fit tracks two or three whole scenes: seconds).
    """
    errors, velocities = [], []
    for name in BUILTIN_SCENES:
        if name == exclude:
            continue
        pe = scene_prediction_errors(load_scene(name, dt), horizon)
        errors.append(pe.errors)
        velocities.append(pe.velocities)
    return fit_step_noise(
        np.concatenate(errors), np.concatenate(velocities), dt, tail_delta=tail_delta
    )


class CalibratedCrowdModel:
    """Per-step fitted, online-calibrated prediction (see the module docstring).

    Parameters
    ----------
    noise : StepNoise
        Fitted per-step error model (its ``dt`` should equal the prediction step).
    online : bool
        Learn the per-step scales during the episode (:class:`ConformalScale`).
    delta : float
        Target tail frequency of the online calibration, in (0, 0.5).
    gain : float
        Step size of the online update.
    measurement_std : float
        Detection noise [m] (``R = σ² I`` in the score and the covariance).
    gate : float
        Largest distance [m] between a track's estimate and its matched detection.
    robot_radius, robot_speed : float
        For the swept-segment radius inflation of
        :meth:`sqpnav.sim.adapters.CrowdMotionModel.inflation` [m], [m/s].
    static_std : float
        Position standard deviation of static discs [m].
    seed : int
        Seeds the random score directions (reset with the episode).
    """

    def __init__(
        self,
        noise: StepNoise,
        online: bool = True,
        delta: float = 0.01,
        gain: float = 0.05,
        measurement_std: float = 0.1,
        gate: float = 0.5,
        robot_radius: float = 0.3,
        robot_speed: float = 1.0,
        static_std: float = 0.02,
        seed: int = 0,
    ) -> None:
        from sqpnav.sim.adapters import CrowdMotionModel

        self.noise = noise
        self.online = bool(online)
        self.measurement_std = nonnegative("measurement_std", measurement_std)
        self.gate = positive("gate", gate)
        self.static_std = nonnegative("static_std", static_std)
        self.seed = int(seed)
        self.calibration = ConformalScale(noise.horizon + 1, delta=delta, gain=gain)
        self._inflation = CrowdMotionModel(
            robot_radius=robot_radius, robot_speed=robot_speed
        ).inflation
        self._history: deque[tuple[np.ndarray, FloatArray, FloatArray]] = deque(
            maxlen=noise.horizon
        )
        self._rng = np.random.default_rng(self.seed)

    def reset(self) -> None:
        """Forget the episode: initial scales, no stored predictions, same directions."""
        self.calibration.reset()
        self._history.clear()
        self._rng = np.random.default_rng(self.seed)

    def _learn(self, observation: Observation) -> None:
        ids, det = observation.human_ids, observation.detections
        if ids is None or det is None or len(self._history) == 0:
            return
        pos = np.asarray(observation.human_positions, dtype=np.float64).reshape(-1, 2)
        det = np.asarray(det, dtype=np.float64).reshape(-1, 2)
        if pos.shape[0] == 0 or det.shape[0] == 0:
            return
        d = np.hypot(*(pos[:, None, :] - det[None, :, :]).transpose(2, 0, 1))
        nearest = np.argmin(d, axis=1)
        hit = d[np.arange(pos.shape[0]), nearest] <= self.gate
        z_of = {int(i): det[k] for i, k, h in zip(ids, nearest, hit, strict=True) if h}
        r = self.measurement_std**2 * np.eye(2)
        for lag, (past_ids, means, covs) in enumerate(reversed(self._history), start=1):
            rows = [(a, z_of[int(i)]) for a, i in enumerate(past_ids) if int(i) in z_of]
            if not rows:
                continue
            idx = np.array([a for a, _ in rows])
            z = np.array([zz for _, zz in rows])
            err = z - means[idx, lag]
            n = random_directions(self._rng, (idx.size,))
            scores = direction_scores(err, covs[idx, lag] + r, n)
            self.calibration.update(lag, scores)

    def __call__(self, observation: Observation, horizon: int, dt: float) -> GaussianPrediction:
        """The prediction over ``horizon`` steps of ``dt`` [s] (people, then static discs)."""
        if self.online:
            self._learn(observation)
        pos = np.asarray(observation.human_positions, dtype=np.float64).reshape(-1, 2)
        vel = np.asarray(observation.human_velocities, dtype=np.float64).reshape(-1, 2)
        rad = np.asarray(observation.human_radii, dtype=np.float64).reshape(-1)
        discs = np.asarray(observation.static_discs, dtype=np.float64).reshape(-1, 3)
        m, k = pos.shape[0], discs.shape[0]
        n = min(int(horizon), self.noise.horizon)
        n1 = int(horizon) + 1
        t = np.arange(n1) * dt
        means = np.empty((m + k, n1, 2))
        covs = np.empty((m + k, n1, 2, 2))
        means[:m] = pos[:, None, :] + t[None, :, None] * vel[:, None, :]
        base = np.empty((m, n1, 2, 2))
        base[:, : n + 1] = self.noise.covariances(vel, n)
        base[:, n + 1 :] = base[:, n : n + 1]  # beyond the fitted steps: the last one
        r = self.measurement_std**2 * np.eye(2)
        scale = np.ones(n1)
        scale[: n + 1] = self.calibration.scale[: n + 1]
        scale[n + 1 :] = scale[n]
        covs[:m] = scale[None, :, None, None] ** 2 * (base + r)
        if self.online and observation.human_ids is not None:
            self._history.append((np.asarray(observation.human_ids).copy(), means[:m], base))
        means[m:] = discs[:, None, :2]
        covs[m:] = self.static_std**2 * np.eye(2)
        speeds = np.concatenate([np.hypot(vel[:, 0], vel[:, 1]), np.zeros(k)])
        radii = np.concatenate([rad, discs[:, 2]])
        radii = radii + self._inflation(radii, speeds, dt)
        if m + k == 0:
            return GaussianPrediction.empty(int(horizon))
        return GaussianPrediction(means, covs, radii)
