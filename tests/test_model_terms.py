"""The model's limits as QP terms: state bounds, control polygon, and the heading term.

Each term's rows are checked as exact linear maps of the variables (against
the state and control entries they name, for random ``z``), their bounds
against :class:`~sqpnav.models.ModelLimits` (including the per-stage
relaxation from a measured state outside the bounds), and the assembled QPs
of the planner against the closed forms of the limits.
"""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav.config import PlannerConfig
from sqpnav.models import AccelerationUnicycle, Holonomic, RotateThenMoveUnicycle, Unicycle
from sqpnav.planner import Planner, PlanStatus
from sqpnav.qp import QPBuilder, QPLayout, StepData
from sqpnav.qp.builder import model_terms
from sqpnav.solvers import make_backend
from sqpnav.terms import ControlPolygon, StateBounds

N, DT = 8, 0.25


def _config(**kw):
    base = dict(horizon=N, dt=DT, v_bounds=(0.0, 1.0), w_bounds=(-1.5, 1.5), a_max=2.0)
    base.update(kw)
    return PlannerConfig(**base)


def _builder(model, cfg):
    lim = model.limits(cfg)
    layout = QPLayout(N, 1, nx=model.nx, nu=model.nu, rate_rows=lim.has_rate)
    return QPBuilder(
        layout, model, DT, cfg.weights, lim.u_lower, lim.u_upper, lim.rate, limits=lim
    ), lim


def _data(model, x0, rng):
    U = rng.uniform(-0.3, 0.3, size=(N, 2))
    X = model.rollout(x0, U, DT)
    return StepData(
        x0,
        X,
        U,
        np.zeros((N, 0, 2)),
        np.zeros((N, 0)),
        np.broadcast_to([3.0, 0.0], (N, 2)),
        np.array([3.0, 0.0]),
        np.zeros(2),
        0.0,
    )


def _term_rows(builder, qp, cls):
    (i,) = [i for i, t in enumerate(builder.terms) if isinstance(t, cls)]
    rows = builder._slots[i].rows
    return qp.C.tocsr()[rows], qp.c_lower[rows], qp.c_upper[rows]


def test_velocity_unicycles_get_no_model_terms_and_keep_the_heading_term():
    for model in (Unicycle(), RotateThenMoveUnicycle()):
        builder, lim = _builder(model, _config())
        names = [t.name for t in builder.terms]
        assert "heading" in names
        assert not {"state_bounds", "control_polygon"} & set(names)
        assert builder.layout.extra_rows == 0 and model_terms(model, lim, DT) == ()


def test_holonomic_polygon_rows_are_g_u_and_there_is_no_heading_term(rng):
    model = Holonomic()
    builder, lim = _builder(model, _config())
    assert "heading" not in [t.name for t in builder.terms]
    qp = builder.build(_data(model, np.zeros(2), rng))
    C, lo, hi = _term_rows(builder, qp, ControlPolygon)
    z = rng.normal(size=builder.layout.n_variables)
    _, U, _ = builder.layout.split(z)
    np.testing.assert_allclose(C @ z, (U @ lim.polygon_normals.T).ravel(), rtol=1e-14)
    np.testing.assert_array_equal(hi, np.tile(lim.polygon_offsets, N))
    assert np.all(lo == -np.inf)
    # the speed polygon is inscribed: every vertex on the disc ‖u‖ = v_max, the QP's
    # optimum toward a far goal reaches the disc's 98 % (16-gon) but never leaves it
    res = make_backend("osqp", "auto", "high").solve(qp)
    assert res.usable
    speeds = np.linalg.norm(builder.layout.split(res.z)[1], axis=1)
    assert speeds.max() <= 1.0 + 1e-6 and speeds.max() >= np.cos(np.pi / 16) - 1e-3


def test_acceleration_state_bounds_rows_and_their_relaxation(rng):
    model = AccelerationUnicycle()
    cfg = _config(alpha_max=4.0)
    builder, lim = _builder(model, cfg)
    assert "heading" in [t.name for t in builder.terms]
    np.testing.assert_array_equal(lim.x_upper[3:], [1.0, 1.5])  # v_max, ω_max
    x0 = np.array([0.0, 0.0, 0.1, 0.4, 0.0])
    qp = builder.build(_data(model, x0, rng))
    C, lo, hi = _term_rows(builder, qp, StateBounds)
    z = rng.normal(size=builder.layout.n_variables)
    X, _, _ = builder.layout.split(z)
    np.testing.assert_allclose(C @ z, X[:, 3:5].ravel(), rtol=1e-14)
    np.testing.assert_array_equal(lo, np.tile([0.0, -1.5], N))
    np.testing.assert_array_equal(hi, np.tile([1.0, 1.5], N))

    # measured v = 1.8 m/s above v_max = 1: stage k may keep v ≤ 1.8 − k·dt·a_max
    # until that reaches 1 (after 2 stages), no further
    fast = np.array([0.0, 0.0, 0.0, 1.8, 0.0])
    qp = builder.build(_data(model, fast, rng))
    _, lo, hi = _term_rows(builder, qp, StateBounds)
    k = np.arange(1, N + 1)
    np.testing.assert_allclose(hi.reshape(N, 2)[:, 0], np.maximum(1.0, 1.8 - k * DT * 2.0))
    np.testing.assert_array_equal(lo.reshape(N, 2)[:, 0], 0.0)
    res = make_backend("osqp", "auto", "high").solve(qp)
    assert res.usable, res.status  # feasible although x0 is outside the bounds
    v = builder.layout.split(res.z)[0][:, 3]
    assert np.all(v <= np.maximum(1.0, 1.8 - k * DT * 2.0) + 1e-5)
    # the builder's own templates are unchanged by the relaxation (next QP: original)
    qp = builder.build(_data(model, x0, rng))
    np.testing.assert_array_equal(_term_rows(builder, qp, StateBounds)[2], np.tile([1.0, 1.5], N))


@pytest.mark.parametrize("model", [Holonomic(), AccelerationUnicycle()], ids=lambda m: m.name)
def test_planner_results_meet_the_model_terms(model):
    cfg = _config(alpha_max=4.0)
    planner = Planner(cfg, model=model)
    x = np.zeros(model.nx)
    for _ in range(6):
        res = planner.plan(x, [5.0, 1.0])
        assert res.status is PlanStatus.SOLVED, res.status
        lim = planner._limits.limits
        if lim.n_polygon:
            assert np.all(res.controls @ lim.polygon_normals.T <= lim.polygon_offsets + 1e-9)
        lo, hi = lim.stage_state_bounds(x, N, DT, model.integrators)
        assert np.all(res.states[1:] >= lo - 1e-9) and np.all(res.states[1:] <= hi + 1e-9)
        x = res.states[1]
