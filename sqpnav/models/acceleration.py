"""Unicycle with acceleration inputs: ``v`` and ``ω`` are states, jerk is the control rate."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.errors import ConfigError
from sqpnav.models._velocity import HEADING_GAIN, VelocityUnicycle, next_waypoint
from sqpnav.models.base import ModelLimits
from sqpnav.models.rotate_then_move import RotateThenMoveUnicycle

if TYPE_CHECKING:
    from sqpnav.config import PlannerConfig

__all__ = ["AccelerationUnicycle"]


class AccelerationUnicycle:
    """Unicycle ``x = [px, py, θ, v, ω]``, ``u = [a, α]`` [m/s², rad/s²].

    The velocities integrate the accelerations first, then the pose moves with
    the new velocities by the velocity model ``base`` (semi-implicit Euler)::

        v' = v + dt·a,   ω' = ω + dt·α,   [px', py', θ'] = base.step([px, py, θ], [v', ω'])

    so that the velocity the robot drives during step ``k`` is ``x_{k+1}[3:]``:
    a velocity-commanded robot is sent ``(v', ω')``. With
    ``base = RotateThenMoveUnicycle()`` (default) that is CrowdNav's robot with
    bounded accelerations. The Jacobians chain the base model's:
    ``A = [[A_b, B_b], [0, I]]``, ``B = [[dt·B_b], [dt·I]]`` with ``A_b, B_b`` at
    ``(pose, (v', ω'))``.

    Limits read from :class:`~sqpnav.config.PlannerConfig`: ``|a| ≤ a_max``,
    ``|α| ≤ alpha_max`` (``None``: unbounded) as control bounds; ``v ∈
    v_bounds`` and ``ω ∈ w_bounds`` as bounds of the states ``x_1..x_N``
    (relaxed while a measured velocity outside them is brought back, see
    :meth:`~sqpnav.models.ModelLimits.stage_state_bounds`); no rate limit on
    ``[a, α]``. The cost's ``weights.rate`` then penalizes the jerk
    ``(a_k − a_{k−1})²`` and ``weights.control`` the accelerations. Registry
    name ``"unicycle_accel"``.

    Parameters
    ----------
    base : velocity unicycle model, optional
        :class:`~sqpnav.models.Unicycle`, :class:`~sqpnav.models.RotateThenMoveUnicycle`
        (default) or :class:`~sqpnav.models.ArcUnicycle`.
    """

    name = "unicycle_accel"
    nx = 5
    nu = 2
    state_names: tuple[str, ...] = ("px", "py", "theta", "v", "omega")
    control_names: tuple[str, ...] = ("a", "alpha")
    heading_index: int | None = 2
    integrators: tuple[tuple[int, int], ...] = ((3, 0), (4, 1))

    def __init__(self, base: VelocityUnicycle | None = None) -> None:
        self.base = base if base is not None else RotateThenMoveUnicycle()
        if not isinstance(self.base, VelocityUnicycle):
            raise ConfigError(
                "base must be a velocity unicycle (Unicycle, RotateThenMoveUnicycle, "
                f"ArcUnicycle), got {type(base).__name__}"
            )

    def __repr__(self) -> str:
        return f"AccelerationUnicycle(base={self.base!r})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, AccelerationUnicycle) and other.base == self.base

    def __hash__(self) -> int:
        return hash((AccelerationUnicycle, self.base))

    def step(self, x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
        """Next states (..., 5) for states (..., 5) and accelerations (..., 2)."""
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        vel = x[..., 3:5] + dt * u
        pose = self.base.step(x[..., :3], vel, dt)
        return np.concatenate([pose, np.broadcast_to(vel, (*pose.shape[:-1], 2))], axis=-1)

    def rollout(self, x0: FloatArray, controls: FloatArray, dt: float) -> FloatArray:
        """States (..., N+1, 5) from ``x0`` (..., 5) under accelerations (..., N, 2)."""
        x0 = np.asarray(x0, dtype=np.float64)
        u = np.asarray(controls, dtype=np.float64)
        vel = x0[..., None, 3:5] + dt * np.cumsum(u, axis=-2)  # (..., N, 2): v_1..v_N
        poses = self.base.rollout(x0[..., :3], vel, dt)  # (..., N+1, 3)
        lead = poses.shape[:-2]
        out = np.empty((*lead, u.shape[-2] + 1, 5))
        out[..., :3] = poses
        out[..., 0, 3:] = x0[..., 3:5]
        out[..., 1:, 3:] = vel
        return out

    def jacobians(self, x: FloatArray, u: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
        """Exact ``A`` (..., 5, 5) and ``B`` (..., 5, 2) by the chain rule through ``base``."""
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        lead = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        vel = x[..., 3:5] + dt * u
        Ab, Bb = self.base.jacobians(x[..., :3], vel, dt)
        A = np.zeros((*lead, 5, 5))
        A[..., :3, :3] = Ab
        A[..., :3, 3:] = Bb
        A[..., 3, 3] = A[..., 4, 4] = 1.0
        B = np.zeros((*lead, 5, 2))
        B[..., :3, :] = dt * Bb
        B[..., 3, 0] = B[..., 4, 1] = dt
        return A, B

    def a_pattern(self) -> tuple[tuple[int, int], ...]:
        """Nonzero entries of ``A``: the base's ``A``, its ``B`` beside it, the identity."""
        return (
            tuple(self.base.a_pattern())
            + tuple((r, c + 3) for r, c in self.base.b_pattern())
            + ((3, 3), (4, 4))
        )

    def b_pattern(self) -> tuple[tuple[int, int], ...]:
        """Structurally nonzero entries of ``B``."""
        return (*self.base.b_pattern(), (3, 0), (4, 1))

    def limits(self, config: PlannerConfig) -> ModelLimits:
        """Acceleration bounds from ``a_max``/``alpha_max``; ``v``, ``ω`` state bounds."""
        a = config.a_max if config.a_max is not None else np.inf
        al = config.alpha_max if config.alpha_max is not None else np.inf
        inf = np.inf
        return ModelLimits(
            u_lower=np.array([-a, -al]),
            u_upper=np.array([a, al]),
            rate=np.full(2, inf),
            x_lower=np.array([-inf, -inf, -inf, config.v_bounds[0], config.w_bounds[0]]),
            x_upper=np.array([inf, inf, inf, config.v_bounds[1], config.w_bounds[1]]),
        )

    def _accelerate(
        self,
        vel: FloatArray,
        want: FloatArray,
        last: FloatArray,
        lo: FloatArray,
        hi: FloatArray,
        dt: float,
        limits: ModelLimits,
    ) -> FloatArray:
        """The acceleration (2,) closest to ``want`` that keeps ``vel + dt·a`` in ``[lo, hi]``.

        Acceleration bounds and the velocity bounds always apply (the relaxed
        stage bounds make them compatible); the jerk limit only where it fits.
        """
        a_lo = np.maximum(limits.u_lower, (lo - vel) / dt)
        a_hi = np.minimum(limits.u_upper, (hi - vel) / dt)
        a_hi = np.maximum(a_hi, a_lo)  # rounding only: the relaxed bounds meet
        j_lo = np.maximum(a_lo, last - limits.rate)
        j_hi = np.minimum(a_hi, last + limits.rate)
        fits = j_lo <= j_hi
        lo_b = np.where(fits, j_lo, a_lo)
        hi_b = np.where(fits, j_hi, a_hi)
        return np.asarray(np.clip(want, lo_b, hi_b))

    def _stage_bounds(
        self, x0: FloatArray, horizon: int, dt: float, limits: ModelLimits
    ) -> tuple[FloatArray, FloatArray]:
        lo, hi = limits.stage_state_bounds(x0, horizon, dt, self.integrators)
        return lo[:, 3:5], hi[:, 3:5]

    def project(
        self,
        x0: FloatArray,
        controls: FloatArray,
        previous_control: FloatArray,
        dt: float,
        limits: ModelLimits,
    ) -> FloatArray:
        """Accelerations (N, 2) clipped so that the bounds of ``a, α`` and of ``v, ω`` hold."""
        lo, hi = self._stage_bounds(x0, controls.shape[0], dt, limits)
        out = np.empty_like(controls)
        vel = np.array(x0[3:5], dtype=np.float64)
        last = np.asarray(previous_control, dtype=np.float64)
        for k in range(controls.shape[0]):
            last = out[k] = self._accelerate(vel, controls[k], last, lo[k], hi[k], dt, limits)
            vel = vel + dt * last
        return out

    def brake(
        self,
        x0: FloatArray,
        previous_control: FloatArray,
        dt: float,
        horizon: int,
        limits: ModelLimits,
    ) -> FloatArray:
        """Decelerate to ``v = max(v_lower, 0)``, ``ω = 0`` as fast as the bounds allow."""
        lo, hi = self._stage_bounds(x0, horizon, dt, limits)
        target = np.array([max(float(limits.x_lower[3]), 0.0), 0.0])
        out = np.empty((horizon, 2))
        vel = np.array(x0[3:5], dtype=np.float64)
        last = np.asarray(previous_control, dtype=np.float64)
        for k in range(horizon):
            want = (target - vel) / dt
            last = out[k] = self._accelerate(vel, want, last, lo[k], hi[k], dt, limits)
            vel = vel + dt * last
        return out

    def steer(
        self,
        x0: FloatArray,
        targets: list[FloatArray],
        speed: float,
        previous_control: FloatArray,
        dt: float,
        horizon: int,
        limits: ModelLimits,
    ) -> FloatArray:
        """Pursuit: the velocity unicycles' ``(v, ω)`` rule, through bounded accelerations."""
        lo, hi = self._stage_bounds(x0, horizon, dt, limits)
        px, py, th = float(x0[0]), float(x0[1]), float(x0[2])
        vel = np.array(x0[3:5], dtype=np.float64)
        last = np.asarray(previous_control, dtype=np.float64)
        pts = [(float(t[0]), float(t[1])) for t in targets]
        out = np.empty((horizon, 2))
        ti = 0
        for k in range(horizon):
            ti = next_waypoint(pts, ti, px, py)
            dx, dy = pts[ti][0] - px, pts[ti][1] - py
            err = (math.atan2(dy, dx) - th + math.pi) % (2.0 * math.pi) - math.pi
            v_want = min(speed, math.hypot(dx, dy) / dt) * max(0.0, math.cos(err))
            want = (np.array([v_want, HEADING_GAIN * err]) - vel) / dt
            last = out[k] = self._accelerate(vel, want, last, lo[k], hi[k], dt, limits)
            vel = vel + dt * last
            px, py, th = self.base.advance(px, py, th, float(vel[0]), float(vel[1]), dt)
        return out
