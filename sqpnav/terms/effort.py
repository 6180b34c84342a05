"""Control effort: ``Σ_{k=0..N−1} Σ_i w_i · u_k[i]²``."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from sqpnav.terms.base import Entries, Slots, Term, TermContext

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["ControlEffort"]


class ControlEffort(Term):
    """Squared controls, weighted per control component.

    Parameters
    ----------
    weights : (nu,)
        ``w_i`` per control component (for the unicycle ``[v, ω]``: [s²/m², s²/rad²]).
    """

    name = "effort"

    def __init__(self, weights: ArrayLike) -> None:
        self.weights = np.asarray(weights, dtype=np.float64).reshape(-1)

    def hessian(self, layout: QPLayout, slots: Slots) -> Entries:
        """``2w_i`` on the control diagonal."""
        N, nu = layout.horizon, layout.nu
        cols = layout.control_col(np.arange(N)[:, None], np.arange(nu)).ravel()
        return Entries(cols, cols, np.tile(2.0 * self.weights, (N, 1)).ravel())

    def cost_parts(
        self, states: np.ndarray, controls: np.ndarray, ctx: TermContext
    ) -> list[np.ndarray]:
        """``w_i·Σ_k u_k[i]²`` (...,) per control component ``i`` (all components at once)."""
        total = self.weights * (controls * controls).sum(axis=-2)  # (..., nu)
        return [total[..., i] for i in range(self.weights.size)]

    def cost(self, states: np.ndarray, controls: np.ndarray, ctx: TermContext) -> np.ndarray:
        """``Σ_k Σ_i w_i u_k[i]²`` (...,)."""
        return _total(self.cost_parts(states, controls, ctx))


def _total(parts: list[np.ndarray]) -> np.ndarray:
    out = parts[0]
    for p in parts[1:]:
        out = out + p
    return np.asarray(out)
