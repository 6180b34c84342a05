"""The model's state bounds: ``x_lower ≤ x_k ≤ x_upper`` on the bounded entries of ``x_1..x_N``.

Only the entries with a finite bound get rows (e.g. ``v`` and ``ω`` of
:class:`~sqpnav.models.AccelerationUnicycle`; none for the velocity
unicycles, which then carry no such term). A measured ``x0`` outside the
bounds (a robot driving faster than ``v_max``) would make the QP infeasible,
so where an integrator state ``x_i' = x_i + dt·u_j`` starts outside, each
stage's bound is relaxed to what the control bounds can reach
(:meth:`~sqpnav.models.ModelLimits.stage_state_bounds`), and the original
bound applies again once it can be met.

Hard rows without slack: the bounded entries are integrators, linear in the
controls, so every rollout of a QP solution (and of any line-search step
between two of them) meets them exactly; the merit function has no penalty.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sqpnav.models.base import ModelLimits
from sqpnav.terms.base import Entries, RowBlock, Slots, Term

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["StateBounds"]


class StateBounds(Term):
    """Box bounds of the model's bounded state entries at every planned stage.

    Parameters
    ----------
    limits : ModelLimits
        ``x_lower``, ``x_upper`` (nx,) (``±inf``: free) and the control bounds
        the relaxation reaches with.
    integrators : tuple of (int, int)
        The model's ``(i, j)`` pairs with ``x_i' = x_i + dt·u_j``.
    dt : float
        Step length [s].
    """

    name = "state_bounds"

    def __init__(
        self, limits: ModelLimits, integrators: tuple[tuple[int, int], ...], dt: float
    ) -> None:
        self.limits = limits
        self.integrators = tuple((int(i), int(j)) for i, j in integrators)
        self.dt = float(dt)
        finite = np.isfinite(limits.x_lower) | np.isfinite(limits.x_upper)
        #: the bounded state entries, (n_b,)
        self.indices = np.flatnonzero(finite)

    def sizes(self, layout: QPLayout) -> tuple[int, int]:
        """``n_b·N`` rows."""
        return (0, self.indices.size * layout.horizon)

    def rows(self, layout: QPLayout, slots: Slots) -> RowBlock | None:
        """Row ``r0 + n_b·(k−1) + b``: ``x_k[indices[b]]`` (1) within its bounds."""
        nb, N = self.indices.size, layout.horizon
        if nb == 0:
            return None
        k = np.arange(1, N + 1)
        rows = (slots.rows.start + nb * (k[:, None] - 1) + np.arange(nb)).ravel()
        cols = layout.state_col(k[:, None], self.indices[None, :]).ravel()
        lo = np.tile(self.limits.x_lower[self.indices], N)
        hi = np.tile(self.limits.x_upper[self.indices], N)
        return RowBlock(Entries(rows, cols, np.ones(rows.size)), lo, hi)

    def write_rows(
        self,
        layout: QPLayout,
        slots: Slots,
        data: object,
        values: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> None:
        """Relax the bounds per stage where ``x0`` starts outside them."""
        x0 = data.x0  # type: ignore[attr-defined]
        if self.indices.size == 0 or not self.limits.starts_outside(x0, self.integrators):
            return
        lo, hi = self.limits.stage_state_bounds(x0, layout.horizon, self.dt, self.integrators)
        lower[:] = lo[:, self.indices].ravel()
        upper[:] = hi[:, self.indices].ravel()
