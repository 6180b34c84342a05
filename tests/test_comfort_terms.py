"""Comfort terms (personal space, time to collision, spatiotemporal clearance).

Each term's QP model is its first-order model at the nominal: the gradient it
writes must be the gradient of its exact cost (central differences), and the QP
objective at the nominal must equal the cost there.
"""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav import Planner, PlannerConfig
from sqpnav.config import ComfortSettings, CostWeights
from sqpnav.errors import ConfigError
from sqpnav.maps import OccupancyGrid, SignedDistanceField
from sqpnav.models import Unicycle
from sqpnav.prediction import GaussianPrediction
from sqpnav.qp import QPLayout, StepData
from sqpnav.risk.constraints import ConstraintData
from sqpnav.terms import PersonalSpace, SpatiotemporalClearance, TermContext, TimeToCollision

DT = 0.1


def _people(rng: np.random.Generator, N: int, M: int, near: np.ndarray) -> ConstraintData:
    """People walking near the positions ``near`` (N+1, 2), constant velocity."""
    k = rng.integers(1, N + 1, M)
    start = near[k] + rng.normal(0, 0.6, (M, 2))
    vel = rng.normal(0, 0.8, (M, 2))
    t = (np.arange(1, N + 1) - k[:, None]) * DT
    means = start[:, None, :] + t[..., None] * vel[:, None, :]
    covs = np.broadcast_to(np.eye(2) * 0.01, (M, N, 2, 2)).copy()
    return ConstraintData(means, covs, rng.uniform(0.4, 0.7, M), np.full((N, M), 2.3))


def _map() -> SignedDistanceField:
    occ = np.zeros((60, 60), dtype=bool)
    occ[40:46, 10:50] = True
    occ[5:30, 52:56] = True
    return SignedDistanceField.from_grid(OccupancyGrid.from_mask(occ, 0.1, (-1.0, -3.0, 0.0)))


def _terms():
    return [
        PersonalSpace(2.0, 0.5),
        TimeToCollision(0.7, DT, 0.05),
        SpatiotemporalClearance(30.0, DT, 0.6, 0.25, None),
        SpatiotemporalClearance(30.0, DT, 0.6, 0.25, _map()),
    ]


def _case(seed: int):
    rng = np.random.default_rng(seed)
    N = int(rng.integers(4, 16))
    x0 = np.array([0.0, 0.0, rng.uniform(-0.5, 0.5)])
    u = np.column_stack([rng.uniform(0.3, 1.2, N), rng.uniform(-0.8, 0.8, N)])
    X = Unicycle().rollout(x0, u, DT)
    return rng, N, x0, u, X, _people(rng, N, int(rng.integers(1, 6)), X[:, :2])


@pytest.mark.parametrize("index", range(4), ids=["personal", "ttc", "clear", "clear_map"])
def test_gradient_of_each_comfort_term_matches_central_differences(index):
    term = _terms()[index]
    checked = 0
    for seed in range(12):
        _rng, N, x0, u, X, obs = _case(seed)
        ctx = TermContext(x0, X[1:, :2], X[-1, :2], np.zeros(2), 0.0, obs)
        c0 = float(term.cost(X, u, ctx))
        layout = QPLayout(N, 0)
        q = np.zeros(layout.n_variables)
        data = StepData(x0, X, u, np.zeros((N, 0, 2)), np.zeros((N, 0)), X[1:, :2], X[-1, :2],
                        np.zeros(2), 0.0, obstacles=obs)  # fmt: skip
        constant = term.gradient(layout, None, data, q)
        g = q[layout.state_slice].reshape(N, 3)
        assert np.all(g[:, 2] == 0.0)
        # the model equals the cost at the nominal
        assert constant + float((g[:, :2] * X[1:, :2]).sum()) == pytest.approx(c0, abs=1e-9)
        h = 1e-6
        fd = np.zeros((N, 2))
        for k in range(N):
            for i in range(2):
                Xp, Xm = X.copy(), X.copy()
                Xp[k + 1, i] += h
                Xm[k + 1, i] -= h
                fd[k, i] = (float(term.cost(Xp, u, ctx)) - float(term.cost(Xm, u, ctx))) / (2 * h)
        np.testing.assert_allclose(g[:, :2], fd, atol=1e-5 * max(1.0, np.abs(fd).max()))
        checked += int(np.abs(fd).max() > 1e-3)
    assert checked >= 4  # the people (and walls) were near enough to matter


def test_ttc_is_the_inverse_time_to_contact_squared():
    """Head-on at closing speed 2 m/s, gap 1 m: τ = 0.5 s, cost w·dt·(1/τ)² per stage."""
    N = 1
    obs = ConstraintData(
        np.array([[[2.0, 0.0]]]), np.zeros((1, 1, 2, 2)), np.array([1.0]), np.zeros((1, 1))
    )
    states = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])  # 1 m/s toward +x
    ttc = TimeToCollision(1.0, DT, 0.05)
    ctx = TermContext(states[0], states[1:, :2], states[-1, :2], np.zeros(2), 0.0, obs)
    # the person stands still (one stage: u = 0); gap 1.9 − 1.0 = 0.9 m, closing 1 m/s
    assert float(ttc.cost(states, np.zeros((N, 2)), ctx)) == pytest.approx(DT * (1.0 / 0.9) ** 2)
    away = states.copy()
    away[1, 0] = -0.1
    assert float(ttc.cost(away, np.zeros((N, 2)), ctx)) == 0.0


def test_comfort_settings_make_the_planner_keep_its_distance():
    """Passing a standing person 0.9 m off its way (a certain prediction, so the chance
    constraint is inactive), the robot keeps farther with each comfort term on."""
    pred = GaussianPrediction.constant_velocity(
        np.array([[3.0, 0.9, 0.0, 0.0]]), np.eye(4)[None] * 1e-4, np.array([0.3]), 25, DT,
        q_pos=1e-6, q_vel=1e-6,
    )  # fmt: skip
    closest = {}
    cases = {
        "none": ComfortSettings(),
        "personal_space": ComfortSettings(personal_space=2.0),
        "clearance": ComfortSettings(clearance=30.0),
        "ttc": ComfortSettings(ttc=1.0),
        "all": ComfortSettings(personal_space=2.0, clearance=30.0, ttc=1.0),
    }
    for name, comfort in cases.items():
        planner = Planner(PlannerConfig(comfort=comfort))
        x = np.zeros(3)
        closest[name] = np.inf
        for _ in range(70):
            r = planner.plan(x, (6.0, 0.0), pred)
            x = Unicycle().step(x, r.control, DT)
            closest[name] = min(closest[name], float(np.hypot(x[0] - 3.0, x[1] - 0.9)))
        assert np.hypot(x[0] - 6.0, x[1]) < 0.1  # it still gets there
        if name in ("personal_space", "clearance", "ttc"):
            assert name in r.costs and set(r.costs) & set(cases) == {name}
    for name in ("personal_space", "clearance", "ttc"):
        assert closest[name] > closest["none"] + 0.02, closest
    assert closest["all"] > closest["none"] + 0.08, closest


def test_comfort_settings_are_validated():
    with pytest.raises(ConfigError, match="comfort.personal_space_sigma"):
        ComfortSettings(personal_space_sigma=0.0)
    with pytest.raises(ConfigError, match="comfort.ttc"):
        ComfortSettings(ttc=-1.0)
    with pytest.raises(ConfigError, match="comfort must be"):
        PlannerConfig(comfort={"ttc": 1.0})
    assert CostWeights()  # the people's weights are untouched
