"""The planner's terms evaluated together: merit function, cost breakdown, named margins.

The QP builder (:class:`~sqpnav.qp.QPBuilder`) assembles the QP from the same
list of terms, so the cost is written once: in the terms.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sqpnav.terms.base import Term, TermContext

__all__ = ["Objective"]


class Objective:
    """A fixed list of terms and the sums over them.

    Parameters
    ----------
    terms : sequence of Term
        Names must be unique.

    Raises
    ------
    ValueError
        Two terms share a name.
    """

    def __init__(self, terms: Sequence[Term]) -> None:
        self.terms = tuple(terms)
        names = [t.name for t in self.terms]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"term names must be unique, got {dup} more than once")
        self.constraints = tuple(t for t in self.terms if t.constrains)

    def cost(self, states: np.ndarray, controls: np.ndarray, ctx: TermContext) -> np.ndarray:
        """``J`` (...,): the sum of every term's cost (without constraint penalties)."""
        total: np.ndarray | None = None
        for term in self.terms:
            for part in term.cost_parts(states, controls, ctx):
                total = part if total is None else total + part
        if total is None:
            return np.zeros(np.broadcast_shapes(states.shape[:-2], controls.shape[:-2]))
        return np.asarray(total)

    def margins(self, states: np.ndarray, ctx: TermContext) -> list[np.ndarray]:
        """Every constraint term's margins (..., N, m_i) [m], in term order."""
        out = []
        for term in self.constraints:
            m = term.margins(states, ctx)
            assert m is not None
            out.append(m)
        return out

    def evaluate(
        self, states: np.ndarray, controls: np.ndarray, ctx: TermContext
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Merit ``φ`` (...,), cost ``J`` (...,) and all margins (..., N, Σm_i) side by side.

        ``φ = J + Σ_terms penalty(margins)``: the exact-penalty merit function of
        the line search (see :mod:`sqpnav.sqp`).
        """
        J = self.cost(states, controls, ctx)
        phi = J
        parts = self.margins(states, ctx)
        for term, m in zip(self.constraints, parts, strict=True):
            phi = phi + term.penalty(m)
        if len(parts) == 1:
            margins = parts[0]
        elif parts:
            margins = np.concatenate(parts, axis=-1)
        else:
            margins = np.zeros((*states.shape[:-2], states.shape[-2] - 1, 0))
        return np.asarray(phi), J, margins

    def breakdown(
        self, states: np.ndarray, controls: np.ndarray, ctx: TermContext
    ) -> dict[str, float]:
        """Cost of every term with a cost, and penalty of every constraint, of one plan.

        Keys are the term names (a constraint's penalty under its own name when it
        has no cost of its own).
        """
        out: dict[str, float] = {}
        for term in self.terms:
            parts = term.cost_parts(states, controls, ctx)
            if parts:
                total = parts[0]
                for p in parts[1:]:
                    total = total + p
                out[term.name] = float(total)
        for term, m in zip(self.constraints, self.margins(states, ctx), strict=True):
            out[term.name] = out.get(term.name, 0.0) + float(term.penalty(m))
        return out

    def named_margins(self, states: np.ndarray, ctx: TermContext) -> dict[str, np.ndarray]:
        """Margins (N, m_i) [m] of every constraint term, by name."""
        return dict(zip((t.name for t in self.constraints), self.margins(states, ctx), strict=True))
