"""The rule for a time-limited QP iterate (sqpnav.solvers.inexact) and OSQP's bounded solve."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sqpnav import GaussianPrediction, Planner, PlannerConfig
from sqpnav.bench.plan import TRACK_COVARIANCE, crossing_crowd
from sqpnav.planner.deadline import Deadline
from sqpnav.planner.solve import GuardedBackend
from sqpnav.qp.problem import QuadraticProgram
from sqpnav.solvers.inexact import completed_iterate, inexact_solution
from sqpnav.solvers.registry import make_backend
from sqpnav.solvers.status import QPResult, SolveStatus
from sqpnav.solvers.verification import check_solution, group_residuals

N, M = 25, 10
TOL = 1e-4


def _crowd_qp(seed: int = 0) -> QuadraticProgram:
    """The first QP of the issue-13 deadline case (10 crossing people, q_vel = 0.2)."""
    people = crossing_crowd(M, seed)
    pred = GaussianPrediction.constant_velocity(
        people, np.broadcast_to(TRACK_COVARIANCE, (M, 4, 4)), np.full(M, 0.3), N, 0.1,
        q_pos=0.05, q_vel=0.2,
    )  # fmt: skip
    planner = Planner(PlannerConfig(time_budget_ms=None, max_obstacles=M, max_iterations=1))
    r = planner.plan(np.zeros(3), (12.0, 0.0), pred)
    assert r.qp is not None
    return r.qp


def _admm_iterate(qp: QuadraticProgram, iterations: int) -> QPResult:
    """OSQP's iterate after ``iterations`` ADMM iterations, reported as a time-limited solve."""
    pytest.importorskip("osqp")
    from sqpnav.solvers import OsqpSession

    opts = {"max_iter": iterations, "polish": False, "check_termination": 0}  # no early stop
    res = OsqpSession("default", opts).solve(qp)
    assert res.status is SolveStatus.MAX_ITERATIONS and res.z is not None
    return replace(res, status=SolveStatus.TIME_LIMIT, raw_status="run time limit reached")


@pytest.mark.parametrize("seed", [0, 3])
def test_completion_projects_onto_the_bounds_and_meets_every_chance_row_exactly(seed):
    qp = _crowd_qp(seed)
    rng = np.random.default_rng(seed)
    z = rng.normal(0.0, 2.0, qp.n)  # far outside the bounds and the chance rows
    before = z.copy()
    out = completed_iterate(qp, z)
    np.testing.assert_array_equal(z, before)  # the input is not modified
    assert np.all(out >= qp.lb) and np.all(out <= qp.ub)
    n_ch = qp.layout.n_chance
    rows = qp.C @ out
    assert np.all(rows[:n_ch] >= qp.c_lower[:n_ch] - 1e-12)
    # only the slacks moved beyond the projection, and only upward, by the row's shortfall
    clipped = np.clip(z, qp.lb, qp.ub)
    moved = np.flatnonzero(out != clipped)
    sl = qp.layout.slack_slice
    assert np.all((moved >= sl.start) & (moved < sl.stop))
    short = qp.c_lower[:n_ch] - qp.C[:n_ch] @ clipped
    np.testing.assert_allclose(out[sl] - clipped[sl], np.maximum(short, 0.0), atol=1e-12)
    # a point that already meets its rows and bounds is left as it is
    ref = make_backend("piqp", "auto", "default", {}).solve(qp)
    assert ref.z is not None
    np.testing.assert_allclose(completed_iterate(qp, ref.z), np.clip(ref.z, qp.lb, qp.ub))


def test_a_primal_feasible_iterate_is_accepted_as_inexact_and_a_far_one_is_not():
    qp = _crowd_qp()
    late = _admm_iterate(qp, 1000)
    out = inexact_solution(late, qp, TOL)
    assert out is not None
    assert out.status is SolveStatus.SOLVED_INACCURATE and out.usable and out.extras["inexact"]
    assert check_solution(qp, out.z, TOL) == ""
    assert out.y_ineq is late.y_ineq and out.y_eq is late.y_eq  # kept: a warm start
    # the iterate after one ADMM iteration is far from the dynamics: it stays a failure
    early = _admm_iterate(qp, 1)
    assert early.z is not None
    worst = max(
        r / (1 + s) for r, s in group_residuals(qp, completed_iterate(qp, early.z)).values()
    )
    assert worst > TOL
    assert inexact_solution(early, qp, TOL) is None
    # only a time-limited result is considered
    assert inexact_solution(replace(late, status=SolveStatus.MAX_ITERATIONS), qp, TOL) is None
    assert inexact_solution(replace(late, z=None), qp, TOL) is None


class _TimeLimited:
    """A backend whose every solve stops at its time limit with a given iterate."""

    name = "time_limited"
    persistent = True

    def __init__(self, result: QPResult) -> None:
        self.result = result
        self.limits: list[float | None] = []

    def set_time_limit(self, seconds: float | None) -> None:
        self.limits.append(seconds)

    def solve(self, qp, warm=None):
        return self.result

    def reset(self) -> None:
        pass


def test_the_guard_takes_a_feasible_time_limited_iterate_only_under_a_deadline():
    qp = _crowd_qp()
    late = _admm_iterate(qp, 1000)
    clock_t = [0.0]
    deadline = Deadline(0.02, lambda: clock_t[0])
    out = GuardedBackend(_TimeLimited(late), TOL, deadline).solve(qp)
    assert out.status is SolveStatus.SOLVED_INACCURATE and out.usable
    assert deadline.hit and "qp_time_limit" in deadline.skipped
    # without a deadline a time limit is nobody's: the result stays a failure
    plain = GuardedBackend(_TimeLimited(late), TOL).solve(qp)
    assert plain.status is SolveStatus.TIME_LIMIT and not plain.usable
    # an iterate that fails the test stays a failure under a deadline too
    early = _admm_iterate(qp, 1)
    d2 = Deadline(0.02, lambda: clock_t[0])
    bad = GuardedBackend(_TimeLimited(early), TOL, d2).solve(qp)
    assert bad.status is SolveStatus.TIME_LIMIT and not bad.usable
    assert "qp_time_limit" not in d2.skipped


def test_osqp_time_limited_solve_returns_its_iterate_with_multipliers():
    pytest.importorskip("osqp")
    qp = _crowd_qp()
    backend = make_backend("osqp", "auto", "default", {})
    backend.set_time_limit(1e-7)  # stops after its first iteration
    out = backend.solve(qp)
    assert out.status is SolveStatus.TIME_LIMIT and not out.usable
    assert out.z is not None and out.y_eq is not None and out.y_ineq is not None
    assert out.y_eq.shape == (qp.A.shape[0],) and out.y_ineq.shape == (qp.C.shape[0],)
    backend.set_time_limit(None)
    again = backend.solve(qp)
    assert again.usable


def test_osqp_time_left_counts_the_whole_call():
    pytest.importorskip("osqp")
    from sqpnav.solvers import OsqpSession

    s = OsqpSession("default")
    assert s._time_left(5.0) == math.inf  # no limit configured or set
    s.set_time_limit(0.02)
    assert s._time_left(0.005) == pytest.approx(0.015)
    assert s._time_left(0.03) < 0.0  # spent: a refinement would not run
    s.set_time_limit(None)
    assert s._time_left(0.005) == math.inf
    capped = OsqpSession("default", {"time_limit": 0.01})
    capped.set_time_limit(1.0)  # the configured limit is the cap
    assert capped._time_left(0.0) == pytest.approx(0.01)
