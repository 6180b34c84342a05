"""Control rate: ``Σ_k Σ_i w_i · (u_k[i] − u_{k−1}[i])²``, ``u_{−1}`` the control applied last."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from sqpnav.terms.base import Entries, Slots, Term, TermContext

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["ControlRate"]


class ControlRate(Term):
    """Squared control changes, including the first one from the control applied last.

    Parameters
    ----------
    weights : (nu,)
        ``w_i`` per control component (for the unicycle ``[v, ω]``: [s²/m², s²/rad²]
        per step).
    """

    name = "rate"

    def __init__(self, weights: ArrayLike) -> None:
        self.weights = np.asarray(weights, dtype=np.float64).reshape(-1)

    def hessian(self, layout: QPLayout, slots: Slots) -> Entries:
        """``2w`` (``4w`` for every control but the last) on the diagonal, ``−2w`` beside it."""
        N, nu = layout.horizon, layout.nu
        w = self.weights
        diag = 2.0 * w[None, :] * np.where(np.arange(N)[:, None] < N - 1, 2.0, 1.0)
        u_cols = layout.control_col(np.arange(N)[:, None], np.arange(nu)).ravel()
        k1 = np.arange(1, N)
        off_r = layout.control_col(k1[:, None], np.arange(nu)).ravel()
        off_c = layout.control_col(k1[:, None] - 1, np.arange(nu)).ravel()
        off_v = np.tile(-2.0 * w, N - 1)
        return Entries(
            np.concatenate([u_cols, off_r, off_c]),
            np.concatenate([u_cols, off_c, off_r]),
            np.concatenate([diag.ravel(), off_v, off_v]),
        )

    def gradient(self, layout: QPLayout, slots: Slots, data: object, q: np.ndarray) -> float:
        """``−2w·u_{−1}`` on ``u_0``; constant ``Σ_i w_i u_{−1}[i]²``."""
        u_prev = data.previous_control  # type: ignore[attr-defined]
        cs = layout.control_slice.start
        q[cs : cs + layout.nu] += -2.0 * self.weights * u_prev
        return float(self.weights @ (u_prev * u_prev))

    def cost_parts(
        self, states: np.ndarray, controls: np.ndarray, ctx: TermContext
    ) -> list[np.ndarray]:
        """``w_i·(Σ_k (u_k[i] − u_{k−1}[i])²)`` (...,) per control component ``i``.

        All components at once (this runs in every merit evaluation).
        """
        d = controls[..., 1:, :] - controls[..., :-1, :]
        d0 = controls[..., 0, :] - ctx.previous_control
        total = self.weights * ((d * d).sum(axis=-2) + d0 * d0)  # (..., nu)
        return [total[..., i] for i in range(self.weights.size)]

    def cost(self, states: np.ndarray, controls: np.ndarray, ctx: TermContext) -> np.ndarray:
        """``Σ_k Σ_i w_i (u_k[i] − u_{k−1}[i])²`` (...,)."""
        parts = self.cost_parts(states, controls, ctx)
        out = parts[0]
        for p in parts[1:]:
            out = out + p
        return np.asarray(out)
