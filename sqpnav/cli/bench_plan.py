"""Command line of ``sqpnav bench plan`` (closed-loop planner timing, :mod:`sqpnav.bench.plan`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sqpnav.bench.plan import MODES, format_overhead_ratio, run_plan_bench
from sqpnav.config import TOLERANCE_PRESETS, PlannerConfig

__all__ = ["register_plan", "run_plan"]


def register_plan(bench_subparsers: Any) -> Any:
    """Add the ``plan`` subcommand to an argparse subparsers object (sets ``func``)."""
    from sqpnav.cli.options import (
        MAX_COUNT,
        MAX_HORIZON,
        MAX_PEOPLE,
        MAX_SEED,
        ParagraphFormatter,
        float_in,
        int_at_least,
        int_list,
        name_list,
        output_file,
        solver_name,
    )

    p = bench_subparsers.add_parser(
        "plan",
        help="time Planner.plan in closed loop per solver, horizon and crowd size",
        formatter_class=ParagraphFormatter,
        description="Time the planner in closed loop. Each case runs --steps control steps "
        "(dt = 0.1 s) of a robot driving from the origin to (7, 0) m through a seeded crowd "
        "crossing its way (--goal-distance, --q-vel), and reports per step the wall time of "
        "Planner.plan (constant-velocity prediction to returned control), its CPU time and "
        "the QP solver's own time for the same "
        "step (value update + solve), medians over the steps; plan/solver is the Python "
        "overhead factor. Cases: every --solver x --mode x --horizon x --obstacles. With "
        "several N·M values the fitted exponent of time vs N·M is printed.\n"
        "\n"
        "stdout: one table row per case (solver, mode, N, M, plan ms median, p95 and p99, CPU "
        "ms median, budget ms, steps cut by the budget, solver "
        "ms, plan/solver, QPs per step, solver iterations per QP, distance to the goal "
        "after the last step [m], smallest robot-person clearance [m], plan statuses).\n"
        "\n"
        "--json: {command, environment: {python, machine, cpus, numpy}, rows: one per case "
        "with solver, mode, N, M, max_iterations, steps, plan_ms, plan_p95_ms, plan_max_ms, "
        "plan_p99_ms, p95_over_median, plan_cpu_p99_ms, plan_cpu_p95_ms, cpu_p95_over_median, "
        "time_budget_ms, deadline_steps, "
        "solver_ms, overhead_ratio, qps_per_step, solver_ms_per_qp, iterations_per_qp, "
        "solver_ms_per_iteration, statuses, goal_distance, min_clearance, plan_cpu_ms, "
        "static_map (and min_wall_clearance with the map), plan_ms_runs, "
        "p95_over_median_runs, "
        "step_min_p95_over_median, step_min_cpu_p95_over_median and same_work (with "
        "--repeats >= 2: the p95/median of each step's fastest time over the repeats, "
        "whose plans are the same step by step: the work's own spread without the "
        "machine's noise; null with one run) (and "
        "sampling_ratio with "
        "--sampling); exponents: per (solver, mode) plan and solver_time (null for one N·M); "
        "sampling: per (N, M) the sampling planner's plan_ms}.\n"
        "\n"
        "Exit code: 0 done, 2 bad option.",
    )
    p.add_argument(
        "--solver",
        action="append",
        type=solver_name,
        help="planner solver (repeatable; default: the planner's default, piqp)",
    )
    p.add_argument(
        "--mode",
        type=name_list(lambda: list(MODES), "mode"),
        default=["rti", "sqp"],
        help="comma list of rti (real-time iteration: max_iterations = 1) and sqp (iterate "
        "to convergence: max_iterations = 10); default: rti,sqp",
    )
    p.add_argument(
        "--horizon",
        type=int_list(1, MAX_HORIZON),
        default=[25],
        help=f"comma list of horizons N [steps of 0.1 s], each 1..{MAX_HORIZON}; default: 25",
    )
    p.add_argument(
        "--obstacles",
        type=int_list(0, MAX_PEOPLE),
        default=[10],
        help=f"comma list of crowd sizes M [people], each 0..{MAX_PEOPLE}; default: 10",
    )
    p.add_argument(
        "--steps",
        type=int_at_least(1, MAX_COUNT),
        default=40,
        help=f"closed-loop steps per case, 1..{MAX_COUNT} (default 40)",
    )
    p.add_argument(
        "--repeats",
        type=int_at_least(1, 1000),
        default=1,
        help="runs per case, 1..1000; the run with the median plan time is reported (default 1)",
    )
    p.add_argument(
        "--preset",
        choices=TOLERANCE_PRESETS,
        default="default",
        help="solver tolerance preset (default: default)",
    )
    p.add_argument(
        "--density",
        type=float_in(0.0, 10.0, low_open=True),
        help="people per m² in a crowd box that grows with M, in (0, 10] (default: a fixed "
        "4.5 m x 5 m box, denser with M)",
    )
    p.add_argument(
        "--no-prune", action="store_true", help="keep every person in the QP (no reach pruning)"
    )
    p.add_argument(
        "--sampling",
        action="store_true",
        help="also time the sampling MPC baseline on the same crowd and print the ratio",
    )
    p.add_argument(
        "--seed",
        type=int_at_least(0, MAX_SEED),
        default=0,
        help=f"crowd seed, 0..{MAX_SEED} (default 0)",
    )
    p.add_argument(
        "--multistart-backoff",
        type=int_at_least(0, 1000),
        default=0,
        metavar="K",
        help="SQPSettings.multistart_backoff: skip fruitless multistarts for up to K steps "
        "(default 0: the planner's default, off)",
    )
    p.add_argument(
        "--goal-distance",
        type=float_in(0.0, 1e4, low_open=True),
        default=7.0,
        metavar="M",
        help="the goal lies this far ahead of the robot's start [m], in (0, 1e4] (default 7)",
    )
    p.add_argument(
        "--q-vel",
        type=float_in(0.0, 1e3),
        default=0.05,
        help="velocity process noise of the people's constant-velocity prediction "
        "[m²/s³], in [0, 1e3] (default 0.05; the deadline case of issue 13 uses 0.2)",
    )
    p.add_argument(
        "--time-budget",
        type=float_in(0.0, 3.6e6, low_open=True),
        default=None,
        metavar="MS",
        help="PlannerConfig.time_budget_ms: wall-time budget of one plan [ms], in (0, 3.6e6] "
        "(default: the planner's, half of dt = 50 ms; --set planner.time_budget_ms=null for "
        "none). The deadline case: --mode sqp --time-budget 20 --q-vel 0.2 "
        "--goal-distance 12 --steps 150",
    )
    p.add_argument(
        "--line-search",
        choices=("on", "off"),
        default="on",
        help="SQPSettings.line_search: off takes full QP steps (plain RTI); default on, "
        "the planner's default",
    )
    p.add_argument(
        "--static-map",
        choices=("off", "on", "ab"),
        default="off",
        help="plan with a static map (sqpnav.bench.plan.bench_map: a 2.6 m corridor along the "
        "robot's way) and its static-obstacle term: on, or ab = every case "
        "without and with it in one run, alternating (the A/B of the term's cost); "
        "default off",
    )
    p.add_argument(
        "--json",
        dest="json_path",
        metavar="PATH",
        type=output_file(stdout_ok=True),
        help="write rows and exponents as JSON ('-' = stdout; the table then goes to stderr)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run_plan)
    return p


def _table(doc: dict[str, Any]) -> list[str]:
    head = (
        f"{'solver':>9} {'mode':>4} {'N':>4} {'M':>3} {'map':>3} {'plan ms':>8} {'cpu ms':>7} "
        f"{'p95':>7} {'p99':>7} {'budget':>6} {'cut':>4} "
        f"{'solver ms':>9} {'plan/solver':>11} {'QPs/step':>8} {'iter/QP':>7} "
        f"{'goal m':>6} {'clear m':>7}  statuses"
    )
    lines = [head, "-" * len(head)]
    for r in doc["rows"]:
        st = ", ".join(f"{k} {v}" for k, v in sorted(r["statuses"].items()))
        budget = "none" if r["time_budget_ms"] is None else f"{r['time_budget_ms']:g}"
        lines.append(
            f"{r['solver']:>9} {r['mode']:>4} {r['N']:>4} {r['M']:>3} "
            f"{'yes' if r['static_map'] else 'no':>3} {r['plan_ms']:8.3f} {r['plan_cpu_ms']:7.3f} "
            f"{r['plan_p95_ms']:7.2f} {r['plan_p99_ms']:7.2f} {budget:>6} {r['deadline_steps']:4d} "
            f"{r['solver_ms']:9.3f} {format_overhead_ratio(r['overhead_ratio']):>11} "
            f"{r['qps_per_step']:8.0f} {r['iterations_per_qp']:7.1f} "
            f"{r['goal_distance']:6.2f} {r['min_clearance']:7.2f}  {st}"
        )
    off = {(r["solver"], r["mode"], r["N"], r["M"]): r for r in doc["rows"] if not r["static_map"]}
    for r in doc["rows"]:
        a = off.get((r["solver"], r["mode"], r["N"], r["M"]))
        if r["static_map"] and a is not None:
            lines.append(
                f"{r['solver']} {r['mode']} N={r['N']} M={r['M']}: with / without the static "
                f"map {r['plan_ms'] / a['plan_ms']:.2f}x wall, "
                f"{r['plan_cpu_ms'] / max(a['plan_cpu_ms'], 1e-9):.2f}x CPU"
            )
    for r in doc["rows"]:
        if r.get("step_min_p95_over_median") is not None:
            lines.append(
                f"{r['solver']} {r['mode']} N={r['N']} M={r['M']}: p95/median "
                f"{r['p95_over_median']:.2f} (median run; runs "
                + ", ".join(f"{v:.2f}" for v in r["p95_over_median_runs"])
                + f"), of each step's fastest of "
                f"{len(r['plan_ms_runs'])} runs {r['step_min_p95_over_median']:.2f} wall, "
                f"{r['step_min_cpu_p95_over_median']:.2f} CPU"
                + ("" if r["same_work"] else " (the runs' work differed)")
            )
    for e in doc["exponents"]:
        if np.isfinite(e["plan"]):
            lines.append(
                f"{e['solver']} {e['mode']}: fitted exponent of plan time vs N·M "
                f"{e['plan']:.2f} (solver time {e['solver_time']:.2f})"
            )
    for s in doc["sampling"]:
        ratios = ", ".join(
            f"{r['solver']} {r['mode']} {r['sampling_ratio']:.2f}×"
            for r in doc["rows"]
            if r["N"] == s["N"] and r["M"] == s["M"]
        )
        lines.append(
            f"sampling planner N={s['N']} M={s['M']}: {s['plan_ms']:.3f} ms "
            f"(sampling / planner: {ratios})"
        )
    return lines


def run_plan(args: Any) -> int:
    """Handler of ``sqpnav bench plan``; returns the exit status."""
    import os
    import platform
    import shlex
    import sys

    from sqpnav.cli.options import ProgressBar, write_json
    from sqpnav.cli.parameters import config_section, recorded_config

    base = config_section(
        args,
        "planner",
        PlannerConfig,
        {
            "sqp.multistart_backoff": "multistart_backoff",
            "sqp.line_search": ("line_search", lambda v: v == "on"),
            "tolerance": "preset",
            "prune_unreachable": ("no_prune", lambda v: not v),
            "time_budget_ms": "time_budget",
        },
    )
    args.line_search = "off" if base.sqp.line_search is False else "on"  # report what ran
    args.no_prune = not base.prune_unreachable
    solvers = args.solver or [base.solver]
    total = len(solvers) * len(args.mode) * len(args.horizon) * len(args.obstacles)
    total *= 2 if args.static_map == "ab" else 1
    total = total * args.repeats + (len(args.horizon) * len(args.obstacles) if args.sampling else 0)
    kwargs: dict[str, Any] = dict(
        solvers=solvers,
        horizons=args.horizon,
        obstacles=args.obstacles,
        modes=args.mode,
        steps=args.steps,
        repeats=args.repeats,
        preset=base.tolerance,
        density=args.density,
        prune=base.prune_unreachable,
        sampling=args.sampling,
        seed=args.seed,
        base=base,
        static_maps={"off": (False,), "on": (True,), "ab": (False, True)}[args.static_map],
        goal_distance=args.goal_distance,
        q_vel=args.q_vel,
    )
    show = not args.no_progress and sys.stderr.isatty()
    with ProgressBar(total, show, "timing", transient=True) as bar:
        doc = run_plan_bench(**kwargs, progress=lambda msg: bar.advance(description=msg))
    out = sys.stderr if args.json_path == "-" else sys.stdout
    print("\n".join(_table(doc)), file=out)
    if args.json_path:
        doc = {
            "command": "sqpnav " + " ".join(shlex.quote(a) for a in getattr(args, "argv", [])),
            "environment": {
                "python": platform.python_version(),
                "machine": platform.machine(),
                "cpus": os.cpu_count(),
                "numpy": np.__version__,
            },
            **doc,
            "config": recorded_config(args),
        }
        write_json(doc, args.json_path, indent=1)
    return 0
