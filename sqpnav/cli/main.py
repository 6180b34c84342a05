"""The ``sqpnav`` command.

Subcommands: ``demo`` (two pedestrians crossing the robot's path, in closed loop), ``bench qp``
(solver benchmark on the planner's QPs), ``bench plan`` (closed-loop planner
timing per solver, horizon and crowd size), ``bench crowd`` (closed-loop crowd
benchmark), ``bench guarantee`` (chance constraints vs humans that move as
predicted), ``render`` (an episode as GIF/MP4, also from an MCAP recording),
``replay`` (a planner driven by a ROS 2 MCAP recording). ``sqpnav <cmd> --help``
explains each.

Conventions shared by every subcommand:

* exit code 0 on success, 1 when a run completed but its check failed
  (``demo``: goal not reached or a collision; ``bench guarantee``: FAIL),
  2 on a bad option value or configuration, 130 when interrupted, 141 when
  stdout was closed early (``| head``);
* a bad value is reported on one line on stderr, naming the option and the
  value, before any solver starts (``sqpnav demo: error: argument
  --delta: must be in (0, 0.5], got '0'``);
* output files are checked for writeability before the run; ``--json -``
  writes the JSON document to stdout and sends every table and message to
  stderr (or drops it), so that stdout stays valid JSON;
* progress bars go to stderr, and only when it is a terminal.

The option types (:func:`int_at_least`, :func:`output_file`, ...) are shared
with :mod:`sqpnav.bench.cli` and :mod:`sqpnav.sim.cli`.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from sqpnav import __version__
from sqpnav.cli.demo import add_demo
from sqpnav.cli.options import CliParser, ParagraphFormatter, fail
from sqpnav.cli.parameters import install_parameter_options, resolve_parameters
from sqpnav.errors import SqpnavError

__all__ = ["build_parser", "main"]


# ---------------------------------------------------------------- parser and main


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``sqpnav`` command (a :class:`CliParser`)."""
    parser = CliParser(
        prog="sqpnav",
        formatter_class=ParagraphFormatter,
        description=(
            "Prediction-aware local navigation: chance-constrained SQP planning.\n"
            "\n"
            "'sqpnav COMMAND --help' explains each command. Exit codes: 0 success, 1 the\n"
            "run's check failed (demo: goal not reached or collision; bench guarantee:\n"
            "FAIL), 2 bad option value (one line on stderr naming the option). '--json -'\n"
            "writes JSON to stdout and keeps tables and progress off stdout."
        ),
    )
    parser.add_argument("--version", action="version", version=f"sqpnav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    add_demo(sub)

    bench = sub.add_parser(
        "bench",
        help="benchmarks: qp (solvers), plan (planner timing), crowd (closed loop), "
        "guarantee (chance constraints)",
        description="Benchmarks; 'sqpnav bench BENCH --help' explains each.",
    )
    bench_sub = bench.add_subparsers(dest="bench_command", metavar="BENCH")

    def _bench_help(_: argparse.Namespace) -> int:
        bench.print_help(sys.stderr)
        return 2

    bench.set_defaults(func=_bench_help)
    try:
        from sqpnav.cli.bench_qp import register_qp
    except ImportError:
        pass
    else:
        register_qp(bench_sub)
    from sqpnav.cli.bench_plan import register_plan

    register_plan(bench_sub)
    try:
        from sqpnav.cli.sim import register_crowd, register_guarantee, register_render
    except ImportError:
        pass
    else:
        register_crowd(bench_sub)
        register_guarantee(bench_sub)
        register_render(sub)
    from sqpnav.cli.replay import register_replay

    register_replay(sub)
    install_parameter_options(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sqpnav`` console script; returns the exit code.

    ``argv`` defaults to ``sys.argv[1:]``. Usage errors (and ``--help``)
    return their status instead of raising :class:`SystemExit`.
    """
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, usage errors
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    args.argv = argv  # the command line, for reports that name their command
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    prog = " ".join(
        ["sqpnav", *(c for c in (args.command, getattr(args, "bench_command", None)) if c)]
    )
    try:
        resolve_parameters(parser, args, argv)
        return int(args.func(args))
    except SqpnavError as exc:
        return fail(prog, str(exc))
    except KeyboardInterrupt:
        sys.stderr.write(f"{prog}: interrupted\n")
        return 130
    except BrokenPipeError:  # stdout closed early (`| head`): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
