"""Can ProxQP solve the deadline case's QPs within 20 ms? (issue 13, ProxQP under a deadline)

Run::

    nice -n 10 python benchmarks/bench_proxqp_floor.py [--steps 30] [--every 4] [--json out.json]

Records the QPs of the issue-13 deadline case (N = 25, M = 10 crossing people,
``q_vel = 0.2``, goal 12 m ahead, converged SQP with PIQP and no budget, the
warm start each QP was given), solves every ``--every``-th one with Clarabel at
the ``high`` preset as the reference, then replays them in order through
ProxQP variants:

* ``sparse session``: sqpnav's :class:`~sqpnav.solvers.ProxsuiteSession`
  (``proxqp.sparse``, warm-started with the recorded primal/dual guess);
* ``sparse session, cold``: the same without a warm start;
* ``dense, cold``: ``proxqp.dense.QP`` with box constraints, ``init`` + solve
  per QP;
* ``dense, warm``: one ``proxqp.dense.QP`` kept, ``update`` + a primal/dual
  warm start per QP (the session's small warm ``mu``).

Per variant: CPU time (``time.thread_time``) of update + solve, median and
p95; outer and inner iterations; CPU per inner iteration; the share of QPs
solved within 20 ms of CPU; the error of the first control against the
reference. The floor line says how many inner iterations fit in 20 ms at the
cheapest measured cost per iteration, against the median iterations needed.
CPU time is used throughout, so the figures hold on a loaded machine.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import proxsuite

from sqpnav.bench.plan import time_closed_loop
from sqpnav.config import PlannerConfig
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers import ProxsuiteSession
from sqpnav.solvers.base import WarmStart
from sqpnav.solvers.registry import make_backend
from sqpnav.solvers.tolerances import solver_options

BUDGET_MS = 20.0
BIG = 1e20
WARM_MU = (1e-7, 1e-5)
#: outer iterations per solve (sqpnav's cap for ProxQP is 500; lower here so the run ends)
MAX_ITER = 100

Solve = Callable[[QuadraticProgram, WarmStart | None], tuple[np.ndarray | None, bool, int, int]]


def _dense(qp: QuadraticProgram) -> dict[str, np.ndarray]:
    """The dense matrices and two-sided bounds of ``qp`` (infinite sides as ±BIG)."""
    return {
        "H": qp.P.toarray(),
        "g": qp.q,
        "A": qp.A.toarray(),
        "b": qp.b,
        "C": qp.C.toarray(),
        "l": np.clip(qp.c_lower, -BIG, BIG),
        "u": np.clip(qp.c_upper, -BIG, BIG),
        "l_box": np.clip(qp.lb, -BIG, BIG),
        "u_box": np.clip(qp.ub, -BIG, BIG),
    }


def _settings(solver: Any) -> None:
    for key, val in solver_options("proxqp", "default").items():
        setattr(solver.settings, key, val)
    solver.settings.max_iter = MAX_ITER
    solver.settings.verbose = False


def _outcome(solver: Any) -> tuple[np.ndarray | None, bool, int, int]:
    info = solver.results.info
    ok = str(info.status).endswith("PROXQP_SOLVED")
    return np.array(solver.results.x), ok, int(info.iter_ext), int(info.iter)


def dense_cold() -> Solve:
    """``proxqp.dense`` with box constraints, built and solved per QP."""

    def solve(qp: QuadraticProgram, warm: WarmStart | None) -> tuple:
        d = _dense(qp)
        s = proxsuite.proxqp.dense.QP(qp.n, qp.A.shape[0], qp.C.shape[0], True)
        _settings(s)
        s.init(d["H"], d["g"], d["A"], d["b"], d["C"], d["l"], d["u"], d["l_box"], d["u_box"])
        s.solve()
        return _outcome(s)

    return solve


def dense_warm(small_mu: bool) -> Solve:
    """``proxqp.dense`` built per QP, with the recorded primal/dual warm start.

    ``small_mu``: the session's warm ``(mu_eq, mu_in)`` (else ProxQP's defaults).
    The guess is primal and equality-dual only: with box constraints, an
    inequality dual guess of ``n_in`` entries (the size proxsuite 0.8.0 checks
    for) aborted the process with heap corruption (``corrupted size vs.
    prev_size``), one of ``n_in + n`` is refused.
    """

    def solve(qp: QuadraticProgram, warm: WarmStart | None) -> tuple:
        d = _dense(qp)
        use = warm is not None and warm.z is not None
        mu = WARM_MU if use and small_mu else (None, None)
        s = proxsuite.proxqp.dense.QP(qp.n, qp.A.shape[0], qp.C.shape[0], True)
        _settings(s)
        args = (d["H"], d["g"], d["A"], d["b"], d["C"], d["l"], d["u"], d["l_box"], d["u_box"])
        s.init(*args, mu_eq=mu[0], mu_in=mu[1])
        PI = proxsuite.proxqp.InitialGuess
        s.settings.initial_guess = PI.WARM_START if use else PI.NO_INITIAL_GUESS
        if use:
            assert warm is not None
            s.solve(warm.z, warm.y_eq, None)
        else:
            s.solve()
        return _outcome(s)

    return solve


def sparse_session(warm_start: bool) -> Solve:
    """sqpnav's ProxQP session (``proxqp.sparse``)."""
    session = ProxsuiteSession("default", {"max_iter": MAX_ITER})

    def solve(qp: QuadraticProgram, warm: WarmStart | None) -> tuple:
        r = session.solve(qp, warm if warm_start else None)
        solver = session._solver  # the kept workspace: its iteration counts
        inner = int(solver.results.info.iter) if solver is not None else 0
        outer = int(solver.results.info.iter_ext) if solver is not None else 0
        return r.z, r.status.ok, outer, inner

    return solve


VARIANTS: list[tuple[str, Callable[[], Solve]]] = [
    ("sparse session, warm", lambda: sparse_session(True)),
    ("sparse session, cold", lambda: sparse_session(False)),
    ("dense, cold", dense_cold),
    ("dense, warm, default mu", lambda: dense_warm(False)),
    ("dense, warm, small mu", lambda: dense_warm(True)),
]


def first_control(qp: QuadraticProgram, z: np.ndarray) -> np.ndarray:
    """``u_0`` (2,) of a solution ``z``."""
    start = qp.layout.n_states
    return z[start : start + 2]


def replay(solve: Solve, calls: list, refs: list[np.ndarray]) -> dict[str, float]:
    """Solve the recorded QPs in order; CPU time, iterations, errors."""
    cpu, outer, inner, err, ok = [], [], [], [], []
    for (qp, warm, _), ref in zip(calls, refs, strict=True):
        c0 = time.thread_time()
        z, solved, n_out, n_in = solve(qp, warm)
        cpu.append((time.thread_time() - c0) * 1e3)
        outer.append(n_out)
        inner.append(n_in)
        ok.append(solved)
        e = (
            np.inf
            if z is None or not solved
            else np.abs(first_control(qp, z) - first_control(qp, ref)).max()
        )
        err.append(float(e))
    a_cpu, a_in = np.array(cpu), np.maximum(np.array(inner, float), 1)
    finite = np.array(err)[np.isfinite(err)]
    return {
        "cpu_ms_median": float(np.median(a_cpu)),
        "cpu_ms_p95": float(np.percentile(a_cpu, 95)),
        "outer_median": float(np.median(outer)),
        "inner_median": float(np.median(inner)),
        "inner_p95": float(np.percentile(inner, 95)),
        "cpu_ms_per_inner": float(np.median(a_cpu / a_in)),
        "solved_rate": float(np.mean(ok)),
        "within_budget_rate": float(np.mean(np.array(ok) & (a_cpu <= BUDGET_MS))),
        "u0_error_median": float(np.median(finite)) if finite.size else float("inf"),
        "u0_error_max": float(finite.max()) if finite.size else float("inf"),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=30, help="closed-loop steps recorded (1-150)")
    ap.add_argument("--every", type=int, default=4, help="replay every k-th recorded QP (1-50)")
    ap.add_argument("--json", dest="json_path", help="write the figures to this JSON file")
    args = ap.parse_args()
    if not 1 <= args.steps <= 150 or not 1 <= args.every <= 50:
        ap.error("--steps must be in [1, 150] and --every in [1, 50]")

    base = PlannerConfig().replace(time_budget_ms=None)
    loop = time_closed_loop(
        25, 10, args.steps, 10, "default", "piqp", record=True, base=base,
        goal_distance=12.0, q_vel=0.2,
    )  # fmt: skip
    calls = loop["calls"][:: args.every]
    reference = make_backend("clarabel", preset="high")
    refs = []
    for qp, _, _ in calls:
        z = reference.solve(qp, None).z
        assert z is not None, "the Clarabel reference failed"
        refs.append(z)
    rows = [{"variant": name, **replay(make(), calls, refs)} for name, make in VARIANTS]

    print(f"N=25 M=10 deadline case, {len(calls)} QPs (every {args.every}th of {args.steps} steps)")
    head = (
        f"{'variant':24s} {'cpu med':>7s} {'p95':>7s} {'outer':>5s} {'inner':>5s} {'p95':>5s} "
        f"{'ms/inner':>8s} {'solved':>6s} {'<=20ms':>6s} {'|du0| med':>9s} {'max':>7s}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['variant']:24s} {r['cpu_ms_median']:7.2f} {r['cpu_ms_p95']:7.2f} "
            f"{r['outer_median']:5.0f} {r['inner_median']:5.0f} {r['inner_p95']:5.0f} "
            f"{r['cpu_ms_per_inner']:8.3f} {r['solved_rate']:6.2f} {r['within_budget_rate']:6.2f} "
            f"{r['u0_error_median']:9.1e} {r['u0_error_max']:7.1e}"
        )
    cheapest = min(r["cpu_ms_per_inner"] for r in rows)
    fewest = min(r["inner_median"] for r in rows)
    print(
        f"\nfloor: {BUDGET_MS:.0f} ms of CPU hold {BUDGET_MS / cheapest:.0f} inner iterations "
        f"at the cheapest {cheapest:.3f} ms each; the fewest median inner iterations needed: "
        f"{fewest:.0f}"
    )
    if args.json_path:
        doc = {"qps": len(calls), "steps": args.steps, "every": args.every, "variants": rows}
        Path(args.json_path).write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
