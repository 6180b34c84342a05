"""Human motion models of the crowd simulator.

Every model implements :class:`CrowdModel`: ``reset`` at the start of an
episode and ``propose`` the humans' next positions and velocities from the
current state (all humans decide from the same state, as in CrowdNav, then
the simulator checks collisions and commits the step).

- :class:`OrcaCrowd` — ORCA agents through ``pyrvo`` with CrowdNav's
  parameters (neighbor distance 10 m, 10 neighbours, time horizons 5 s, radius
  padded by 0.01 m, max speed = preferred speed, preferred velocity = the unit
  vector to the goal, or the goal offset itself within 1 m).
- :class:`SocialForceCrowd` — Helbing–Molnár (1995) social force model with
  a fixed integration step.
- :class:`ConstantVelocityCrowd` — the predictor's own model: constant
  velocity with a Gaussian velocity random walk and position noise,
  ``x_{k+1} = F x_k + w``, ``w ~ N(0, diag(q_pos², q_pos², q_vel², q_vel²))``.
- :class:`ReplayCrowd` — non-reactive replay of given trajectories.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from sqpnav._validation import FloatArray, nonnegative, positive, positive_int
from sqpnav.errors import ConfigError, InputError
from sqpnav.sim.geometry import point_to_segment_distance

__all__ = [
    "ConstantVelocityCrowd",
    "CrowdModel",
    "CrowdState",
    "OrcaCrowd",
    "OrcaParams",
    "ReplayCrowd",
    "RobotAgent",
    "SocialForceCrowd",
    "SocialForceParams",
    "make_crowd",
    "preferred_velocity",
]


@dataclass(frozen=True, eq=False)
class RobotAgent:
    """The robot as the humans see it (only when the robot is visible).

    ``position`` (2,) [m], ``velocity`` (2,) [m/s], ``radius`` [m].
    """

    position: FloatArray
    velocity: FloatArray
    radius: float


@dataclass(eq=False)
class CrowdState:
    """Mutable state of the humans during an episode.

    Attributes
    ----------
    positions, velocities : ndarray, shape (M, 2)
        [m], [m/s].
    radii, v_pref : ndarray, shape (M,)
        Radii [m] and preferred speeds [m/s].
    waypoints : list of ndarray, shape (K_i, 2)
        Each human's remaining targets; the last one is its goal.
    walls : list of ndarray, shape (V, 2)
        Static obstacle polygons (counter-clockwise vertices) [m].
    """

    positions: FloatArray
    velocities: FloatArray
    radii: FloatArray
    v_pref: FloatArray
    waypoints: list[FloatArray]
    walls: list[FloatArray]
    waypoint_tolerance: float = 0.3

    @property
    def num(self) -> int:
        """Number of humans ``M``."""
        return int(self.positions.shape[0])

    def targets(self) -> FloatArray:
        """Current target of each human (M, 2) [m]; advances past reached waypoints."""
        out = np.empty((self.num, 2))
        for i, wps in enumerate(self.waypoints):
            while (
                len(wps) > 1 and np.hypot(*(wps[0] - self.positions[i])) < self.waypoint_tolerance
            ):
                wps = wps[1:]
            self.waypoints[i] = wps
            out[i] = wps[0]
        return out

    def goals(self) -> FloatArray:
        """Final goal of each human (M, 2) [m]."""
        return np.array([w[-1] for w in self.waypoints]).reshape(self.num, 2)


def preferred_velocity(
    positions: FloatArray, targets: FloatArray, v_pref: FloatArray
) -> FloatArray:
    """CrowdNav's preferred velocity (M, 2) [m/s].

    The offset to the target, scaled to length ``v_pref`` when it is longer
    than 1 m (``v_pref`` = 1 in CrowdNav, where the rule reads "unit vector if
    farther than 1 m, else the offset itself"); so agents slow down over their
    last metre.
    """
    off = targets - positions
    dist = np.hypot(off[:, 0], off[:, 1])
    scale = np.where(dist > 1.0, v_pref / np.where(dist > 0, dist, 1.0), v_pref)
    return np.asarray(off * scale[:, None])


class CrowdModel(ABC):
    """A human motion model (see the module docstring)."""

    name: str = "crowd"

    def reset(self, state: CrowdState, dt: float, rng: np.random.Generator) -> None:
        """Prepare a new episode with initial ``state``, step ``dt`` [s] and ``rng``."""
        self.dt = positive("dt", dt)
        self.rng = rng

    @abstractmethod
    def propose(
        self, state: CrowdState, robot: RobotAgent | None, step: int
    ) -> tuple[FloatArray, FloatArray]:
        """Next positions (M, 2) [m] and velocities (M, 2) [m/s] from the current state."""


@dataclass(frozen=True)
class OrcaParams:
    """ORCA parameters (defaults = CrowdNav's ``crowd_sim/envs/policy/orca.py``).

    Attributes
    ----------
    neighbor_dist : float
        Neighbour search radius [m] (10).
    max_neighbors : int
        Neighbours considered (10).
    time_horizon, time_horizon_obst : float
        ORCA time horizons for agents and static obstacles [s] (5, 5).
    radius_padding : float
        Added to every agent's radius inside ORCA [m] (0.01).
    safety_space : float
        Extra padding of the controlled agent's own radius [m] (CrowdNav's
        ``safety_space``; 0 in its published test setup).
    """

    neighbor_dist: float = 10.0
    max_neighbors: int = 10
    time_horizon: float = 5.0
    time_horizon_obst: float = 5.0
    radius_padding: float = 0.01
    safety_space: float = 0.0

    def __post_init__(self) -> None:
        positive("neighbor_dist", self.neighbor_dist)
        positive_int("max_neighbors", self.max_neighbors)
        positive("time_horizon", self.time_horizon)
        positive("time_horizon_obst", self.time_horizon_obst)
        nonnegative("radius_padding", self.radius_padding)
        nonnegative("safety_space", self.safety_space)


def _import_pyrvo() -> Any:
    try:
        import pyrvo
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ConfigError(
            "ORCA needs the 'pyrvo' package: pip install pyrvo (or sqpnav[sim])"
        ) from exc
    return pyrvo


def new_orca_simulator(dt: float, params: OrcaParams, walls: list[FloatArray]) -> Any:
    """A ``pyrvo.RVOSimulator`` with CrowdNav's defaults and the static ``walls`` added."""
    pyrvo = _import_pyrvo()
    p = params
    sim = pyrvo.RVOSimulator(
        dt, p.neighbor_dist, p.max_neighbors, p.time_horizon, p.time_horizon_obst, 0.3, 1.0
    )
    for poly in walls:
        sim.add_obstacle([(float(x), float(y)) for x, y in poly])
    if walls:
        sim.process_obstacles()
    return sim


def _pt(v: FloatArray) -> tuple[float, float]:
    return (float(v[0]), float(v[1]))


class OrcaCrowd(CrowdModel):
    """Humans as ORCA agents (CrowdNav's human policy), via ``pyrvo``.

    CrowdNav gives each human its own RVO simulator holding itself and the
    agents it observes (the other humans, plus the robot when visible), the
    others with preferred velocity zero, and reads back only its own new
    velocity. ORCA's new velocity of an agent depends only on its own
    position, velocity, preferred velocity, radius and maximum speed and on
    its neighbours' positions, velocities and radii, so one shared simulator
    holding every human (and the visible robot, whose own output is ignored)
    yields the same velocities; ``tests/test_sim_crowd.py`` checks this
    against per-human simulators. Positions are integrated in float64 as
    ``p + v·dt`` and written back every step, as CrowdNav does.
    """

    name = "orca"

    def __init__(self, params: OrcaParams | None = None) -> None:
        self.params = params if params is not None else OrcaParams()
        self._sim: Any = None
        self._robot_id: int | None = None

    def reset(self, state: CrowdState, dt: float, rng: np.random.Generator) -> None:
        """Prepare a new episode (:meth:`CrowdModel.reset`)."""
        super().reset(state, dt, rng)
        p = self.params
        sim = new_orca_simulator(dt, p, state.walls)
        for i in range(state.num):
            sim.add_agent(
                _pt(state.positions[i]),
                p.neighbor_dist,
                p.max_neighbors,
                p.time_horizon,
                p.time_horizon_obst,
                float(state.radii[i]) + p.radius_padding,
                float(state.v_pref[i]),
                _pt(state.velocities[i]),
            )
        self._sim = sim
        self._robot_id = None

    def propose(
        self, state: CrowdState, robot: RobotAgent | None, step: int
    ) -> tuple[FloatArray, FloatArray]:
        """Next positions (M, 2) [m] and velocities (M, 2) [m/s] (:meth:`CrowdModel.propose`)."""
        sim = self._sim
        if sim is None:
            raise InputError("OrcaCrowd.propose called before reset")
        p = self.params
        if robot is not None and self._robot_id is None:
            self._robot_id = int(
                sim.add_agent(
                    _pt(robot.position),
                    p.neighbor_dist,
                    p.max_neighbors,
                    p.time_horizon,
                    p.time_horizon_obst,
                    float(robot.radius) + p.radius_padding,
                    1.0,
                    _pt(robot.velocity),
                )
            )
        pref = preferred_velocity(state.positions, state.targets(), state.v_pref)
        for i in range(state.num):
            sim.set_agent_position(i, _pt(state.positions[i]))
            sim.set_agent_velocity(i, _pt(state.velocities[i]))
            sim.set_agent_pref_velocity(i, _pt(pref[i]))
        if self._robot_id is not None:
            rid = self._robot_id
            if robot is None:  # robot became invisible: park it far away, motionless
                sim.set_agent_position(rid, (1e6, 1e6))
                sim.set_agent_velocity(rid, (0.0, 0.0))
            else:
                sim.set_agent_position(rid, _pt(robot.position))
                sim.set_agent_velocity(rid, _pt(robot.velocity))
            sim.set_agent_pref_velocity(rid, (0.0, 0.0))
        sim.do_step()
        vel = np.array([sim.get_agent_velocity(i).to_tuple() for i in range(state.num)])
        vel = vel.reshape(state.num, 2)
        return state.positions + vel * self.dt, vel


@dataclass(frozen=True)
class SocialForceParams:
    """Helbing–Molnár (1995) social force parameters.

    Attributes
    ----------
    tau : float
        Relaxation time toward the desired velocity [s] (0.5).
    v0 : float
        Strength ``V⁰`` of the pedestrian repulsive potential [m²/s²] (2.1).
    sigma : float
        Range ``σ`` of the pedestrian potential [m] (0.3).
    step_width : float
        ``Δt`` of the elliptical potential's semi-minor axis [s] (2.0).
    u0 : float
        Strength ``U⁰`` of the wall potential [m²/s²] (10).
    wall_range : float
        Range ``R`` of the wall potential [m] (0.2).
    fov_half_angle : float
        Half field of view ``φ`` [rad] (100°, i.e. 2φ = 200°).
    fov_weight : float
        Weight ``c`` of influences from outside the field of view (0.5).
    max_speed_factor : float
        Speeds are capped at this multiple of the preferred speed (1.3).
    substeps : int
        Explicit (semi-implicit Euler) integration sub-steps per simulation
        step (5, i.e. 0.05 s at dt = 0.25 s).
    """

    tau: float = 0.5
    v0: float = 2.1
    sigma: float = 0.3
    step_width: float = 2.0
    u0: float = 10.0
    wall_range: float = 0.2
    fov_half_angle: float = math.radians(100.0)
    fov_weight: float = 0.5
    max_speed_factor: float = 1.3
    substeps: int = 5

    def __post_init__(self) -> None:
        for name in ("tau", "sigma", "wall_range", "max_speed_factor"):
            positive(name, getattr(self, name))
        for name in ("v0", "step_width", "u0", "fov_half_angle", "fov_weight"):
            nonnegative(name, getattr(self, name))
        positive_int("substeps", self.substeps)


class SocialForceCrowd(CrowdModel):
    """Helbing–Molnár social force model (fixed time step, vectorized).

    Acceleration of pedestrian ``a``:
    ``(v_a⁰ e_a − v_a)/τ + Σ_b w(e_a, −f_ab) f_ab + Σ_W f_aW`` with

    - ``e_a`` the unit vector to the current target and ``v_a⁰`` the preferred
      speed, reduced linearly over the last metre (as CrowdNav's ORCA rule);
    - ``f_ab = −∇_{r_ab} V⁰ exp(−b/σ)`` where
      ``2b = sqrt((‖r_ab‖ + ‖r_ab − Δt v_b‖)² − (Δt ‖v_b‖)²)``;
    - ``w = 1`` if ``−f_ab`` lies within ``φ`` of ``e_a``, else ``c``;
    - ``f_aW = (U⁰/R) exp(−d_aW/R) · (r_a − closest wall point)/d_aW``.

    The visible robot repels like a pedestrian. Velocities are capped at
    ``max_speed_factor · v⁰``.
    """

    name = "social_force"

    def __init__(self, params: SocialForceParams | None = None) -> None:
        self.params = params if params is not None else SocialForceParams()

    def acceleration(
        self,
        pos: FloatArray,
        vel: FloatArray,
        targets: FloatArray,
        v_pref: FloatArray,
        others_pos: FloatArray,
        others_vel: FloatArray,
        exclude: np.ndarray,
        segments: FloatArray,
    ) -> FloatArray:
        """Social-force acceleration (M, 2) [m/s²] of pedestrians at ``pos``.

        ``others_pos``/``others_vel`` (K, 2) are the repelling agents and
        ``exclude`` (M, K) masks pairs to skip (a pedestrian and itself);
        ``segments`` (S, 2, 2) are wall edges.
        """
        p = self.params
        off = targets - pos
        dist = np.hypot(off[:, 0], off[:, 1])
        e = off / np.where(dist > 1e-9, dist, 1.0)[:, None]
        speed0 = v_pref * np.minimum(1.0, dist)
        acc = (speed0[:, None] * e - vel) / p.tau
        if others_pos.shape[0]:
            r = pos[:, None, :] - others_pos[None, :, :]  # r_ab (M, K, 2)
            s = p.step_width * others_vel[None, :, :]  # Δt v_b
            rs = r - s
            n1 = np.hypot(r[..., 0], r[..., 1])
            n2 = np.hypot(rs[..., 0], rs[..., 1])
            b = 0.5 * np.sqrt(np.maximum((n1 + n2) ** 2 - np.sum(s * s, axis=-1), 1e-12))
            ok = (n1 > 1e-9) & (n2 > 1e-9) & ~exclude
            u1 = r / np.where(n1 > 1e-9, n1, 1.0)[..., None]
            u2 = rs / np.where(n2 > 1e-9, n2, 1.0)[..., None]
            grad_b = ((n1 + n2) / (4.0 * b))[..., None] * (u1 + u2)
            f = (p.v0 / p.sigma) * np.exp(-b / p.sigma)[..., None] * grad_b
            f = np.where(ok[..., None], f, 0.0)
            fn = np.hypot(f[..., 0], f[..., 1])
            towards = -np.einsum("ma,mka->mk", e, f)
            w = np.where(towards >= fn * math.cos(p.fov_half_angle), 1.0, p.fov_weight)
            acc = acc + np.sum(w[..., None] * f, axis=1)
        if segments.shape[0]:
            a = segments[None, :, 0, :]
            d = segments[None, :, 1, :] - a
            q = pos[:, None, :]
            dd = np.sum(d * d, axis=-1)
            u = np.clip(np.sum((q - a) * d, axis=-1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
            rw = q - (a + u[..., None] * d)
            dw = np.hypot(rw[..., 0], rw[..., 1])
            fw = (p.u0 / p.wall_range) * np.exp(-dw / p.wall_range)
            acc = acc + np.sum((fw / np.where(dw > 1e-9, dw, 1.0))[..., None] * rw, axis=1)
        return np.asarray(acc)

    def propose(
        self, state: CrowdState, robot: RobotAgent | None, step: int
    ) -> tuple[FloatArray, FloatArray]:
        """Next positions (M, 2) [m] and velocities (M, 2) [m/s] (:meth:`CrowdModel.propose`)."""
        p = self.params
        m = state.num
        pos = state.positions.copy()
        vel = state.velocities.copy()
        targets = state.targets()
        segments = _wall_segments(state.walls)
        h = self.dt / p.substeps
        vmax = p.max_speed_factor * state.v_pref
        k = m + (1 if robot is not None else 0)
        exclude = np.zeros((m, k), dtype=bool)
        exclude[np.arange(m), np.arange(m)] = True
        rob_p = None if robot is None else robot.position.copy()
        for _ in range(p.substeps):
            if robot is not None and rob_p is not None:
                others_p = np.vstack([pos, rob_p[None]])
                others_v = np.vstack([vel, robot.velocity[None]])
            else:
                others_p, others_v = pos, vel
            acc = self.acceleration(
                pos, vel, targets, state.v_pref, others_p, others_v, exclude, segments
            )
            vel = vel + h * acc
            sp = np.hypot(vel[:, 0], vel[:, 1])
            over = sp > vmax
            vel[over] *= (vmax[over] / sp[over])[:, None]
            pos = pos + h * vel
            if rob_p is not None and robot is not None:
                rob_p = rob_p + h * robot.velocity
        return pos, vel


def _wall_segments(walls: list[FloatArray]) -> FloatArray:
    segs = [np.stack([poly, np.roll(poly, -1, axis=0)], axis=1) for poly in walls]
    return np.concatenate(segs, axis=0) if segs else np.zeros((0, 2, 2))


class ConstantVelocityCrowd(CrowdModel):
    """Non-reactive constant-velocity humans with the predictor's process noise.

    Per step ``dt``: ``p ← p + dt·v + w_p``, ``v ← v + w_v`` with
    ``w_p ~ N(0, q_pos² I)``, ``w_v ~ N(0, q_vel² I)``: exactly the model that
    ``GaussianPrediction.constant_velocity(..., q_pos, q_vel)`` assumes when
    its ``dt`` equals the simulation step. ``q_pos = q_vel = 0`` gives
    noiseless straight lines. The noise comes from the episode's generator,
    so episodes are reproducible from the scenario seed.
    """

    name = "cv_noise"

    def __init__(self, q_pos: float = 0.05, q_vel: float = 0.2) -> None:
        self.q_pos = nonnegative("q_pos", q_pos)
        self.q_vel = nonnegative("q_vel", q_vel)

    def propose(
        self, state: CrowdState, robot: RobotAgent | None, step: int
    ) -> tuple[FloatArray, FloatArray]:
        """Next positions (M, 2) [m] and velocities (M, 2) [m/s] (:meth:`CrowdModel.propose`)."""
        m = state.num
        noise = self.rng.standard_normal((m, 4))
        pos = state.positions + self.dt * state.velocities + self.q_pos * noise[:, :2]
        vel = state.velocities + self.q_vel * noise[:, 2:]
        return pos, vel


class ReplayCrowd(CrowdModel):
    """Non-reactive replay of given trajectories.

    Parameters
    ----------
    trajectories : array, shape (M, T+1, 2)
        Positions at times ``0, dt, …, T·dt`` [m]; after ``T`` steps the
        humans stay at their last position. NaN marks a person absent at
        that step (recorded people enter and leave the scene): the simulator
        neither senses nor checks collisions with absent people.
    velocities : array, shape (M, T+1, 2), optional
        Velocities over each step [m/s] (default: forward differences of the
        positions, the last one repeated).
    """

    name = "replay"

    def __init__(self, trajectories: FloatArray, velocities: FloatArray | None = None) -> None:
        traj = np.array(trajectories, dtype=np.float64)
        if traj.ndim != 3 or traj.shape[2] != 2 or traj.shape[1] < 1:
            raise InputError(f"trajectories must have shape (M, T+1, 2), got {traj.shape}")
        if np.any(np.isinf(traj)):
            raise InputError("trajectories must be finite or NaN (absent), got inf")
        if velocities is None:
            vel = np.zeros_like(traj)
            if traj.shape[1] > 1:
                vel[:, :-1] = np.diff(traj, axis=1)
                vel[:, -1] = vel[:, -2]
            self._vel_per_step = True
        else:
            vel = np.array(velocities, dtype=np.float64)
            if vel.shape != traj.shape:
                raise InputError(
                    f"velocities must have the shape of trajectories {traj.shape}, got {vel.shape}"
                )
            self._vel_per_step = False
        self.trajectories = traj
        self.velocities = vel

    def propose(
        self, state: CrowdState, robot: RobotAgent | None, step: int
    ) -> tuple[FloatArray, FloatArray]:
        """Next positions (M, 2) [m] and velocities (M, 2) [m/s] (:meth:`CrowdModel.propose`)."""
        t_last = self.trajectories.shape[1] - 1
        k1 = min(step + 1, t_last)
        pos = self.trajectories[:, k1].copy()
        if step + 1 > t_last:
            return pos, np.zeros_like(pos)
        vel = self.velocities[:, k1].copy()
        if self._vel_per_step:
            vel = vel / self.dt if k1 < t_last else np.zeros_like(pos)
        return pos, vel


def make_crowd(
    model: str,
    *,
    orca: OrcaParams | None = None,
    social_force: SocialForceParams | None = None,
    q_pos: float = 0.05,
    q_vel: float = 0.2,
    trajectories: FloatArray | None = None,
) -> CrowdModel:
    """Build a crowd model by name: ``orca``, ``social_force``, ``cv_noise``, ``replay``."""
    if model == "orca":
        return OrcaCrowd(orca)
    if model == "social_force":
        return SocialForceCrowd(social_force)
    if model == "cv_noise":
        return ConstantVelocityCrowd(q_pos, q_vel)
    if model == "replay":
        if trajectories is None:
            raise ConfigError(
                "human_model 'replay' needs trajectories: pass crowd=ReplayCrowd(trajectories) "
                "to run_episode or Simulation"
            )
        return ReplayCrowd(trajectories)
    raise ConfigError(
        f"human_model must be one of orca, social_force, cv_noise, replay, got {model!r}"
    )


def clearance_to_walls(points: FloatArray, walls: list[FloatArray]) -> FloatArray:
    """Distance [m] of each point (P, 2) to the nearest wall edge (inf without walls)."""
    segs = _wall_segments(walls)
    if segs.shape[0] == 0:
        return np.full(points.shape[0], np.inf)
    d = point_to_segment_distance(points[:, None, :], segs[None, :, 0], segs[None, :, 1])
    return np.asarray(d.min(axis=1))
