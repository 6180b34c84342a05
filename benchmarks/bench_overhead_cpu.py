"""CPU time of the planner's Python around the QP solve, robust to a loaded machine.

Runs ``--steps`` closed-loop steps of the ``sqpnav bench plan`` crowd (N = 25,
M = 10 crossing people, PIQP, goal 7 m ahead, no time budget) and measures with
``time.thread_time`` both ``Planner.plan`` and the backend's ``solve`` (value
update + solve) of every step, so that time spent waiting for a core counts in
neither; and PIQP's own calls (``SparseSolver.update`` and ``solve``: the
compiled solver alone, without the session's Python: its checks of the QP and
the conversion of the result). Prints the medians: plan CPU, solver CPU, their
ratio, their difference, PIQP's own CPU and the plan's ratio to it (and the
plan's median wall time, ``plan_wall_ms``, which a loaded machine inflates), the
plan's p95 / median, and the ratios and difference over the steps before the
robot reached its goal (``travel_*``: the rest are plans at rest on the goal,
whose QPs are easier)::

    python benchmarks/bench_overhead_cpu.py --steps 200
    python benchmarks/bench_overhead_cpu.py --steps 150 --map   # with the static map
    python benchmarks/bench_overhead_cpu.py --steps 200 --ab 3  # numpy path vs kernels

``--ab R`` runs R rounds of the numpy path (``sqpnav.kernels.ENABLED`` off), the
compiled kernels without the fused pass of the default configuration (``kernels``:
``QPBuilder.default_fill`` off, the term-by-term build) and with it (``fused``),
alternating in one process, one line per run.

``--cold R`` measures what PIQP's solve does to the Python after it: R solves of one
QP of the loop, each followed by the same Python work (the session's checks of the QP,
the conversion of PIQP's result, the verification of the solution) timed right after
the solve and again when repeated at once (medians [µs])::

    python benchmarks/bench_overhead_cpu.py --cold 300

For an A/B of two trees, run it with ``PYTHONPATH=<tree>`` for each, alternating.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import piqp

import sqpnav.solvers.piqp_ as piqp_session
from sqpnav import kernels
from sqpnav.bench import plan as bench
from sqpnav.config import PlannerConfig
from sqpnav.models import Unicycle
from sqpnav.planner import Planner


class _TimedPiqp(piqp.SparseSolver):  # type: ignore[misc]
    """PIQP's solver with the CPU time of its ``update`` and ``solve`` calls summed."""

    spent = 0.0

    def update(self, *args, **kwargs):  # type: ignore[no-untyped-def]
        c0 = time.thread_time()
        out = super().update(*args, **kwargs)
        _TimedPiqp.spent += time.thread_time() - c0
        return out

    def solve(self):  # type: ignore[no-untyped-def]
        c0 = time.thread_time()
        out = super().solve()
        _TimedPiqp.spent += time.thread_time() - c0
        return out


class _TimedModule:
    """``piqp`` as the session sees it, with the timed solver class."""

    def __getattr__(self, name: str) -> object:
        return _TimedPiqp if name == "SparseSolver" else getattr(piqp, name)


def run(steps: int, iterations: int, static_map: bool, fused: bool = True) -> dict[str, float]:
    """Medians over ``steps`` closed-loop steps (see the module docstring) [ms].

    ``fused=False`` plans without the compiled passes of the default configuration
    (``QPBuilder.default_fill``: the term-by-term build instead).
    """
    cfg = PlannerConfig().replace(
        horizon=25, dt=0.1, max_iterations=iterations, max_obstacles=10, time_budget_ms=None
    )
    piqp_session.piqp = _TimedModule()  # type: ignore[assignment]
    planner = Planner(cfg, static_map=bench.bench_map() if static_map else None)
    if not fused:
        assert planner._builder is not None
        planner._builder.default_fill = None
    solve = planner.backend.solve
    spent: list[float] = []

    def timed(qp, warm=None):  # type: ignore[no-untyped-def]
        c0 = time.thread_time()
        res = solve(qp, warm)
        spent.append(time.thread_time() - c0)
        return res

    planner.backend.solve = timed  # type: ignore[method-assign]
    people = bench.crossing_crowd(10, seed=0)
    x, model = np.zeros(3), Unicycle()
    plan_ms, solver_ms, qp_ms, wall_ms = [], [], [], []
    arrival = steps
    for k in range(steps):
        pred = bench._prediction(people, 25)
        spent.clear()
        _TimedPiqp.spent = 0.0
        w0, c0 = time.perf_counter(), time.thread_time()
        res = planner.plan(x, (7.0, 0.0), pred)
        plan_ms.append((time.thread_time() - c0) * 1e3)
        wall_ms.append((time.perf_counter() - w0) * 1e3)
        solver_ms.append(sum(spent) * 1e3)
        qp_ms.append(_TimedPiqp.spent * 1e3)
        x = model.step(x, res.control, 0.1)
        if arrival == steps and np.hypot(x[0] - 7.0, x[1]) <= cfg.robot_radius:
            arrival = k + 1
        people[:, :2] += 0.1 * people[:, 2:]
    piqp_session.piqp = piqp
    p, s, q = np.array(plan_ms), np.array(solver_ms), np.array(qp_ms)
    t = slice(0, arrival)  # the steps before the robot reached its goal
    return {
        "plan_cpu_ms": float(np.median(p)),
        "plan_wall_ms": float(np.median(wall_ms)),
        "solver_cpu_ms": float(np.median(s)),
        "ratio": float(np.median(p / np.maximum(s, 1e-9))),
        "overhead_ms": float(np.median(p - s)),
        "piqp_cpu_ms": float(np.median(q)),
        "ratio_to_piqp": float(np.median(p / np.maximum(q, 1e-9))),
        "p95_over_median": float(np.percentile(p, 95) / np.median(p)),
        "travel_steps": float(arrival),
        "travel_ratio": float(np.median(p[t] / np.maximum(s[t], 1e-9))),
        "travel_ratio_to_piqp": float(np.median(p[t] / np.maximum(q[t], 1e-9))),
        "travel_overhead_ms": float(np.median(p[t] - s[t])),
    }


def cold_cache(solves: int) -> dict[str, float]:
    """The same Python work right after a PIQP solve and repeated at once [µs] (medians)."""
    from sqpnav.solvers.base import check_qp
    from sqpnav.solvers.verification import checked_objective

    cfg = PlannerConfig().replace(
        horizon=25, dt=0.1, max_iterations=1, max_obstacles=10, time_budget_ms=None
    )
    planner = Planner(cfg)
    people = bench.crossing_crowd(10, seed=0)
    x, model = np.zeros(3), Unicycle()
    for _ in range(30):  # travelling, among the people
        res = planner.plan(x, (7.0, 0.0), bench._prediction(people, 25))
        x = model.step(x, res.control, 0.1)
        people[:, :2] += 0.1 * people[:, 2:]
    qp, session = res.qp, planner.backend
    assert qp is not None
    session.solve(qp)
    solver = session._solver
    values = {"c": qp.q, "A": qp.A, "b": qp.b, "G": qp.C, "h_l": qp.c_lower, "h_u": qp.c_upper}

    def work() -> None:
        check_qp(qp)
        session._structure.matches(qp)
        out = solver.result
        z = np.array(out.x, dtype=np.float64)
        np.array(out.z_u, dtype=np.float64) - np.array(out.z_l, dtype=np.float64)
        checked_objective(qp, z, 1e-3)

    cold, warm, solve = [], [], []
    for _ in range(solves):
        solver.update(**values)
        c0 = time.thread_time()
        solver.solve()
        solve.append(time.thread_time() - c0)
        t0 = time.perf_counter()
        work()
        t1 = time.perf_counter()
        work()
        t2 = time.perf_counter()
        cold.append(t1 - t0)
        warm.append(t2 - t1)
    c, w = float(np.median(cold)) * 1e6, float(np.median(warm)) * 1e6
    return {"after_solve_us": c, "repeated_us": w, "ratio": c / w,
            "piqp_solve_ms": float(np.median(solve)) * 1e3}  # fmt: skip


def main(argv: list[str] | None = None) -> None:
    """Command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=200, help="closed-loop steps, 1..100000")
    ap.add_argument("--iterations", type=int, default=1, help="max SQP iterations, 1..100 (1: RTI)")
    ap.add_argument("--map", action="store_true", help="plan with bench_map() (static term)")
    ap.add_argument(
        "--ab", type=int, default=0, help="rounds of numpy path vs kernels, alternating, 0..20"
    )
    ap.add_argument(
        "--cold",
        type=int,
        default=0,
        help="solves of the cold-cache measurement, 0..100000 (0: the loop instead)",
    )
    a = ap.parse_args(argv)
    if not 1 <= a.steps <= 100_000 or not 1 <= a.iterations <= 100 or not 0 <= a.ab <= 20:
        ap.error("--steps must be in 1..100000, --iterations in 1..100 and --ab in 0..20")
    if not 0 <= a.cold <= 100_000:
        ap.error("--cold must be in 0..100000")
    if a.cold:
        out = cold_cache(a.cold)
        print(" ".join(f"{k} {v:.3f}" for k, v in out.items()))
        return
    run(10, a.iterations, a.map)  # warm-up: imports, first setups
    if not a.ab:
        out = run(a.steps, a.iterations, a.map)
        print(" ".join(f"{k} {v:.3f}" for k, v in out.items()))
        return
    enabled = kernels.ENABLED
    try:
        arms = [("numpy", False, False), ("kernels", True, False), ("fused", True, True)]
        for _ in range(a.ab):
            for name, on, fused in arms:
                if on and not enabled:
                    continue
                kernels.ENABLED = on
                out = run(a.steps, a.iterations, a.map, fused)
                print(name, f"load {os.getloadavg()[0]:.2f}",
                      " ".join(f"{k} {v:.3f}" for k, v in out.items()))  # fmt: skip
    finally:
        kernels.ENABLED = enabled


if __name__ == "__main__":
    main()
