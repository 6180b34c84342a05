"""Adapters from planners with ``plan(state, goal, prediction)`` to the simulator's policy.

:class:`PlannerPolicy` wraps any planner whose ``plan`` returns an object
with ``.control`` (2,) = ``[v, ω]``, ``.status`` (an Enum; value
``"solved"`` on success), ``.timings`` (dict of ms) and ``.states``
(N+1, 3), and optionally a ``reset()``. The SQP planner plugs in through
:func:`sqp_policy` (``sqpnav.Planner``) and the deterministic MPC baseline
through :func:`deterministic_policy` (the same SQP with ``δ → 0.5``, i.e.
``z = 0``: the chance constraints become plain distance constraints
``nᵀ(p − μ) ≥ R`` at the mean prediction).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from sqpnav._validation import nonnegative
from sqpnav.baselines.sampling import SamplingConfig, SamplingMPCPlanner
from sqpnav.errors import ConfigError
from sqpnav.prediction import GaussianPrediction
from sqpnav.sim.geometry import swept_inflation, velocity_walk_noise
from sqpnav.sim.policy import (
    Command,
    Decision,
    HolonomicCommand,
    Kinematics,
    Observation,
    UnicycleCommand,
)
from sqpnav.sim.routing import RouteCarrot, RouteReference
from sqpnav.sim.standing import StandingDetour
from sqpnav.sim.tentative import TentativePeople, append_obstacles

__all__ = [
    "BUDGET_CLOCKS",
    "WALL_CROSS_RATIO",
    "WALL_GROWTH_TIME",
    "WALL_PASSING_ROOM",
    "WALL_REACTIVE",
    "CrowdMotionModel",
    "PlannerPolicy",
    "PlannerUnavailable",
    "budget_clock_of",
    "deterministic_policy",
    "sampling_policy",
    "sqp_policy",
]

#: :attr:`CrowdMotionModel.cross_ratio` of the SQP policy on the wall scenes
#: (:data:`sqpnav.sim.scenarios.WALL_LAYOUTS`; see the class notes)
WALL_CROSS_RATIO = 0.5

#: :attr:`CrowdMotionModel.growth_time` [s] of the SQP policy on the wall scenes: the
#: people's covariances stop growing after this lead time (see the class notes)
WALL_GROWTH_TIME = 1.0

#: ``sqp_policy(reactive=)`` of the SQP policy on the wall scenes: ``False``, people are
#: predicted without their reaction to the robot. The interaction-aware prediction
#: (``"plan"``: people deflecting from the robot's previous plan by gains estimated online,
#: :class:`sqpnav.sim.reactive.ReactiveCrowdModel`) gained on development episodes
#: 5000..5079 (266 vs 259 successes of 320) but lost on the benchmark episodes 0..99 per
#: scene (321 vs 329 successes of 400, collisions 25 vs 19; 587 vs 588 of 720 pooled):
#: docs/walls.md, session 12. Kept as an option (``bench_walls.py --arms sqp_reactive``)
WALL_REACTIVE: bool | str = False

#: Room [m] beyond the robot's radius that the SQP policy's route keeps from the walls where
#: the map allows (``sqp_policy(wide_clearance=)``): a person's radius and 0.1 m, so that a
#: person turning a corner passes between the robot and the inner corner
WALL_PASSING_ROOM = 0.4

#: ``(observation, horizon, dt) -> prediction``: a policy's own prediction of the crowd
Predictor = Callable[[Observation, int, float], GaussianPrediction]


class PlannerUnavailable(ConfigError):
    """The requested planner cannot be built in this installation."""


class PlannerPolicy:
    """A policy around a receding-horizon planner.

    Each step it asks the observation for a prediction over ``horizon``
    steps of ``dt`` [s], calls ``planner.plan(robot_state, goal,
    prediction)`` and applies ``result.control``. A status other than
    ``"solved"`` is reported as is; the step counts as a fallback when the
    status says so (``status.is_fallback``, or a value starting with
    ``"fallback"``), and the planner's own fallback control is applied. A
    non-finite control is replaced by a stop and flagged as a fallback.

    Parameters
    ----------
    planner : object
        Has ``plan(state, goal, prediction)`` and optionally ``reset()``.
    name : str
    horizon : int
        Prediction steps requested.
    dt : float
        Prediction step [s].
    predictor : callable ``(observation, horizon, dt) -> GaussianPrediction``, optional
        The policy's own prediction of the crowd (e.g. :class:`CrowdMotionModel`);
        default: the observation's (the sensing mode's) prediction.
    route_lookahead : float, optional
        With a route in the observation (wall scenarios), plan to a carrot this
        many metres ahead on it (:class:`~sqpnav.sim.routing.RouteCarrot`)
        instead of to the goal; ``None``: always the goal.
    route_reference : RouteReference, optional
        With a route in the observation, plan with the per-stage reference along
        it (``planner.plan(..., reference=...)``) and its carrot as the goal
        (:class:`~sqpnav.sim.routing.RouteReference`); takes precedence over
        ``route_lookahead``.
    tentative : callable ``(observation, horizon, dt) -> GaussianPrediction``, optional
        Obstacles for the people the tracker has not confirmed yet (e.g.
        :class:`sqpnav.sim.tentative.TentativePeople`), appended to the
        prediction; ``None``: the prediction alone.
    detour : StandingDetour, optional
        Without a route in the observation, plan with its reference and carrot
        round the people standing in the way when it has one
        (:class:`~sqpnav.sim.standing.StandingDetour`); ``None``: to the goal.

    Notes
    -----
    Maps: when the observation carries a map (``Observation.static_map``) and
    the planner has ``set_static_map``, the planner is handed the map's
    occupancy grid once per map (again only when the map changes).

    The planner's ``model`` attribute (a :class:`~sqpnav.models.DynamicsModel`,
    when it has one) says what it plans for: a model without a heading
    (:class:`~sqpnav.models.Holonomic`) gets the position ``[x, y]`` and its
    first control is sent as a :class:`HolonomicCommand`; a model with velocity
    states (:class:`~sqpnav.models.AccelerationUnicycle`) gets ``[x, y, θ, v,
    ω]`` with the velocities it commanded last (zero after :meth:`reset`) and
    its planned velocity for the step, ``states[1][3:5]``, is sent as the
    :class:`UnicycleCommand`; any other planner gets ``[x, y, θ]`` and its
    control ``[v, ω]`` is the command.
    """

    def __init__(
        self,
        planner: Any,
        name: str,
        horizon: int,
        dt: float,
        predictor: Predictor | None = None,
        route_lookahead: float | None = None,
        route_reference: RouteReference | None = None,
        tentative: Predictor | None = None,
        detour: StandingDetour | None = None,
    ) -> None:
        self.planner = planner
        self.tentative = tentative
        self.detour = detour
        self.name = name
        self.horizon = int(horizon)
        self.dt = float(dt)
        self.predictor = predictor
        model = getattr(planner, "model", None)
        self._holonomic = getattr(model, "heading_index", 2) is None
        self._velocity_states = len(getattr(model, "integrators", ())) > 0
        self._velocity = np.zeros(2)  # the last commanded [v, ω] (velocity-state models)
        #: ``"holonomic"`` for a planner with a heading-free model, else ``"unicycle"``
        self.kinematics: Kinematics = "holonomic" if self._holonomic else "unicycle"
        self.carrot = None if route_lookahead is None else RouteCarrot(route_lookahead)
        self.route_reference = route_reference
        self._map: Any = None

    def reset(self) -> None:
        """Reset the planner's warm start, a stateful predictor and the route for a new episode."""
        self._velocity = np.zeros(2)
        parts = (self.planner, self.predictor, self.carrot, self.route_reference, self.detour)
        for part in parts:
            reset = getattr(part, "reset", None)
            if callable(reset):
                reset()

    def _planner_state(self, observation: Observation) -> np.ndarray:
        """The state the planner's model takes, from the observation."""
        s = np.asarray(observation.robot_state, dtype=np.float64)
        if self._holonomic:
            return s[:2]
        if self._velocity_states:
            return np.concatenate([s[:3], self._velocity])
        return s

    def _use_map(self, observation: Observation) -> None:
        wm = observation.static_map
        setter = getattr(self.planner, "set_static_map", None)
        if wm is None or wm is self._map or not callable(setter):
            return
        setter(wm.grid)
        self._map = wm

    def act(self, observation: Observation) -> Decision:
        """Plan and return the first control."""
        route_ref = None
        if self.route_reference is not None and observation.route is not None:
            route_ref = self.route_reference.reference(observation)
        observe_reference = getattr(self.predictor, "observe_reference", None)
        if callable(observe_reference):  # a predictor conditioned on the robot's intent
            observe_reference(None if route_ref is None else route_ref[0])
        if self.predictor is not None:
            pred = self.predictor(observation, self.horizon, self.dt)
        else:
            pred = observation.predict(self.horizon, self.dt)
        if self.tentative is not None:
            pred = append_obstacles(pred, self.tentative(observation, self.horizon, self.dt))
        self._use_map(observation)
        state = self._planner_state(observation)
        if route_ref is not None:
            ref, goal = route_ref
            res = self.planner.plan(state, goal, pred, reference=ref)
        else:
            goal = observation.goal if self.carrot is None else self.carrot.goal(observation)
            ref = None
            if self.detour is not None and observation.route is None:
                ref, goal = self.detour.reference(observation)
            if ref is None:
                res = self.planner.plan(state, goal, pred)
            else:
                res = self.planner.plan(state, goal, pred, reference=ref)
        observe_plan = getattr(self.predictor, "observe_plan", None)
        if callable(observe_plan):  # an interaction-aware predictor deflects from this plan
            observe_plan(getattr(res, "states", None))
        status = getattr(res, "status", None)
        status_value = None if status is None else str(getattr(status, "value", status))
        u = np.asarray(res.control, dtype=np.float64).reshape(2)
        if self._velocity_states:  # send the velocity planned for this step
            u = np.asarray(res.states[1][3:5], dtype=np.float64).copy()
        is_fb = getattr(status, "is_fallback", None)
        if isinstance(is_fb, bool):
            fallback = is_fb
        else:
            fallback = status_value is not None and status_value.startswith("fallback")
        if not (math.isfinite(u[0]) and math.isfinite(u[1])):
            u = np.zeros(2)
            fallback = True
        self._velocity = u
        states = getattr(res, "states", None)
        timings = getattr(res, "timings", None) or {}
        command: Command = (
            HolonomicCommand(float(u[0]), float(u[1]))
            if self._holonomic
            else UnicycleCommand(float(u[0]), float(u[1]))
        )
        return Decision(
            command,
            status=status_value,
            fallback=fallback,
            planned_states=None if states is None else np.asarray(states),
            prediction=pred,
            timings={str(k): float(v) for k, v in dict(timings).items()},
        )


def default_horizon(dt: float, lookahead: float = 2.5) -> int:
    """Steps covering ``lookahead`` seconds (``sqpnav demo``'s 25 × 0.1 s) at step ``dt``."""
    return max(1, math.ceil(lookahead / dt - 1e-9))


@dataclass(frozen=True)
class CrowdMotionModel:
    """A planner's own constant-velocity model of the people it sees.

    From the observed positions ``p`` and velocities ``v`` (M, 2) it predicts
    ``N`` steps of ``dt`` with :meth:`GaussianPrediction.constant_velocity`,
    initial covariance ``diag(pos_std², pos_std², vel_std², vel_std²)`` and the
    per-step process noise of a velocity random walk: each step the velocity
    changes by ``w ~ N(0, accel_std² I)`` [m/s] and the position then moves
    with the new velocity, so per axis ``Q = accel_std² [[dt², dt], [dt, 1]]``
    (``dt`` the prediction step). That is how a simulated ORCA human moves:
    it holds a velocity and changes it between steps.

    Collisions are checked on the swept segment between samples, the chance
    constraints only at the samples. If both ends of a relative displacement
    ``d`` are at least ``R + a`` apart from the person, the segment between
    them stays at least ``sqrt((R + a)² − (d/2)²)`` away (the chord bound), so
    ``a = sqrt(R² + (d/2)²) − R`` keeps it ≥ ``R``. Each person's radius is
    inflated by that ``a``, with ``R`` = person + ``robot_radius`` and
    ``d = (v_robot_max + ‖v_j‖)·dt`` (the most the two can close in one step).

    Static discs of the observation are appended with zero velocity,
    covariance ``static_std² I`` and no inflation beyond the same chord bound
    with ``d = v_robot_max·dt``.

    A person slower than ``still_speed`` is standing (a simulated ORCA
    human that reached its goal stays there unless another walks through):
    its initial velocity and per-step velocity-change standard deviations
    are both ``still_std``. Not at step 0: there the velocity is the initial
    value, not an observed motion (people start at rest and walk off), so
    at step 0 everyone's initial velocity standard deviation is
    ``start_vel_std`` (``None``: ``vel_std``). The default 0.5 m/s keeps the
    robot's first move clear of people standing next to its start who may
    walk off in any direction at up to 1 m/s: CrowdNav square crossing, 5
    humans, rotate-then-move robot, development episodes 5000..5099,
    collisions 0.04 → 0.01 (``docs/crowd_benchmark.md``).

    Attributes
    ----------
    accel_std : float
        Per-step velocity-change standard deviation per axis of a walking
        person [m/s].
    pos_std, vel_std : float
        Initial position [m] and velocity [m/s] standard deviations of a walking person.
    still_speed : float
        Below this speed [m/s] a person counts as standing.
    still_std : float
        Initial velocity and per-step velocity-change standard deviation of
        a standing person [m/s].
    start_vel_std : float or None
        Initial velocity standard deviation of every person at step 0 [m/s].
    static_std : float
        Position standard deviation of static discs [m].
    robot_radius : float
        [m]; only used for the swept-segment inflation.
    robot_speed : float
        Robot speed bound [m/s] for the inflation (0 disables the inflation).
    cross_ratio : float
        In [0, 1]: the standard deviations of a fast walker's initial velocity
        and velocity changes across its velocity, relative to along it (1:
        isotropic, the default).
    cross_speeds : tuple of float
        ``(low, high)`` [m/s]: the across ratio is 1 up to ``low`` and
        ``cross_ratio`` from ``high`` on, linear in between (:meth:`cross_ratios`).
    growth_time : float or None
        Lead time [s] after which the people's position covariances stop growing:
        every stage after :meth:`growth_stage` gets that stage's covariance (the
        means go on at constant velocity). ``None`` (default): they grow over the
        whole horizon. The planner replans every step, so a far stage is
        constrained again, with a fresh observation, before the robot gets there;
        held at a ``growth_time`` lead, the half-space of stage ``k`` bounds the
        risk under the full model by ``1 − Φ(z·s_c/s_k)``, a per-stage risk that
        rises with ``k`` (``docs/theory.md``, "Risk over the horizon when
        replanning"). :data:`WALL_GROWTH_TIME` on the wall scenes.
    still_pos_std : float or None
        Initial position standard deviation [m] of a standing person (slower than
        ``still_speed``, not at step 0); ``None`` (default): ``pos_std``. Smaller,
        the robot may pass closer to people who stand still (wall scenes,
        development episodes 5000..5039 with 0.02 m: 134 vs 133 successes of 160,
        one more collision; ``docs/walls.md``, session 11): not used by default.

    Notes
    -----
    Across-velocity narrowing. A walking person keeps their direction better
    than their speed: of the simulated ORCA humans in the four wall scenes
    (``orca`` robot, development episodes 5000..5007, constant-velocity
    errors 0.5, 1.25 and 2.5 s ahead), the isotropic model's one-sided
    ``δ = 0.01`` bound is exceeded about 0.01 of the time along the velocity
    at every speed, and across it too below 0.6 m/s (people starting,
    stopping, turning at doors), but only 0.001 of the time at 0.6–0.9 m/s
    and never at ≥ 0.9 m/s; with ``cross_ratio`` 0.5 (:data:`WALL_CROSS_RATIO`)
    across stays within 0.0003–0.005 there, at most half of δ
    (``docs/walls.md``). The recorded ETH/UCY people, pooled over speeds and
    seen through the tracker, show no such anisotropy (fitted
    across/along 0.93–0.99 per step): hence the isotropic default, and
    :data:`WALL_CROSS_RATIO` for the policy on the wall scenes only.
    """

    accel_std: float = 0.1
    pos_std: float = 0.05
    vel_std: float = 0.1
    still_speed: float = 0.05
    still_std: float = 0.01
    start_vel_std: float | None = 0.5
    static_std: float = 0.02
    robot_radius: float = 0.3
    robot_speed: float = 1.0
    cross_ratio: float = 1.0
    cross_speeds: tuple[float, float] = (0.5, 0.9)
    growth_time: float | None = None
    still_pos_std: float | None = None

    def __post_init__(self) -> None:
        for name in (
            "accel_std",
            "pos_std",
            "vel_std",
            "still_speed",
            "still_std",
            "static_std",
            "robot_radius",
        ):
            nonnegative(f"motion_model.{name}", getattr(self, name))
        nonnegative("motion_model.robot_speed", self.robot_speed)
        if not 0.0 <= self.cross_ratio <= 1.0:
            raise ConfigError(
                f"motion_model.cross_ratio must be in [0, 1], got {self.cross_ratio!r}"
            )
        lo, hi = self.cross_speeds
        if not (0.0 <= lo < hi and math.isfinite(hi)):
            raise ConfigError(
                "motion_model.cross_speeds must be (low, high) with 0 <= low < high, "
                f"got {self.cross_speeds!r}"
            )
        if self.start_vel_std is not None:
            nonnegative("motion_model.start_vel_std", self.start_vel_std)
        if self.still_pos_std is not None:
            nonnegative("motion_model.still_pos_std", self.still_pos_std)
        if self.growth_time is not None and not (
            isinstance(self.growth_time, (int, float))
            and math.isfinite(self.growth_time)
            and self.growth_time >= 0.0
        ):
            raise ConfigError(
                "motion_model.growth_time must be None or a finite number >= 0 [s], "
                f"got {self.growth_time!r}"
            )

    def inflation(self, radii: np.ndarray, speeds: np.ndarray, dt: float) -> np.ndarray:
        """Radius inflation ``a`` (M,) [m] for radii (M,) [m] and speeds (M,) [m/s]."""
        return swept_inflation(radii, speeds, self.robot_radius, self.robot_speed, dt)

    def growth_stage(self, dt: float) -> int:
        """The last stage whose covariance grows (``⌊growth_time/dt⌋``, see the notes).

        Only with ``growth_time`` set; the people's covariances of later stages
        equal this stage's.
        """
        if self.growth_time is None:
            raise ConfigError("motion_model.growth_time is None: the covariances always grow")
        return math.floor(self.growth_time / dt + 1e-9)

    def cross_ratios(self, speeds: np.ndarray) -> np.ndarray:
        """Across-velocity standard-deviation ratio (M,) of people at ``speeds`` (M,) [m/s].

        1 up to ``cross_speeds[0]``, ``cross_ratio`` from ``cross_speeds[1]``,
        linear in between.
        """
        lo, hi = self.cross_speeds
        f = np.clip((np.asarray(speeds, dtype=np.float64) - lo) / (hi - lo), 0.0, 1.0)
        return np.asarray(1.0 - f * (1.0 - self.cross_ratio))

    def _noise(self, dt: float, accel_std: float) -> np.ndarray:
        return velocity_walk_noise(dt, accel_std)

    def _narrow_across(self, covs: np.ndarray, vel: np.ndarray, speeds: np.ndarray) -> np.ndarray:
        """Walking people's isotropic covariances (n, N+1, 2, 2) narrowed across their velocity.

        Scaling the initial velocity and the per-step velocity-change standard
        deviations by ``r`` scales the growth of the position variance by ``r²``
        (it is linear in both), so across the unit velocity ``u`` the variance is
        ``pos_std² + r²(σ² − pos_std²)`` where ``σ²`` is the isotropic one.
        """
        r = self.cross_ratios(speeds)
        moving = speeds > 1e-9
        u = np.zeros_like(vel)
        u[moving] = vel[moving] / speeds[moving, None]
        perp = np.stack([-u[:, 1], u[:, 0]], axis=1)  # (n, 2), zero when not moving
        grow = np.maximum(covs[:, :, 0, 0] - self.pos_std**2, 0.0)  # (n, N+1)
        cut = (1.0 - r**2)[:, None] * grow
        outer = perp[:, None, :, None] * perp[:, None, None, :]  # (n, 1, 2, 2)
        return np.asarray(covs - cut[:, :, None, None] * outer)

    def __call__(self, observation: Observation, horizon: int, dt: float) -> GaussianPrediction:
        """The prediction over ``horizon`` steps of ``dt`` [s] (humans, then static discs)."""
        pos = np.asarray(observation.human_positions, dtype=np.float64).reshape(-1, 2)
        vel = np.asarray(observation.human_velocities, dtype=np.float64).reshape(-1, 2)
        rad = np.asarray(observation.human_radii, dtype=np.float64).reshape(-1)
        discs = np.asarray(observation.static_discs, dtype=np.float64).reshape(-1, 3)
        m, k = pos.shape[0], discs.shape[0]
        if m + k == 0:
            return GaussianPrediction.empty(horizon)
        n1 = horizon + 1
        means = np.empty((m + k, n1, 2))
        covs = np.empty((m + k, n1, 2, 2))
        speeds = np.hypot(vel[:, 0], vel[:, 1])
        # at step 0 the velocity is an initial value, not yet an observed motion
        still = (speeds < self.still_speed) & (observation.step > 0)
        v_walk = self.vel_std
        if observation.step == 0 and self.start_vel_std is not None:
            v_walk = self.start_vel_std
        still_pos = self.pos_std if self.still_pos_std is None else self.still_pos_std
        groups = (
            (~still, self.pos_std, v_walk, self.accel_std, True),
            (still, still_pos, self.still_std, self.still_std, False),
        )
        for mask, p_std, v_std, a_std, walking in groups:
            if not np.any(mask):
                continue
            p0 = np.diag([p_std**2] * 2 + [v_std**2] * 2)
            part = GaussianPrediction.constant_velocity(
                np.hstack([pos[mask], vel[mask]]),
                np.broadcast_to(p0, (int(mask.sum()), 4, 4)),
                rad[mask],
                horizon,
                dt,
                process_noise=self._noise(dt, a_std),
            )
            idx = np.flatnonzero(mask)
            means[idx], covs[idx] = part.means, part.covariances
            if walking and self.cross_ratio < 1.0:
                covs[idx] = self._narrow_across(covs[idx], vel[idx], speeds[idx])
        if self.growth_time is not None:
            hold = self.growth_stage(dt)
            covs[:m, hold + 1 :] = covs[:m, hold : hold + 1]
        means[m:] = discs[:, None, :2]
        covs[m:] = self.static_std**2 * np.eye(2)
        radii = np.concatenate([rad, discs[:, 2]])
        radii = radii + self.inflation(radii, np.concatenate([speeds, np.zeros(k)]), dt)
        return GaussianPrediction(means, covs, radii)


def sampling_policy(
    dt: float, robot_radius: float, v_max: float, w_max: float, **overrides: Any
) -> PlannerPolicy:
    """The sampling MPC baseline on the simulator's step.

    Grid 13 × 31 over ``[0, v_max] × [−w_max, w_max]``, horizon 2.5 s, δ 0.01, the
    baseline's weights. In the wall scenarios it gets the map as a cost
    (:meth:`SamplingMPCPlanner.set_static_map`) and drives to a carrot on the
    route ``route_lookahead`` metres ahead (default: the horizon's reach at
    ``v_max``).
    """
    kw: dict[str, Any] = {
        "dt": dt,
        "horizon": default_horizon(dt),
        "v_range": (0.0, v_max),
        "w_range": (-w_max, w_max),
        "robot_radius": robot_radius,
    }
    lookahead = overrides.pop("route_lookahead", None)
    kw.update(overrides)
    cfg = SamplingConfig(**kw)
    if lookahead is None:
        lookahead = max(cfg.horizon * cfg.dt * v_max, 0.5)
    return PlannerPolicy(
        SamplingMPCPlanner(cfg), "sampling", cfg.horizon, cfg.dt, route_lookahead=lookahead
    )


def _import_planner() -> tuple[Any, Any]:
    try:
        from sqpnav.config import PlannerConfig
        from sqpnav.planner import Planner
    except ImportError as exc:
        raise PlannerUnavailable(
            "the SQP planner (sqpnav.planner.Planner) is not available in this installation"
        ) from exc
    return Planner, PlannerConfig


def sqp_policy(
    dt: float,
    robot_radius: float,
    v_max: float,
    w_max: float,
    name: str = "sqp",
    motion_model: CrowdMotionModel | str | None = "default",
    robot_model: str = "crowdnav_unicycle",
    tentative_people: Any = True,
    give_way: bool = True,
    standing_detour: Any = True,
    budget_clock: str = "cpu",
    sight_time: float | None = None,
    wide_clearance: float | str | None = "default",
    reactive: Any = False,
    **overrides: Any,
) -> PlannerPolicy:
    """The chance-constrained SQP planner (``sqpnav.Planner``) as a policy.

    ``robot_model``: the :data:`sqpnav.models.MODELS` name the planner plans
    with — the simulated robot's (``Scenario.robot_model``; default CrowdNav's
    rotate-then-move unicycle). For ``"holonomic"`` the speed limit is
    ``v_max``; for ``"unicycle_accel"`` ``a_max`` bounds the acceleration.

    ``PlannerConfig(horizon=⌈2.5 s/dt⌉, dt, robot_radius, v_bounds=(0,
    v_max), w_bounds=(−w_max, w_max), a_max=v_max/dt, **overrides)``; its time
    budget (``time_budget_ms``, default ``dt / 2``) is measured on the planning
    thread's CPU time (:func:`sqpnav.planner.deadline.cpu_clock`).
    ``a_max = v_max/dt``: the simulated robot sets its velocity directly (no
    inertia, as in CrowdNav), so the planner may stop from full speed in one step.
    ``no_safe_plan="least_risk"`` (the library's default is ``"keep"``): a plan
    with active slack is never driven at speed as it is; the least-risk
    manoeuvre of :mod:`sqpnav.planner.no_safe_plan` is (CrowdNav square crossing
    with 20 people, development episodes 5000..5039: collisions 9 → 5 of 40,
    ``docs/crowd_benchmark.md``); ``no_safe_plan="keep"`` restores it.

    ``motion_model``: the policy's prediction of the people.
    ``"default"``: :class:`CrowdMotionModel` for this robot (velocity random
    walk fitted to ORCA humans, swept-segment radius inflation); a
    :class:`CrowdMotionModel` or any callable ``(observation, horizon, dt) ->
    GaussianPrediction`` (e.g. :class:`sqpnav.sim.calibrated.CalibratedCrowdModel`):
    that one; ``None`` or ``"sensing"``: the observation's prediction unchanged
    (e.g. the tracker's).

    Walls: with a map in the observation the planner gets its grid
    (``Planner.set_static_map``, the static-obstacle term) and, with a route,
    the per-stage reference along it at ``v_max`` with a 1 m carrot
    (:class:`~sqpnav.sim.routing.RouteReference`).

    ``give_way``: at the route's narrow sections (doors) the reference waits
    beside the door while people come through it
    (:class:`~sqpnav.sim.routing.RouteReference` ``give_way``,
    :class:`sqpnav.maps.GiveWay`); only with a route (the wall scenes).
    ``wide_clearance``: the route the robot follows keeps this much [m] from the
    walls where the map allows (``"default"``: ``robot_radius +``
    :data:`WALL_PASSING_ROOM`; ``None``: the observation's route, radius + 0.1 m;
    :class:`~sqpnav.sim.routing.RouteReference`): it takes corners wide, leaving
    the inner corner to the people who turn there (``docs/walls.md``, session 10).
    ``sight_time``: the reference speed limited by the free distance seen along
    the route (``RouteFollower(sight_time=)``, [s]; default ``None``: no limit).
    ``standing_detour``: without a map route, the planner tracks a route round
    the people who stand still between the robot and its goal
    (:class:`sqpnav.sim.standing.StandingDetour`: slower than 0.1 m/s for 1 s, or
    within 0.4 m of where they are over the last 2 s; ``docs/crowd_benchmark.md``,
    sessions 8 and 12); ``True`` (default): one at ``v_max``
    over the planner's horizon, a ``StandingDetour``: that one, ``False`` or
    ``None``: straight to the goal.

    ``budget_clock``: the clock of the time budget. ``"cpu"`` (default): the
    planning thread's CPU time; ``"work"``: a
    :class:`~sqpnav.planner.work_clock.WorkClock`, which advances by an estimate of
    each QP solve's work (iterations and size) instead of measured time, so that
    the same seeds give the same episodes on any machine and under any load;
    ``"wall"``: real time (:func:`sqpnav.planner.deadline.wall_clock`, what a robot
    uses).

    ``reactive``: people who react to the robot are predicted to deflect from its
    previous plan by a per-person gain estimated online
    (:class:`sqpnav.sim.reactive.ReactiveCrowdModel` around the ``motion_model``'s
    prediction, :mod:`sqpnav.prediction.reactive`); ``False`` (default): not,
    ``True`` or ``"plan"``: with the default
    :class:`~sqpnav.prediction.reactive.ReactivityEstimator`, a ``ReactivityEstimator``:
    that one; ``"reference"``: people avoid the reference the robot is about to track
    instead of its previous plan (``ReactiveCrowdModel(conditioned_on=)``).

    ``tentative_people``: with tracker sensing, the people the tracker has not
    confirmed yet constrain the first second of the plan
    (:class:`sqpnav.sim.tentative.TentativePeople`); ``True`` (default): with
    this robot's radius and speed, a ``TentativePeople``: that one, ``False`` or
    ``None``: confirmed tracks only.
    """
    planner_cls, config_cls = _import_planner()
    from sqpnav.models import make_model

    model = make_model(robot_model)
    kw: dict[str, Any] = {
        "horizon": default_horizon(dt),
        "dt": dt,
        "robot_radius": robot_radius,
        "v_bounds": (0.0, v_max),
        "w_bounds": (-w_max, w_max),
        "a_max": v_max / dt,
        "no_safe_plan": "least_risk",
    }
    kw.update(overrides)
    cfg = config_cls(**kw)
    predictor: Predictor | None
    if motion_model == "default":
        predictor = CrowdMotionModel(robot_radius=robot_radius, robot_speed=v_max)
    elif motion_model is None or motion_model == "sensing":
        predictor = None
    elif isinstance(motion_model, CrowdMotionModel) or callable(motion_model):
        predictor = motion_model
    else:
        raise ConfigError(
            "motion_model must be 'default', 'sensing', None, a CrowdMotionModel or a callable, "
            f"got {motion_model!r}"
        )
    if reactive is not False and reactive is not None:
        predictor = _reactive_predictor(predictor, reactive)
    # the time budget on the planning thread's CPU time by default: a shared machine's
    # load must not change the benchmark's outcomes (see sqpnav.planner.deadline.cpu_clock);
    # "work" makes them independent of the machine altogether
    clock = budget_clock_of(budget_clock)
    tentative: Predictor | None = _optional_part(
        "tentative_people",
        tentative_people,
        TentativePeople,
        lambda: TentativePeople(robot_radius=robot_radius, robot_speed=v_max),
    )
    detour = _optional_part(
        "standing_detour",
        standing_detour,
        StandingDetour,
        lambda: StandingDetour(v_max, cfg.horizon, cfg.dt),
    )
    planner = planner_cls(cfg, model=model, clock=clock)
    if wide_clearance == "default":
        wide_clearance = robot_radius + WALL_PASSING_ROOM
    elif wide_clearance is not None and not (
        isinstance(wide_clearance, (int, float))
        and math.isfinite(wide_clearance)
        and wide_clearance > 0
    ):
        raise ConfigError(
            f"wide_clearance must be 'default', None or a number > 0 [m], got {wide_clearance!r}"
        )
    route = RouteReference(
        v_max,
        cfg.horizon,
        cfg.dt,
        lookahead=1.0,
        give_way=give_way,
        sight_time=sight_time,
        wide_clearance=wide_clearance,
    )
    return PlannerPolicy(
        planner,
        name,
        cfg.horizon,
        cfg.dt,
        predictor,
        route_reference=route,
        tentative=tentative,
        detour=detour,
    )


def _reactive_predictor(predictor: Predictor | None, reactive: Any) -> Predictor:
    """``predictor`` (``None``: the observation's) wrapped in a ReactiveCrowdModel."""
    from sqpnav.prediction.reactive import ReactivityEstimator
    from sqpnav.sim.reactive import ReactiveCrowdModel

    conditioned_on = "plan"
    if reactive in ("plan", "reference"):
        conditioned_on, reactive = reactive, True
    if reactive is True:
        estimator = ReactivityEstimator()
    elif isinstance(reactive, ReactivityEstimator):
        estimator = reactive
    else:
        raise ConfigError(
            "reactive must be True, False, 'plan', 'reference' or a ReactivityEstimator, "
            f"got {reactive!r}"
        )

    def observed(observation: Observation, horizon: int, dt: float) -> GaussianPrediction:
        return observation.predict(horizon, dt)

    base = predictor if predictor is not None else observed
    return ReactiveCrowdModel(base, estimator, conditioned_on=conditioned_on)


#: the names of :func:`sqp_policy`'s ``budget_clock``
BUDGET_CLOCKS = ("cpu", "work", "wall")


_Part = TypeVar("_Part")


def _optional_part(
    name: str, value: object, kind: type[_Part], make: Callable[[], _Part]
) -> _Part | None:
    """An optional part of a policy: ``True`` → ``make()``, ``False``/``None`` → none.

    A ``kind`` is used as it is; anything else is a :class:`ConfigError` naming ``name``.
    """
    if value is True:
        return make()
    if value is False or value is None:
        return None
    if isinstance(value, kind):
        return value
    raise ConfigError(f"{name} must be True, False, None or a {kind.__name__}, got {value!r}")


def budget_clock_of(name: str) -> Any:
    """The time budget's clock named ``name`` (one of :data:`BUDGET_CLOCKS`).

    ``"cpu"``: :func:`~sqpnav.planner.deadline.cpu_clock`; ``"work"``: a new
    :class:`~sqpnav.planner.work_clock.WorkClock`; ``"wall"``:
    :func:`~sqpnav.planner.deadline.wall_clock`.
    """
    from sqpnav.planner import deadline
    from sqpnav.planner.work_clock import WorkClock

    if name == "cpu":
        return deadline.cpu_clock
    if name == "work":
        return WorkClock()
    if name == "wall":
        return deadline.wall_clock
    raise ConfigError(f"budget_clock must be one of {', '.join(BUDGET_CLOCKS)}, got {name!r}")


def deterministic_policy(
    dt: float, robot_radius: float, v_max: float, w_max: float, **overrides: Any
) -> PlannerPolicy:
    """Deterministic MPC: the SQP planner with ``δ → 0.5`` (``z = Φ⁻¹(1 − δ) → 0``).

    Uses ``delta = 0.5`` when the planner accepts it, else the largest
    double below 0.5 (``z ≈ 3e-16``). A plan with active slack is driven as it
    is (``no_safe_plan="keep"``, a plain deterministic MPC) unless the
    overrides say otherwise.
    """
    kw = {"no_safe_plan": "keep", **overrides}
    try:
        return sqp_policy(dt, robot_radius, v_max, w_max, name="deterministic", delta=0.5, **kw)
    except PlannerUnavailable:
        raise
    except ValueError:
        return sqp_policy(
            dt,
            robot_radius,
            v_max,
            w_max,
            name="deterministic",
            delta=float(np.nextafter(0.5, 0.0)),
            **kw,
        )
