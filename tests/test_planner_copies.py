"""Planners can be pickled and deep-copied after plans; the capacity bound (defect 9).

Before the fix ``pickle.dumps(planner)`` and ``copy.deepcopy(planner)`` raised
``TypeError: cannot pickle 'piqp...SparseSolver'`` after the first plan, and
``max_obstacles=500`` made one plan take 4 s with 3 people (12 625 QP variables).
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest
from conftest import SOLVERS, corridor_prediction

from sqpnav import Planner, PlannerConfig
from sqpnav.errors import ConfigError


def _clone(planner: Planner, how: str) -> Planner:
    return pickle.loads(pickle.dumps(planner)) if how == "pickle" else copy.deepcopy(planner)


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
@pytest.mark.parametrize("solver", [*SOLVERS, "scs"])
def test_a_copy_after_plans_plans_bit_identically(solver, how):
    pred = corridor_prediction(horizon=15)
    a = Planner(PlannerConfig(solver=solver, horizon=15))
    x = np.zeros(3)
    for _ in range(2):
        x = a.model.rollout(x, a.plan(x, [6, 0], pred).control[None], 0.1)[1]
    b = _clone(a, how)
    for _ in range(4):
        ra, rb = a.plan(x, [6, 0], pred), b.plan(x, [6, 0], pred)
        np.testing.assert_array_equal(ra.controls, rb.controls)
        np.testing.assert_array_equal(ra.margins, rb.margins)
        assert ra.status == rb.status and ra.iterations == rb.iterations
        x = a.model.rollout(x, ra.control[None], 0.1)[1]


def test_a_copy_is_independent_of_the_original():
    pred = corridor_prediction(horizon=10)
    a = Planner(PlannerConfig(horizon=10))
    a.plan([0, 0, 0], [6, 0], pred)
    b = copy.deepcopy(a)
    b.reset()
    fresh = Planner(PlannerConfig(horizon=10))
    # the reset copy plans as a new planner; the original still carries its memory
    np.testing.assert_array_equal(
        b.plan([0, 0, 0], [6, 0], pred).controls, fresh.plan([0, 0, 0], [6, 0], pred).controls
    )
    assert a.memory().previous_controls is not None
    assert a._builder is not b._builder


def test_builder_arrays_stay_read_only_in_a_copy():
    a = Planner(PlannerConfig(horizon=10))
    a.plan([0, 0, 0], [6, 0])
    b = pickle.loads(pickle.dumps(a))
    qp = b.plan([0, 0, 0], [6, 0]).qp
    assert qp is not None
    assert not qp.P.data.flags.writeable and not qp.lb.flags.writeable


def test_max_obstacles_is_bounded_with_the_reason():
    with pytest.raises(ConfigError, match=r"max_obstacles must be <= 64.*every slot"):
        PlannerConfig(max_obstacles=500)
    cfg = PlannerConfig(max_obstacles=64, horizon=10)
    p = Planner(cfg)
    assert p.capacity == 64
    # more obstacles than the bound are still planned with: the pattern grows
    from sqpnav import GaussianPrediction

    m = 70
    states = np.column_stack([np.linspace(20, 60, m), np.full(m, 30.0), np.zeros((m, 2))])
    pred = GaussianPrediction.constant_velocity(
        states, np.broadcast_to(np.eye(4) * 0.01, (m, 4, 4)), np.full(m, 0.3), 10, 0.1
    )
    res = Planner(cfg.replace(prune_unreachable=False)).plan([0, 0, 0], [3, 0], pred)
    assert res.margins.shape == (10, m) and res.status.value == "solved"
