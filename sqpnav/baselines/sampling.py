"""The prediction-aware sampling MPC baseline (docs/references.md), vectorized with numpy.

The baseline scores every control pair ``u = (v, ω)`` of a regular grid by rolling
the unicycle forward for ``N`` steps with that constant control and summing,
over the steps ``k = 1..N`` (robot position *after* step ``k``),

``w_goal·‖p_k − g‖² + w_ctrl·‖u‖² + w_risk·Σ_j max(0, z·s_kj − (m_kj − R_j))²``

where the obstacle ``j`` is predicted one step further before each evaluation
(so step ``k`` is scored against the ``k``-step constant-velocity prediction),
``m_kj = ‖p_k − μ_kj‖ + ε``, ``n = (p_k − μ_kj)/m_kj``,
``s_kj = sqrt(max(nᵀ Σ_kj n, 0) + ε)`` with ``ε = 1e-9``,
``R_j = robot radius + obstacle radius`` and ``z`` from a six-entry
table of ``Φ⁻¹(1 − δ)`` (log-linear interpolation between entries, clamped to
the table's range for δ outside ``[0.001, 0.1]``). The best candidate is the
first minimum in the baseline's order (``v`` outer, ``ω`` inner).

This module evaluates all candidates and steps at once: no Python loop over
candidates, steps or obstacles.

With a map (:meth:`SamplingMPCPlanner.set_static_map`, an occupancy grid or its
signed distance field ``d``) every candidate also pays the map cost
``w_static·Σ_k (max(0, c − d(p_k))² + [d(p_k) < robot_radius + ε_d])`` with
``c = robot_radius + static_margin + ε_d`` (``ε_d`` the field's error bound,
:attr:`SignedDistanceField.error_bound`): the walls as a cost, as the risk
term treats people, plus ``w_static`` per step at which the robot's disc would
touch a wall, so a candidate that touches one loses to every one that does not.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike

from sqpnav._validation import (
    FloatArray,
    as_array,
    bounds_pair,
    nonnegative,
    positive,
    positive_int,
)
from sqpnav.errors import ConfigError, InputError
from sqpnav.maps import OccupancyGrid, SignedDistanceField
from sqpnav.models.unicycle import wrap_angle
from sqpnav.prediction import GaussianPrediction

__all__ = [
    "SAMPLING_EPS",
    "SAMPLING_Z_TABLE",
    "SamplingConfig",
    "SamplingMPCPlanner",
    "SamplingResult",
    "SamplingStatus",
    "control_grid",
    "rollout_constant_controls",
    "sampling_costs",
    "tabulated_z_value",
    "track_covariance_prediction",
    "wrap_angle",
]

#: ``Φ⁻¹(1 − δ)`` for the tabulated risk levels δ.
SAMPLING_Z_TABLE: dict[float, float] = {
    0.1: 1.281551565545,
    0.05: 1.644853626951,
    0.02: 2.053748910631,
    0.01: 2.326347874041,
    0.005: 2.575829303549,
    0.001: 3.090232306168,
}

#: The baseline's regularizer added to the distance and to the projected variance.
SAMPLING_EPS = 1e-9


def tabulated_z_value(delta: float) -> float:
    """The baseline's ``z_{1−δ}``: table value, else log10-linear interpolation.

    The tabulated rule (docs/references.md): a δ equal to a table key returns that
    entry; any other δ is clamped to ``[0.001, 0.1]`` and interpolated
    linearly in ``log10(δ)`` between the bracketing entries.
    """
    delta = positive("delta", delta)
    if delta in SAMPLING_Z_TABLE:
        return SAMPLING_Z_TABLE[delta]
    keys = sorted(SAMPLING_Z_TABLE)
    d = min(max(delta, keys[0]), keys[-1])
    lo = max(k for k in keys if k <= d)
    hi = min(k for k in keys if k >= d)
    if lo == hi:
        return SAMPLING_Z_TABLE[lo]
    t = (math.log10(d) - math.log10(lo)) / (math.log10(hi) - math.log10(lo))
    return (1.0 - t) * SAMPLING_Z_TABLE[lo] + t * SAMPLING_Z_TABLE[hi]


def control_grid(
    v_range: tuple[float, float], w_range: tuple[float, float], n_v: int, n_w: int
) -> FloatArray:
    """The baseline's candidate grid, shape (n_v·n_w, 2) of ``[v, ω]`` [m/s, rad/s].

    Row order is the baseline's loop order: ``v`` outer, ``ω`` inner, each from
    ``np.linspace`` over its range (endpoints included).
    """
    vs = np.linspace(v_range[0], v_range[1], n_v)
    ws = np.linspace(w_range[0], w_range[1], n_w)
    grid = np.empty((n_v * n_w, 2))
    grid[:, 0] = np.repeat(vs, n_w)
    grid[:, 1] = np.tile(ws, n_v)
    return grid


def rollout_constant_controls(
    state: ArrayLike, controls: ArrayLike, dt: float, horizon: int
) -> FloatArray:
    """Unicycle rollouts under constant controls, all candidates at once.

    ``x_{k+1} = x_k + dt·v·cos θ_k``, ``y_{k+1} = y_k + dt·v·sin θ_k``,
    ``θ_{k+1} = wrap(θ_k + dt·ω)`` (forward Euler with the baseline's angle wrap).

    Parameters
    ----------
    state : array, shape (3,)
        Start ``[x, y, θ]`` [m, m, rad].
    controls : array, shape (C, 2)
        Candidate ``[v, ω]`` [m/s, rad/s].
    dt : float
        Step [s].
    horizon : int
        Number of steps ``N``.

    Returns
    -------
    ndarray, shape (C, N+1, 3)
        States ``x_0..x_N`` of every candidate.
    """
    x0 = np.asarray(state, dtype=np.float64)
    u = np.asarray(controls, dtype=np.float64)
    steps = np.arange(horizon + 1)
    heading = x0[2] + dt * u[:, 1:2] * steps[None, :]  # (C, N+1), unwrapped θ_k
    dx = dt * u[:, 0:1] * np.cos(heading[:, :-1])
    dy = dt * u[:, 0:1] * np.sin(heading[:, :-1])
    out = np.empty((u.shape[0], horizon + 1, 3))
    out[:, 0, :] = x0
    out[:, 1:, 0] = x0[0] + np.cumsum(dx, axis=1)
    out[:, 1:, 1] = x0[1] + np.cumsum(dy, axis=1)
    out[:, 1:, 2] = wrap_angle(heading[:, 1:])
    out[:, 0, 2] = x0[2]
    return out


def sampling_costs(
    positions: FloatArray,
    controls: FloatArray,
    goal: FloatArray,
    means: FloatArray,
    covariances: FloatArray,
    radii: FloatArray,
    robot_radius: float,
    z: float,
    w_goal: float = 1.0,
    w_control: float = 0.05,
    w_risk: float = 10.0,
    eps: float = SAMPLING_EPS,
) -> FloatArray:
    """The baseline's rollout cost for every candidate (vectorized).

    Parameters
    ----------
    positions : array, shape (C, N, 2)
        Robot positions after steps ``1..N`` [m].
    controls : array, shape (C, 2)
        Constant controls ``[v, ω]`` [m/s, rad/s].
    goal : array, shape (2,)
        Goal position [m].
    means : array, shape (M, N, 2)
        Obstacle means matched to the robot's steps ``1..N`` [m].
    covariances : array, shape (M, N, 2, 2)
        Obstacle position covariances [m²].
    radii : array, shape (M,)
        Obstacle radii [m].
    robot_radius : float
        [m].
    z : float
        ``Φ⁻¹(1 − δ)``.

    Returns
    -------
    ndarray, shape (C,)
        Total cost of each candidate.
    """
    err = positions - goal[None, None, :]
    n_steps = positions.shape[1]
    goal_cost = w_goal * np.sum(err * err, axis=(1, 2))
    ctrl_cost = n_steps * w_control * np.sum(controls * controls, axis=1)
    if means.shape[0] == 0:
        return goal_cost + ctrl_cost
    rel = positions[:, None, :, :] - means[None, :, :, :]  # (C, M, N, 2)
    dist = np.sqrt(np.sum(rel * rel, axis=-1)) + eps  # (C, M, N)
    n = rel / dist[..., None]
    s2 = np.einsum("cmka,mkab,cmkb->cmk", n, covariances, n)
    s = np.sqrt(np.maximum(s2, 0.0) + eps)
    r_safe = robot_radius + radii[None, :, None]
    violation = np.maximum(0.0, z * s - (dist - r_safe))
    risk = np.sum(violation * violation, axis=(1, 2))
    return goal_cost + ctrl_cost + w_risk * risk


def track_covariance_prediction(
    states: ArrayLike,
    covariances: ArrayLike,
    radii: ArrayLike,
    horizon: int,
    dt: float,
    q_pos: float = 0.05,
    q_vel: float = 0.2,
) -> GaussianPrediction:
    """The baseline's track prediction as a :class:`GaussianPrediction`.

    Stage ``k`` equals ``k`` applications of the constant-velocity Kalman
    prediction step (``x ← F x``, ``P ← F P Fᵀ + Q`` with
    ``Q = diag(q_pos², q_pos², q_vel², q_vel²)``; docs/theory.md, "Prediction"), restricted to
    positions.

    Parameters
    ----------
    states : array, shape (M, 4)
        ``[x, y, vx, vy]`` [m, m, m/s, m/s].
    covariances : array, shape (M, 4, 4)
        Track covariances.
    radii : array, shape (M,)
        [m].
    """
    return GaussianPrediction.constant_velocity(
        states, covariances, radii, horizon, dt, q_pos=q_pos, q_vel=q_vel
    )


class SamplingStatus(Enum):
    """Outcome of one sampling plan (mirrors the SQP planner's ``solved``)."""

    SOLVED = "solved"


@dataclass(frozen=True)
class SamplingConfig:
    """Configuration of the sampling MPC baseline (defaults: ``sqpnav demo``'s, docs/references.md).

    Attributes
    ----------
    dt : float
        Rollout step [s] (``sqpnav demo``: 0.1).
    horizon : int
        Rollout steps ``N`` (``sqpnav demo``: 25).
    v_range, w_range : (float, float)
        Candidate speed [m/s] and turn-rate [rad/s] ranges.
    n_v, n_w : int
        Grid sizes (default 13 × 31).
    delta : float
        Per-step risk level for the tabulated z, in (0, 1).
    robot_radius : float
        [m] (``sqpnav demo``: 0.25).
    w_goal, w_control, w_risk : float
        The baseline's weights 1, 0.05, 10.
    w_static : float
        Weight of the map cost [1/m²] (used with a map).
    static_margin : float
        Clearance kept beyond ``robot_radius`` from the map's obstacles [m].
    """

    dt: float = 0.1
    horizon: int = 25
    v_range: tuple[float, float] = (0.0, 1.2)
    w_range: tuple[float, float] = (-1.8, 1.8)
    n_v: int = 13
    n_w: int = 31
    delta: float = 0.01
    robot_radius: float = 0.25
    w_goal: float = 1.0
    w_control: float = 0.05
    w_risk: float = 10.0
    w_static: float = 1e4
    static_margin: float = 0.05

    def __post_init__(self) -> None:
        object.__setattr__(self, "dt", positive("dt", self.dt))
        object.__setattr__(self, "horizon", positive_int("horizon", self.horizon))
        object.__setattr__(self, "v_range", bounds_pair("v_range", self.v_range))
        object.__setattr__(self, "w_range", bounds_pair("w_range", self.w_range))
        object.__setattr__(self, "n_v", positive_int("n_v", self.n_v))
        object.__setattr__(self, "n_w", positive_int("n_w", self.n_w))
        d = positive("delta", self.delta)
        if not d < 1.0:
            raise ConfigError(f"delta must be in (0, 1), got {self.delta!r}")
        object.__setattr__(self, "delta", d)
        object.__setattr__(self, "robot_radius", nonnegative("robot_radius", self.robot_radius))
        for name in ("w_goal", "w_control", "w_risk", "w_static", "static_margin"):
            object.__setattr__(self, name, nonnegative(name, getattr(self, name)))

    @property
    def z(self) -> float:
        """The baseline's ``z_{1−δ}`` for :attr:`delta`."""
        return tabulated_z_value(self.delta)


@dataclass(frozen=True, eq=False)
class SamplingResult:
    """Result of one sampling plan.

    Attributes
    ----------
    control : ndarray, shape (2,)
        Best ``[v, ω]`` [m/s, rad/s].
    cost : float
        Its baseline cost.
    states : ndarray, shape (N+1, 3)
        Its rollout ``x_0..x_N``.
    status : SamplingStatus
        Always ``SOLVED`` (a grid search cannot fail).
    timings : dict[str, float]
        ``{"total": ms}``.
    costs : ndarray, shape (n_v·n_w,)
        Cost of every candidate in grid order.
    """

    control: FloatArray
    cost: float
    states: FloatArray
    status: SamplingStatus
    timings: dict[str, float] = field(default_factory=dict)
    costs: FloatArray = field(default_factory=lambda: np.zeros(0))


class SamplingMPCPlanner:
    """The sampling MPC baseline behind the planner interface.

    ``plan(state, goal, prediction)`` consumes a :class:`GaussianPrediction`
    with at least ``N`` steps at the planner's ``dt`` and scores robot step
    ``k`` (``k = 1..N``) against prediction stage ``k`` (means and full 2×2
    position covariances); stage 0 is not used. This is the baseline's
    "predict one step, then evaluate" order: with a prediction from
    :func:`track_covariance_prediction` (or ``GaussianPrediction.constant_velocity``
    with the default ``q_pos=0.05``, ``q_vel=0.2``) the costs are those of the
    sampling MPC described in docs/references.md.
    A longer prediction is truncated; a shorter one is an :class:`InputError`.
    """

    def __init__(self, config: SamplingConfig | None = None) -> None:
        self.config = config if config is not None else SamplingConfig()
        c = self.config
        self._grid = control_grid(c.v_range, c.w_range, c.n_v, c.n_w)
        self._z = c.z
        self._sdf: SignedDistanceField | None = None

    @property
    def static_map(self) -> SignedDistanceField | None:
        """The signed distance field of the map in use, or ``None``."""
        return self._sdf

    def set_static_map(self, static_map: OccupancyGrid | SignedDistanceField | None) -> None:
        """Use a map (its field is computed once here) as a cost, or none (``None``)."""
        if static_map is None or isinstance(static_map, SignedDistanceField):
            self._sdf = static_map
        elif isinstance(static_map, OccupancyGrid):
            self._sdf = SignedDistanceField.from_grid(static_map)
        else:
            raise InputError(
                "static_map must be an OccupancyGrid, a SignedDistanceField or None, "
                f"got {type(static_map).__name__}"
            )

    def map_costs(self, positions: FloatArray) -> FloatArray:
        """Map cost (C,) of rollout positions (C, N, 2) [m] (zeros without a map)."""
        if self._sdf is None:
            return np.zeros(positions.shape[0])
        c = self.config
        d = self._sdf.values(positions)
        eps = self._sdf.error_bound
        v = np.maximum(0.0, c.robot_radius + c.static_margin + eps - d)
        hit = d < c.robot_radius + eps
        return np.asarray(c.w_static * np.sum(v * v + hit, axis=1))

    @property
    def candidates(self) -> FloatArray:
        """The candidate grid (n_v·n_w, 2) in the baseline's order."""
        return self._grid.copy()

    def reset(self) -> None:
        """Start a new episode (the sampling planner keeps no state)."""

    def plan(
        self, state: ArrayLike, goal: ArrayLike, prediction: GaussianPrediction
    ) -> SamplingResult:
        """Choose the best constant control for ``state`` (3,) toward ``goal`` (2,)."""
        t0 = time.perf_counter()
        c = self.config
        x0 = as_array("state", state, (3,))
        g = as_array("goal", goal, (2,))
        if not isinstance(prediction, GaussianPrediction):
            raise InputError(f"prediction must be a GaussianPrediction, got {type(prediction)}")
        if prediction.horizon < c.horizon:
            raise InputError(
                f"prediction covers {prediction.horizon} steps, planner horizon is {c.horizon}"
            )
        n = c.horizon
        rollouts = rollout_constant_controls(x0, self._grid, c.dt, n)
        costs = sampling_costs(
            rollouts[:, 1:, :2],
            self._grid,
            g,
            np.asarray(prediction.means[:, 1 : n + 1]),
            np.asarray(prediction.covariances[:, 1 : n + 1]),
            np.asarray(prediction.radii),
            c.robot_radius,
            self._z,
            c.w_goal,
            c.w_control,
            c.w_risk,
        )
        costs = costs + self.map_costs(rollouts[:, 1:, :2])
        best = int(np.argmin(costs))
        ms = (time.perf_counter() - t0) * 1e3
        return SamplingResult(
            control=self._grid[best].copy(),
            cost=float(costs[best]),
            states=rollouts[best],
            status=SamplingStatus.SOLVED,
            timings={"total": ms},
            costs=costs,
        )
