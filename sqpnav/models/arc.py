"""The exact-arc unicycle: constant ``v`` and ``ω`` integrated over the step."""

from __future__ import annotations

import math

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.models._velocity import VelocityUnicycle

__all__ = ["ArcUnicycle", "sinc", "sinc_derivative"]

#: below this ``|φ|`` [rad] the derivative of ``sin φ / φ`` is taken from its Taylor series
_SERIES_BELOW = 1e-2


def sinc(phi: FloatArray | float) -> FloatArray:
    """``S(φ) = sin φ / φ`` (``S(0) = 1``), elementwise, no division by zero."""
    return np.asarray(np.sinc(np.asarray(phi, dtype=np.float64) / np.pi))


def sinc_derivative(phi: FloatArray | float) -> FloatArray:
    """``S'(φ) = (φ cos φ − sin φ) / φ²``; ``−φ/3 + φ³/30 − φ⁵/840`` for ``|φ| < 0.01``.

    The series' truncation error (``φ⁷/45360``) is below 1e-18 there, where the
    closed form would lose digits to cancellation.
    """
    phi = np.asarray(phi, dtype=np.float64)
    small = np.abs(phi) < _SERIES_BELOW
    safe = np.where(small, 1.0, phi)
    closed = (safe * np.cos(safe) - np.sin(safe)) / (safe * safe)
    p2 = phi * phi
    series = phi * (-1.0 / 3.0 + p2 * (1.0 / 30.0 - p2 / 840.0))
    return np.asarray(np.where(small, series, closed))


class ArcUnicycle(VelocityUnicycle):
    """Unicycle moved along the exact arc of constant ``v``, ``ω`` over ``dt``.

    ``x = [px, py, θ]`` [m, m, rad], ``u = [v, ω]`` [m/s, rad/s]. Integrating
    ``ṗ = v·(cos θ, sin θ)``, ``θ̇ = ω`` from ``t`` to ``t + dt``::

        θ' = θ + dt·ω
        p' = p + dt·v·S(φ)·(cos(θ + φ), sin(θ + φ)),   φ = ω·dt/2,  S(φ) = sin φ / φ

    (the chord of the arc: length ``dt·v·S(φ)``, direction the mean heading).
    ``S`` is evaluated without dividing by ``ω`` (``S(0) = 1``: the straight
    line), so ``ω → 0`` needs no special case; its derivative uses a series
    near 0. This is what a differential-drive robot's odometry integrates.
    Registry name ``"arc_unicycle"``.
    """

    name = "arc_unicycle"

    def advance(
        self, px: float, py: float, th: float, v: float, w: float, dt: float
    ) -> tuple[float, float, float]:
        """One step in scalar arithmetic (the chord of the arc)."""
        phi = 0.5 * dt * w
        chord = dt * v * (math.sin(phi) / phi if phi != 0.0 else 1.0)
        mid = th + phi
        return px + chord * math.cos(mid), py + chord * math.sin(mid), th + dt * w

    def step(self, x: FloatArray, u: FloatArray, dt: float) -> FloatArray:
        """Next states (..., 3) for states (..., 3) and controls (..., 2)."""
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        phi = 0.5 * dt * u[..., 1]
        chord = dt * u[..., 0] * sinc(phi)
        mid = x[..., 2] + phi
        out = np.empty(np.broadcast_shapes(x.shape, (*u.shape[:-1], 3)))
        out[..., 0] = x[..., 0] + chord * np.cos(mid)
        out[..., 1] = x[..., 1] + chord * np.sin(mid)
        out[..., 2] = x[..., 2] + dt * u[..., 1]
        return out

    def rollout(self, x0: FloatArray, controls: FloatArray, dt: float) -> FloatArray:
        """States (..., N+1, 3) from ``x0`` (..., 3) under ``controls`` (..., N, 2).

        Headings by cumulative sum, then the chords summed.
        """
        x0 = np.asarray(x0, dtype=np.float64)
        u = np.asarray(controls, dtype=np.float64)
        lead = np.broadcast_shapes(x0.shape[:-1], u.shape[:-2])
        n = u.shape[-2]
        out = np.empty((*lead, n + 1, 3))
        out[..., 0, :] = x0[..., None, :][..., 0, :]
        out[..., 1:, 2] = x0[..., 2, None] + dt * np.cumsum(u[..., 1], axis=-1)
        phi = 0.5 * dt * u[..., 1]
        chord = dt * u[..., 0] * sinc(phi)
        mid = out[..., :-1, 2] + phi
        out[..., 1:, 0] = x0[..., 0, None] + np.cumsum(chord * np.cos(mid), axis=-1)
        out[..., 1:, 1] = x0[..., 1, None] + np.cumsum(chord * np.sin(mid), axis=-1)
        return out

    def jacobians(self, x: FloatArray, u: FloatArray, dt: float) -> tuple[FloatArray, FloatArray]:
        """Exact ``A`` (..., 3, 3) and ``B`` (..., 3, 2) at ``(x, u)``.

        With ``m = θ + φ``: ``∂p'/∂θ = dt·v·S·(−sin m, cos m)``,
        ``∂p'/∂v = dt·S·(cos m, sin m)``,
        ``∂p'/∂ω = (dt²·v/2)·(S'·(cos m, sin m) + S·(−sin m, cos m))``.
        """
        x = np.asarray(x, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        lead = np.broadcast_shapes(x.shape[:-1], u.shape[:-1])
        phi = 0.5 * dt * u[..., 1]
        S = sinc(phi)
        dS = sinc_derivative(phi)
        mid = x[..., 2] + phi
        c, s = np.cos(mid), np.sin(mid)
        v = u[..., 0]
        A = np.zeros((*lead, 3, 3))
        A[..., 0, 0] = A[..., 1, 1] = A[..., 2, 2] = 1.0
        A[..., 0, 2] = -dt * v * S * s
        A[..., 1, 2] = dt * v * S * c
        B = np.zeros((*lead, 3, 2))
        B[..., 0, 0] = dt * S * c
        B[..., 1, 0] = dt * S * s
        half = 0.5 * dt * dt * v
        B[..., 0, 1] = half * (dS * c - S * s)
        B[..., 1, 1] = half * (dS * s + S * c)
        B[..., 2, 1] = dt
        return A, B

    def a_pattern(self) -> tuple[tuple[int, int], ...]:
        """Structurally nonzero entries of ``A``."""
        return ((0, 0), (1, 1), (2, 2), (0, 2), (1, 2))

    def b_pattern(self) -> tuple[tuple[int, int], ...]:
        """Structurally nonzero entries of ``B``."""
        return ((0, 0), (1, 0), (0, 1), (1, 1), (2, 1))
