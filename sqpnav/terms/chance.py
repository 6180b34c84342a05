"""The Gaussian chance constraint, one linearized row per stage and obstacle slot.

For stage ``k = 1..N`` and obstacle ``j`` the row is the half-space
``n_kjᵀ p_k + σ_kj ≥ n_kjᵀ μ_kj + R_j + z_kj·s_kj`` (linearized at the nominal,
see :func:`~sqpnav.risk.linearize_chance_constraints`), with its slack
``σ_kj ≥ 0`` penalized by ``λ·σ + μ·σ²``. Its exact margin is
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

from sqpnav.risk.constraints import ConstraintData, nonlinear_margins
from sqpnav.terms.base import Entries, RowBlock, Slots, Term, TermContext

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["GaussianChanceConstraint"]


class GaussianChanceConstraint(Term):
    """Chance constraints of the predicted obstacles, with their slacks.

    Parameters
    ----------
    slack_linear : float
        ``λ`` [1/m] of the exact penalty.
    slack_quadratic : float
        ``μ`` [1/m²].
    name : str
        Key in ``PlanResult.margins`` and ``PlanResult.costs``.
    """

    constrains = True

    def __init__(self, slack_linear: float, slack_quadratic: float, name: str = "people") -> None:
        self.slack_linear = float(slack_linear)
        self.slack_quadratic = float(slack_quadratic)
        self.name = name

    def sizes(self, layout: QPLayout) -> tuple[int, int]:
        """One slack and one row per stage and slot: ``(N·capacity, N·capacity)``."""
        return (layout.n_slacks, layout.n_chance)

    def hessian(self, layout: QPLayout, slots: Slots) -> Entries:
        """``2μ`` on the slack diagonal."""
        cols = np.arange(slots.variables.start, slots.variables.stop)
        return Entries(cols, cols, np.full(cols.size, 2.0 * self.slack_quadratic))

    def variable_bounds(self, layout: QPLayout, slots: Slots) -> tuple[np.ndarray, np.ndarray]:
        """``σ ≥ 0``."""
        n = slots.variables.stop - slots.variables.start
        return np.zeros(n), np.full(n, np.inf)

    def rows(self, layout: QPLayout, slots: Slots) -> RowBlock:
        """Row ``(k−1)·capacity + j``: ``x_k[0]``, ``x_k[1]`` (the normal), ``σ_kj`` (1)."""
        N, Mc = layout.horizon, layout.capacity
        kk, jj = np.meshgrid(np.arange(1, N + 1), np.arange(Mc), indexing="ij")
        row = slots.rows.start + ((kk - 1) * Mc + jj).ravel()
        slack = slots.variables.start + ((kk - 1) * Mc + jj).ravel()
        n = row.size
        values = np.zeros(3 * n)
        values[2 * n :] = 1.0
        return RowBlock(
            Entries(
                np.concatenate([row, row, row]),
                np.concatenate(
                    [layout.state_col(kk, 0).ravel(), layout.state_col(kk, 1).ravel(), slack]
                ),
                values,
            ),
            np.zeros(n),
            np.full(n, np.inf),
        )

    def gradient(self, layout: QPLayout, slots: Slots, data: object, q: np.ndarray) -> float:
        """``λ`` on every slack."""
        q[slots.variables] += self.slack_linear
        return 0.0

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

    def penalty(self, margins: np.ndarray) -> np.ndarray:
        """``Σ (λ·v + μ·v²)`` (...,) with ``v = max(0, −margin)``."""
        v = np.maximum(0.0, -margins)
        return np.asarray(
            np.sum(self.slack_linear * v + self.slack_quadratic * v**2, axis=(-1, -2))
        )
