"""Property-based tests over :meth:`Planner.plan` inputs (hypothesis).

Whatever the state, goal, people, previous control, limits, solver and mode,
``plan()`` either raises one of sqpnav's own errors (bad input) or returns a
command that is a finite float64 array of shape (2,) within the bounds and the
rate limits, a plan that is the rollout of its controls with margins
recomputed from those states, and no NaN anywhere. The example counts are
small (CI time); ``derandomize`` makes every run draw the same examples.
"""

from __future__ import annotations

import numpy as np
from conftest import SOLVERS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from plan_checks import check_plan

from sqpnav import GaussianPrediction, Planner, PlannerConfig
from sqpnav.errors import SqpnavError
from sqpnav.solvers import available_solvers
from sqpnav.solvers.faults import FAULTS, FaultInjectingBackend

INSTALLED = [s for s in SOLVERS if s in available_solvers()]
N = 6
DT = 0.1

_SETTINGS = settings(
    max_examples=40,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
)

finite = st.floats(-20.0, 20.0, allow_nan=False)
anything = st.one_of(
    finite,
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1e300]),
)


@st.composite
def configs(draw) -> PlannerConfig:
    v_hi = draw(st.floats(0.1, 3.0))
    v_lo = draw(st.sampled_from([0.0, -0.5 * v_hi]))
    w_hi = draw(st.floats(0.2, 3.0))
    a_max = draw(st.one_of(st.none(), st.floats(0.1, 10.0)))
    alpha_max = draw(st.one_of(st.none(), st.floats(0.1, 10.0)))
    return PlannerConfig(
        horizon=N,
        dt=DT,
        solver=draw(st.sampled_from(INSTALLED)),
        max_iterations=draw(st.sampled_from([1, 4])),
        v_bounds=(v_lo, v_hi),
        w_bounds=(-w_hi, w_hi),
        a_max=a_max,
        alpha_max=alpha_max,
    )


@st.composite
def people(draw, near: np.ndarray) -> GaussianPrediction | None:
    M = draw(st.integers(0, 3))
    if M == 0:
        return draw(st.sampled_from([None, GaussianPrediction.empty(N)]))
    pos = near[:2] + np.array([[draw(st.floats(-3, 3)), draw(st.floats(-3, 3))] for _ in range(M)])
    vel = np.array([[draw(st.floats(-1.5, 1.5)), draw(st.floats(-1.5, 1.5))] for _ in range(M)])
    sd = draw(st.floats(1e-4, 2.0))
    rho = draw(st.floats(-0.95, 0.95))
    P0 = np.zeros((4, 4))
    P0[:2, :2] = sd**2 * np.array([[1.0, rho], [rho, 1.0]])
    P0[2:, 2:] = np.eye(2) * 0.01
    radii = [draw(st.floats(0.0, 0.6)) for _ in range(M)]
    return GaussianPrediction.constant_velocity(
        np.hstack([pos, vel]), [P0] * M, radii, N, DT, q_pos=0.02, q_vel=0.1
    )


@given(data=st.data())
@_SETTINGS
def test_plan_returns_a_valid_command_or_raises_sqpnav_errors(data):
    cfg = data.draw(configs())
    planner = Planner(cfg)
    x0 = np.array([data.draw(finite), data.draw(finite), data.draw(st.floats(-7.0, 7.0))])
    goal = x0[:2] + np.array([data.draw(finite), data.draw(finite)])
    lo = np.array([cfg.v_bounds[0], cfg.w_bounds[0]])
    hi = np.array([cfg.v_bounds[1], cfg.w_bounds[1]])
    # measured controls: inside the limits, or somewhat outside (a real robot's velocity)
    u_prev = np.array(
        [data.draw(st.floats(lo[i] - 0.3, hi[i] + 0.3)) for i in range(2)], dtype=np.float64
    )
    pred = data.draw(people(x0))
    for _ in range(data.draw(st.integers(1, 3))):  # a few closed-loop steps
        res = planner.plan(x0, goal, pred, previous_control=u_prev)
        bad = check_plan(res, x0, u_prev, planner, pred)
        assert not bad, bad
        x0, u_prev = res.states[1], res.control


@given(data=st.data())
@_SETTINGS
def test_malformed_plan_inputs_raise_only_sqpnav_errors(data):
    planner = Planner(PlannerConfig(horizon=N, dt=DT))
    kwargs = {
        "state": data.draw(st.lists(anything, min_size=2, max_size=4)),
        "goal": data.draw(st.lists(anything, min_size=1, max_size=3)),
        "previous_control": data.draw(
            st.one_of(st.none(), st.lists(anything, min_size=1, max_size=3))
        ),
    }
    if data.draw(st.booleans()):
        kwargs["reference"] = data.draw(
            st.lists(st.lists(anything, min_size=2, max_size=2), min_size=N, max_size=N + 1)
        )
    if data.draw(st.booleans()):
        kwargs["robot_covariance"] = data.draw(
            st.lists(st.lists(anything, min_size=2, max_size=2), min_size=2, max_size=2)
        )
    try:
        res = planner.plan(**kwargs)
    except SqpnavError:
        return
    u_prev = (
        np.asarray(kwargs["previous_control"], dtype=np.float64)
        if kwargs["previous_control"] is not None
        else np.zeros(2)
    )
    bad = check_plan(res, np.asarray(kwargs["state"], dtype=np.float64), u_prev, planner)
    assert not bad, bad


@given(data=st.data())
@settings(max_examples=25, deadline=None, derandomize=True)
def test_plan_with_a_faulty_backend_keeps_every_command_valid(data):
    """The same properties when some solves are corrupted, with random fault mixes."""
    cfg = data.draw(configs())
    planner = Planner(cfg)
    faults = data.draw(st.lists(st.sampled_from(FAULTS), min_size=1, max_size=4, unique=True))
    planner.backend = FaultInjectingBackend(
        planner.backend,
        faults,
        rate=data.draw(st.floats(0.2, 1.0)),
        seed=data.draw(st.integers(0, 2**16)),
        time_limit=1e-4,
        hang_s=1e-4,
    )
    x0 = np.array([0.0, 0.0, data.draw(st.floats(-3.0, 3.0))])
    goal = np.array([data.draw(st.floats(-6, 6)), data.draw(st.floats(-6, 6))])
    pred = data.draw(people(x0))
    u_prev = np.zeros(2)
    for _ in range(4):
        res = planner.plan(x0, goal, pred)
        bad = check_plan(res, x0, u_prev, planner, pred)
        assert not bad, (faults, bad)
        x0, u_prev = res.states[1], res.control
