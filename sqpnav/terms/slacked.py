"""Slacked position half-spaces: the shared part of every soft collision constraint.

A term of this kind owns ``m`` rows per stage ``k = 1..N`` of the form
``n_kiᵀ p_k + σ_ki ≥ b_ki`` on the robot position ``p_k = x_k[0:2]``, each
with its own slack ``σ_ki ≥ 0``. The slack enters the QP cost as
``γ^(k−1)·(λ·σ + μ·σ²)`` (``γ`` = :attr:`SlackedHalfSpaces.discount`, 1 unless
a subclass sets it) and the merit function penalizes the exact violation
``v = max(0, −margin)`` by the same ``γ^(k−1)·(λ·v + μ·v²)`` (an exact penalty for
``λ`` above the constraint's multiplier, see docs/theory.md, "Slack and exact
penalty"), so the QP's slack cost is the model of the merit's penalty.

:class:`SlackedHalfSpaces` declares the rows, the slacks, their bounds, the
Hessian and gradient of the slack cost and the merit penalty once; a subclass
chooses ``m`` (:meth:`SlackedHalfSpaces.rows_per_stage`), writes the normals
and offsets (:meth:`~sqpnav.terms.base.Term.write_rows`) and evaluates its
exact margins. :class:`~sqpnav.terms.chance.GaussianChanceConstraint` and
:class:`~sqpnav.terms.keepout.KeepOutDisc` are the two in sqpnav.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sqpnav.terms.base import Entries, RowBlock, Slots, Term

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout

__all__ = ["SlackedHalfSpaces"]


class SlackedHalfSpaces(Term):
    """Base of a soft constraint made of slacked half-spaces on the stage positions.

    Row ``(k−1)·m + i`` (``k = 1..N``, ``i = 0..m−1``) has the entries
    ``x_k[0]`` and ``x_k[1]`` (the normal ``n_ki``, written each iteration),
    ``σ_ki`` (1), and the bounds ``[b_ki, +inf)``; its slack is the term's own
    variable of the same index.

    Attributes
    ----------
    slack_linear : float
        ``λ`` [1/m] of the violation penalty.
    slack_quadratic : float
        ``μ`` [1/m²].
    discount : float
        ``γ`` in (0, 1]: stage ``k``'s slack weights are ``γ^(k−1)·λ`` and
        ``γ^(k−1)·μ`` (1: every stage alike).
    """

    constrains = True
    slack_linear: float
    slack_quadratic: float
    discount: float = 1.0

    def _slack_weights(self, layout: QPLayout, slots: Slots) -> np.ndarray:
        """``γ^(k−1)`` per slack variable (stage-major: each stage's slacks side by side)."""
        n = slots.variables.stop - slots.variables.start
        return np.repeat(self.stage_weights(layout.horizon), n // layout.horizon)

    def stage_weights(self, horizon: int) -> np.ndarray:
        """``γ^(k−1)`` for ``k = 1..N`` (N,)."""
        if self.discount == 1.0:
            return np.ones(horizon)
        return self.discount ** np.arange(horizon, dtype=np.float64)

    def rows_per_stage(self, layout: QPLayout) -> int:
        """Rows ``m`` per stage (default 1)."""
        return 1

    def sizes(self, layout: QPLayout) -> tuple[int, int]:
        """One slack and one row per stage and row slot: ``(N·m, N·m)``."""
        n = layout.horizon * self.rows_per_stage(layout)
        return (n, n)

    def hessian(self, layout: QPLayout, slots: Slots) -> Entries:
        """``2μ·γ^(k−1)`` on the slack diagonal."""
        cols = np.arange(slots.variables.start, slots.variables.stop)
        return Entries(cols, cols, 2.0 * self.slack_quadratic * self._slack_weights(layout, slots))

    def variable_bounds(self, layout: QPLayout, slots: Slots) -> tuple[np.ndarray, np.ndarray]:
        """``σ ≥ 0``."""
        n = slots.variables.stop - slots.variables.start
        return np.zeros(n), np.full(n, np.inf)

    def rows(self, layout: QPLayout, slots: Slots) -> RowBlock:
        """The ``N·m`` rows; entry values ``[n_x (N·m), n_y (N·m), 1 (N·m)]``."""
        N, m = layout.horizon, self.rows_per_stage(layout)
        kk, ii = np.meshgrid(np.arange(1, N + 1), np.arange(m), indexing="ij")
        flat = ((kk - 1) * m + ii).ravel()
        row = slots.rows.start + flat
        slack = slots.variables.start + flat
        n = row.size
        values = np.zeros(3 * n)
        values[2 * n :] = 1.0
        return RowBlock(
            Entries(
                np.concatenate([row, row, row]),
                np.concatenate(
                    [layout.state_col(kk, 0).ravel(), layout.state_col(kk, 1).ravel(), slack]
                ),
                values,
            ),
            np.zeros(n),
            np.full(n, np.inf),
        )

    def gradient(self, layout: QPLayout, slots: Slots, data: object, q: np.ndarray) -> float:
        """``λ·γ^(k−1)`` on every slack of stage ``k``."""
        if self.discount == 1.0:
            q[slots.variables] += self.slack_linear
        else:
            q[slots.variables] += self.slack_linear * self._slack_weights(layout, slots)
        return 0.0

    def penalty(self, margins: np.ndarray) -> np.ndarray:
        """``Σ γ^(k−1)·(λ·v + μ·v²)`` (...,), ``v = max(0, −margin)``, margins (..., N, m)."""
        v = np.maximum(0.0, -margins)
        per = self.slack_linear * v + self.slack_quadratic * v**2
        if self.discount != 1.0:
            per = per * self.stage_weights(margins.shape[-2])[:, None]
        return np.asarray(np.sum(per, axis=(-1, -2)))
