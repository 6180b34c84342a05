"""Terminal cost: ``w · ‖p_N − g‖²``."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sqpnav.terms.base import Entries, Slots, Term, TermContext

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["TerminalCost"]


class TerminalCost(Term):
    """Squared distance of the last planned position ``p_N`` to the goal ``g``.

    Parameters
    ----------
    weight : float
        ``w`` [1/m²].
    """

    name = "terminal"

    def __init__(self, weight: float) -> None:
        self.weight = float(weight)

    def hessian(self, layout: QPLayout, slots: Slots) -> Entries:
        """``2w`` on the position diagonal of ``x_N``."""
        cols = layout.state_col(layout.horizon, np.arange(2)).ravel()
        return Entries(cols, cols, np.full(2, 2.0 * self.weight))

    def gradient(self, layout: QPLayout, slots: Slots, data: object, q: np.ndarray) -> float:
        """``−2w·g`` on ``p_N``; constant ``w·‖g‖²``."""
        g = data.goal  # type: ignore[attr-defined]
        qx = q[layout.state_slice].reshape(layout.horizon, layout.nx)
        qx[-1, :2] -= (2.0 * self.weight) * g
        return self.weight * float(g @ g)

    def cost(self, states: np.ndarray, controls: np.ndarray, ctx: TermContext) -> np.ndarray:
        """``w·‖p_N − g‖²`` (...,)."""
        e = states[..., -1, :2] - ctx.goal
        return np.asarray(self.weight * (e * e).sum(axis=-1))
