"""The residuals of a QP solution (one definition for the planner and the benchmark) and
the check every solution passes before the planner uses it."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp
from conftest import SOLVERS, corridor_prediction

from sqpnav import Planner, PlannerConfig
from sqpnav.qp import QPLayout, QuadraticProgram
from sqpnav.solvers import QPResult, SolveStatus, available_solvers, make_backend
from sqpnav.solvers.tolerances import PRESETS
from sqpnav.solvers.verification import (
    VERIFICATION_FACTOR,
    check_solution,
    group_residuals,
)

INSTALLED = [s for s in SOLVERS if s in available_solvers()]


def _planner_qp(obstacles: bool = True) -> QuadraticProgram:
    """The last QP of one seed-scene plan (N = 10, two people, rate rows)."""
    planner = Planner(PlannerConfig(horizon=10, a_max=1.0, alpha_max=2.0))
    res = planner.plan(
        np.zeros(3), [5.0, 0.0], corridor_prediction(horizon=10) if obstacles else None
    )
    assert res.qp is not None
    return res.qp


def _as_qpsolvers_solution(qp: QuadraticProgram, res: QPResult) -> qpsolvers.Solution:
    """``res`` in qpsolvers' conventions (G = [C_up; −C_lo], z_G = [y⁺; y⁻])."""
    up, lo = np.isfinite(qp.c_upper), np.isfinite(qp.c_lower)
    sol = qpsolvers.Solution(qp.to_qpsolvers())
    sol.found = True
    sol.x = res.z
    sol.y = res.y_eq
    sol.z = np.concatenate([np.maximum(res.y_ineq, 0.0)[up], np.maximum(-res.y_ineq, 0.0)[lo]])
    sol.z_box = res.y_box
    return sol


@pytest.mark.parametrize("solver", INSTALLED)
def test_residuals_are_those_of_qpsolvers_solution(solver):
    qp = _planner_qp()
    res = make_backend(solver, preset="high").solve(qp)
    assert res.status is SolveStatus.SOLVED
    ref = _as_qpsolvers_solution(qp, res)
    assert res.primal_residual(qp) == pytest.approx(ref.primal_residual(), rel=1e-9, abs=1e-14)
    assert res.dual_residual(qp) == pytest.approx(ref.dual_residual(), rel=1e-9, abs=1e-14)
    # qpsolvers' gap is NaN with infinite bounds (−inf·0): compare on the finite ones
    assert np.isnan(ref.duality_gap()) or res.duality_gap(qp) == pytest.approx(ref.duality_gap())
    assert res.is_optimal(qp, 1e-5)
    r = res.residuals(qp)
    assert r.primal <= 1e-5 * (1 + r.primal_scale) and r.dual <= 1e-5 * (1 + r.dual_scale)


def test_the_duality_gap_is_qpsolvers_on_a_qp_with_finite_bounds():
    # min ½‖z‖² − z0  s.t. z0 + z1 = 1, z0 − z1 ≤ 0.4, 0 ≤ z ≤ 1: z = (0.7, 0.3), y = 0.3
    qp = QuadraticProgram(
        P=sp.csc_matrix(np.eye(2)),
        q=np.array([-1.0, 0.0]),
        A=sp.csc_matrix(np.array([[1.0, 1.0]])),
        b=np.array([1.0]),
        C=sp.csc_matrix(np.array([[1.0, -1.0]])),
        c_lower=np.array([-np.inf]),
        c_upper=np.array([0.4]),
        lb=np.zeros(2),
        ub=np.ones(2),
        layout=QPLayout(1, 0, nx=1, nu=1, rate_rows=False),
    )
    exact = QPResult(
        np.array([0.7, 0.3]),
        SolveStatus.SOLVED,
        "x",
        y_eq=np.array([0.0]),
        y_ineq=np.array([0.3]),
        y_box=np.zeros(2),
    )
    assert exact.duality_gap(qp) == pytest.approx(0.0, abs=1e-15)
    assert exact.is_optimal(qp, 1e-12)
    rng = np.random.default_rng(3)
    for _ in range(20):  # perturbed pairs: the same gap and residuals as qpsolvers'
        off = QPResult(
            exact.z + rng.normal(0, 0.1, 2),
            SolveStatus.SOLVED,
            "x",
            y_eq=rng.normal(0, 0.3, 1),
            y_ineq=np.abs(rng.normal(0, 0.3, 1)),  # ≥ 0: the row has no lower side
            y_box=rng.normal(0, 0.3, 2),
        )
        ref = _as_qpsolvers_solution(qp, off)
        assert off.duality_gap(qp) == pytest.approx(ref.duality_gap(), rel=1e-12, abs=1e-15)
        assert off.primal_residual(qp) == pytest.approx(ref.primal_residual(), abs=1e-15)
        assert off.dual_residual(qp) == pytest.approx(ref.dual_residual(), abs=1e-15)
    # inaccurate is not optimal, as qpsolvers' found
    inaccurate = QPResult(
        exact.z, SolveStatus.SOLVED_INACCURATE, "x", exact.y_eq, exact.y_ineq, exact.y_box
    )
    assert not inaccurate.is_optimal(qp, 1e-3)


@pytest.mark.parametrize("solver", INSTALLED)
@pytest.mark.parametrize("preset", ["low", "default", "high"])
def test_every_backend_solution_passes_the_planner_check(solver, preset):
    qp = _planner_qp()
    res = make_backend(solver, preset=preset).solve(qp)
    assert res.status.ok
    tol = VERIFICATION_FACTOR * PRESETS[preset]
    assert res.verify(qp, tol) == ""
    worst = max(r / (1.0 + s) for r, s in group_residuals(qp, res.z).values())
    assert worst <= PRESETS[preset]  # the factor is margin, not needed on these QPs


def test_group_residuals_are_the_violations_of_each_row_group():
    qp = _planner_qp()
    z = make_backend("clarabel", preset="high").solve(qp).z
    L = qp.layout
    base = group_residuals(qp, z)
    assert all(r <= 1e-8 * (1 + s) for r, s in base.values())
    # a slack pushed below its bound 0 by 0.5: the bounds residual is exactly 0.5
    bad = z.copy()
    k = L.slack_col(1, 0)
    bad[k] = -0.5
    assert group_residuals(qp, bad)["bounds"][0] == pytest.approx(0.5)
    # a state off the dynamics by 0.2: that equality row is off by 0.2 (identity entry)
    bad = z.copy()
    bad[L.state_col(L.horizon, 2)] += 0.2  # the last heading appears only in its own row
    r = group_residuals(qp, bad)
    assert r["dynamics"][0] == pytest.approx(0.2, abs=1e-8)
    assert r["bounds"][0] == pytest.approx(base["bounds"][0])
    # the rate rows: the first control moved by Δ against u_prev changes its row by Δ
    bad = z.copy()
    i = L.control_col(0, 0)
    row = L.n_chance  # first rate row: u_0[0] − u_prev[0]
    Cz = qp.C @ z
    room = qp.c_upper[row] - Cz[row]
    bad[i] += room + 0.3
    assert group_residuals(qp, bad)["rate"][0] == pytest.approx(0.3, abs=1e-8)


def test_the_check_accepts_up_to_the_tolerance_and_rejects_beyond_it():
    qp = _planner_qp()
    z = make_backend("clarabel", preset="high").solve(qp).z
    tol = 1e-4
    L = qp.layout
    col = L.slack_col(L.horizon, L.capacity - 1)
    _, scale = group_residuals(qp, z)["bounds"]
    limit = tol * (1.0 + scale)
    for v, ok in ((0.5 * limit, True), (2.0 * limit, False)):
        bad = z.copy()
        bad[col] = -v  # slack below 0 by v; the chance row gets v more room
        bad_res = group_residuals(qp, bad)
        assert bad_res["bounds"][0] == pytest.approx(v)
        why = check_solution(qp, bad, tol)
        assert (why == "") is ok, why
        if not ok:
            assert why.startswith("bounds residual")


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (lambda z: None, "no solution"),
        (lambda z: z.tolist(), "type list"),
        (lambda z: z.astype(np.int64), "dtype int64"),
        (lambda z: z.astype(np.complex128), "dtype complex128"),
        (lambda z: z.astype(object), "dtype object"),
        (lambda z: z.astype(np.float32), "dtype float32"),
        (lambda z: z[:-1], "shape"),
        (lambda z: z.reshape(1, -1), "shape"),
        (lambda z: np.where(np.arange(z.size) == 7, np.nan, z), "non-finite"),
        (lambda z: np.where(np.arange(z.size) == 7, np.inf, z), "non-finite"),
        (lambda z: 5.0 * z, "residual"),
        (lambda z: z + 1e-3, "dynamics residual"),
        (lambda z: np.full(z.size, 1e6), "residual"),
        (lambda z: np.full(z.size, 1e200), "residual"),
        (lambda z: z + np.random.default_rng(0).normal(0.0, 0.1, z.size), "residual"),
    ],
)
def test_malformed_or_wrong_solutions_are_rejected_with_a_reason_and_no_warning(make, reason):
    qp = _planner_qp()
    z = make_backend("piqp").solve(qp).z
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        why = check_solution(qp, make(z), VERIFICATION_FACTOR * PRESETS["default"])
        rejected = QPResult(make(z), SolveStatus.SOLVED, "x")
        assert rejected.verify(qp, 1e-4) == why
    assert reason in why


def test_verify_names_a_failed_or_foreign_status():
    qp = _planner_qp(obstacles=False)
    z = make_backend("piqp").solve(qp).z
    assert QPResult(z, SolveStatus.SOLVED_INACCURATE, "x").verify(qp, 1e-4) == ""
    assert QPResult(z, SolveStatus.MAX_ITERATIONS, "x").verify(qp, 1e-4) == "status max_iterations"
    foreign = QPResult(z, "solved", "x")  # type: ignore[arg-type]
    assert "not a SolveStatus" in foreign.verify(qp, 1e-4)
