"""Closed-loop planner timing (``sqpnav bench plan``).

One case is a closed loop of ``steps`` control steps of :class:`~sqpnav.Planner`
with horizon ``N`` among ``M`` people of a seeded crossing crowd, the robot
driving from the origin to a goal 7 m ahead (``goal_distance``) at ``dt = 0.1`` s. Each step is
timed from the constant-velocity prediction to the returned control
(prediction, linearization, assembly, solves, line search, fallback), and the
QP solver's own time for the same step (value update + solve in the session,
as the backend reports it) is recorded beside it, so ``plan / solver`` is the
Python overhead factor of that step.

With ``static_map=True`` the planner also gets :func:`bench_map` (a 2.6 m
corridor along the robot's way; the people are not constrained by it) and its
static-obstacle term: ``static_maps=(False, True)`` times both in one run,
alternating, for the A/B of the term's cost.

``mode="rti"`` is real-time iteration (``max_iterations = 1``: one QP per step
unless the multistart runs), ``mode="sqp"`` iterates to convergence
(``max_iterations = 10``).

The deadline case of issue 13 is ``N = 25``, ``M = 10``, ``q_vel = 0.2``, a goal
12 m ahead and ``PlannerConfig(time_budget_ms=20)`` (:data:`DEADLINE_CASE`); its
rows report the 99th percentile of the wall time (``plan_p99_ms``) beside the
process CPU time (``plan_cpu_ms``, ``plan_cpu_p99_ms``), so that a loaded
machine shows as wall time above CPU time.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from sqpnav._validation import nonnegative, nonnegative_int, positive, positive_int
from sqpnav.config import MAX_OBSTACLES, TOLERANCE_PRESETS, PlannerConfig, SQPSettings
from sqpnav.errors import ConfigError
from sqpnav.maps import ObstacleCells, OccupancyGrid
from sqpnav.models import Unicycle
from sqpnav.planner import Planner
from sqpnav.prediction import GaussianPrediction
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.base import QPResult, WarmStart

__all__ = [
    "BOX_DENSITY",
    "DEADLINE_CASE",
    "DT",
    "GOAL",
    "MODES",
    "bench_map",
    "crossing_crowd",
    "fit_exponent",
    "run_plan_bench",
    "step_minimum_spread",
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
#: process noise of the people's constant-velocity prediction [m²/s, m²/s³] (default rows)
Q_POS, Q_VEL = 0.05, 0.05
#: the deadline case of issue 13: horizon, people, velocity noise [m²/s³], goal
#: distance [m], time budget [ms], closed-loop steps
DEADLINE_CASE: dict[str, float] = {
    "N": 25,
    "M": 10,
    "q_vel": 0.2,
    "goal_distance": 12.0,
    "time_budget_ms": 20.0,
    "steps": 150,
}


def bench_map(resolution: float = 0.05) -> OccupancyGrid:
    """The map of ``static_map=True``: a 2.6 m corridor on the robot's way (an OccupancyGrid).

    Walls along ``|y| ≥ 1.3`` m from x = −2 to 10 m at ``resolution`` [m]: within
    the term's search radius of the robot's way, so the rows are written and
    active, and close enough to bound the robot's dodges round the crowd.
    """
    boxes = [
        [(-2.0, 1.3), (10.0, 1.3), (10.0, 1.8), (-2.0, 1.8)],
        [(-2.0, -1.8), (10.0, -1.8), (10.0, -1.3), (-2.0, -1.3)],
    ]
    return OccupancyGrid.from_polygons(boxes, resolution, (-2.0, -2.0, 10.0, 2.0))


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


def _prediction(people: np.ndarray, N: int, q_vel: float = Q_VEL) -> GaussianPrediction:
    M = people.shape[0]
    return GaussianPrediction.constant_velocity(
        people,
        np.broadcast_to(TRACK_COVARIANCE, (M, 4, 4)),
        np.full(M, PERSON_RADIUS),
        N,
        DT,
        q_pos=Q_POS,
        q_vel=q_vel,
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
    base: PlannerConfig | None = None,
    static_map: bool = False,
    goal_distance: float = GOAL[0],
    q_vel: float = Q_VEL,
    per_step: bool = False,
    between_steps: Callable[[], None] | None = None,
) -> dict[str, Any]:
    """Time ``steps`` closed-loop planning steps; medians over the steps.

    Returns a dict with ``N``, ``M``, ``solver``, ``max_iterations``, ``steps``,
    ``plan_ms`` / ``plan_p95_ms`` / ``plan_max_ms`` (wall time per step),
    ``solver_ms`` (the backend's update + solve time per step), ``overhead_ratio``
    (median of plan / solver over the steps that ran the solver; ``None`` when
    no step did, e.g. every solve cut by the deadline), ``qps_per_step``, ``solver_ms_per_qp``,
    ``iterations_per_qp``, ``solver_ms_per_iteration`` (medians) and
    ``statuses`` (plan status → count), and, so that a faster setting cannot
    hide a worse plan, ``goal_distance`` [m] (robot to goal after the last
    step) and ``min_clearance`` [m] (smallest distance between the robot's and
    a person's disc over the steps, the people moving exactly at their
    predicted mean velocity). With ``record=True`` also ``calls``: every
    ``(qp, warm_start, iterations)`` the backend was given, in order.
    Also ``plan_p99_ms``, ``p95_over_median`` (wall time), ``plan_cpu_p99_ms``
    and ``plan_cpu_p95_ms`` (99th and 95th percentiles of the process CPU time per
    step), ``cpu_p95_over_median`` (the same ratio in CPU time: the work's spread,
    which a loaded machine's wall times hide), ``time_budget_ms``
    (the planner's budget, ``None``: none) and ``deadline_steps`` (steps the budget
    cut short). ``goal_distance`` [m]: the goal is ``(goal_distance, 0)``;
    ``q_vel`` [m²/s³]: velocity process noise of the people's prediction.
    ``sqp``: the planner's :class:`~sqpnav.config.SQPSettings` (default: the
    base's). ``base``: the :class:`~sqpnav.config.PlannerConfig` the case's
    settings (solver, N, dt, iterations, preset, capacity, pruning) replace
    fields of (default: ``PlannerConfig()``). ``static_map``: plan with
    :func:`bench_map` (row key ``static_map``; ``min_wall_clearance`` [m], the
    smallest distance of the robot's disc to the map's cells). ``plan_cpu_ms``:
    the process CPU time per step (median), beside the wall time.
    ``arrival_step``, ``travel_steps``, ``travel_p95_over_median``,
    ``travel_cpu_p95_over_median``, ``travel_overhead_ratio``: the same ratios
    over the steps before the robot first came within its radius of the goal
    (the default loop of 200 steps reaches a goal 7 m ahead in about 80: the
    rest are plans at rest on the goal).
    ``per_step=True`` adds ``per_step``: per step (lists of length ``steps``)
    ``plan_ms``, ``cpu_ms``, ``solver_ms``, ``qps``, ``iterations`` (the solver
    iterations of the step's QPs, summed), ``status`` and ``start_s`` (the
    :func:`time.perf_counter` reading at the start of the plan [s], to match
    events such as garbage collections to steps). ``between_steps``: called
    after every step's timing (e.g. a reference workload timed between the
    steps, to see the machine's own speed over the run).
    """
    start = base if base is not None else PlannerConfig()
    cfg = start.replace(
        solver=solver or start.solver,
        horizon=N,
        dt=DT,
        max_iterations=max_iterations,
        tolerance=preset,
        # pre-sized pattern (larger crowds grow it by doubling)
        max_obstacles=min(M, MAX_OBSTACLES) or None,
        prune_unreachable=prune,
        sqp=sqp if sqp is not None else start.sqp,
    )
    cells = _bench_cells() if static_map else None
    planner = Planner(cfg, static_map=cells)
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
    goal = (float(goal_distance), 0.0)
    x = np.zeros(3)
    model = Unicycle()
    total, cpu, solver_ms, n_qp, n_it = [], [], [], [], []
    statuses: dict[str, int] = {}
    clearance = wall_clearance = np.inf
    cut = 0
    arrival: int | None = None
    step_status: list[str] = []
    step_start: list[float] = []
    for k in range(steps):
        step_ms.clear()
        step_its.clear()
        pred = _prediction(people, N, q_vel)
        c0 = time.process_time()
        t0 = time.perf_counter()
        r = planner.plan(x, goal, pred)
        total.append((time.perf_counter() - t0) * 1e3)
        cpu.append((time.process_time() - c0) * 1e3)
        if between_steps is not None:
            between_steps()
        step_status.append(r.status.value)
        step_start.append(t0)
        cut += int(r.deadline_hit)
        solver_ms.append(sum(step_ms))
        n_qp.append(len(step_ms))
        n_it.append(sum(step_its))
        statuses[r.status.value] = statuses.get(r.status.value, 0) + 1
        x = model.step(x, r.control, DT)
        if arrival is None and np.hypot(x[0] - goal[0], x[1] - goal[1]) <= cfg.robot_radius:
            arrival = k + 1
        people[:, :2] += DT * people[:, 2:]
        if M:
            gap = np.hypot(*(people[:, :2] - x[:2]).T) - PERSON_RADIUS - cfg.robot_radius
            clearance = min(clearance, float(gap.min()))
        if cells is not None:
            gap_w = float(cells.clearance(x[:2])) - cfg.robot_radius
            wall_clearance = min(wall_clearance, gap_w)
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
        "plan_cpu_ms": float(np.median(cpu)),
        "plan_p99_ms": float(np.percentile(tot, 99)),
        "p95_over_median": _spread(tot),
        "plan_cpu_p99_ms": float(np.percentile(cpu, 99)),
        "plan_cpu_p95_ms": float(np.percentile(cpu, 95)),
        "cpu_p95_over_median": _spread(np.array(cpu)),
        "time_budget_ms": cfg.time_budget_s * 1e3 if cfg.time_budget_s is not None else None,
        "deadline_steps": cut,
        "solver_ms": float(np.median(sol)),
        "overhead_ratio": _overhead_ratio(tot, sol),
        "qps_per_step": float(np.median(n_qp)),
        "solver_ms_per_qp": float(np.median(sol / qps)),
        "iterations_per_qp": float(np.median(np.array(n_it) / qps)),
        "solver_ms_per_iteration": float(np.median(sol / its)),
        "statuses": statuses,
        "goal_distance": float(np.hypot(x[0] - goal[0], x[1] - goal[1])),
        "min_clearance": clearance,
        "static_map": bool(static_map),
    }
    out.update(_travel_stats(tot, np.array(cpu), sol, arrival))
    if cells is not None:
        out["min_wall_clearance"] = wall_clearance
    if record:
        out["calls"] = calls
    if per_step:
        out["per_step"] = {
            "plan_ms": list(total),
            "cpu_ms": list(cpu),
            "solver_ms": list(solver_ms),
            "qps": list(n_qp),
            "iterations": list(n_it),
            "status": step_status,
            "start_s": step_start,
        }
    return out


_CELLS: list[ObstacleCells] = []


def _bench_cells() -> ObstacleCells:
    """:func:`bench_map`'s obstacle cells, built once per process."""
    if not _CELLS:
        _CELLS.append(ObstacleCells(bench_map()))
    return _CELLS[0]


def time_sampling(N: int, M: int, steps: int, seed: int = 0) -> float:
    """Median plan time [ms] of the sampling MPC baseline on the same crowd loop."""
    from sqpnav.baselines.sampling import SamplingConfig, SamplingMPCPlanner

    planner = SamplingMPCPlanner(SamplingConfig(horizon=N, dt=DT))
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
    goal_distance: float = GOAL[0],
    q_vel: float = Q_VEL,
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
    positive("goal_distance", goal_distance, 1e4)
    nonnegative("q_vel", q_vel, 1e3)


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
    base: PlannerConfig | None = None,
    static_maps: Sequence[bool] = (False,),
    goal_distance: float = GOAL[0],
    q_vel: float = Q_VEL,
) -> dict[str, Any]:
    """Every (solver, mode, N, M) closed loop; the run with the median plan time of ``repeats``.

    Returns ``{"rows": [...], "exponents": [...], "sampling": [...]}``: one row
    per case (see :func:`time_closed_loop`, plus ``mode``, ``plan_ms_runs``,
    ``p95_over_median_runs`` (each run's, in the order of ``plan_ms_runs``) and, from
    the ``repeats`` runs, :func:`step_minimum_spread`'s ``step_min_p95_over_median``,
    ``step_min_cpu_p95_over_median`` and ``same_work``);
    per (solver, mode) the fitted exponents of plan and solver time against
    ``N·M`` (``nan`` for a single ``N·M``); with ``sampling=True`` the sampling baseline
    sampling planner's median per (N, M) and its ratio to each row.
    ``base``: the :class:`~sqpnav.config.PlannerConfig` every case starts from
    (its weights, risk and SQP settings, its ``time_budget_ms``; see
    :func:`time_closed_loop`); ``goal_distance`` [m] and ``q_vel`` [m²/s³] as there.
    ``static_maps``: without and/or with :func:`bench_map` (one row each; the
    repeats alternate between them, so both see the same machine load).
    Raises :class:`~sqpnav.errors.ConfigError` for bad arguments before any run.
    """
    _check_cases(
        solvers, horizons, obstacles, modes, steps, repeats, preset, density, goal_distance, q_vel
    )
    if not static_maps or any(not isinstance(m, bool | np.bool_) for m in static_maps):
        raise ConfigError(f"static_maps must be a non-empty list of booleans, got {static_maps!r}")
    if sqp is not None and not isinstance(sqp, SQPSettings):
        raise ConfigError(f"sqp must be an SQPSettings, got {type(sqp).__name__}")
    if base is not None and not isinstance(base, PlannerConfig):
        raise ConfigError(f"base must be a PlannerConfig, got {type(base).__name__}")
    rows: list[dict[str, Any]] = []
    for solver in solvers:
        for mode in modes:
            for N in horizons:
                for M in obstacles:
                    by_map: dict[bool, list[dict[str, Any]]] = {m: [] for m in static_maps}
                    for _ in range(repeats):
                        for with_map in static_maps:  # alternating: the same load for both
                            by_map[with_map].append(
                                time_closed_loop(
                                    int(N), int(M), steps, MODES[mode], preset, solver,
                                    density, prune, seed, sqp=sqp, base=base,
                                    static_map=with_map, goal_distance=goal_distance,
                                    q_vel=q_vel, per_step=True,
                                )
                            )  # fmt: skip
                            if progress is not None:
                                progress(f"{solver} {mode} N={N} M={M}")
                    for runs in by_map.values():
                        spread = step_minimum_spread([r.pop("per_step") for r in runs])
                        runs.sort(key=lambda r: r["plan_ms"])
                        row = {"mode": mode, **runs[len(runs) // 2]}
                        row["plan_ms_runs"] = [r["plan_ms"] for r in runs]
                        row["p95_over_median_runs"] = [r["p95_over_median"] for r in runs]
                        row.update(spread)
                        rows.append(row)
    exponents = []
    for solver in solvers:
        for mode in modes:
            sel = [
                r
                for r in rows
                if r["solver"] == solver and r["mode"] == mode
                and r["static_map"] == bool(static_maps[0])
            ]  # fmt: skip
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


def step_minimum_spread(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """p95 / median of each step's fastest time over repeated runs of the same closed loop.

    ``runs``: the ``per_step`` dicts of :func:`time_closed_loop` for the same
    case (each with lists of ``steps`` values). The plans are deterministic, so
    every repeat does the same work step by step (the same QPs and solver
    iterations: ``same_work``); a step's minimum over the repeats is its time
    with the machine's noise (another process on the core, a slower phase of a
    shared CPU) mostly taken out, and the spread of those minima is the spread
    of the work itself. Returns ``step_min_p95_over_median`` and
    ``step_min_cpu_p95_over_median`` (wall and CPU time; ``None`` with fewer
    than two runs) and ``same_work`` (``None`` likewise).
    """
    if len(runs) < 2:
        return {
            "step_min_p95_over_median": None,
            "step_min_cpu_p95_over_median": None,
            "same_work": None,
        }
    work = [(r["qps"], r["iterations"], r["status"]) for r in runs]
    wall = np.min([r["plan_ms"] for r in runs], axis=0)
    cpu = np.min([r["cpu_ms"] for r in runs], axis=0)
    return {
        "step_min_p95_over_median": _spread(wall),
        "step_min_cpu_p95_over_median": _spread(cpu),
        "same_work": all(w == work[0] for w in work[1:]),
    }


def _spread(times: np.ndarray) -> float:
    """p95 / median of per-step times (n,) [any unit] (the median floored at 1e-9)."""
    return float(np.percentile(times, 95) / max(float(np.median(times)), 1e-9))


def _travel_stats(
    plan_ms: np.ndarray, cpu_ms: np.ndarray, solver_ms: np.ndarray, arrival: int | None
) -> dict[str, Any]:
    """The spread and overhead ratios over the steps before the robot reached its goal.

    ``plan_ms``, ``cpu_ms``, ``solver_ms``: (steps,) per-step wall, CPU and
    solver time [ms]; ``arrival``: the number of steps after which the robot was
    first within its radius of the goal (``None``: never). A loop that reaches
    its goal early spends most of its steps at rest there, where a plan is
    cheap: the whole loop's median is then that of a robot at rest. Returns
    ``arrival_step``, ``travel_steps`` and, over those steps,
    ``travel_p95_over_median``, ``travel_cpu_p95_over_median`` and
    ``travel_overhead_ratio`` (``None`` when fewer than two steps travelled).
    """
    n = len(plan_ms) if arrival is None else arrival
    out: dict[str, Any] = {"arrival_step": arrival, "travel_steps": n}
    if n < 2:
        out.update(
            travel_p95_over_median=None, travel_cpu_p95_over_median=None, travel_overhead_ratio=None
        )
        return out
    wall, cpu = plan_ms[:n], cpu_ms[:n]
    out["travel_p95_over_median"] = _spread(wall)
    out["travel_cpu_p95_over_median"] = _spread(cpu)
    out["travel_overhead_ratio"] = _overhead_ratio(wall, solver_ms[:n])
    return out


def _overhead_ratio(plan_ms: np.ndarray, solver_ms: np.ndarray) -> float | None:
    """Median of plan / solver time over the steps whose solver ran (``None``: none did).

    ``plan_ms`` and ``solver_ms`` (steps,) [ms]. A step whose every solve the
    deadline skipped has no solver time; dividing by it would report a
    meaningless ratio of 1e9.
    """
    ran = solver_ms > 0
    if not np.any(ran):
        return None
    return float(np.median(plan_ms[ran] / solver_ms[ran]))


def format_overhead_ratio(value: float | None) -> str:
    """A row's ``overhead_ratio`` for a table: two decimals, ``n/a`` when no step ran the solver."""
    return "n/a" if value is None else f"{value:.2f}"
