"""Risk allocation: per-constraint budgets ``δ_kj`` (union bound, docs/theory.md)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from sqpnav._validation import (
    FloatArray,
    flag,
    in_range,
    nonnegative_int,
    positive,
    positive_int,
)
from sqpnav.errors import ConfigError

__all__ = ["ALLOCATIONS", "RiskConfig", "allocate_risk"]

Allocation = Literal["per_constraint", "uniform", "geometric"]
#: the allocation rules :class:`RiskConfig` accepts
ALLOCATIONS: tuple[str, ...] = ("per_constraint", "uniform", "geometric")


@dataclass(frozen=True)
class RiskConfig:
    """How the collision-risk budget is spread over stages and obstacles.

    Parameters
    ----------
    allocation : {"per_constraint", "uniform", "geometric"}
        ``"per_constraint"`` (default): every stage and
        obstacle gets ``delta``. ``"uniform"``: ``δ_k = delta_total / N``.
        ``"geometric"``: ``δ_k ∝ γ^(k−1)`` normalized so ``Σ_k δ_k = delta_total``
        (``γ < 1`` is stricter near-term, ``γ > 1`` stricter far out).
    delta : float
        Per-constraint risk for ``"per_constraint"``, in (0, 0.5].
    delta_total : float, optional
        Total budget for ``"uniform"`` / ``"geometric"`` (required there), in (0, 0.5].
    gamma : float
        Ratio of the geometric allocation (> 0).
    split_obstacles : bool
        Divide each stage's budget equally among the ``M`` present obstacles,
        so that ``Σ_kj δ_kj ≤ delta_total`` bounds the probability of any
        collision with any obstacle over the horizon (union bound). Without
        it the bound holds per obstacle.
    """

    allocation: Allocation = "per_constraint"
    delta: float = 0.01
    delta_total: float | None = None
    gamma: float = 0.9
    split_obstacles: bool = False

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # numbers are stored as Python floats
        if not isinstance(self.allocation, str) or self.allocation not in ALLOCATIONS:
            raise ConfigError(f"allocation must be one of {ALLOCATIONS}, got {self.allocation!r}")
        set_(self, "delta", _risk("delta", self.delta))
        if self.allocation != "per_constraint":
            if self.delta_total is None:
                raise ConfigError(f"delta_total is required for allocation={self.allocation!r}")
        if self.delta_total is not None:
            set_(self, "delta_total", _risk("delta_total", self.delta_total))
        set_(self, "gamma", positive("gamma", self.gamma))
        set_(self, "split_obstacles", flag("split_obstacles", self.split_obstacles))


def _risk(name: str, value: float) -> float:
    """A risk level in (0, 0.5] as float (``ConfigError`` naming ``name`` otherwise)."""
    return in_range(name, value, 0.0, 0.5, low_open=True, high_open=False)


def allocate_risk(config: RiskConfig, horizon: int, num_obstacles: int) -> FloatArray:
    """Per-constraint risk levels ``δ_kj`` (N, M) for stages ``k = 1..N``.

    For ``"uniform"`` and ``"geometric"`` the column sums over ``k`` equal
    ``delta_total`` (or the total over all entries does, with
    ``split_obstacles``).

    Parameters
    ----------
    config : RiskConfig
    horizon : int
        Number of stages ``N`` (≥ 1).
    num_obstacles : int
        Number of obstacles ``M`` (≥ 0; ``M = 0`` gives an (N, 0) array).

    Returns
    -------
    (N, M) float array
        Every entry in (0, 0.5]. Raises :class:`~sqpnav.errors.ConfigError`
        when a geometric ratio ``gamma`` is so extreme over ``N`` stages that a
        stage's share over- or underflows.
    """
    if not isinstance(config, RiskConfig):
        raise ConfigError(f"config must be a RiskConfig, got {type(config).__name__}")
    n = positive_int("horizon", horizon)
    m = nonnegative_int("num_obstacles", num_obstacles)
    if config.allocation == "per_constraint":
        per_stage = np.full(n, config.delta)
    else:
        assert config.delta_total is not None
        if config.allocation == "uniform":
            w = np.ones(n)
        else:
            with np.errstate(over="ignore", invalid="ignore"):
                w = config.gamma ** np.arange(n, dtype=np.float64)
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            per_stage = config.delta_total * w / w.sum()
        if not np.all((per_stage > 0.0) & np.isfinite(per_stage)):
            raise ConfigError(
                f"gamma={config.gamma!r} over horizon={n} stages gives stage risks that "
                "over- or underflow in floating point; use a gamma closer to 1"
            )
    deltas = np.repeat(per_stage[:, None], m, axis=1)
    if config.split_obstacles and m > 0:
        deltas = deltas / m
    return deltas
