"""How fast can an OSQP RTI step be? (issue 4's 1.0 ms target with the OSQP session)

Run::

    python benchmarks/bench_osqp_floor.py [--steps 60] [--json out.json]

Records the QPs of the N = 25, M = 10 real-time-iteration closed loop of
``bench_planner.py`` (PIQP session, one QP per step), solves every QP with
Clarabel at the ``high`` preset as the reference, then replays the sequence
through OSQP sessions under several settings, each warm-started from its own
shifted previous solution as the planner does. Per setting it prints the
median / p95 ADMM iterations, the update + solve time, the time per
iteration, and the error of the first control (the one an RTI step applies)
against the reference.

The floor line adds the Python side of an RTI step (plan time minus solver
time, medians of the same run's PIQP closed loop) to each OSQP median, and
says how many ADMM iterations would fit in 1.0 ms at the measured cost per
iteration. Variants marked "other QP" lower the exact-penalty slack weight
(below the chance rows' multipliers, so the slack no longer vanishes when it
could) and are compared against their own Clarabel reference: they show how
much of OSQP's iteration count the penalty accounts for.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from sqpnav.bench.plan import time_closed_loop
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers import OsqpSession
from sqpnav.solvers.base import WarmStart
from sqpnav.solvers.registry import make_backend
from sqpnav.solvers.warmstart import shift_warm_start

TARGET_MS = 1.0


def slack_weight(weight: float) -> Callable[[QuadraticProgram], QuadraticProgram]:
    """The same QP with the linear slack weight replaced by ``weight`` (another problem)."""

    def change(qp: QuadraticProgram) -> QuadraticProgram:
        q = qp.q.copy()
        q[qp.layout.n_states + qp.layout.n_controls :] = weight
        return dataclasses.replace(qp, q=q)

    return change


def first_control(qp: QuadraticProgram, z: np.ndarray) -> np.ndarray:
    """``u_0`` (2,) of a solution ``z`` of ``qp``."""
    start = qp.layout.n_states
    return z[start : start + 2]


def replay(
    qps: list[QuadraticProgram],
    refs: list[np.ndarray],
    options: dict,
    preset: str,
    warm: bool = True,
) -> dict:
    """Solve ``qps`` in order with one OSQP session; errors against ``refs``."""
    session = OsqpSession(preset, options)
    its, ms, err, ok = [], [], [], []
    prev: WarmStart | None = None
    for qp, z_ref in zip(qps, refs, strict=True):
        guess = shift_warm_start(prev, qp.layout) if warm else None
        r = session.solve(qp, guess)
        its.append(r.iterations)
        ms.append(r.setup_ms + r.solve_ms)
        ok.append(r.status.ok)
        if r.z is None:
            err.append(np.inf)
            prev = None
            continue
        err.append(float(np.abs(first_control(qp, r.z) - first_control(qp, z_ref)).max()))
        prev = WarmStart(r.z, r.y_eq, r.y_ineq, r.y_box)
    a_its, a_ms = np.array(its, float), np.array(ms)
    return {
        "iterations_median": float(np.median(a_its)),
        "iterations_p95": float(np.percentile(a_its, 95)),
        "ms_median": float(np.median(a_ms)),
        "ms_p95": float(np.percentile(a_ms, 95)),
        "us_per_iteration": float(np.median(a_ms / np.maximum(a_its, 1)) * 1e3),
        "u0_error_median": float(np.median(err)),
        "u0_error_max": float(np.max(err)),
        "solved_rate": float(np.mean(ok)),
    }


#: (label, tolerance preset, OSQP options, QP change or None, warm start)
VARIANTS: list[tuple[str, str, dict, Callable | None, bool]] = [
    ("sqpnav default: eps 1e-5, polish, refine", "default", {}, None, True),
    ("same, cold starts", "default", {}, None, False),
    ("eps 1e-4, polish", "default", {"eps_abs": 1e-4, "eps_rel": 1e-4}, None, True),
    ("eps 1e-3, polish", "low", {}, None, True),
    ("OSQP's own defaults: eps 1e-3, no polish", "low", {"polish": False}, None, True),
    ("slack weight 100 (other QP), eps 1e-3", "low", {"polish": False}, slack_weight(100.0), True),
    ("slack weight 10 (other QP), eps 1e-3", "low", {"polish": False}, slack_weight(10.0), True),
]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=60, help="closed-loop steps recorded")
    ap.add_argument("--json", dest="json_path", help="write the figures to this JSON file")
    args = ap.parse_args()

    loop = time_closed_loop(25, 10, args.steps, 1, "default", "piqp", record=True)
    qps = [qp for qp, _, _ in loop["calls"]]
    python_ms = loop["plan_ms"] - loop["solver_ms"]
    reference = make_backend("clarabel", preset="high")
    refs: dict[int, list[np.ndarray]] = {}
    rows = []
    for label, preset, options, change, warm in VARIANTS:
        problems = [change(qp) for qp in qps] if change else qps
        key = id(change)
        if key not in refs:
            refs[key] = []
            for qp in problems:
                z = reference.solve(qp, None).z
                assert z is not None, "the Clarabel reference failed"
                refs[key].append(z)
        row = {"variant": label, **replay(problems, refs[key], options, preset, warm)}
        row["rti_step_ms"] = python_ms + row["ms_median"]
        rows.append(row)

    print(
        f"N=25 M=10, {len(qps)} QPs of a {args.steps}-step RTI closed loop; "
        f"Python side of an RTI step (PIQP run, plan − solver): {python_ms:.3f} ms"
    )
    head = (
        f"{'variant':44s} {'iter med':>8s} {'p95':>6s} {'ms med':>7s} {'p95':>6s} "
        f"{'µs/iter':>7s} {'|Δu0| med':>9s} {'max':>7s} {'solved':>6s} {'RTI ms':>6s}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['variant']:44s} {r['iterations_median']:8.0f} {r['iterations_p95']:6.0f} "
            f"{r['ms_median']:7.2f} {r['ms_p95']:6.2f} {r['us_per_iteration']:7.1f} "
            f"{r['u0_error_median']:9.1e} {r['u0_error_max']:7.1e} "
            f"{r['solved_rate']:6.2f} {r['rti_step_ms']:6.2f}"
        )
    cheapest = min(r["us_per_iteration"] for r in rows)
    budget = (TARGET_MS - python_ms) * 1e3 / cheapest
    print(
        f"\nfloor: a {TARGET_MS:.1f} ms RTI step leaves {TARGET_MS - python_ms:.3f} ms for OSQP, "
        f"i.e. at most {budget:.0f} ADMM iterations at {cheapest:.1f} µs each "
        f"({TARGET_MS * 1e3 / cheapest:.0f} with no Python side at all); "
        f"the fewest median iterations above: {min(r['iterations_median'] for r in rows):.0f}"
    )
    if args.json_path:
        doc = {
            "N": 25,
            "M": 10,
            "qps": len(qps),
            "python_ms": python_ms,
            "piqp_plan_ms": loop["plan_ms"],
            "piqp_solver_ms": loop["solver_ms"],
            "iteration_budget": budget,
            "iteration_budget_without_python": TARGET_MS * 1e3 / cheapest,
            "variants": rows,
        }
        Path(args.json_path).write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
