"""Metric definitions and CI math on known inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sqpnav.sim.metrics import aggregate, episode_metrics, mean_ci, wilson_interval
from sqpnav.sim.world import EpisodeLog


@pytest.mark.parametrize(
    ("k", "n", "lo", "hi"),
    [
        (0, 10, 0.0, 0.2775),  # textbook Wilson 95 % values
        (5, 10, 0.2366, 0.7634),
        (10, 10, 0.7225, 1.0),
        (43, 100, 0.3373, 0.5278),  # by hand: (0.449207 ± 0.098918) / 1.038415
    ],
)
def test_wilson_interval_known_values(k, n, lo, hi):
    a, b = wilson_interval(k, n)
    assert a == pytest.approx(lo, abs=5e-5)
    assert b == pytest.approx(hi, abs=5e-5)


def test_wilson_formula_and_degenerate():
    k, n, z = 7, 30, 1.959963984540054
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert wilson_interval(k, n) == pytest.approx((c - h, c + h), rel=1e-12)
    assert all(math.isnan(v) for v in wilson_interval(0, 0))


def test_mean_ci_student_t():
    m, lo, hi = mean_ci([1.0, 2.0, 3.0, 4.0, 5.0])
    half = 2.7764451051977987 * math.sqrt(2.5) / math.sqrt(5)  # t_{0.975,4} · s/√n
    assert m == 3.0
    assert lo == pytest.approx(3.0 - half, rel=1e-12)
    assert hi == pytest.approx(3.0 + half, rel=1e-12)
    m, lo, hi = mean_ci([2.0, math.inf])
    assert m == 2.0 and math.isnan(lo)
    assert all(math.isnan(v) for v in mean_ci([]))


def _log(outcome="success"):
    # straight line (0,0)→(4,0) in 4 steps of 1 m, dt 1 s, then a 1 m detour sideways
    states = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [2, 1, 0], [3, 1, 0], [4, 0, 0]], float)
    vel = np.diff(states[:, :2], axis=0) / 1.0
    return EpisodeLog(
        outcome=outcome,
        time=5.0,
        steps=5,
        robot_states=states,
        robot_velocities=vel,
        human_positions=np.zeros((6, 1, 2)),
        human_radii=np.array([0.3]),
        clearances=np.array([1.0, 0.3, 0.1, -0.05, 0.5]),
        plan_ms=np.array([1.0, 2.0, 3.0, 4.0, 100.0]),
        statuses=["solved", "constraints_violated", "solved", "fallback_brake", "solved"],
        fallbacks=np.array([False, False, False, True, False]),
        goal=np.array([4.0, 0.0]),
        start=np.array([0.0, 0.0, 0.0]),
        robot_radius=0.3,
        dt=1.0,
    )


def test_episode_metrics_definitions():
    m = episode_metrics(_log())
    path = 1 + 1 + 1 + 1 + math.sqrt(2)
    assert m["path_length"] == pytest.approx(path)
    assert m["spl"] == pytest.approx(4.0 / path)
    assert m["min_distance"] == pytest.approx(-0.05)
    assert m["danger_frequency"] == pytest.approx(2 / 5)  # 0.1 and −0.05 < 0.2
    assert m["intrusion_time"] == pytest.approx(3.0)  # 0.3, 0.1, −0.05 < 0.45, dt = 1 s
    # velocities (1,0),(1,0),(0,1),(1,0),(1,−1): second differences /dt²
    v = np.array([[1, 0], [1, 0], [0, 1], [1, 0], [1, -1]], float)
    j = np.diff(v, n=2, axis=0)
    assert m["jerk"] == pytest.approx(np.mean(np.hypot(j[:, 0], j[:, 1])))
    assert m["plan_ms_median"] == 3.0 and m["plan_ms_max"] == 100.0
    assert m["solver_failures"] == 2 and m["fallbacks"] == 1
    assert episode_metrics(_log("collision"))["spl"] == 0.0


def test_aggregate_nav_time_over_successes_only():
    rows = [episode_metrics(_log("success")), episode_metrics(_log("collision"))]
    rows[1]["nav_time"] = 99.0
    s = aggregate(rows, [np.array([1.0, 2.0]), np.array([3.0])])
    assert s["episodes"] == 2 and s["success"] == 0.5 and s["collision"] == 0.5
    assert s["nav_time"] == 5.0 and s["nav_time_ci"] == [None, None]
    assert s["success_ci"][0] == pytest.approx(wilson_interval(1, 2)[0])
    assert s["plan_ms_median"] == 2.0 and s["plan_ms_max"] == 3.0
    assert s["fallbacks"] == 2 and s["total_steps"] == 10


def test_plan_cpu_time_statistics_per_episode_and_pooled():
    log = _log()
    log.plan_cpu_ms = np.array([0.5, 1.5, 2.5, math.nan, 50.0])
    m = episode_metrics(log)
    finite = np.array([0.5, 1.5, 2.5, 50.0])
    assert m["plan_cpu_ms_median"] == pytest.approx(np.median(finite))
    assert m["plan_cpu_ms_p95"] == pytest.approx(np.percentile(finite, 95))
    assert m["plan_cpu_ms_max"] == 50.0
    # a log without CPU times (made before they were recorded) gives NaN, not an error
    assert math.isnan(episode_metrics(_log())["plan_cpu_ms_p95"])
    rows = [m, episode_metrics(_log())]
    steps = [np.array([1.0, 2.0, 3.0]), np.array([10.0])]
    s = aggregate(rows, [np.ones(3), np.ones(1)], steps)
    pooled = np.concatenate(steps)  # pooled over the steps, not over episode medians
    assert s["plan_cpu_ms_median"] == pytest.approx(np.median(pooled))
    assert s["plan_cpu_ms_p95"] == pytest.approx(np.percentile(pooled, 95))
    assert s["plan_cpu_ms_max"] == 10.0
    # without per-step arrays the rows' medians are pooled; none at all → None
    assert aggregate(rows)["plan_cpu_ms_median"] == pytest.approx(m["plan_cpu_ms_median"])
    assert aggregate([episode_metrics(_log())])["plan_cpu_ms_median"] is None


def test_an_episode_records_the_policys_cpu_time_apart_from_its_wall_time():
    import time

    from sqpnav.sim.policy import Decision, UnicycleCommand
    from sqpnav.sim.scenarios import get_scenario
    from sqpnav.sim.world import run_episode

    class Sleeper:
        """Waits 20 ms per step without using the CPU, and stands still."""

        def reset(self):
            pass

        def act(self, obs):
            time.sleep(0.02)
            return Decision(UnicycleCommand(0.0, 0.0))

    sc = get_scenario("circle_crossing", humans=1, time_limit=1.75)
    log = run_episode(sc, 0, Sleeper())
    assert log.plan_cpu_ms.shape == log.plan_ms.shape == (log.steps,)
    assert np.all(log.plan_ms >= 20.0)  # sleep() waits at least that long
    # the thread slept: it used far less CPU than the wall time it took
    assert np.all(log.plan_cpu_ms < 0.5 * log.plan_ms)


def test_collider_present_time_counts_from_the_persons_appearance():
    from dataclasses import replace

    log = _log("collision")
    # two people: the nearest one at the colliding step (step 4, robot at (3, 1)) appeared
    # at step 2 (absent before); the other has been there all along
    hp = np.full((6, 2, 2), 10.0)
    hp[:2, 0] = np.nan
    hp[2:, 0] = [3.2, 1.0]
    log = replace(log, human_positions=hp)
    assert episode_metrics(log)["collider_present_time"] == pytest.approx(2.0)
    hp2 = hp.copy()
    hp2[:, 0] = [3.2, 1.0]
    assert episode_metrics(replace(log, human_positions=hp2))["collider_present_time"] == 4.0
    assert episode_metrics(_log("success"))["collider_present_time"] is None
