"""The ``sqpnav`` command.

Subcommands: ``demo`` (the seed scenario in closed loop), ``bench qp``
(solver benchmark on the planner's QPs), ``bench crowd`` (closed-loop crowd
benchmark), ``bench guarantee`` (chance constraints vs humans that move as
predicted), ``render`` (an episode as GIF/MP4). ``sqpnav <cmd> --help``
explains each.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from sqpnav import __version__
from sqpnav.errors import SqpnavError

__all__ = ["build_parser", "main"]


def _demo(args: argparse.Namespace) -> int:
    from sqpnav.config import PlannerConfig
    from sqpnav.demo import plot_demo, run_demo

    cfg = PlannerConfig(
        solver=args.solver,
        solver_mode=args.solver_mode,
        delta=args.delta,
        horizon=args.horizon,
        max_iterations=args.max_iterations,
    )
    out = None if args.quiet or args.json == "-" else sys.stdout
    if out is not None:
        out.write(
            f"sqpnav demo: seed corridor, 2 crossing pedestrians, solver={cfg.solver}, "
            f"N={cfg.horizon}, dt={cfg.dt}, delta={cfg.delta}\n"
        )
    result = run_demo(cfg, max_steps=args.max_steps, q_pos=args.q_pos, q_vel=args.q_vel, out=out)
    summary = result.summary()
    if out is not None:
        out.write("\nsummary\n")
        for key, val in summary.items():
            out.write(f"  {key:>16}: {val}\n")
    if args.plot:
        try:
            plot_demo(result, args.plot)
            if out is not None:
                out.write(f"  plot written to {args.plot}\n")
        except ImportError as exc:
            sys.stderr.write(f"sqpnav: {exc}\n")
    if args.json:
        text = json.dumps(summary, indent=2)
        if args.json == "-":
            sys.stdout.write(text + "\n")
        else:
            with open(args.json, "w", encoding="utf-8") as fh:
                fh.write(text + "\n")
    return 0 if result.reached and result.collisions == 0 else 1


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``sqpnav`` command."""
    parser = argparse.ArgumentParser(
        prog="sqpnav",
        description="Prediction-aware local navigation: chance-constrained SQP planning.",
    )
    parser.add_argument("--version", action="version", version=f"sqpnav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    demo = sub.add_parser(
        "demo",
        help="run the seed's corridor scenario in closed loop",
        description=(
            "Robot at the origin, goal (6, 0), two pedestrians crossing (the seed's demo). "
            "Prints a line per step (time, v, w, nearest clearance, min chance margin, "
            "planning ms), then a summary. Exit code 0 when the goal is reached without "
            "collision."
        ),
    )
    demo.add_argument(
        "--solver", default="piqp", help="QP solver (piqp, clarabel, osqp, proxqp, ...)"
    )
    demo.add_argument(
        "--solver-mode",
        default="auto",
        choices=("auto", "session", "oneshot"),
        help="persistent solver session or one-shot qpsolvers calls (default: auto)",
    )
    demo.add_argument("--delta", type=float, default=0.01, help="risk per constraint (0, 0.5]")
    demo.add_argument("--horizon", type=int, default=25, help="steps N of 0.1 s")
    demo.add_argument("--max-iterations", type=int, default=10, help="SQP iterations (1 = RTI)")
    demo.add_argument("--max-steps", type=int, default=200, help="closed-loop steps at most")
    demo.add_argument("--q-pos", type=float, default=0.05, help="prediction noise [m/step]")
    demo.add_argument(
        "--q-vel",
        type=float,
        default=0.05,
        help="prediction velocity noise [m/s per step] (the seed's 0.2 makes far stages "
        "infeasible: the planner then reports constraints_violated)",
    )
    demo.add_argument("--plot", metavar="PATH", help="write a PNG of the run (needs matplotlib)")
    demo.add_argument("--json", metavar="PATH", help="write the summary as JSON ('-' = stdout)")
    demo.add_argument("--quiet", action="store_true", help="no per-step lines")
    demo.set_defaults(func=_demo)

    bench = sub.add_parser("bench", help="benchmarks: qp (solvers), crowd (closed loop)")
    bench_sub = bench.add_subparsers(dest="bench_command", metavar="BENCH")

    def _bench_help(_: argparse.Namespace) -> int:
        bench.print_help()
        return 2

    bench.set_defaults(func=_bench_help)
    try:
        from sqpnav.bench.cli import register_qp
    except ImportError:
        pass
    else:
        register_qp(bench_sub)
    try:
        from sqpnav.sim.cli import register_crowd, register_render
        from sqpnav.sim.guarantee import register_guarantee
    except ImportError:
        pass
    else:
        register_crowd(bench_sub)
        register_guarantee(bench_sub)
        register_render(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sqpnav`` console script; returns the exit code."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    args.argv = argv  # the command line, for reports that name their command
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except SqpnavError as exc:
        sys.stderr.write(f"sqpnav: error: {exc}\n")
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
