"""Planning time with mixture predictions, per strategy, in one run.

Usage::

    python benchmarks/bench_mixture.py [--solver clarabel] [--steps 40] [--json PATH] [--ira]

Scenario: five pedestrians (M = 5) cross the robot's 8 m corridor at seeded
positions and speeds; each is predicted with K = 3 intentions (keep going,
turn left, turn right: :func:`sqpnav.prediction.maneuver_modes`, seeded
weights, :func:`mode_weights`) from its true state and a fixed track covariance. For every
strategy (``envelope``, ``modes``, ``budget``) and, as a reference, the
single-Gaussian constant-velocity prediction (``cv``), the same closed loop
runs ``--steps`` receding-horizon steps (N = 25, dt = 0.1 s, δ = 0.05); the
table gives median / p95 / max milliseconds per :meth:`Planner.plan` call
(the mixture → constraints conversion included), the constrained rows ``M'``,
mean SQP iterations and the status counts. The four loops run in lockstep
(step ``i`` of every strategy back to back) so that machine load affects them
alike; one warm-up plan per strategy is not timed.

``--ira`` adds single plans with uniform vs iterative risk allocation
(``δ_total = 0.05``) on seeded scenarios (1–3 pedestrians near the robot,
constant-velocity Gaussians, the same generator as the IRA tests): cost of
each, and IRA's time. ``worst m`` is the smallest chance-constraint margin
over the loop [m] (negative: some plan was returned with a violated constraint).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sqpnav import GaussianPrediction, MixturePrediction, Planner, PlannerConfig, PlanStatus
from sqpnav.iterative_risk import IterativeRiskAllocator
from sqpnav.prediction import maneuver_modes

DT, HORIZON = 0.1, 25
GOAL = np.array([8.0, 0.0])
TRACK_COV = np.diag([0.05**2, 0.05**2, 0.1**2, 0.1**2])
STRATEGIES = ("cv", "envelope", "modes", "budget")


def pedestrians(seed: int, M: int = 5) -> np.ndarray:
    """Seeded initial states (M, 4) of pedestrians crossing the corridor."""
    rng = np.random.default_rng(seed)
    side = rng.choice([-1.0, 1.0], M)
    x = rng.uniform(2.0, 7.0, M)
    y = side * rng.uniform(1.0, 3.0, M)
    vy = -side * rng.uniform(0.4, 0.9, M)
    vx = rng.uniform(-0.3, 0.3, M)
    return np.column_stack([x, y, vx, vy])


def mode_weights(seed: int, M: int = 5) -> np.ndarray:
    """Seeded per-pedestrian weights (M, 3) of keep going / turn left / turn right.

    ``π_straight ~ U(0.7, 0.9)``, the rest split between the turns by ``U(0, 1)``:
    some turn modes are light enough for the ``"budget"`` strategy to drop.
    """
    rng = np.random.default_rng(10_000 + seed)
    s = rng.uniform(0.7, 0.9, M)
    b = rng.uniform(0.0, 1.0, M)
    return np.column_stack([s, (1 - s) * b, (1 - s) * (1 - b)])


def predict(
    states: np.ndarray, strategy: str, weights: np.ndarray | None = None
) -> GaussianPrediction | MixturePrediction:
    """K = 3 maneuver mixture (or the CV Gaussian for ``"cv"``) of the current states."""
    M = states.shape[0]
    covs = np.tile(TRACK_COV, (M, 1, 1))
    if strategy == "cv":
        return GaussianPrediction.constant_velocity(
            states, covs, np.full(M, 0.3), HORIZON, DT, q_pos=0.02, q_vel=0.05
        )
    return maneuver_modes(
        states,
        covs,
        np.full(M, 0.3),
        HORIZON,
        DT,
        modes=("straight", "left", "right"),
        weights=mode_weights(0, M) if weights is None else weights,
        turn_rate=0.5,
        turn_rate_std=0.1,
        q_pos=0.02,
        q_vel=0.05,
    )


@dataclass
class _Loop:
    """One strategy's closed loop and its measurements."""

    strategy: str
    planner: Planner
    x: np.ndarray
    peds: np.ndarray
    weights: np.ndarray
    times: list[float] = field(default_factory=list)
    iters: list[int] = field(default_factory=list)
    pred_ms: list[float] = field(default_factory=list)
    worst: list[float] = field(default_factory=list)
    statuses: Counter[str] = field(default_factory=Counter)
    rows: int = 0


def run_strategies(
    strategies: tuple[str, ...], solver: str, steps: int, seed: int
) -> list[dict[str, Any]]:
    """Closed loops of ``steps`` plans, one per strategy, run in lockstep.

    Step ``i`` of every strategy is timed back to back, so that a change of
    machine load during the run affects all strategies alike.
    """
    loops = []
    for strategy in strategies:
        cfg = PlannerConfig(
            horizon=HORIZON,
            dt=DT,
            solver=solver,
            delta=0.05,
            mixture_strategy="envelope" if strategy == "cv" else strategy,
        )
        planner = Planner(cfg)
        x, peds, w = np.array([0.0, 0.0, 0.0]), pedestrians(seed), mode_weights(seed)
        planner.plan(x, GOAL, predict(peds, strategy, w))  # warm-up (imports, first pattern)
        planner.reset()
        loops.append(_Loop(strategy, planner, x, peds, w))
    for _ in range(steps):
        for lp in loops:
            pred = predict(lp.peds, lp.strategy, lp.weights)
            t0 = time.perf_counter()
            res = lp.planner.plan(lp.x, GOAL, pred)
            lp.times.append((time.perf_counter() - t0) * 1e3)
            lp.pred_ms.append(res.timings.get("prediction", 0.0))
            lp.iters.append(res.iterations)
            lp.worst.append(res.min_margin)
            lp.statuses[res.status.value] += 1
            lp.rows = res.deltas.shape[1]
            lp.x = lp.planner.model.step(lp.x, res.control, DT)
            lp.peds = lp.peds.copy()
            lp.peds[:, :2] += DT * lp.peds[:, 2:]
    out = []
    for lp in loops:
        t = np.array(lp.times)
        out.append(
            {
                "strategy": lp.strategy,
                "solver": solver,
                "plans": steps,
                "median_ms": float(np.median(t)),
                "p95_ms": float(np.percentile(t, 95)),
                "max_ms": float(t.max()),
                "mean_ms": float(t.mean()),
                "constraints_ms_median": float(np.median(lp.pred_ms)),
                "rows": lp.rows,
                "mean_iterations": float(np.mean(lp.iters)),
                "worst_margin_m": float(np.min(lp.worst)),
                "statuses": dict(lp.statuses),
            }
        )
    return out


def run_ira(solver: str, seeds: range) -> dict[str, Any]:
    """Single plans, uniform vs IRA at δ_total = 0.05, on seeded CV scenarios."""
    delta_total = 0.05
    cfg = PlannerConfig(
        horizon=HORIZON,
        dt=DT,
        solver=solver,
        risk_allocation="uniform",
        delta_total=delta_total,
        split_obstacles=True,
    )
    cases: list[dict[str, Any]] = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        M = int(rng.integers(1, 4))
        states = np.column_stack(
            [
                rng.uniform(1.5, 5.0, M),
                rng.uniform(-2.0, 2.0, M),
                rng.uniform(-0.5, 0.5, M),
                rng.uniform(-0.7, 0.7, M),
            ]
        )
        pred = predict(states, "cv")
        x0 = np.array([0.0, 0.0, 0.0])
        uniform = Planner(cfg).plan(x0, GOAL, pred)
        t0 = time.perf_counter()
        out = IterativeRiskAllocator(Planner(cfg), delta_total).plan(x0, GOAL, pred)
        ms = (time.perf_counter() - t0) * 1e3
        cases.append(
            {
                "seed": seed,
                "uniform_status": uniform.status.value,
                "ira_status": out.result.status.value,
                "uniform_cost": uniform.cost,
                "ira_cost": out.result.cost,
                "ira_iterations": out.iterations,
                "ira_ms": ms,
                "ira_total_risk": float(out.deltas.sum()),
            }
        )
    both = [
        c
        for c in cases
        if c["uniform_status"] == PlanStatus.SOLVED.value
        and c["ira_status"] == PlanStatus.SOLVED.value
    ]
    red = [1.0 - float(c["ira_cost"]) / float(c["uniform_cost"]) for c in both]
    return {
        "delta_total": delta_total,
        "cases": cases,
        "solved_both": len(both),
        "median_cost_reduction": float(np.median(red)) if red else None,
        "max_cost_reduction": float(np.max(red)) if red else None,
        "median_ira_ms": float(np.median([c["ira_ms"] for c in cases])),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", default="clarabel")
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--json", default=None, help="write the results to this JSON file")
    parser.add_argument("--ira", action="store_true", help="also compare IRA with uniform")
    parser.add_argument("--ira-cases", type=int, default=10)
    args = parser.parse_args(argv)

    results = run_strategies(STRATEGIES, args.solver, args.steps, args.seed)
    print(
        f"M=5 obstacles x K=3 modes, N={HORIZON}, solver={args.solver}, "
        f"{args.steps} closed-loop plans per strategy"
    )
    print(
        f"{'strategy':9s} {'rows':>4s} {'median':>8s} {'p95':>8s} {'max':>8s} "
        f"{'constr.':>8s} {'iters':>5s} {'worst m':>9s}  statuses"
    )
    for r in results:
        print(
            f"{r['strategy']:9s} {r['rows']:4d} {r['median_ms']:8.1f} {r['p95_ms']:8.1f} "
            f"{r['max_ms']:8.1f} {r['constraints_ms_median']:8.2f} {r['mean_iterations']:5.1f} "
            f"{r['worst_margin_m']:9.2e}  "
            f"{r['statuses']}"
        )
    out: dict[str, Any] = {
        "machine": {"python": platform.python_version(), "processor": platform.processor()},
        "config": {
            "M": 5,
            "K": 3,
            "horizon": HORIZON,
            "dt": DT,
            "delta": 0.05,
            "solver": args.solver,
            "steps": args.steps,
            "seed": args.seed,
        },
        "results": results,
    }
    if args.ira:
        ira = run_ira(args.solver, range(args.ira_cases))
        out["ira"] = ira
        print(
            f"IRA (δ_total={ira['delta_total']}, M=1..3, {args.ira_cases} seeded plans): "
            f"both solved {ira['solved_both']}, median cost reduction "
            f"{100 * (ira['median_cost_reduction'] or 0):.1f} %, max "
            f"{100 * (ira['max_cost_reduction'] or 0):.1f} %, median IRA time "
            f"{ira['median_ira_ms']:.0f} ms"
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
