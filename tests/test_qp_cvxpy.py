"""Each solver's QP solution against an independent cvxpy formulation.

The cvxpy problem is written here from the unicycle model (docs/theory.md),
the obstacle prediction, the risk levels and the cost of the config — not
from the assembled sparse matrices — so it checks the assembly itself.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from conftest import SOLVERS, random_covariances
from scipy.stats import norm

from sqpnav.config import CostWeights
from sqpnav.models import Unicycle
from sqpnav.qp import QPBuilder, QPLayout, StepData
from sqpnav.risk import linearize_chance_constraints, z_value
from sqpnav.solvers import make_backend

V_LO, V_HI, W_LO, W_HI = 0.0, 1.2, -1.5, 1.5


def _scenario(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    N = int(rng.integers(5, 26))
    M = int(rng.integers(0, 7))
    pad = int(rng.integers(0, 3))
    dt = float(rng.choice([0.1, 0.2, 0.25]))
    x0 = np.array([*rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi)])
    goal = x0[:2] + rng.uniform(2, 8) * np.array([np.cos(a := rng.uniform(-3, 3)), np.sin(a)])
    u_prev = np.array([rng.uniform(V_LO, V_HI), rng.uniform(W_LO, W_HI)])
    ubar = np.column_stack([rng.uniform(0.2, V_HI, N), rng.uniform(-1, 1, N)])
    xbar = Unicycle().rollout(x0, ubar, dt)
    # obstacles around the nominal path, some nearly on it (active slacks)
    ks = rng.integers(1, N + 1, M)
    base = xbar[ks, :2] + rng.normal(size=(M, 2)) * rng.choice([0.05, 0.5, 1.5], M)[:, None]
    vel = rng.normal(size=(M, 2)) * 0.6
    t = (np.arange(1, N + 1) - ks[:, None]) * dt
    means = base[:, None, :] + t[..., None] * vel[:, None, :]
    covs = (
        random_covariances(rng, (M, N), scale=0.15) * (1 + np.arange(N))[None, :, None, None] ** 0.5
    )
    radii = rng.uniform(0.2, 0.5, M) + 0.25
    deltas = rng.uniform(0.01, 0.2, (N, M))
    weights = CostWeights(
        position=float(rng.uniform(0.5, 2)),
        terminal=float(rng.uniform(0, 10)),
        control=(float(rng.uniform(0.01, 0.2)), float(rng.uniform(0.01, 0.2))),
        rate=(float(rng.uniform(0, 1)), float(rng.uniform(0, 0.3))),
        heading=float(rng.uniform(0, 0.2)),
    )
    rate = np.array([rng.uniform(0.1, 0.4), rng.uniform(0.2, 1.0)])
    return dict(
        N=N,
        M=M,
        cap=M + pad,
        dt=dt,
        x0=x0,
        goal=goal,
        u_prev=u_prev,
        ubar=ubar,
        xbar=xbar,
        means=means,
        covs=covs,
        radii=radii,
        deltas=deltas,
        weights=weights,
        rate=rate,
    )


def _cvxpy_reference(sc: dict) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Solve the linearized problem in cvxpy, written from the model and the prediction."""
    N, M, dt, w = sc["N"], sc["M"], sc["dt"], sc["weights"]
    x0, xbar, ubar, goal, u_prev = sc["x0"], sc["xbar"], sc["ubar"], sc["goal"], sc["u_prev"]
    X = cp.Variable((N, 3))
    U = cp.Variable((N, 2))
    cons = [U[:, 0] >= V_LO, U[:, 0] <= V_HI, U[:, 1] >= W_LO, U[:, 1] <= W_HI]
    for k in range(N):
        th, v = xbar[k, 2], ubar[k, 0]
        A = np.array([[1, 0, -dt * v * np.sin(th)], [0, 1, dt * v * np.cos(th)], [0, 0, 1]])
        B = np.array([[dt * np.cos(th), 0], [dt * np.sin(th), 0], [0, dt]])
        f = xbar[k] + dt * np.array([v * np.cos(th), v * np.sin(th), ubar[k, 1]])
        x_prev = x0 if k == 0 else X[k - 1]
        cons.append(X[k] == f + A @ (x_prev - xbar[k]) + B @ (U[k] - ubar[k]))
        du = U[k] - (u_prev if k == 0 else U[k - 1])
        cons += [cp.abs(du[0]) <= sc["rate"][0], cp.abs(du[1]) <= sc["rate"][1]]
    cost = 0
    d = goal - x0[:2]
    th_ref = x0[2] + (np.arctan2(d[1], d[0]) - x0[2] + np.pi) % (2 * np.pi) - np.pi
    for k in range(N):
        cost += w.position * cp.sum_squares(X[k, :2] - goal) + w.heading * (X[k, 2] - th_ref) ** 2
        cost += w.control[0] * U[k, 0] ** 2 + w.control[1] * U[k, 1] ** 2
        du = U[k] - (u_prev if k == 0 else U[k - 1])
        cost += w.rate[0] * du[0] ** 2 + w.rate[1] * du[1] ** 2
    cost += w.terminal * cp.sum_squares(X[N - 1, :2] - goal)
    S = cp.Variable((N, M), nonneg=True) if M else None
    if M:
        for k in range(N):
            for j in range(M):
                mu, Sig = sc["means"][j, k], sc["covs"][j, k]
                dvec = xbar[k + 1, :2] - mu
                n = dvec / np.linalg.norm(dvec)
                s = np.sqrt(n @ Sig @ n)
                z = norm.ppf(1 - sc["deltas"][k, j])
                cons.append(n @ (X[k, :2] - mu) + S[k, j] >= sc["radii"][j] + z * s)
        cost += w.slack_linear * cp.sum(S) + w.slack_quadratic * cp.sum_squares(S)
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    assert prob.status == cp.OPTIMAL, prob.status
    return (
        float(prob.value),
        X.value,
        U.value,
        S.value if S is not None else np.zeros((N, 0)),
    )


def _library_qp(sc: dict):
    N, M = sc["N"], sc["M"]
    layout = QPLayout(N, sc["cap"])
    builder = QPBuilder(
        layout,
        Unicycle(),
        sc["dt"],
        sc["weights"],
        np.array([V_LO, W_LO]),
        np.array([V_HI, W_HI]),
        sc["rate"],
    )
    hs = linearize_chance_constraints(
        sc["xbar"][1:, :2],
        sc["means"],
        sc["covs"],
        sc["radii"],
        z_value(sc["deltas"]) if M else np.zeros((N, 0)),
    )
    from sqpnav.sqp import heading_reference

    data = StepData(
        sc["x0"],
        sc["xbar"],
        sc["ubar"],
        hs.normals,
        hs.offsets,
        np.broadcast_to(sc["goal"], (N, 2)),
        sc["goal"],
        sc["u_prev"],
        heading_reference(sc["x0"], sc["goal"]),
    )
    return builder.build(data)


SEEDS = range(60)
_REF_CACHE: dict[int, tuple] = {}


def _reference(seed: int):
    if seed not in _REF_CACHE:
        _REF_CACHE[seed] = _cvxpy_reference(_scenario(seed))
    return _REF_CACHE[seed]


@pytest.mark.parametrize("solver", SOLVERS)
def test_solvers_agree_with_cvxpy_reference(solver):
    backend = make_backend(solver, "auto", "default")
    worst_obj = worst_sol = 0.0
    active_slack = active_bound = 0
    for seed in SEEDS:
        sc = _scenario(seed)
        obj_ref, X, U, S = _reference(seed)
        qp = _library_qp(sc)
        res = backend.solve(qp)
        assert res.usable, (seed, res.status, res.raw_status)
        assert res.z is not None
        xs, us, ss = qp.layout.split(res.z)
        z_ref = np.concatenate([X.ravel(), U.ravel()])
        z_got = np.concatenate([xs.ravel(), us.ravel()])
        obj_err = abs(qp.objective(res.z) - obj_ref) / max(1.0, abs(obj_ref))
        sol_err = max(
            float(np.abs(z_got - z_ref).max()),
            float(np.abs(ss[:, : sc["M"]] - S).max(initial=0.0)),
            float(np.abs(ss[:, sc["M"] :]).max(initial=0.0)),  # padded slots stay zero
        )
        worst_obj, worst_sol = max(worst_obj, obj_err), max(worst_sol, sol_err)
        assert obj_err <= 1e-4, (seed, obj_err)
        assert sol_err <= 1e-3, (seed, sol_err)
        active_slack += int(np.any(S > 1e-4))
        active_bound += int(np.any(U[:, 0] > V_HI - 1e-5) or np.any(U[:, 0] < V_LO + 1e-5))
    # the scenario set really exercises slacks and bounds
    assert active_slack >= 10 and active_bound >= 10, (active_slack, active_bound)


def test_objective_of_qp_equals_planner_cost_at_cvxpy_solution():
    """QuadraticProgram.objective reproduces the cvxpy cost at the same point."""
    for seed in range(10):
        sc = _scenario(seed)
        obj_ref, X, U, S = _reference(seed)
        qp = _library_qp(sc)
        pad = np.zeros((sc["N"], sc["cap"]))
        pad[:, : sc["M"]] = S
        z = qp.layout.join(X, U, pad)
        assert abs(qp.objective(z) - obj_ref) <= 1e-6 * max(1.0, abs(obj_ref))
        assert qp.primal_residual(z) <= 1e-6
