"""The planner's fast paths equal their reference computations.

- The line search evaluates the merit at the initial nominal in one batch with
  the first trial step: the accepted step and its merit must be those of the
  plain sequence (merit at the nominal, then each step length in turn, the
  first that passes the Armijo test), each merit evaluated on its own.
- The builder's QPs skip the checks of construction (``QuadraticProgram.assembled``)
  and are checked once, by the backend: they must be exactly what the checked
  constructor gives, and a non-finite value must still be stopped before any
  solver sees it.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sqpnav import GaussianPrediction, Planner, PlannerConfig
from sqpnav.config import SQPSettings
from sqpnav.errors import InputError
from sqpnav.planner.obstacles import RiskTable, select_obstacles
from sqpnav.planner.request import validate_request
from sqpnav.planner.solve import GuardedBackend
from sqpnav.qp.builder import StepData
from sqpnav.risk.constraints import ConstraintData
from sqpnav.solvers import make_backend
from sqpnav.sqp import heading_reference, merit, run_sqp

N = 12


def _problem(seed: int, M: int = 4) -> tuple[Planner, np.ndarray, ConstraintData, np.ndarray]:
    """A planner, its state, the constrained obstacles of a seeded crowd and a nominal."""
    rng = np.random.default_rng(seed)
    people = np.column_stack(
        [
            rng.uniform(1.0, 3.0, M),
            rng.uniform(-1.5, 1.5, M),
            rng.normal(0, 0.2, M),
            rng.uniform(-0.8, 0.8, M),
        ]
    )
    pred = GaussianPrediction.constant_velocity(
        people, [np.eye(4) * 0.02] * M, [0.3] * M, N, 0.1, q_pos=0.05, q_vel=0.1
    )
    planner = Planner(PlannerConfig(horizon=N, max_obstacles=M, time_budget_ms=None))
    x0 = np.array([0.0, 0.0, rng.uniform(-0.3, 0.3)])
    req = validate_request(
        planner.config, np.zeros(2), x0, [4.0, 0.0], pred, None, None, None, None, planner.model
    )
    cons = select_obstacles(req, planner.config, RiskTable(planner.config)).constrained
    nominal = np.column_stack([rng.uniform(0.2, 1.0, N), rng.uniform(-0.5, 0.5, N)])
    return planner, x0, cons, nominal


@pytest.mark.parametrize(("armijo", "turn"), [(1e-4, 1.0), (0.5, 6.0)])
def test_line_search_accepts_the_step_of_the_sequential_reference(armijo, turn):
    """Full steps and backtracked ones (sharp initial turns, a demanding Armijo test)."""
    settings = SQPSettings(armijo=armijo)
    accepted = []
    for seed in range(10):
        planner, x0, cons, U0 = _problem(seed)
        U0[:, 1] *= turn
        cfg = planner.config
        builder = planner._builder
        assert builder is not None
        goal, ref, u_prev = np.array([4.0, 0.0]), np.tile([4.0, 0.0], (N, 1)), np.zeros(2)
        args = (cons, ref, goal, u_prev, planner.model, cfg.dt, cfg.weights, builder.objective)
        guard = GuardedBackend(make_backend("clarabel"), 1e-4)
        out = run_sqp(
            x0, U0, cons, ref, goal, u_prev, planner.model, cfg.dt, builder, guard, settings, 1
        )
        assert out.qp_ok and out.qp is not None and out.qp_result is not None
        z = out.qp_result.z
        _, U_qp, _ = builder.layout.split(z)
        # the reference: every merit on its own, the step lengths in order
        phi0 = float(merit(x0, U0, *args)[0])
        pred = phi0 - out.qp.objective(z)
        expected_U, expected_phi, step = U0, phi0, 0.0
        for alpha in settings.backtracking:
            U = U0 + alpha * (U_qp - U0)
            phi = float(merit(x0, U, *args)[0])
            if phi <= phi0 - settings.armijo * max(pred, 0.0) * alpha:
                expected_U, expected_phi, step = U, phi, alpha
                break
        accepted.append(step)
        np.testing.assert_allclose(out.controls, expected_U, rtol=0, atol=1e-12)
        assert out.merit == pytest.approx(expected_phi, rel=1e-12, abs=1e-12)
        phi, J, marg, X = merit(x0, out.controls, *args)
        assert out.cost == pytest.approx(float(J), rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(out.margins, marg, rtol=0, atol=1e-12)
        np.testing.assert_allclose(out.states, X, rtol=0, atol=1e-12)
    assert 1.0 in accepted
    if armijo > 0.1:  # the case is there to backtrack
        assert any(0.0 < a < 1.0 for a in accepted), accepted


def _step_data(planner: Planner, x0, cons, U) -> StepData:
    X = planner.model.rollout(x0, U, planner.config.dt)
    normals, offsets = cons.halfspaces(X[1:, :2], x0[:2])
    goal = np.array([4.0, 0.0])
    return StepData(
        x0,
        X,
        U,
        normals,
        offsets,
        np.tile(goal, (N, 1)),
        goal,
        np.zeros(2),
        heading_reference(x0, goal),
        cons,
    )


@pytest.mark.parametrize("seed", range(3))
def test_builder_qp_equals_the_checked_construction(seed):
    planner, x0, cons, U = _problem(seed)
    assert planner._builder is not None
    qp = planner._builder.build(_step_data(planner, x0, cons, U))
    qp.validate()  # well-formed as assembled
    checked = dataclasses.replace(qp)  # through the validating constructor
    for f in dataclasses.fields(qp):
        assert getattr(checked, f.name) is getattr(qp, f.name), f.name
    assert isinstance(qp.constant, float)


@pytest.mark.parametrize("solver", ["piqp", "osqp", "clarabel", "proxqp"])
def test_non_finite_builder_qp_is_stopped_before_the_solver(solver):
    planner, x0, cons, U = _problem(0)
    assert planner._builder is not None
    bad = U.copy()
    bad[3, 0] = np.nan  # a NaN nominal makes NaN dynamics rows
    qp = planner._builder.build(_step_data(planner, x0, cons, bad))
    with pytest.raises(InputError, match="must be finite|finite entries"):
        make_backend(solver).solve(qp)


@pytest.mark.parametrize("seed", range(3))
def test_static_margins_kept_from_a_batch_equal_fresh_ones(seed):
    """The static term keeps the last (batch of) margins; each plan's are still its own."""
    from sqpnav.maps import ObstacleCells, OccupancyGrid
    from sqpnav.terms import StaticObstacles, TermContext

    rng = np.random.default_rng(seed)
    occ = np.zeros((60, 60), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    i, j = rng.integers(10, 40, 2)
    occ[i : i + 8, j : j + 5] = True
    cells = ObstacleCells(OccupancyGrid.from_mask(occ, 0.1, (-3.0, -3.0, 0.0)))
    term = StaticObstacles(cells, 0.3)
    ctx = TermContext(np.zeros(3), np.zeros((N, 2)), np.zeros(2), np.zeros(2), 0.0)
    batch = np.zeros((3, N + 1, 3))
    batch[..., :2] = rng.uniform(-2.5, 2.5, (3, N + 1, 2))
    fresh = [np.asarray(cells.clearance(b[1:, :2]) - term.clearance)[:, None] for b in batch]
    np.testing.assert_array_equal(term.margins(batch, ctx), np.stack(fresh))
    for b, want in zip(batch[[2, 0, 1]], [fresh[2], fresh[0], fresh[1]], strict=True):
        np.testing.assert_array_equal(term.margins(b, ctx), want)
    other = batch[0].copy()
    other[5, :2] += 0.37  # not in the batch: computed anew
    want = np.asarray(cells.clearance(other[1:, :2]) - term.clearance)[:, None]
    np.testing.assert_array_equal(term.margins(other, ctx), want)
    assert not np.array_equal(want, fresh[0])


def test_iteration_budget_caps_in_closed_form():
    from sqpnav.solvers.iteration_cap import IterationCap
    from sqpnav.solvers.status import SolveStatus

    b = IterationCap(200, decay=0.5, safety=2.0)
    assert b.iterations("update") == 200  # no limit
    b.set_limit(0.010)
    assert b.iterations("update") == 200  # nothing measured yet
    b.record("update", 0.004, 8)  # 0.5 ms per iteration
    assert b.iterations("update") == 10  # 10 ms / (2 · 0.5 ms)
    assert b.iterations("update", spent=0.004) == 6
    assert b.iterations("setup") == 200  # measured apart
    b.record("update", 0.001, 8)  # faster: the estimate decays by half, not to 0.125 ms
    assert b.per_iteration["update"] == pytest.approx(0.25e-3)
    b.record("update", 0.030, 10)  # slower: taken at once
    assert b.per_iteration["update"] == pytest.approx(3e-3)
    assert b.iterations("update") == 1
    assert b.iterations("update", spent=0.006) == 0  # not one fits: skip
    assert b.status(SolveStatus.MAX_ITERATIONS, 1) is SolveStatus.TIME_LIMIT
    assert b.status(SolveStatus.MAX_ITERATIONS, 200) is SolveStatus.MAX_ITERATIONS
    assert b.status(SolveStatus.SOLVED, 1) is SolveStatus.SOLVED
    b.set_limit(None)
    assert b.iterations("update") == 200
    b.reset()
    assert b.per_iteration == {"setup": 0.0, "update": 0.0}


@pytest.mark.parametrize("solver", ["proxqp"])
def test_time_limit_of_sessions_without_one(solver):
    """ProxQP takes the planner's time limit as an iteration cap; None changes nothing."""
    planner, x0, cons, U = _problem(1)
    assert planner._builder is not None
    qp = planner._builder.build(_step_data(planner, x0, cons, U))
    ref = make_backend(solver).solve(qp)
    session = make_backend(solver)
    first = session.solve(qp)  # measures the time per iteration
    session.set_time_limit(None)
    again = session.solve(qp)
    assert first.status.ok and again.status.ok and ref.status.ok
    np.testing.assert_array_equal(first.z, ref.z)
    session.set_time_limit(1e-9)  # not one iteration fits: not run, no solution
    cut = session.solve(qp)
    assert cut.status.value == "time_limit" and cut.z is None and cut.iterations == 0
    session.set_time_limit(None)
    assert session.solve(qp).status.ok  # the workspace still solves


def test_structure_skips_only_the_shared_read_only_sides():
    """QPStructure.matches compares every side except the very read-only array it has seen."""
    from sqpnav.solvers.structure import QPStructure

    planner, x0, cons, U = _problem(2)
    assert planner._builder is not None
    qp = planner._builder.build(_step_data(planner, x0, cons, U))
    structure = QPStructure(qp)
    again = planner._builder.build(_step_data(planner, x0, cons, U + 0.01))
    assert again.lb is qp.lb and not qp.lb.flags.writeable  # the builder shares its bounds
    assert structure.matches(again)
    for name in ("lb", "ub", "c_lower", "c_upper"):
        side = getattr(qp, name).copy()  # a writeable copy with one side made infinite/finite
        i = int(np.flatnonzero(np.isfinite(side))[0]) if name in ("lb", "ub") else 0
        side[i] = np.inf if name in ("ub", "c_upper") else -np.inf
        if np.array_equal(np.isfinite(side), np.isfinite(getattr(qp, name))):
            side[i] = 0.0
        changed = dataclasses.replace(qp, **{name: side})
        assert not structure.matches(changed), name
        assert structure.matches(dataclasses.replace(qp, **{name: getattr(qp, name).copy()}))


def test_the_fast_request_checks_accept_and_reject_exactly_what_the_full_ones_do(monkeypatch):
    """State and goal: the fast test of float vectors against ``as_array``'s checks.

    Every input either gives the same arrays as the full checks (fresh, writeable copies;
    the input untouched) or the same error message, for numpy vectors, tuples and lists,
    with NaN, ±inf, entries beyond the bounds, integers, other dtypes and shapes, and for
    the unicycle (heading at index 2), the holonomic model (no heading) and a 5-state model.
    """
    import sqpnav.planner.request as request
    from sqpnav.models import AccelerationUnicycle, Holonomic, Unicycle

    cfg = PlannerConfig(horizon=N, time_budget_ms=None)
    pred = GaussianPrediction.empty(N)
    full = request._checked_vector

    def outcome(state, goal, model, fast: bool):  # type: ignore[no-untyped-def]
        monkeypatch.setattr(request, "_checked_vector", full if fast else lambda v, lim: None)
        try:
            req = validate_request(
                cfg, np.zeros(2), state, goal, pred, None, None, None, None, model
            )
        except InputError as exc:
            return ("error", str(exc))
        return ("ok", req.state, req.goal)

    rng = np.random.default_rng(7)
    specials = [np.nan, np.inf, -np.inf, 2e9, -2e9, 1e9, 5e8, 3.0]
    models = [Unicycle(), Holonomic(), AccelerationUnicycle()]
    checked = rejected = 0
    for case in range(600):
        model = models[case % 3]
        nx = model.nx
        state = rng.normal(0, 3, nx)
        goal = rng.normal(0, 3, 2)
        for v in (state, goal):
            if rng.random() < 0.5:
                v[int(rng.integers(v.size))] = specials[int(rng.integers(len(specials)))]
        kind = case % 6
        s_in: object = state
        g_in: object = goal
        if kind == 1:
            s_in, g_in = tuple(state.tolist()), list(goal.tolist())
        elif kind == 2:
            s_in = state.astype(np.float32)
        elif kind == 3:
            s_in, g_in = [int(v) if np.isfinite(v) else v for v in state.tolist()], (1, 2)
        elif kind == 4:
            s_in = np.append(state, 0.0)  # a wrong shape
        elif kind == 5:
            s_in = state.copy()
            s_in.setflags(write=False)
        before = [np.array(v, copy=True) for v in (s_in, g_in)]
        fast, ref = outcome(s_in, g_in, model, True), outcome(s_in, g_in, model, False)
        assert fast[0] == ref[0]
        if fast[0] == "error":
            assert fast[1] == ref[1]
            rejected += 1
        else:
            for a, b, given in zip(fast[1:], ref[1:], (s_in, g_in), strict=True):
                np.testing.assert_array_equal(a, b)
                assert a.dtype == np.float64 and a.flags.writeable and a is not given
            checked += 1
        for v, b in zip((s_in, g_in), before, strict=True):  # never mutated
            np.testing.assert_array_equal(np.array(v), b)
    assert checked > 100 and rejected > 100
