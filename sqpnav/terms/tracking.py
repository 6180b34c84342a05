"""Reference tracking: ``w · Σ_{k=1..N} ‖p_k − r_k‖²``."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sqpnav.terms.base import Entries, Slots, Term, TermContext

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["ReferenceTracking"]


class ReferenceTracking(Term):
    """Squared distance of the planned positions ``p_k`` (``x_k[:2]``) to the reference.

    Parameters
    ----------
    weight : float
        ``w`` [1/m²].
    """

    name = "tracking"

    def __init__(self, weight: float) -> None:
        self.weight = float(weight)

    def hessian(self, layout: QPLayout, slots: Slots) -> Entries:
        """``2w`` on the position diagonal of ``x_1..x_N``."""
        k = np.arange(1, layout.horizon + 1)
        cols = layout.state_col(k[:, None], np.arange(2)).ravel()
        return Entries(cols, cols, np.full(cols.size, 2.0 * self.weight))

    def gradient(self, layout: QPLayout, slots: Slots, data: object, q: np.ndarray) -> float:
        """``−2w·r_k`` on the positions; constant ``w·Σ‖r_k‖²``."""
        ref = data.reference  # type: ignore[attr-defined]
        qx = q[layout.state_slice].reshape(layout.horizon, layout.nx)
        qx[:, :2] += (-2.0 * self.weight) * ref
        return self.weight * float((ref * ref).sum())

    def cost(self, states: np.ndarray, controls: np.ndarray, ctx: TermContext) -> np.ndarray:
        """``w·Σ_k ‖p_k − r_k‖²`` (...,)."""
        e = states[..., 1:, :2] - ctx.reference
        return np.asarray(self.weight * (e * e).sum(axis=(-1, -2)))
