"""What a prediction hands to the planner: :class:`ConstraintRows`, via :class:`ConstraintSource`.

The planner constrains Gaussian rows (one per obstacle, or per mixture mode or
envelope), each with the risk level the prediction chose for it (or the
configured allocation) and, optionally, a report of what was constrained for
``PlanResult.extras["mixture"]``. A :class:`~sqpnav.prediction.GaussianPrediction`
is its own rows; anything else the planner accepts implements
:class:`ConstraintSource` (e.g. :class:`~sqpnav.prediction.MixturePrediction`
and :class:`~sqpnav.prediction.MixtureConstraints`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from sqpnav.prediction.gaussian import GaussianPrediction

if TYPE_CHECKING:
    from sqpnav.config import PlannerConfig

__all__ = ["ConstraintRows", "ConstraintSource"]


@dataclass(frozen=True)
class ConstraintRows:
    """The Gaussian rows the planner constrains, with their risk levels.

    Attributes
    ----------
    gaussians : GaussianPrediction
        ``M'`` rows over at least the planner's horizon.
    deltas : (N, M') or None
        Risk level of every row at stages ``1..N``; ``None``: the planner's
        configured allocation.
    report : callable ``(deltas (N, M')) -> dict``, optional
        What was constrained with which risk (``PlanResult.extras["mixture"]``).
    """

    gaussians: GaussianPrediction
    deltas: np.ndarray | None = None
    report: Callable[[np.ndarray], dict[str, Any]] | None = None


@runtime_checkable
class ConstraintSource(Protocol):
    """A prediction the planner can constrain (besides a plain GaussianPrediction)."""

    def constraint_rows(self, config: PlannerConfig) -> ConstraintRows:
        """The rows to constrain for a planner of ``config`` (its horizon, δ, strategy)."""
        ...
