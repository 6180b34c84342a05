"""Which obstacles a planning step constrains, with which risk levels.

:class:`ObstacleSelection` turns a validated request's prediction into the
chance constraints' data (:class:`~sqpnav.sqp.ConstraintData`, with the robot's
uncertainty added and ``z = Φ⁻¹(1 − δ)`` per constraint) and drops the
obstacles the robot cannot reach within the horizon (their rows could never be
active, see :meth:`~sqpnav.sqp.ConstraintData.unreachable`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sqpnav.config import PlannerConfig
from sqpnav.planner.request import PlanRequest
from sqpnav.risk.allocation import allocate_risk
from sqpnav.risk.chance import z_value
from sqpnav.sqp import ConstraintData

__all__ = ["ObstacleSelection", "RiskTable", "select_obstacles"]


@dataclass(frozen=True)
class ObstacleSelection:
    """The obstacles of one planning step.

    Attributes
    ----------
    all : ConstraintData
        Every obstacle of the request (``M``), for margins and fallbacks.
    constrained : ConstraintData
        The obstacles the QP constrains (``all`` itself when none was pruned).
    kept : (M,) bool or None
        Which of ``all`` are in ``constrained`` (``None``: every one).
    deltas : (N, M)
        The risk level of every constraint, in (0, 0.5].
    """

    all: ConstraintData
    constrained: ConstraintData
    kept: np.ndarray | None
    deltas: np.ndarray


class RiskTable:
    """The configured risk allocation and its ``z`` values, per obstacle count.

    Computed once per ``M`` and kept read-only (``allocate_risk`` and ``Φ⁻¹``
    are too slow to redo every control step); with them the reach per stage of
    the pruning test (:meth:`~sqpnav.sqp.ConstraintData.unreachable`).

    Attributes
    ----------
    reach : ndarray, shape (N,)
        ``v_max · dt · k`` [m] for ``k = 1..N``: the farthest the robot gets from
        its position by stage ``k`` (read-only).
    """

    def __init__(self, config: PlannerConfig) -> None:
        self._config = config
        self._table: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        vmax = max(abs(config.v_bounds[0]), abs(config.v_bounds[1]))
        self.reach = vmax * config.dt * np.arange(1, config.horizon + 1)
        self.reach.setflags(write=False)

    def levels(self, M: int) -> tuple[np.ndarray, np.ndarray]:
        """``(δ, z)``, both (N, M) and read-only, for ``M`` obstacles."""
        cached = self._table.get(M)
        if cached is None:
            cfg = self._config
            d = allocate_risk(cfg.risk, cfg.horizon, M)
            zd = z_value(d) if M else np.zeros((cfg.horizon, 0))
            d.setflags(write=False)
            zd.setflags(write=False)
            cached = self._table[M] = (d, zd)
        return cached


def select_obstacles(
    request: PlanRequest, config: PlannerConfig, risk: RiskTable
) -> ObstacleSelection:
    """The chance constraints' data for ``request`` (see :class:`ObstacleSelection`)."""
    N = config.horizon
    pred = request.prediction
    covs = pred.covariances[:, 1 : N + 1]
    if request.robot_covariance is not None:
        covs = covs + request.robot_covariance[None]
    M = pred.num_obstacles
    if request.deltas is not None:  # per-constraint budgets (argument or carried by the prediction)
        deltas = request.deltas.copy()
        z = z_value(deltas) if M else np.zeros((N, 0))
    else:
        d, z = risk.levels(M)
        deltas = d.copy()
    full = ConstraintData(
        means=pred.means[:, 1 : N + 1],
        covariances=covs,
        safety_radii=pred.radii + config.robot_radius,
        z=z,
    )
    constrained, kept = full, None
    if config.prune_unreachable and full.num_obstacles:
        far = full.unreachable(request.state[:2], risk.reach)
        if far.any():
            kept = ~far
            constrained = full.subset(kept)
    return ObstacleSelection(full, constrained, kept, deltas)
