"""The planner with every robot model: it plans, limits, falls back in the model's terms."""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav.config import PlannerConfig
from sqpnav.errors import ConfigError, InputError
from sqpnav.models import (
    AccelerationUnicycle,
    ArcUnicycle,
    Holonomic,
    RotateThenMoveUnicycle,
    Unicycle,
)
from sqpnav.planner import Planner, PlanStatus
from sqpnav.prediction import GaussianPrediction

N, DT = 12, 0.25
GOAL = np.array([4.0, 0.5])
MODELS = [
    Unicycle(),
    RotateThenMoveUnicycle(),
    ArcUnicycle(),
    Holonomic(),
    AccelerationUnicycle(),
]
IDS = [m.name for m in MODELS]


def _config(**kw):
    base = dict(horizon=N, dt=DT, v_bounds=(0.0, 1.0), a_max=2.0, alpha_max=6.0)
    base.update(kw)
    return PlannerConfig(**base)


def _start(model):
    x = np.zeros(model.nx)
    return x


def _person(at=(2.0, 0.6), vel=(0.0, 0.0)):
    return GaussianPrediction.constant_velocity(
        np.array([[*at, *vel]]), np.eye(4)[None] * 1e-4, np.array([0.3]), N, DT, 0.005, 0.005
    )


def _check_within_limits(planner, res, u_prev):
    lim = planner._limits.limits
    U, X = res.controls, res.states
    tol = 1e-7
    assert np.all(U >= lim.u_lower - tol) and np.all(U <= lim.u_upper + tol)
    if lim.n_polygon:
        assert np.all(U @ lim.polygon_normals.T <= lim.polygon_offsets + tol)
    du = np.diff(np.vstack([u_prev, U]), axis=0)
    assert np.all(np.abs(du) <= lim.rate + tol)
    lo, hi = lim.stage_state_bounds(X[0], N, DT, planner.model.integrators)
    assert np.all(X[1:] >= lo - tol) and np.all(X[1:] <= hi + tol)


@pytest.mark.parametrize("model", MODELS, ids=IDS)
def test_plans_are_the_models_rollouts_within_its_limits(model):
    planner = Planner(_config(), model=model)
    x0 = _start(model)
    res = planner.plan(x0, GOAL, _person())
    assert res.status is PlanStatus.SOLVED, res.status
    assert res.states.shape == (N + 1, model.nx) and res.controls.shape == (N, 2)
    np.testing.assert_allclose(res.states, model.rollout(x0, res.controls, DT), atol=1e-9)
    assert res.min_margin >= -1e-6
    _check_within_limits(planner, res, np.zeros(2))


@pytest.mark.parametrize("model", MODELS, ids=IDS)
def test_closed_loop_reaches_the_goal_past_a_person(model):
    """Driven by its own model, each robot gets past the person to the goal."""
    planner = Planner(_config(), model=model)
    x = _start(model)
    pred = _person()
    for _ in range(40):
        res = planner.plan(x, GOAL, pred)
        assert res.status in (PlanStatus.SOLVED, PlanStatus.CONSTRAINTS_VIOLATED)
        x = model.step(x, res.control, DT)
        assert np.linalg.norm(x[:2] - pred.means[0, 0]) >= 0.3 + 0.25 - 1e-3
        if np.linalg.norm(x[:2] - GOAL) < 0.1:
            break
    assert np.linalg.norm(x[:2] - GOAL) < 0.1


def test_holonomic_plans_stay_inside_the_speed_disc_and_use_it():
    planner = Planner(_config(a_max=None), model=Holonomic())
    res = planner.plan(np.zeros(2), np.array([0.0, -50.0]))  # far: full speed wanted
    speed = np.linalg.norm(res.controls, axis=1)
    assert np.all(speed <= 1.0 + 1e-9)
    assert speed.max() > 0.999  # straight down an axis: a vertex direction, full speed
    res = planner.plan(np.zeros(2), np.array([30.0, 30.0 * np.tan(np.pi / 16)]))
    # half-way between two vertices: the velocity along the edge normal stops at the edge
    along = res.controls @ np.array([np.cos(np.pi / 16), np.sin(np.pi / 16)])
    assert np.all(along <= np.cos(np.pi / 16) + 1e-7) and along.max() > np.cos(np.pi / 16) - 1e-4


def test_acceleration_model_plans_velocity_states_within_bounds():
    model = AccelerationUnicycle()
    planner = Planner(_config(), model=model)
    # measured faster than v_max: brought back at full deceleration, never infeasible
    x0 = np.array([0.0, 0.0, 0.0, 1.5, 0.0])
    res = planner.plan(x0, np.array([10.0, 0.0]))
    assert res.status is PlanStatus.SOLVED
    v = res.states[1:, 3]
    np.testing.assert_allclose(v[:2], [1.0, 1.0], atol=1e-6)  # 1.5 − 0.5 = 1.0 at once
    assert np.all(v <= 1.0 + 1e-7) and np.all(np.abs(res.controls[:, 0]) <= 2.0 + 1e-7)
    _check_within_limits(planner, res, np.zeros(2))


@pytest.mark.parametrize("model", MODELS, ids=IDS)
def test_a_failing_solver_falls_back_to_braking_in_the_models_terms(model):
    class Raising:
        name, persistent = "raising", False

        def solve(self, qp, warm=None):
            raise RuntimeError("solver exploded")

        def reset(self):
            pass

    planner = Planner(_config(), model=model)
    planner.backend = Raising()
    x0 = _start(model)
    if model.nx == 5:
        x0[3] = 0.8
    u_prev = np.array([0.8, 0.0]) if model.nx != 5 else np.zeros(2)
    res = planner.plan(x0, GOAL, _person(), previous_control=u_prev)
    assert res.status is PlanStatus.FALLBACK_BRAKE
    np.testing.assert_allclose(res.states, model.rollout(x0, res.controls, DT), atol=1e-12)
    _check_within_limits(planner, res, u_prev)
    step = np.linalg.norm(np.diff(res.states[:, :2], axis=0), axis=1)
    assert step[-1] == 0.0 and np.all(np.diff(step) <= 1e-12)  # slows down to rest


def test_default_model_is_the_unicycle_and_an_explicit_one_plans_the_same():
    a, b = Planner(_config()), Planner(_config(), model=Unicycle())
    assert isinstance(a.model, Unicycle)
    x = np.zeros(3)
    for _ in range(5):
        ra, rb = a.plan(x, GOAL, _person()), b.plan(x, GOAL, _person())
        np.testing.assert_array_equal(ra.controls, rb.controls)
        x = ra.states[1]


def test_bad_models_and_states_are_rejected_with_one_line_errors():
    with pytest.raises(ConfigError, match="model must be a DynamicsModel .*got str"):
        Planner(_config(), model="unicycle")
    with pytest.raises(ConfigError, match="v_bounds\\[1\\] is the holonomic speed limit"):
        Planner(_config(v_bounds=(-1.0, 0.0)), model=Holonomic())
    planner = Planner(_config(), model=Holonomic())
    with pytest.raises(InputError, match=r"state must have shape \(2,\), got \(3,\)"):
        planner.plan(np.zeros(3), GOAL)
    planner = Planner(_config(), model=AccelerationUnicycle())
    with pytest.raises(InputError, match=r"state must have shape \(5,\)"):
        planner.plan(np.zeros(3), GOAL)
