"""Planner timing benchmark (issue 4): RTI step, converged SQP, scaling in N·M, sampling ratio.

Run::

    python benchmarks/bench_planner.py [--solver piqp|osqp|clarabel|proxqp] [--preset default]
        [--steps 60] [--scaling-steps 5] [--repeats 3] [--json out.json]

All figures are medians over closed-loop steps of a seeded crossing crowd
(``M`` people, the robot driving to a goal 7 m ahead). "solver" is the time
the solver backend reports for the QP solves of the same planning step
(value update + solve in the session), measured in the same run, so
``plan / solver`` is the Python overhead factor.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from sqpnav import GaussianPrediction
from sqpnav.config import PlannerConfig
from sqpnav.models import Unicycle
from sqpnav.planner import Planner

DT = 0.1
P0 = np.diag([0.15**2, 0.15**2, 0.3**2, 0.3**2])


#: people per m² of the default crowd box (10 people in 4.5 m × 5 m)
BOX_DENSITY = 10 / 22.5


def crowd(M: int, seed: int = 0, density: float | None = None) -> np.ndarray:
    """Initial CV states (M, 4) of a crowd crossing the robot's way [m, m/s].

    ``density=None``: the fixed box x ∈ [1.5, 6], y ∈ [−2.5, 2.5] (denser with
    ``M``); else the box grows along x to hold ``M`` people at ``density`` [1/m²].
    """
    rng = np.random.default_rng(seed)
    x_hi = 6.0 if density is None else 1.5 + M / density / 5.0
    return np.column_stack(
        [
            rng.uniform(1.5, x_hi, M),
            rng.uniform(-2.5, 2.5, M),
            rng.normal(0.0, 0.3, M),
            rng.choice([-1.0, 1.0], M) * rng.uniform(0.3, 0.8, M),
        ]
    )


def closed_loop(
    N: int,
    M: int,
    steps: int,
    max_iterations: int,
    preset: str,
    solver: str = "piqp",
    density: float | None = None,
    prune: bool = True,
) -> dict:
    """Per-step wall time of ``Planner.plan`` (prediction included) and its solver time."""
    cfg = PlannerConfig(
        solver=solver,
        horizon=N,
        max_iterations=max_iterations,
        tolerance=preset,
        max_obstacles=M,
        prune_unreachable=prune,
    )
    planner = Planner(cfg)
    solve = planner.backend.solve
    step_solver: list[float] = []
    iters: list[tuple] = []

    def timed(qp, warm=None):  # type: ignore[no-untyped-def]
        r = solve(qp, warm)
        step_solver.append(r.setup_ms + r.solve_ms)
        iters.append((qp, warm, r.iterations))
        return r

    planner.backend.solve = timed  # type: ignore[method-assign]
    ped = crowd(M, density=density)
    x = np.zeros(3)
    model = Unicycle()
    total, solver_ms, n_qp, n_it = [], [], [], []
    for _ in range(steps):
        step_solver.clear()
        first = len(iters)
        t0 = time.perf_counter()
        pred = GaussianPrediction.constant_velocity(
            ped, [P0] * M, [0.3] * M, N, DT, q_pos=0.05, q_vel=0.05
        )
        r = planner.plan(x, [7.0, 0.0], pred)
        total.append((time.perf_counter() - t0) * 1e3)
        solver_ms.append(sum(step_solver))
        n_qp.append(len(step_solver))
        n_it.append(sum(c[2] for c in iters[first:]))
        x = model.step(x, r.control, DT)
        ped[:, :2] += DT * ped[:, 2:]
    tot, sol = np.array(total), np.array(solver_ms)
    return {
        "N": N,
        "M": M,
        "plan_ms": float(np.median(tot)),
        "solver_ms": float(np.median(sol)),
        "overhead_ratio": float(np.median(tot / np.maximum(sol, 1e-9))),
        "qps_per_step": float(np.median(n_qp)),
        "solver_ms_per_qp": float(np.median(sol / np.maximum(np.array(n_qp), 1))),
        "iterations_per_qp": float(np.median(np.array(n_it) / np.maximum(np.array(n_qp), 1))),
        "solver_ms_per_iteration": float(np.median(sol / np.maximum(np.array(n_it), 1))),
        "calls": iters,
    }


def median_run(
    N: int, M: int, steps: int, max_iterations: int, preset: str, solver: str, repeats: int
) -> dict:
    """:func:`closed_loop` ``repeats`` times; the run with the median plan time (all kept)."""
    runs = [closed_loop(N, M, steps, max_iterations, preset, solver) for _ in range(repeats)]
    runs.sort(key=lambda r: r["plan_ms"])
    out = runs[len(runs) // 2]
    out["plan_ms_runs"] = [r["plan_ms"] for r in runs]
    return out


def scaling_table(steps: int, preset: str, solver: str, density: float | None, prune: bool) -> dict:
    """RTI closed loops for (N, M) ∈ {25, 50, 100} × {5, 10, 20, 40} and fitted exponents."""
    rows = []
    for N in (25, 50, 100):
        for M in (5, 10, 20, 40):
            r = closed_loop(N, M, steps, 1, preset, solver, density, prune)
            r.pop("calls")
            rows.append(r)
    x = np.log([r["N"] * r["M"] for r in rows])

    def fit(key: str) -> float:
        return float(np.polyfit(x, np.log([r[key] for r in rows]), 1)[0])

    return {
        "rows": rows,
        "exponent": fit("plan_ms"),
        "exponent_solver": fit("solver_ms"),
        "exponent_per_qp": fit("solver_ms_per_qp"),
        "exponent_per_iteration": fit("solver_ms_per_iteration"),
    }


def print_table(table: dict, title: str) -> None:
    """The scaling rows and exponents of :func:`scaling_table`."""
    print(f"\nscaling, {title}")
    print(
        "  N   M    N·M   RTI plan [ms]  solver [ms]  plan/solver  QPs/step  ms/QP  "
        "iter/QP  ms/iter"
    )
    for r in table["rows"]:
        print(
            f"{r['N']:3d} {r['M']:3d} {r['N'] * r['M']:6d} {r['plan_ms']:14.3f} "
            f"{r['solver_ms']:12.3f} {r['overhead_ratio']:12.2f} {r['qps_per_step']:9.0f} "
            f"{r['solver_ms_per_qp']:6.3f} {r['iterations_per_qp']:8.1f} "
            f"{r['solver_ms_per_iteration']:8.4f}"
        )
    print(
        f"fitted exponent of RTI time vs N·M: {table['exponent']:.2f} (solver alone: "
        f"{table['exponent_solver']:.2f}, solver per QP: {table['exponent_per_qp']:.2f}, "
        f"solver per iteration: {table['exponent_per_iteration']:.2f}; a step with a "
        "violated plan also solves the multistart QPs)"
    )


def warm_vs_cold(calls: list[tuple], preset: str) -> dict:
    """Median OSQP iterations on the recorded (qp, warm) sequence, warm vs cold."""
    from sqpnav.solvers import OsqpSession

    out = {}
    for mode in ("cold", "warm"):
        s = OsqpSession(preset)
        its = [s.solve(qp, w if mode == "warm" else None).iterations for qp, w, _ in calls if w]
        out[mode] = float(np.median(its))
    return out


def sampling_time(N: int, M: int, steps: int) -> tuple[float, str]:
    """Median plan time of the seed's sampling planner on the same crowd [ms]."""
    try:
        from sqpnav.baselines.sampling import SamplingConfig, SeedSamplingPlanner
    except ImportError:  # pragma: no cover - the vectorized baseline is there
        return float("nan"), "missing"
    planner = SeedSamplingPlanner(SamplingConfig(horizon=N, dt=DT))
    ped = crowd(M)
    x = np.zeros(3)
    ts = []
    for _ in range(steps):
        pred = GaussianPrediction.constant_velocity(
            ped, [P0] * M, [0.3] * M, N, DT, q_pos=0.05, q_vel=0.05
        )
        t0 = time.perf_counter()
        r = planner.plan(x, [7.0, 0.0], pred)
        ts.append((time.perf_counter() - t0) * 1e3)
        x = Unicycle().step(x, r.control, DT)
        ped[:, :2] += DT * ped[:, 2:]
    return float(np.median(ts)), "sqpnav.baselines.sampling (vectorized)"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preset", default="default", choices=("low", "default", "high"))
    ap.add_argument(
        "--solver", default=PlannerConfig().solver, help="planner solver (default: the planner's)"
    )
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--scaling-steps", type=int, default=8)
    ap.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="closed-loop runs of the RTI and SQP measurements; the run with the median "
        "plan time is reported (this VM has noisy neighbours)",
    )
    ap.add_argument("--json", dest="json_path")
    args = ap.parse_args()

    rti = median_run(25, 10, args.steps, 1, args.preset, args.solver, args.repeats)
    sqp = median_run(25, 10, args.steps, 10, args.preset, args.solver, args.repeats)
    wc = warm_vs_cold(sqp["calls"], args.preset)
    samp_ms, samp_impl = sampling_time(25, 10, min(args.steps, 20))
    tables = {
        "box": scaling_table(args.scaling_steps, args.preset, args.solver, None, True),
        "constant_density": scaling_table(
            args.scaling_steps, args.preset, args.solver, BOX_DENSITY, False
        ),
    }

    print(f"solver {args.solver}, preset {args.preset}, N=25 M=10, {args.steps} closed-loop steps")
    print(
        f"RTI step (max_iterations=1): plan {rti['plan_ms']:.3f} ms median "
        f"(runs: {', '.join(f'{v:.3f}' for v in rti['plan_ms_runs'])}), solver "
        f"{rti['solver_ms']:.3f} ms, plan/solver {rti['overhead_ratio']:.2f} "
        f"({rti['qps_per_step']:.0f} QP/step)"
    )
    print(
        f"converged SQP plan: {sqp['plan_ms']:.3f} ms median "
        f"(runs: {', '.join(f'{v:.3f}' for v in sqp['plan_ms_runs'])}), solver "
        f"{sqp['solver_ms']:.3f} ms, "
        f"plan/solver {sqp['overhead_ratio']:.2f} ({sqp['qps_per_step']:.0f} QP/step)"
    )
    print(
        f"OSQP iterations on the SQP run's QP sequence: "
        f"warm {wc['warm']:.0f}, cold {wc['cold']:.0f}"
    )
    print(
        f"sampling planner ({samp_impl}): {samp_ms:.3f} ms median; "
        f"ratio sampling / RTI = {samp_ms / rti['plan_ms']:.2f}, "
        f"sampling / SQP = {samp_ms / sqp['plan_ms']:.2f}"
    )
    print_table(
        tables["box"],
        "fixed 4.5 m x 5 m crowd box (denser with M), pruning on: the planner as used",
    )
    print_table(
        tables["constant_density"],
        f"constant density {BOX_DENSITY:.3f} /m² (box grows with M), pruning off: every "
        "obstacle in the QP, difficulty held fixed",
    )
    if args.json_path:
        rti.pop("calls")
        sqp.pop("calls")
        doc = {
            "solver": args.solver,
            "preset": args.preset,
            "rti": rti,
            "sqp": sqp,
            "warm_vs_cold_iterations": wc,
            "sampling_ms": samp_ms,
            "sampling_impl": samp_impl,
            "scaling": tables,
        }
        with open(args.json_path, "w") as fh:
            json.dump(doc, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
