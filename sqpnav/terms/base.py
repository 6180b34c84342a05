"""The interface every cost and constraint term of the planner's QP implements.

A :class:`Term` contributes to one SQP iteration's QP (see
:class:`~sqpnav.qp.QuadraticProgram`) and to the merit function of the line
search, from the same definition:

* **declared once** (:meth:`Term.sizes`, :meth:`Term.hessian`,
  :meth:`Term.rows`, :meth:`Term.variable_bounds`): its own variables (e.g.
  slacks) and inequality rows, their sparsity pattern and the constant values;
  the persistent solver sessions then keep one fixed pattern;
* **written each iteration** at the nominal (:meth:`Term.gradient`,
  :meth:`Term.write_rows`): the linear cost coefficients and constant, the row
  coefficients and bounds, vectorized (no Python loop over stages);
* **evaluated exactly** (:meth:`Term.cost`, :meth:`Term.margins`,
  :meth:`Term.penalty`): the nonlinear cost and constraint margins of any
  batch of rolled-out trajectories, for the merit function and the result's
  per-term breakdown.

A quadratic cost term's QP model is exact (its Hessian and gradient are those
of :meth:`Term.cost`); a nonlinear one uses a Gauss–Newton model at the
nominal. ``tests/test_terms.py`` checks every term's gradient and Hessian
against finite differences of its :meth:`Term.cost`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the layout is only read (no import: sqpnav.qp assembles the terms)
    from sqpnav.qp.layout import QPLayout


__all__ = ["EMPTY_ENTRIES", "Entries", "RowBlock", "Slots", "Term", "TermContext"]


@dataclass(frozen=True)
class TermContext:
    """What a term's exact value depends on besides the trajectory.

    Attributes
    ----------
    x0 : (nx,)
        Current robot state.
    reference : (N, 2)
        Position reference for stages ``1..N`` [m].
    goal : (2,)
        Goal position [m].
    previous_control : (nu,)
        ``u_{−1}``, the control applied last.
    heading_reference : float
        ``θ_ref`` [rad] of the heading term.
    obstacles : ConstraintData or None
        The chance constraints' obstacles (``None``: none).
    """

    x0: np.ndarray
    reference: np.ndarray
    goal: np.ndarray
    previous_control: np.ndarray
    heading_reference: float = 0.0
    obstacles: object | None = None


@dataclass(frozen=True)
class Slots:
    """Where a term's own variables and rows sit in the QP.

    Attributes
    ----------
    variables : slice
        The term's columns of ``z`` (empty when it has none).
    rows : slice
        The term's rows of ``C`` (empty when it has none).
    """

    variables: slice
    rows: slice


@dataclass(frozen=True)
class Entries:
    """Sparse triplets ``(rows, cols, values)``, each (nnz,)."""

    rows: np.ndarray
    cols: np.ndarray
    values: np.ndarray

    @property
    def nnz(self) -> int:
        """Number of entries."""
        return int(self.rows.size)


def _empty() -> Entries:
    z = np.zeros(0, dtype=np.int64)
    return Entries(z, z, np.zeros(0))


#: no entries
EMPTY_ENTRIES = _empty()


@dataclass(frozen=True)
class RowBlock:
    """A term's inequality rows ``lower ≤ C_rows z ≤ upper``, as declared.

    Attributes
    ----------
    entries : Entries
        Coefficients with global row and column indices; values are the
        constant ones (entries rewritten each iteration may hold anything).
    lower, upper : (n_rows,)
        Initial bounds (``±inf`` where one-sided).
    """

    entries: Entries
    lower: np.ndarray
    upper: np.ndarray


class Term:
    """Base class of a cost or constraint term (every method has a neutral default).

    Attributes
    ----------
    name : str
        Key of the term in ``PlanResult.costs`` (and, for a constraint,
        ``PlanResult.margins``).
    constrains : bool
        Whether the term is a constraint with margins (see :meth:`margins`).
    """

    name: str = "term"
    #: whether :meth:`margins` returns margins the merit function penalizes
    constrains: bool = False
    #: columns of :meth:`margins` (``None``: one per obstacle, the chance constraint's)
    margin_columns: int | None = None

    # --------------------------------------------------------------- declared
    def sizes(self, layout: QPLayout) -> tuple[int, int]:
        """``(own variables, own rows)`` of the term in a QP of ``layout``."""
        return (0, 0)

    def hessian(self, layout: QPLayout, slots: Slots) -> Entries:
        """Entries of ``P`` (full, symmetric; constant for a fixed configuration)."""
        return EMPTY_ENTRIES

    def rows(self, layout: QPLayout, slots: Slots) -> RowBlock | None:
        """The term's inequality rows (``None``: none)."""
        return None

    def variable_bounds(self, layout: QPLayout, slots: Slots) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the term's own variables, each (n_own,)."""
        n = slots.variables.stop - slots.variables.start
        return np.full(n, -np.inf), np.full(n, np.inf)

    # -------------------------------------------------------- each iteration
    def gradient(self, layout: QPLayout, slots: Slots, data: object, q: np.ndarray) -> float:
        """Add the linear coefficients at ``data`` (a :class:`~sqpnav.qp.StepData`) to ``q``.

        Returns the constant of the term's quadratic model (so that the QP
        objective equals the term's cost where the model is exact).
        """
        return 0.0

    def write_rows(
        self,
        layout: QPLayout,
        slots: Slots,
        data: object,
        values: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
    ) -> None:
        """Write this iteration's row coefficients and bounds, in place.

        ``values`` is the term's segment of the row entries (in the order of
        :meth:`rows`), ``lower`` and ``upper`` its rows' bounds, all holding the
        declared values on entry.
        """

    # ------------------------------------------------------------------ exact
    def cost(self, states: np.ndarray, controls: np.ndarray, ctx: TermContext) -> np.ndarray | None:
        """Exact cost (...,) of states (..., N+1, nx) and controls (..., N, nu) (``None``: none)."""
        return None

    def cost_parts(
        self, states: np.ndarray, controls: np.ndarray, ctx: TermContext
    ) -> list[np.ndarray]:
        """The cost as a list of parts (...,) whose sum, in order, is :meth:`cost`.

        The merit function sums every term's parts in one running sum, so that
        its rounding does not depend on how the terms are grouped.
        """
        c = self.cost(states, controls, ctx)
        return [] if c is None else [c]

    def margins(self, states: np.ndarray, ctx: TermContext) -> np.ndarray | None:
        """Constraint margins (..., N, m) [m] of states (..., N+1, nx), ≥ 0 when met.

        ``None``: the term is not a constraint the merit function penalizes.
        """
        return None

    def penalty(self, margins: np.ndarray) -> np.ndarray:
        """Merit penalty (...,) of the violations of ``margins`` (..., N, m)."""
        return np.zeros(margins.shape[:-2])
