"""The compiled QP fill of the default configuration equals the term-by-term build.

:class:`sqpnav.qp.default_fill.DefaultFill` computes, in one compiled pass, what
``ConstraintData.halfspaces`` and ``QPBuilder.build`` compute term by term for the
default terms and the unicycle. Checked here: every array of the QP bit for bit on random
configurations (horizons, capacities with absent obstacles, weights, stage-discounted
slacks, references that are not the goal, a nominal on an obstacle's mean), that any
other configuration gets no fast path, and that closed loops plan the same with and
without it.
"""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav import GaussianPrediction, Planner, PlannerConfig, kernels
from sqpnav.bench import plan as bench
from sqpnav.config import ComfortSettings, CostWeights
from sqpnav.models import Holonomic, Unicycle
from sqpnav.planner.obstacles import RiskTable, select_obstacles
from sqpnav.planner.request import validate_request
from sqpnav.qp.builder import StepData
from sqpnav.qp.default_fill import DefaultFill
from sqpnav.terms import KeepOutDisc

pytestmark = pytest.mark.skipif(not kernels.ENABLED, reason="numba is not installed")


def _random_case(seed: int):
    """A planner of random weights, horizon and capacity; one linearization point."""
    rng = np.random.default_rng(seed)
    N = int(rng.choice([5, 12, 25]))
    capacity = int(rng.integers(2, 8))
    M = int(rng.integers(1, capacity + 1))
    weights = CostWeights(
        position=float(rng.uniform(0.1, 5.0)),
        terminal=float(rng.uniform(0.0, 20.0)),
        control=tuple(rng.uniform(0.01, 1.0, 2)),
        rate=tuple(rng.uniform(0.01, 2.0, 2)),
        heading=float(rng.uniform(0.0, 1.0)),
        slack_linear=float(rng.uniform(10.0, 1e3)),
        slack_quadratic=float(rng.uniform(1.0, 1e3)),
        slack_discount=float(rng.choice([1.0, 0.9, 0.6])),
    )
    cfg = PlannerConfig(horizon=N, max_obstacles=capacity, time_budget_ms=None, weights=weights)
    planner = Planner(cfg)
    people = np.column_stack(
        [
            rng.uniform(0.5, 3.0, M),
            rng.uniform(-1.5, 1.5, M),
            rng.normal(0, 0.4, M),
            rng.uniform(-0.8, 0.8, M),
        ]
    )
    cov = []
    for _ in range(M):  # correlated, rotated ellipses
        a = rng.normal(size=(4, 4)) * 0.1
        cov.append(a @ a.T + 0.01 * np.eye(4))
    pred = GaussianPrediction.constant_velocity(
        people, cov, rng.uniform(0.2, 0.4, M), N, cfg.dt, q_pos=0.05, q_vel=0.2
    )
    x0 = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-3, 3)])
    goal = rng.uniform(-5, 5, 2)
    reference = rng.uniform(-5, 5, (N, 2))
    u_prev = np.array([rng.uniform(0.0, 1.0), rng.uniform(-1.0, 1.0)])
    req = validate_request(
        cfg, np.zeros(2), x0, goal, pred, reference, u_prev, None, None, planner.model
    )
    cons = select_obstacles(req, cfg, RiskTable(cfg)).constrained
    U = np.column_stack([rng.uniform(-0.2, 1.0, N), rng.uniform(-0.8, 0.8, N)])
    X = planner.model.rollout(x0, U, cfg.dt)
    if cons.num_obstacles:  # a nominal position on a mean: the direction rule toward x0
        X[2, :2] = cons.means[0, 1]
    backoff = float(rng.choice([0.0, 0.05]))
    heading = float(rng.uniform(-3, 3))
    return planner, x0, X, U, cons, backoff, req.reference, goal, u_prev, heading


@pytest.mark.parametrize("seed", range(16))
def test_fused_qp_equals_the_term_by_term_build(seed):
    planner, x0, X, U, cons, backoff, ref, goal, u_prev, heading = _random_case(seed)
    builder = planner._builder
    assert builder is not None and builder.default_fill is not None
    fast = builder.default_fill.build(x0, X, U, cons, backoff, ref, goal, u_prev, heading)
    normals, offsets = cons.halfspaces(X[1:, :2], x0[:2])
    slow = builder.build(
        StepData(x0, X, U, normals, offsets + backoff, ref, goal, u_prev, heading, cons)
    )
    for name in ("P", "A", "C"):
        a, b = getattr(fast, name), getattr(slow, name)
        np.testing.assert_array_equal(a.indices, b.indices)
        np.testing.assert_array_equal(a.indptr, b.indptr)
        np.testing.assert_array_equal(a.data, b.data)
    for name in ("q", "b", "c_lower", "c_upper", "lb", "ub"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name))
    assert fast.constant == slow.constant
    # the same QP: the same objective anywhere
    z = np.random.default_rng(seed).normal(size=fast.n)
    assert fast.objective(z) == pytest.approx(slow.objective(z), rel=1e-12)
    # the inputs are not written
    X2 = X.copy()
    builder.default_fill.build(x0, X, U, cons, backoff, ref, goal, u_prev, heading)
    np.testing.assert_array_equal(X, X2)


def test_only_the_default_configuration_gets_the_fast_path():
    base = PlannerConfig(horizon=10, max_obstacles=4, time_budget_ms=None)
    assert Planner(base)._builder.default_fill is not None  # type: ignore[union-attr]
    others = [
        Planner(base, model=Holonomic()),
        Planner(base.replace(comfort=ComfortSettings(personal_space=1.0))),
        Planner(base, terms=[KeepOutDisc((3.0, 0.0), 0.5)]),
        Planner(base, static_map=bench.bench_map()),
    ]
    for planner in others:
        assert planner._builder is not None
        assert DefaultFill.of(planner._builder) is None
        assert planner._builder.default_fill is None


def _loop(solver: str, iterations: int, fused: bool, steps: int = 20):
    cfg = PlannerConfig(horizon=15, max_obstacles=6, max_iterations=iterations,
                        time_budget_ms=None, solver=solver)  # fmt: skip
    planner = Planner(cfg)
    assert planner._builder is not None
    if not fused:
        planner._builder.default_fill = None
    people = bench.crossing_crowd(6, seed=3)
    x, model, out = np.zeros(3), Unicycle(), []
    for _ in range(steps):
        res = planner.plan(x, (5.0, 0.0), bench._prediction(people, 15))
        out.append((res.controls.copy(), res.status, res.iterations))
        x = model.step(x, res.control, 0.1)
        people[:, :2] += 0.1 * people[:, 2:]
    return out


@pytest.mark.parametrize(("solver", "iterations"), [("piqp", 1), ("piqp", 5), ("osqp", 3)])
def test_closed_loop_plans_equal_without_the_fast_path(solver, iterations):
    fast = _loop(solver, iterations, True)
    slow = _loop(solver, iterations, False)
    for (ca, sa, ia), (cb, sb, ib) in zip(fast, slow, strict=True):
        assert (sa, ia) == (sb, ib)
        np.testing.assert_allclose(ca, cb, rtol=0, atol=1e-9)


def test_the_numpy_path_does_not_use_it(monkeypatch):
    planner = Planner(PlannerConfig(horizon=10, max_obstacles=4, time_budget_ms=None))
    fill = planner._builder.default_fill  # type: ignore[union-attr]
    assert fill is not None
    calls = []
    monkeypatch.setattr(fill, "build", lambda *a: calls.append(1) or DefaultFill.build(fill, *a))
    people = bench.crossing_crowd(4, seed=0)
    planner.plan(np.zeros(3), (4.0, 0.0), bench._prediction(people, 10))
    assert calls
    calls.clear()
    monkeypatch.setattr(kernels, "ENABLED", False)
    planner.plan(np.zeros(3), (4.0, 0.0), bench._prediction(people, 10))
    assert not calls
