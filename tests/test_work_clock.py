"""The work clock: a time budget on estimated work makes plans independent of the machine."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from sqpnav import Planner, PlannerConfig
from sqpnav.bench import plan as bench
from sqpnav.errors import ConfigError
from sqpnav.models import Unicycle
from sqpnav.planner.work_clock import WorkClock
from sqpnav.sim.adapters import budget_clock_of


def _loop(planner: Planner, steps: int = 15, load_s: float = 0.0) -> list[tuple]:
    """Closed loop among crossing people; ``load_s`` [s] of busy work in every solve."""
    if load_s:
        solve = planner.backend.solve

        def loaded(qp, warm=None):  # type: ignore[no-untyped-def]
            t0 = time.thread_time()
            while time.thread_time() - t0 < load_s:  # CPU time, as a slower machine
                pass
            return solve(qp, warm)

        planner.backend.solve = loaded  # type: ignore[method-assign]
    people = bench.crossing_crowd(6, seed=2)
    x, model, out = np.zeros(3), Unicycle(), []
    for _ in range(steps):
        res = planner.plan(x, (5.0, 0.0), bench._prediction(people, 12))
        out.append((res.controls.copy(), res.status, res.iterations, res.deadline_hit))
        x = model.step(x, res.control, 0.1)
        people[:, :2] += 0.1 * people[:, 2:]
    return out


def _config(budget_ms: float) -> PlannerConfig:
    return PlannerConfig(horizon=12, max_obstacles=6, max_iterations=6, time_budget_ms=budget_ms)


def test_solve_cost_is_the_documented_estimate():
    clock = WorkClock(solve_s_per_row=2e-6, iteration_s_per_row=1e-7, default_iterations=7)
    planner = Planner(_config(1.0), clock=clock)
    res = planner.plan(np.zeros(3), (5.0, 0.0), bench._prediction(bench.crossing_crowd(6, 2), 12))
    qp = res.qp
    assert qp is not None and clock.solves >= 1
    rows = qp.n + qp.A.shape[0] + qp.C.shape[0]

    class Result:
        iterations = 11

    assert clock.solve_cost(qp, Result()) == pytest.approx((2e-6 + 11 * 1e-7) * rows, rel=1e-15)
    Result.iterations = None  # type: ignore[assignment]
    assert clock.solve_cost(qp, Result()) == pytest.approx((2e-6 + 7 * 1e-7) * rows, rel=1e-15)
    before = clock()
    clock.charge_solve(qp, Result())
    assert clock() - before == pytest.approx((2e-6 + 7 * 1e-7) * rows, rel=1e-12)
    clock.charge(-1.0)  # never backwards
    assert clock() - before == pytest.approx((2e-6 + 7 * 1e-7) * rows, rel=1e-12)
    for bad in ({"solve_s_per_row": -1.0}, {"iteration_s_per_row": float("nan")},
                {"default_iterations": True}):  # fmt: skip
        with pytest.raises(ConfigError, match=next(iter(bad))):
            WorkClock(**bad)  # type: ignore[arg-type]


def test_plans_on_the_work_clock_do_not_depend_on_the_machine():
    """A budget that binds: with 30 ms of busy CPU work per solve, the same plans on work time."""
    budget = 1.2  # [ms]: two to three SQP iterations of this problem's estimated work
    quiet = _loop(Planner(_config(budget), clock=WorkClock()))
    loaded = _loop(Planner(_config(budget), clock=WorkClock()), load_s=0.03)
    for (ca, sa, ia, ha), (cb, sb, ib, hb) in zip(quiet, loaded, strict=True):
        assert (sa, ia, ha) == (sb, ib, hb)
        np.testing.assert_array_equal(ca, cb)
    assert any(h for *_, h in quiet)  # the budget bound in some steps ...
    assert max(i for _, _, i, _ in quiet) > 1  # ... while more than one iteration ran in others
    # on the CPU clock (the thread's CPU time: the tests' planners get a frozen clock)
    # the same load cuts every plan to its first iteration
    cpu = _loop(Planner(_config(25.0), clock=time.thread_time), load_s=0.03)
    assert max(i for _, _, i, _ in cpu) == 1 and any(h for *_, h in cpu)


def test_budget_clock_names():
    from sqpnav.planner import deadline

    assert budget_clock_of("cpu") is deadline.cpu_clock
    assert budget_clock_of("wall") is deadline.wall_clock
    assert isinstance(budget_clock_of("work"), WorkClock)
    with pytest.raises(ConfigError, match="budget_clock must be one of cpu, work, wall"):
        budget_clock_of("gpu")


def test_bench_crowd_budget_clock_option(tmp_path):
    from sqpnav.cli.main import main
    from sqpnav.sim import get_scenario, make_policy

    out = tmp_path / "c.json"
    argv = ["bench", "crowd", "--planner", "sqp", "--episodes", "1", "--humans", "2",
            "--workers", "1", "--no-progress", "--json", str(out),
            "--budget-clock", "work"]  # fmt: skip
    assert main(argv) == 0
    doc = json.loads(out.read_text())
    assert doc["config"]["budget_clock"] == "work"
    assert main(argv) == 0  # resumed: the same run
    policy = make_policy("sqp", get_scenario("circle_crossing"), {"budget_clock": "work"})
    assert isinstance(policy.planner.clock, WorkClock)
