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
from sqpnav.errors import ConfigError
from sqpnav.prediction import GaussianPrediction
from sqpnav.prediction.calibration import (
    ConformalScale,
    StepNoise,
    direction_scores,
    fit_step_noise,
    random_directions,
)
from sqpnav.prediction.fitted import (
    FEATURE_NAMES,
    FittedMotion,
    VelocityHistory,
    fit_motion,
    motion_features,
)
from sqpnav.sim.policy import Observation
from sqpnav.sim.recorded import BUILTIN_SCENES, RecordedScene, load_scene
from sqpnav.sim.sensing import SensingConfig, TrackerSensor

__all__ = [
    "CalibratedCrowdModel",
    "PredictionErrors",
    "match_tracks",
    "motion_errors",
    "online_calibration_run",
    "recorded_motion",
    "recorded_step_noise",
    "recorded_velocity_reference",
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
    features : ndarray, shape (S, 4, 2)
        :func:`~sqpnav.prediction.fitted.motion_features` of each prediction
        (velocity lag ``lag`` steps, the other confirmed tracks as neighbours).
    displacements : ndarray, shape (S, N+1, 2)
        True future position minus the estimated position [m] (NaN: absent);
        ``errors = displacements − ℓ·dt·velocities``.
    """

    errors: FloatArray
    velocities: FloatArray
    track_covariances: FloatArray
    times: np.ndarray
    features: FloatArray
    displacements: FloatArray


def match_tracks(estimates: FloatArray, truth: FloatArray, match_distance: float) -> np.ndarray:
    """Greedy nearest-first matching of track estimates to true people.

    Parameters
    ----------
    estimates : ndarray, shape (M, 2)
        Track positions [m].
    truth : ndarray, shape (P, 2)
        True positions [m] (NaN rows: absent).
    match_distance : float
        Largest matched distance [m].

    Returns
    -------
    ndarray of int, shape (M,)
        The person of each track, −1 when unmatched (one track per person).
    """
    m, p_count = estimates.shape[0], truth.shape[0]
    d = np.hypot(*(estimates[:, None, :] - truth[None, :, :]).transpose(2, 0, 1))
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
    return person


def scene_prediction_errors(
    scene: RecordedScene,
    horizon: int,
    sensing: SensingConfig | None = None,
    seed: int = 0,
    match_distance: float = 0.5,
    lag: int = 2,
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
    lag : int
        Steps back to the previous velocity estimate of the same track (features).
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
    feats: list[FloatArray] = []
    disps: list[FloatArray] = []
    history = VelocityHistory(lag)
    for t in range(t_count):
        sensed = sensor.observe(pos[:, t], vel[:, t], radii, np.zeros(2), np.zeros((0, 3)))
        m = sensed.positions.shape[0]
        assert sensed.ids is not None
        previous = history.update(sensed.ids, sensed.velocities)
        if m == 0:
            continue
        features = motion_features(sensed.positions, sensed.velocities, previous, lag * scene.dt)
        person = match_tracks(sensed.positions, pos[:, t], match_distance)
        ok = np.flatnonzero(person >= 0)
        if ok.size == 0:
            continue
        steps = t + np.arange(n + 1)
        inside = steps < t_count
        fut = np.full((ok.size, n + 1, 2), np.nan)
        fut[:, inside] = pos[person[ok]][:, steps[inside]]
        disp = fut - sensed.positions[ok, None, :]
        errs.append(disp - ell[None, :, None] * sensed.velocities[ok, None, :])
        disps.append(disp)
        feats.append(features[ok])
        vels.append(sensed.velocities[ok])
        assert sensed.covariances is not None
        covs.append(sensed.covariances[ok])
        times.append(np.full(ok.size, t))
    if not errs:
        z = np.zeros((0, n + 1, 2))
        return PredictionErrors(
            z,
            np.zeros((0, 2)),
            np.zeros((0, 4, 4)),
            np.zeros(0, dtype=int),
            np.zeros((0, len(FEATURE_NAMES), 2)),
            z.copy(),
        )
    return PredictionErrors(
        np.concatenate(errs),
        np.concatenate(vels),
        np.concatenate(covs),
        np.concatenate(times),
        np.concatenate(feats),
        np.concatenate(disps),
    )


@functools.lru_cache(maxsize=8)
def _scene_errors(name: str, dt: float, horizon: int) -> PredictionErrors:
    return scene_prediction_errors(load_scene(name, dt), horizon)


@functools.lru_cache(maxsize=8)
def recorded_motion(exclude: str = "", dt: float = 0.25, horizon: int = 10) -> FittedMotion:
    """:class:`~sqpnav.prediction.fitted.FittedMotion` fitted on the shipped scenes except one.

    The same tracked scenes as :func:`recorded_step_noise` (tracker, 0.1 m, 5 %
    misses); cached per arguments.
    """
    train = [_scene_errors(s, dt, horizon) for s in BUILTIN_SCENES if s != exclude]
    return fit_motion(
        np.concatenate([pe.features for pe in train]),
        np.concatenate([pe.displacements for pe in train]),
        dt,
    )


def motion_errors(pe: PredictionErrors, motion: FittedMotion | None) -> FloatArray:
    """Prediction errors (S, N+1, 2) [m] of ``motion``'s means (``None``: constant velocity)."""
    if motion is None:
        return pe.errors
    n = pe.errors.shape[1] - 1
    pred = np.einsum("lf,sfd->sld", motion.coefficients[: n + 1], pe.features)
    return np.asarray(pe.displacements - pred)


@functools.lru_cache(maxsize=8)
def recorded_velocity_reference(exclude: str = "", dt: float = 0.25, horizon: int = 10) -> float:
    """The median track velocity standard deviation [m/s] of the shipped scenes except one.

    Per axis (the square root of the mean of a track's two velocity variances), over
    the confirmed tracks of the same tracked scenes as :func:`recorded_step_noise`:
    the :class:`CalibratedCrowdModel` ``velocity_reference`` of a fit on them (the
    tracks the fitted noise describes are mostly settled ones).
    """
    train = [_scene_errors(s, dt, horizon) for s in BUILTIN_SCENES if s != exclude]
    p = np.concatenate([pe.track_covariances for pe in train])
    return float(np.median(np.sqrt(0.5 * (p[:, 2, 2] + p[:, 3, 3]))))


@functools.lru_cache(maxsize=8)
def recorded_step_noise(
    exclude: str = "",
    dt: float = 0.25,
    horizon: int = 10,
    tail_delta: float = 0.01,
    mean: str = "cv",
) -> StepNoise:
    """:class:`StepNoise` fitted on the shipped scenes except ``exclude`` (tracker, 0.1 m, 5 %).

    ``mean``: the errors of which mean prediction are fitted, ``"cv"``
    (constant velocity) or ``"fitted"`` (:func:`recorded_motion` on the same
    scenes). Cached per arguments (a fit tracks two or three whole scenes: seconds).
    """
    if mean not in ("cv", "fitted"):
        raise ConfigError(f"mean must be 'cv' or 'fitted', got {mean!r}")
    motion = recorded_motion(exclude, dt, horizon) if mean == "fitted" else None
    errors, velocities = [], []
    for name in BUILTIN_SCENES:
        if name == exclude:
            continue
        pe = _scene_errors(name, dt, horizon)
        errors.append(motion_errors(pe, motion))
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
    motion : FittedMotion, optional
        The mean prediction (:func:`recorded_motion`); default constant velocity.
        ``noise`` should then be fitted to its errors
        (``recorded_step_noise(..., mean="fitted")``).
    velocity_reference : float, optional
        The velocity standard deviation per axis [m/s] of the tracks ``noise`` was
        fitted on (:func:`recorded_velocity_reference`). A track whose own velocity
        variance (the mean of ``observation.human_covariances``' velocity diagonal)
        exceeds its square by ``e`` [m²/s²] gets ``(ℓ·dt)² e I`` added to stage
        ``ℓ``'s covariance (before the online scale): a person tracked for only a few
        steps has a less certain velocity, and their constant-velocity errors grow
        by that much (``docs/recorded_people.md``, "Young tracks"). ``None``
        (default): every track gets the fitted noise alone.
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
        motion: FittedMotion | None = None,
        velocity_reference: float | None = None,
    ) -> None:
        from sqpnav.sim.adapters import CrowdMotionModel

        self.velocity_reference = (
            None
            if velocity_reference is None
            else nonnegative("velocity_reference", velocity_reference)
        )

        self.motion = motion
        self._velocities = VelocityHistory(motion.lag if motion is not None else 2)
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
        self._velocities.reset()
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

    def _add_young_excess(self, base: FloatArray, observation: Observation, t: np.ndarray) -> None:
        """Add the tracks' velocity-uncertainty excess to ``base`` (m, N+1, 2, 2) [m²], in place.

        ``(t_ℓ)² max(0, σ_v² − velocity_reference²)`` on each stage's diagonal, with
        ``σ_v²`` the mean of a track's two velocity variances and ``t`` (N+1,) the
        stage times [s]; nothing without a reference or covariances.
        """
        covs = observation.human_covariances
        m = base.shape[0]
        if self.velocity_reference is None or covs is None or m == 0:
            return
        p = np.asarray(covs, dtype=np.float64).reshape(m, 4, 4)
        excess = np.maximum(0.5 * (p[:, 2, 2] + p[:, 3, 3]) - self.velocity_reference**2, 0.0)
        grow = excess[:, None] * (t**2)[None, :]  # (m, N+1)
        base[:, :, 0, 0] += grow
        base[:, :, 1, 1] += grow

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
        if self.motion is None:
            means[:m] = pos[:, None, :] + t[None, :, None] * vel[:, None, :]
        else:
            ids = observation.human_ids
            if ids is None:
                previous = np.full((m, 2), np.nan)
            else:
                previous = self._velocities.update(np.asarray(ids), vel)
            means[:m] = self.motion.means(pos, vel, previous, int(horizon))
        base = np.empty((m, n1, 2, 2))
        base[:, : n + 1] = self.noise.covariances(vel, n)
        base[:, n + 1 :] = base[:, n : n + 1]  # beyond the fitted steps: the last one
        self._add_young_excess(base, observation, t)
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


def online_calibration_run(
    scene: RecordedScene,
    noise: StepNoise,
    motion: FittedMotion | None = None,
    horizon: int = 10,
    seed: int = 0,
    match_distance: float = 0.5,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Replay a whole scene through the tracker and an online-calibrated model.

    The people are detected every step (0.1 m noise, 5 % misses, no range
    limit) and tracked; :class:`CalibratedCrowdModel` (``online=True``, no
    radius inflation) predicts every confirmed track, learning its scales from
    the detections only; each prediction matched to a true person (as in
    :func:`scene_prediction_errors`) is compared with the recording.

    Returns
    -------
    errors : ndarray, shape (S, N+1, 2)
        True minus predicted position [m] (NaN: absent).
    covariances : ndarray, shape (S, N+1, 2, 2)
        The calibrated predicted covariances [m²].
    scales : ndarray, shape (N+1,)
        The online scales at the end of the scene.
    """
    dt = scene.dt
    cfg = SensingConfig(mode="tracker", detection_std=0.1, miss_probability=0.05)
    sensor = TrackerSensor(cfg)
    sensor.reset(dt, np.random.default_rng(seed))
    model = CalibratedCrowdModel(noise, online=True, robot_speed=0.0, motion=motion)
    pos, vel = scene.positions, scene.velocities
    p_count, t_count = pos.shape[0], pos.shape[1]
    radii = np.full(p_count, 0.3)
    errs: list[FloatArray] = []
    covs: list[FloatArray] = []
    for t in range(t_count):
        s = sensor.observe(pos[:, t], vel[:, t], radii, np.zeros(2), np.zeros((0, 3)))
        obs = Observation(
            time=t * dt,
            step=t,
            dt=dt,
            robot_state=np.zeros(3),
            robot_velocity=np.zeros(2),
            robot_radius=0.3,
            v_max=1.0,
            w_max=1.0,
            goal=np.zeros(2),
            human_positions=s.positions,
            human_velocities=s.velocities,
            human_radii=s.radii,
            human_ids=s.ids,
            human_covariances=s.covariances,
            detections=s.detections,
        )
        pred = model(obs, horizon, dt)
        if s.positions.shape[0] == 0:
            continue
        person = match_tracks(s.positions, pos[:, t], match_distance)
        ok = np.flatnonzero(person >= 0)
        steps = t + np.arange(horizon + 1)
        inside = steps < t_count
        fut = np.full((ok.size, horizon + 1, 2), np.nan)
        fut[:, inside] = pos[person[ok]][:, steps[inside]]
        errs.append(fut - pred.means[ok])
        covs.append(pred.covariances[ok])
    if not errs:
        return (
            np.zeros((0, horizon + 1, 2)),
            np.zeros((0, horizon + 1, 2, 2)),
            model.calibration.scale.copy(),
        )
    return np.concatenate(errs), np.concatenate(covs), model.calibration.scale.copy()
