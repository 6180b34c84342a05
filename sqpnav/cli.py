"""The ``sqpnav`` command.

Subcommands: ``demo`` (the seed scenario in closed loop), ``bench qp``
(solver benchmark on the planner's QPs), ``bench plan`` (closed-loop planner
timing per solver, horizon and crowd size), ``bench crowd`` (closed-loop crowd
benchmark), ``bench guarantee`` (chance constraints vs humans that move as
predicted), ``render`` (an episode as GIF/MP4). ``sqpnav <cmd> --help``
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
import importlib.util
import json
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn, TextIO

import numpy as np

from sqpnav import __version__
from sqpnav.errors import SqpnavError

__all__ = [
    "CliParser",
    "ParagraphFormatter",
    "ProgressBar",
    "build_parser",
    "input_file",
    "int_at_least",
    "int_list",
    "main",
    "name_list",
    "nonnegative_float",
    "output_file",
    "positive_float",
    "risk_level",
    "solver_name",
    "write_json",
]


class CliParser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose usage errors are one line.

    ``<prog>: error: <message> (see '<prog> --help')`` on stderr and exit
    code 2; subparsers created from it are of the same class.
    """

    def error(self, message: str) -> NoReturn:
        """Print the one-line error and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


class ParagraphFormatter(argparse.HelpFormatter):
    """Help formatter that re-wraps each blank-line separated paragraph of a description.

    Unlike the default formatter it keeps paragraphs apart, so a description
    can have separate paragraphs for what the command does, its outputs and
    its exit codes.
    """

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        paragraphs = [p for p in text.split("\n\n") if p.strip()]
        return "\n\n".join(
            super(ParagraphFormatter, self)._fill_text(p, width, indent) for p in paragraphs
        )


# ---------------------------------------------------------------- option types
# Each returns a function for ``add_argument(type=...)``; argparse prefixes the
# message with ``argument --option:``, so errors name both option and value.


def int_at_least(low: int) -> Callable[[str], int]:
    """Option type: an integer ``>= low`` (error: ``must be an integer >= low, got '…'``)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
        return value

    parse.__name__ = f"int>={low}"
    return parse


def int_list(low: int) -> Callable[[str], list[int]]:
    """Option type: comma-separated integers ``>= low`` (``5,10,20``), no empty items."""
    one = int_at_least(low)

    def parse(text: str) -> list[int]:
        items = [s.strip() for s in text.split(",")]
        if not items or any(not s for s in items):
            raise argparse.ArgumentTypeError(
                f"must be comma-separated integers >= {low} (e.g. 5,10,20), got {text!r}"
            )
        try:
            return [one(s) for s in items]
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(
                f"must be comma-separated integers >= {low} (e.g. 5,10,20), got {text!r}"
            ) from None

    parse.__name__ = "int_list"
    return parse


def name_list(known: Callable[[], Sequence[str]], what: str) -> Callable[[str], list[str]]:
    """Option type: comma-separated names, each in ``known()`` (no empty items).

    Errors: ``must be comma-separated <what>s, got '…'`` and ``unknown <what> '…';
    available: …``.
    """

    def parse(text: str) -> list[str]:
        names = [s.strip() for s in text.split(",")]
        if any(not s for s in names):
            raise argparse.ArgumentTypeError(f"must be comma-separated {what}s, got {text!r}")
        avail = list(known())
        bad = [s for s in names if s not in avail]
        if bad:
            raise argparse.ArgumentTypeError(
                f"unknown {what} {', '.join(map(repr, bad))}; available: {', '.join(avail)}"
            )
        return names

    parse.__name__ = f"{what}_list"
    return parse


def _finite_float(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """Option type: a finite number ``> 0``."""
    value = _finite_float(text, "a number > 0")
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    """Option type: a finite number ``>= 0``."""
    value = _finite_float(text, "a number >= 0")
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}")
    return value


def risk_level(text: str) -> float:
    """Option type: a per-constraint collision probability in ``(0, 0.5]``."""
    value = _finite_float(text, "a probability in (0, 0.5]")
    if not 0.0 < value <= 0.5:
        raise argparse.ArgumentTypeError(f"must be in (0, 0.5], got {text!r}")
    return value


def solver_name(text: str) -> str:
    """Option type: an installed QP solver the planner can use (``piqp``, ``osqp``, ...)."""
    from sqpnav.solvers.registry import available_solvers

    names = available_solvers()
    if text not in names:
        raise argparse.ArgumentTypeError(
            f"unknown or not installed solver {text!r}; available: {', '.join(names)}"
        )
    return text


def output_file(stdout_ok: bool = False, needs: str | None = None) -> Callable[[str], str]:
    """Option type: a file path that can be written now (``-`` = stdout when ``stdout_ok``).

    The directory must exist (it is not created); the check opens the file for
    appending, so an existing file is kept as it is and a new one is removed
    again. ``needs`` names a module the output needs (``"matplotlib"``),
    checked too.
    """

    def parse(text: str) -> str:
        if stdout_ok and text == "-":
            return text
        if not text:
            raise argparse.ArgumentTypeError("must be a file path, got ''")
        if needs is not None and importlib.util.find_spec(needs) is None:
            raise argparse.ArgumentTypeError(
                f"writing {text!r} needs {needs}: pip install 'sqpnav[plot]'"
            )
        path = Path(text)
        parent = path.parent
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r} is a directory, not a file")
        if not parent.exists():
            raise argparse.ArgumentTypeError(
                f"cannot write {text!r}: directory {str(parent)!r} does not exist"
            )
        if not parent.is_dir():
            raise argparse.ArgumentTypeError(
                f"cannot write {text!r}: {str(parent)!r} is not a directory"
            )
        existed = path.exists()
        try:
            with open(path, "a"):
                pass
        except OSError as exc:
            raise argparse.ArgumentTypeError(
                f"cannot write {text!r}: {exc.strerror or exc}"
            ) from None
        if not existed:
            path.unlink(missing_ok=True)
        return text

    parse.__name__ = "output_file"
    return parse


def input_file(text: str) -> str:
    """Option type: an existing, readable file."""
    path = Path(text)
    if not path.is_file():
        why = "is a directory" if path.is_dir() else "does not exist"
        raise argparse.ArgumentTypeError(f"cannot read {text!r}: it {why}")
    if not os.access(path, os.R_OK):
        raise argparse.ArgumentTypeError(f"cannot read {text!r}: permission denied")
    return text


def _finite_or_none(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite_or_none(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite_or_none(v) for v in x]
    if isinstance(x, np.generic | np.ndarray):
        return _finite_or_none(x.tolist())
    return x


def write_json(doc: Any, path: str, indent: int = 2) -> None:
    """Write ``doc`` as strict JSON (non-finite numbers as ``null``) to ``path``, ``-`` = stdout."""
    text = json.dumps(_finite_or_none(doc), indent=indent, allow_nan=False) + "\n"
    if path == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        Path(path).write_text(text, encoding="utf-8")


class ProgressBar:
    """A rich progress bar on stderr, or nothing when rich is missing or ``enabled`` is false.

    Use as a context manager; :meth:`advance` moves it on (and may replace the
    description). ``transient`` bars disappear when done.
    """

    def __init__(
        self, total: int, enabled: bool, description: str = "", transient: bool = False
    ) -> None:
        self._bar: Any = None
        self._task: Any = None
        if not enabled:
            return
        try:
            from rich.console import Console
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
        except ImportError:
            return
        self._bar = Progress(
            "[progress.description]{task.description}",
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=Console(stderr=True),
            transient=transient,
        )
        self._task = self._bar.add_task(description, total=total)

    def __enter__(self) -> ProgressBar:
        if self._bar is not None:
            self._bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.stop()

    def advance(self, n: int = 1, description: str | None = None) -> None:
        """Advance by ``n`` steps; ``description`` replaces the label when given."""
        if self._bar is not None:
            if description is None:
                self._bar.advance(self._task, n)
            else:
                self._bar.update(self._task, advance=n, description=description)


def fail(prog: str, message: str) -> int:
    """Print ``<prog>: error: <message>`` on stderr and return the exit status 2."""
    sys.stderr.write(f"{prog}: error: {message}\n")
    return 2


# ---------------------------------------------------------------- demo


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
    out: TextIO | None = None if args.quiet or args.json == "-" else sys.stdout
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
    try:
        if args.plot:
            plot_demo(result, args.plot)
            if out is not None:
                out.write(f"  plot written to {args.plot}\n")
        if args.json:
            write_json(summary, args.json)
    except (OSError, ImportError) as exc:
        return fail("sqpnav demo", f"cannot write the output: {exc}")
    return 0 if result.reached and result.collisions == 0 else 1


def _add_demo(sub: Any) -> None:
    demo = sub.add_parser(
        "demo",
        help="run the seed's corridor scenario in closed loop",
        formatter_class=ParagraphFormatter,
        description=(
            "Robot (unicycle, radius 0.25 m) at the origin facing +x, goal (6, 0); two\n"
            "pedestrians (radius 0.35 m) cross its path at 0.6 and 0.7 m/s (the seed's demo).\n"
            "Each 0.1 s step the planner gets their true positions and velocities with the\n"
            "seed's track covariance, predicts them with a constant-velocity model, plans\n"
            "one chance-constrained trajectory and applies its first control. The run ends\n"
            "within 0.1 m of the goal or after --max-steps steps.\n"
            "\n"
            "stdout: one line per step (t [s], v [m/s], w [rad/s], clearance to the nearest\n"
            "pedestrian [m], smallest chance-constraint margin [m], planning time [ms],\n"
            "planner status), then a summary.\n\n"
            "--json: {reached (bool), steps, time_s [s], collisions (steps with negative\n"
            "clearance), min_clearance_m [m], median_plan_ms, max_plan_ms [ms], statuses\n"
            "('status: count, ...')}.\n\n"
            "--plot: PNG of the robot's and pedestrians' paths, the plan every 1 s and the\n"
            "first prediction's 2-sigma ellipses.\n"
            "\n"
            "Exit code: 0 goal reached without collision, 1 not reached or a collision,\n"
            "2 bad option."
        ),
    )
    demo.add_argument(
        "--solver",
        default="piqp",
        type=solver_name,
        help="QP solver: piqp, clarabel, osqp, proxqp or another installed sparse "
        "qpsolvers solver (default: %(default)s)",
    )
    demo.add_argument(
        "--solver-mode",
        default="auto",
        choices=("auto", "session", "oneshot"),
        help="session: a persistent, warm-started solver workspace; oneshot: a fresh "
        "qpsolvers call per QP; auto: a session where the solver has one "
        "(default: %(default)s)",
    )
    demo.add_argument(
        "--delta",
        type=risk_level,
        default=0.01,
        help="collision probability allowed per constraint (stage and pedestrian), "
        "in (0, 0.5] (default: %(default)s)",
    )
    demo.add_argument(
        "--horizon",
        type=int_at_least(1),
        default=25,
        help="planning horizon N in steps of 0.1 s (default: %(default)s = 2.5 s)",
    )
    demo.add_argument(
        "--max-iterations",
        type=int_at_least(1),
        default=10,
        help="SQP iterations per step, 1 = real-time iteration (default: %(default)s)",
    )
    demo.add_argument(
        "--max-steps",
        type=int_at_least(1),
        default=200,
        help="closed-loop steps of 0.1 s at most (default: %(default)s = 20 s)",
    )
    demo.add_argument(
        "--q-pos",
        type=nonnegative_float,
        default=0.05,
        help="position process noise of the prediction [m per step] (default: %(default)s)",
    )
    demo.add_argument(
        "--q-vel",
        type=nonnegative_float,
        default=0.05,
        help="velocity process noise of the prediction [m/s per step] (default: "
        "%(default)s; the seed's 0.2 makes far stages infeasible: the planner then "
        "reports constraints_violated)",
    )
    demo.add_argument(
        "--plot",
        metavar="PATH",
        type=output_file(needs="matplotlib"),
        help="write a PNG of the run (needs matplotlib)",
    )
    demo.add_argument(
        "--json",
        metavar="PATH",
        type=output_file(stdout_ok=True),
        help="write the summary as JSON; '-' = stdout (implies --quiet)",
    )
    demo.add_argument("--quiet", action="store_true", help="no per-step lines and no summary")
    demo.set_defaults(func=_demo)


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
    _add_demo(sub)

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
        from sqpnav.bench.cli import register_qp
    except ImportError:
        pass
    else:
        register_qp(bench_sub)
    from sqpnav.bench.plan import register_plan

    register_plan(bench_sub)
    try:
        from sqpnav.sim.cli import register_crowd, register_guarantee, register_render
    except ImportError:
        pass
    else:
        register_crowd(bench_sub)
        register_guarantee(bench_sub)
        register_render(sub)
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
