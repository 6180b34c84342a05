"""Plan once, then take the planner's last QP and solve it with every installed solver.

    python examples/inspect_qp.py [--solver clarabel] [--preset high]

Plans one step of the seed scenario (robot at the origin, goal (6, 0), two
crossing pedestrians, N = 25) with the planner's ``--solver``, prints the
last QP's size and nonzeros, then solves ``result.qp.to_qpsolvers()`` with
every installed sparse solver (``sqpnav.available_solvers()``: PIQP, Clarabel,
OSQP, ProxQP, ...) at the tolerance preset ``--preset`` through qpsolvers and
prints each objective and primal residual, so one sees that they agree (a
solver that reports ``found=False`` is shown as such).
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np
import qpsolvers

import sqpnav
from sqpnav.solvers import solver_options


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--solver", default="clarabel", help="the planner's QP solver")
    ap.add_argument("--preset", default="high", choices=("low", "default", "high"))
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
    for solver in sqpnav.available_solvers():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            sol = qpsolvers.solve_problem(problem, solver, **solver_options(solver, args.preset))
        if sol.x is None:
            print(f"{solver:>10}: no solution (found={sol.found})")
            continue
        print(
            f"{solver:>10}: objective {qp.objective(sol.x):.6f}  "
            f"primal residual {qp.primal_residual(sol.x):.1e}  found={sol.found}"
        )


if __name__ == "__main__":
    main()
