"""sqpnav's unicycle: move along the current heading, then turn (forward Euler).

Exact Jacobians derived in docs/theory.md; the other models in docs/models.md.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from sqpnav import kernels
from sqpnav._validation import FloatArray
from sqpnav.kernels import plain
from sqpnav.kernels.unicycle import rollout_into, steer_into
from sqpnav.models._velocity import HEADING_GAIN, PASS_RADIUS, VelocityUnicycle
from sqpnav.models.base import ModelLimits

__all__ = ["Unicycle", "wrap_angle"]


def wrap_angle(a: ArrayLike) -> FloatArray:
    """Wrap angles [rad] to ``[-π, π)``: ``(a + π) mod 2π − π`` (floor modulo), shape of ``a``."""
    return np.asarray(np.mod(np.asarray(a, dtype=np.float64) + np.pi, 2.0 * np.pi) - np.pi)


class Unicycle(VelocityUnicycle):
    """Unicycle ``x = [px, py, θ]`` [m, m, rad], ``u = [v, ω]`` [m/s, rad/s].

    ``f(x, u) = [px + dt·v·cos θ, py + dt·v·sin θ, θ + dt·ω]`` (forward Euler,
    as in docs/theory.md: the robot moves along its current heading, then
    turns). The heading is not wrapped inside the model so that the dynamics
    stay smooth along a horizon; wrap measured headings yourself. Registry name
    ``"unicycle"``; see ``docs/models.md`` for the other discretizations.
    """

    name = "unicycle"

    def advance(
        self, px: float, py: float, th: float, v: float, w: float, dt: float
    ) -> tuple[float, float, float]:
        """One step in scalar arithmetic: move along ``θ``, then turn."""
        return px + dt * v * math.cos(th), py + dt * v * math.sin(th), th + dt * w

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
        """Controls (N, 2) of the pursuit rollout through ``targets`` (each (2,) [m]).

        :meth:`VelocityUnicycle.steer <sqpnav.models.Unicycle.steer>`'s rule; with the
        compiled kernels (and this class's own :meth:`advance`) one pass of
        :func:`~sqpnav.kernels.unicycle.steer_into`: the same arithmetic, the distance
        from the C library's ``hypot`` (equal to ``math.hypot`` within one unit in
        the last place).
        """
        if not (kernels.ENABLED and type(self).advance is Unicycle.advance and len(targets)):
            return super().steer(x0, targets, speed, previous_control, dt, horizon, limits)
        out = np.empty((horizon, 2))
        steer_into(
            plain(np.asarray(x0, dtype=np.float64)[:3]),
            plain(np.array(targets, dtype=np.float64).reshape(-1, 2)),
            float(speed),
            plain(previous_control),
            float(dt),
            plain(limits.rate),
            plain(limits.u_lower),
            plain(limits.u_upper),
            HEADING_GAIN,
            PASS_RADIUS,
            out,
        )
        return out

    def step(self, x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
        """Next states (..., 3) for states (..., 3) and controls (..., 2)."""
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        th = x[..., 2]
        v = u[..., 0]
        out = np.empty(np.broadcast_shapes(x.shape, (*u.shape[:-1], 3)))
        out[..., 0] = x[..., 0] + dt * v * np.cos(th)
        out[..., 1] = x[..., 1] + dt * v * np.sin(th)
        out[..., 2] = th + dt * u[..., 1]
        return out

    def rollout(self, x0: FloatArray, controls: FloatArray, dt: float) -> FloatArray:
        """States (..., N+1, 3) from ``x0`` (..., 3) under ``controls`` (..., N, 2).

        Exactly the Euler recursion of :meth:`step`, computed in closed form
        (headings by cumulative sum, then positions), vectorized over batches.
        """
        x0 = np.asarray(x0, dtype=np.float64)
        u = np.asarray(controls, dtype=np.float64)
        n = u.shape[-2]
        if kernels.ENABLED and x0.shape == (3,) and u.shape[-1] == 2:  # the same, compiled
            lead = u.shape[:-2]
            states = np.empty((*lead, n + 1, 3))
            rollout_into(
                plain(x0),
                plain(u.reshape(-1, n, 2)),
                float(dt),
                states.reshape(-1, n + 1, 3),
            )
            return states
        lead = np.broadcast_shapes(x0.shape[:-1], u.shape[:-2])
        out = np.empty((*lead, n + 1, 3))
        out[..., 0, :] = x0
        out[..., 1:, 2] = x0[..., 2, None] + dt * u[..., 1].cumsum(axis=-1)
        th = out[..., :-1, 2]
        v = u[..., 0]
        step = np.empty((*lead, n, 2))
        np.multiply(v, np.cos(th), out=step[..., 0])
        np.multiply(v, np.sin(th), out=step[..., 1])
        # both position components in one (sequential) cumulative sum
        out[..., 1:, :2] = x0[..., None, :2] + dt * step.cumsum(axis=-2)
        return out

    def jacobians(self, x: FloatArray, u: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
        """Exact ``A`` (..., 3, 3) and ``B`` (..., 3, 2) at ``(x, u)`` (docs/theory.md)."""
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        lead = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        c = np.cos(x[..., 2])
        s = np.sin(x[..., 2])
        v = u[..., 0]
        A = np.zeros((*lead, 3, 3))
        A[..., 0, 0] = A[..., 1, 1] = A[..., 2, 2] = 1.0
        A[..., 0, 2] = -dt * v * s
        A[..., 1, 2] = dt * v * c
        B = np.zeros((*lead, 3, 2))
        B[..., 0, 0] = dt * c
        B[..., 1, 0] = dt * s
        B[..., 2, 1] = dt
        return A, B

    def a_pattern(self) -> tuple[tuple[int, int], ...]:
        """Structurally nonzero entries of ``A``."""
        return ((0, 0), (1, 1), (2, 2), (0, 2), (1, 2))

    def b_pattern(self) -> tuple[tuple[int, int], ...]:
        """Structurally nonzero entries of ``B``."""
        return ((0, 0), (1, 0), (2, 1))
