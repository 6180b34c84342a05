"""The QP terms: each term's QP model against finite differences of its exact value.

For every cost term the QP holds ``½ zᵀP_t z + q_tᵀ z + c_t``; the exact cost
``J_t(z)`` (the merit function's) must have gradient ``P_t z + q_t`` and Hessian
``P_t`` (central differences), and the model's value must equal ``J_t`` (the
terms are quadratic, so the model is exact). Constraint rows are checked as
first-order models of their exact margins. Then the keep-out disc, a term added
in one file, is used by the planner; and the result's named margins and
per-term cost breakdown are checked against their definitions.
"""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest
from conftest import corridor_prediction

from sqpnav import Planner, PlannerConfig
from sqpnav.config import CostWeights
from sqpnav.models import Unicycle
from sqpnav.qp import QPBuilder, QPLayout, StepData
from sqpnav.risk.chance import stage_halfspaces
from sqpnav.sqp import ConstraintData, heading_reference, plan_cost
from sqpnav.terms import (
    ControlEffort,
    ControlRate,
    GaussianChanceConstraint,
    HeadingTracking,
    KeepOutDisc,
    Objective,
    ReferenceTracking,
    Slots,
    TermContext,
    TerminalCost,
)

N, CAP = 6, 2
LAYOUT = QPLayout(N, CAP)
NO_SLOTS = Slots(slice(0, 0), slice(0, 0))


def _random_problem(rng):
    x0 = np.array([0.2, -0.1, 0.4])
    z = rng.normal(size=LAYOUT.n_variables)
    data = StepData(
        x0=x0,
        nominal_states=np.vstack([x0, rng.normal(size=(N, 3))]),
        nominal_controls=rng.normal(size=(N, 2)),
        normals=np.zeros((N, 0, 2)),
        offsets=np.zeros((N, 0)),
        reference=rng.normal(size=(N, 2)),
        goal=rng.normal(size=2),
        previous_control=rng.normal(size=2),
        heading_reference=float(rng.normal()),
    )
    ctx = TermContext(x0, data.reference, data.goal, data.previous_control, data.heading_reference)
    return z, data, ctx


def _trajectory(z, x0):
    X, U, _ = LAYOUT.split(z)
    return np.vstack([x0, X]), U


def _dense(entries, n):
    P = np.zeros((n, n))
    np.add.at(P, (entries.rows, entries.cols), entries.values)
    return P


COST_TERMS = [
    ReferenceTracking(1.3),
    TerminalCost(4.0),
    ControlEffort([0.05, 0.2]),
    ControlRate([0.2, 0.07]),
    HeadingTracking(0.3),
]


@pytest.mark.parametrize("term", COST_TERMS, ids=lambda t: t.name)
def test_cost_term_gradient_and_hessian_match_finite_differences(term, rng):
    z, data, ctx = _random_problem(rng)
    n = LAYOUT.n_variables
    P = _dense(term.hessian(LAYOUT, NO_SLOTS), n)
    np.testing.assert_array_equal(P, P.T)
    q = np.zeros(n)
    const = term.gradient(LAYOUT, NO_SLOTS, data, q)

    def J(v):
        return float(term.cost(*_trajectory(v, data.x0), ctx))

    h = 1e-5
    eye = np.eye(n)
    grad = np.array([(J(z + h * e) - J(z - h * e)) / (2 * h) for e in eye])
    np.testing.assert_allclose(grad, P @ z + q, rtol=1e-6, atol=1e-6)
    hess = np.array(
        [
            [
                (
                    J(z + h * a + h * b)
                    - J(z + h * a - h * b)
                    - J(z - h * a + h * b)
                    + J(z - h * a - h * b)
                )
                / (4 * h * h)
                for b in eye[:12]
            ]
            for a in eye[:12]
        ]
    )  # states and the first controls: where every term has entries
    hess_u = np.array(
        [
            [
                (
                    J(z + h * a + h * b)
                    - J(z + h * a - h * b)
                    - J(z - h * a + h * b)
                    + J(z - h * a - h * b)
                )
                / (4 * h * h)
                for b in eye[18:24]
            ]
            for a in eye[18:24]
        ]
    )
    np.testing.assert_allclose(hess, P[:12, :12], atol=1e-3)
    np.testing.assert_allclose(hess_u, P[18:24, 18:24], atol=1e-3)
    # the model is exact: ½zᵀPz + qᵀz + c == J(z)
    assert 0.5 * z @ P @ z + q @ z + const == pytest.approx(J(z), rel=1e-12, abs=1e-12)
    # batched evaluation = one by one
    Xs, Us = zip(*[_trajectory(z + k, data.x0) for k in range(3)], strict=True)
    batch = term.cost(np.stack(Xs), np.stack(Us), ctx)
    np.testing.assert_allclose(batch, [term.cost(X, U, ctx) for X, U in zip(Xs, Us, strict=True)])


def test_the_planner_cost_is_the_sum_of_the_cost_terms(rng):
    """sqp.plan_cost (the merit's J) is written once: as the terms."""
    w = CostWeights()
    z, data, _ = _random_problem(rng)
    X, U = _trajectory(z, data.x0)
    th = heading_reference(data.x0, data.goal, 2, data.reference)
    ctx = TermContext(data.x0, data.reference, data.goal, data.previous_control, th)
    terms = [
        ReferenceTracking(w.position),
        TerminalCost(w.terminal),
        ControlEffort(w.control),
        ControlRate(w.rate),
        HeadingTracking(w.heading),
    ]
    total = sum(float(t.cost(X, U, ctx)) for t in terms)
    J = float(plan_cost(X, U, data.reference, data.goal, data.previous_control, w))
    assert J == pytest.approx(total, rel=1e-13)
    # by hand, from the definitions
    p = X[1:, :2]
    u, du = U, np.diff(np.vstack([data.previous_control, U]), axis=0)
    by_hand = (
        w.position * np.sum((p - data.reference) ** 2)
        + w.terminal * np.sum((p[-1] - data.goal) ** 2)
        + np.sum(np.asarray(w.control) * u**2)
        + np.sum(np.asarray(w.rate) * du**2)
        + w.heading * np.sum((X[1:, 2] - th) ** 2)
    )
    assert J == pytest.approx(by_hand, rel=1e-12)


def _chance_obstacles(rng, isotropic):
    means = rng.normal(size=(CAP, N, 2)) + np.array([2.0, 0.0])
    if isotropic:
        covs = np.eye(2) * rng.uniform(0.01, 0.1, (CAP, N, 1, 1))
    else:
        A = rng.normal(size=(CAP, N, 2, 2)) * 0.2
        covs = A @ np.swapaxes(A, -1, -2) + 0.01 * np.eye(2)
    return ConstraintData(means, covs, np.array([0.5, 0.6]), rng.uniform(1.0, 3.0, (N, CAP)))


@pytest.mark.parametrize("isotropic", [True, False])
def test_chance_rows_are_first_order_models_of_the_exact_margins(isotropic, rng):
    """Row value at the nominal = exact margin; for isotropic Σ the row normal is the
    margin's gradient (central differences); for any Σ the row is a lower bound on the
    margin along ±n (the half-space holds for every fixed unit n)."""
    cons = _chance_obstacles(rng, isotropic)
    term = GaussianChanceConstraint(1e3, 10.0)
    x0 = np.zeros(3)
    nominal = np.vstack([x0, rng.normal(size=(N, 3))])
    ctx = TermContext(x0, np.zeros((N, 2)), np.zeros(2), np.zeros(2), 0.0, cons)
    mu, cov = cons.stage_major()
    hs = stage_halfspaces(nominal[1:, :2], mu, cov, cons.safety_radii, cons.z, x0[:2])
    slots = Slots(LAYOUT.slack_slice, slice(0, LAYOUT.n_chance))
    block = term.rows(LAYOUT, slots)
    values, lower = block.entries.values.copy(), block.lower.copy()
    data = StepData(
        x0,
        nominal,
        np.zeros((N, 2)),
        hs.normals,
        hs.offsets,
        np.zeros((N, 2)),
        np.zeros(2),
        np.zeros(2),
    )
    term.write_rows(LAYOUT, slots, data, values, lower, block.upper.copy())
    n_rows = N * CAP
    normals = np.stack([values[:n_rows], values[n_rows : 2 * n_rows]], -1).reshape(N, CAP, 2)
    offsets = lower.reshape(N, CAP)
    margins = term.margins(nominal, ctx)  # (N, M)
    p = nominal[1:, None, :2]
    np.testing.assert_allclose(np.sum(normals * p, -1) - offsets, margins, atol=1e-12)
    h = 1e-6
    for axis in range(2):
        d = np.zeros(3)
        d[axis] = h
        plus = term.margins(nominal + np.vstack([np.zeros(3), np.tile(d, (N, 1))]), ctx)
        minus = term.margins(nominal - np.vstack([np.zeros(3), np.tile(d, (N, 1))]), ctx)
        fd = (plus - minus) / (2 * h)
        if isotropic:
            np.testing.assert_allclose(fd, normals[..., axis], atol=1e-6)
    for step in (-0.3, 0.3):  # along ±n the row never over-states the margin
        moved = nominal.copy()
        moved[1:, :2] = nominal[1:, :2]
        for j in range(CAP):
            m = moved.copy()
            m[1:, :2] += step * normals[:, j]
            row = np.sum(normals[:, j] * m[1:, :2], -1) - offsets[:, j]
            assert np.all(term.margins(m, ctx)[:, j] >= row - 1e-12)


@pytest.mark.parametrize("discount", [1.0, 0.8])
def test_slack_cost_is_the_model_of_the_merit_penalty(discount):
    """QP slack cost λσ + μσ² (P = 2μ, q = λ) equals the merit penalty of margin −σ.

    With a stage discount γ both are ``Σ_kj γ^(k−1)(λσ + μσ²)`` (closed form below).
    """
    term = GaussianChanceConstraint(7.0, 3.0, discount=discount)
    sig = np.linspace(0.0, 0.4, LAYOUT.n_slacks).reshape(N, CAP)
    closed = sum(discount**k * float(np.sum(7.0 * sig[k] + 3.0 * sig[k] ** 2)) for k in range(N))
    assert float(term.penalty(-sig)) == pytest.approx(closed, rel=1e-12)
    slots = Slots(LAYOUT.slack_slice, slice(0, LAYOUT.n_chance))
    sigma = np.linspace(0.0, 0.4, LAYOUT.n_slacks)
    P = _dense(term.hessian(LAYOUT, slots), LAYOUT.n_variables)
    q = np.zeros(LAYOUT.n_variables)
    term.gradient(LAYOUT, slots, None, q)
    z = np.zeros(LAYOUT.n_variables)
    z[LAYOUT.slack_slice] = sigma
    qp_cost = 0.5 * z @ P @ z + q @ z
    assert qp_cost == pytest.approx(float(term.penalty(-sigma.reshape(N, CAP))), rel=1e-12)
    lb, ub = term.variable_bounds(LAYOUT, slots)
    assert np.all(lb == 0.0) and np.all(ub == np.inf)


def test_keepout_rows_and_margins_match_finite_differences(rng):
    disc = KeepOutDisc([1.5, -0.2], 0.7)
    layout = QPLayout(N, CAP, extra_variables=N, extra_rows=N)
    slots = Slots(
        slice(layout.n_variables - N, layout.n_variables), slice(layout.n_ineq - N, layout.n_ineq)
    )
    x0 = np.zeros(3)
    nominal = np.vstack([x0, rng.normal(size=(N, 3)) + np.array([1.5, 0.0, 0.0])])
    ctx = TermContext(x0, np.zeros((N, 2)), np.zeros(2), np.zeros(2))
    block = disc.rows(layout, slots)
    values, lower = block.entries.values.copy(), block.lower.copy()
    data = StepData(
        x0,
        nominal,
        np.zeros((N, 2)),
        np.zeros((N, 0, 2)),
        np.zeros((N, 0)),
        np.zeros((N, 2)),
        np.zeros(2),
        np.zeros(2),
    )
    disc.write_rows(layout, slots, data, values, lower, block.upper.copy())
    normals = np.stack([values[:N], values[N : 2 * N]], -1)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=-1), 1.0)
    assert np.all(values[2 * N :] == 1.0)  # slack coefficients
    margins = disc.margins(nominal, ctx)[:, 0]
    np.testing.assert_allclose(np.sum(normals * nominal[1:, :2], -1) - lower, margins, atol=1e-12)
    h = 1e-6
    for axis in range(2):
        d = np.zeros((N + 1, 3))
        d[1:, axis] = h
        fd = (disc.margins(nominal + d, ctx) - disc.margins(nominal - d, ctx))[:, 0] / (2 * h)
        np.testing.assert_allclose(fd, normals[:, axis], atol=1e-6)
    # every point of the half-space is outside the disc (convexity)
    pts = rng.normal(size=(2000, 2)) * 2 + disc.center
    for k in range(N):
        inside_half = pts @ normals[k] >= lower[k]
        assert np.all(np.linalg.norm(pts[inside_half] - disc.center, axis=-1) >= disc.radius - 1e-9)


def test_keepout_disc_is_one_file_the_planner_goes_around_it():
    """A term added in its own file: the planner keeps out of the disc; without it, not."""
    cfg = PlannerConfig(horizon=20)
    center, radius = np.array([2.0, 0.15]), 0.7
    paths = {}
    for name, terms in (("plain", ()), ("disc", (KeepOutDisc(center, radius),))):
        planner = Planner(cfg, terms=terms)
        x = np.zeros(3)
        path = [x[:2]]
        for _ in range(60):
            res = planner.plan(x, [4.5, 0.0])
            if terms:
                assert res.margins.names == ("people", "keepout")
                d = np.linalg.norm(res.states[1:, :2] - center, axis=-1) - radius
                np.testing.assert_allclose(res.margins["keepout"][:, 0], d, atol=1e-12)
                assert res.margins.shape == (20, 0)  # the array is the people's
                assert res.min_margin == pytest.approx(float(d.min()))
                assert "keepout" in res.costs
            x = Unicycle().step(x, res.control, cfg.dt)
            path.append(x[:2])
        paths[name] = np.array(path)
    dist = {k: np.linalg.norm(p - center, axis=-1).min() for k, p in paths.items()}
    assert dist["plain"] < radius - 0.3  # the straight path crosses the disc
    assert dist["disc"] >= radius - 1e-3  # with the term: around it
    assert np.linalg.norm(paths["disc"][-1] - [4.5, 0.0]) < 0.5  # and on to the goal


def test_named_margins_and_cost_breakdown():
    cfg = PlannerConfig()
    pred = corridor_prediction()
    res = Planner(cfg).plan(np.zeros(3), [6.0, 0.0], pred)
    np.testing.assert_array_equal(res.margins["people"], res.margins)
    assert res.margins.names == ("people",)
    assert isinstance(res.margins.min(), float) and res.margins.min() == res.min_margin
    costs = res.costs
    assert set(costs) == {"tracking", "terminal", "effort", "rate", "heading", "people"}
    cost_terms = sum(v for k, v in costs.items() if k != "people")
    assert cost_terms == pytest.approx(res.cost, rel=1e-12)
    assert costs["people"] == 0.0  # every margin >= 0: no penalty
    # pickling and deep copies keep the names
    for clone in (pickle.loads(pickle.dumps(res)), copy.deepcopy(res)):
        np.testing.assert_array_equal(clone.margins, res.margins)
        np.testing.assert_array_equal(clone.margins["people"], res.margins["people"])
        assert clone.costs == costs
    with pytest.raises(KeyError, match="static"):
        res.margins["static"]


def test_objective_rejects_duplicate_names():
    with pytest.raises(ValueError, match="tracking"):
        Objective([ReferenceTracking(1.0), ReferenceTracking(2.0)])


def test_builder_appends_extra_terms_after_the_default_layout(rng):
    """Extra terms add variables and rows at the end; the default part is unchanged."""
    base = QPBuilder(LAYOUT, Unicycle(), 0.1, CostWeights(), -np.ones(2), np.ones(2), np.ones(2))
    more = QPBuilder(
        LAYOUT,
        Unicycle(),
        0.1,
        CostWeights(),
        -np.ones(2),
        np.ones(2),
        np.ones(2),
        terms=[KeepOutDisc([1.0, 1.0], 0.5)],
    )
    _, data, _ = _random_problem(rng)
    a, b = base.build(data), more.build(data)
    n, m = a.n, a.C.shape[0]
    assert b.n == n + N and b.C.shape[0] == m + N
    np.testing.assert_array_equal(b.P.toarray()[:n, :n], a.P.toarray())
    np.testing.assert_array_equal(b.C.toarray()[:m, :n], a.C.toarray())
    np.testing.assert_array_equal(b.q[:n], a.q)
    assert b.constant == a.constant
    assert np.all(b.lb[n:] == 0.0)
