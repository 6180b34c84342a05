"""Median planning time per solver, closed loop, N=25: corridor scenario (M=2) and M=10.

Usage::

    python benchmarks/bench_plan_per_solver.py [--solvers piqp,clarabel,osqp,proxqp] [--json PATH]

The M=2 run is the scenario of ``sqpnav demo``. The M=10 run adds eight
more pedestrians crossing the corridor at seeded positions and speeds. Each
solver runs the same closed loop; the table gives median / p95 / max
milliseconds per ``Planner.plan`` call, the mean SQP iterations and the
status counts. All figures come from the same run on the same machine.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from sqpnav import GaussianPrediction, Planner, PlannerConfig
from sqpnav.demo import DEMO_PEDESTRIANS, DEMO_TRACK_COV
from sqpnav.models import Unicycle


def crowd(m: int, seed: int = 7) -> np.ndarray:
    """Pedestrian states (m, 4): ``sqpnav demo``'s two plus m − 2 seeded crossers."""
    rng = np.random.default_rng(seed)
    extra = m - 2
    xs = rng.uniform(1.5, 7.0, extra)
    side = rng.choice([-1.0, 1.0], extra)
    ys = side * rng.uniform(1.5, 4.0, extra)
    vy = -side * rng.uniform(0.4, 1.0, extra)
    vx = rng.normal(0.0, 0.15, extra)
    return np.vstack([DEMO_PEDESTRIANS, np.column_stack([xs, ys, vx, vy])])


def closed_loop(solver: str, m: int, steps: int = 90) -> dict:
    cfg = PlannerConfig(solver=solver)
    planner = Planner(cfg)
    model = Unicycle()
    peds = crowd(m) if m > 2 else DEMO_PEDESTRIANS.copy()
    radii = np.full(m, 0.35)
    x = np.zeros(3)
    ms, iters, statuses = [], [], {}
    for _ in range(steps):
        pred = GaussianPrediction.constant_velocity(
            peds, np.stack([DEMO_TRACK_COV] * m), radii, cfg.horizon, cfg.dt, 0.05, 0.05
        )
        t0 = time.perf_counter()
        res = planner.plan(x, np.array([6.0, 0.0]), pred)
        ms.append((time.perf_counter() - t0) * 1e3)
        iters.append(res.iterations)
        statuses[res.status.value] = statuses.get(res.status.value, 0) + 1
        x = model.step(x, res.control, cfg.dt)
        peds = peds.copy()
        peds[:, :2] += cfg.dt * peds[:, 2:]
        if np.linalg.norm(x[:2] - [6.0, 0.0]) < 0.1:
            break
    a = np.asarray(ms)
    return {
        "solver": solver,
        "obstacles": m,
        "backend": type(planner.backend).__name__,
        "steps": len(ms),
        "median_ms": float(np.median(a)),
        "p95_ms": float(np.percentile(a, 95)),
        "max_ms": float(a.max()),
        "mean_iterations": float(np.mean(iters)),
        "statuses": statuses,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--solvers", default="piqp,clarabel,osqp,proxqp")
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()
    rows = [closed_loop(s, m) for m in (2, 10) for s in args.solvers.split(",")]
    print(
        f"{'solver':>9} {'M':>3} {'backend':>18} {'steps':>5} {'median':>8} {'p95':>8} "
        f"{'max':>8} {'iters':>6}  statuses"
    )
    for r in rows:
        print(
            f"{r['solver']:>9} {r['obstacles']:>3} {r['backend']:>18} {r['steps']:>5} "
            f"{r['median_ms']:8.2f} {r['p95_ms']:8.2f} {r['max_ms']:8.1f} "
            f"{r['mean_iterations']:6.2f}  {r['statuses']}"
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=2)


if __name__ == "__main__":
    main()
