"""Spatiotemporal clearance: ``w·dt·Σ_k ψ(D(p_k, t_k))`` over a distance field in (x, y, t).

``D(p, t_k)`` [m] is the gap between the robot's disc at ``p`` and the nearest
obstacle at time ``t_k = k·dt``: the static map and the people's predicted
occupancy (discs of radius ``R_j`` round the means ``μ_kj``) together,

    D(p, t_k) = min( d_map(p) − r_robot,  min_j ‖p − μ_kj‖ − R_j ),

with ``d_map`` the map's signed distance field (bilinear; see
:class:`~sqpnav.maps.SignedDistanceField`) and ``R_j`` robot plus person radius.
It is the distance field over ``(x, y, t)`` of the map and the predicted people,
evaluated where the plan is at each time rather than tabulated on a 3-D grid.
``ψ(D) = max(0, d_c − D)²`` [m²] penalizes every stage that comes within the
comfort distance ``d_c`` of anything, so the cost is a discrete ``∫ψ(D(p(t), t))dt``.
Its gradient is ``ψ'(D)·∇D`` with ``∇D`` the gradient of the nearest part (the
field's gradient, or the unit vector from the person's mean); the QP gets the
first-order model at the nominal (linearized), the merit function the exact cost.
See ``docs/maps.md``, "Comfort terms".
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sqpnav.maps.sdf import SignedDistanceField
from sqpnav.terms.base import Slots, Term, TermContext
from sqpnav.terms.personal_space import stage_means

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["SpatiotemporalClearance"]

#: gap reported where there is nothing at all [m] (ψ = 0 there)
_FAR = 1e6


class SpatiotemporalClearance(Term):
    """``w·dt·Σ_k max(0, d_c − D(p_k, t_k))²``; linearized in the QP.

    Parameters
    ----------
    weight : float
        ``w`` [1/(m²·s)], ≥ 0.
    dt : float
        Step length [s].
    distance : float
        ``d_c`` [m], > 0: the comfort distance.
    robot_radius : float
        [m], subtracted from the map's distance.
    field : SignedDistanceField, optional
        The static map (``None``: people only).
    name : str
        Key in ``PlanResult.costs``.
    """

    def __init__(
        self,
        weight: float,
        dt: float,
        distance: float,
        robot_radius: float,
        field: SignedDistanceField | None = None,
        name: str = "clearance",
    ) -> None:
        self.weight = float(weight)
        self.dt = float(dt)
        self.distance = float(distance)
        self.robot_radius = float(robot_radius)
        self.field = field
        self.name = str(name)

    def gap(self, positions: np.ndarray, obstacles: object) -> tuple[np.ndarray, np.ndarray]:
        """``D`` (..., N) [m] and ``∇D`` (..., N, 2) at stage positions (..., N, 2)."""
        lead = positions.shape[:-1]
        D = np.full(lead, _FAR)
        grad = np.zeros((*lead, 2))
        if self.field is not None:
            val, g = self.field.evaluate(positions)
            D = val - self.robot_radius
            grad = g
        means = stage_means(obstacles)
        if means is not None:
            R = obstacles.safety_radii  # type: ignore[attr-defined]
            r = positions[..., :, None, :] - means  # (..., N, M, 2)
            dist = np.sqrt((r * r).sum(axis=-1))
            gaps = dist - R
            j = np.argmin(gaps, axis=-1)  # nearest person per stage
            gp = np.take_along_axis(gaps, j[..., None], axis=-1)[..., 0]
            rp = np.take_along_axis(r, j[..., None, None].repeat(2, axis=-1), axis=-2)[..., 0, :]
            dp = np.take_along_axis(dist, j[..., None], axis=-1)[..., 0]
            unit = rp / np.where(dp > 1e-12, dp, np.inf)[..., None]
            closer = gp < D
            D = np.where(closer, gp, D)
            grad = np.where(closer[..., None], unit, grad)
        return D, grad

    def value_and_gradient(
        self, positions: np.ndarray, obstacles: object
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cost (...,) and gradient (..., N, 2) at stage positions (..., N, 2)."""
        D, dD = self.gap(positions, obstacles)
        short = np.maximum(self.distance - D, 0.0)
        k = self.weight * self.dt
        cost = k * (short * short).sum(axis=-1)
        grad = (-2.0 * k * short)[..., None] * dD
        return np.asarray(cost), grad

    def gradient(self, layout: QPLayout, slots: Slots, data: object, q: np.ndarray) -> float:
        """``∇c(p̄)`` on the positions; constant ``c(p̄) − ∇c(p̄)ᵀp̄``."""
        if self.weight == 0.0:
            return 0.0
        nominal = data.nominal_states[1:, :2]  # type: ignore[attr-defined]
        c, g = self.value_and_gradient(nominal, getattr(data, "obstacles", None))
        qx = q[layout.state_slice].reshape(layout.horizon, layout.nx)
        qx[:, :2] += g
        return float(c) - float((g * nominal).sum())

    def cost(self, states: np.ndarray, controls: np.ndarray, ctx: TermContext) -> np.ndarray:
        """``w·dt·Σ_k max(0, d_c − D(p_k, t_k))²`` (...,)."""
        return self.value_and_gradient(states[..., 1:, :2], ctx.obstacles)[0]
