"""Iterative risk allocation: budget invariants, reallocation rule, cost at equal total risk."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

from sqpnav import ConfigError, GaussianPrediction, InputError, Planner, PlannerConfig, PlanStatus
from sqpnav.iterative_risk import IterativeRiskAllocator, actual_risks, fit_budget, reallocate
from sqpnav.prediction import MixtureConstraints, maneuver_modes

DELTA_TOTAL = 0.05
GOAL = np.array([5.0, 0.0])
START = np.array([0.0, 0.0, 0.0])


def _two_pedestrians() -> GaussianPrediction:
    """One walking toward the robot just off its path, one crossing: a deterministic scenario."""
    states = np.array([[3.5, 0.4, -0.8, 0.0], [1.5, -1.2, 0.0, 0.5]])
    P0 = np.tile(np.diag([0.1**2] * 4), (2, 1, 1))
    return GaussianPrediction.constant_velocity(
        states, P0, [0.3, 0.3], 25, 0.1, q_pos=0.02, q_vel=0.03
    )


def _uniform_config(**kw) -> PlannerConfig:
    return PlannerConfig(
        solver="clarabel",
        risk_allocation="uniform",
        delta_total=DELTA_TOTAL,
        split_obstacles=True,
        **kw,
    )


# ------------------------------------------------------------- reallocation rule
@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    N=st.integers(1, 30),
    M=st.integers(1, 6),
    budget=st.floats(1e-6, 0.5),
    mixing=st.floats(0.0, 0.95),
    weighted=st.booleans(),
    capped=st.booleans(),
)
def test_reallocate_never_exceeds_budget(seed, N, M, budget, mixing, weighted, capped):
    rng = np.random.default_rng(seed)
    w = rng.uniform(0.01, 1.0, M) if weighted else np.ones(M)
    upper = rng.uniform(1e-4, 0.5, (N, M)) if capped else 0.5
    d = fit_budget(
        np.minimum(rng.dirichlet(np.ones(N * M)).reshape(N, M) * budget / w, upper), w, budget
    )
    d = np.clip(d, 1e-12, None)
    d = fit_budget(d, w, budget)
    active = rng.random((N, M)) < 0.3
    risks = np.where(active, d, d * rng.uniform(0.0, 1.0, (N, M)))
    for _ in range(5):  # repeated reallocation stays inside the budget
        new = reallocate(d, risks, active, budget, weights=w, upper=upper, mixing=mixing)
        assert float(np.sum(w[None] * new)) <= budget
        assert np.all(new > 0) and np.all(new <= np.minimum(upper, 0.5) + 1e-15)
        assert np.all(new[~active] <= d[~active])  # inactive ones only tighten
        assert np.all(new[active] >= d[active] * (1 - 1e-12))  # active ones only loosen
        d = new
        risks = np.where(active, d, np.minimum(risks, d))


def test_reallocate_moves_freed_budget_to_active_constraints():
    d = np.full((4, 2), 0.01)
    risks = np.full((4, 2), 1e-6)
    active = np.zeros((4, 2), dtype=bool)
    active[1, 0] = True
    new = reallocate(d, risks, active, budget=0.08, mixing=0.5)
    inactive = ~active
    np.testing.assert_allclose(new[inactive], 0.5 * 0.01 + 0.5 * 1e-6)
    assert new[1, 0] == pytest.approx(0.08 - new[inactive].sum())
    assert new.sum() <= 0.08
    # capped at 0.5 (and at given caps): the rest of the budget stays unused
    capped = reallocate(d, risks, active, budget=0.08, upper=0.02)
    assert capped[1, 0] == pytest.approx(0.02) and capped.sum() < 0.08
    with pytest.raises(ConfigError, match="mixing"):
        reallocate(d, risks, active, 0.08, mixing=1.0)


def test_actual_risk_agrees_with_the_margin_sign():
    pred = _two_pedestrians()
    cfg = _uniform_config()
    res = Planner(cfg).plan(START, GOAL, pred)
    risks = actual_risks(res.states[1:, :2], pred, cfg.robot_radius)
    tight = np.abs(res.margins) < 1e-9
    assert np.all((res.margins >= 0)[~tight] == (risks <= res.deltas)[~tight])
    # the formula, at one entry
    k, j = 3, 1
    p, mu = res.states[k + 1, :2], pred.means[j, k + 1]
    n = (p - mu) / np.linalg.norm(p - mu)
    s = np.sqrt(n @ pred.covariances[j, k + 1] @ n)
    R = pred.radii[j] + cfg.robot_radius
    assert risks[k, j] == pytest.approx(norm.cdf((R - np.linalg.norm(p - mu)) / s))
    # zero covariance: 0 outside, 1 inside
    det = GaussianPrediction(np.zeros((1, 3, 2)), np.zeros((1, 3, 2, 2)), [0.5])
    r = actual_risks(np.array([[1.0, 0.0], [0.2, 0.0]]), det, 0.1)
    np.testing.assert_array_equal(r[:, 0], [0.0, 1.0])


# ----------------------------------------------------------- with the planner
def test_ira_lowers_cost_at_equal_total_risk():
    """The deterministic two-pedestrian scenario: IRA's plan is cheaper than uniform's."""
    pred = _two_pedestrians()
    cfg = _uniform_config()
    uniform = Planner(cfg).plan(START, GOAL, pred)
    assert uniform.status is PlanStatus.SOLVED
    np.testing.assert_allclose(uniform.deltas.sum(), DELTA_TOTAL, rtol=1e-12)
    out = IterativeRiskAllocator(Planner(cfg), DELTA_TOTAL).plan(START, GOAL, pred)
    assert out.result.status is PlanStatus.SOLVED
    assert out.uniform.cost == pytest.approx(uniform.cost, rel=1e-6)  # first iterate = uniform
    assert out.result.cost < uniform.cost - 1.0  # [cost units]; measured 606.7 → 584.6
    assert out.deltas.sum() <= DELTA_TOTAL
    assert out.deltas.sum() == pytest.approx(DELTA_TOTAL, rel=1e-6)  # equal total risk
    np.testing.assert_array_equal(out.result.deltas, out.deltas)
    assert out.deltas.max() > 2 * uniform.deltas.max()  # budget moved to the active ones
    assert out.result.min_margin >= -cfg.sqp.margin_tolerance
    info = out.result.extras["iterative_risk"]
    assert info["uniform_cost"] == out.costs[0] and info["iterations"] == out.iterations


@pytest.mark.parametrize("seed", range(4))
def test_ira_allocations_never_exceed_total_on_seeded_scenarios(seed):
    rng = np.random.default_rng(seed)
    M = int(rng.integers(1, 4))
    states = np.column_stack(
        [
            rng.uniform(1.5, 4.5, M),
            rng.uniform(-1.5, 1.5, M),
            rng.uniform(-0.6, 0.6, M),
            rng.uniform(-0.6, 0.6, M),
        ]
    )
    P0 = np.tile(np.diag([0.1**2] * 4), (M, 1, 1))
    pred = GaussianPrediction.constant_velocity(states, P0, np.full(M, 0.3), 25, 0.1)
    delta_total = float(rng.uniform(0.01, 0.2))
    ira = IterativeRiskAllocator(
        Planner(_uniform_config(max_iterations=4)), delta_total, max_iterations=4
    )
    out = ira.plan(START, GOAL, pred)
    assert out.iterations >= 1
    for alloc, total in zip(out.allocations, out.totals, strict=True):
        assert alloc.sum() <= delta_total and total <= delta_total
        assert np.all(alloc > 0) and np.all(alloc <= 0.5)
    if out.uniform.status is PlanStatus.SOLVED:
        assert out.result.cost <= out.uniform.cost


def test_ira_with_mixture_weights_the_budget_by_mode_probability():
    states = np.array([[2.5, 1.2, 0.0, -0.5], [4.0, -1.0, 0.2, 0.4]])
    P = np.tile(np.diag([0.01, 0.01, 0.02, 0.02]), (2, 1, 1))
    w = [[0.5, 0.1, 0.3, 0.1], [0.6, 0.02, 0.28, 0.1]]
    mix = maneuver_modes(states, P, [0.3, 0.3], 25, 0.1, weights=w, q_pos=0.02, q_vel=0.05)
    cfg = _uniform_config(mixture_strategy="modes", max_iterations=5)
    ira = IterativeRiskAllocator(Planner(cfg), DELTA_TOTAL, max_iterations=4)
    rows, weights, _, fixed, start = ira.constraints(mix)
    assert fixed == 0.0
    assert isinstance(rows, MixtureConstraints)
    np.testing.assert_allclose(weights, rows.risk_weights)
    assert float(np.sum(weights[None] * start)) == pytest.approx(DELTA_TOTAL, rel=1e-9)
    out = ira.plan(START, [6.0, 0.0], mix)
    for alloc in out.allocations:
        assert float(np.sum(weights[None] * alloc)) <= DELTA_TOTAL
    bound = out.result.extras["mixture"]["bound"]
    assert np.nansum(bound) <= DELTA_TOTAL * (1 + 1e-9)  # union bound over stages, people


def test_ira_keeps_planner_memory_of_the_kept_plan():
    pred = _two_pedestrians()
    planner = Planner(_uniform_config())
    out = IterativeRiskAllocator(planner, DELTA_TOTAL, max_iterations=3).plan(START, GOAL, pred)
    np.testing.assert_array_equal(planner.memory().previous_controls, out.result.controls)
    np.testing.assert_array_equal(planner.memory().previous_control, out.result.control)


def test_ira_input_errors():
    planner = Planner(_uniform_config())
    with pytest.raises(ConfigError, match="delta_total"):
        IterativeRiskAllocator(planner, 0.7)
    with pytest.raises(ConfigError, match="mixing"):
        IterativeRiskAllocator(planner, 0.05, mixing=-0.1)
    ira = IterativeRiskAllocator(planner, 0.05)
    with pytest.raises(InputError, match="deltas"):
        ira.plan(START, GOAL, _two_pedestrians(), deltas=np.full((25, 2), 0.001))
    with pytest.raises(InputError, match="GaussianPrediction or a MixturePrediction"):
        ira.plan(START, GOAL, object())  # type: ignore[arg-type]
