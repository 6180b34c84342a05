"""Command line of ``sqpnav bench qp`` (also ``python -m sqpnav.bench.cli qp ...``)."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from sqpnav.bench.problems import export_npz, problem_set
from sqpnav.bench.runner import bench_solvers, load_results, run_benchmark, save_results
from sqpnav.solvers.tolerances import PRESETS

__all__ = ["main", "register_qp", "run_qp"]


def register_qp(bench_subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``qp`` subcommand to an argparse subparsers object (sets ``func``)."""
    p = bench_subparsers.add_parser(
        "qp",
        help="benchmark QP solvers on the planner's own QPs",
        description="Benchmark every installed sparse QP solver (one-shot) and every session "
        "backend on a deterministic set of planner QPs.",
    )
    p.add_argument(
        "action",
        nargs="?",
        default="run",
        choices=("run", "list", "export"),
        help="run the benchmark (default), list the problems, or export them as .npz",
    )
    p.add_argument(
        "--solver",
        action="append",
        help="solver id (repeatable): a session backend (piqp, clarabel, osqp, proxqp) or "
        "a qpsolvers one-shot path (osqp-oneshot, scs, highs, ...); default: every installed "
        "one; an unknown id prints the list",
    )
    p.add_argument(
        "--preset",
        action="append",
        choices=tuple(PRESETS),
        help="tolerance preset (repeatable); default: all (--quick: default)",
    )
    p.add_argument("--problems", action="append", help="keep problems whose name contains this")
    p.add_argument("--limit", type=int, help="at most this many problems")
    p.add_argument("--quick", action="store_true", help="small subset (under a minute)")
    p.add_argument("--time-limit", type=float, default=None, help="seconds per solve")
    p.add_argument("--json", dest="json_path", help="results file (read to resume, then written)")
    p.add_argument("--csv", dest="csv_path", help="write all result rows as CSV")
    p.add_argument("--report", dest="report_path", help="write a Markdown report")
    p.add_argument("--plot", dest="plot_path", help="write the runtime profile as PNG")
    p.add_argument("--rerun", action="store_true", help="solve rows already in the results file")
    p.add_argument("--out", default="bench_qp_npz", help="directory for `export`")
    p.add_argument("--no-cross-check", action="store_true", help="skip the cvxpy cross-check")
    p.set_defaults(func=run_qp)
    return p


def run_qp(args: argparse.Namespace) -> int:
    """Handler of ``sqpnav bench qp``; returns the exit status."""
    from rich.console import Console

    console = Console()
    problems = problem_set(args.quick, args.problems, args.limit)
    if args.action == "list":
        for pb in problems:
            n, m = pb.size
            console.print(f"{pb.name:48s} n={n:5d} m={m:5d} {pb.family}")
        console.print(f"{len(problems)} problems")
        return 0
    if args.action == "export":
        for pb in problems:
            export_npz(pb, args.out)
        console.print(f"exported {len(problems)} problems to {args.out}/")
        return 0
    known = bench_solvers()
    solvers = args.solver or known
    bad = [s for s in solvers if s not in known]
    if bad:
        console.print(f"[red]unknown solver(s) {bad}; available: {known}")
        return 2
    presets = args.preset or (["default"] if args.quick else list(PRESETS))
    previous = load_results(args.json_path) if args.json_path else {}
    total = len(solvers) * len(presets) * len(problems)
    t0 = time.perf_counter()
    from rich.progress import Progress

    with Progress(console=console, transient=True) as prog:
        task = prog.add_task("solving", total=total)
        doc = run_benchmark(
            problems,
            solvers,
            presets,
            previous,
            rerun=args.rerun,
            time_limit=args.time_limit,
            cross_check=not args.no_cross_check,
            progress=lambda msg: prog.update(task, advance=1, description=msg[:60]),
        )
    from sqpnav.bench.report import (
        markdown_report,
        profile_png,
        rich_table,
        warm_cold_rich_table,
        write_csv,
    )

    console.print(rich_table(doc["summary"]))
    if doc.get("warm_vs_cold"):
        console.print(warm_cold_rich_table(doc["warm_vs_cold"]))
    console.print(f"{len(doc['results'])} rows in {time.perf_counter() - t0:.1f} s")
    command = "sqpnav " + " ".join(shlex.quote(a) for a in getattr(args, "argv", ["bench", "qp"]))
    if args.json_path:
        save_results(doc, args.json_path)
    if args.csv_path:
        write_csv(doc["results"], args.csv_path)
    if args.report_path:
        Path(args.report_path).write_text(markdown_report(doc, command.strip()))
    if args.plot_path:
        profile_png(doc["results"], args.plot_path)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m sqpnav.bench.cli qp ...``."""
    parser = argparse.ArgumentParser(prog="sqpnav bench")
    sub = parser.add_subparsers(dest="bench", required=True)
    register_qp(sub)
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = ["bench", *argv]
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
