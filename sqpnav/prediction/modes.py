"""Mode generators: multi-modal predictions with physical meaning.

From a constant-velocity track ``x = [px, py, vx, vy]`` [m, m, m/s, m/s] with
covariance ``P`` (4, 4), each generator rolls out a few *intentions* and
returns a :class:`~sqpnav.prediction.MixturePrediction`:

- :func:`maneuver_modes`: keep going (constant velocity), stop (constant
  deceleration along the heading), turn left / right (constant turn rate
  ``±ω`` with an uncertain ``ω``);
- :func:`goal_modes`: walk toward one of a set of known goals (velocity
  relaxing toward the preferred velocity to the goal, as the driving term of
  the social-force model), with weights from the current heading
  (:func:`heading_weights`) or given.

Covariances of the modes that are nonlinear in the state (stop, goals) are
propagated by the spherical-cubature unscented transform
(:func:`unscented_propagate`: ``2n`` sigma points ``μ ± √n·L e_i``, equal
weights, process noise ``Q`` added after every step), exact for linear
dynamics and always positive semidefinite. Turning at a known rate is linear
in the state, so the turn modes are propagated exactly given ``ω`` and the
uncertain rate is integrated out by Gauss–Hermite quadrature
(:func:`turn_propagate`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from sqpnav._validation import (
    FloatArray,
    as_array,
    check_psd,
    finite,
    nonnegative,
    nonnegative_int,
    positive,
    positive_int,
)
from sqpnav.errors import InputError
from sqpnav.prediction.gaussian import cv_process_noise_diag
from sqpnav.prediction.mixture import MixturePrediction

__all__ = [
    "DEFAULT_MANEUVER_WEIGHTS",
    "MANEUVERS",
    "ct_transition",
    "goal_modes",
    "heading_weights",
    "maneuver_modes",
    "turn_propagate",
    "unscented_propagate",
]

#: the maneuvers :func:`maneuver_modes` knows
MANEUVERS: tuple[str, ...] = ("straight", "stop", "left", "right")
#: default prior of the maneuvers (renormalized over the ones requested)
DEFAULT_MANEUVER_WEIGHTS: Mapping[str, float] = {
    "straight": 0.55,
    "stop": 0.15,
    "left": 0.15,
    "right": 0.15,
}

StepFunction = Callable[[FloatArray], FloatArray]


# ----------------------------------------------------------------- propagation
def unscented_propagate(
    step: StepFunction, mean: ArrayLike, covariance: ArrayLike, horizon: int, noise: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Propagate Gaussians through ``x_{k+1} = step(x_k) + w_k``, ``w_k ~ N(0, noise)``.

    Spherical-cubature unscented transform per step: sigma points
    ``μ ± √n·L e_i`` (``L Lᵀ = P``, ``2n`` points, weights ``1/(2n)``).

    Parameters
    ----------
    step : callable
        Maps states (..., n) to next states (..., n), vectorized.
    mean : (M, n)
        Initial means.
    covariance : (M, n, n)
        Initial covariances (PSD).
    horizon : int
        Number of steps ``N``.
    noise : (n, n)
        Per-step additive noise covariance.

    Returns
    -------
    means : (M, N+1, n)
    covariances : (M, N+1, n, n)
    """
    if not callable(step):
        raise InputError(f"step must be a callable, got {type(step).__name__}")
    mu, P, Q, horizon = _gaussians(mean, covariance, noise, horizon, None)
    M, n = mu.shape
    means = np.empty((M, horizon + 1, n))
    covs = np.empty((M, horizon + 1, n, n))
    means[:, 0], covs[:, 0] = mu, P
    scale = np.sqrt(n)
    for k in range(horizon):
        w, v = np.linalg.eigh(0.5 * (P + np.swapaxes(P, -1, -2)))
        L = v * np.sqrt(np.clip(w, 0.0, None))[:, None, :]  # (M, n, n), columns = directions
        offsets = scale * np.concatenate([np.swapaxes(L, 1, 2), -np.swapaxes(L, 1, 2)], axis=1)
        Y = step(mu[:, None, :] + offsets)  # (M, 2n, n)
        mu = Y.mean(axis=1)
        d = Y - mu[:, None, :]
        P = np.einsum("msa,msb->mab", d, d) / (2 * n) + Q
        means[:, k + 1], covs[:, k + 1] = mu, P
    return means, covs


def ct_transition(omega: float, dt: float) -> FloatArray:
    """Constant-turn-rate transition (4, 4) for ``[x, y, vx, vy]`` at a known rate ``omega``.

    The velocity turns by ``ω·dt`` per step [rad]; the position integrates the
    arc exactly. ``ω → 0`` gives the constant-velocity ``F``.
    """
    return _ct_matrices(np.array([omega]), dt)[0]


def _ct_matrices(omega: FloatArray, dt: float) -> FloatArray:
    """CT transitions (..., 4, 4) for turn rates ``omega`` (...) [rad/s]."""
    wt = omega * dt
    s, c = np.sin(wt), np.cos(wt)
    small = np.abs(omega) < 1e-9
    safe = np.where(small, 1.0, omega)
    a = np.where(small, dt, s / safe)  # sin(ωT)/ω
    b = np.where(small, 0.5 * omega * dt**2, (1.0 - c) / safe)  # (1 − cos ωT)/ω
    F = np.zeros((*np.shape(omega), 4, 4))
    F[..., 0, 0] = F[..., 1, 1] = 1.0
    F[..., 0, 2], F[..., 0, 3] = a, -b
    F[..., 1, 2], F[..., 1, 3] = b, a
    F[..., 2, 2], F[..., 2, 3] = c, -s
    F[..., 3, 2], F[..., 3, 3] = s, c
    return F


def turn_propagate(
    mean: ArrayLike,
    covariance: ArrayLike,
    turn_rate: float,
    turn_rate_std: float,
    horizon: int,
    dt: float,
    noise: ArrayLike,
    nodes: int = 9,
) -> tuple[FloatArray, FloatArray]:
    """Constant-turn-rate prediction with an uncertain rate ``ω ~ N(turn_rate, turn_rate_std²)``.

    Given ``ω`` the model is linear, so the conditional prediction is exact:
    ``μ_ℓ(ω) = F(ω)^ℓ μ_0``, ``P_ℓ(ω) = F P_{ℓ−1} Fᵀ + Q``. The rate is
    integrated out by Gauss–Hermite quadrature (``nodes`` points, exact for
    polynomials in ``ω`` of degree ``2·nodes − 1``) and the result moment-matched:
    ``μ = Σ_i w_i μ(ω_i)``, ``P = Σ_i w_i (P(ω_i) + (μ(ω_i) − μ)(μ(ω_i) − μ)ᵀ)``.

    Parameters
    ----------
    mean : (M, 4)
        Initial ``[x, y, vx, vy]``, independent of ``ω``.
    covariance : (M, 4, 4)
    turn_rate, turn_rate_std : float
        [rad/s]; ``turn_rate > 0`` turns left (counter-clockwise).
    horizon : int
    dt : float
        [s]
    noise : (4, 4)
        Per-step process noise ``Q``.
    nodes : int
        Quadrature points (1 when ``turn_rate_std = 0``).

    Returns
    -------
    means : (M, N+1, 4)
    covariances : (M, N+1, 4, 4)
    """
    mu0, P, Q, horizon = _gaussians(mean, covariance, noise, horizon, 4)
    turn_rate = finite("turn_rate", turn_rate)
    turn_rate_std = nonnegative("turn_rate_std", turn_rate_std)
    dt = positive("dt", dt)
    nodes = positive_int("nodes", nodes)
    if turn_rate_std > 0:
        xi, wq = np.polynomial.hermite_e.hermegauss(nodes)
        wq = wq / wq.sum()
    else:
        xi, wq = np.zeros(1), np.ones(1)
    F = _ct_matrices(turn_rate + turn_rate_std * xi, dt)  # (I, 4, 4)
    M = mu0.shape[0]
    mu_i = np.broadcast_to(mu0[:, None], (M, xi.size, 4)).copy()
    P_i = np.broadcast_to(P[:, None], (M, xi.size, 4, 4)).copy()
    means = np.empty((M, horizon + 1, 4))
    covs = np.empty((M, horizon + 1, 4, 4))
    for k in range(horizon + 1):
        if k:
            mu_i = np.einsum("iab,mib->mia", F, mu_i)
            P_i = np.einsum("iab,mibc,idc->miad", F, P_i, F) + Q
        m = np.einsum("i,mia->ma", wq, mu_i)
        d = mu_i - m[:, None]
        means[:, k] = m
        covs[:, k] = np.einsum("i,miab->mab", wq, P_i + d[..., :, None] * d[..., None, :])
    return means, covs


def _gaussians(
    mean: ArrayLike, covariance: ArrayLike, noise: ArrayLike, horizon: int, n: int | None
) -> tuple[FloatArray, FloatArray, FloatArray, int]:
    """Validated means (M, n), covariances (M, n, n), noise (n, n) and horizon >= 0."""
    mu = as_array("mean", mean, (None, n))
    M, n = mu.shape
    P = as_array("covariance", covariance, (M, n, n))
    check_psd("covariance", P)
    Q = as_array("noise", noise, (n, n))
    check_psd("noise", Q[None])
    return mu, P, Q, nonnegative_int("horizon", horizon)


def _cv_step(dt: float) -> StepFunction:
    def step(x: FloatArray) -> FloatArray:
        out = x.copy()
        out[..., :2] += dt * x[..., 2:4]
        return out

    return step


def _stop_step(dt: float, decel: float) -> StepFunction:
    """Constant deceleration ``decel`` [m/s²] along the velocity until standstill (exact)."""

    def step(x: FloatArray) -> FloatArray:
        v = x[..., 2:4]
        speed = np.linalg.norm(v, axis=-1)
        unit = v / np.where(speed > 0, speed, 1.0)[..., None]
        moving = speed > decel * dt
        travel = np.where(moving, (speed - 0.5 * decel * dt) * dt, speed**2 / (2.0 * decel))
        new_speed = np.maximum(speed - decel * dt, 0.0)
        out = x.copy()
        out[..., :2] += travel[..., None] * unit
        out[..., 2:4] = new_speed[..., None] * unit
        return out

    return step


def _goal_step(dt: float, goal: FloatArray, speed: FloatArray, tau: float) -> StepFunction:
    """Velocity relaxes to ``speed`` [m/s] (M,) toward ``goal`` (M, 2) with time ``tau``."""
    gain = min(dt / tau, 1.0)

    def step(x: FloatArray) -> FloatArray:
        to_goal = goal[:, None, :] - x[..., :2]  # x: (M, S, 4)
        dist = np.linalg.norm(to_goal, axis=-1)
        desired = np.minimum(speed[:, None], dist / tau)
        v_des = to_goal * (desired / np.where(dist > 1e-9, dist, 1.0))[..., None]
        v_new = x[..., 2:4] + gain * (v_des - x[..., 2:4])
        out = x.copy()
        out[..., :2] += 0.5 * dt * (x[..., 2:4] + v_new)
        out[..., 2:4] = v_new
        return out

    return step


# ------------------------------------------------------------------ generators
def _track_inputs(
    states: ArrayLike, covariances: ArrayLike, radii: ArrayLike, horizon: int, dt: float
) -> tuple[FloatArray, FloatArray, FloatArray, int, float]:
    x0 = as_array("states", states)
    if x0.ndim == 1:
        x0 = x0[None]
    if x0.ndim != 2 or x0.shape[1] != 4:
        raise InputError(f"states must have shape (M, 4) or (4,), got {x0.shape}")
    M = x0.shape[0]
    P0 = as_array("covariances", covariances)
    if P0.ndim == 2:
        P0 = P0[None]
    if P0.shape != (M, 4, 4):
        raise InputError(f"covariances must have shape ({M}, 4, 4) or (4, 4), got {P0.shape}")
    check_psd("covariances", P0)
    r = np.atleast_1d(as_array("radii", radii))
    if r.shape == (1,) and M > 1:
        r = np.repeat(r, M)
    if r.shape != (M,) or np.any(r < 0):
        raise InputError(f"radii must be {M} values >= 0, got {r.tolist()}")
    return x0, P0, r, positive_int("horizon", horizon), positive("dt", dt)


def _noise(process_noise: ArrayLike | None, q_pos: float, q_vel: float) -> FloatArray:
    if process_noise is None:
        nonnegative("q_pos", q_pos)
        nonnegative("q_vel", q_vel)
        return cv_process_noise_diag(q_pos, q_vel)
    Q = as_array("process_noise", process_noise, (4, 4))
    check_psd("process_noise", Q[None])
    return Q


def _mode_weights(weights: ArrayLike | Mapping[str, float] | None, names: Sequence[str], M: int):
    if weights is None:
        weights = {name: DEFAULT_MANEUVER_WEIGHTS.get(name, 1.0) for name in names}
    if isinstance(weights, Mapping):
        unknown = set(weights) - set(names)
        if unknown:
            raise InputError(f"weights name unknown modes {sorted(unknown)}; modes are {names}")
        w = np.array([float(weights.get(name, 0.0)) for name in names])
        if np.any(w < 0) or w.sum() <= 0:
            raise InputError(f"weights must be >= 0 with a positive sum, got {dict(weights)}")
        w = w / w.sum()
    else:
        w = as_array("weights", weights)
    if w.ndim == 1:
        w = np.broadcast_to(w, (M, w.shape[0]))
    if w.shape != (M, len(names)):
        raise InputError(
            f"weights must have shape ({len(names)},) or ({M}, {len(names)}), got {w.shape}"
        )
    return w


def maneuver_modes(
    states: ArrayLike,
    covariances: ArrayLike,
    radii: ArrayLike,
    horizon: int,
    dt: float,
    *,
    modes: Sequence[str] = MANEUVERS,
    weights: ArrayLike | Mapping[str, float] | None = None,
    turn_rate: float = 0.6,
    turn_rate_std: float = 0.15,
    deceleration: float = 1.0,
    process_noise: ArrayLike | None = None,
    q_pos: float = 0.05,
    q_vel: float = 0.2,
) -> MixturePrediction:
    """Keep going / stop / turn left / turn right, from constant-velocity tracks.

    Parameters
    ----------
    states : (M, 4) or (4,)
        Track means ``[x, y, vx, vy]`` [m, m, m/s, m/s].
    covariances : (M, 4, 4) or (4, 4)
        Track covariances.
    radii : (M,) or scalar
        Obstacle radii [m].
    horizon : int
        Number of steps ``N``.
    dt : float
        Step [s].
    modes : sequence of {"straight", "stop", "left", "right"}
        The maneuvers, in this order (``K = len(modes)``).
    weights : (K,), (M, K) or mapping name → weight, optional
        Mode probabilities; a mapping is renormalized over ``modes``
        (default :data:`DEFAULT_MANEUVER_WEIGHTS`).
    turn_rate : float
        Mean turn rate ``ω`` of the turn modes [rad/s] (left is ``+ω``).
    turn_rate_std : float
        Standard deviation of ``ω`` [rad/s] (≥ 0), integrated out by :func:`turn_propagate`.
    deceleration : float
        Braking deceleration of the stop mode [m/s²] (> 0).
    process_noise : (4, 4), optional
        Per-step process noise; default the diagonal ``diag(q_pos², q_pos², q_vel², q_vel²)``.
    q_pos, q_vel : float
        Per-step noise standard deviations [m], [m/s] of the default ``Q``.

    Returns
    -------
    MixturePrediction
        Weights (M, K), means (M, K, N+1, 2) [m], covariances (M, K, N+1, 2, 2) [m²].
    """
    x0, P0, r, N, dt = _track_inputs(states, covariances, radii, horizon, dt)
    names = tuple(modes)
    if not names or any(name not in MANEUVERS for name in names):
        raise InputError(f"modes must be a non-empty sequence of {MANEUVERS}, got {names}")
    Q = _noise(process_noise, q_pos, q_vel)
    nonnegative("turn_rate", turn_rate)
    nonnegative("turn_rate_std", turn_rate_std)
    positive("deceleration", deceleration)
    w = _mode_weights(weights, names, x0.shape[0])
    M = x0.shape[0]
    means = np.empty((M, len(names), N + 1, 2))
    covs = np.empty((M, len(names), N + 1, 2, 2))
    for i, name in enumerate(names):
        if name in ("left", "right"):
            sign = 1.0 if name == "left" else -1.0
            mu, P = turn_propagate(x0, P0, sign * turn_rate, turn_rate_std, N, dt, Q)
        else:
            fn = _cv_step(dt) if name == "straight" else _stop_step(dt, deceleration)
            mu, P = unscented_propagate(fn, x0, P0, N, Q)
        means[:, i] = mu[..., :2]
        covs[:, i] = P[..., :2, :2]
    return MixturePrediction(w, means, covs, r)


def heading_weights(states: ArrayLike, goals: ArrayLike, concentration: float = 2.0) -> FloatArray:
    """Goal probabilities from the current heading (von Mises-like softmax).

    ``π_g ∝ exp(κ·cos θ_g)`` with ``θ_g`` the angle between the velocity and the
    direction to goal ``g``; uniform for a (nearly) standing obstacle.

    Parameters
    ----------
    states : (M, 4)
        ``[x, y, vx, vy]``.
    goals : (G, 2) or (M, G, 2)
        Goal positions [m].
    concentration : float
        ``κ`` ≥ 0 (0: uniform).

    Returns
    -------
    (M, G)
        Weights summing to 1 per obstacle.
    """
    x = as_array("states", states, (None, 4))
    g = _goals(goals, x.shape[0])
    k = nonnegative("concentration", concentration)
    d = g - x[:, None, :2]
    dn = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-9)
    v = x[:, 2:4]
    speed = np.linalg.norm(v, axis=-1)
    cos = np.einsum("mga,ma->mg", dn, v) / np.maximum(speed, 1e-9)[:, None]
    cos = np.where(speed[:, None] > 1e-3, cos, 0.0)
    logits = k * cos
    e = np.exp(logits - logits.max(axis=1, keepdims=True))
    return e / e.sum(axis=1, keepdims=True)


def _goals(goals: ArrayLike, M: int) -> FloatArray:
    g = as_array("goals", goals)
    if g.ndim == 2 and g.shape[1] == 2:
        g = np.broadcast_to(g, (M, *g.shape))
    if g.ndim != 3 or g.shape[0] != M or g.shape[2] != 2 or g.shape[1] < 1:
        raise InputError(f"goals must have shape (G, 2) or ({M}, G, 2), got {g.shape}")
    return np.array(g)


def goal_modes(
    states: ArrayLike,
    covariances: ArrayLike,
    radii: ArrayLike,
    goals: ArrayLike,
    horizon: int,
    dt: float,
    *,
    weights: ArrayLike | None = None,
    concentration: float = 2.0,
    preferred_speed: float | None = None,
    relaxation_time: float = 0.5,
    process_noise: ArrayLike | None = None,
    q_pos: float = 0.05,
    q_vel: float = 0.2,
) -> MixturePrediction:
    """One mode per known goal: walk toward it, slowing down on arrival.

    Mode ``g``'s dynamics: ``v ← v + (dt/τ)(v_des − v)``,
    ``v_des = min(v_pref, ‖g − p‖/τ)·(g − p)/‖g − p‖``,
    ``p ← p + dt·(v + v')/2``; propagated by :func:`unscented_propagate`.

    Parameters
    ----------
    states, covariances, radii, horizon, dt
        As in :func:`maneuver_modes`.
    goals : (G, 2) or (M, G, 2)
        Goal positions [m]; ``K = G`` modes.
    weights : (G,) or (M, G), optional
        Goal probabilities; default :func:`heading_weights` with ``concentration``.
    concentration : float
        ``κ`` of the default weights.
    preferred_speed : float, optional
        ``v_pref`` [m/s]; default each track's current speed (at least 0.1 m/s).
    relaxation_time : float
        ``τ`` [s] (> 0).
    process_noise, q_pos, q_vel
        As in :func:`maneuver_modes`.

    Returns
    -------
    MixturePrediction
        Weights (M, G), means (M, G, N+1, 2) [m], covariances (M, G, N+1, 2, 2) [m²].
    """
    x0, P0, r, N, dt = _track_inputs(states, covariances, radii, horizon, dt)
    M = x0.shape[0]
    g = _goals(goals, M)
    G = g.shape[1]
    Q = _noise(process_noise, q_pos, q_vel)
    tau = positive("relaxation_time", relaxation_time)
    if preferred_speed is None:
        speed = np.maximum(np.linalg.norm(x0[:, 2:4], axis=1), 0.1)
    else:
        speed = np.full(M, positive("preferred_speed", preferred_speed))
    if weights is None:
        w = heading_weights(x0, g, concentration)
    else:
        w = as_array("weights", weights)
        if w.ndim == 1:
            w = np.broadcast_to(w, (M, w.shape[0]))
        if w.shape != (M, G):
            raise InputError(f"weights must have shape ({G},) or ({M}, {G}), got {w.shape}")
    means = np.empty((M, G, N + 1, 2))
    covs = np.empty((M, G, N + 1, 2, 2))
    for i in range(G):
        mu, P = unscented_propagate(_goal_step(dt, g[:, i], speed, tau), x0, P0, N, Q)
        means[:, i] = mu[..., :2]
        covs[:, i] = P[..., :2, :2]
    return MixturePrediction(w, means, covs, r)
