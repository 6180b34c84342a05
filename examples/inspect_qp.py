"""Plan once, then take the planner's last QP and solve it with every installed solver.

    python examples/inspect_qp.py [--solver clarabel] [--preset high] [--out FILE.png] [--no-plot]

Plans one step of the two-pedestrian crossing scenario (robot at the origin, goal
(6, 0), N = 25) with the planner's ``--solver``, prints the last QP's size and
nonzeros, then solves ``result.qp.to_qpsolvers()`` with every installed sparse solver
(``sqpnav.available_solvers()``: PIQP, Clarabel, OSQP, ProxQP, ...) at the tolerance
preset ``--preset`` through qpsolvers and prints each objective, its distance to the
best one, the primal residual and the wall time of a one-shot solve (the second call), so
one sees that they agree (a solver that reports ``found=False`` is shown as such). The figure shows
the sparsity pattern of the constraint matrices and the solve times. Times are one-shot
calls (the solver is built every time); the planner's persistent sessions are faster,
see docs/guide_solvers.md.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import qpsolvers

import sqpnav
from sqpnav.solvers import solver_options


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--solver", default="clarabel", help="the planner's QP solver")
    ap.add_argument("--preset", default="high", choices=("low", "default", "high"))
    ap.add_argument("--out", default="inspect_qp.png", help="figure path (PNG)")
    ap.add_argument("--no-plot", action="store_true", help="print only, no figure")
    args = ap.parse_args()
    P0 = np.diag([0.15**2, 0.15**2, 0.3**2, 0.3**2])
    pred = sqpnav.GaussianPrediction.constant_velocity(
        [[3.0, 1.0, 0.0, -0.6], [4.0, -1.2, 0.0, 0.7]], [P0, P0], [0.35, 0.35], 25, 0.1, 0.05, 0.05
    )
    planner = sqpnav.Planner(sqpnav.PlannerConfig(solver=args.solver))
    result = planner.plan(np.zeros(3), np.array([6.0, 0.0]), pred)
    qp = result.qp
    assert qp is not None
    L = qp.layout
    print(f"plan status: {result.status.value}, {result.iterations} SQP iterations")
    print(
        f"QP: {qp.n} variables ({L.n_states} states, {L.n_controls} controls, "
        f"{L.n_slacks} slacks), {L.n_eq} equalities, {L.n_ineq} inequalities"
    )
    print(f"nonzeros: P {qp.P.nnz}, A {qp.A.nnz}, C {qp.C.nnz}")
    problem = qp.to_qpsolvers()
    rows = []
    for solver in sqpnav.available_solvers():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            options = solver_options(solver, args.preset)
            qpsolvers.solve_problem(problem, solver, **options)  # warm-up: imports, first call
            t0 = time.perf_counter()
            sol = qpsolvers.solve_problem(problem, solver, **options)
            ms = 1e3 * (time.perf_counter() - t0)
        if sol.x is None:
            print(f"{solver:>10}: no solution (found={sol.found})")
            continue
        rows.append((solver, qp.objective(sol.x), qp.primal_residual(sol.x), ms, sol.found))
    best = min(r[1] for r in rows)
    for solver, objective, residual, ms, found in rows:
        print(
            f"{solver:>10}: objective {objective:.6f} (best + {objective - best:.1e})  "
            f"primal residual {residual:.1e}  {ms:7.2f} ms  found={found}"
        )

    if args.no_plot:
        return
    from sqpnav.viz import require_matplotlib

    plt = require_matplotlib()
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(13, 4), width_ratios=[1, 1, 1.3])
    ax1.spy(qp.A, markersize=1)
    ax1.set_title(f"dynamics rows A {qp.A.shape}")
    ax2.spy(qp.C, markersize=1)
    ax2.set_title(f"chance and rate rows C {qp.C.shape}")
    names = [r[0] for r in rows]
    ax3.barh(names, [r[3] for r in rows], color="C0")
    ax3.set_xscale("log")
    ax3.set_xlabel("one-shot solve time [ms]")
    ax3.set_title(f"preset {args.preset!r}")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
