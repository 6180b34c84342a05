"""Closed-loop planner timing (``sqpnav bench plan``).

One case is a closed loop of ``steps`` control steps of :class:`~sqpnav.Planner`
with horizon ``N`` among ``M`` people of a seeded crossing crowd, the robot
driving from the origin to a goal 7 m ahead at ``dt = 0.1`` s. Each step is
timed from the constant-velocity prediction to the returned control
(prediction, linearization, assembly, solves, line search, fallback), and the
QP solver's own time for the same step (value update + solve in the session,
as the backend reports it) is recorded beside it, so ``plan / solver`` is the
Python overhead factor of that step.

``mode="rti"`` is real-time iteration (``max_iterations = 1``: one QP per step
unless the multistart runs), ``mode="sqp"`` iterates to convergence
(``max_iterations = 10``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from sqpnav._validation import nonnegative_int, positive, positive_int
from sqpnav.config import TOLERANCE_PRESETS, PlannerConfig, SQPSettings
from sqpnav.errors import ConfigError
from sqpnav.models import Unicycle
from sqpnav.planner import Planner
from sqpnav.prediction import GaussianPrediction
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.base import QPResult, WarmStart

__all__ = [
    "BOX_DENSITY",
    "DT",
    "GOAL",
    "MODES",
    "crossing_crowd",
    "fit_exponent",
    "run_plan_bench",
    "time_closed_loop",
    "time_sampling",
]

#: control period of the benchmark loops [s]
DT = 0.1
#: the robot's goal [m]; it starts at the origin facing +x
GOAL = (7.0, 0.0)
#: initial track covariance of every person (x, y, vx, vy) [m², m²/s²]
TRACK_COVARIANCE = np.diag([0.15**2, 0.15**2, 0.3**2, 0.3**2])
#: person radius [m]
PERSON_RADIUS = 0.3
#: people per m² of the default crowd box (10 people in 4.5 m × 5 m)
BOX_DENSITY = 10 / 22.5
#: benchmark modes and the planner's ``max_iterations`` for each
MODES: dict[str, int] = {"rti": 1, "sqp": 10}


def crossing_crowd(M: int, seed: int = 0, density: float | None = None) -> np.ndarray:
    """Initial constant-velocity states (M, 4) of people crossing the robot's way [m, m/s].

    ``density=None``: the fixed box x ∈ [1.5, 6], y ∈ [−2.5, 2.5] m (denser with
    ``M``); else the box grows along x to hold ``M`` people at ``density`` [1/m²].
    Walking speeds across the robot's path are 0.3–0.8 m/s, either direction.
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


def _prediction(people: np.ndarray, N: int) -> GaussianPrediction:
    M = people.shape[0]
    return GaussianPrediction.constant_velocity(
        people,
        np.broadcast_to(TRACK_COVARIANCE, (M, 4, 4)),
        np.full(M, PERSON_RADIUS),
        N,
        DT,
        q_pos=0.05,
        q_vel=0.05,
    )


def time_closed_loop(
    N: int,
    M: int,
    steps: int,
    max_iterations: int,
    preset: str = "default",
    solver: str | None = None,
    density: float | None = None,
    prune: bool = True,
    seed: int = 0,
    record: bool = False,
    sqp: SQPSettings | None = None,
) -> dict[str, Any]:
    """Time ``steps`` closed-loop planning steps; medians over the steps.

    Returns a dict with ``N``, ``M``, ``solver``, ``max_iterations``, ``steps``,
    ``plan_ms`` / ``plan_p95_ms`` / ``plan_max_ms`` (wall time per step),
    ``solver_ms`` (the backend's update + solve time per step), ``overhead_ratio``
    (median of plan / solver per step), ``qps_per_step``, ``solver_ms_per_qp``,
    ``iterations_per_qp``, ``solver_ms_per_iteration`` (medians) and
    ``statuses`` (plan status → count), and, so that a faster setting cannot
    hide a worse plan, ``goal_distance`` [m] (robot to goal after the last
    step) and ``min_clearance`` [m] (smallest distance between the robot's and
    a person's disc over the steps, the people moving exactly at their
    predicted mean velocity). With ``record=True`` also ``calls``: every
    ``(qp, warm_start, iterations)`` the backend was given, in order.
    ``sqp``: the planner's :class:`~sqpnav.config.SQPSettings` (default: its defaults).
    """
    cfg = PlannerConfig(
        solver=solver or PlannerConfig().solver,
        horizon=N,
        dt=DT,
        max_iterations=max_iterations,
        tolerance=preset,
        max_obstacles=M or None,
        prune_unreachable=prune,
        sqp=sqp if sqp is not None else SQPSettings(),
    )
    planner = Planner(cfg)
    solve = planner.backend.solve
    step_ms: list[float] = []
    step_its: list[int] = []
    calls: list[tuple[Any, Any, int]] = []

    def timed(qp: QuadraticProgram, warm: WarmStart | None = None) -> QPResult:
        r = solve(qp, warm)
        step_ms.append(r.setup_ms + r.solve_ms)
        step_its.append(r.iterations or 0)
        if record:
            calls.append((qp, warm, r.iterations or 0))
        return r

    planner.backend.solve = timed  # type: ignore[method-assign]
    people = crossing_crowd(M, seed=seed, density=density)
    x = np.zeros(3)
    model = Unicycle()
    total, solver_ms, n_qp, n_it = [], [], [], []
    statuses: dict[str, int] = {}
    clearance = np.inf
    for _ in range(steps):
        step_ms.clear()
        step_its.clear()
        t0 = time.perf_counter()
        r = planner.plan(x, GOAL, _prediction(people, N))
        total.append((time.perf_counter() - t0) * 1e3)
        solver_ms.append(sum(step_ms))
        n_qp.append(len(step_ms))
        n_it.append(sum(step_its))
        statuses[r.status.value] = statuses.get(r.status.value, 0) + 1
        x = model.step(x, r.control, DT)
        people[:, :2] += DT * people[:, 2:]
        if M:
            gap = np.hypot(*(people[:, :2] - x[:2]).T) - PERSON_RADIUS - cfg.robot_radius
            clearance = min(clearance, float(gap.min()))
    tot, sol = np.array(total), np.array(solver_ms)
    qps, its = np.maximum(np.array(n_qp), 1), np.maximum(np.array(n_it), 1)
    out: dict[str, Any] = {
        "N": N,
        "M": M,
        "solver": cfg.solver,
        "max_iterations": max_iterations,
        "steps": steps,
        "plan_ms": float(np.median(tot)),
        "plan_p95_ms": float(np.percentile(tot, 95)),
        "plan_max_ms": float(tot.max()),
        "solver_ms": float(np.median(sol)),
        "overhead_ratio": float(np.median(tot / np.maximum(sol, 1e-9))),
        "qps_per_step": float(np.median(n_qp)),
        "solver_ms_per_qp": float(np.median(sol / qps)),
        "iterations_per_qp": float(np.median(np.array(n_it) / qps)),
        "solver_ms_per_iteration": float(np.median(sol / its)),
        "statuses": statuses,
        "goal_distance": float(np.hypot(x[0] - GOAL[0], x[1] - GOAL[1])),
        "min_clearance": clearance,
    }
    if record:
        out["calls"] = calls
    return out


def time_sampling(N: int, M: int, steps: int, seed: int = 0) -> float:
    """Median plan time [ms] of the seed's sampling planner on the same crowd loop."""
    from sqpnav.baselines.sampling import SamplingConfig, SeedSamplingPlanner

    planner = SeedSamplingPlanner(SamplingConfig(horizon=N, dt=DT))
    people = crossing_crowd(M, seed=seed)
    x = np.zeros(3)
    model = Unicycle()
    ts = []
    for _ in range(steps):
        pred = _prediction(people, N)
        t0 = time.perf_counter()
        r = planner.plan(x, GOAL, pred)
        ts.append((time.perf_counter() - t0) * 1e3)
        x = model.step(x, r.control, DT)
        people[:, :2] += DT * people[:, 2:]
    return float(np.median(ts))


def fit_exponent(rows: Sequence[dict[str, Any]], key: str = "plan_ms") -> float:
    """Least-squares slope of ``log(row[key])`` against ``log(N·M)``.

    Needs at least two distinct ``N·M`` values (else ``nan``); rows with
    ``M = 0`` are left out.
    """
    pts = [(r["N"] * r["M"], r[key]) for r in rows if r["M"] > 0 and r[key] > 0]
    if len({p[0] for p in pts}) < 2:
        return float("nan")
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def _check_cases(
    solvers: Sequence[str],
    horizons: Sequence[int],
    obstacles: Sequence[int],
    modes: Sequence[str],
    steps: int,
    repeats: int,
    preset: str,
    density: float | None,
) -> None:
    from sqpnav.solvers.registry import available_solvers

    known = available_solvers()
    for s in solvers:
        if s not in known:
            raise ConfigError(f"solver must be one of {', '.join(known)}, got {s!r}")
    for n in horizons:
        positive_int("horizon", n)
    for m in obstacles:
        nonnegative_int("obstacles", m)
    for mode in modes:
        if mode not in MODES:
            raise ConfigError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    positive_int("steps", steps)
    positive_int("repeats", repeats)
    if preset not in TOLERANCE_PRESETS:
        raise ConfigError(f"preset must be one of {', '.join(TOLERANCE_PRESETS)}, got {preset!r}")
    if density is not None:
        positive("density", density)


def run_plan_bench(
    solvers: Sequence[str],
    horizons: Sequence[int] = (25,),
    obstacles: Sequence[int] = (10,),
    modes: Sequence[str] = ("rti", "sqp"),
    steps: int = 40,
    repeats: int = 1,
    preset: str = "default",
    density: float | None = None,
    prune: bool = True,
    sampling: bool = False,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
    sqp: SQPSettings | None = None,
) -> dict[str, Any]:
    """Every (solver, mode, N, M) closed loop; the run with the median plan time of ``repeats``.

    Returns ``{"rows": [...], "exponents": [...], "sampling": [...]}``: one row
    per case (see :func:`time_closed_loop`, plus ``mode`` and ``plan_ms_runs``);
    per (solver, mode) the fitted exponents of plan and solver time against
    ``N·M`` (``nan`` for a single ``N·M``); with ``sampling=True`` the seed
    sampling planner's median per (N, M) and its ratio to each row.
    Raises :class:`~sqpnav.errors.ConfigError` for bad arguments before any run.
    """
    _check_cases(solvers, horizons, obstacles, modes, steps, repeats, preset, density)
    if sqp is not None and not isinstance(sqp, SQPSettings):
        raise ConfigError(f"sqp must be an SQPSettings, got {type(sqp).__name__}")
    rows: list[dict[str, Any]] = []
    for solver in solvers:
        for mode in modes:
            for N in horizons:
                for M in obstacles:
                    runs = []
                    for _ in range(repeats):
                        runs.append(
                            time_closed_loop(
                                int(N), int(M), steps, MODES[mode], preset, solver,
                                density, prune, seed, sqp=sqp,
                            )
                        )  # fmt: skip
                        if progress is not None:
                            progress(f"{solver} {mode} N={N} M={M}")
                    runs.sort(key=lambda r: r["plan_ms"])
                    row = {"mode": mode, **runs[len(runs) // 2]}
                    row["plan_ms_runs"] = [r["plan_ms"] for r in runs]
                    rows.append(row)
    exponents = []
    for solver in solvers:
        for mode in modes:
            sel = [r for r in rows if r["solver"] == solver and r["mode"] == mode]
            exponents.append(
                {
                    "solver": solver,
                    "mode": mode,
                    "plan": fit_exponent(sel, "plan_ms"),
                    "solver_time": fit_exponent(sel, "solver_ms"),
                }
            )
    samp = []
    if sampling:
        for N in horizons:
            for M in obstacles:
                ms = time_sampling(int(N), int(M), min(steps, 20), seed)
                samp.append({"N": int(N), "M": int(M), "plan_ms": ms})
                if progress is not None:
                    progress(f"sampling N={N} M={M}")
                for r in rows:
                    if r["N"] == N and r["M"] == M:
                        r["sampling_ratio"] = ms / r["plan_ms"]
    return {"rows": rows, "exponents": exponents, "sampling": samp}


# ------------------------------------------------------------------ command line
def register_plan(bench_subparsers: Any) -> Any:
    """Add the ``plan`` subcommand to an argparse subparsers object (sets ``func``)."""
    from sqpnav.cli import (
        ParagraphFormatter,
        int_at_least,
        int_list,
        name_list,
        output_file,
        positive_float,
        solver_name,
    )

    p = bench_subparsers.add_parser(
        "plan",
        help="time Planner.plan in closed loop per solver, horizon and crowd size",
        formatter_class=ParagraphFormatter,
        description="Time the planner in closed loop. Each case runs --steps control steps "
        "(dt = 0.1 s) of a robot driving from the origin to (7, 0) m through a seeded crowd "
        "crossing its way, and reports per step the wall time of Planner.plan (constant-"
        "velocity prediction to returned control) and the QP solver's own time for the same "
        "step (value update + solve), medians over the steps; plan/solver is the Python "
        "overhead factor. Cases: every --solver x --mode x --horizon x --obstacles. With "
        "several N·M values the fitted exponent of time vs N·M is printed.\n"
        "\n"
        "stdout: one table row per case (solver, mode, N, M, plan ms median and p95, solver "
        "ms, plan/solver, QPs per step, solver iterations per QP, distance to the goal "
        "after the last step [m], smallest robot-person clearance [m], plan statuses).\n"
        "\n"
        "--json: {command, environment: {python, machine, cpus, numpy}, rows: one per case "
        "with solver, mode, N, M, max_iterations, steps, plan_ms, plan_p95_ms, plan_max_ms, "
        "solver_ms, overhead_ratio, qps_per_step, solver_ms_per_qp, iterations_per_qp, "
        "solver_ms_per_iteration, statuses, goal_distance, min_clearance, plan_ms_runs (and "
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
        type=int_list(1),
        default=[25],
        help="comma list of horizons N [steps of 0.1 s]; default: 25",
    )
    p.add_argument(
        "--obstacles",
        type=int_list(0),
        default=[10],
        help="comma list of crowd sizes M [people]; default: 10",
    )
    p.add_argument(
        "--steps", type=int_at_least(1), default=40, help="closed-loop steps per case (default 40)"
    )
    p.add_argument(
        "--repeats",
        type=int_at_least(1),
        default=1,
        help="runs per case; the run with the median plan time is reported (default 1)",
    )
    p.add_argument(
        "--preset",
        choices=TOLERANCE_PRESETS,
        default="default",
        help="solver tolerance preset (default: default)",
    )
    p.add_argument(
        "--density",
        type=positive_float,
        help="people per m² in a crowd box that grows with M (default: a fixed "
        "4.5 m x 5 m box, denser with M)",
    )
    p.add_argument(
        "--no-prune", action="store_true", help="keep every person in the QP (no reach pruning)"
    )
    p.add_argument(
        "--sampling",
        action="store_true",
        help="also time the seed's sampling planner on the same crowd and print the ratio",
    )
    p.add_argument("--seed", type=int_at_least(0), default=0, help="crowd seed (default 0)")
    p.add_argument(
        "--multistart-backoff",
        type=int_at_least(0),
        default=0,
        metavar="K",
        help="SQPSettings.multistart_backoff: skip fruitless multistarts for up to K steps "
        "(default 0: the planner's default, off)",
    )
    p.add_argument(
        "--line-search",
        choices=("on", "off"),
        default="on",
        help="SQPSettings.line_search: off takes full QP steps (plain RTI); default on, "
        "the planner's default",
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
        f"{'solver':>9} {'mode':>4} {'N':>4} {'M':>3} {'plan ms':>8} {'p95':>7} "
        f"{'solver ms':>9} {'plan/solver':>11} {'QPs/step':>8} {'iter/QP':>7} "
        f"{'goal m':>6} {'clear m':>7}  statuses"
    )
    lines = [head, "-" * len(head)]
    for r in doc["rows"]:
        st = ", ".join(f"{k} {v}" for k, v in sorted(r["statuses"].items()))
        lines.append(
            f"{r['solver']:>9} {r['mode']:>4} {r['N']:>4} {r['M']:>3} {r['plan_ms']:8.3f} "
            f"{r['plan_p95_ms']:7.2f} {r['solver_ms']:9.3f} {r['overhead_ratio']:11.2f} "
            f"{r['qps_per_step']:8.0f} {r['iterations_per_qp']:7.1f} "
            f"{r['goal_distance']:6.2f} {r['min_clearance']:7.2f}  {st}"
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

    from sqpnav.cli import ProgressBar, write_json

    solvers = args.solver or [PlannerConfig().solver]
    total = len(solvers) * len(args.mode) * len(args.horizon) * len(args.obstacles)
    total = total * args.repeats + (len(args.horizon) * len(args.obstacles) if args.sampling else 0)
    kwargs: dict[str, Any] = dict(
        solvers=solvers,
        horizons=args.horizon,
        obstacles=args.obstacles,
        modes=args.mode,
        steps=args.steps,
        repeats=args.repeats,
        preset=args.preset,
        density=args.density,
        prune=not args.no_prune,
        sampling=args.sampling,
        seed=args.seed,
        sqp=SQPSettings(
            multistart_backoff=args.multistart_backoff, line_search=args.line_search == "on"
        ),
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
        }
        write_json(doc, args.json_path, indent=1)
    return 0
