"""Command line of ``sqpnav bench qp`` (also ``python -m sqpnav.cli.bench_qp qp ...``).

Every option value is checked while parsing (solver ids, presets, counts,
time limit, output paths), so a bad value stops the command with a one-line
error and exit code 2 before any problem is built or solved.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import shlex
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from sqpnav.bench.problems import export_npz, problem_set
from sqpnav.bench.runner import bench_solvers, load_results, run_benchmark, save_results
from sqpnav.cli.options import (
    MAX_COUNT,
    CliParser,
    ParagraphFormatter,
    ProgressBar,
    fail,
    float_in,
    int_at_least,
    name_list,
    output_file,
)
from sqpnav.cli.options import console as make_console
from sqpnav.errors import InputError
from sqpnav.solvers.tolerances import PRESETS

__all__ = ["main", "register_qp", "run_qp"]

_PROG = "sqpnav bench qp"

_DESCRIPTION = """\
Benchmark QP solvers on a deterministic set of the planner's own QPs.

Problems: 'step-*' are single planner QPs (horizon N, M obstacles, isotropic or
elliptic covariances, obstacles near the path or not); 'cl-*' are consecutive QPs
of a closed-loop run, each solved from a cold start (/cold) and from the planner's
warm start (/warm). --quick keeps a small subset (a few seconds per solver);
'sqpnav bench qp list [--quick]' prints the problems.

Solver ids: '<name>' is the planner's path for that solver (the persistent
session backend for piqp, clarabel, osqp and proxqp; a qpsolvers one-shot call
otherwise); '<name>-oneshot' is the one-shot path of a solver that has a session.

A solve succeeds when the solver reports solved, the relative primal/dual
residuals and duality gap are within the preset's tolerance (low 1e-3,
default 1e-5, high 1e-7) and, with --time-limit, it finished in time; it is
correct when it also matches the reference objective (Clarabel at 1e-10,
cross-checked with cvxpy) within 10x the tolerance.

stdout: the summary table per (solver, preset) - problems, success and correct
rates, median / p95 / shifted geometric mean (shift 1 ms) runtime [ms], median
iterations - and the warm vs cold table. The progress bar goes to stderr.

--json: {results: one row per (problem, solver, preset) with problem, family,
solver, preset, start, n, m, found, status, raw_status, success, correct,
runtime_ms, build_ms, solve_ms, iterations, primal_residual, dual_residual,
duality_gap, objective, objective_error; summary: the table's rows; warm_vs_cold;
references: {problem: {objective, status, cvxpy_objective, agree}}; meta:
{shift_ms, time_limit_s, presets}; config: the options and parameters of the
run}. The --report ends with the same config. Infinite numbers are written as "inf",
undefined ones as null. An existing --json file is read first and its rows are
kept (resume), unless --rerun.

--csv: the result rows. --report: Markdown with the tables, definitions and
failures. --plot: PNG of the share of problems solved within a runtime, per
solver (one panel per preset).

Exit code: 0 done, 2 bad option or an output that cannot be written, 130
interrupted (Ctrl-C: the rows solved so far are in --json, and rerunning the same
command solves only the rest), 141 stdout closed early (| head)."""


def _name_filters(text: str) -> list[str]:
    names = [s.strip() for s in text.split(",")]
    if any(not s for s in names):
        raise argparse.ArgumentTypeError(f"must be comma-separated name parts, got {text!r}")
    return names


def register_qp(bench_subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``qp`` subcommand to an argparse subparsers object (sets ``func``)."""
    p = bench_subparsers.add_parser(
        "qp",
        help="benchmark QP solvers on the planner's own QPs",
        description=_DESCRIPTION,
        formatter_class=ParagraphFormatter,
    )
    p.add_argument(
        "action",
        nargs="?",
        default="run",
        choices=("run", "list", "export"),
        help="run: the benchmark (default); list: print the selected problems (name, "
        "variables n, constraints m, family); export: write them as .npz files to --out "
        "(list and export ignore --solver, --preset and the output options)",
    )
    p.add_argument(
        "--solver",
        action="extend",
        metavar="ID[,ID...]",
        type=name_list(bench_solvers, "solver"),
        help="solver ids, comma-separated or repeated: a session backend (piqp, clarabel, "
        "osqp, proxqp), another qpsolvers solver (scs, highs, ...) or the one-shot path "
        "<name>-oneshot; default: every installed one",
    )
    p.add_argument(
        "--preset",
        action="extend",
        metavar="NAME[,NAME...]",
        type=name_list(lambda: list(PRESETS), "preset"),
        help="tolerance presets, comma-separated or repeated: "
        + ", ".join(f"{k} ({v:g})" for k, v in PRESETS.items())
        + "; default: all, or 'default' with --quick",
    )
    p.add_argument(
        "--problems",
        action="extend",
        metavar="TEXT[,TEXT...]",
        type=_name_filters,
        help="keep the problems whose name contains one of these (comma-separated or "
        "repeated); default: all",
    )
    p.add_argument(
        "--limit",
        type=int_at_least(1, MAX_COUNT),
        metavar="K",
        help=f"at most K problems (after --problems), 1..{MAX_COUNT}; default: no limit",
    )
    p.add_argument(
        "--quick", action="store_true", help="the small problem subset (a few seconds per solver)"
    )
    p.add_argument(
        "--time-limit",
        type=float_in(0.0, 86400.0, low_open=True),
        default=None,
        metavar="SECONDS",
        help="time limit per solve [s], in (0, 86400]; passed to the solvers that take one (osqp, "
        "clarabel, scs, highs); a slower solve counts as failed for every solver, and "
        "as this time in the shifted geometric mean; default: none",
    )
    p.add_argument(
        "--json",
        dest="json_path",
        metavar="PATH",
        type=output_file(stdout_ok=True),
        help="results file: read first to resume (rows already there are not solved "
        "again), then written; '-' = write to stdout (the tables go to stderr)",
    )
    p.add_argument(
        "--csv",
        dest="csv_path",
        metavar="PATH",
        type=output_file(),
        help="write all result rows as CSV",
    )
    p.add_argument(
        "--report",
        dest="report_path",
        metavar="PATH",
        type=output_file(),
        help="write a Markdown report",
    )
    p.add_argument(
        "--plot",
        dest="plot_path",
        metavar="PATH",
        type=output_file(needs="matplotlib", image=True),
        help="write the runtime profile as PNG (needs matplotlib)",
    )
    p.add_argument(
        "--rerun",
        action="store_true",
        help="solve again the rows already in the --json file (and replace them)",
    )
    p.add_argument(
        "--out",
        default="bench_qp_npz",
        metavar="DIR",
        help="directory for `export`, created if missing (default: %(default)s)",
    )
    p.add_argument(
        "--no-cross-check",
        action="store_true",
        help="skip the cvxpy cross-check of the reference objectives (needed when cvxpy "
        "is not installed)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run_qp)
    return p


def _check_out_dir(text: str) -> str | None:
    """Why ``text`` cannot be the export directory, or ``None`` when it can."""
    d = Path(text)
    if d.exists():
        if not d.is_dir():
            return f"{text!r} is not a directory"
        probe = d
    else:
        probe = d.parent
        if not probe.is_dir():
            return f"cannot create {text!r}: {str(probe)!r} is not an existing directory"
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        return f"cannot write in {str(probe)!r}: {exc.strerror or exc}"
    return None


def _resume(path: str) -> dict[str, Any] | str:
    """The results document to resume from, or an error message."""
    if path == "-":
        return {}
    try:
        doc = load_results(path)
    except (OSError, UnicodeDecodeError) as exc:
        return f"cannot read {path!r}: {exc}"
    except json.JSONDecodeError as exc:
        return f"{path!r} is not a bench qp results file (invalid JSON: {exc})"
    except InputError as exc:
        return str(exc)
    except (AttributeError, TypeError, KeyError):
        return f"{path!r} is not a bench qp results file"
    if not isinstance(doc, dict) or not isinstance(doc.get("results", []), list):
        return f"{path!r} is not a bench qp results file"
    keys = ("problem", "solver", "preset")
    if any(
        not isinstance(r, dict) or any(k not in r for k in keys) for r in doc.get("results", [])
    ):
        return f"{path!r} is not a bench qp results file (rows without problem/solver/preset)"
    return doc


def run_qp(args: argparse.Namespace) -> int:
    """Handler of ``sqpnav bench qp``; returns the exit status (0 done, 2 bad option)."""
    to_stdout = args.json_path == "-"
    console = make_console(stderr=to_stdout)
    if args.action == "export":
        why = _check_out_dir(args.out)
        if why:
            return fail(_PROG, f"argument --out: {why}")
    previous: dict[str, Any] = {}
    if args.action == "run":
        if not args.no_cross_check and importlib.util.find_spec("cvxpy") is None:
            return fail(
                _PROG,
                "the reference cross-check needs cvxpy: pip install cvxpy, or pass "
                "--no-cross-check",
            )
        if args.json_path:
            loaded = _resume(args.json_path)
            if isinstance(loaded, str):
                return fail(_PROG, f"argument --json: {loaded}")
            previous = loaded
    problems = problem_set(args.quick, args.problems, args.limit)
    if not problems:
        return fail(
            _PROG,
            f"argument --problems: no problem name contains any of {args.problems}"
            f"{' in the --quick set' if args.quick else ''}; "
            f"'sqpnav bench qp list{' --quick' if args.quick else ''}' prints the names",
        )
    if args.action == "list":
        for pb in problems:
            n, m = pb.size
            console.print(f"{pb.name:48s} n={n:5d} m={m:5d} {pb.family}", highlight=False)
        console.print(f"{len(problems)} problems")
        return 0
    if args.action == "export":
        for pb in problems:
            export_npz(pb, args.out)
        console.print(f"exported {len(problems)} problems to {args.out}/")
        return 0
    solvers = list(dict.fromkeys(args.solver or bench_solvers()))
    presets = list(dict.fromkeys(args.preset or (["default"] if args.quick else list(PRESETS))))
    total = len(solvers) * len(presets) * len(problems)
    t0 = time.perf_counter()
    show = not args.no_progress and sys.stderr.isatty()
    json_file = args.json_path if args.json_path and args.json_path != "-" else None
    with ProgressBar(total, show, "solving", transient=True) as bar:
        doc = run_benchmark(
            problems,
            solvers,
            presets,
            previous,
            rerun=args.rerun,
            time_limit=args.time_limit,
            cross_check=not args.no_cross_check,
            progress=lambda msg: bar.advance(description=msg[:60]),
            # rows are saved as they come (atomically, at most every second, and on
            # Ctrl-C): an interrupted run resumes from the file
            checkpoint=None if json_file is None else lambda d: save_results(d, json_file),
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
    from sqpnav.cli.parameters import recorded_config

    doc["config"] = recorded_config(args)
    try:
        if args.json_path == "-":
            with tempfile.TemporaryDirectory() as tmp:
                save_results(doc, Path(tmp) / "results.json")
                sys.stdout.write((Path(tmp) / "results.json").read_text() + "\n")
                sys.stdout.flush()
        elif args.json_path:
            save_results(doc, args.json_path)
        if args.csv_path:
            write_csv(doc["results"], args.csv_path)
        if args.report_path:
            Path(args.report_path).write_text(markdown_report(doc, command.strip()))
        if args.plot_path:
            profile_png(doc["results"], args.plot_path)
    except OSError as exc:
        return fail(_PROG, f"cannot write the output: {exc}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m sqpnav.cli.bench_qp qp ...``; returns the exit status."""
    from sqpnav.cli.parameters import install_parameter_options, resolve_parameters
    from sqpnav.errors import SqpnavError

    parser = CliParser(prog="sqpnav")  # the `sqpnav bench qp` layout, so --set bench.qp.* works
    bench = parser.add_subparsers(dest="command", required=True).add_parser("bench")
    register_qp(bench.add_subparsers(dest="bench_command", required=True))
    install_parameter_options(parser)
    argv = ["bench", *(sys.argv[1:] if argv is None else argv)]
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    args.argv = argv
    try:
        resolve_parameters(parser, args, argv)
        return int(args.func(args))
    except SqpnavError as exc:
        return fail(_PROG, str(exc))


if __name__ == "__main__":
    sys.exit(main())
