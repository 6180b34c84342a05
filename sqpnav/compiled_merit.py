"""Which objectives and models get the compiled merit function (:mod:`sqpnav.kernels.merit`).

:func:`~sqpnav.sqp.merit` rolls the controls out, sums the terms' costs and adds the
constraints' penalty on their exact margins: some forty numpy calls per evaluation.
:class:`FusedMerit` hands the same computation to the compiled
:func:`~sqpnav.kernels.merit.merit_into` when the objective is exactly the default
terms (:func:`~sqpnav.terms.default_terms`: tracking, terminal, effort, rate, heading,
the people's chance constraint, the rate limit) and the model exactly
:class:`~sqpnav.models.Unicycle`, possibly followed by terms that are constraints
without a cost (the static obstacles of a map,
:class:`~sqpnav.terms.StaticObstacles`): their margins and penalties are added in
numpy on the kernel's states, in term order, as
:meth:`Objective.evaluate <sqpnav.terms.Objective.evaluate>` sums them. Any other
term, model or obstacle source takes the numpy path (:func:`fused_merit` returns
``None``). ``tests/test_kernels.py`` holds it to the numpy reference
(:func:`~sqpnav.sqp.reference_merit`).
"""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np

from sqpnav import kernels
from sqpnav.kernels import plain
from sqpnav.kernels.merit import merit_into
from sqpnav.models.base import DynamicsModel
from sqpnav.models.unicycle import Unicycle
from sqpnav.qp.default_fill import DEFAULT_TERM_TYPES
from sqpnav.risk.constraints import ConstraintData
from sqpnav.terms import Objective, RateLimit, Term, TermContext

__all__ = ["FusedMerit", "fused_merit"]

#: the default objective's term types with a cost, in the order of
#: :func:`~sqpnav.terms.default_terms` (the rate limit, last, has none)
_DEFAULT = DEFAULT_TERM_TYPES[:-1]


class FusedMerit:
    """:func:`~sqpnav.sqp.merit` of the default terms and the unicycle, compiled.

    Parameters
    ----------
    terms : tuple of Term
        The objective's terms, in the order of :data:`_DEFAULT` (their weights are
        read at every call, so a term changed in place is followed).
    extra : tuple of Term
        Constraint terms without a cost that follow them (margins and penalty in
        numpy).
    """

    def __init__(self, terms: tuple[Any, ...], extra: tuple[Any, ...] = ()) -> None:
        self.tracking, self.terminal, self.effort, self.rate, self.heading, self.chance = terms
        self.extra = extra

    def __call__(
        self,
        x0: np.ndarray,
        controls: np.ndarray,
        cons: ConstraintData,
        reference: np.ndarray,
        goal: np.ndarray,
        previous_control: np.ndarray,
        dt: float,
        heading_reference: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Merit (...,), cost (...,), margins (..., N, M) [m], states (..., N+1, 3).

        ``controls`` (..., N, 2) [m/s, rad/s]; the rest as :func:`~sqpnav.sqp.merit`,
        ``heading_reference`` [rad] the heading term's target.
        """
        U = np.asarray(controls, dtype=np.float64)
        lead = U.shape[:-2]
        N = U.shape[-2]
        U3 = plain(U.reshape(-1, N, 2))
        B = U3.shape[0]
        mu, (ca, cb, cc) = cons.stage_major()
        M = mu.shape[1]
        chance = self.chance
        stage_w = chance.stage_weights(N)
        phi = np.empty(B)
        J = np.empty(B)
        margins = np.empty((B, N, M))
        states = np.empty((B, N + 1, 3))
        merit_into(
            plain(x0),
            U3,
            float(dt),
            plain(reference),
            plain(goal),
            plain(previous_control),
            float(heading_reference),
            float(self.tracking.weight),
            float(self.terminal.weight),
            plain(self.effort.weights),
            plain(self.rate.weights),
            float(self.heading.weight),
            plain(mu),
            plain(ca),
            plain(cb),
            plain(cc),
            plain(cons.safety_radii),
            plain(cons.z),
            float(chance.slack_linear),
            float(chance.slack_quadratic),
            plain(stage_w),
            phi,
            J,
            margins,
            states,
        )
        X = states.reshape(*lead, N + 1, 3)
        phi_out = phi.reshape(lead)
        marg = margins.reshape(*lead, N, M)
        if self.extra:
            ctx = TermContext(x0, reference, goal, previous_control, heading_reference, cons)
            parts = [marg]
            for term in self.extra:
                m = term.margins(X, ctx)
                phi_out = phi_out + term.penalty(m)
                parts.append(m)
            marg = np.concatenate(parts, axis=-1)
        return np.asarray(phi_out), J.reshape(lead), marg, X


_FUSED: weakref.WeakKeyDictionary[Objective, FusedMerit | None] = weakref.WeakKeyDictionary()


def fused_merit(objective: Objective, model: DynamicsModel) -> FusedMerit | None:
    """The compiled merit of ``objective`` with ``model``, or ``None`` (use numpy).

    Not ``None`` only when the kernels are enabled (:data:`sqpnav.kernels.ENABLED`),
    ``model`` is exactly a :class:`~sqpnav.models.Unicycle` and ``objective`` is
    the default terms (a :class:`~sqpnav.terms.RateLimit` among them has no cost
    and no margin). Cached per objective.
    """
    if not kernels.ENABLED or type(model) is not Unicycle:
        return None
    try:
        return _FUSED[objective]
    except KeyError:
        pass
    every: tuple[Any, ...] = tuple(t for t in objective.terms if type(t) is not RateLimit)
    terms, extra = every[: len(_DEFAULT)], every[len(_DEFAULT) :]
    ok = (
        len(terms) == len(_DEFAULT)
        and all(type(t) is k for t, k in zip(terms, _DEFAULT, strict=True))
        and all(_constraint_only(t) for t in extra)
        and terms[4].index == 2
        and terms[2].weights.shape == (2,)
        and terms[3].weights.shape == (2,)
    )
    out = FusedMerit(terms, extra) if ok else None
    _FUSED[objective] = out
    return out


def _constraint_only(term: Any) -> bool:
    """Whether ``term`` is a constraint with the base class's (empty) cost."""
    kind = type(term)
    return bool(term.constrains) and kind.cost is Term.cost and kind.cost_parts is Term.cost_parts
