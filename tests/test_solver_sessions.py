"""Persistent solver sessions (OSQP, Clarabel, ProxQP) against one-shot solves and cvxpy.

The planner QPs are assembled with :class:`QPBuilder` from seeded, realistic
step data: a nominal rollout, obstacles on and near it (active slacks), a far
goal (speed at its upper bound). The cvxpy reference is written here from the
unicycle model, the half-spaces and the cost weights, not from the matrices.
"""

from __future__ import annotations

import dataclasses

import cvxpy as cp
import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp
from conftest import SOLVERS, random_covariances

from sqpnav import GaussianPrediction
from sqpnav.config import CostWeights, PlannerConfig
from sqpnav.errors import ConfigError
from sqpnav.models import Unicycle
from sqpnav.planner import Planner
from sqpnav.qp import QPBuilder, QPLayout, StepData
from sqpnav.risk import linearize_chance_constraints, z_value
from sqpnav.solvers import (
    ClarabelSession,
    OsqpSession,
    ProxsuiteSession,
    QpsolversBackend,
    SolveStatus,
    WarmStart,
    make_backend,
)
from sqpnav.solvers.piqp_ import PiqpSession
from sqpnav.solvers.registry import SESSION_BACKENDS
from sqpnav.solvers.warmstart import shift_warm_start

U_LO = np.array([0.0, -1.5])
U_HI = np.array([1.2, 1.5])
RATE = np.array([0.25, 0.6])
DT = 0.1
WEIGHTS = CostWeights()


def _step_data(seed: int, N: int, M: int, cap: int) -> tuple[StepData, dict]:
    rng = np.random.default_rng(seed)
    x0 = np.array([0.0, 0.0, rng.uniform(-0.3, 0.3)])
    goal = np.array([rng.uniform(6, 10), rng.uniform(-1, 1)])
    ubar = np.column_stack([rng.uniform(0.6, 1.2, N), rng.uniform(-0.3, 0.3, N)])
    xbar = Unicycle().rollout(x0, ubar, DT)
    ks = rng.integers(N // 3, N + 1, M)
    spread = rng.choice([0.05, 0.4, 1.5], M)
    base = xbar[ks, :2] + rng.normal(size=(M, 2)) * spread[:, None]
    vel = rng.normal(size=(M, 2)) * 0.5
    t = (np.arange(1, N + 1) - ks[:, None]) * DT
    means = base[:, None, :] + t[..., None] * vel[:, None, :]
    covs = random_covariances(rng, (M, N), 0.15) * np.sqrt(1 + np.arange(N))[None, :, None, None]
    radii = rng.uniform(0.3, 0.6, M)
    deltas = rng.uniform(0.01, 0.1, (N, M))
    hs = linearize_chance_constraints(xbar[1:, :2], means, covs, radii, z_value(deltas))
    u_prev = np.array([rng.uniform(0.4, 1.0), rng.uniform(-0.2, 0.2)])
    d = goal - x0[:2]
    th_ref = float(x0[2] + (np.arctan2(d[1], d[0]) - x0[2] + np.pi) % (2 * np.pi) - np.pi)
    data = StepData(
        x0, xbar, ubar, hs.normals, hs.offsets, np.broadcast_to(goal, (N, 2)), goal, u_prev, th_ref
    )
    return data, dict(N=N, M=M, normals=hs.normals, offsets=hs.offsets, th_ref=th_ref)


def _builder(N: int, cap: int) -> QPBuilder:
    return QPBuilder(QPLayout(N, cap), Unicycle(), DT, WEIGHTS, U_LO, U_HI, RATE)


CASES = [(seed, N, M, cap) for seed, (N, M, cap) in enumerate([(10, 3, 3), (15, 4, 6)] * 3)]


def _qp(case):
    seed, N, M, cap = case
    data, info = _step_data(seed, N, M, cap)
    return _builder(N, cap).build(data), data, info


def _cvxpy(data: StepData, info: dict) -> tuple[float, np.ndarray]:
    """Reference optimum (objective incl. constant, controls (N, 2)) from the model."""
    N, M, w = info["N"], info["M"], WEIGHTS
    X, U = cp.Variable((N, 3)), cp.Variable((N, 2))
    S = cp.Variable((N, M), nonneg=True)
    cons = [U >= U_LO[None], U <= U_HI[None]]
    cost = 0
    for k in range(N):
        xb, ub = data.nominal_states[k], data.nominal_controls[k]
        th, v = xb[2], ub[0]
        A = np.array([[1, 0, -DT * v * np.sin(th)], [0, 1, DT * v * np.cos(th)], [0, 0, 1]])
        B = np.array([[DT * np.cos(th), 0], [DT * np.sin(th), 0], [0, DT]])
        f = xb + DT * np.array([v * np.cos(th), v * np.sin(th), ub[1]])
        xp = data.x0 if k == 0 else X[k - 1]
        cons.append(X[k] == f + A @ (xp - xb) + B @ (U[k] - ub))
        du = U[k] - (data.previous_control if k == 0 else U[k - 1])
        cons += [cp.abs(du) <= RATE]
        cost += w.position * cp.sum_squares(X[k, :2] - data.reference[k])
        cost += w.heading * (X[k, 2] - info["th_ref"]) ** 2
        cost += w.control[0] * U[k, 0] ** 2 + w.control[1] * U[k, 1] ** 2
        cost += w.rate[0] * du[0] ** 2 + w.rate[1] * du[1] ** 2
        for j in range(M):
            cons.append(info["normals"][k, j] @ X[k, :2] + S[k, j] >= info["offsets"][k, j])
    cost += w.terminal * cp.sum_squares(X[N - 1, :2] - data.goal)
    cost += w.slack_linear * cp.sum(S) + w.slack_quadratic * cp.sum_squares(S)
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    assert prob.status == cp.OPTIMAL
    return float(prob.value), np.asarray(U.value)


@pytest.fixture(scope="module")
def references():
    out = []
    for case in CASES:
        qp, data, info = _qp(case)
        obj, U = _cvxpy(data, info)
        out.append((case, qp, obj, U))
    return out


def test_cases_exercise_slacks_and_bounds(references):
    hi = ClarabelSession("high")
    slack = bound = 0
    for _case, qp, _obj, _U in references:
        res = hi.solve(qp)
        _, us, ss = qp.layout.split(res.z)
        slack += int(ss.max() > 1e-3)
        bound += int(np.any(us[:, 0] > U_HI[0] - 1e-6) or np.any(us[:, 0] < U_LO[0] + 1e-6))
    assert slack >= 3 and bound >= 3, (slack, bound)


@pytest.mark.parametrize("solver", SOLVERS)
def test_session_matches_oneshot_clarabel_high_and_cvxpy(solver, references):
    session = SESSION_BACKENDS[solver]("default", None)
    assert session.persistent
    oneshot = QpsolversBackend(solver, "default")
    hi = ClarabelSession("high")
    for _case, qp, obj, U in references:  # one session across QPs of different patterns
        res = session.solve(qp)
        assert res.status is SolveStatus.SOLVED, (res.status, res.raw_status)
        ref_hi = hi.solve(qp)
        one = oneshot.solve(qp)
        _, us, _ = qp.layout.split(res.z)
        scale = 1.0 + abs(obj)
        assert abs(qp.objective(res.z) - obj) <= 1e-4 * scale
        assert abs(qp.objective(ref_hi.z) - obj) <= 1e-8 * scale
        assert np.abs(us - U).max() <= 1e-3
        if one.usable:
            assert abs(qp.objective(one.z) - qp.objective(res.z)) <= 1e-4 * scale
        assert qp.primal_residual(res.z) <= 1e-4


@pytest.mark.parametrize("solver", SOLVERS)
def test_session_duals_satisfy_stationarity(solver, references):
    """``∇f + Aᵀy_eq + Cᵀy_ineq + y_box = 0`` in the documented sign convention."""
    session = SESSION_BACKENDS[solver]("high", None)
    for _case, qp, _obj, _U in references[:3]:
        r = session.solve(qp)
        grad = qp.P @ r.z + qp.q
        resid = grad + qp.A.T @ r.y_eq + qp.C.T @ r.y_ineq + r.y_box
        assert np.abs(resid).max() <= 1e-3 * (1 + np.abs(grad).max())


@pytest.mark.parametrize("solver", SOLVERS)
def test_session_updates_are_never_stale(solver):
    """A sequence of updated QPs of one pattern: every answer equals a fresh solve."""
    N, cap = 12, 4
    b = _builder(N, cap)
    qps = [b.build(_step_data(100 + i, N, 3, cap)[0]) for i in range(4)]
    session = SESSION_BACKENDS[solver]("default", None)
    ref = ClarabelSession("high")
    seq = [0, 1, 2, 1, 3, 0]
    last = None
    for i in seq:
        r = session.solve(qps[i], last)
        exact = ref.solve(qps[i])
        obj = qps[i].objective(exact.z)
        assert abs(qps[i].objective(r.z) - obj) <= 1e-4 * (1 + abs(obj)), (i, solver)
        last = WarmStart(r.z, r.y_eq, r.y_ineq, r.y_box)
    assert session.setups == 1  # values only, one workspace


@pytest.mark.parametrize("cls", [OsqpSession, ClarabelSession, ProxsuiteSession])
def test_pattern_change_rebuilds(cls):
    s = cls("default")
    qa = _builder(10, 2).build(_step_data(1, 10, 2, 2)[0])
    qb = _builder(10, 4).build(_step_data(2, 10, 3, 4)[0])
    qc = _builder(14, 4).build(_step_data(3, 14, 3, 4)[0])
    for qp, setups in ((qa, 1), (qa, 1), (qb, 2), (qc, 3), (qc, 3), (qa, 4)):
        r = s.solve(qp)
        assert r.usable and s.setups == setups
        assert r.z is not None and r.z.size == qp.n
    s.reset()
    s.solve(qa)
    assert s.setups == 5


@pytest.mark.parametrize("solver", SOLVERS)
def test_infeasible_qp_is_a_status(solver):
    import dataclasses

    qp = _builder(8, 2).build(_step_data(5, 8, 2, 2)[0])
    lb = qp.lb.copy()
    ub = qp.ub.copy()
    sl = qp.layout.control_slice
    lb[sl], ub[sl] = 1.0, 1.0  # every control fixed at 1 ...
    bad = dataclasses.replace(qp, lb=lb, ub=ub, c_upper=np.minimum(qp.c_upper, 0.01))
    r = SESSION_BACKENDS[solver]("default", None).solve(bad)  # ... violates the rate rows
    assert not r.usable
    assert r.status is not SolveStatus.SOLVED


def test_make_backend_modes():
    assert isinstance(make_backend("osqp"), OsqpSession)
    assert isinstance(make_backend("clarabel", "session"), ClarabelSession)
    assert isinstance(make_backend("proxqp", "auto"), ProxsuiteSession)
    assert not make_backend("osqp", "oneshot").persistent
    assert not make_backend("proxqp", "oneshot").persistent


def _closed_loop_calls(steps: int = 25) -> list:
    """(qp, warm) pairs exactly as the planner passes them on ``sqpnav demo``'s scenario."""
    P0 = np.diag([0.15**2, 0.15**2, 0.3**2, 0.3**2])
    ped = np.array([[3.0, 1.0, 0.0, -0.6], [4.0, -1.2, 0.0, 0.7]])
    planner = Planner(PlannerConfig(solver="clarabel"))
    calls = []
    solve = planner.backend.solve

    def record(qp, warm=None):
        calls.append((qp, warm))
        return solve(qp, warm)

    planner.backend.solve = record  # type: ignore[method-assign]
    x = np.zeros(3)
    for _ in range(steps):
        pred = GaussianPrediction.constant_velocity(
            ped, [P0, P0], [0.35, 0.35], 25, DT, q_pos=0.05, q_vel=0.05
        )
        r = planner.plan(x, [6.0, 0.0], pred)
        x = Unicycle().step(x, r.control, DT)
        ped[:, :2] += DT * ped[:, 2:]
    return [(qp, w) for qp, w in calls if w is not None]


def test_warm_start_lowers_osqp_iterations_on_closed_loop():
    calls = _closed_loop_calls()
    assert len(calls) >= 20
    its = {}
    for mode in ("cold", "warm"):
        s = OsqpSession("low")
        its[mode] = [s.solve(qp, w if mode == "warm" else None).iterations for qp, w in calls]
    assert np.median(its["warm"]) < np.median(its["cold"]), its


def test_warm_start_lowers_proxqp_iterations_on_closed_loop():
    calls = _closed_loop_calls(8)
    its = {}
    for mode in ("cold", "warm"):
        s = ProxsuiteSession("low")
        its[mode] = [s.solve(qp, w if mode == "warm" else None).iterations for qp, w in calls]
    assert np.median(its["warm"]) < np.median(its["cold"]), its


def test_shift_warm_start_moves_every_stage():
    layout = QPLayout(4, 2)
    z = np.arange(layout.n_variables, dtype=float)
    y_eq = np.arange(layout.n_eq, dtype=float)
    y_in = np.arange(layout.n_ineq, dtype=float)
    w = shift_warm_start(WarmStart(z, y_eq, y_in, z.copy()), layout)
    assert w is not None
    xs, us, ss = layout.split(w.z)
    x0, u0, s0 = layout.split(z)
    np.testing.assert_array_equal(xs[:-1], x0[1:])
    np.testing.assert_array_equal(xs[-1], x0[-1])
    np.testing.assert_array_equal(us[:-1], u0[1:])
    np.testing.assert_array_equal(ss[:-1], s0[1:])
    np.testing.assert_array_equal(w.y_eq[:-3], y_eq[3:])
    ch = layout.n_chance
    np.testing.assert_array_equal(w.y_ineq[: ch - 2], y_in[2:ch])
    np.testing.assert_array_equal(w.y_ineq[ch:-2], y_in[ch + 2 :])
    assert shift_warm_start(WarmStart(z[:-1]), layout) is None


def test_obstacle_count_changes_do_not_rebuild():
    """Capacity grows by doubling; fewer obstacles are padded, so the workspace stays."""
    planner = Planner(PlannerConfig(solver="osqp", max_obstacles=4, max_iterations=2))
    backend = planner.backend
    assert isinstance(backend, OsqpSession)
    rng = np.random.default_rng(0)
    P0 = np.diag([0.1**2, 0.1**2, 0.2**2, 0.2**2])
    x = np.zeros(3)
    for m in (2, 4, 1, 3, 0, 4):
        st = np.column_stack([rng.uniform(2, 5, m), rng.uniform(-2, 2, m), np.zeros((m, 2))])
        pred = GaussianPrediction.constant_velocity(st, [P0] * m, [0.3] * m, 25, DT) if m else None
        planner.plan(x, [6.0, 0.0], pred)
    assert planner.capacity == 4
    assert backend.setups == 1
    st = np.column_stack([rng.uniform(2, 5, 5), rng.uniform(-2, 2, 5), np.zeros((5, 2))])
    planner.plan(
        x, [6.0, 0.0], GaussianPrediction.constant_velocity(st, [P0] * 5, [0.3] * 5, 25, DT)
    )
    assert planner.capacity == 8  # doubled
    assert backend.setups == 2


def test_builder_shares_its_constant_arrays_read_only():
    """P, lb, ub are the same in every QP of a builder: shared, and nobody can write them."""
    b = _builder(10, 3)
    q1 = b.build(_step_data(0, 10, 3, 3)[0])
    q2 = b.build(_step_data(1, 10, 3, 3)[0])
    assert q1.P is q2.P and q1.lb is q2.lb and q1.ub is q2.ub
    for arr in (q1.P.data, q1.lb, q1.ub):
        with pytest.raises(ValueError):
            arr[0] = 1.0
    assert not np.shares_memory(q1.q, q2.q) and not np.shares_memory(q1.C.data, q2.C.data)


# HiGHS stops with status "unknown" on some of these QPs (documented in docs/bench_qp.md)
@pytest.mark.parametrize("solver", [s for s in qpsolvers.sparse_solvers if s != "highs"])
def test_oneshot_solvers_accept_the_builders_read_only_arrays(solver):
    qp, _, _ = _qp(CASES[1])
    r = make_backend(solver, "oneshot", "default").solve(qp)
    exact = ClarabelSession("high").solve(qp)
    assert r.status.ok, (solver, r.raw_status)
    obj = qp.objective(exact.z)
    assert abs(qp.objective(r.z) - obj) <= 1e-3 * (1 + abs(obj))


def test_piqp_preconditioner_refresh_and_changed_costs_are_never_stale():
    """The PIQP session keeps its scaling between updates, refreshes it every
    ``refresh_every`` updates, and leaves P out of an update only when it is the
    previous QP's read-only P: every answer equals the exact optimum."""
    N, cap = 12, 4
    b = _builder(N, cap)
    qps = [b.build(_step_data(100 + i, N, 3, cap)[0]) for i in range(4)]
    P3 = qps[0].P.copy()  # same pattern, other values, a writeable new object
    P3.data = P3.data * 3.0
    qps.append(dataclasses.replace(qps[1], P=P3))
    session = PiqpSession("default", refresh_every=2)
    ref = ClarabelSession("high")
    for i in [0, 1, 4, 2, 4, 3, 0, 4, 1]:
        r = session.solve(qps[i])
        exact = ref.solve(qps[i])
        obj = qps[i].objective(exact.z)
        assert r.status.ok
        assert abs(qps[i].objective(r.z) - obj) <= 1e-6 * (1 + abs(obj)), i
        np.testing.assert_allclose(r.z, exact.z, atol=2e-3)
    assert session.setups == 1
    with pytest.raises(ConfigError, match="refresh_every must be >= 1, got 0"):
        PiqpSession(refresh_every=0)


def test_osqp_cold_solve_does_not_depend_on_what_the_session_solved_before():
    """A cold start restarts ρ too (adaptive ρ moves it): the same iterates as a
    fresh workspace, whatever was solved before."""
    N, cap = 12, 4
    b = _builder(N, cap)
    qps = [b.build(_step_data(200 + i, N, 3, cap)[0]) for i in range(3)]
    session = OsqpSession("default")
    for qp in qps[:2]:
        session.solve(qp)
    again = session.solve(qps[2])
    fresh = OsqpSession("default").solve(qps[2])
    assert session.setups == 1
    assert again.iterations == fresh.iterations
    np.testing.assert_allclose(again.z, fresh.z, atol=1e-9)


def test_marked_stacking_and_upper_triangle_reproduce_scipy(rng):
    """The value maps every session builds once per pattern: a gather from the source
    vector gives vstack of the (row-selected, signed) blocks and triu(P), explicit zeros
    included."""
    from sqpnav.solvers.structure import marked, stack_marked, upper_triangle

    qp, _, _ = _qp(CASES[1])
    C, A = qp.C.copy(), qp.A.copy()
    C.data = rng.normal(size=C.nnz)
    C.data[::7] = 0.0  # explicit zeros stay in the pattern
    A.data = rng.normal(size=A.nnz)
    rows = np.flatnonzero(rng.random(C.shape[0]) < 0.5)
    perm, indices, indptr, shape = stack_marked(
        [marked(A), marked(C, A.nnz)[rows], marked(C, A.nnz + C.nnz)]
    )
    source = np.concatenate([A.data, C.data, -C.data])
    got = sp.csc_matrix((source[perm], indices, indptr), shape=shape)
    want = sp.vstack([A, C.tocsr()[rows], -C], format="csc")
    assert got.nnz == A.nnz + C[rows].nnz + C.nnz
    np.testing.assert_array_equal(got.toarray(), want.toarray())
    keep, up_indices, up_indptr = upper_triangle(qp.P)
    up = sp.csc_matrix((qp.P.data[keep], up_indices, up_indptr), shape=qp.P.shape)
    np.testing.assert_array_equal(up.toarray(), sp.triu(qp.P).toarray())


def test_a_session_without_reset_cannot_be_built() -> None:
    """``CopyableSession.reset`` is abstract: pickling relies on every session defining it."""
    from sqpnav.solvers.base import CopyableSession

    class NoReset(CopyableSession):
        pass

    with pytest.raises(TypeError, match="reset"):
        NoReset()  # type: ignore[abstract]
