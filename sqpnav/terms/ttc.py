"""Time to collision: ``w·dt·Σ_{k,j} (1/τ_kj)²`` with the line-of-sight time to contact ``τ``.

For stage ``k = 1..N`` and person ``j``: ``r = p_k − μ_kj`` (robot relative to the
predicted mean), the relative velocity ``w = v_k − u_kj`` with the robot's stage
velocity ``v_k = (p_k − p_{k−1})/dt`` (``p_0`` the current position) and the
person's predicted ``u_kj = (μ_kj − μ_{k−1,j})/dt`` (``u_1j = u_2j``), the closing
speed along the line of sight ``s = max(0, −r̂ᵀw)`` [m/s] and the gap
``g = max(‖r‖ − R_j, g_min)`` [m] (``R_j`` robot plus person radius). The time to
contact at the current closing speed is ``τ = g/s``; the cost

    c = w·dt·Σ_kj (s_kj/g_kj)²

penalizes closing in fast on someone near (a small ``τ``), so the robot slows or
turns away early instead of braking late; people walking across the line of sight
or away (``s = 0``) cost nothing. It is ``C¹`` (``max(0, ·)²``), non-convex, and
enters the QP by its first-order model at the nominal (linearized). With
``K = w·dt``:

    ∂c/∂s = 2K·s/g²,   ∂c/∂g = −2K·s²/g³ (0 where ‖r‖ − R ≤ g_min),
    ∂s/∂r = −(w − (r̂ᵀw)·r̂)/‖r‖,   ∂s/∂w = −r̂,   ∂g/∂r = r̂,

and ``p_k`` enters ``r_kj`` and ``v_k`` (``∂v_k/∂p_k = I/dt``), ``p_{k−1}`` enters
``v_k`` (``−I/dt``). See ``docs/maps.md``, "Comfort terms".
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sqpnav.risk.constraints import ConstraintData
from sqpnav.terms.base import Slots, Term, TermContext

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["TimeToCollision"]


class TimeToCollision(Term):
    """``w·dt·Σ_kj (s_kj/g_kj)²``: the inverse time to contact, squared; linearized in the QP.

    Parameters
    ----------
    weight : float
        ``w`` [s], ≥ 0 (``(s/g)²`` is in 1/s², times ``dt`` [s]).
    dt : float
        Step length [s].
    min_gap : float
        ``g_min`` [m], > 0: the gap below which ``g`` stops shrinking.
    name : str
        Key in ``PlanResult.costs``.
    """

    def __init__(self, weight: float, dt: float, min_gap: float = 0.05, name: str = "ttc") -> None:
        self.weight = float(weight)
        self.dt = float(dt)
        self.min_gap = float(min_gap)
        self.name = str(name)

    def value_and_gradient(
        self, positions: np.ndarray, obstacles: ConstraintData
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cost (...,) and gradient (..., N, 2) w.r.t. ``p_1..p_N`` of positions (..., N+1, 2).

        ``positions[..., 0, :]`` is the current position ``p_0`` (fixed).
        """
        mu = obstacles.stage_major()[0]  # (N, M, 2)
        dt = self.dt
        u = np.empty_like(mu)
        u[1:] = (mu[1:] - mu[:-1]) / dt
        u[0] = u[1] if mu.shape[0] > 1 else 0.0
        R = obstacles.safety_radii  # (M,)
        p = positions[..., 1:, :]
        v = (p - positions[..., :-1, :]) / dt  # (..., N, 2)
        r = p[..., :, None, :] - mu  # (..., N, M, 2)
        w = v[..., :, None, :] - u
        dist = np.sqrt((r * r).sum(axis=-1))
        rh = r / np.where(dist > 1e-12, dist, np.inf)[..., None]
        s_raw = -(rh * w).sum(axis=-1)
        s = np.maximum(s_raw, 0.0)
        gap_raw = dist - R
        open_gap = gap_raw > self.min_gap
        g = np.where(open_gap, gap_raw, self.min_gap)
        k = self.weight * dt
        cost = k * ((s / g) ** 2).sum(axis=(-1, -2))
        dc_ds = 2.0 * k * s / g**2
        dc_dg = np.where(open_gap, -2.0 * k * s**2 / g**3, 0.0)
        ds_dr = -(w + s_raw[..., None] * rh) / np.where(dist > 1e-12, dist, np.inf)[..., None]
        g_r = dc_ds[..., None] * ds_dr + dc_dg[..., None] * rh  # (..., N, M, 2)
        g_w = -dc_ds[..., None] * rh
        gw = g_w.sum(axis=-2) / dt  # (..., N, 2)
        grad = g_r.sum(axis=-2) + gw
        grad[..., :-1, :] -= gw[..., 1:, :]  # p_k enters v_{k+1} with a minus sign
        return np.asarray(cost), grad

    def gradient(self, layout: QPLayout, slots: Slots, data: object, q: np.ndarray) -> float:
        """``∇c(p̄)`` on the positions; constant ``c(p̄) − ∇c(p̄)ᵀp̄``."""
        obstacles = getattr(data, "obstacles", None)
        if not isinstance(obstacles, ConstraintData) or obstacles.num_obstacles == 0:
            return 0.0
        if self.weight == 0.0:
            return 0.0
        nominal = data.nominal_states[:, :2]  # type: ignore[attr-defined]
        c, g = self.value_and_gradient(nominal, obstacles)
        qx = q[layout.state_slice].reshape(layout.horizon, layout.nx)
        qx[:, :2] += g
        return float(c) - float((g * nominal[1:]).sum())

    def cost(self, states: np.ndarray, controls: np.ndarray, ctx: TermContext) -> np.ndarray:
        """``w·dt·Σ_kj (s_kj/g_kj)²`` (...,)."""
        obstacles = ctx.obstacles
        if not isinstance(obstacles, ConstraintData) or obstacles.num_obstacles == 0:
            return np.zeros(states.shape[:-2])
        return self.value_and_gradient(states[..., :, :2], obstacles)[0]
