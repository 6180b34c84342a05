"""Shared pieces of the velocity-controlled unicycle models (internal).

The three unicycle discretizations (:class:`~sqpnav.models.Unicycle`,
:class:`~sqpnav.models.RotateThenMoveUnicycle`, :class:`~sqpnav.models.ArcUnicycle`)
have the same state ``[px, py, θ]``, the same controls ``[v, ω]`` and the same
limits; they differ only in how a step moves the pose. This base class holds
the limits, the projection, braking and the pursuit rollout; a subclass gives
the step (vectorized and as scalar arithmetic for the per-step pursuit loop).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.models.base import ModelLimits

if TYPE_CHECKING:
    from sqpnav.config import PlannerConfig

#: a way point counts as passed within this distance [m] in the pursuit rollouts
PASS_RADIUS = 0.3
#: heading gain of the pursuit rollouts [1/s]
HEADING_GAIN = 2.0


def next_waypoint(pts: list[tuple[float, float]], ti: int, px: float, py: float) -> int:
    """Index of the way point to steer at from ``(px, py)`` [m].

    ``ti`` advanced past the way points within :data:`PASS_RADIUS`, never past the last.
    """
    while ti < len(pts) - 1 and math.hypot(pts[ti][0] - px, pts[ti][1] - py) < PASS_RADIUS:
        ti += 1
    return ti


def clip_sequence(
    controls: FloatArray, previous_control: FloatArray, limits: ModelLimits
) -> FloatArray:
    """Controls (N, nu) clipped stage by stage: rate limits from the last one, then the box."""
    out = np.empty_like(controls)
    last = previous_control
    lo, hi, rate = limits.u_lower, limits.u_upper, limits.rate
    for k in range(controls.shape[0]):
        u = np.clip(controls[k], last - rate, last + rate)
        last = out[k] = np.clip(u, lo, hi)
    return out


class VelocityUnicycle(ABC):
    """Base of the unicycles with state ``[px, py, θ]`` and controls ``[v, ω]``.

    Subclass it to plan with another unicycle discretization: define ``name``,
    ``step``, ``jacobians``, ``a_pattern`` and ``b_pattern`` (and, for speed, a
    closed-form ``rollout`` and a scalar ``advance``); the limits, projection,
    braking and pursuit come from here.

    Limits read from :class:`~sqpnav.config.PlannerConfig`: ``v ∈ v_bounds``,
    ``ω ∈ w_bounds``, ``|Δv| ≤ a_max·dt``, ``|Δω| ≤ alpha_max·dt`` (``None``:
    no rate limit); the states are free.
    """

    name = "velocity_unicycle"
    nx = 3
    nu = 2
    state_names: tuple[str, ...] = ("px", "py", "theta")
    control_names: tuple[str, ...] = ("v", "omega")
    heading_index: int | None = 2
    integrators: tuple[tuple[int, int], ...] = ()

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    def __eq__(self, other: object) -> bool:
        return type(self) is type(other)

    def __hash__(self) -> int:
        return hash(type(self))

    # ---------------------------------------------------------- to override
    def advance(
        self, px: float, py: float, th: float, v: float, w: float, dt: float
    ) -> tuple[float, float, float]:
        """One step of the pose in scalar arithmetic (same numbers as :meth:`step`).

        This default calls :meth:`step`; the shipped models override it with
        scalar formulas (it runs in the per-step pursuit loop).
        """
        nxt = self.step(np.array([px, py, th]), np.array([v, w]), dt)
        return float(nxt[0]), float(nxt[1]), float(nxt[2])

    @abstractmethod
    def step(self, x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
        """Next states (..., 3) for states (..., 3) and controls (..., 2)."""

    def rollout(self, x0: FloatArray, controls: FloatArray, dt: float) -> FloatArray:
        """States (..., N+1, 3) from ``x0`` (..., 3) under ``controls`` (..., N, 2).

        This default runs the :meth:`step` recursion; the shipped models
        override it with closed forms (cumulative sums).
        """
        x0 = np.asarray(x0, dtype=np.float64)
        u = np.asarray(controls, dtype=np.float64)
        lead = np.broadcast_shapes(x0.shape[:-1], u.shape[:-2])
        out = np.empty((*lead, u.shape[-2] + 1, 3))
        out[..., 0, :] = x0
        for k in range(u.shape[-2]):
            out[..., k + 1, :] = self.step(out[..., k, :], u[..., k, :], dt)
        return out

    @abstractmethod
    def jacobians(self, x: FloatArray, u: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
        """Exact ``A`` (..., 3, 3) and ``B`` (..., 3, 2) at ``(x, u)``."""

    @abstractmethod
    def a_pattern(self) -> tuple[tuple[int, int], ...]:
        """Structurally nonzero entries of ``A``."""

    @abstractmethod
    def b_pattern(self) -> tuple[tuple[int, int], ...]:
        """Structurally nonzero entries of ``B``."""

    # ------------------------------------------------------------- limits
    def limits(self, config: PlannerConfig) -> ModelLimits:
        """``[v, ω]`` box from ``v_bounds``, ``w_bounds``; rate limits a_max, alpha_max."""
        dt = config.dt
        return ModelLimits(
            u_lower=np.array([config.v_bounds[0], config.w_bounds[0]]),
            u_upper=np.array([config.v_bounds[1], config.w_bounds[1]]),
            rate=np.array(
                [
                    config.a_max * dt if config.a_max is not None else np.inf,
                    config.alpha_max * dt if config.alpha_max is not None else np.inf,
                ]
            ),
            x_lower=np.full(self.nx, -np.inf),
            x_upper=np.full(self.nx, np.inf),
        )

    def project(
        self,
        x0: FloatArray,
        controls: FloatArray,
        previous_control: FloatArray,
        dt: float,
        limits: ModelLimits,
    ) -> FloatArray:
        """Controls (N, 2) clipped to the rate limits (from the last one), then to the box."""
        return clip_sequence(controls, previous_control, limits)

    def brake(
        self,
        x0: FloatArray,
        previous_control: FloatArray,
        dt: float,
        horizon: int,
        limits: ModelLimits,
    ) -> FloatArray:
        """``v → max(v_lower, 0)``, ``ω → 0`` as fast as the rate limits allow."""
        target = np.zeros((horizon, 2)) + np.array([max(float(limits.u_lower[0]), 0.0), 0.0])
        return self.project(x0, target, previous_control, dt, limits)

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
        """Pure pursuit through ``targets``: ``ω = 2/s · heading error``, ``v = speed·cos⁺(error)``.

        ``v`` is also capped so as not to overshoot the way point in one step; the
        rate limits and the box apply stage by stage; the pose moves by
        :meth:`advance`. Scalar arithmetic (this runs every control step).
        """
        px, py, th = float(x0[0]), float(x0[1]), float(x0[2])
        lv, lw = float(previous_control[0]), float(previous_control[1])
        rv, rw = float(limits.rate[0]), float(limits.rate[1])
        vlo, wlo = float(limits.u_lower[0]), float(limits.u_lower[1])
        vhi, whi = float(limits.u_upper[0]), float(limits.u_upper[1])
        pts = [(float(t[0]), float(t[1])) for t in targets]
        out = np.empty((horizon, 2))
        ti = 0
        for k in range(horizon):
            ti = next_waypoint(pts, ti, px, py)
            dx, dy = pts[ti][0] - px, pts[ti][1] - py
            err = (math.atan2(dy, dx) - th + math.pi) % (2.0 * math.pi) - math.pi
            v = min(speed, math.hypot(dx, dy) / dt) * max(0.0, math.cos(err))
            v = min(max(min(max(v, lv - rv), lv + rv), vlo), vhi)
            w = min(max(min(max(HEADING_GAIN * err, lw - rw), lw + rw), wlo), whi)
            out[k, 0], out[k, 1] = lv, lw = v, w
            px, py, th = self.advance(px, py, th, v, w, dt)
        return out
