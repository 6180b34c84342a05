"""Rate (acceleration) limits: ``|u_k[i] − u_{k−1}[i]| ≤ Δ_i`` for ``k = 0..N−1``."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from sqpnav.terms.base import Entries, RowBlock, Slots, Term

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["RateLimit"]


class RateLimit(Term):
    """Linear limits on the control change per step, from the control applied last.

    Hard constraints the QP always meets (no slack, no merit penalty).

    Parameters
    ----------
    limits : (nu,)
        ``Δ_i`` per control step (``inf``: unlimited; e.g. ``a_max·dt`` [m/s]).
    """

    name = "rate_limit"

    def __init__(self, limits: ArrayLike) -> None:
        self.limits = np.asarray(limits, dtype=np.float64).reshape(-1)

    def sizes(self, layout: QPLayout) -> tuple[int, int]:
        """``nu·N`` rows (none when ``layout.rate_rows`` is false)."""
        return (0, layout.n_rate)

    def rows(self, layout: QPLayout, slots: Slots) -> RowBlock | None:
        """Row ``r0 + nu·k + i``: ``u_k[i]`` (+1) and ``u_{k−1}[i]`` (−1, for ``k ≥ 1``)."""
        if not layout.n_rate:
            return None
        N, nu = layout.horizon, layout.nu
        r0 = slots.rows.start
        k_all = np.arange(N)
        k1 = np.arange(1, N)
        rows = np.concatenate(
            [
                (r0 + nu * k_all[:, None] + np.arange(nu)).ravel(),
                (r0 + nu * k1[:, None] + np.arange(nu)).ravel(),
            ]
        )
        cols = np.concatenate(
            [
                layout.control_col(k_all[:, None], np.arange(nu)).ravel(),
                layout.control_col(k1[:, None] - 1, np.arange(nu)).ravel(),
            ]
        )
        values = np.concatenate([np.ones(nu * N), -np.ones(nu * (N - 1))])
        rate = np.tile(self.limits, N)
        return RowBlock(Entries(rows, cols, values), -rate, rate.copy())

    def write_rows(
        self,
        layout: QPLayout,
        slots: Slots,
        data: object,
        values: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> None:
        """Shift the first ``nu`` rows by ``u_{−1}``: ``|u_0 − u_{−1}| ≤ Δ``."""
        if not layout.n_rate:
            return
        u_prev = data.previous_control  # type: ignore[attr-defined]
        lower[: layout.nu] += u_prev
        upper[: layout.nu] += u_prev
