"""A measured previous control slightly outside the limits is planned from (defect 5).

Before the fix ``previous_control = [1.41, 0]`` with v_max = 1.2 m/s and
a_max·dt = 0.2 m/s, or v = −0.3 m/s with v_min = 0, left no first control meeting
both the bounds and the rate limit: every QP was infeasible and the plan was
``fallback_brake`` / ``primal_infeasible``. The planner now plans from the control
clipped to ``[lower − rate, upper + rate]`` (the previous controls from which one
rate-limited step reaches the bounds), so the first control is the largest change
the rate limit allows.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SOLVERS

from sqpnav import Planner, PlannerConfig, PlanStatus

CFG = PlannerConfig(v_bounds=(0.0, 1.2), w_bounds=(-1.8, 1.8), a_max=2.0, alpha_max=6.0)
RATE = np.array([2.0 * 0.1, 6.0 * 0.1])  # a_max·dt, alpha_max·dt
LO, HI = np.array([0.0, -1.8]), np.array([1.2, 1.8])

OUTSIDE = [
    ([1.41, 0.0], [1.2, None]),  # the case: the largest deceleration, to v_max
    ([-0.3, 0.0], [0.0, None]),  # backwards with v_min = 0: to v = 0
    ([5.0, 0.0], [1.2, None]),  # far beyond: still the bound
    ([0.5, 2.5], [None, 1.8]),  # turning beyond w_max
    ([0.5, -3.0], [None, -1.8]),
    ([-1.0, 4.0], [0.0, 1.8]),
]


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize(("u_prev", "first"), OUTSIDE)
def test_plans_from_a_measured_control_outside_the_limits(solver, u_prev, first):
    res = Planner(CFG.replace(solver=solver)).plan([0, 0, 0], [6, 0], previous_control=u_prev)
    assert res.status is PlanStatus.SOLVED, (res.status, res.qp_status)
    anchor = np.clip(np.array(u_prev), LO - RATE, HI + RATE)  # written from the rule
    np.testing.assert_allclose(res.extras["previous_control_clipped"], anchor)
    tol = 1e-5
    u = res.controls
    assert np.all(u >= LO - tol) and np.all(u <= HI + tol)
    steps = np.diff(np.vstack([anchor, u]), axis=0)
    assert np.all(np.abs(steps) <= RATE + tol)  # the rate limit holds from the anchor on
    for i, want in enumerate(first):
        if want is not None:  # one step from beyond the reachable set: exactly the bound
            assert res.control[i] == pytest.approx(want, abs=tol)


def test_a_control_within_reach_is_left_as_it_is():
    """Inside [lower − rate, upper + rate] nothing changes: the same plan as before the rule."""
    for u_prev in ([1.3, 0.0], [-0.1, 0.0], [0.6, 1.9], [1.0, 0.2]):
        a = Planner(CFG).plan([0, 0, 0], [6, 0], previous_control=u_prev)
        assert "previous_control_clipped" not in a.extras
        assert a.status is PlanStatus.SOLVED
        assert np.all(np.abs(a.controls[0] - np.array(u_prev)) <= RATE + 1e-5)


def test_no_rate_limit_means_no_clipping():
    cfg = CFG.replace(a_max=None, alpha_max=None)
    res = Planner(cfg).plan([0, 0, 0], [6, 0], previous_control=[3.0, 0.0])
    assert "previous_control_clipped" not in res.extras
    assert res.status is PlanStatus.SOLVED and res.control[0] <= 1.2 + 1e-6


def test_closed_loop_with_a_noisy_measured_speed_never_brakes_for_infeasibility():
    """Feeding the applied command plus measurement noise beyond the limits back in."""
    rng = np.random.default_rng(3)
    p = Planner(CFG.replace(horizon=15))
    x = np.zeros(3)
    u = np.zeros(2)
    for _ in range(25):
        measured = u + rng.normal(0, 0.15, 2)
        res = p.plan(x, [8, 1], previous_control=measured)
        assert not res.status.is_fallback, (measured, res.status, res.qp_status)
        u = res.control
        x = p.model.rollout(x, u[None], CFG.dt)[1]


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize(("v_max", "a_max"), [(1.2, 1.3), (1.3, 1.3), (0.7, 3.3), (2.9, 0.7)])
def test_the_first_control_is_the_bound_itself_not_one_ulp_inside(solver, v_max, a_max):
    # The QP's window around the clipped u_{−1} is [v_max + r − r, v_max + 3r]
    # ∩ box, whose lower end can round one ulp below v_max (1.2 + 0.13 − 0.13 =
    # 1.1999999999999997): the returned command must still be v_max exactly.
    cfg = PlannerConfig(
        horizon=6, solver=solver, v_bounds=(0.0, v_max), w_bounds=(-1.0, 1.0), a_max=a_max
    )
    rate = a_max * cfg.dt
    planner = Planner(cfg)
    for extra in (0.05, 0.3):
        res = planner.plan([0, 0, 0], [5, 1], previous_control=[v_max + rate + extra, 0.0])
        assert res.control[0] == v_max, (res.control[0], res.status)
        res = planner.plan([0, 0, 0], [5, 1], previous_control=[-rate - extra, 0.0])
        assert res.control[0] == 0.0, (res.control[0], res.status)
