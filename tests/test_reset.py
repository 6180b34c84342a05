"""``Planner.reset()`` gives a fresh planner; benchmark rows do not depend on workers or chunks.

An episode's plans must not depend on the episodes planned before it by the
same planner (its QP obstacle capacity, its solver session's counters, its
warm start, its multistart backoff): otherwise a benchmark's figures change
with ``--workers`` and the chunking of episodes over the workers.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SOLVERS

from sqpnav import GaussianPrediction, Planner, PlannerConfig
from sqpnav.config import SQPSettings
from sqpnav.models import Unicycle

FIELDS = ("control", "states", "controls", "margins", "deltas", "slacks")


def _crowd(rng: np.random.Generator, M: int, N: int, dt: float):
    """``M`` people crossing the robot's way; ``prediction(t)`` at time ``t`` [s]."""
    pos = np.column_stack([rng.uniform(1.0, 5.0, M), rng.uniform(-2.5, 2.5, M)])
    vel = np.column_stack([rng.normal(0, 0.3, M), -np.sign(pos[:, 1]) * rng.uniform(0.3, 0.8, M)])
    P0 = np.diag([0.1**2, 0.1**2, 0.3**2, 0.3**2])

    def prediction(t: float) -> GaussianPrediction:
        states = np.column_stack([pos + t * vel, vel])
        return GaussianPrediction.constant_velocity(
            states, [P0] * M, [0.3] * M, N, dt, q_pos=0.05, q_vel=0.05
        )

    return prediction


def _episode(planner: Planner, seed: int, M: int, steps: int) -> list:
    cfg = planner.config
    prediction = _crowd(np.random.default_rng(seed), M, cfg.horizon, cfg.dt)
    x = np.zeros(3)
    out = []
    for k in range(steps):
        res = planner.plan(x, [7.0, 0.3], prediction(k * cfg.dt))
        out.append(res)
        x = Unicycle().step(x, res.control, cfg.dt)
    return out


def _assert_same_plans(a: list, b: list) -> None:
    assert len(a) == len(b)
    for k, (ra, rb) in enumerate(zip(a, b, strict=True)):
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(ra, f), getattr(rb, f), err_msg=f"step {k} {f}")
        assert (ra.status, ra.start, ra.iterations, ra.cost) == (
            rb.status,
            rb.start,
            rb.iterations,
            rb.cost,
        ), f"step {k}"


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_reset_planner_plans_exactly_as_a_new_one(solver):
    """After a long episode among many people (capacity grown, many session updates, a
    backoff running), reset() and then a small episode: bit for bit a new planner's plans."""
    cfg = PlannerConfig(
        horizon=20,
        solver=solver,
        sqp=SQPSettings(multistart_backoff=4, multistart_backoff_lead=0.5),
    )
    used = Planner(cfg)
    first = _episode(used, seed=1, M=9, steps=30)
    assert used.capacity >= 8  # the first episode grew the pattern
    used.reset()
    assert used.capacity == Planner(cfg).capacity
    mem = used.memory()
    assert mem.previous_controls is None and mem.warm_start is None
    assert mem.multistart_backoff == (0, 0)
    second = _episode(used, seed=2, M=2, steps=25)
    fresh = _episode(Planner(cfg), seed=2, M=2, steps=25)
    _assert_same_plans(second, fresh)
    assert any(r.margins.size for r in first)


def test_reset_keeps_a_configured_capacity():
    cfg = PlannerConfig(horizon=10, max_obstacles=3)
    planner = Planner(cfg)
    assert planner.capacity == 3
    _episode(planner, seed=3, M=7, steps=3)
    assert planner.capacity >= 7
    planner.reset()
    assert planner.capacity == 3


def test_piqp_session_reset_forgets_its_update_count():
    """PIQP refreshes its preconditioner every ``refresh_every`` updates; the count
    restarts at every setup and reset, so a reset session solves as a new one."""
    pytest.importorskip("piqp")
    from sqpnav.solvers.piqp_ import PiqpSession

    cfg = PlannerConfig(horizon=15, solver="piqp")
    planner = Planner(cfg)
    assert isinstance(planner.backend, PiqpSession)
    _episode(planner, seed=4, M=3, steps=12)
    assert planner.backend._updates > 0
    planner.reset()
    assert planner.backend._updates == 0


@pytest.mark.parametrize("workers_and_chunks", [((1, 1), (1, 3)), ((1, 3), (2, 2))])
def test_benchmark_rows_do_not_depend_on_workers_or_chunking(workers_and_chunks):
    """The same SQP episodes, run one per policy, three per policy, or over two worker
    processes: identical rows (apart from wall times)."""
    pytest.importorskip("pyrvo")
    from sqpnav.sim.runner import TIMING_FIELDS, make_tasks, run_sweep
    from sqpnav.sim.scenarios import get_scenario

    tasks = make_tasks([get_scenario("circle_crossing", time_limit=8.0)], ["sqp"], 3)

    def rows(workers: int, chunk: int) -> list[dict]:
        out = run_sweep(tasks, workers=workers, chunk_size=chunk)
        return [
            {k: v for k, v in r.items() if k not in TIMING_FIELDS and not k.startswith("_")}
            for r in out
        ]

    (wa, ca), (wb, cb) = workers_and_chunks
    a, b = rows(wa, ca), rows(wb, cb)
    assert [r["episode"] for r in a] == [t.index for t in tasks]
    assert a == b
