"""People the tracker has not confirmed yet, as short-lived obstacles of the plan.

A multi-target tracker confirms a track after a few detections
(``TrackerConfig.confirm_hits``, 3 by default: 0.5 s at 0.25 s per frame), so a
person who comes into view next to the robot (round a corner, from behind
another person, where a recording starts) is not among the confirmed tracks for
those frames. A planner that constrains only confirmed tracks drives into them.

:class:`TentativePeople` turns the tracker's *tentative* tracks
(:attr:`sqpnav.tracking.Tracker.tentative_tracks`, carried by
:attr:`sqpnav.sim.policy.Observation.tentative_states`) into extra obstacles of
the prediction, with an honest covariance:

- the tentative track's own Kalman state and covariance: after one detection
  the velocity is the tracker's prior (mean 0, ``init_velocity_std`` = 1 m/s
  per axis by default: the speed of a walking person in an unknown
  direction), after two a finite difference with its (large) error;
- propagated with constant velocity (closed form of
  :meth:`~sqpnav.prediction.GaussianPrediction.constant_velocity`) plus a
  velocity random walk of ``accel_std`` per step, so the ellipse grows by about
  ``init_velocity_std`` metres per second ahead;
- only the first ``horizon_time`` seconds of the horizon are constrained: by
  then the track is confirmed (or deleted at its first miss) and the next
  plans predict it as a confirmed person. Later stages are moved out of reach
  (``FAR`` metres further from the robot, along the line from the robot to the
  stage's mean), which makes their chance-constraint rows and their least-risk
  terms inactive. Without this cut the far stages of a 1 m/s velocity prior
  (2.5 m standard deviation at 2.5 s) make every plan violate its constraints
  and the robot stops whenever somebody new is in view;
- a tentative track within ``duplicate_distance`` of a confirmed track's
  estimate is taken to be that person (a detection that fell outside the
  association gate) and left out;
- the radius gets the swept-segment inflation of
  ``sqpnav.sim.geometry.swept_inflation`` (as the crowd model's) with the speed
  estimate.

In :func:`sqpnav.sim.adapters.sqp_policy` this is on by default
(``tentative_people=True``); ``tentative_people=False`` plans on the confirmed
tracks only. Ground-truth sensing has no tentative tracks: no change there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sqpnav._validation import nonnegative, positive
from sqpnav.prediction import GaussianPrediction
from sqpnav.sim.geometry import swept_inflation, velocity_walk_noise
from sqpnav.sim.policy import Observation

__all__ = ["FAR", "TentativePeople", "append_obstacles"]

#: Distance [m] by which the stages beyond ``horizon_time`` are moved out of reach.
FAR = 1.0e3


def append_obstacles(first: GaussianPrediction, second: GaussianPrediction) -> GaussianPrediction:
    """The obstacles of ``first``, then those of ``second`` (same horizon)."""
    if second.num_obstacles == 0:
        return first
    if first.num_obstacles == 0:
        return second
    return GaussianPrediction(
        np.concatenate([first.means, second.means]),
        np.concatenate([first.covariances, second.covariances]),
        np.concatenate([first.radii, second.radii]),
    )


@dataclass(frozen=True)
class TentativePeople:
    """Tentative tracks as obstacles over the first seconds of the horizon (module docstring).

    Attributes
    ----------
    horizon_time : float
        Only stages up to this time ahead [s] constrain the plan (stage 0 is
        now); later stages are out of reach. Default 1.0 s: the time until a
        tentative track is confirmed (0.5 s) plus one replanning step and the
        turn a unicycle needs to start moving aside.
    accel_std : float
        Per-step velocity-change standard deviation per axis [m/s] added on
        top of the track's own covariance.
    duplicate_distance : float
        A tentative track this close [m] to a confirmed track's estimate is
        that confirmed person and is left out.
    robot_radius : float
        [m], for the swept-segment radius inflation.
    robot_speed : float
        Robot speed bound [m/s] for the inflation (0 disables it).
    """

    horizon_time: float = 1.0
    accel_std: float = 0.2
    duplicate_distance: float = 0.5
    robot_radius: float = 0.3
    robot_speed: float = 1.0

    def __post_init__(self) -> None:
        positive("tentative_people.horizon_time", self.horizon_time)
        for name in ("accel_std", "duplicate_distance", "robot_radius", "robot_speed"):
            nonnegative(f"tentative_people.{name}", getattr(self, name))

    def kept(self, observation: Observation) -> np.ndarray:
        """Indices (T',) of the observation's tentative tracks that are new people."""
        states = observation.tentative_states
        if states is None or len(states) == 0:
            return np.zeros(0, dtype=np.intp)
        tp = np.asarray(states, dtype=np.float64).reshape(-1, 4)[:, :2]
        cp = np.asarray(observation.human_positions, dtype=np.float64).reshape(-1, 2)
        if cp.shape[0] == 0:
            return np.arange(tp.shape[0])
        d = np.hypot(*(tp[:, None, :] - cp[None, :, :]).transpose(2, 0, 1))  # (T, M)
        return np.flatnonzero(d.min(axis=1) > self.duplicate_distance)

    def __call__(self, observation: Observation, horizon: int, dt: float) -> GaussianPrediction:
        """The tentative people over ``horizon`` steps of ``dt`` [s] (empty when none).

        Returns
        -------
        GaussianPrediction
            Means (T', N+1, 2) [m], covariances (T', N+1, 2, 2) [m²], inflated
            radii (T',) [m]; stages after ``horizon_time`` moved ``FAR`` out of reach.
        """
        idx = self.kept(observation)
        if idx.size == 0 or observation.tentative_covariances is None:
            return GaussianPrediction.empty(horizon)
        states = np.asarray(observation.tentative_states, dtype=np.float64).reshape(-1, 4)[idx]
        covs = np.asarray(observation.tentative_covariances, dtype=np.float64).reshape(-1, 4, 4)
        radii = np.asarray(observation.tentative_radii, dtype=np.float64).reshape(-1)[idx]
        q = velocity_walk_noise(dt, self.accel_std)
        pred = GaussianPrediction.constant_velocity(
            states, covs[idx], radii, horizon, dt, process_noise=q
        )
        means = np.array(pred.means)
        last = int(np.floor(self.horizon_time / dt + 1e-9))
        if last < horizon:
            robot = np.asarray(observation.robot_state, dtype=np.float64)[:2]
            away = means[:, last + 1 :] - robot
            norm = np.maximum(np.hypot(away[..., 0], away[..., 1]), 1e-9)[..., None]
            means[:, last + 1 :] += FAR * away / norm
        speeds = np.hypot(states[:, 2], states[:, 3])
        r = radii + swept_inflation(radii, speeds, self.robot_radius, self.robot_speed, dt)
        return GaussianPrediction(means, pred.covariances, r)
