"""Planner timing benchmark (issue 4): RTI step, converged SQP, scaling in N·M, sampling ratio.

Run::

    python benchmarks/bench_planner.py [--solver piqp|osqp|clarabel|proxqp] [--preset default]
        [--steps 60] [--scaling-steps 5] [--repeats 3] [--json out.json]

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

from sqpnav.bench.plan import BOX_DENSITY, fit_exponent, time_closed_loop, time_sampling
from sqpnav.config import PlannerConfig, SQPSettings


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
        f"{rti['solver_ms']:.3f} ms, plan/solver {rti['overhead_ratio']:.2f} "
        f"({rti['qps_per_step']:.0f} QP/step)"
    )
    print(
        f"RTI step with full QP steps (line_search=False): plan {full['plan_ms']:.3f} ms median "
        f"(runs: {', '.join(f'{v:.3f}' for v in full['plan_ms_runs'])}), solver "
        f"{full['solver_ms']:.3f} ms, plan/solver {full['overhead_ratio']:.2f}"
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
