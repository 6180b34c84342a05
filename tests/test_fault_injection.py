"""Closed loops whose solver hands back faults: every command stays valid.

Each loop wraps the planner's backend in :class:`~sqpnav.solvers.faults.FaultInjectingBackend`
(the documented way to replace it) and corrupts half of the solves with one
fault class, with every installed backend, in real-time iteration and in SQP.
Every returned command must be a finite float64 array of shape (2,) within the
bounds and the rate limits, every plan the rollout of its controls with margins
recomputed from those states, and every fault reported in ``extras["qp_error"]``.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SOLVERS
from plan_checks import check_plan

from sqpnav import GaussianPrediction, Planner, PlannerConfig, PlanStatus
from sqpnav.models import Unicycle
from sqpnav.solvers import SolveStatus, available_solvers
from sqpnav.solvers.faults import FAULTS, FaultInjectingBackend, InjectedFault

INSTALLED = [s for s in SOLVERS if s in available_solvers()]
N = 8
DT = 0.1
GOAL = np.array([4.0, 0.3])


def _config(solver: str, max_iterations: int) -> PlannerConfig:
    return PlannerConfig(
        horizon=N,
        dt=DT,
        solver=solver,
        max_iterations=max_iterations,
        v_bounds=(0.0, 1.2),
        w_bounds=(-1.5, 1.5),
        a_max=2.0,
        alpha_max=4.0,
    )


def _people(t: float) -> GaussianPrediction:
    """Two people crossing the robot's path, predicted from time ``t`` [s]."""
    states = np.array([[2.0, 1.5 - 0.6 * t, 0.0, -0.6], [3.0, -1.4 + 0.5 * t, 0.0, 0.5]])
    P0 = np.diag([0.1**2, 0.1**2, 0.2**2, 0.2**2])
    return GaussianPrediction.constant_velocity(states, [P0, P0], [0.3, 0.3], N, DT)


def closed_loop(solver, max_iterations, faults, rate, steps=12, seed=0):
    """Run ``steps`` plans with a faulty backend; returns (results, problems, backend)."""
    planner = Planner(_config(solver, max_iterations))
    backend = FaultInjectingBackend(
        planner.backend, faults, rate=rate, seed=seed, time_limit=1e-3, hang_s=1e-3
    )
    planner.backend = backend
    x, u_prev = np.zeros(3), np.zeros(2)
    model = Unicycle()
    results, problems = [], []
    for t in range(steps):
        pred = _people(t * DT)
        before = sum(backend.injected.values())
        res = planner.plan(x, GOAL, pred)
        faulted = sum(backend.injected.values()) > before
        for why in check_plan(res, x, u_prev, planner, pred):
            problems.append(f"step {t}: {why}")
        if faulted and "qp_error" not in res.extras:
            problems.append(f"step {t}: a fault was injected but extras has no qp_error")
        results.append((res, faulted))
        x, u_prev = model.step(x, res.control, DT), res.control
    return results, problems, backend


@pytest.mark.parametrize("fault", FAULTS)
@pytest.mark.parametrize("max_iterations", [1, 5], ids=["rti", "sqp"])
@pytest.mark.parametrize("solver", INSTALLED)
def test_every_command_of_a_faulty_closed_loop_is_valid(solver, max_iterations, fault):
    results, problems, backend = closed_loop(solver, max_iterations, fault, rate=0.5)
    assert backend.injected[fault] > 0  # the loop did meet the fault
    assert not problems, problems
    # a corrupted solution is never the plan: a plan built on one would be far outside
    # the limits or off its rollout (checked above); the faulted steps say why
    for res, faulted in results:
        if faulted and res.status.is_fallback:
            assert res.qp_status is not SolveStatus.SOLVED


@pytest.mark.parametrize("max_iterations", [1, 5], ids=["rti", "sqp"])
def test_when_every_solve_is_corrupted_the_planner_falls_back_with_valid_commands(
    max_iterations,
):
    results, problems, _ = closed_loop("piqp", max_iterations, FAULTS, rate=1.0, steps=10)
    assert not problems, problems
    assert all(res.status.is_fallback for res, _ in results)
    # no plan was ever "solved", and the reasons are the faults, not a crash
    reasons = " | ".join(res.extras["qp_error"] for res, _ in results)
    assert any(k in reasons for k in ("residual", "dtype", "shape", "type", "time limit"))


def test_a_rejected_solution_moves_to_the_next_start_and_then_to_the_fallback():
    """Faults on the first solve only: the plan comes from another start, still verified."""

    class FirstSolveFaulty(FaultInjectingBackend):
        def solve(self, qp, warm=None):
            self.rate = 1.0 if self.solves == 0 else 0.0
            return super().solve(qp, warm)

    planner = Planner(_config("piqp", 1))
    pred = _people(0.0)
    first = planner.plan(np.zeros(3), GOAL, pred)
    backend = FirstSolveFaulty(planner.backend, "scaled", seed=1)
    planner.backend = backend
    res = planner.plan(first.states[1], GOAL, pred)
    assert backend.injected["scaled"] == 1 and backend.solves >= 2
    assert res.start != "warm" and not res.status.is_fallback  # another start's plan
    assert "dynamics residual" in res.extras["qp_error"] or "residual" in res.extras["qp_error"]
    assert not check_plan(res, first.states[1], first.control, planner, pred)


def test_the_issue_reproductions_no_longer_reach_the_robot():
    """5× speed, 1e6 m/s, int64 controls and TypeErrors out of plan() (issue 16)."""
    for fault, rate in (("scaled", 1.0), ("huge", 1.0), ("integer", 1.0), ("complex", 1.0)):
        results, problems, _ = closed_loop("piqp", 1, fault, rate=rate, steps=4)
        assert not problems, (fault, problems)
        for res, _ in results:
            assert res.status is not PlanStatus.SOLVED and res.control.dtype == np.float64
            assert res.control[0] <= 1.2 and res.qp_status in (
                SolveStatus.REJECTED,
                SolveStatus.NUMERICAL_ERROR,
            )


def test_the_fault_wrapper_is_reproducible_and_validated():
    from sqpnav.errors import ConfigError

    a = closed_loop("piqp", 1, FAULTS, rate=0.4, steps=6, seed=7)
    b = closed_loop("piqp", 1, FAULTS, rate=0.4, steps=6, seed=7)
    assert a[2].injected == b[2].injected
    for (ra, _), (rb, _) in zip(a[0], b[0], strict=True):
        np.testing.assert_array_equal(ra.controls, rb.controls)
    with pytest.raises(ConfigError, match="faults must be among"):
        FaultInjectingBackend(Planner().backend, "gremlins")
    with pytest.raises(ConfigError, match="rate"):
        FaultInjectingBackend(Planner().backend, "nan", rate=1.5)
    raising = FaultInjectingBackend(Planner().backend, "raising", rate=1.0)
    qp = Planner(PlannerConfig(horizon=N)).plan(np.zeros(3), GOAL).qp
    with pytest.raises(InjectedFault):
        raising.solve(qp)
