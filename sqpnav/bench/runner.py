"""Running solvers on the problem set, the reference solutions, resumable result files."""

from __future__ import annotations

import json
import math
import os
import time
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
import qpsolvers

from sqpnav.bench.atomic import write_atomic
from sqpnav.bench.metrics import percentile, shifted_geometric_mean
from sqpnav.bench.problems import BenchProblem, current_problem_name
from sqpnav.errors import InputError
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.base import SolverBackend
from sqpnav.solvers.clarabel_ import ClarabelSession
from sqpnav.solvers.registry import SESSION_BACKENDS, make_backend
from sqpnav.solvers.status import QPResult, SolveStatus
from sqpnav.solvers.tolerances import PRESETS, time_limit_options

__all__ = [
    "SHIFT_MS",
    "bench_solvers",
    "load_results",
    "reference_objective",
    "run_benchmark",
    "save_results",
    "summarize",
]

#: shift [ms] of the shifted geometric mean of runtimes
SHIFT_MS = 1.0


def bench_solvers() -> list[str]:
    """Benchmark solver ids.

    ``<name>`` is the planner's default path for that solver
    (``make_backend(name, "auto")``: the session backend where one exists,
    else the qpsolvers one-shot); ``<name>-oneshot`` is the one-shot path of
    solvers that also have a session (qpsolvers; ProxQP through its direct
    two-sided backend).
    """
    names = sorted(set(qpsolvers.available_solvers) & set(qpsolvers.sparse_solvers))
    return names + [f"{n}-oneshot" for n in sorted(SESSION_BACKENDS) if n in names]


def make_bench_backend(solver_id: str, preset: str, time_limit: float | None) -> SolverBackend:
    """The backend of a benchmark solver id (``osqp``: auto path, ``osqp-oneshot``)."""
    name, _, kind = solver_id.partition("-")
    mode = "oneshot" if kind == "oneshot" else "auto"
    return make_backend(name, mode, preset, time_limit_options(name, time_limit) or None)


def _cvxpy_objective(qp: QuadraticProgram) -> float:
    import cvxpy as cp

    z = cp.Variable(qp.n)
    cons = [qp.A @ z == qp.b]
    fin_l, fin_u = np.isfinite(qp.c_lower), np.isfinite(qp.c_upper)
    if fin_l.any():
        cons.append(qp.C[fin_l] @ z >= qp.c_lower[fin_l])
    if fin_u.any():
        cons.append(qp.C[fin_u] @ z <= qp.c_upper[fin_u])
    bl, bu = np.isfinite(qp.lb), np.isfinite(qp.ub)
    cons += [z[bl] >= qp.lb[bl], z[bu] <= qp.ub[bu]]
    P = 0.5 * (qp.P + qp.P.T)
    obj = 0.5 * cp.quad_form(z, cp.psd_wrap(P)) + qp.q @ z
    prob = cp.Problem(cp.Minimize(obj), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    return float(prob.value) if prob.status == cp.OPTIMAL else math.nan


def reference_objective(qp: QuadraticProgram, cross_check: bool = True) -> dict[str, Any]:
    """High-accuracy reference: Clarabel at 1e-10, cross-checked with a cvxpy formulation.

    Returns ``{"objective", "cvxpy_objective", "agree"}`` (objectives without
    ``qp.constant``; ``agree`` when they match within ``1e-7·(1 + |obj|)``).
    """
    tight = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10, "tol_ktratio": 1e-8}
    res = ClarabelSession("high", tight).solve(qp)
    obj = float(0.5 * res.z @ (qp.P @ res.z) + qp.q @ res.z) if res.z is not None else math.nan
    ref: dict[str, Any] = {"objective": obj, "status": res.status.value}
    if cross_check:
        cv = _cvxpy_objective(qp)
        ref["cvxpy_objective"] = cv
        ref["agree"] = bool(abs(cv - obj) <= 1e-7 * (1.0 + abs(obj)))
    return ref


def _row(
    problem: BenchProblem,
    solver_id: str,
    preset: str,
    res: QPResult,
    ref_obj: float,
    time_limit: float | None,
) -> dict[str, Any]:
    eps = PRESETS[preset]
    r = res.residuals(problem.qp)
    found = res.status is SolveStatus.SOLVED and res.z is not None
    runtime = res.setup_ms + res.solve_ms
    within_time = time_limit is None or runtime <= 1e3 * time_limit
    obj = (
        float(0.5 * res.z @ (problem.qp.P @ res.z) + problem.qp.q @ res.z)
        if res.z is not None and np.all(np.isfinite(res.z))
        else math.nan
    )
    obj_err = abs(obj - ref_obj) / (1.0 + abs(ref_obj)) if math.isfinite(obj) else math.inf
    success = bool(found and within_time and r.within(eps))
    n, m = problem.size
    return {
        "problem": problem.name,
        "family": problem.family,
        "solver": solver_id,
        "preset": preset,
        "start": "warm" if problem.warm is not None else "cold",
        "n": n,
        "m": m,
        "found": bool(found),
        "status": res.status.value,
        "raw_status": res.raw_status,
        "success": success,
        "correct": bool(success and obj_err <= 10.0 * eps),
        "runtime_ms": runtime,
        "build_ms": res.setup_ms,
        "solve_ms": res.solve_ms,
        "iterations": res.iterations,
        "primal_residual": r.primal,
        "dual_residual": r.dual,
        "duality_gap": r.gap,
        "objective": obj,
        "objective_error": obj_err,
    }


def _key(row: dict[str, Any]) -> tuple[str, str, str]:
    return (row["problem"], row["solver"], row["preset"])


def run_benchmark(
    problems: list[BenchProblem],
    solvers: Iterable[str],
    presets: Iterable[str],
    previous: dict[str, Any] | None = None,
    rerun: bool = False,
    time_limit: float | None = None,
    cross_check: bool = True,
    progress: Callable[[str], None] | None = None,
    checkpoint: Callable[[dict[str, Any]], None] | None = None,
    checkpoint_every: float = 1.0,
) -> dict[str, Any]:
    """Solve every problem with every (solver, preset); skip rows already in ``previous``.

    Session solvers keep one backend per (solver, preset) across the problems
    in order, so the problems of a closed-loop sequence are value updates of
    one workspace, as in the planner. Returns the results document
    ``{"results", "summary", "references", "meta"}``.

    ``checkpoint(doc)`` is called with the document so far (the same keys) at
    most every ``checkpoint_every`` seconds while rows are added, once at the
    end, and once more when the run is interrupted (``KeyboardInterrupt``,
    re-raised afterwards): saving it (:func:`save_results`) makes the run
    resumable from where it stopped, with no row lost or solved twice.
    """
    previous = previous or {}
    rows: dict[tuple[str, str, str], dict[str, Any]] = {
        _key(r): r for r in previous.get("results", [])
    }
    refs: dict[str, Any] = dict(previous.get("references", {}))
    last = [time.monotonic()]

    def save(force: bool) -> None:
        if checkpoint is not None and (force or time.monotonic() - last[0] >= checkpoint_every):
            checkpoint(_document(list(rows.values()), refs, time_limit))
            last[0] = time.monotonic()

    try:
        for p in problems:
            if p.name not in refs:
                refs[p.name] = reference_objective(p.qp, cross_check)
        solvers, presets = list(solvers), list(presets)
        for solver_id in solvers:
            for preset in presets:
                backend = make_bench_backend(solver_id, preset, time_limit)
                for p in problems:
                    key = (p.name, solver_id, preset)
                    if key in rows and not rerun:
                        continue
                    if not backend.persistent:
                        backend.reset()
                    t0 = time.perf_counter()
                    try:
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore")
                            res = backend.solve(p.qp, p.warm)
                    except Exception as exc:  # never let one solver stop the benchmark
                        res = QPResult(
                            None, SolveStatus.NUMERICAL_ERROR, solver_id, raw_status=str(exc)
                        )
                        res.solve_ms = (time.perf_counter() - t0) * 1e3
                    rows[key] = _row(
                        p, solver_id, preset, res, refs[p.name]["objective"], time_limit
                    )
                    save(force=False)
                    if progress is not None:
                        progress(f"{solver_id} {preset} {p.name}")
    except KeyboardInterrupt:
        save(force=True)
        raise
    doc = _document(list(rows.values()), refs, time_limit)
    if checkpoint is not None:
        checkpoint(doc)
    return doc


def _document(
    results: list[dict[str, Any]], refs: dict[str, Any], time_limit: float | None
) -> dict[str, Any]:
    """The results document of ``results`` (see :func:`run_benchmark`)."""
    return {
        "results": results,
        "summary": summarize(results, time_limit),
        "warm_vs_cold": warm_vs_cold(results),
        "references": dict(refs),
        "meta": {
            "shift_ms": SHIFT_MS,
            "time_limit_s": time_limit,
            "presets": {k: PRESETS[k] for k in PRESETS},
        },
    }


def summarize(rows: list[dict[str, Any]], time_limit: float | None = None) -> list[dict[str, Any]]:
    """Per (solver, preset): success and correct rates, runtime median/p95/shifted geomean.

    Runtimes of failed solves count as the time limit in the shifted geometric
    mean when one is set (as qpbenchmark does), else as measured; median and
    p95 are over successful solves.
    """
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["solver"], r["preset"]), []).append(r)
    out = []
    for (solver, preset), rs in sorted(groups.items()):
        ok = [r for r in rs if r["success"]]
        times = [r["runtime_ms"] for r in ok]
        penal = [
            r["runtime_ms"] if r["success"] or time_limit is None else 1e3 * time_limit for r in rs
        ]
        its = [r["iterations"] for r in ok if r["iterations"] is not None]
        out.append(
            {
                "solver": solver,
                "preset": preset,
                "problems": len(rs),
                "success_rate": len(ok) / len(rs),
                "correct_rate": (sum(r["correct"] for r in ok) / len(ok)) if ok else 0.0,
                "median_ms": percentile(times, 50),
                "p95_ms": percentile(times, 95),
                "shifted_geomean_ms": shifted_geometric_mean(penal, SHIFT_MS),
                "median_iterations": percentile(its, 50),
            }
        )
    return out


def warm_vs_cold(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (solver, preset): cold vs warm starts on the same closed-loop QPs.

    Pairs the rows of ``<problem>/cold`` and ``<problem>/warm`` (the warm start
    is the shifted previous solution the planner would pass) and reports, over
    the pairs where both succeeded, the median iterations and runtimes of each,
    plus the success rates over all pairs. Solvers that ignore warm starts
    (interior point) show equal medians.
    """
    by_key: dict[tuple[str, str], dict[str, dict[str, dict[str, Any]]]] = {}
    for r in rows:
        start = r.get("start")
        if start not in ("cold", "warm"):
            continue
        base = r["problem"].rsplit("/", 1)[0]
        by_key.setdefault((r["solver"], r["preset"]), {}).setdefault(base, {})[start] = r
    out = []
    for (solver, preset), pairs in sorted(by_key.items()):
        both = [p for p in pairs.values() if "cold" in p and "warm" in p]
        if not both:
            continue
        ok = [p for p in both if p["cold"]["success"] and p["warm"]["success"]]
        medians = {
            f"median_{name}_{start}": percentile(
                [p[start][key] for p in ok if p[start][key] is not None], 50
            )
            for name, key in (("iterations", "iterations"), ("ms", "runtime_ms"))
            for start in ("cold", "warm")
        }
        out.append(
            {
                "solver": solver,
                "preset": preset,
                "pairs": len(both),
                "success_rate_cold": sum(p["cold"]["success"] for p in both) / len(both),
                "success_rate_warm": sum(p["warm"]["success"] for p in both) / len(both),
                **medians,
            }
        )
    return out


def _clean(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    if isinstance(x, np.generic):
        return _clean(x.item())
    return x


def _unclean(x: Any) -> Any:
    if x == "inf":
        return math.inf
    if x == "-inf":
        return -math.inf
    if isinstance(x, dict):
        return {k: _unclean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_unclean(v) for v in x]
    return math.nan if x is None else x


def save_results(doc: dict[str, Any], path: str | Path) -> None:
    """Write the results document as JSON (non-finite numbers as ``"inf"`` / ``null``).

    Atomic: the text goes to a temporary file in the same directory, which then
    replaces ``path`` (``os.replace``), so an interrupted save leaves the previous
    file whole, never a truncated one. ``os.devnull`` is written to directly.
    """
    write_atomic(path, json.dumps(_clean(doc), indent=1))


def load_results(path: str | Path) -> dict[str, Any]:
    """Read a results document (empty when the file does not exist).

    Problem names a rename has changed are read under their current spelling
    (:func:`~sqpnav.bench.problems.current_problem_name`), in the rows and in
    the reference objectives.
    """
    p = Path(path)
    if not p.exists() or os.path.realpath(p) == os.path.realpath(os.devnull):
        return {}
    if not p.is_file():  # /dev/zero or a FIFO would be read without end
        raise InputError(f"{str(path)!r} is not a regular file, so not a results file")
    doc = json.loads(p.read_text())
    for r in doc.get("results", []):
        if isinstance(r.get("problem"), str):
            r["problem"] = current_problem_name(r["problem"])
        for k in ("iterations", "raw_status"):
            r.setdefault(k, None)
    if isinstance(doc.get("references"), dict):
        doc["references"] = {current_problem_name(k): v for k, v in doc["references"].items()}
    out = _unclean(doc)
    for r in out.get("results", []):
        if r.get("iterations") is not None and isinstance(r["iterations"], float):
            r["iterations"] = None if math.isnan(r["iterations"]) else int(r["iterations"])
        if r.get("raw_status") is not None and not isinstance(r["raw_status"], str):
            r["raw_status"] = ""
    return out
