"""Cost and constraint terms of the planner's QP and merit function, one class per file.

=====================  =============================================================
``tracking``           :class:`ReferenceTracking`: ``w·Σ‖p_k − r_k‖²``
``terminal``           :class:`TerminalCost`: ``w·‖p_N − g‖²``
``effort``             :class:`ControlEffort`: ``Σ w_i u_k[i]²``
``rate``               :class:`ControlRate`: ``Σ w_i (u_k[i] − u_{k−1}[i])²``
``heading``            :class:`HeadingTracking`: ``w·Σ(θ_k − θ_ref)²``
``chance``             :class:`GaussianChanceConstraint`: the people, with slacks
``rate_limit``         :class:`RateLimit`: ``|u_k − u_{k−1}| ≤ Δ``
``keepout``            :class:`KeepOutDisc`: a static disc, with its own slacks
``slacked``            :class:`SlackedHalfSpaces`: slacked position rows (base)
``static_obstacles``   :class:`StaticObstacles`: a map's occupied cells, with heavy slacks
``personal_space``     :class:`PersonalSpace`: ``w·Σ exp(−‖p_k − μ_kj‖/σ)`` (comfort)
``ttc``                :class:`TimeToCollision`: inverse time to contact, squared (comfort)
``spatiotemporal``     :class:`SpatiotemporalClearance`: gap to map and people in (x, y, t)
``state_bounds``       :class:`StateBounds`: the model's state box (e.g. ``v``, ``ω``)
``control_polygon``    :class:`ControlPolygon`: the model's ``G u_k ≤ h`` rows
``base``               :class:`Term`, the interface; :class:`TermContext`
``objective``          :class:`Objective`: merit, cost breakdown, named margins
=====================  =============================================================

:func:`default_terms` is the planner's list for a
:class:`~sqpnav.config.CostWeights`; extra terms go after it
(``Planner(config, terms=[...])``).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from sqpnav.config import CostWeights
from sqpnav.terms.base import Entries, RowBlock, Slots, Term, TermContext
from sqpnav.terms.chance import GaussianChanceConstraint
from sqpnav.terms.control_polygon import ControlPolygon
from sqpnav.terms.effort import ControlEffort
from sqpnav.terms.heading import HeadingTracking
from sqpnav.terms.keepout import KeepOutDisc
from sqpnav.terms.objective import Objective
from sqpnav.terms.personal_space import PersonalSpace
from sqpnav.terms.rate import ControlRate
from sqpnav.terms.rate_limit import RateLimit
from sqpnav.terms.slacked import SlackedHalfSpaces
from sqpnav.terms.spatiotemporal import SpatiotemporalClearance
from sqpnav.terms.state_bounds import StateBounds
from sqpnav.terms.static_obstacles import StaticObstacles
from sqpnav.terms.terminal import TerminalCost
from sqpnav.terms.tracking import ReferenceTracking
from sqpnav.terms.ttc import TimeToCollision

__all__ = [
    "ControlEffort",
    "ControlPolygon",
    "ControlRate",
    "Entries",
    "GaussianChanceConstraint",
    "HeadingTracking",
    "KeepOutDisc",
    "Objective",
    "PersonalSpace",
    "RateLimit",
    "ReferenceTracking",
    "RowBlock",
    "SlackedHalfSpaces",
    "Slots",
    "SpatiotemporalClearance",
    "StateBounds",
    "StaticObstacles",
    "Term",
    "TermContext",
    "TerminalCost",
    "TimeToCollision",
    "cost_terms",
    "default_objective",
    "default_terms",
]


def cost_terms(weights: CostWeights, heading_index: int | None = 2) -> tuple[Term, ...]:
    """The planner's cost terms and chance constraint for ``weights`` (cached).

    ``heading_index``: the state entry of the heading; ``None`` (a model without
    a heading, e.g. :class:`~sqpnav.models.Holonomic`) leaves the heading term out.
    """
    return _cost_terms(weights, heading_index)


@lru_cache(maxsize=64)
def _cost_terms(weights: CostWeights, heading_index: int | None) -> tuple[Term, ...]:
    heading = () if heading_index is None else (HeadingTracking(weights.heading, heading_index),)
    return (
        ReferenceTracking(weights.position),
        TerminalCost(weights.terminal),
        ControlEffort(weights.control),
        ControlRate(weights.rate),
        *heading,
        GaussianChanceConstraint(
            weights.slack_linear, weights.slack_quadratic, discount=weights.slack_discount
        ),
    )


@lru_cache(maxsize=64)
def default_objective(weights: CostWeights, heading_index: int | None = 2) -> Objective:
    """:class:`Objective` of :func:`cost_terms` (cached per weights and heading index)."""
    return Objective(_cost_terms(weights, heading_index))


def default_terms(
    weights: CostWeights, rate_limit: ArrayLike, heading_index: int | None = 2
) -> tuple[Term, ...]:
    """:func:`cost_terms` and the :class:`RateLimit` ``rate_limit`` (nu,) per step."""
    return (
        *cost_terms(weights, heading_index),
        RateLimit(np.asarray(rate_limit, dtype=np.float64)),
    )
