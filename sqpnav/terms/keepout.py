"""A static keep-out disc: ``‖p_k − c‖ ≥ r`` at every stage, with its own slack.

The row of stage ``k`` is the tangent half-space at the nominal,
``n_kᵀ p_k + σ_k ≥ n_kᵀ c + r`` with ``n_k = (p̄_k − c)/‖p̄_k − c‖``: every
position in it lies outside the disc (the disc is convex), so a QP solution
with zero slack keeps out even before SQP converges. Where the nominal is at
the centre, ``n_k`` points from the centre toward the current position (or
along ``+x``). The exact margin is ``‖p_k − c‖ − r`` [m]; the slack and the
merit penalize its violation by ``λ·v + μ·v²`` as the chance constraint does.

This file is the whole term: pass it to the planner as
``Planner(config, terms=[KeepOutDisc(center, radius)])``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from sqpnav._validation import as_array, positive
from sqpnav.terms.base import Entries, RowBlock, Slots, Term, TermContext

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["KeepOutDisc"]


class KeepOutDisc(Term):
    """Keep the robot's centre at least ``radius`` from ``center``.

    Parameters
    ----------
    center : (2,)
        Disc centre [m].
    radius : float
        Smallest allowed distance [m] of the robot's centre: the disc's radius
        plus the robot's.
    slack_linear, slack_quadratic : float
        ``λ`` [1/m] and ``μ`` [1/m²] of the violation penalty.
    name : str
        Key in ``PlanResult.margins`` and ``PlanResult.costs``.
    """

    constrains = True
    margin_columns = 1

    def __init__(
        self,
        center: ArrayLike,
        radius: float,
        slack_linear: float = 1e3,
        slack_quadratic: float = 10.0,
        name: str = "keepout",
    ) -> None:
        self.center = as_array("center", center, (2,))
        self.radius = positive("radius", radius)
        self.slack_linear = positive("slack_linear", slack_linear)
        self.slack_quadratic = positive("slack_quadratic", slack_quadratic)
        self.name = str(name)

    def sizes(self, layout: QPLayout) -> tuple[int, int]:
        """One slack and one row per stage."""
        return (layout.horizon, layout.horizon)

    def hessian(self, layout: QPLayout, slots: Slots) -> Entries:
        """``2μ`` on the slacks."""
        cols = np.arange(slots.variables.start, slots.variables.stop)
        return Entries(cols, cols, np.full(cols.size, 2.0 * self.slack_quadratic))

    def variable_bounds(self, layout: QPLayout, slots: Slots) -> tuple[np.ndarray, np.ndarray]:
        """``σ_k ≥ 0``."""
        return np.zeros(layout.horizon), np.full(layout.horizon, np.inf)

    def rows(self, layout: QPLayout, slots: Slots) -> RowBlock:
        """Row ``k``: ``x_k[0]``, ``x_k[1]`` (the normal, written each iteration), ``σ_k``."""
        N = layout.horizon
        k = np.arange(1, N + 1)
        row = slots.rows.start + k - 1
        slack = slots.variables.start + k - 1
        values = np.concatenate([np.zeros(2 * N), np.ones(N)])
        return RowBlock(
            Entries(
                np.concatenate([row, row, row]),
                np.concatenate([layout.state_col(k, 0), layout.state_col(k, 1), slack]),
                values,
            ),
            np.zeros(N),
            np.full(N, np.inf),
        )

    def gradient(self, layout: QPLayout, slots: Slots, data: object, q: np.ndarray) -> float:
        """``λ`` on the slacks."""
        q[slots.variables] += self.slack_linear
        return 0.0

    def normals(self, positions: np.ndarray, x0_pos: np.ndarray) -> np.ndarray:
        """Unit directions (N, 2) from the centre toward ``positions`` (N, 2)."""
        d = positions - self.center
        norm = np.linalg.norm(d, axis=-1, keepdims=True)
        fallback = x0_pos - self.center
        fn = float(np.linalg.norm(fallback))
        fallback = fallback / fn if fn > 1e-9 else np.array([1.0, 0.0])
        return np.where(norm > 1e-9, d / np.maximum(norm, 1e-300), fallback)

    def write_rows(
        self,
        layout: QPLayout,
        slots: Slots,
        data: object,
        values: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> None:
        """Tangent half-spaces at the nominal positions of ``data``."""
        N = layout.horizon
        nominal = data.nominal_states[1:, :2]  # type: ignore[attr-defined]
        n = self.normals(nominal, data.x0[:2])  # type: ignore[attr-defined]
        values[:N] = n[:, 0]
        values[N : 2 * N] = n[:, 1]
        lower[:] = n @ self.center + self.radius

    def margins(self, states: np.ndarray, ctx: TermContext) -> np.ndarray:
        """``‖p_k − c‖ − r`` (..., N, 1) [m]."""
        d = states[..., 1:, :2] - self.center
        return np.asarray(np.sqrt((d * d).sum(axis=-1)) - self.radius)[..., None]

    def penalty(self, margins: np.ndarray) -> np.ndarray:
        """``Σ (λ·v + μ·v²)`` (...,) with ``v = max(0, −margin)``."""
        v = np.maximum(0.0, -margins)
        return np.asarray(
            np.sum(self.slack_linear * v + self.slack_quadratic * v**2, axis=(-1, -2))
        )
