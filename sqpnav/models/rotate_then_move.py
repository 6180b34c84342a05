"""CrowdNav's unicycle discretization: turn first, then move along the new heading."""

from __future__ import annotations

import math

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.models._velocity import VelocityUnicycle

__all__ = ["RotateThenMoveUnicycle"]


class RotateThenMoveUnicycle(VelocityUnicycle):
    """Unicycle that rotates, then moves: CrowdNav's ``ActionRot`` robot.

    ``x = [px, py, θ]`` [m, m, rad], ``u = [v, ω]`` [m/s, rad/s]::

        θ' = θ + dt·ω
        px' = px + dt·v·cos θ',   py' = py + dt·v·sin θ'

    CrowdNav's unicycle action ``(v, r)`` turns by the angle ``r`` and then
    moves ``v·dt`` along the new heading (``Agent.compute_position``), and its
    collision check uses the velocity ``v·(cos θ', sin θ')``; here ``r = ω·dt``.
    Registry name ``"crowdnav_unicycle"`` (the crowd benchmark's default robot).
    """

    name = "crowdnav_unicycle"

    def advance(
        self, px: float, py: float, th: float, v: float, w: float, dt: float
    ) -> tuple[float, float, float]:
        """One step in scalar arithmetic: turn, then move along the new heading."""
        th2 = th + dt * w
        return px + dt * v * math.cos(th2), py + dt * v * math.sin(th2), th2

    def step(self, x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
        """Next states (..., 3) for states (..., 3) and controls (..., 2)."""
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        th2 = x[..., 2] + dt * u[..., 1]
        v = u[..., 0]
        out = np.empty(np.broadcast_shapes(x.shape, (*u.shape[:-1], 3)))
        out[..., 0] = x[..., 0] + dt * v * np.cos(th2)
        out[..., 1] = x[..., 1] + dt * v * np.sin(th2)
        out[..., 2] = th2
        return out

    def rollout(self, x0: FloatArray, controls: FloatArray, dt: float) -> FloatArray:
        """States (..., N+1, 3) from ``x0`` (..., 3) under ``controls`` (..., N, 2).

        The recursion of :meth:`step` in closed form: headings by cumulative
        sum, then positions along the headings after each turn.
        """
        x0 = np.asarray(x0, dtype=np.float64)
        u = np.asarray(controls, dtype=np.float64)
        lead = np.broadcast_shapes(x0.shape[:-1], u.shape[:-2])
        n = u.shape[-2]
        out = np.empty((*lead, n + 1, 3))
        out[..., 0, :] = x0[..., None, :][..., 0, :]
        out[..., 1:, 2] = x0[..., 2, None] + dt * np.cumsum(u[..., 1], axis=-1)
        th = out[..., 1:, 2]
        v = u[..., 0]
        out[..., 1:, 0] = x0[..., 0, None] + dt * np.cumsum(v * np.cos(th), axis=-1)
        out[..., 1:, 1] = x0[..., 1, None] + dt * np.cumsum(v * np.sin(th), axis=-1)
        return out

    def jacobians(self, x: FloatArray, u: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
        """Exact ``A`` (..., 3, 3) and ``B`` (..., 3, 2) at ``(x, u)``.

        With ``θ' = θ + dt·ω``: ``∂p'/∂θ = dt·v·(−sin θ', cos θ')``,
        ``∂p'/∂v = dt·(cos θ', sin θ')``, ``∂p'/∂ω = dt²·v·(−sin θ', cos θ')``.
        """
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        lead = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        th2 = x[..., 2] + dt * u[..., 1]
        c = np.cos(th2)
        s = np.sin(th2)
        v = u[..., 0]
        A = np.zeros((*lead, 3, 3))
        A[..., 0, 0] = A[..., 1, 1] = A[..., 2, 2] = 1.0
        A[..., 0, 2] = -dt * v * s
        A[..., 1, 2] = dt * v * c
        B = np.zeros((*lead, 3, 2))
        B[..., 0, 0] = dt * c
        B[..., 1, 0] = dt * s
        B[..., 0, 1] = -dt * dt * v * s
        B[..., 1, 1] = dt * dt * v * c
        B[..., 2, 1] = dt
        return A, B

    def a_pattern(self) -> tuple[tuple[int, int], ...]:
        """Structurally nonzero entries of ``A``."""
        return ((0, 0), (1, 1), (2, 2), (0, 2), (1, 2))

    def b_pattern(self) -> tuple[tuple[int, int], ...]:
        """Structurally nonzero entries of ``B``."""
        return ((0, 0), (1, 0), (0, 1), (1, 1), (2, 1))
