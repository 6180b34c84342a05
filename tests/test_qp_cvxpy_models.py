"""The assembled QP for the other robot models against independent cvxpy formulations.

Each reference is written here from the model's equations (hand-written
linearizations, the speed polygon as the convex hull of its vertices on the
speed circle, the velocity states' bounds) and from the prediction — not from
the assembled matrices or the model classes' Jacobians — so it checks the
assembly of every model-dependent block: dynamics, state bounds, polygon rows,
the missing heading term of the holonomic model.
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np
import pytest
from conftest import SOLVERS, random_covariances
from scipy.stats import norm

from sqpnav.config import CostWeights, PlannerConfig
from sqpnav.models import AccelerationUnicycle, Holonomic, RotateThenMoveUnicycle
from sqpnav.qp import QPBuilder, QPLayout, StepData
from sqpnav.risk import linearize_chance_constraints, z_value
from sqpnav.solvers import SolveStatus, make_backend
from sqpnav.sqp import heading_reference

V_MAX, W_MAX, A_MAX, ALPHA_MAX = 1.0, 1.5, 3.0, 5.0
MODELS = {
    "crowdnav_unicycle": RotateThenMoveUnicycle(),
    "holonomic": Holonomic(sides=12),
    "unicycle_accel": AccelerationUnicycle(),
}


def _config(dt: float) -> PlannerConfig:
    return PlannerConfig(
        dt=dt, v_bounds=(0.0, V_MAX), w_bounds=(-W_MAX, W_MAX), a_max=A_MAX, alpha_max=ALPHA_MAX
    )


def _scenario(name: str, seed: int) -> dict:
    model = MODELS[name]
    rng = np.random.default_rng(seed)
    N = int(rng.integers(4, 13))
    M = int(rng.integers(0, 5))
    dt = float(rng.choice([0.1, 0.25]))
    pos = rng.uniform(-1, 1, 2)
    goal = pos + rng.uniform(2, 6) * np.array([np.cos(a := rng.uniform(-3, 3)), np.sin(a)])
    if name == "holonomic":
        x0 = pos
        ubar = rng.uniform(-0.7, 0.7, (N, 2))
        u_prev = rng.uniform(-0.5, 0.5, 2)
    elif name == "crowdnav_unicycle":
        x0 = np.array([*pos, rng.uniform(-np.pi, np.pi)])
        ubar = np.column_stack([rng.uniform(0.2, V_MAX, N), rng.uniform(-1, 1, N)])
        u_prev = np.array([rng.uniform(0, V_MAX), rng.uniform(-W_MAX, W_MAX)])
    else:  # a measured speed above the bound in a third of the cases (relaxed bounds)
        v0 = rng.uniform(0.0, V_MAX) if seed % 3 else 1.4
        x0 = np.array([*pos, rng.uniform(-np.pi, np.pi), v0, rng.uniform(-1, 1)])
        ubar = rng.uniform(-1, 1, (N, 2))
        u_prev = rng.uniform(-1, 1, 2)
    xbar = model.rollout(x0, ubar, dt)
    ks = rng.integers(1, N + 1, M)
    base = xbar[ks, :2] + rng.normal(size=(M, 2)) * rng.choice([0.05, 0.5, 1.5], M)[:, None]
    vel = rng.normal(size=(M, 2)) * 0.6
    t = (np.arange(1, N + 1) - ks[:, None]) * dt
    means = base[:, None, :] + t[..., None] * vel[:, None, :]
    covs = random_covariances(rng, (M, N), scale=0.15)
    weights = CostWeights(
        position=float(rng.uniform(0.5, 2)),
        terminal=float(rng.uniform(0, 10)),
        control=(float(rng.uniform(0.01, 0.2)), float(rng.uniform(0.01, 0.2))),
        rate=(float(rng.uniform(0, 1)), float(rng.uniform(0, 0.3))),
        heading=float(rng.uniform(0, 0.2)),
    )
    return dict(
        name=name,
        model=model,
        N=N,
        M=M,
        dt=dt,
        x0=x0,
        goal=goal,
        u_prev=u_prev,
        ubar=ubar,
        xbar=xbar,
        means=means,
        covs=covs,
        radii=rng.uniform(0.2, 0.5, M) + 0.25,
        deltas=rng.uniform(0.01, 0.2, (N, M)),
        weights=weights,
    )


def _linearized_dynamics(sc: dict, k: int, x_prev, u):
    """``f(x̄, ū) + A (x − x̄) + B (u − ū)`` written from the model's equations."""
    dt, xb, ub = sc["dt"], sc["xbar"][k], sc["ubar"][k]
    if sc["name"] == "holonomic":
        return x_prev + dt * u  # linear already
    if sc["name"] == "crowdnav_unicycle":
        th2 = xb[2] + dt * ub[1]
        v = ub[0]
        f = np.array([xb[0] + dt * v * np.cos(th2), xb[1] + dt * v * np.sin(th2), th2])
        A = np.array([[1, 0, -dt * v * np.sin(th2)], [0, 1, dt * v * np.cos(th2)], [0, 0, 1]])
        B = np.array(
            [
                [dt * np.cos(th2), -dt * dt * v * np.sin(th2)],
                [dt * np.sin(th2), dt * dt * v * np.cos(th2)],
                [0, dt],
            ]
        )
        return f + A @ (x_prev - xb) + B @ (u - ub)
    # acceleration model over rotate-then-move: v' = v + dt a, ω' = ω + dt α
    v2, w2 = xb[3] + dt * ub[0], xb[4] + dt * ub[1]
    th2 = xb[2] + dt * w2
    c, s = np.cos(th2), np.sin(th2)
    f = np.array([xb[0] + dt * v2 * c, xb[1] + dt * v2 * s, th2, v2, w2])
    # ∂/∂(px, py, θ, v, ω)
    A = np.array(
        [
            [1, 0, -dt * v2 * s, dt * c, -dt * dt * v2 * s],
            [0, 1, dt * v2 * c, dt * s, dt * dt * v2 * c],
            [0, 0, 1, 0, dt],
            [0, 0, 0, 1, 0],
            [0, 0, 0, 0, 1],
        ]
    )
    B = np.array(
        [
            [dt * dt * c, -(dt**3) * v2 * s],
            [dt * dt * s, dt**3 * v2 * c],
            [0, dt * dt],
            [dt, 0],
            [0, dt],
        ]
    )
    return f + A @ (x_prev - xb) + B @ (u - ub)


def _cvxpy_reference(sc: dict, sides: int = 12):
    N, M, dt, w = sc["N"], sc["M"], sc["dt"], sc["weights"]
    x0, goal, u_prev, xbar = sc["x0"], sc["goal"], sc["u_prev"], sc["xbar"]
    nx = x0.size
    X = cp.Variable((N, nx))
    U = cp.Variable((N, 2))
    cons = []
    holo = sc["name"] == "holonomic"
    accel = sc["name"] == "unicycle_accel"
    if holo:  # the inscribed polygon = convex hull of its vertices on the speed circle
        ang = 2 * np.pi * np.arange(sides) / sides
        verts = V_MAX * np.stack([np.cos(ang), np.sin(ang)], 1)
        lam = cp.Variable((N, sides), nonneg=True)
        cons += [cp.sum(lam, axis=1) == 1, U == lam @ verts]
        rate = np.array([A_MAX * dt, A_MAX * dt])
    elif accel:
        cons += [cp.abs(U[:, 0]) <= A_MAX, cp.abs(U[:, 1]) <= ALPHA_MAX]
        # v, ω bounds, where x0 is outside: what full deceleration reaches
        k = np.arange(1, N + 1)
        v_hi = np.maximum(V_MAX, x0[3] - k * dt * A_MAX) if x0[3] > V_MAX else np.full(N, V_MAX)
        cons += [X[:, 3] >= 0.0, X[:, 3] <= v_hi, cp.abs(X[:, 4]) <= W_MAX]
        rate = None
    else:
        cons += [U[:, 0] >= 0, U[:, 0] <= V_MAX, cp.abs(U[:, 1]) <= W_MAX]
        rate = np.array([A_MAX * dt, ALPHA_MAX * dt])
    for k in range(N):
        x_prev = x0 if k == 0 else X[k - 1]
        cons.append(X[k] == _linearized_dynamics(sc, k, x_prev, U[k]))
        if rate is not None:
            du = U[k] - (u_prev if k == 0 else U[k - 1])
            cons += [cp.abs(du[0]) <= rate[0], cp.abs(du[1]) <= rate[1]]
    d = goal - x0[:2]
    cost = 0
    for k in range(N):
        cost += w.position * cp.sum_squares(X[k, :2] - goal)
        if not holo:
            th_ref = x0[2] + (np.arctan2(d[1], d[0]) - x0[2] + np.pi) % (2 * np.pi) - np.pi
            cost += w.heading * (X[k, 2] - th_ref) ** 2
        cost += w.control[0] * U[k, 0] ** 2 + w.control[1] * U[k, 1] ** 2
        du = U[k] - (u_prev if k == 0 else U[k - 1])
        cost += w.rate[0] * du[0] ** 2 + w.rate[1] * du[1] ** 2
    cost += w.terminal * cp.sum_squares(X[N - 1, :2] - goal)
    S = cp.Variable((N, M), nonneg=True) if M else None
    if M:
        for k in range(N):
            for j in range(M):
                mu, Sig = sc["means"][j, k], sc["covs"][j, k]
                n = (xbar[k + 1, :2] - mu) / np.linalg.norm(xbar[k + 1, :2] - mu)
                z = norm.ppf(1 - sc["deltas"][k, j])
                cons.append(
                    n @ (X[k, :2] - mu) + S[k, j] >= sc["radii"][j] + z * math.sqrt(n @ Sig @ n)
                )
        cost += w.slack_linear * cp.sum(S) + w.slack_quadratic * cp.sum_squares(S)
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    assert prob.status == cp.OPTIMAL, prob.status
    return float(prob.value), X.value, U.value


def _library_qp(sc: dict):
    N, M, model = sc["N"], sc["M"], sc["model"]
    lim = model.limits(_config(sc["dt"]))
    layout = QPLayout(N, M + 1, nx=model.nx, nu=model.nu, rate_rows=lim.has_rate)
    builder = QPBuilder(
        layout, model, sc["dt"], sc["weights"], lim.u_lower, lim.u_upper, lim.rate, limits=lim
    )
    hs = linearize_chance_constraints(
        sc["xbar"][1:, :2],
        sc["means"],
        sc["covs"],
        sc["radii"],
        z_value(sc["deltas"]) if M else np.zeros((N, 0)),
    )
    th_ref = heading_reference(sc["x0"], sc["goal"], model.heading_index)
    data = StepData(
        sc["x0"],
        sc["xbar"],
        sc["ubar"],
        hs.normals,
        hs.offsets,
        np.broadcast_to(sc["goal"], (N, 2)),
        sc["goal"],
        sc["u_prev"],
        th_ref,
    )
    return builder.build(data)


CASES = [(name, seed) for name in MODELS for seed in range(8)]
_REF: dict[tuple[str, int], tuple] = {}


@pytest.mark.parametrize("solver", SOLVERS)
def test_model_qps_agree_with_cvxpy_reference(solver):
    backend = make_backend(solver, "auto", "default")
    polygon_active = velocity_bound_active = false_infeasible = 0
    for name, seed in CASES:
        sc = _scenario(name, seed)
        if (name, seed) not in _REF:
            _REF[name, seed] = _cvxpy_reference(sc)
        obj_ref, X, U = _REF[name, seed]
        qp = _library_qp(sc)
        res = backend.solve(qp)
        if solver == "proxqp" and res.status is SolveStatus.PRIMAL_INFEASIBLE:
            # ProxQP's known false infeasibility on feasible planner QPs (docs/solvers.md):
            # cvxpy solved this one; the planner falls back on such a status, and it
            # must stay rare
            false_infeasible += 1
            continue
        assert res.usable, (name, seed, res.status, res.raw_status)
        xs, us, _ = qp.layout.split(res.z)
        obj_err = abs(qp.objective(res.z) - obj_ref) / max(1.0, abs(obj_ref))
        assert obj_err <= 1e-4, (name, seed, obj_err)
        np.testing.assert_allclose(us, U, atol=2e-3, err_msg=f"{name} {seed}")
        np.testing.assert_allclose(xs, X, atol=2e-3, err_msg=f"{name} {seed}")
        if name == "holonomic":
            polygon_active += int(
                np.any(np.linalg.norm(U, axis=1) > V_MAX * math.cos(math.pi / 12))
            )
        if name == "unicycle_accel":
            velocity_bound_active += int(np.any(X[:, 3] > V_MAX - 1e-4) or np.any(X[:, 3] < 1e-4))
    assert polygon_active >= 2 and velocity_bound_active >= 2, (
        polygon_active,
        velocity_bound_active,
    )
    assert false_infeasible <= 1, false_infeasible
