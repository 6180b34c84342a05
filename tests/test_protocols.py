"""Explicit protocols between predictions and the planner, and registered mixture strategies.

What a prediction hands to the planner is a ``ConstraintRows`` (Gaussian rows,
optional per-row δ, optional report), obtained from a ``GaussianPrediction`` as
it is or from a ``ConstraintSource``; mixtures become rows through registered
``MixtureStrategy`` classes.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import corridor_prediction

from sqpnav import InputError, MixturePrediction, Planner, PlannerConfig
from sqpnav.config import MIXTURE_STRATEGIES
from sqpnav.errors import ConfigError
from sqpnav.prediction import ConstraintRows, ConstraintSource, GaussianPrediction
from sqpnav.prediction.mixture import (
    _STRATEGIES,
    MixtureConstraints,
    ModesStrategy,
    mixture_strategy,
    register_strategy,
)

N = 25


def _mixture() -> MixturePrediction:
    a = corridor_prediction(N)
    b = GaussianPrediction(a.means + np.array([0.0, 0.4]), a.covariances, a.radii)
    return MixturePrediction.from_components([a, b], [0.7, 0.3])


class _HalfRisk:
    """A user's prediction type: the demo's people, each row with δ = 0.02 at every stage."""

    def constraint_rows(self, config: PlannerConfig) -> ConstraintRows:
        pred = corridor_prediction(config.horizon)
        return ConstraintRows(
            pred,
            np.full((config.horizon, pred.num_obstacles), 0.02),
            lambda d: {"total": float(d.sum())},
        )


def test_a_user_constraint_source_plans_like_its_rows():
    src = _HalfRisk()
    assert isinstance(src, ConstraintSource)
    cfg = PlannerConfig()
    res = Planner(cfg).plan(np.zeros(3), [6.0, 0.0], src)
    ref = Planner(cfg).plan(
        np.zeros(3), [6.0, 0.0], corridor_prediction(N), deltas=np.full((N, 2), 0.02)
    )
    np.testing.assert_array_equal(res.controls, ref.controls)
    np.testing.assert_array_equal(res.deltas, 0.02)
    assert res.extras["mixture"] == {"total": pytest.approx(0.02 * N * 2)}


def test_mixture_constraints_are_a_source_not_a_gaussian_prediction():
    rows = _mixture().as_constraints(PlannerConfig(), strategy="modes")
    assert not isinstance(rows, GaussianPrediction)
    assert isinstance(rows, ConstraintSource) and isinstance(rows.gaussians, GaussianPrediction)
    np.testing.assert_array_equal(rows.means, rows.gaussians.means)
    assert rows.num_obstacles == rows.gaussians.num_obstacles == 4
    cfg = PlannerConfig(mixture_strategy="modes")
    via_rows = Planner(cfg).plan(np.zeros(3), [6.0, 0.0], rows)
    via_mixture = Planner(cfg).plan(np.zeros(3), [6.0, 0.0], _mixture())
    np.testing.assert_array_equal(via_rows.controls, via_mixture.controls)
    assert via_rows.extras["mixture"]["strategy"] == "modes"


def test_anything_else_is_rejected_before_planning():
    with pytest.raises(InputError, match="prediction must be a GaussianPrediction or a"):
        Planner().plan(np.zeros(3), [1.0, 0.0], object())


def test_the_configured_strategies_are_the_registered_ones():
    for name in MIXTURE_STRATEGIES:
        assert mixture_strategy(name).name == name
    with pytest.raises(ConfigError, match="mixture_strategy must be one of"):
        mixture_strategy("nearest")


def test_a_registered_strategy_is_used_by_name():
    """A new strategy is one class: here every mode at half the risk (still ≤ δ)."""

    class HalfModes(ModesStrategy):
        name = "half_modes"

        def rows(self, mixture, base, stages, **options) -> MixtureConstraints:
            return super().rows(mixture, 0.5 * base, stages, **options)

    register_strategy(HalfModes())
    try:
        cfg = PlannerConfig()
        half = _mixture().as_constraints(cfg, strategy="half_modes")
        modes = _mixture().as_constraints(cfg, strategy="modes")
        np.testing.assert_allclose(half.deltas, 0.5 * modes.deltas)
        assert half.strategy == "half_modes"
    finally:
        _STRATEGIES.pop("half_modes")  # other tests see the built-in ones only
    with pytest.raises(ConfigError, match="named MixtureStrategy"):
        register_strategy(object())  # type: ignore[arg-type]
