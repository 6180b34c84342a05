"""A/B time of the solution verification and the command limits per plan (issue 16).

Run::

    python benchmarks/bench_verification_time.py [--N 25] [--M 10] [--steps 60]
        [--solvers piqp,osqp] [--modes rti,sqp] [--json out.json]

The benchmark's seeded crossing crowd (``sqpnav.bench.plan``: ``M`` people,
goal 7 m ahead, dt = 0.1 s). Two planners with the same configuration plan
every step from the same state, in alternating order: A as shipped, B with
the verification switched off (the backend's result used as it is, no
residual check, no projection onto the limits). The robot follows A. Per
plan: A's and B's wall and CPU time, and A's own ``timings["verify"] +
timings["limits"]`` (the checks' time inside the plan). Reported are medians,
the checks' share of A's plan time, the same checks timed again in
isolation on the recorded QPs (CPU, best of 5 × 20: less sensitive to the load)
against A's median CPU time per plan, the paired A − B difference, the largest
difference between A's and B's controls (0: the verification changed no
plan) and the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

import sqpnav.planner.planner as planner_module
from sqpnav import Planner, PlannerConfig
from sqpnav.bench.plan import DT, GOAL, MODES, crossing_crowd
from sqpnav.models import Unicycle
from sqpnav.planner.solve import GuardedBackend, verification_tolerance
from sqpnav.prediction import GaussianPrediction
from sqpnav.solvers import QPResult

TRACK_COVARIANCE = np.diag([0.15**2, 0.15**2, 0.3**2, 0.3**2])


class _Recording:
    """Wraps A's backend and keeps every (qp, result) of the current plan."""

    def __init__(self, inner) -> None:  # type: ignore[no-untyped-def]
        self.inner, self.name, self.persistent = inner, inner.name, inner.persistent
        self.calls: list = []

    def solve(self, qp, warm=None):  # type: ignore[no-untyped-def]
        res = self.inner.solve(qp, warm)
        self.calls.append((qp, res))
        return res

    def reset(self) -> None:
        self.inner.reset()


def _check_cost_ms(calls: list, controls: np.ndarray, u_prev: np.ndarray, planner) -> float:
    """CPU time [ms] of the checks of one plan, timed again in isolation (best of 5 × 20)."""
    tol = verification_tolerance(planner.config)
    limits = planner._limits

    def once() -> None:
        for qp, res in calls:
            res.verify(qp, tol)
        limits.within(controls, u_prev)

    best = np.inf
    for _ in range(5):
        t0 = time.process_time()
        for _ in range(20):
            once()
        best = min(best, (time.process_time() - t0) / 20)
    return best * 1e3


class _Unchecked(GuardedBackend):
    """The guard without the verification: exceptions become a status, results pass as they are."""

    def solve(self, qp, warm=None):  # type: ignore[no-untyped-def]
        try:
            return self.backend.solve(qp, warm)  # type: ignore[attr-defined]
        except Exception as exc:
            self.reset()
            return QPResult.crashed(self.name, exc)


def _prediction(people: np.ndarray, N: int) -> GaussianPrediction:
    M = people.shape[0]
    return GaussianPrediction.constant_velocity(
        people, np.broadcast_to(TRACK_COVARIANCE, (M, 4, 4)), np.full(M, 0.3), N, DT, 0.05, 0.05
    )


def _timed(planner: Planner, x: np.ndarray, pred: GaussianPrediction, checked: bool):
    if not checked:
        planner_module.GuardedBackend = _Unchecked  # type: ignore[misc]
        planner_module.enforce_limits = lambda result, *args: result  # type: ignore[assignment]
    try:
        w0, c0 = time.perf_counter(), time.process_time()
        res = planner.plan(x, GOAL, pred)
        return res, (time.perf_counter() - w0) * 1e3, (time.process_time() - c0) * 1e3
    finally:
        planner_module.GuardedBackend = GuardedBackend  # type: ignore[misc]
        planner_module.enforce_limits = _ENFORCE  # type: ignore[assignment]


_ENFORCE = planner_module.enforce_limits


def run(solver: str, mode: str, N: int, M: int, steps: int) -> dict:
    """One A/B closed loop of ``steps`` plans; medians and the checks' share."""
    cfg = PlannerConfig(
        solver=solver, horizon=N, dt=DT, max_iterations=MODES[mode], max_obstacles=M
    )
    a, b = Planner(cfg), Planner(cfg)
    rec = _Recording(a.backend)
    a.backend = rec
    people = crossing_crowd(M, seed=0)
    x = np.zeros(3)
    model = Unicycle()
    wall_a, wall_b, cpu_a, cpu_b, checks, isolated, diff = [], [], [], [], [], [], 0.0
    for k in range(steps):
        pred = _prediction(people, N)
        order = (True, False) if k % 2 == 0 else (False, True)
        out = {}
        rec.calls = []
        u_prev = a.memory().previous_control
        for checked in order:
            out[checked] = _timed(a if checked else b, x, pred, checked)
        ra, wa, ca = out[True]
        rb, wb, cb = out[False]
        wall_a.append(wa)
        wall_b.append(wb)
        cpu_a.append(ca)
        cpu_b.append(cb)
        checks.append(ra.timings["verify"] + ra.timings["limits"])
        isolated.append(_check_cost_ms(rec.calls, ra.controls, u_prev, a))
        diff = max(diff, float(np.abs(ra.controls - rb.controls).max()))
        x = model.step(x, ra.control, DT)
        people[:, :2] += DT * people[:, 2:]
    med = np.median
    return {
        "solver": solver,
        "mode": mode,
        "N": N,
        "M": M,
        "steps": steps,
        "plan_ms_A": float(med(wall_a)),
        "plan_ms_B": float(med(wall_b)),
        "cpu_ms_A": float(med(cpu_a)),
        "cpu_ms_B": float(med(cpu_b)),
        "paired_diff_ms": float(med(np.array(wall_a) - np.array(wall_b))),
        "checks_ms": float(med(checks)),
        "checks_share": float(med(np.array(checks) / np.array(wall_a))),
        "checks_cpu_ms": float(med(isolated)),
        "checks_cpu_share": float(med(isolated) / med(cpu_a)),
        "max_control_diff": diff,
        "load": os.getloadavg()[0],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--N", type=int, default=25)
    ap.add_argument("--M", type=int, default=10)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--solvers", default="piqp")
    ap.add_argument("--modes", default="rti")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows = [
        run(s, m, args.N, args.M, args.steps)
        for s in args.solvers.split(",")
        for m in args.modes.split(",")
    ]
    print(
        "| solver | mode | plan A [ms] | plan B [ms] | CPU A / B [ms] | A − B [ms] "
        "| checks [ms] | checks / plan | checks CPU [ms] | / CPU plan | max Δu | load |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['solver']} | {r['mode']} | {r['plan_ms_A']:.3f} | {r['plan_ms_B']:.3f} "
            f"| {r['cpu_ms_A']:.3f} / {r['cpu_ms_B']:.3f} | {r['paired_diff_ms']:+.3f} "
            f"| {r['checks_ms']:.3f} | {r['checks_share']:.1%} | {r['checks_cpu_ms']:.3f} "
            f"| {r['checks_cpu_share']:.1%} | {r['max_control_diff']:.1e} "
            f"| {r['load']:.1f} |"
        )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
