"""Linear control constraints of the model: ``G u_k ≤ h`` at every stage ``k = 0..N−1``.

E.g. the 16-gon inscribed in the holonomic robot's speed disc
``‖[vx, vy]‖ ≤ v_max`` (:func:`~sqpnav.models.speed_polygon`): every control in
it is within the disc, so a QP solution meets the true speed limit. Hard rows
with constant coefficients (no slack, no merit penalty: they act on the
controls, which the line search combines linearly).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from sqpnav.terms.base import Entries, RowBlock, Slots, Term

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["ControlPolygon"]


class ControlPolygon(Term):
    """``G u_k ≤ h`` for every planned control.

    Parameters
    ----------
    normals : array_like, shape (r, nu)
        ``G``.
    offsets : array_like, shape (r,)
        ``h``.
    """

    name = "control_polygon"

    def __init__(self, normals: ArrayLike, offsets: ArrayLike) -> None:
        self.offsets = np.asarray(offsets, dtype=np.float64).reshape(-1)
        self.normals = np.asarray(normals, dtype=np.float64).reshape(self.offsets.size, -1)

    def sizes(self, layout: QPLayout) -> tuple[int, int]:
        """``r·N`` rows."""
        return (0, self.offsets.size * layout.horizon)

    def rows(self, layout: QPLayout, slots: Slots) -> RowBlock | None:
        """Row ``r0 + r·k + i``: ``G[i] · u_k ≤ h[i]`` (a dense ``(r, nu)`` block per stage)."""
        r, N, nu = self.offsets.size, layout.horizon, layout.nu
        if r == 0:
            return None
        kk, ii, jj = np.meshgrid(np.arange(N), np.arange(r), np.arange(nu), indexing="ij")
        rows = (slots.rows.start + r * kk + ii).ravel()
        cols = layout.control_col(kk, jj).ravel()
        values = np.broadcast_to(self.normals, (N, r, nu)).ravel().copy()
        return RowBlock(
            Entries(rows, cols, values), np.full(r * N, -np.inf), np.tile(self.offsets, N)
        )
