"""The deadline case of issue 13 over several crowds: goal distance, clearance, p99 per solver.

Runs :func:`sqpnav.bench.plan.time_closed_loop` with the case of
``sqpnav bench plan --mode sqp --time-budget 20 --q-vel 0.2 --goal-distance 12
--steps 150`` (N = 25, M = 10 crossing people, SQP, a 20 ms budget per plan) for
every solver, crowd seed and round, and prints one line each: the robot's distance
to the goal after the last step [m], the step it first came within its radius of
the goal, the p99 wall and process-CPU time per plan [ms], the smallest clearance
to a person [m] and the plans' statuses::

    python benchmarks/bench_deadline_seeds.py --solvers osqp,piqp,clarabel --seeds 0,2,4,1
    python benchmarks/bench_deadline_seeds.py --solvers osqp --seeds 0 --rounds 3

Seed 0 is the issue's crowd. The outcome depends on the machine's timing (a wall-time
budget decides which solves and starts fit): report the load beside it, and for an
A/B of two trees run this with ``PYTHONPATH=<tree>`` for each, alternating.
"""

from __future__ import annotations

import argparse
import os

from sqpnav.bench.plan import time_closed_loop
from sqpnav.config import PlannerConfig
from sqpnav.errors import SqpnavError


def run_case(
    solver: str, seed: int, goal_distance: float, steps: int, budget_ms: float
) -> dict[str, object]:
    """One closed loop of the deadline case (see the module docstring)."""
    r = time_closed_loop(
        25,
        10,
        steps,
        10,
        solver=solver,
        seed=seed,
        goal_distance=goal_distance,
        q_vel=0.2,
        base=PlannerConfig(time_budget_ms=budget_ms),
    )
    return {
        "goal_distance": r["goal_distance"],
        "arrival_step": r["arrival_step"],
        "plan_p99_ms": r["plan_p99_ms"],
        "plan_cpu_p99_ms": r["plan_cpu_p99_ms"],
        "min_clearance": r["min_clearance"],
        "statuses": r["statuses"],
    }


def _ints(text: str) -> list[int] | None:
    """Comma-separated integers, ``None`` when one is not an integer."""
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        return None


def main(argv: list[str] | None = None) -> None:
    """Command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--solvers", default="osqp,piqp,clarabel", help="comma-separated backends")
    ap.add_argument("--seeds", default="0,1,2", help="comma-separated crowd seeds, 0..2**31-1")
    ap.add_argument("--goal-distance", type=float, default=12.0, help="[m], 1..100")
    ap.add_argument("--steps", type=int, default=150, help="closed-loop steps, 1..10000")
    ap.add_argument("--budget", type=float, default=20.0, help="time budget per plan [ms], 1..1000")
    ap.add_argument("--rounds", type=int, default=1, help="runs of every case, 1..20")
    a = ap.parse_args(argv)
    seeds = _ints(a.seeds)
    if not seeds or any(not 0 <= s < 2**31 for s in seeds):  # (None: not integers)
        ap.error(f"--seeds must be integers in 0..2**31-1, got {a.seeds!r}")
    if not 1.0 <= a.goal_distance <= 100.0 or not 1 <= a.steps <= 10_000:
        ap.error("--goal-distance must be in 1..100 and --steps in 1..10000")
    if not 1.0 <= a.budget <= 1000.0 or not 1 <= a.rounds <= 20:
        ap.error("--budget must be in 1..1000 and --rounds in 1..20")
    solvers = [s.strip() for s in a.solvers.split(",") if s.strip()]
    if not solvers:
        ap.error("--solvers must name at least one backend")
    for rnd in range(1, a.rounds + 1):
        for seed in seeds:
            for solver in solvers:
                load = " ".join(f"{v:.2f}" for v in os.getloadavg())
                try:
                    r = run_case(solver, seed, a.goal_distance, a.steps, a.budget)
                except SqpnavError as exc:  # e.g. an unknown or missing solver
                    ap.error(str(exc))
                print(
                    f"round {rnd} seed {seed} {solver:9s} goal {r['goal_distance']:.2f} m, "
                    f"arrival {r['arrival_step']}, p99 {r['plan_p99_ms']:.1f} ms "
                    f"(CPU {r['plan_cpu_p99_ms']:.1f}), clearance {r['min_clearance']:.2f} m, "
                    f"load {load}, {r['statuses']}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
