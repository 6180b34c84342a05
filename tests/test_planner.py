"""Planner behaviour: result contract, Monte Carlo safety, fallbacks, validation."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SOLVERS, corridor_prediction, random_covariances
from scipy.stats import beta

from sqpnav import GaussianPrediction, InputError, Planner, PlannerConfig, PlanStatus
from sqpnav.solvers import QPResult, SolveStatus
from sqpnav.sqp import nonlinear_margins


def _crossing_prediction(rng, M, N, dt, scale=0.08):
    pos = np.column_stack([rng.uniform(1.0, 5.0, M), rng.uniform(-2.5, 2.5, M)])
    vel = np.column_stack([rng.normal(0, 0.3, M), -np.sign(pos[:, 1]) * rng.uniform(0.2, 0.8, M)])
    t = np.arange(N + 1) * dt
    means = pos[:, None] + t[None, :, None] * vel[:, None]
    covs = random_covariances(rng, (M, N + 1), scale=scale) * (1 + t)[None, :, None, None]
    return GaussianPrediction(means, covs, rng.uniform(0.2, 0.4, M))


@pytest.mark.parametrize("solver", SOLVERS)
def test_result_contract_on_demo_scenario(solver):
    cfg = PlannerConfig(solver=solver)
    pred = corridor_prediction()
    res = Planner(cfg).plan(state=np.zeros(3), goal=np.array([6.0, 0.0]), prediction=pred)
    N, M = cfg.horizon, 2
    assert res.status.value == "solved"
    assert res.control.shape == (2,) and res.states.shape == (N + 1, 3)
    assert res.controls.shape == (N, 2) and res.margins.shape == (N, M)
    assert res.deltas.shape == (N, M) and np.allclose(res.deltas, cfg.delta)
    assert res.solver == solver and res.iterations >= 1
    assert {"solve", "assemble", "linearize", "total"} <= set(res.timings)
    np.testing.assert_allclose(res.control, res.controls[0])
    # the states are the rollout of the controls from the current state
    from sqpnav.models import Unicycle

    np.testing.assert_allclose(res.states, Unicycle().rollout(np.zeros(3), res.controls, cfg.dt))
    # margins follow the documented definition, recomputed here
    from scipy.stats import norm

    z = norm.ppf(1 - cfg.delta)
    for k in range(N):
        for j in range(M):
            d = res.states[k + 1, :2] - pred.means[j, k + 1]
            n = d / np.linalg.norm(d)
            s = np.sqrt(n @ pred.covariances[j, k + 1] @ n)
            want = n @ d - (pred.radii[j] + cfg.robot_radius) - z * s
            assert abs(res.margins[k, j] - want) < 1e-9
    assert res.min_margin >= -1e-6
    # the bounds and acceleration limits hold
    assert np.all(res.controls[:, 0] >= cfg.v_bounds[0] - 1e-6)
    assert np.all(res.controls[:, 0] <= cfg.v_bounds[1] + 1e-6)
    du = np.diff(np.vstack([np.zeros(2), res.controls]), axis=0)
    assert np.all(np.abs(du[:, 0]) <= cfg.a_max * cfg.dt + 1e-6)


@pytest.mark.parametrize("seed", range(8))
def test_monte_carlo_collision_frequency_within_delta(seed):
    """Every stage with a non-negative margin: empirical Pr(collision) ≤ δ_kj."""
    rng = np.random.default_rng(seed)
    N, dt, M = 20, 0.15, int(rng.integers(1, 5))
    delta = float(rng.choice([0.05, 0.1, 0.2]))
    cfg = PlannerConfig(horizon=N, dt=dt, delta=delta, solver="clarabel", robot_radius=0.25)
    pred = _crossing_prediction(rng, M, N, dt)
    res = Planner(cfg).plan(np.array([0.0, 0.0, 0.0]), np.array([6.0, 0.0]), pred)
    n_samples = 20000
    samples = pred.sample(rng, n_samples)[:, :, 1:]  # (S, M, N, 2)
    p = res.states[1:, :2]
    dist = np.linalg.norm(samples - p[None, None], axis=-1)  # (S, M, N)
    R = (pred.radii + cfg.robot_radius)[None, :, None]
    freq_hits = np.sum(dist <= R, axis=0).T  # (N, M)
    checked = 0
    for k in range(N):
        for j in range(M):
            if res.margins[k, j] >= 0:
                checked += 1
                # one-sided Clopper–Pearson lower bound must not exceed δ
                hits = int(freq_hits[k, j])
                lower = 0.0 if hits == 0 else float(beta.ppf(1e-4, hits, n_samples - hits + 1))
                assert lower <= res.deltas[k, j], (k, j, hits / n_samples)
    assert checked >= N * M // 2


def test_margins_are_a_certificate_for_correlated_covariances(rng):
    """Margins ≥ 0 from nonlinear_margins imply the bound for rotated ellipses too."""
    from sqpnav.sqp import ConstraintData

    N, M = 10, 3
    means = rng.normal(size=(M, N, 2)) * 2
    covs = random_covariances(rng, (M, N), scale=0.6)
    cons = ConstraintData(means, covs, np.full(M, 0.5), np.full((N, M), 1.6448536))
    pos = rng.normal(size=(N, 2)) * 4
    marg = nonlinear_margins(pos, cons, np.zeros(2))
    samples = rng.standard_normal((40000, M, N, 2))
    L = np.linalg.cholesky(covs)
    o = means[None] + np.einsum("mkab,smkb->smka", L, samples)
    coll = np.mean(np.linalg.norm(o - pos[None, None], axis=-1) <= 0.5, axis=0).T
    assert np.all(coll[marg >= 0] <= 0.05 + 0.005)


class _FailingBackend:
    name = "failing"
    persistent = False

    def solve(self, qp, warm=None):
        return QPResult(None, SolveStatus.NUMERICAL_ERROR, self.name, raw_status="injected")

    def reset(self):
        pass


def test_qp_failure_gives_brake_fallback_not_exception():
    cfg = PlannerConfig(a_max=1.0)
    planner = Planner(cfg)
    planner.backend = _FailingBackend()
    res = planner.plan(
        np.zeros(3), np.array([5.0, 0.0]), corridor_prediction(), previous_control=[0.8, 0.3]
    )
    assert res.status is PlanStatus.FALLBACK_BRAKE and res.status.is_fallback
    assert np.all(np.isfinite(res.control))
    assert res.control[0] == pytest.approx(0.8 - cfg.a_max * cfg.dt)
    assert res.qp_status is SolveStatus.NUMERICAL_ERROR


def test_qp_failure_reuses_shifted_plan_when_still_safe():
    planner = Planner(PlannerConfig())
    first = planner.plan(np.zeros(3), np.array([6.0, 0.0]), None)
    assert first.status is PlanStatus.SOLVED
    planner.backend = _FailingBackend()
    x1 = first.states[1]
    res = planner.plan(x1, np.array([6.0, 0.0]), None)
    assert res.status is PlanStatus.FALLBACK_SHIFTED
    np.testing.assert_allclose(res.control, first.controls[1])


def test_inputs_not_mutated_and_bad_inputs_rejected():
    planner = Planner(PlannerConfig(horizon=10))
    state = np.array([0.0, 0.0, 0.1])
    goal = np.array([3.0, 1.0])
    pred = corridor_prediction(horizon=10)
    means_before = pred.means.copy()
    planner.plan(state, goal, pred)
    np.testing.assert_array_equal(state, [0.0, 0.0, 0.1])
    np.testing.assert_array_equal(goal, [3.0, 1.0])
    np.testing.assert_array_equal(pred.means, means_before)
    with pytest.raises(InputError, match=r"state must have shape \(3,\), got \(2,\)"):
        planner.plan(np.zeros(2), goal, pred)
    with pytest.raises(InputError, match="goal must be finite"):
        planner.plan(state, [np.nan, 0.0], pred)
    with pytest.raises(InputError, match="prediction covers 5 steps but the horizon is 10"):
        planner.plan(state, goal, corridor_prediction(horizon=5))
    with pytest.raises(InputError, match="prediction must be a GaussianPrediction"):
        planner.plan(state, goal, prediction="people")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="reference must have shape"):
        planner.plan(state, goal, pred, reference=np.zeros((3, 2)))
    with pytest.raises(InputError, match="deltas must have shape"):
        planner.plan(state, goal, pred, deltas=np.full((10, 3), 0.1))


def test_capacity_grows_by_doubling_without_losing_correctness(rng):
    planner = Planner(PlannerConfig(horizon=12, solver="clarabel", max_obstacles=2))
    assert planner.capacity == 2
    x = np.zeros(3)
    for M in (1, 3, 2, 7):
        pred = _crossing_prediction(rng, M, 12, 0.1)
        res = planner.plan(x, np.array([5.0, 0.0]), pred)
        assert res.margins.shape == (12, M)
    assert planner.capacity == 8  # 2 → max(3, 4) = 4 → max(7, 8) = 8


def test_memory_restore_replays_the_same_plan():
    planner = Planner(PlannerConfig(horizon=12, solver="clarabel"))
    pred = corridor_prediction(horizon=12)
    planner.plan(np.zeros(3), np.array([6.0, 0.0]), pred)
    snap = planner.memory()
    x1 = np.array([0.05, 0.0, 0.02])
    a = planner.plan(x1, np.array([6.0, 0.0]), pred)
    planner.restore(snap)
    b = planner.plan(x1, np.array([6.0, 0.0]), pred)
    np.testing.assert_allclose(a.controls, b.controls, atol=1e-9)
    with pytest.raises(InputError, match="memory must be a PlannerMemory"):
        planner.restore("state")  # type: ignore[arg-type]


def test_multistart_finds_the_zero_slack_plan_a_single_start_misses():
    """People walking at the robot: SQP from the goal rollout settles with positive slack;
    the pass-left start finds a plan whose chance constraints all hold (seeded case)."""
    from sqpnav.config import SQPSettings

    rng = np.random.default_rng(52)
    N, dt = 20, 0.1
    M = int(rng.integers(1, 4))
    pos = np.column_stack([rng.uniform(0.8, 2.5, M), rng.uniform(-0.4, 0.4, M)])
    vel = np.column_stack([rng.uniform(-0.8, 0.2, M), rng.normal(0, 0.3, M)])
    t = np.arange(N + 1) * dt
    means = pos[:, None] + t[None, :, None] * vel[:, None]
    covs = np.tile(np.eye(2) * 0.01, (M, N + 1, 1, 1)) * (1 + t)[None, :, None, None]
    pred = GaussianPrediction(means, covs, np.full(M, 0.3))
    single = Planner(
        PlannerConfig(horizon=N, solver="clarabel", sqp=SQPSettings(multistart=False))
    ).plan(np.zeros(3), [5.0, 0.0], pred)
    multi = Planner(PlannerConfig(horizon=N, solver="clarabel")).plan(np.zeros(3), [5.0, 0.0], pred)
    assert single.status is PlanStatus.CONSTRAINTS_VIOLATED and single.min_margin < -0.01
    assert multi.status is PlanStatus.SOLVED and multi.min_margin >= 0.0
    assert multi.start in ("stop", "left", "right")


def test_nonlinear_margins_equal_halfspace_through_the_point(rng):
    """The line-search margins equal the half-space linearized at the same point."""
    from sqpnav.risk import linearize_chance_constraints
    from sqpnav.sqp import ConstraintData

    N, M = 7, 4
    means = rng.normal(size=(M, N, 2))
    covs = random_covariances(rng, (M, N), scale=0.5)
    cons = ConstraintData(means, covs, rng.uniform(0.3, 0.6, M), rng.uniform(0, 3, (N, M)))
    pos = rng.normal(size=(3, N, 2))
    pos[0, 2] = means[1, 2]  # a degenerate entry: the point on the obstacle mean
    x0 = rng.normal(size=2)
    got = nonlinear_margins(pos, cons, x0)
    for b in range(3):
        hs = linearize_chance_constraints(
            pos[b], means, covs, cons.safety_radii, cons.z, np.broadcast_to(x0, (N, 2))
        )
        want = np.einsum("kja,ka->kj", hs.normals, pos[b]) - hs.offsets
        np.testing.assert_allclose(got[b], want, atol=1e-12)
        normals, offsets = cons.halfspaces(pos[b], x0)  # the planner's cached path
        np.testing.assert_allclose(normals, hs.normals, atol=1e-15)
        np.testing.assert_allclose(offsets, hs.offsets, atol=1e-12)
    # closed forms, independent of the shared direction code
    d = pos[1, 4] - means[2, 4]
    n = d / np.linalg.norm(d)
    hand = np.linalg.norm(d) - cons.safety_radii[2] - cons.z[4, 2] * np.sqrt(n @ covs[2, 4] @ n)
    assert got[1, 4, 2] == pytest.approx(hand, abs=1e-12)
    u = (x0 - means[1, 2]) / np.linalg.norm(x0 - means[1, 2])  # degenerate: toward x0
    normals, _ = cons.halfspaces(pos[0], x0)
    np.testing.assert_allclose(normals[2, 1], u, atol=1e-12)
    s = np.sqrt(u @ covs[1, 2] @ u)
    assert got[0, 2, 1] == pytest.approx(-cons.safety_radii[1] - cons.z[2, 1] * s, abs=1e-12)


def test_rti_without_line_search_takes_the_full_qp_step():
    """line_search=False: the plan is the QP's controls, rolled out (no backtracking)."""
    from sqpnav.config import SQPSettings
    from sqpnav.solvers import make_backend

    sqp = SQPSettings(multistart=False, line_search=False)
    cfg = PlannerConfig(max_iterations=1, solver="clarabel", sqp=sqp)
    res = Planner(cfg).plan(np.zeros(3), np.array([6.0, 0.0]), corridor_prediction())
    assert res.start == "rollout" and res.iterations == 1 and res.qp is not None
    z = make_backend("clarabel", "oneshot", "high").solve(res.qp).z
    _, u_qp, _ = res.qp.layout.split(z)
    np.testing.assert_allclose(res.controls, u_qp, atol=1e-5)


def test_pruning_unreachable_obstacles_changes_no_plan(rng):
    """Obstacles that cannot matter within the horizon are left out of the QP, exactly."""
    N, dt = 15, 0.1
    near = _crossing_prediction(rng, 3, N, dt)
    t = np.arange(N + 1) * dt
    far_means = np.array([[30.0, 5.0], [-20.0, 40.0]])[:, None, :] + t[None, :, None] * 0.5
    far_covs = np.tile(np.eye(2) * 0.05, (2, N + 1, 1, 1))
    pred = GaussianPrediction(
        np.concatenate([near.means, far_means]),
        np.concatenate([near.covariances, far_covs]),
        np.concatenate([near.radii, [0.3, 0.3]]),
    )
    x, goal = np.zeros(3), np.array([5.0, 0.0])
    pruned = Planner(PlannerConfig(horizon=N, dt=dt, solver="clarabel"))
    full = Planner(PlannerConfig(horizon=N, dt=dt, solver="clarabel", prune_unreachable=False))
    for _ in range(3):
        a, b = pruned.plan(x, goal, pred), full.plan(x, goal, pred)
        np.testing.assert_allclose(a.controls, b.controls, atol=1e-6)
        np.testing.assert_allclose(a.margins, b.margins, atol=1e-6)
        assert a.margins.shape == (N, 5) and a.slacks.shape == (N, 5)
        assert np.all(a.margins[:, 3:] > 0) and np.all(a.slacks[:, 3:] == 0)
        x = pruned.model.step(x, a.control, dt)
    assert pruned.capacity == 3 and full.capacity == 5


@pytest.mark.parametrize("seed", range(5))
def test_unreachable_obstacles_have_nonnegative_margins_on_every_feasible_path(seed):
    from sqpnav.models import Unicycle
    from sqpnav.sqp import ConstraintData

    rng = np.random.default_rng(seed)
    N, M, dt, vmax = 12, 40, 0.2, 1.2
    means = (
        rng.uniform(-8, 8, (M, 1, 2))
        + rng.normal(0, 0.5, (M, 1, 2)) * np.arange(N)[None, :, None] * dt
    )
    covs = random_covariances(rng, (M, N), scale=0.3)
    cons = ConstraintData(means, covs, rng.uniform(0.4, 0.8, M), np.full((N, M), 2.33))
    far = cons.unreachable(np.zeros(2), vmax * dt * np.arange(1, N + 1))
    assert 0 < far.sum() < M
    U = np.stack([rng.uniform(0, vmax, (500, N)), rng.uniform(-2, 2, (500, N))], axis=-1)
    X = Unicycle().rollout(np.array([0.0, 0.0, rng.uniform(-3, 3)]), U, dt)
    marg = nonlinear_margins(X[:, 1:, :2], cons, np.zeros(2))  # (500, N, M)
    assert np.all(marg[:, :, far] >= 0.0)


def _counting(planner: Planner) -> list[int]:
    """Count the planner's QP solves (wraps its backend's ``solve``)."""
    calls = [0]
    solve = planner.backend.solve

    def counted(qp, warm=None):  # type: ignore[no-untyped-def]
        calls[0] += 1
        return solve(qp, warm)

    planner.backend.solve = counted  # type: ignore[method-assign]
    return calls


def test_a_stalled_warm_start_at_rest_restarts_from_the_goal_rollout():
    """Kept plan 'stand still' facing away from the goal: linearized at v = 0 a turn
    has no first-order effect on the position, so the warm start stays put; the
    planner must notice and restart from the goal rollout, which turns."""
    from sqpnav.config import SQPSettings
    from sqpnav.planner import PlannerMemory

    cfg = PlannerConfig(max_iterations=1, sqp=SQPSettings(multistart=False))
    planner = Planner(cfg)
    planner.restore(PlannerMemory(np.zeros((cfg.horizon, 2)), np.zeros(2), None))
    x0 = np.array([0.0, 0.0, np.pi])  # facing away from the goal
    res = planner.plan(x0, [4.0, 0.0])
    assert res.start == "rollout"
    # it turns round and drives toward the goal (the stalled plan only turns on the spot)
    assert res.states[-1, 0] > 0.5
    stalled = Planner(
        PlannerConfig(max_iterations=1, sqp=SQPSettings(multistart=False, restart_speed=0.0))
    )
    stalled.restore(PlannerMemory(np.zeros((cfg.horizon, 2)), np.zeros(2), None))
    kept = stalled.plan(x0, [4.0, 0.0])
    assert kept.start == "warm" and np.abs(kept.states[:, :2]).max() < 1e-6


def test_a_moving_warm_start_costs_one_qp_per_rti_step():
    """In free space, a robot under way with a warm start solves exactly one QP per
    RTI step (no restart, no multistart)."""
    cfg = PlannerConfig(max_iterations=1)
    planner = Planner(cfg)
    calls = _counting(planner)
    x = np.zeros(3)
    from sqpnav.models import Unicycle

    for _ in range(10):
        res = planner.plan(x, [8.0, 0.5])
        x = Unicycle().step(x, res.control, cfg.dt)
    calls[0] = 0
    for _ in range(5):
        res = planner.plan(x, [8.0, 0.5])
        assert res.start == "warm"
        x = Unicycle().step(x, res.control, cfg.dt)
    assert calls[0] == 5


def test_plan_cost_equals_the_qp_objective_at_the_nominal_rollout(rng):
    """The QP linearized at (X̄, Ū) is exact there: with zero slack its objective is
    the planner cost of the rollout, batched or not."""
    from sqpnav.sqp import heading_reference, plan_cost

    cfg = PlannerConfig(horizon=12)
    planner = Planner(cfg)
    planner.plan(np.zeros(3), [5.0, 1.0])  # builds the QP builder
    b = planner._builder
    from sqpnav.models import Unicycle
    from sqpnav.qp import StepData

    costs = []
    U_all = np.column_stack([rng.uniform(0, 1.2, (3, 12)).T, rng.uniform(-1, 1, (3, 12)).T])
    U_all = U_all.reshape(12, 2, 3).transpose(2, 0, 1)
    for U in U_all:
        x0 = np.array([0.3, -0.2, rng.uniform(-3, 3)])
        goal, u_prev = rng.uniform(-5, 5, 2), rng.uniform(-0.5, 0.5, 2)
        ref = rng.uniform(-3, 3, (12, 2))
        X = Unicycle().rollout(x0, U, cfg.dt)
        data = StepData(
            x0,
            X,
            U,
            np.zeros((12, 0, 2)),
            np.zeros((12, 0)),
            ref,
            goal,
            u_prev,
            heading_reference(x0, goal, 2, ref),
        )
        qp = b.build(data)
        z = qp.layout.join(X[1:], U, np.zeros((12, qp.layout.capacity)))
        J = float(plan_cost(X, U, ref, goal, u_prev, cfg.weights))
        assert abs(qp.objective(z) - J) <= 1e-9 * (1 + abs(J))
        costs.append(J)
        # batched: a stack of the same rollout gives the same cost per entry
        Jb = plan_cost(np.stack([X, X]), np.stack([U, U]), ref, goal, u_prev, cfg.weights)
        np.testing.assert_allclose(Jb, [J, J], rtol=1e-12)
    assert len(set(np.round(costs, 6))) == 3


def _long_horizon_crowd(
    backoff: int, steps: int, lead: float = 0.0
) -> list[tuple[int, str, tuple[int, int]]]:
    """(QPs, winning start, backoff state) per RTI step, N = 60 among 10 crossing people."""
    from sqpnav.bench.plan import DT, GOAL, _prediction, crossing_crowd
    from sqpnav.config import SQPSettings
    from sqpnav.models import Unicycle

    # full RTI steps: this crowd then has several fruitless multistarts in a row
    sqp = SQPSettings(multistart_backoff=backoff, multistart_backoff_lead=lead, line_search=False)
    planner = Planner(PlannerConfig(horizon=60, max_iterations=1, max_obstacles=10, sqp=sqp))
    count = _counting(planner)
    people, x, out = crossing_crowd(10), np.zeros(3), []
    for _ in range(steps):
        count[0] = 0
        r = planner.plan(x, GOAL, _prediction(people, 60))
        out.append((count[0], r.start, planner.memory().multistart_backoff))
        x = Unicycle().step(x, r.control, DT)
        people[:, :2] += DT * people[:, 2:]
    return out


def test_fruitless_multistarts_back_off_by_doubling():
    """After a multistart the warm plan wins, the next ones wait 1, 2, 4, … steps."""
    steps = _long_horizon_crowd(8, 12)
    always = _long_horizon_crowd(0, 12)
    assert all(b == (0, 0) for _, _, b in always)
    assert sum(n for n, _, _ in steps) < sum(n for n, _, _ in always)
    prev = (0, 0)
    ran_fruitless = 0
    for n, start, state in steps:
        ran = n >= 4  # warm start + stop / left / right
        if prev[1] > 0:  # inside a backoff window: skipped, one step fewer to wait
            assert not ran and n == 1
            assert state in ((prev[0], prev[1] - 1), (0, 0))
        elif ran and start == "warm":  # fruitless: the window doubles (1, 2, 4, 8)
            ran_fruitless += 1
            assert state == (min(max(1, 2 * prev[0]), 8),) * 2
        elif ran:  # an alternative won: no backoff
            assert state == (0, 0)
        prev = state
    assert ran_fruitless >= 2
    # where the multistart ran in both, it ran at the same first steps
    assert [n for n, _, _ in steps[:3]] == [n for n, _, _ in always[:3]]


def test_imminent_violations_never_back_off():
    """With the lead time covering the whole horizon every violation is imminent."""
    imminent = _long_horizon_crowd(8, 8, lead=10.0)
    always = _long_horizon_crowd(0, 8)
    assert [n for n, _, _ in imminent] == [n for n, _, _ in always]
    assert max(n for n, _, _ in always) >= 4  # the multistart did run


def test_memory_carries_the_multistart_backoff():
    from sqpnav.planner import PlannerMemory

    cfg = PlannerConfig(horizon=10)
    planner = Planner(cfg)
    planner.restore(PlannerMemory(None, np.zeros(2), None, (4, 3)))
    assert planner.memory().multistart_backoff == (4, 3)
    with pytest.raises(
        InputError, match=r"multistart_backoff must be two integers >= 0, got \(1,\)"
    ):
        planner.restore(PlannerMemory(None, np.zeros(2), None, (1,)))  # type: ignore[arg-type]
    planner.reset()
    assert planner.memory().multistart_backoff == (0, 0)


@pytest.mark.parametrize("bad", [-1, 1.5, True, "8"])
def test_multistart_backoff_is_validated(bad):
    from sqpnav.config import SQPSettings
    from sqpnav.errors import ConfigError

    with pytest.raises(ConfigError, match=r"sqp\.multistart_backoff must be an integer >= 0"):
        SQPSettings(multistart_backoff=bad)


@pytest.mark.parametrize("bad", [-0.5, float("nan"), "2"])
def test_multistart_backoff_lead_is_validated(bad):
    from sqpnav.config import SQPSettings
    from sqpnav.errors import ConfigError

    with pytest.raises(ConfigError, match=r"sqp\.multistart_backoff_lead"):
        SQPSettings(multistart_backoff_lead=bad)


def test_rti_backtracking_keeps_long_horizon_plans_off_people():
    """At N = 100 full RTI steps drive into a crossing person; the default backtracks."""
    from sqpnav.bench.plan import DT, GOAL, PERSON_RADIUS, _prediction, crossing_crowd
    from sqpnav.config import SQPSettings
    from sqpnav.models import Unicycle

    def run(line_search: bool | None) -> tuple[int, float]:
        cfg = PlannerConfig(
            horizon=100, max_iterations=1, max_obstacles=5, sqp=SQPSettings(line_search=line_search)
        )
        planner, people, x = Planner(cfg), crossing_crowd(5), np.zeros(3)
        first_stage_violated, clearance = 0, np.inf
        for _ in range(14):
            r = planner.plan(x, GOAL, _prediction(people, 100))
            first_stage_violated += int(r.margins[0].min() < -cfg.sqp.margin_tolerance)
            x = Unicycle().step(x, r.control, DT)
            people[:, :2] += DT * people[:, 2:]
            gap = np.hypot(*(people[:, :2] - x[:2]).T) - PERSON_RADIUS - cfg.robot_radius
            clearance = min(clearance, float(gap.min()))
        return first_stage_violated, clearance

    full_violated, full_clearance = run(False)
    assert full_violated > 0 and full_clearance < 0.0  # the failure this guards against
    violated, clearance = run(None)
    assert violated == 0 and clearance > 0.3
