"""Heading: ``w · Σ_{k=1..N} (θ_k − θ_ref)²`` toward the goal direction."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sqpnav.terms.base import Entries, Slots, Term, TermContext

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["HeadingTracking"]


class HeadingTracking(Term):
    """Squared heading error of every planned state to ``θ_ref``.

    ``θ_ref`` is the direction from the current position to the goal, unwrapped
    next to the current heading (:func:`~sqpnav.sqp.heading_reference`).

    Parameters
    ----------
    weight : float
        ``w`` [1/rad²].
    index : int
        State entry of the heading (2 for ``[x, y, θ]``).
    """

    name = "heading"

    def __init__(self, weight: float, index: int = 2) -> None:
        self.weight = float(weight)
        self.index = int(index)

    def hessian(self, layout: QPLayout, slots: Slots) -> Entries:
        """``2w`` on the heading of ``x_1..x_N``."""
        cols = layout.state_col(np.arange(1, layout.horizon + 1), self.index)
        return Entries(cols, cols, np.full(layout.horizon, 2.0 * self.weight))

    def gradient(self, layout: QPLayout, slots: Slots, data: object, q: np.ndarray) -> float:
        """``−2w·θ_ref`` on the headings; constant ``N·w·θ_ref²``."""
        th = data.heading_reference  # type: ignore[attr-defined]
        qx = q[layout.state_slice].reshape(layout.horizon, layout.nx)
        qx[:, self.index] += -2.0 * self.weight * th
        return self.weight * layout.horizon * th**2

    def cost(self, states: np.ndarray, controls: np.ndarray, ctx: TermContext) -> np.ndarray:
        """``w·Σ_k (θ_k − θ_ref)²`` (...,)."""
        e = states[..., 1:, self.index] - ctx.heading_reference
        return np.asarray(self.weight * (e * e).sum(axis=-1))
