"""The time budget of a plan (PlannerConfig.time_budget_ms), on fake clocks only."""

from __future__ import annotations

import time

import numpy as np
import pytest

from sqpnav import GaussianPrediction, Planner, PlannerConfig
from sqpnav.bench.plan import TRACK_COVARIANCE, crossing_crowd
from sqpnav.errors import ConfigError, InputError
from sqpnav.models import Unicycle
from sqpnav.planner.deadline import Deadline, WorkEstimates, is_wall_clock
from sqpnav.planner.multistart import StartSchedule
from sqpnav.planner.result import PlanStatus
from sqpnav.planner.solve import GuardedBackend


class FakeClock:
    """Advances by ``tick`` [s] at every reading (deterministic durations)."""

    def __init__(self, tick: float) -> None:
        self.t = 0.0
        self.tick = tick
        self.readings = 0

    def __call__(self) -> float:
        self.readings += 1
        self.t += self.tick
        return self.t


def _crowd(M: int, N: int, people: np.ndarray, q_vel: float = 0.2) -> GaussianPrediction:
    return GaussianPrediction.constant_velocity(
        people,
        np.broadcast_to(TRACK_COVARIANCE, (M, 4, 4)),
        np.full(M, 0.3),
        N,
        0.1,
        q_pos=0.05,
        q_vel=q_vel,
    )


def _far_person(N: int) -> GaussianPrediction:
    """One person far behind the robot: every plan meets its constraint."""
    return _crowd(1, N, np.array([[-20.0, 5.0, 0.0, 0.0]]), q_vel=0.05)


# --------------------------------------------------------------------- config
def test_config_budget_default_is_half_of_dt_and_none_disables_it():
    assert PlannerConfig().time_budget_ms == "auto"
    assert PlannerConfig(dt=0.25).time_budget_s == pytest.approx(0.125)
    assert PlannerConfig(time_budget_ms=20).time_budget_s == pytest.approx(0.02)
    assert PlannerConfig(time_budget_ms=None).time_budget_s is None
    assert isinstance(PlannerConfig(time_budget_ms=np.float32(20)).time_budget_ms, float)


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), float("inf"), True, "fast", 1e9])
def test_config_rejects_a_bad_budget_naming_the_field(bad):
    with pytest.raises(ConfigError, match="time_budget_ms"):
        PlannerConfig(time_budget_ms=bad)


def test_planner_rejects_a_clock_that_is_not_callable():
    with pytest.raises(InputError, match="clock"):
        Planner(PlannerConfig(), clock=3.0)  # type: ignore[arg-type]


# ------------------------------------------------------------------- deadline
def test_deadline_arithmetic_on_a_fake_clock():
    clock = FakeClock(0.001)
    est = WorkEstimates()
    d = Deadline(0.010, clock, est)  # start at t = 1 ms
    assert d.elapsed() == pytest.approx(0.001)  # one reading later
    est.finish = 0.002
    est.iteration = 0.003
    # remaining before the next reading: 10 − 2·1 ms − ... ; check what allows says
    assert d.allows_iteration()  # 10 − 3 (elapsed) − 2 (finish) = 5 ≥ 3
    assert not d.allows(0.006, "start:left")  # 10 − 4 − 2 = 4 < 6
    assert d.hit and d.skipped == ["start:left"]
    assert d.solver_limit() is None  # a fake clock's seconds are not handed to a solver
    none = Deadline(None, clock)
    assert none.allows(1e9, "x") and none.remaining() == np.inf and not none.hit


def test_work_estimates_are_a_decaying_maximum():
    est = WorkEstimates(decay=0.5)
    est.record_iteration(0.004)
    est.record_iteration(0.001)
    assert est.iteration == pytest.approx(0.002)  # max(0.001, 0.5 · 0.004)
    est.record_iteration(0.010)
    assert est.iteration == pytest.approx(0.010)
    est.reset()
    assert est.iteration == est.finish == 0.0


def test_the_work_after_a_solve_is_measured_and_held_back_from_the_solver_limit():
    clock = FakeClock(0.001)
    est = WorkEstimates(decay=0.5)
    d = Deadline(0.050, clock, est)
    t_it = d.now()
    d.solve_returned()  # one reading: the solve returned at t = 3 ms
    clock.t += 0.004  # 4 ms of verification and line search
    d.record_iteration(d.now() - t_it)  # the iteration ends at 8 ms (2 → 8 ms)
    assert est.iteration == pytest.approx(0.006)
    assert est.after_solve == pytest.approx(0.006)  # 3 ms → its own reading at 9 ms
    d.record_iteration(0.001)  # no solve in this one: after_solve unchanged
    assert est.after_solve == pytest.approx(0.006)
    assert est.state() == (est.iteration, est.finish, est.after_solve, est.overrun)
    est.reset()
    assert est.state() == (0.0, 0.0, 0.0, 0.0)
    # on a real clock the solver gets what remains less the finish and the after-solve work
    est.load((0.002, 0.003, 0.004))
    assert est.overrun == 0.0  # a snapshot of three: no overrun measured
    real = Deadline(0.050, time.perf_counter, est)
    limit = real.solver_limit()
    assert limit is not None and limit <= 0.050 - 0.003 - 0.004
    assert limit > 0.050 - 0.003 - 0.004 - 0.005  # (less than 5 ms elapsed)


class ManualClock:
    """Reads ``t`` [s]; only the test moves it (exact durations)."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _realtime(deadline: Deadline) -> Deadline:
    """``deadline`` handing solver limits as if its (fake) clock were real time."""
    deadline.realtime = True
    return deadline


def test_the_first_plan_holds_back_a_reserve_until_a_finish_is_measured():
    from sqpnav.planner.deadline import FIRST_PLAN_RESERVE

    clock, est = ManualClock(), WorkEstimates()
    clock.t = 0.004  # 4 ms before the first solve (validation, a workspace's setup, ...)
    d = _realtime(Deadline(0.020, ManualClock(), est))
    d.clock = clock
    assert not est.measured
    assert d.held_back() == pytest.approx(FIRST_PLAN_RESERVE * 0.020)
    assert d.solver_limit() == pytest.approx(0.016 - FIRST_PLAN_RESERVE * 0.020)
    est.record_finish(0.0005)  # after one plan: the measured durations, not the reserve
    assert est.measured
    est.record_after_solve(0.0003)
    assert d.held_back() == pytest.approx(0.0008)
    assert d.solver_limit() == pytest.approx(0.016 - 0.0008)
    est.reset()  # a reset planner is a new one: the reserve again
    assert d.held_back() == pytest.approx(FIRST_PLAN_RESERVE * 0.020)
    # without a budget nothing is held back for a limit, and none is handed over
    assert Deadline(None, clock, est).solver_limit() is None


def test_held_back_durations_decay_slowly_so_one_slow_finish_is_remembered():
    est = WorkEstimates()  # iteration decays by 0.9, the held-back ones by 0.98
    est.record_finish(0.002)
    est.record_iteration(0.002)
    for _ in range(20):
        est.record_finish(0.0001)
        est.record_iteration(0.0001)
    assert est.finish == pytest.approx(0.002 * 0.98**20)  # 1.33 ms: still held back
    assert est.iteration == pytest.approx(max(0.0001, 0.002 * 0.9**20))


class _OverrunningBackend:
    """Takes its whole time limit and ``over`` [s] more on a manual clock, then reports it."""

    name = "overrunning"
    persistent = True

    def __init__(self, clock: ManualClock, over: float, work: float) -> None:
        self.clock, self.over, self.work = clock, over, work
        self.limit: float | None = None
        self.limits: list[float] = []

    def set_time_limit(self, seconds: float | None) -> None:
        self.limit = seconds

    def solve(self, qp, warm=None):
        from sqpnav.solvers.status import QPResult, SolveStatus

        assert self.limit is not None
        self.limits.append(self.limit)
        if self.work <= self.limit:  # finishes in time
            self.clock.t += self.work
            return QPResult(None, SolveStatus.MAX_ITERATIONS, self.name)
        self.clock.t += self.limit + self.over
        return QPResult(None, SolveStatus.TIME_LIMIT, self.name)

    def reset(self) -> None:
        pass


def test_a_solve_past_its_time_limit_is_measured_and_held_back_from_the_next_limits():
    import scipy.sparse as sp

    from sqpnav.qp.problem import QPLayout, QuadraticProgram

    qp = QuadraticProgram(  # the backend never looks at it
        P=sp.csc_matrix(np.eye(2)),
        q=np.zeros(2),
        A=sp.csc_matrix(np.array([[1.0, 1.0]])),
        b=np.array([1.0]),
        C=sp.csc_matrix(np.array([[1.0, -1.0]])),
        c_lower=np.array([-np.inf]),
        c_upper=np.array([0.4]),
        lb=np.zeros(2),
        ub=np.ones(2),
        layout=QPLayout(1, 0, nx=1, nu=1, rate_rows=False),
    )
    clock, est = ManualClock(), WorkEstimates()
    est.record_finish(0.0005)
    backend = _OverrunningBackend(clock, over=0.003, work=1.0)
    d = _realtime(Deadline(0.020, clock, est))
    guard = GuardedBackend(backend, 1e-4, d)
    guard.solve(qp)
    assert backend.limits[0] == pytest.approx(0.020 - 0.0005)
    assert est.overrun == pytest.approx(0.003)
    assert clock.t == pytest.approx(0.0225)  # 2.5 ms past the budget: a solve's overrun
    # the next plan's solver is told to stop 3 ms earlier: it ends within the budget
    clock.t = 0.0
    d2 = _realtime(Deadline(0.020, clock, est))
    GuardedBackend(backend, 1e-4, d2).solve(qp)
    assert backend.limits[1] == pytest.approx(0.020 - 0.0005 - 0.003)
    assert clock.t == pytest.approx(0.020 - 0.0005)
    # a solve that ends before its limit says nothing about overruns
    fast = _OverrunningBackend(clock, over=0.0, work=0.001)
    before = est.overrun
    GuardedBackend(fast, 1e-4, _realtime(Deadline(0.020, clock, est))).solve(qp)
    assert est.overrun == before


def test_only_real_clocks_set_solver_time_limits():
    assert is_wall_clock(time.perf_counter) and is_wall_clock(time.monotonic)
    assert not is_wall_clock(FakeClock(1.0))
    d = Deadline(0.02, time.perf_counter)
    limit = d.solver_limit()
    assert limit is not None and 1e-3 <= limit <= 0.02


class _RecordingBackend:
    """A backend that solves with PIQP and records the time limits it was given."""

    name = "recording"
    persistent = True
    uses_warm_start = False

    def __init__(self) -> None:
        from sqpnav.solvers.registry import make_backend

        self.inner = make_backend("piqp", "auto", "default", {})
        self.limits: list[float | None] = []

    def set_time_limit(self, seconds: float | None) -> None:
        self.limits.append(seconds)

    def solve(self, qp, warm=None):
        return self.inner.solve(qp, warm)

    def reset(self) -> None:
        self.inner.reset()


def test_guarded_backend_hands_the_time_left_to_a_backend_that_takes_a_limit():
    cfg = PlannerConfig(time_budget_ms=50.0, max_iterations=3)
    planner = Planner(cfg, clock=time.perf_counter)
    rec = _RecordingBackend()
    planner.backend = rec
    planner.plan([0.0, 0.0, 0.0], [3.0, 0.0], _far_person(cfg.horizon))
    assert rec.limits and all(v is not None and 0.0 < v <= 0.05 for v in rec.limits)
    assert rec.limits == sorted(rec.limits, reverse=True)  # the time left only shrinks
    # no budget: no limit handed over
    guard = GuardedBackend(rec, 1e-4, Deadline(None, time.perf_counter))
    assert guard.deadline is None


# --------------------------------------------------------------------- anytime
def test_a_tiny_budget_returns_the_first_iterate_with_the_deadline_status():
    N = 25
    pred = _far_person(N)
    x0, goal = np.array([0.0, 0.0, 0.0]), np.array([4.0, 1.0])
    cut = Planner(PlannerConfig(time_budget_ms=1e-6, max_iterations=10), clock=FakeClock(1e-3))
    r = cut.plan(x0, goal, pred)
    one = Planner(PlannerConfig(time_budget_ms=None, max_iterations=1)).plan(x0, goal, pred)
    full = Planner(PlannerConfig(time_budget_ms=None, max_iterations=10)).plan(x0, goal, pred)
    assert r.status is PlanStatus.DEADLINE and r.status.is_safe
    assert r.deadline_hit and r.extras["deadline_skipped"] == ["sqp_iterations"]
    assert r.iterations == 1 and full.iterations > 1
    # the best-so-far plan: SQP's first accepted iterate, exactly
    np.testing.assert_array_equal(r.controls, one.controls)
    assert r.min_margin >= 0.0  # verified: every chance constraint holds
    assert r.time_budget_ms == pytest.approx(1e-6)
    assert r.time_used_ms > r.time_budget_ms  # the first QP always runs
    assert not np.array_equal(r.controls, full.controls)


def test_an_expired_budget_cuts_the_multistart_and_schedules_the_cut_starts_first():
    N, M = 25, 10
    people = crossing_crowd(M, 0)
    cfg = PlannerConfig(time_budget_ms=1e-6, max_iterations=1, max_obstacles=M)
    planner = Planner(cfg, clock=FakeClock(1e-3))
    model = Unicycle()
    x = np.zeros(3)
    cut_steps = unbuilt_steps = 0
    for _ in range(30):
        pending = planner._schedule.pending
        r = planner.plan(x, (12.0, 0.0), _crowd(M, N, people))
        assert np.all(np.isfinite(r.control))
        skipped = r.extras.get("deadline_skipped", [])
        cut = [s[6:] for s in skipped if s[:6] == "start:"]
        if cut or "starts" in skipped:
            cut_steps += 1
            assert r.deadline_hit and r.status is not PlanStatus.SOLVED
            # nothing but the first run was solved: the plan is the warm start's
            assert r.start in ("warm", "rollout") or r.status.is_fallback
            # the starts that were not built stay pending from the earlier steps (a
            # restart from the rollout that this plan ran is no longer pending)
            restarted = r.start == "rollout" and "rollout" in pending
            kept = [p for p in pending if p not in cut and not (restarted and p == "rollout")]
            kept = kept if "starts" in skipped else []
            unbuilt_steps += "starts" in skipped
            now = planner._schedule.pending
            assert tuple(p for p in now if p != "rollout") == tuple(
                p for p in cut + kept if p != "rollout"
            )
            # the restart from the rollout is due when a warm start at rest had no time for it
            due = "rollout" in cut + kept or (r.start == "warm" and "starts" in skipped)
            assert ("rollout" in now) <= due
        x = model.step(x, r.control, 0.1)
        people[:, :2] += 0.1 * people[:, 2:]
    assert cut_steps > 0 and unbuilt_steps > 0


def test_a_restart_the_deadline_cut_runs_first_in_the_next_plan():
    """A warm start at rest whose restart found no time: the next plan starts from the rollout.

    One QP per plan (an expired budget): the plan after such a step is exactly the
    plan of a planner with the same memory but no previous plan (whose first start is
    the same rollout toward the goal), and a restart never follows a restart.
    """
    from sqpnav.planner.memory import PlannerMemory

    N, M = 25, 10
    people = crossing_crowd(M, 0)
    cfg = PlannerConfig(time_budget_ms=1e-6, max_iterations=1, max_obstacles=M)
    planner = Planner(cfg, clock=FakeClock(1e-3))
    other = Planner(cfg, clock=FakeClock(1e-3))
    model, x = Unicycle(), np.zeros(3)
    restarts, last = 0, ""
    for _ in range(40):
        pred = _crowd(M, N, people)
        mem = planner.memory()
        due = "rollout" in mem.start_schedule[1] and mem.previous_controls is not None
        r = planner.plan(x, (12.0, 0.0), pred)
        if due:
            restarts += 1
            assert r.start == "rollout" and last != "rollout"
            winner, pending = mem.start_schedule
            other.restore(
                PlannerMemory(
                    None, mem.previous_control, None, mem.multistart_backoff,
                    (winner, tuple(p for p in pending if p != "rollout")), mem.work_estimates,
                )
            )  # fmt: skip
            ref = other.plan(x, (12.0, 0.0), pred)
            assert ref.start == "rollout"
            # (the two solver sessions solved different QPs before: equal within its tolerance)
            np.testing.assert_allclose(r.controls, ref.controls, rtol=0, atol=1e-6)
        last = r.start
        x = model.step(x, r.control, 0.1)
        people[:, :2] += 0.1 * people[:, 2:]
    assert restarts > 0


def test_starts_are_not_built_when_no_sqp_iteration_fits(monkeypatch):
    """No time for one more iteration: the starts are not built, and the plans are unchanged.

    No start could have run, so the plans equal those of a planner without the
    multistart under the same budget, step by step.
    """
    from dataclasses import replace

    import sqpnav.planner.planner as planner_module

    N, M = 25, 10
    built: list[int] = []
    real = planner_module.alternative_starts

    def counting(*args, **kwargs):
        built.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(planner_module, "alternative_starts", counting)
    cfg = PlannerConfig(time_budget_ms=1e-6, max_iterations=1, max_obstacles=M)
    cut = Planner(cfg, clock=FakeClock(1e-3))
    single = Planner(cfg.replace(sqp=replace(cfg.sqp, multistart=False)), clock=FakeClock(1e-3))
    people = crossing_crowd(M, 0)
    model, x = Unicycle(), np.zeros(3)
    unbuilt = 0
    for _ in range(20):
        pred = _crowd(M, N, people)
        r = cut.plan(x, (12.0, 0.0), pred)
        ref = single.plan(x, (12.0, 0.0), pred)
        np.testing.assert_array_equal(r.controls, ref.controls)
        unbuilt += "starts" in r.extras.get("deadline_skipped", [])
        x = model.step(x, r.control, 0.1)
        people[:, :2] += 0.1 * people[:, 2:]
    assert unbuilt > 0  # the multistart was called for, and cut before building
    assert built == []  # never built: no start could have run


def test_start_schedule_orders_winner_then_pending_then_score():
    sch = StartSchedule()
    names = ["stop", "left", "right", "rollout"]
    scores = np.array([3.0, 1.0, 2.0, np.nan])
    assert sch.order(names, scores) == [1, 2, 0, 3]  # by score, NaN last
    sch.record("right", ["stop"])
    assert sch.order(names, scores) == [2, 0, 1, 3]
    sch.record("warm", [])
    assert sch.winner is None and sch.pending == ()


@pytest.mark.parametrize("max_iterations", [1, 10])
def test_a_generous_budget_plans_exactly_as_no_budget(max_iterations):
    N, M = 25, 10
    model = Unicycle()
    runs = []
    for budget, clock in ((None, None), (1e6, FakeClock(1e-4))):
        cfg = PlannerConfig(
            time_budget_ms=budget, max_iterations=max_iterations, max_obstacles=M, horizon=N
        )
        planner = Planner(cfg, clock=clock)
        people = crossing_crowd(M, 3)
        x = np.zeros(3)
        plans = []
        for _ in range(12):
            r = planner.plan(x, (12.0, 0.0), _crowd(M, N, people))
            assert not r.deadline_hit
            plans.append((r.status, r.start, r.controls.copy()))
            x = model.step(x, r.control, 0.1)
            people[:, :2] += 0.1 * people[:, 2:]
        runs.append(plans)
    starts = {p[1] for p in runs[0]}
    for (s0, st0, u0), (s1, st1, u1) in zip(*runs, strict=True):
        assert (s0, st0) == (s1, st1)
        np.testing.assert_array_equal(u0, u1)
    assert len(runs[0]) == 12 and starts  # the loop ran (multistarts included when needed)


def test_reset_planner_equals_a_fresh_one_under_a_fake_clock_deadline():
    N, M = 25, 10
    cfg = PlannerConfig(time_budget_ms=5.0, max_iterations=10, max_obstacles=M)
    people0 = crossing_crowd(M, 1)

    def episode(planner: Planner) -> list[np.ndarray]:
        people, x, out = people0.copy(), np.zeros(3), []
        for _ in range(8):
            r = planner.plan(x, (12.0, 0.0), _crowd(M, N, people))
            out.append(r.controls.copy())
            x = Unicycle().step(x, r.control, 0.1)
            people[:, :2] += 0.1 * people[:, 2:]
        return out

    clock = FakeClock(5e-4)
    used = Planner(cfg, clock=clock)
    episode(used)
    used.reset()
    clock.t = 0.0
    a = episode(used)
    b = episode(Planner(cfg, clock=FakeClock(5e-4)))
    for u, v in zip(a, b, strict=True):
        np.testing.assert_array_equal(u, v)


# ------------------------------------------------------------- solver limits
@pytest.mark.parametrize("solver", ["osqp", "clarabel"])
def test_solver_time_limit_stops_a_solve_as_a_failed_status(solver):
    pytest.importorskip(solver)
    from sqpnav.solvers.registry import make_backend
    from sqpnav.solvers.status import SolveStatus

    N, M = 25, 10
    planner = Planner(PlannerConfig(solver=solver, time_budget_ms=None, max_obstacles=M))
    r = planner.plan(np.zeros(3), (12.0, 0.0), _crowd(M, N, crossing_crowd(M, 0)))
    assert r.qp is not None
    backend = make_backend(solver, "auto", "default", {})
    backend.set_time_limit(1e-7)
    out = backend.solve(r.qp)
    assert out.status is SolveStatus.TIME_LIMIT and not out.usable
    backend.set_time_limit(None)
    again = backend.solve(r.qp)
    assert again.usable


def test_crowd_policies_measure_their_budget_on_cpu_time():
    import sqpnav.planner.deadline as deadline
    from sqpnav.sim.planners import make_policy
    from sqpnav.sim.scenarios import get_scenario

    policy = make_policy("sqp", get_scenario("circle_crossing", humans=5), {})
    planner = policy.planner  # type: ignore[attr-defined]
    assert planner.clock is deadline.cpu_clock  # (the test session's frozen stand-in)
    assert planner.config.time_budget_s == pytest.approx(0.5 * planner.config.dt)


def test_memory_and_restore_carry_the_start_schedule_and_the_work_estimates():
    """A restored planner is back where the snapshot was: which starts the deadline cut,
    which start won, and the measured durations that decide what still fits."""
    N, M = 25, 10
    people = crossing_crowd(M, 0)
    cfg = PlannerConfig(time_budget_ms=8.0, max_iterations=3, max_obstacles=M)
    planner = Planner(cfg, clock=FakeClock(5e-4))
    x = np.zeros(3)
    for _ in range(3):
        r = planner.plan(x, (12.0, 0.0), _crowd(M, N, people))
        x = Unicycle().step(x, r.control, 0.1)
        people[:, :2] += 0.1 * people[:, 2:]
    mem = planner.memory()
    before = (planner._schedule.winner, planner._schedule.pending)
    assert mem.start_schedule == before and before[1]  # the deadline cut some starts
    assert mem.work_estimates == planner._estimates.state()
    assert mem.work_estimates[0] > 0
    for _ in range(3):  # move on: the schedule and the estimates change
        r = planner.plan(x, (12.0, 0.0), _crowd(M, N, people))
        x = Unicycle().step(x, r.control, 0.1)
        people[:, :2] += 0.1 * people[:, 2:]
    planner._schedule.record("stop", [])
    planner._estimates.record_iteration(1.0)
    planner.restore(mem)
    assert (planner._schedule.winner, planner._schedule.pending) == before
    assert planner._estimates.state() == mem.work_estimates


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("start_schedule", ("left", ["stop"]), "start_schedule"),
        ("start_schedule", (3, ()), "start_schedule"),
        ("work_estimates", (float("nan"), 0.0, 0.0), "work_estimates"),
        ("work_estimates", (-1.0, 0.0, 0.0), "work_estimates"),
        ("work_estimates", (1j, 0.0, 0.0), "work_estimates"),
        ("work_estimates", (0.0, 0.0), "work_estimates"),
        ("work_estimates", (True, 0.0, 0.0), "work_estimates"),
        ("multistart_backoff", (1, -1), "multistart_backoff"),
        ("multistart_backoff", (True, 0), "multistart_backoff"),
    ],
)
def test_restore_rejects_a_bad_schedule_or_estimate_naming_the_field(field, value, message):
    import dataclasses

    planner = Planner(PlannerConfig(time_budget_ms=4.0), clock=FakeClock(5e-4))
    mem = dataclasses.replace(planner.memory(), **{field: value})
    with pytest.raises(InputError, match=message):
        planner.restore(mem)
