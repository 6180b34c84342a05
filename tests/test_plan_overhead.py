"""The lighter Python of ``Planner.plan`` and the PIQP session computes what it replaced.

Each shortcut of the plan's own Python (issue 13's overhead criterion) is held here to
the computation it replaced, on random cases, and closed loops plan bit for bit the same:

- the heading target of the planner's own reference (the goal at every stage) is the
  goal's direction, without the search for the first far stage;
- the planner's own reference rows are ``np.broadcast_to(goal, (N, 2))``;
- the reach per stage of the pruning test is computed once per planner;
- the unreachable-obstacle test reads the stage-major arrays (compiled), the same
  verdicts as the numpy test on the obstacle-major ones;
- PIQP's status and multipliers are converted as before (one cached lookup per
  status, the multipliers' differences of PIQP's own arrays).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from sqpnav import GaussianPrediction, Planner, PlannerConfig, kernels
from sqpnav.bench import plan as bench
from sqpnav.models import Unicycle
from sqpnav.planner.obstacles import RiskTable
from sqpnav.planner.request import _goal_rows
from sqpnav.risk.constraints import ConstraintData
from sqpnav.solvers import piqp_ as session
from sqpnav.sqp import HEADING_HOLD_DISTANCE, HEADING_LOOKAHEAD, heading_reference

N = 25


@pytest.mark.parametrize("seed", range(6))
def test_the_goal_as_reference_aims_where_the_full_search_aims(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        x0 = np.array([*rng.uniform(-5, 5, 2), rng.uniform(-7, 7)])
        # goals near (within the hold distance, the look-ahead) and far from the robot
        scale = rng.choice([0.5 * HEADING_HOLD_DISTANCE, HEADING_LOOKAHEAD, 10.0])
        goal = x0[:2] + rng.normal(0.0, scale, 2)
        rows = np.broadcast_to(goal, (N, 2))
        tiled = np.tile(goal, (N, 1))  # a user's reference of the same rows: the full search
        want = heading_reference(x0, goal, 2, tiled)
        assert heading_reference(x0, goal, 2, None) == want
        assert heading_reference(x0, goal, 2, rows) == want


def test_goal_rows_are_the_broadcast_goal():
    goal = np.array([7.25, -1.5])
    rows = _goal_rows(goal, N)
    ref = np.broadcast_to(goal, (N, 2))
    np.testing.assert_array_equal(rows, ref)
    assert rows.shape == ref.shape and rows.strides == ref.strides
    assert not rows.flags.writeable
    goal[0] = 3.0  # a view of the goal, as broadcast_to's
    assert rows[N - 1, 0] == 3.0
    # another dtype or layout: broadcast_to itself
    odd = np.arange(4.0)[::2]
    np.testing.assert_array_equal(_goal_rows(odd, 3), np.broadcast_to(odd, (3, 2)))


def test_reach_per_stage_is_the_top_speed_times_the_elapsed_time():
    cfg = PlannerConfig(horizon=12, dt=0.2, v_bounds=(-0.3, 0.9))
    reach = RiskTable(cfg).reach
    np.testing.assert_array_equal(reach, 0.9 * 0.2 * np.arange(1, 13))
    assert not reach.flags.writeable


def _random_obstacles(rng, M):
    means = rng.uniform(-6.0, 6.0, (M, N, 2))
    a = rng.normal(size=(M, N, 2, 2)) * rng.uniform(0.05, 0.6)
    cov = a @ np.swapaxes(a, -1, -2) + 1e-3 * np.eye(2)
    return ConstraintData(
        means=means,
        covariances=cov,
        safety_radii=rng.uniform(0.3, 0.8, M),
        z=rng.uniform(0.5, 3.0, (N, M)),
    )


@pytest.mark.skipif(not kernels.ENABLED, reason="numba is not installed")
def test_unreachable_on_stage_major_arrays_equals_the_numpy_test():
    rng = np.random.default_rng(3)
    verdicts = set()
    for _ in range(60):
        M = int(rng.integers(1, 9))
        cons = _random_obstacles(rng, M)
        p0 = rng.uniform(-2.0, 2.0, 2)
        reach = rng.uniform(0.0, 0.12) * np.arange(1, N + 1)
        fast = cons.unreachable(p0, reach)
        kernels.ENABLED = False
        try:
            ref = ConstraintData(cons.means, cons.covariances, cons.safety_radii, cons.z)
            slow = ref.unreachable(p0, reach)
        finally:
            kernels.ENABLED = True
        np.testing.assert_array_equal(fast, slow)
        verdicts.update(bool(v) for v in fast)
    assert verdicts == {True, False}  # both outcomes were tested


def _solved_session(rng):
    """A PIQP session after one solve of a random feasible QP with every kind of row."""
    from sqpnav.qp.layout import QPLayout
    from sqpnav.qp.problem import QuadraticProgram

    layout = QPLayout(3, 1)
    n = layout.n_variables
    G = rng.normal(size=(n, n))
    P = sp.csc_matrix(G @ G.T + np.eye(n))
    A = sp.csc_matrix(rng.normal(size=(2, n)))
    C = sp.csc_matrix(rng.normal(size=(4, n)))
    z0 = rng.normal(size=n)
    qp = QuadraticProgram(
        P=P,
        q=rng.normal(size=n),
        A=A,
        b=A @ z0,
        C=C,
        c_lower=C @ z0 - rng.uniform(0.0, 1.0, 4),
        c_upper=C @ z0 + rng.uniform(0.0, 1.0, 4),
        lb=z0 - rng.uniform(0.1, 2.0, n),
        ub=z0 + rng.uniform(0.1, 2.0, n),
        layout=layout,
    )
    s = session.PiqpSession()
    return s, s.solve(qp)


@pytest.mark.parametrize("seed", range(5))
def test_piqp_multipliers_are_the_differences_of_its_own(seed):
    s, res = _solved_session(np.random.default_rng(seed))
    raw = s._solver.result
    assert res.status.ok
    np.testing.assert_array_equal(res.z, np.array(raw.x, dtype=np.float64))
    np.testing.assert_array_equal(res.y_eq, np.array(raw.y, dtype=np.float64))
    want_ineq = np.array(raw.z_u, dtype=np.float64) - np.array(raw.z_l, dtype=np.float64)
    want_box = np.array(raw.z_bu, dtype=np.float64) - np.array(raw.z_bl, dtype=np.float64)
    np.testing.assert_array_equal(res.y_ineq, want_ineq)
    np.testing.assert_array_equal(res.y_box, want_box)
    for y in (res.y_eq, res.y_ineq, res.y_box):  # the result's own arrays, not PIQP's views
        assert y.flags.writeable and y.flags.owndata
    # other inputs (lists, float32) are converted first
    got = session._difference([3.0, 1.0], np.array([1.0, 0.5], dtype=np.float32))
    np.testing.assert_array_equal(got, np.array([2.0, 0.5]))
    assert got.dtype == np.float64


def test_every_piqp_status_maps_as_its_name():
    import piqp

    for status in piqp.Status.__members__.values():
        name = str(status).split(".")[-1]
        assert session._status(status) == (name, session.piqp_status(name))
        assert session._status(status) == (name, session.piqp_status(name))  # cached
    assert session._status("piqp.Status.PIQP_SOLVED")[1].ok


def _closed_loop(reference: str, steps: int = 40) -> np.ndarray:
    cfg = PlannerConfig().replace(
        horizon=N, dt=0.1, max_iterations=1, max_obstacles=10, time_budget_ms=None
    )
    planner = Planner(cfg)
    people = bench.crossing_crowd(10, seed=1)
    x, model, goal = np.zeros(3), Unicycle(), np.array([7.0, 0.0])
    out = []
    for _ in range(steps):
        pred: GaussianPrediction = bench._prediction(people, N)
        ref = None if reference == "own" else np.tile(goal, (N, 1))
        res = planner.plan(x, goal, pred, reference=ref)
        out.append(res.controls.copy())
        x = model.step(x, res.control, cfg.dt)
        people[:, :2] += cfg.dt * people[:, 2:]
    return np.array(out)


def test_closed_loop_with_the_own_reference_plans_as_with_the_goal_given_as_reference():
    # the goal given as a (N, 2) reference takes every full path (the far-stage search,
    # the reference copy); the planner's own takes the shortcuts: the same plans, bit for bit
    np.testing.assert_array_equal(_closed_loop("own"), _closed_loop("given"))
