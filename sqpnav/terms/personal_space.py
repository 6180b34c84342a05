"""Personal space: ``w · Σ_{k=1..N} Σ_j exp(−‖p_k − μ_kj‖/σ)`` on the people's predicted means.

A comfort cost, not a constraint: it keeps the robot farther from people than
the chance constraints require, more so the closer they are. The exponential
bump is not convex, so the QP gets its first-order model at the nominal
(linearized): ``c(p̄) + ∇c(p̄)ᵀ(p − p̄)``, with

    ∇_{p_k} c = −(w/σ) · Σ_j exp(−d_kj/σ) · (p̄_k − μ_kj)/d_kj,   d_kj = ‖p̄_k − μ_kj‖

(zero where ``d_kj = 0``). The other position costs supply the curvature; the
line search on the exact merit function (which holds this exact cost) takes
care of the model's error. See ``docs/maps.md``, "Comfort terms".
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sqpnav.risk.constraints import ConstraintData
from sqpnav.terms.base import Slots, Term, TermContext

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["PersonalSpace", "stage_means"]


def stage_means(obstacles: object) -> np.ndarray | None:
    """The predicted means (N, M, 2) [m] of a :class:`ConstraintData` (``None``: no people)."""
    if not isinstance(obstacles, ConstraintData) or obstacles.num_obstacles == 0:
        return None
    return obstacles.stage_major()[0]


class PersonalSpace(Term):
    """``w·Σ_kj exp(−‖p_k − μ_kj‖/σ)``, linearized at the nominal in the QP.

    Parameters
    ----------
    weight : float
        ``w`` (dimensionless cost per stage and person), ≥ 0.
    sigma : float
        ``σ`` [m], > 0: the decay length of the personal space.
    name : str
        Key in ``PlanResult.costs``.
    """

    def __init__(self, weight: float, sigma: float, name: str = "personal_space") -> None:
        self.weight = float(weight)
        self.sigma = float(sigma)
        self.name = str(name)

    def value_and_gradient(
        self, positions: np.ndarray, means: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Cost (...,) and its gradient (..., N, 2) at positions (..., N, 2), means (N, M, 2)."""
        r = positions[..., :, None, :] - means  # (..., N, M, 2)
        d = np.sqrt((r * r).sum(axis=-1))
        e = np.exp(-d / self.sigma)
        cost = self.weight * e.sum(axis=(-1, -2))
        scale = np.where(d > 1e-12, e / np.maximum(d, 1e-300), 0.0) * (-self.weight / self.sigma)
        grad = (scale[..., None] * r).sum(axis=-2)
        return np.asarray(cost), grad

    def gradient(self, layout: QPLayout, slots: Slots, data: object, q: np.ndarray) -> float:
        """``∇c(p̄)`` on the positions; constant ``c(p̄) − ∇c(p̄)ᵀp̄``."""
        means = stage_means(getattr(data, "obstacles", None))
        if means is None or self.weight == 0.0:
            return 0.0
        nominal = data.nominal_states[1:, :2]  # type: ignore[attr-defined]
        c, g = self.value_and_gradient(nominal, means)
        qx = q[layout.state_slice].reshape(layout.horizon, layout.nx)
        qx[:, :2] += g
        return float(c) - float((g * nominal).sum())

    def cost(self, states: np.ndarray, controls: np.ndarray, ctx: TermContext) -> np.ndarray:
        """``w·Σ_kj exp(−‖p_k − μ_kj‖/σ)`` (...,)."""
        means = stage_means(ctx.obstacles)
        if means is None:
            return np.zeros(states.shape[:-2])
        return self.value_and_gradient(states[..., 1:, :2], means)[0]
