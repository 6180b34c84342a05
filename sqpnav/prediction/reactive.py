"""Interaction-aware prediction: people who react to the robot deflect from its plan.

A person who sees the robot changes velocity to avoid it. Modelled as reciprocal
collision avoidance (van den Berg, Guy, Lin and Manocha 2011, "Reciprocal n-body collision
avoidance", ORCA): the person at ``p`` with velocity ``v`` and the robot at ``r`` with
velocity ``w`` collide within ``τ`` when their relative motion brings them closer than the
sum of their radii ``R`` over ``[0, τ]``; the smallest change ``u`` [m/s] of the relative
velocity ``v − w`` that avoids it is the **avoidance feature** (:class:`AvoidanceModel`,
zero without a conflict). A person with **reactivity gain** ``g`` changes velocity by
``g·u`` per step (ORCA's reciprocal agents take half: ``g = 0.5``; a person who cannot
see the robot ``g = 0``).

**The gain, online** (:class:`ReactivityEstimator`): each step the observed change of a
person's velocity ``Δv = v(t) − v(t−1)`` [m/s] is regressed on the feature ``u`` of the
previous step's positions and velocities (the robot's own, observed). Bayesian ridge
regression, hierarchical: a person's gain has the prior mean ``ḡ`` (the gain pooled over
everyone seen, itself with a zero-mean prior) and precision ``prior_weight``:
``ĝ = clip((Σ uᵀΔv + λ·ḡ) / (Σ uᵀu + λ), 0, 1)``, variance ``σ²/(Σ uᵀu + λ)`` with ``σ²``
the residual variance of ``Δv`` per component (pooled with a prior). Without evidence (the
robot never came into conflict with anyone) ``ĝ = 0``; for people who cannot see the robot
(recorded ETH/UCY people) the correlation of ``Δv`` with ``u`` is noise and ``ĝ`` stays
near 0. The residual — a person's goal seeking, other people, walls — is the regression's
noise.

**The deflected prediction** (:func:`deflection`, :func:`deflect`): along the robot's
expected path (the planner's previous nominal shifted by one stage, with its velocities),
stage by stage, the person's displaced mean and velocity meet the robot, the feature
``u_k`` there changes the velocity by ``ĝ·u_k`` and the position moves with the new
velocity (the velocity walk's convention): ``Δv_{k+1} = Δv_k + ĝ·u_k``,
``Δμ_{k+1} = Δμ_k + Δv_{k+1}·dt``, ``Δμ_0 = 0``. A resolved conflict has ``u = 0``: the
deflection stops growing. The covariance adds the gain's uncertainty through the secant
sensitivity ``Δμ/ĝ``: ``min(var/ĝ², 1)·Δμ Δμᵀ`` (never wider than the deflection itself:
the base covariance already describes people who do not react), so ``ĝ = 0`` gives the
base prediction exactly. The robot's plan is fixed when the prediction is made (the
previous nominal), so the displacement is a constant of the QP: no gradient enters it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from sqpnav._validation import FloatArray, positive
from sqpnav.errors import InputError
from sqpnav.prediction.gaussian import GaussianPrediction

__all__ = [
    "AvoidanceModel",
    "ReactivityEstimator",
    "deflect",
    "deflection",
]


@dataclass(frozen=True)
class AvoidanceModel:
    """The reciprocal-avoidance feature ``u`` (module notes; van den Berg et al. 2011).

    Attributes
    ----------
    time_horizon : float
        ``τ`` [s]: collisions later than this are not avoided yet.
    """

    time_horizon: float = 5.0

    def __post_init__(self) -> None:
        positive("reactive.time_horizon", self.time_horizon)

    def feature(
        self,
        person_pos: ArrayLike,
        person_vel: ArrayLike,
        robot_pos: ArrayLike,
        robot_vel: ArrayLike,
        radii_sum: ArrayLike,
        dt: float,
    ) -> FloatArray:
        """The velocity change ``u`` (..., 2) [m/s] that avoids the robot within ``τ``.

        Parameters
        ----------
        person_pos, person_vel, robot_pos, robot_vel : array_like
            Shapes broadcasting to (..., 2): positions [m] and velocities [m/s].
        radii_sum : array_like
            Shape broadcasting to (...): person + robot radius [m].
        dt : float
            Step [s]: already overlapping, the overlap is to be resolved in one step.

        Notes
        -----
        ``u = 0`` when the relative velocity ``v − w`` keeps the pair at least
        ``radii_sum`` apart over ``[0, τ]``; else the smallest change of the relative
        velocity that leaves the truncated velocity obstacle: onto its cut-off circle
        (centre ``d/τ``, radius ``R/τ``, ``d`` the robot's position relative to the
        person) or onto the nearer of its two legs (tangents from the origin to the disc
        of radius ``R`` round ``d``), as in ORCA. Overlapping (``‖d‖ < R``), onto the
        circle of centre ``d/dt`` and radius ``R/dt``.
        """
        d = np.asarray(robot_pos, dtype=np.float64) - np.asarray(person_pos, dtype=np.float64)
        rv = np.asarray(person_vel, dtype=np.float64) - np.asarray(robot_vel, dtype=np.float64)
        r = np.asarray(radii_sum, dtype=np.float64)
        d, rv = np.broadcast_arrays(d, rv)
        r = np.broadcast_to(r, d.shape[:-1])
        tau = self.time_horizon
        dist2 = np.sum(d * d, axis=-1)
        vv = np.sum(rv * rv, axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_star = np.where(vv > 1e-12, np.sum(d * rv, axis=-1) / np.where(vv > 1e-12, vv, 1), 0)
        t_star = np.clip(t_star, 0.0, tau)
        miss = d - t_star[..., None] * rv
        inside = np.sum(miss * miss, axis=-1) < r * r
        u = np.zeros_like(d)
        overlap = dist2 < r * r
        # cut-off circle (also the overlapping case, with dt for tau)
        horizon = np.where(overlap, dt, tau)[..., None]
        w = rv - d / horizon
        w_len = np.hypot(w[..., 0], w[..., 1])
        dot1 = np.sum(w * d, axis=-1)
        circle = overlap | ((dot1 < 0) & (dot1 * dot1 > r * r * w_len * w_len))
        with np.errstate(divide="ignore", invalid="ignore"):
            unit_w = np.where(w_len[..., None] > 1e-12, w / w_len[..., None], 0.0)
        u_circle = (r / horizon[..., 0] - w_len)[..., None] * unit_w
        # legs
        leg = np.sqrt(np.maximum(dist2 - r * r, 0.0))
        det = d[..., 0] * w[..., 1] - d[..., 1] * w[..., 0]
        safe = np.where(dist2 > 1e-12, dist2, 1.0)
        left = np.stack([d[..., 0] * leg - d[..., 1] * r, d[..., 0] * r + d[..., 1] * leg], -1)
        right = -np.stack([d[..., 0] * leg + d[..., 1] * r, -d[..., 0] * r + d[..., 1] * leg], -1)
        direction = np.where((det > 0)[..., None], left, right) / safe[..., None]
        u_leg = np.sum(rv * direction, axis=-1)[..., None] * direction - rv
        u = np.where(circle[..., None], u_circle, u_leg)
        return np.asarray(np.where((inside | overlap)[..., None], u, 0.0))


def deflection(
    model: AvoidanceModel,
    means: ArrayLike,
    velocities: ArrayLike,
    robot_path: ArrayLike,
    robot_velocities: ArrayLike,
    radii_sums: ArrayLike,
    gains: ArrayLike,
    dt: float,
) -> FloatArray:
    """Displacements ``Δμ`` (M, N+1, 2) [m] of people with gains ``g`` (M,) avoiding the robot.

    Stage by stage: ``Δv_{k+1} = Δv_k + g·u_k`` with ``u_k`` the model's feature at the
    displaced person (``means + Δμ_k``, ``velocities + Δv_k``) against the robot at
    ``robot_path[k]`` with ``robot_velocities[k]``, then ``Δμ_{k+1} = Δμ_k + Δv_{k+1}·dt``
    (``Δμ_0 = 0``). ``means``, ``velocities`` (M, N+1, 2) [m, m/s]: the base prediction;
    ``robot_path``, ``robot_velocities`` (N+1, 2); ``radii_sums`` (M,) [m].
    """
    mu = np.asarray(means, dtype=np.float64)
    vel = np.asarray(velocities, dtype=np.float64)
    path = np.asarray(robot_path, dtype=np.float64)
    path_v = np.asarray(robot_velocities, dtype=np.float64)
    g = np.asarray(gains, dtype=np.float64).reshape(-1, 1)
    r = np.asarray(radii_sums, dtype=np.float64).reshape(-1)
    out = np.zeros_like(mu)
    dv = np.zeros((mu.shape[0], 2))
    for k in range(mu.shape[1] - 1):
        u = model.feature(mu[:, k] + out[:, k], vel[:, k] + dv, path[k], path_v[k], r, dt)
        dv = dv + g * u
        out[:, k + 1] = out[:, k] + dv * dt
    return out


def deflect(
    prediction: GaussianPrediction,
    displacement: ArrayLike,
    gains: ArrayLike,
    gain_variances: ArrayLike,
) -> GaussianPrediction:
    """The first ``M`` obstacles of ``prediction`` displaced by ``Δμ`` (module notes).

    Parameters
    ----------
    prediction : GaussianPrediction
        The base prediction (people first, then any static obstacles, untouched).
    displacement : array_like
        ``Δμ`` (M, N+1, 2) [m] from :func:`deflection` at the gains ``ĝ``.
    gains, gain_variances : array_like
        ``ĝ`` (M,) (≥ 0) and its variance (M,).

    Returns
    -------
    GaussianPrediction
        Means ``μ + Δμ``, covariances ``Σ + min(var/ĝ², 1)·Δμ Δμᵀ`` (the gain's
        uncertainty through the secant sensitivity ``Δμ/ĝ``, capped at the deflection's
        own size); the inputs are not modified.
    """
    s = np.asarray(displacement, dtype=np.float64)
    g = np.asarray(gains, dtype=np.float64).reshape(-1)
    var = np.asarray(gain_variances, dtype=np.float64).reshape(-1)
    m = g.shape[0]
    if s.shape != (m, prediction.horizon + 1, 2) or var.shape != (m,):
        raise InputError(
            f"displacement must be (M, N+1, 2) = ({m}, {prediction.horizon + 1}, 2) and "
            f"gain_variances (M,), got {s.shape} and {var.shape}"
        )
    if m > prediction.num_obstacles:
        raise InputError(f"{m} gains for a prediction of {prediction.num_obstacles} obstacles")
    if np.any(~np.isfinite(g)) or np.any(g < 0) or np.any(~np.isfinite(var)) or np.any(var < 0):
        raise InputError("gains and gain_variances must be finite and >= 0")
    means = np.array(prediction.means, dtype=np.float64)
    covs = np.array(prediction.covariances, dtype=np.float64)
    means[:m] += s
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(g > 0, np.minimum(var / np.where(g > 0, g * g, 1.0), 1.0), 0.0)
    covs[:m] += share[:, None, None, None] * (s[..., :, None] * s[..., None, :])
    return GaussianPrediction(means, covs, prediction.radii)


@dataclass
class _Track:
    """A person's sufficient statistics and last observation."""

    sff: float = 0.0
    sfa: float = 0.0
    saa: float = 0.0
    n: int = 0
    last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # pos, vel, feature u


@dataclass
class ReactivityEstimator:
    """Per-person reactivity gains ``ĝ`` (dimensionless), estimated online (module notes).

    Call :meth:`update` once per control step with everyone in sight; :meth:`gains`
    gives the current estimates and variances for a list of ids.

    Attributes
    ----------
    model : AvoidanceModel
        The avoidance feature ``u`` the gains multiply.
    prior_weight : float
        ``λ`` [(m/s)²]: a person's prior precision relative to their evidence ``Σ uᵀu``
        (the squared avoidance velocity [m/s] that weighs as much as the prior). The
        prior's mean is the population's gain ``ḡ`` (below).
    population_weight : float
        ``λ₀`` [(m/s)²]: the population gain's prior precision; its prior mean is 0:
        ``ḡ = clip(Σ_all uᵀΔv / (Σ_all uᵀu + λ₀), 0, max_gain)`` over everyone seen
        since :meth:`reset` (people in one place react alike; without evidence, 0).
    noise_std : float
        Prior standard deviation [m/s] of a step's velocity change unexplained by the
        robot (the residual), pooled with the observed residuals over
        ``noise_weight`` pseudo-steps.
    noise_weight : float
        Pseudo-observations (scalar components) of the residual prior.
    max_gain : float
        Upper clip of ``ĝ`` (1: the person avoids the whole conflict in one step).
    """

    model: AvoidanceModel = field(default_factory=AvoidanceModel)
    prior_weight: float = 0.05
    population_weight: float = 0.25
    noise_std: float = 0.1
    noise_weight: float = 20.0
    max_gain: float = 1.0
    _tracks: dict[int, _Track] = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        positive("reactive.prior_weight", self.prior_weight)
        positive("reactive.population_weight", self.population_weight)
        positive("reactive.noise_std", self.noise_std)
        positive("reactive.noise_weight", self.noise_weight)
        positive("reactive.max_gain", self.max_gain)

    def reset(self) -> None:
        """Forget every person (a new episode)."""
        self._tracks.clear()

    def update(
        self,
        ids: ArrayLike,
        positions: ArrayLike,
        velocities: ArrayLike,
        radii_sums: ArrayLike,
        robot_position: ArrayLike,
        robot_velocity: ArrayLike,
        dt: float,
    ) -> None:
        """Add one step's observations of the people ``ids`` (M,).

        Parameters
        ----------
        ids : array_like of int, shape (M,)
            Stable identities.
        positions, velocities : array_like, shape (M, 2)
            [m], [m/s] this step.
        radii_sums : array_like, shape (M,)
            Person + robot radius [m].
        robot_position, robot_velocity : array_like, shape (2,)
            The robot's position [m] and velocity [m/s] this step.
        dt : float
            The step [s] since the previous call.

        Notes
        -----
        A person seen at the previous step adds the pair ``(u, Δv)`` of the previous
        step's feature and the velocity change since. A person absent for a step starts
        again (no pair across the gap).
        """
        ids_a = np.asarray(ids).reshape(-1)
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        vel = np.asarray(velocities, dtype=np.float64).reshape(-1, 2)
        rad = np.asarray(radii_sums, dtype=np.float64).reshape(-1)
        feats = self.model.feature(pos, vel, robot_position, robot_velocity, rad, dt)
        seen = set()
        for i, pid in enumerate(ids_a.tolist()):
            pid = int(pid)
            seen.add(pid)
            tr = self._tracks.setdefault(pid, _Track())
            if tr.last is not None:
                _, v0, f0 = tr.last
                a = vel[i] - v0
                tr.sff += float(f0 @ f0)
                tr.sfa += float(f0 @ a)
                tr.saa += float(a @ a)
                tr.n += 2  # two scalar observations (x and y)
            tr.last = (pos[i].copy(), vel[i].copy(), feats[i].copy())
        for pid, tr in self._tracks.items():
            if pid not in seen:
                tr.last = None

    def gains(self, ids: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """``(ĝ (M,), var (M,))`` of the people ``ids`` (M,); 0 for unknown ids."""
        ids_a = np.asarray(ids).reshape(-1)
        g = np.zeros(ids_a.shape[0])
        var = np.zeros(ids_a.shape[0])
        prior = self.population_gain()
        for i, pid in enumerate(ids_a.tolist()):
            tr = self._tracks.get(int(pid), _Track())
            g[i], var[i] = self._estimate(tr, prior)
        return g, var

    def population_gain(self) -> float:
        """``ḡ``: the pooled gain of everyone seen since :meth:`reset` (0 without evidence)."""
        sff = sum(t.sff for t in self._tracks.values())
        sfa = sum(t.sfa for t in self._tracks.values())
        return float(np.clip(sfa / (sff + self.population_weight), 0.0, self.max_gain))

    def _estimate(self, tr: _Track, prior: float) -> tuple[float, float]:
        den = tr.sff + self.prior_weight
        mean = (tr.sfa + self.prior_weight * prior) / den
        # residual sum of squares at the ridge estimate, pooled with the prior
        rss = max(tr.saa - 2.0 * mean * tr.sfa + mean * mean * tr.sff, 0.0)
        sigma2 = (self.noise_weight * self.noise_std**2 + rss) / (self.noise_weight + tr.n)
        return float(np.clip(mean, 0.0, self.max_gain)), sigma2 / den
