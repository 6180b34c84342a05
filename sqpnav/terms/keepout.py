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
from sqpnav.terms.base import Slots, TermContext
from sqpnav.terms.slacked import SlackedHalfSpaces

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["KeepOutDisc"]


class KeepOutDisc(SlackedHalfSpaces):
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
