"""Planner timing benchmark (issue 4): RTI step, converged SQP, scaling in N·M, sampling ratio.

Run::

    python benchmarks/bench_planner.py [--solver piqp|osqp|clarabel|proxqp] [--preset default]
        [--steps 60] [--scaling-steps 5] [--repeats 3] [--json out.json]
    python benchmarks/bench_planner.py --deadline [--solvers piqp,osqp,clarabel,proxqp]
        [--budget-ms 20] [--deadline-steps 150] [--json out.json]
    python benchmarks/bench_planner.py --discount-sweep

``--discount-sweep``: the deadline case's scene without a budget, crowd seeds 0-2,
``CostWeights.slack_discount`` 1, 0.9, 0.8, 0.7: the step at which the robot is
within 1 m of the goal, its distance at the end and the smallest clearance.

``--deadline`` runs only the deadline case of issue 13 (N = 25, M = 10, people's
velocity noise ``q_vel = 0.2``, goal 12 m ahead, ``time_budget_ms = 20``,
converged-SQP mode, 150 steps) for every solver, with and without the budget, in
one run: p50 / p95 / p99 wall time of ``plan()``, median and p99 CPU time of the
planning thread (wall above CPU is the machine's load), the steps the budget cut,
the statuses and the distance to the goal at the end.

All figures are medians over closed-loop steps of a seeded crossing crowd
(``M`` people, the robot driving to a goal 7 m ahead). "solver" is the time
the solver backend reports for the QP solves of the same planning step
(value update + solve in the session), measured in the same run, so
``plan / solver`` is the Python overhead factor. The RTI step is timed twice:
with the planner's default backtracking line search and with full QP steps
(``SQPSettings(line_search=False)``, plain RTI).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from sqpnav.bench.plan import (
    BOX_DENSITY,
    DEADLINE_CASE,
    MODES,
    fit_exponent,
    format_overhead_ratio,
    time_closed_loop,
    time_sampling,
)
from sqpnav.config import PlannerConfig, SQPSettings


def deadline_rows(
    solvers: list[str], budget_ms: float | None, steps: int, mode: str = "sqp"
) -> list[dict]:
    """The deadline case per solver (see the module docstring); ``budget_ms=None``: none."""
    rows = []
    for solver in solvers:
        r = time_closed_loop(
            int(DEADLINE_CASE["N"]),
            int(DEADLINE_CASE["M"]),
            steps,
            MODES[mode],
            solver=solver,
            base=PlannerConfig(time_budget_ms=budget_ms),
            goal_distance=DEADLINE_CASE["goal_distance"],
            q_vel=DEADLINE_CASE["q_vel"],
        )
        r["mode"] = mode
        rows.append(r)
        print_deadline_row(r)
    return rows


def print_deadline_row(r: dict) -> None:
    """One line of the deadline table."""
    budget = "none" if r["time_budget_ms"] is None else f"{r['time_budget_ms']:g}"
    st = ", ".join(f"{k} {v}" for k, v in sorted(r["statuses"].items()))
    print(
        f"{r['solver']:>9} {r['mode']:>4} budget {budget:>5} ms: wall p50 {r['plan_ms']:7.2f} "
        f"p95 {r['plan_p95_ms']:7.2f} p99 {r['plan_p99_ms']:7.2f} max {r['plan_max_ms']:7.2f}"
        f" | cpu p50 {r['plan_cpu_ms']:6.2f} p99 {r['plan_cpu_p99_ms']:6.2f}"
        f" | cut {r['deadline_steps']:3d}"
        f" | p95/p50 {r['p95_over_median']:4.2f} | goal {r['goal_distance']:5.2f} m, "
        f"clearance {r['min_clearance']:4.2f} m | {st}",
        flush=True,
    )


def discount_sweep(steps: int = 150, seeds: tuple[int, ...] = (0, 1, 2)) -> int:
    """Progress and clearance per stage discount (see the module docstring)."""
    from sqpnav.bench.plan import DT, PERSON_RADIUS, _prediction, crossing_crowd
    from sqpnav.config import CostWeights
    from sqpnav.models import Unicycle
    from sqpnav.planner import Planner

    N, M = int(DEADLINE_CASE["N"]), int(DEADLINE_CASE["M"])
    gd, qv = DEADLINE_CASE["goal_distance"], DEADLINE_CASE["q_vel"]
    for seed in seeds:
        for gamma in (1.0, 0.9, 0.8, 0.7):
            cfg = PlannerConfig(
                horizon=N,
                max_obstacles=M,
                time_budget_ms=None,
                weights=CostWeights(slack_discount=gamma),
            )
            planner, model = Planner(cfg), Unicycle()
            people, x = crossing_crowd(M, seed), np.zeros(3)
            reached, clearance, statuses = None, np.inf, {}
            for step in range(steps):
                r = planner.plan(x, (gd, 0.0), _prediction(people, N, qv))
                statuses[r.status.value] = statuses.get(r.status.value, 0) + 1
                x = model.step(x, r.control, DT)
                people[:, :2] += DT * people[:, 2:]
                gap = np.hypot(*(people[:, :2] - x[:2]).T) - PERSON_RADIUS - cfg.robot_radius
                clearance = min(clearance, float(gap.min()))
                if reached is None and np.hypot(x[0] - gd, x[1]) < 1.0:
                    reached = step + 1
            print(
                f"seed {seed} slack_discount {gamma}: within 1 m of the goal at step {reached}, "
                f"{np.hypot(x[0] - gd, x[1]):.2f} m away at the end, smallest clearance "
                f"{clearance:.2f} m, {statuses}",
                flush=True,
            )
    return 0


def deadline_main(args: argparse.Namespace) -> int:
    """``--deadline``: every solver with the budget, then without, in one run."""
    import os

    solvers = [s for s in args.solvers.split(",") if s]
    print(f"load average {os.getloadavg()[0]:.2f} before the run ({os.cpu_count()} CPUs)")
    with_budget = deadline_rows(solvers, args.budget_ms, args.deadline_steps, args.mode)
    without = deadline_rows(solvers, None, args.deadline_steps, args.mode)
    print(f"load average {os.getloadavg()[0]:.2f} after the run")
    if args.json_path:
        for r in with_budget + without:
            r.pop("calls", None)
        with open(args.json_path, "w") as fh:
            json.dump({"budget": with_budget, "no_budget": without}, fh, indent=1)
    return 0


def closed_loop(
    N: int,
    M: int,
    steps: int,
    max_iterations: int,
    preset: str,
    solver: str = "piqp",
    density: float | None = None,
    prune: bool = True,
    sqp: SQPSettings | None = None,
) -> dict:
    """:func:`sqpnav.bench.plan.time_closed_loop`, recording the QPs (``calls``)."""
    return time_closed_loop(
        N, M, steps, max_iterations, preset, solver, density, prune, record=True, sqp=sqp
    )


def median_run(
    N: int,
    M: int,
    steps: int,
    max_iterations: int,
    preset: str,
    solver: str,
    repeats: int,
    sqp: SQPSettings | None = None,
) -> dict:
    """:func:`closed_loop` ``repeats`` times; the run with the median plan time (all kept)."""
    runs = [
        closed_loop(N, M, steps, max_iterations, preset, solver, sqp=sqp) for _ in range(repeats)
    ]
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
    return {
        "rows": rows,
        "exponent": fit_exponent(rows, "plan_ms"),
        "exponent_solver": fit_exponent(rows, "solver_ms"),
        "exponent_per_qp": fit_exponent(rows, "solver_ms_per_qp"),
        "exponent_per_iteration": fit_exponent(rows, "solver_ms_per_iteration"),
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
            f"{r['solver_ms']:12.3f} {format_overhead_ratio(r['overhead_ratio']):>12} "
            f"{r['qps_per_step']:9.0f} "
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
    ap.add_argument("--deadline", action="store_true", help="only the deadline case (see above)")
    ap.add_argument("--discount-sweep", action="store_true", help="see above")
    ap.add_argument("--solvers", default="piqp,osqp,clarabel,proxqp")
    ap.add_argument("--budget-ms", type=float, default=DEADLINE_CASE["time_budget_ms"])
    ap.add_argument("--deadline-steps", type=int, default=int(DEADLINE_CASE["steps"]))
    ap.add_argument("--mode", choices=("sqp", "rti"), default="sqp")
    args = ap.parse_args()
    if args.deadline:
        return deadline_main(args)
    if args.discount_sweep:
        return discount_sweep()

    rti = median_run(25, 10, args.steps, 1, args.preset, args.solver, args.repeats)
    full = median_run(
        25,
        10,
        args.steps,
        1,
        args.preset,
        args.solver,
        args.repeats,
        SQPSettings(line_search=False),
    )
    sqp = median_run(25, 10, args.steps, 10, args.preset, args.solver, args.repeats)
    wc = warm_vs_cold(sqp["calls"], args.preset)
    samp_ms = time_sampling(25, 10, min(args.steps, 20))
    samp_impl = "sqpnav.baselines.sampling (vectorized)"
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
        f"{rti['solver_ms']:.3f} ms, plan/solver {format_overhead_ratio(rti['overhead_ratio'])} "
        f"({rti['qps_per_step']:.0f} QP/step)"
    )
    print(
        f"RTI step with full QP steps (line_search=False): plan {full['plan_ms']:.3f} ms median "
        f"(runs: {', '.join(f'{v:.3f}' for v in full['plan_ms_runs'])}), solver "
        f"{full['solver_ms']:.3f} ms, plan/solver {format_overhead_ratio(full['overhead_ratio'])}"
    )
    print(
        f"converged SQP plan: {sqp['plan_ms']:.3f} ms median "
        f"(runs: {', '.join(f'{v:.3f}' for v in sqp['plan_ms_runs'])}), solver "
        f"{sqp['solver_ms']:.3f} ms, "
        f"plan/solver {format_overhead_ratio(sqp['overhead_ratio'])} "
        f"({sqp['qps_per_step']:.0f} QP/step)"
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
        full.pop("calls")
        sqp.pop("calls")
        doc = {
            "solver": args.solver,
            "preset": args.preset,
            "rti": rti,
            "rti_full_steps": full,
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
