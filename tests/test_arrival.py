"""A robot at rest at its goal plans with one QP per step (no restart that cannot win).

The restart of a warm start at rest (docs/planner.md, "Initial nominals and
multistart") tries the reference rollout whenever that rollout moves. Within
``restart_speed·N·dt`` of the goal the robot is arriving: the rollout only
creeps onto the goal, it never beats the plan at rest, and a second QP per
step at the goal doubled the plan time there (``sqpnav bench plan``: 28 of
200 steps). Farther away the restart stays.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from conftest import corridor_prediction

from sqpnav import Planner, PlannerConfig
from sqpnav.models import Unicycle
from sqpnav.planner.multistart import arriving


def _counting(planner: Planner) -> list[int]:
    calls: list[int] = []
    solve = planner.backend.solve

    def counted(qp, warm=None):
        calls.append(1)
        return solve(qp, warm)

    planner.backend.solve = counted  # type: ignore[method-assign]
    return calls


def test_arriving_is_the_reach_of_a_plan_at_rest():
    cfg = PlannerConfig(horizon=25, dt=0.1)
    reach = cfg.sqp.restart_speed * cfg.horizon * cfg.dt  # 0.25 m
    x0 = np.array([1.0, 2.0, 0.3])
    for d, expect in ((0.0, True), (0.9 * reach, True), (reach, True), (1.1 * reach, False)):
        goal = x0[:2] + d * np.array([0.6, -0.8])
        assert arriving(x0, goal, cfg) is expect


@pytest.mark.parametrize("people", [False, True])
@pytest.mark.parametrize("start", [(6.5, 0.3, 1.0), (7.3, 0.0, 0.0), (6.0, 0.0, 0.0)])
def test_arriving_at_the_goal_every_step_solves_one_qp(start, people):
    cfg = PlannerConfig(
        horizon=25, dt=0.1, solver="clarabel", max_iterations=1, time_budget_ms=None
    )
    planner = Planner(cfg)
    calls = _counting(planner)
    model = Unicycle()
    goal = np.array([7.0, 0.0])
    x = np.array(start, dtype=float)
    pred = corridor_prediction() if people else None
    near = extra = 0
    for _ in range(60):
        before = len(calls)
        r = planner.plan(x, goal, pred)
        assert np.all(np.isfinite(r.control))
        assert cfg.v_bounds[0] - 1e-9 <= r.control[0] <= cfg.v_bounds[1] + 1e-9
        assert cfg.w_bounds[0] - 1e-9 <= r.control[1] <= cfg.w_bounds[1] + 1e-9
        if arriving(x, goal, cfg):
            near += 1
            extra += len(calls) - before - 1
        x = model.step(x, r.control, cfg.dt)
    # the robot arrives and stays: most steps are at the goal, each with one QP (before
    # the rule, 23 and 25 extra QPs from the first two starts)
    assert near >= 40 and extra == 0
    assert float(np.hypot(*(x[:2] - goal))) < 0.05


def test_a_robot_at_rest_farther_than_the_reach_still_restarts():
    cfg = PlannerConfig(
        horizon=25, dt=0.1, solver="clarabel", max_iterations=1, time_budget_ms=None
    )
    planner = Planner(cfg)
    goal = np.array([6.0, 0.0])
    # 1 m short of the goal, at rest, with a plan at rest in memory: the restart runs
    x = np.array([5.0, 0.0, np.pi])
    planner.plan(x, goal, corridor_prediction())
    # make the remembered plan one at rest (as after waiting for a person)
    mem = planner.memory()
    calls = _counting(planner)
    zero = np.zeros_like(mem.previous_controls)
    planner.restore(replace(mem, previous_controls=zero))
    planner.plan(x, goal, corridor_prediction(), previous_control=np.zeros(2))
    assert len(calls) >= 2  # the warm start at rest and the reference rollout
