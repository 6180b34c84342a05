"""The Gaussian chance constraint, one linearized row per stage and obstacle slot.

For stage ``k = 1..N`` and obstacle ``j`` the row is the half-space
``n_kjᵀ p_k + σ_kj ≥ n_kjᵀ μ_kj + R_j + z_kj·s_kj`` (linearized at the nominal,
see :func:`~sqpnav.risk.linearize_chance_constraints`), with its slack
``σ_kj ≥ 0`` penalized by ``γ^(k−1)·(λ·σ + μ·σ²)`` (``γ`` the stage discount,
1 by default; the rows, slacks and penalty are
:class:`~sqpnav.terms.slacked.SlackedHalfSpaces`). Its exact margin is
``‖p_k − μ_kj‖ − R_j − z_kj·sqrt(nᵀΣ_kj n)`` and the merit function penalizes
``v = max(0, −margin)`` with the same ``λ, μ``, so the QP's slack cost is the
model of the merit's penalty. Mixture predictions reach this term as Gaussian
rows (one per envelope or mode, each with its own ``δ``; see
:class:`~sqpnav.prediction.MixtureConstraints`).

The QP reserves ``capacity ≥ M`` slots; the slots of absent obstacles keep
zero normals and zero right-hand sides (always satisfied).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sqpnav._validation import in_range
from sqpnav.risk.constraints import ConstraintData, nonlinear_margins
from sqpnav.terms.base import Slots, TermContext
from sqpnav.terms.slacked import SlackedHalfSpaces

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["GaussianChanceConstraint"]


class GaussianChanceConstraint(SlackedHalfSpaces):
    """Chance constraints of the predicted obstacles, with their slacks.

    Parameters
    ----------
    slack_linear : float
        ``λ`` [1/m] of the exact penalty.
    slack_quadratic : float
        ``μ`` [1/m²].
    name : str
        Key in ``PlanResult.margins`` and ``PlanResult.costs``.
    discount : float
        ``γ`` in (0, 1]: stage ``k`` (1..N) weighs its slacks by ``γ^(k−1)``
        (``CostWeights.slack_discount``).
    """

    def __init__(
        self,
        slack_linear: float,
        slack_quadratic: float,
        name: str = "people",
        discount: float = 1.0,
    ) -> None:
        self.slack_linear = float(slack_linear)
        self.slack_quadratic = float(slack_quadratic)
        self.name = name
        self.discount = in_range("discount", discount, 0.0, 1.0, low_open=True, high_open=False)

    def rows_per_stage(self, layout: QPLayout) -> int:
        """The QP's obstacle capacity (slots beyond ``M`` stay zero: always met)."""
        return layout.capacity

    def write_rows(
        self,
        layout: QPLayout,
        slots: Slots,
        data: object,
        values: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> None:
        """Normals and offsets of ``data`` (a :class:`~sqpnav.qp.StepData`) in the first M slots."""
        normals = data.normals  # type: ignore[attr-defined]
        N, Mc, M = layout.horizon, layout.capacity, normals.shape[1]
        n = N * Mc
        values[:n].reshape(N, Mc)[:, :M] = normals[..., 0]
        values[n : 2 * n].reshape(N, Mc)[:, :M] = normals[..., 1]
        lower.reshape(N, Mc)[:, :M] = data.offsets  # type: ignore[attr-defined]

    def margins(self, states: np.ndarray, ctx: TermContext) -> np.ndarray:
        """``‖p_k − μ_kj‖ − R_j − z_kj·s_kj`` (..., N, M) [m] (see :func:`nonlinear_margins`)."""
        obstacles = ctx.obstacles
        if not isinstance(obstacles, ConstraintData):
            return np.zeros((*states.shape[:-2], states.shape[-2] - 1, 0))
        return nonlinear_margins(states[..., 1:, :2], obstacles, ctx.x0[:2])
