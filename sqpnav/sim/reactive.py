"""The interaction-aware prediction as a policy's predictor (``sqpnav.prediction.reactive``).

:class:`ReactiveCrowdModel` wraps a base predictor (e.g. the wall scenes'
:class:`~sqpnav.sim.adapters.CrowdMotionModel`): each step it updates every sensed
person's reactivity gain from what they did since the last step
(:class:`~sqpnav.prediction.reactive.ReactivityEstimator`), and displaces the base
prediction of the people away from the robot's previous plan
(:func:`~sqpnav.prediction.reactive.deflect`). :class:`~sqpnav.sim.adapters.PlannerPolicy`
hands it each plan (``observe_plan``); before the first plan the robot is taken at constant
velocity.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sqpnav.errors import ConfigError
from sqpnav.prediction import GaussianPrediction
from sqpnav.prediction.reactive import ReactivityEstimator, deflect, deflection

__all__ = ["ReactiveCrowdModel", "robot_path"]


def robot_path(
    plan: np.ndarray | None,
    position: np.ndarray,
    velocity: np.ndarray,
    horizon: int,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The robot's expected positions and velocities (N+1, 2) over the next horizon.

    ``plan`` (P, ≥2) [m]: the previous plan's states (stage 0 one step ago), or
    ``None``. Stage ``k`` is the previous plan's stage ``k + 1`` (the last one extended
    at its final velocity), stage 0 the robot's ``position`` (2,) [m] now; without a plan,
    constant ``velocity`` (2,) [m/s]. Velocities are the forward differences over ``dt``
    [s] (the last repeated).
    """
    n1 = horizon + 1
    pos0 = np.asarray(position, dtype=np.float64)[:2]
    if plan is None or len(plan) < 2:
        steps = np.arange(n1, dtype=np.float64)[:, None] * dt
        vel0 = np.asarray(velocity, dtype=np.float64)[:2]
        return pos0 + steps * vel0, np.broadcast_to(vel0, (n1, 2)).copy()
    p = np.asarray(plan, dtype=np.float64)[:, :2]
    shifted = p[1:]
    last_v = p[-1] - p[-2]
    if shifted.shape[0] < n1:
        extra = shifted[-1] + np.arange(1, n1 - shifted.shape[0] + 1)[:, None] * last_v
        shifted = np.vstack([shifted, extra])
    path = shifted[:n1].copy()
    path[0] = pos0
    vel = np.empty_like(path)
    vel[:-1] = (path[1:] - path[:-1]) / dt
    vel[-1] = vel[-2] if n1 > 1 else np.asarray(velocity, dtype=np.float64)[:2]
    return path, vel


@dataclass
class ReactiveCrowdModel:
    """A base predictor whose people deflect from the robot's plan by their estimated gains.

    Attributes
    ----------
    base : callable ``(observation, horizon, dt) -> GaussianPrediction``
        The prediction without reaction (people first, then static discs).
    estimator : ReactivityEstimator
        The online gain estimator (its repulsion model is the prediction's too).
    conditioned_on : str
        The robot path the people avoid: ``"plan"`` (default), the previous plan shifted by
        one stage; ``"reference"``, the reference the planner is about to track (the
        route follower's stages, :meth:`observe_reference`; the plan where there is none):
        what the robot intends, so that people are predicted to give way to a robot that
        goes on.
    last_gains : ndarray, shape (M,)
        The gains used in the last prediction (diagnostics).
    """

    base: Callable[[Any, int, float], GaussianPrediction]
    estimator: ReactivityEstimator = field(default_factory=ReactivityEstimator)
    conditioned_on: str = "plan"
    last_gains: np.ndarray = field(default_factory=lambda: np.zeros(0), init=False)
    _plan: np.ndarray | None = field(default=None, init=False, repr=False)
    _reference: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.conditioned_on not in ("plan", "reference"):
            raise ConfigError(
                "reactive.conditioned_on must be 'plan' or 'reference', "
                f"got {self.conditioned_on!r}"
            )

    def observe_reference(self, reference: np.ndarray | None) -> None:
        """The reference (N, 2) [m] of stages 1..N the planner is about to track, or None."""
        self._reference = None if reference is None else np.array(reference, dtype=np.float64)

    def reset(self) -> None:
        """Forget the gains and the plan (a new episode); resets the base if it can."""
        self.estimator.reset()
        self._plan = None
        self._reference = None
        self.last_gains = np.zeros(0)
        reset = getattr(self.base, "reset", None)
        if callable(reset):
            reset()

    def observe_plan(self, states: np.ndarray | None) -> None:
        """The plan the robot just made (states (N+1, ≥2), positions first) [m]."""
        self._plan = None if states is None else np.array(states, dtype=np.float64)

    def __call__(self, observation: Any, horizon: int, dt: float) -> GaussianPrediction:
        """The base prediction with every sensed person deflected from the robot's plan."""
        base = self.base(observation, horizon, dt)
        pos = np.asarray(observation.human_positions, dtype=np.float64).reshape(-1, 2)
        vel = np.asarray(observation.human_velocities, dtype=np.float64).reshape(-1, 2)
        m = pos.shape[0]
        ids = observation.human_ids
        ids = np.arange(m) if ids is None else np.asarray(ids).reshape(-1)
        rsum = np.asarray(observation.human_radii, dtype=np.float64).reshape(-1)
        rsum = rsum + float(observation.robot_radius)
        robot_pos = np.asarray(observation.robot_state, dtype=np.float64)[:2]
        robot_vel = np.asarray(observation.robot_velocity, dtype=np.float64)[:2]
        self.estimator.update(ids, pos, vel, rsum, robot_pos, robot_vel, float(observation.dt))
        gains, var = self.estimator.gains(ids)
        self.last_gains = gains
        if m == 0 or not np.any(gains > 0):
            return base
        plan = self._plan
        if self.conditioned_on == "reference" and self._reference is not None:
            # stage 0 (the robot now) then the reference: robot_path drops the first row
            plan = np.vstack([robot_pos, self._reference[:, :2]])
            plan = np.vstack([plan[:1], plan])
        path, path_vel = robot_path(plan, robot_pos, robot_vel, horizon, dt)
        means = base.means[:m]
        p_vel = np.empty_like(means)
        p_vel[:, :-1] = (means[:, 1:] - means[:, :-1]) / dt
        p_vel[:, -1] = p_vel[:, -2] if horizon > 0 else vel
        shift = deflection(self.estimator.model, means, p_vel, path, path_vel, rsum, gains, dt)
        return deflect(base, shift, gains, var)
