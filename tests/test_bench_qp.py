"""``sqpnav bench qp``: JSON schema on a tiny run, metric math, resume logic."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.sparse as sp

from sqpnav.bench.metrics import shifted_geometric_mean
from sqpnav.bench.problems import current_problem_name, export_npz, problem_set
from sqpnav.bench.runner import load_results, run_benchmark, save_results, summarize
from sqpnav.cli import bench_qp as cli
from sqpnav.errors import ConfigError
from sqpnav.qp import QPLayout, QuadraticProgram
from sqpnav.solvers.status import QPResult, SolveStatus


def test_shifted_geometric_mean_known_numbers():
    # exp(mean(log([2, 8]))) = 4; with shift 1: exp(mean(log([3, 9]))) − 1 = sqrt(27) − 1
    assert shifted_geometric_mean([2.0, 8.0], 0.0) == pytest.approx(4.0)
    assert shifted_geometric_mean([2.0, 8.0], 1.0) == pytest.approx(math.sqrt(27.0) - 1.0)
    assert shifted_geometric_mean([5.0, 5.0, 5.0], 10.0) == pytest.approx(5.0)
    assert math.isnan(shifted_geometric_mean([], 1.0))


def _tiny_qp() -> QuadraticProgram:
    """min ½(z0² + z1²) − z0 s.t. z0 + z1 = 1, 0.2 ≤ z0 − z1 ≤ 0.4, 0 ≤ z1 ≤ 1."""
    layout = QPLayout(1, 0, nx=1, nu=1, rate_rows=False)
    return QuadraticProgram(
        P=sp.csc_matrix(np.eye(2)),
        q=np.array([-1.0, 0.0]),
        A=sp.csc_matrix(np.array([[1.0, 1.0]])),
        b=np.array([1.0]),
        C=sp.csc_matrix(np.array([[1.0, -1.0]])),
        c_lower=np.array([0.2]),
        c_upper=np.array([0.4]),
        lb=np.array([-np.inf, 0.0]),
        ub=np.array([np.inf, 1.0]),
        layout=layout,
    )


def test_residuals_on_a_known_qp():
    qp = _tiny_qp()
    # optimum: unconstrained in the line z0 + z1 = 1 is z0 = 1 (z1 = 0): C z = 1 > 0.4, so
    # z0 − z1 = 0.4 → z = (0.7, 0.3). Stationarity: (0.7 − 1, 0.3) + y_eq(1, 1) + y(1, −1) = 0
    # → y_eq = 0, y = 0.3 (upper side active).
    z = np.array([0.7, 0.3])
    exact = QPResult(
        z, SolveStatus.SOLVED, "x", y_eq=np.array([0.0]), y_ineq=np.array([0.3]), y_box=np.zeros(2)
    )
    r = exact.residuals(qp)
    assert r.primal == pytest.approx(0.0, abs=1e-15)
    assert r.dual == pytest.approx(0.0, abs=1e-15)
    assert r.gap == pytest.approx(0.0, abs=1e-15)
    off = QPResult(
        np.array([0.8, 0.3]),
        SolveStatus.SOLVED,
        "x",
        y_eq=np.array([0.0]),
        y_ineq=np.array([0.3]),
        y_box=np.zeros(2),
    )
    r2 = off.residuals(qp)
    assert r2.primal == pytest.approx(0.1)  # |z0 + z1 − 1| = 0.1 (and C z − 0.4 = 0.1)
    assert r2.dual == pytest.approx(0.1)  # stationarity off by 0.1 in z0
    # a multiplier on the infinite side (upper bound of z0) counts as dual infeasibility
    bad = QPResult(
        z,
        SolveStatus.SOLVED,
        "x",
        y_eq=np.array([0.0]),
        y_ineq=np.array([0.3]),
        y_box=np.array([0.5, 0.0]),
    )
    assert bad.residuals(qp).dual >= 0.5
    assert math.isinf(QPResult(None, SolveStatus.UNKNOWN, "x").residuals(qp).primal)


def test_problem_set_is_deterministic_and_exports(tmp_path):
    a = problem_set(quick=True, names=["step-N10"])
    b = problem_set(quick=True, names=["step-N10"])
    assert [p.name for p in a] == [p.name for p in b] and a
    np.testing.assert_array_equal(a[0].qp.A.data, b[0].qp.A.data)
    path = export_npz(a[0], tmp_path)
    data = np.load(path)
    P = sp.csc_matrix((data["P_data"], data["P_indices"], data["P_indptr"]), shape=data["shape_P"])
    assert abs(P - a[0].qp.P).max() == 0
    names = [p.name for p in problem_set(quick=True)]
    assert any(n.endswith("/warm") for n in names) and any("near" in n for n in names)


def test_problem_set_limit_keeps_the_first_problems_and_is_validated():
    every = [p.name for p in problem_set(quick=True, names=["step-N10"])]
    assert [p.name for p in problem_set(quick=True, names=["step-N10"], limit=2)] == every[:2]
    for bad in (0, -1, True, 1.5):
        with pytest.raises(ConfigError, match=r"limit must be an integer >= 1 or None, got"):
            problem_set(quick=True, limit=bad)


def test_json_schema_and_resume(tmp_path, monkeypatch):
    out = tmp_path / "out.json"
    argv = [
        "qp",
        "--quick",
        "--problems",
        "step-N10",
        "--problems",
        "q003/warm",
        "--solver",
        "osqp",
        "--solver",
        "clarabel",
        "--json",
        str(out),
        "--csv",
        str(tmp_path / "o.csv"),
        "--report",
        str(tmp_path / "r.md"),
        "--plot",
        str(tmp_path / "p.png"),
        "--no-cross-check",
    ]
    assert cli.main(argv) == 0
    doc = json.loads(out.read_text())
    need = {
        "problem",
        "solver",
        "preset",
        "found",
        "success",
        "runtime_ms",
        "primal_residual",
        "dual_residual",
        "duality_gap",
        "objective_error",
    }
    assert doc["results"] and all(need <= set(r) for r in doc["results"])
    sneed = {"solver", "preset", "success_rate", "median_ms", "p95_ms", "shifted_geomean_ms"}
    assert doc["summary"] and all(sneed <= set(s) for s in doc["summary"])
    assert {r["solver"] for r in doc["results"]} == {"osqp", "clarabel"}
    assert all(r["success"] for r in doc["results"])
    report = (tmp_path / "r.md").read_text()
    assert (tmp_path / "p.png").stat().st_size > 0 and "| solver |" in report
    # the report names the command that produced it
    assert "Command: `sqpnav bench qp --quick --problems step-N10" in report

    # resume: nothing is solved again unless --rerun
    calls = []
    from sqpnav.bench import runner

    orig = runner.make_bench_backend

    def counting(*a, **k):
        backend = orig(*a, **k)
        solve = backend.solve

        def s(qp, warm=None):
            calls.append(1)
            return solve(qp, warm)

        backend.solve = s
        return backend

    monkeypatch.setattr(runner, "make_bench_backend", counting)
    assert cli.main(argv) == 0
    assert calls == []
    assert len(json.loads(out.read_text())["results"]) == len(doc["results"])
    assert cli.main([*argv, "--rerun"]) == 0
    assert len(calls) == len(doc["results"])


def test_summary_rates_and_time_limit_penalty():
    rows = [
        {
            "solver": "s",
            "preset": "default",
            "success": True,
            "correct": True,
            "runtime_ms": 1.0,
            "iterations": 3,
        },
        {
            "solver": "s",
            "preset": "default",
            "success": False,
            "correct": False,
            "runtime_ms": 2.0,
            "iterations": 9,
        },
    ]
    (s,) = summarize(rows, time_limit=0.01)
    assert s["success_rate"] == 0.5 and s["correct_rate"] == 1.0
    assert s["median_ms"] == 1.0
    assert s["shifted_geomean_ms"] == pytest.approx(math.sqrt(2.0 * 11.0) - 1.0)


def test_run_benchmark_reuses_previous_references():
    probs = problem_set(quick=True, names=["step-N10"])
    doc = run_benchmark(probs, ["clarabel"], ["low"], cross_check=False)
    assert set(doc["references"]) == {p.name for p in probs}
    again = run_benchmark(probs, ["clarabel"], ["low"], previous=doc, cross_check=False)
    assert again["results"] == doc["results"]


def test_a_results_file_with_old_problem_names_resumes_under_the_new_names(tmp_path, monkeypatch):
    probs = problem_set(quick=True, names=["cl-corridor"])
    assert probs and all(p.name.startswith("cl-corridor-N25-M2-s0-q") for p in probs)
    doc = run_benchmark(probs, ["clarabel"], ["low"], cross_check=False)
    # the same document as a results file written before the rename spelt it
    old = json.loads(json.dumps(doc))
    for r in old["results"]:
        r["problem"] = r["problem"].replace("cl-corridor-", "cl-seed-")
    old["references"] = {
        k.replace("cl-corridor-", "cl-seed-"): v for k, v in old["references"].items()
    }
    assert all(r["problem"].startswith("cl-seed-") for r in old["results"])
    save_results(old, tmp_path / "old.json")
    loaded = load_results(tmp_path / "old.json")
    assert {r["problem"] for r in loaded["results"]} == {p.name for p in probs}
    assert set(loaded["references"]) == {p.name for p in probs}
    # resuming solves nothing again: every row is found under its current name
    from sqpnav.bench import runner

    def refuse(*a, **k):
        raise AssertionError("a row was solved again")

    monkeypatch.setattr(runner, "reference_objective", refuse)
    again = run_benchmark(probs, ["clarabel"], ["low"], previous=loaded, cross_check=False)
    assert len(again["results"]) == len(doc["results"])
    assert {r["problem"] for r in again["results"]} == {p.name for p in probs}
    # names that were never renamed are read as they are
    assert current_problem_name("step-N10-M2-iso-d1-s0") == "step-N10-M2-iso-d1-s0"
    assert current_problem_name("cl-seed-N25-M2-s0/warm") == "cl-corridor-N25-M2-s0/warm"


def test_load_missing_file(tmp_path):
    assert load_results(tmp_path / "nope.json") == {}


def test_report_names_the_command_from_the_sqpnav_entry_point(tmp_path):
    from sqpnav.cli import main

    report = tmp_path / "r.md"
    argv = ["bench", "qp", "--quick", "--problems", "step-N10-M2", "--solver", "piqp"]
    assert main([*argv, "--report", str(report), "--no-cross-check"]) == 0
    assert f"Command: `sqpnav {' '.join(argv)} --report {report} --no-cross-check`" in (
        report.read_text()
    )


def test_warm_vs_cold_pairs_the_same_closed_loop_qps():
    """The warm/cold table is the medians over paired cl-*/cold and cl-*/warm rows."""
    from sqpnav.bench.report import markdown_report
    from sqpnav.bench.runner import warm_vs_cold

    def row(problem, start, it, ms, ok=True):
        return dict(
            problem=problem,
            start=start,
            solver="osqp",
            preset="default",
            iterations=it,
            runtime_ms=ms,
            success=ok,
        )

    rows = [
        row("cl-a-q001/cold", "cold", 300, 3.0),
        row("cl-a-q001/warm", "warm", 100, 1.0),
        row("cl-a-q002/cold", "cold", 500, 5.0),
        row("cl-a-q002/warm", "warm", 50, 0.5),
        row("cl-a-q003/cold", "cold", 900, 9.0),
        row("cl-a-q003/warm", "warm", 10, 0.1, False),
        row("cl-a-q004/cold", "cold", 700, 7.0),  # no warm twin: not a pair
        row("step-N10", None, 20, 0.2),  # single steps are not paired
    ]
    (w,) = warm_vs_cold(rows)
    assert w["pairs"] == 3
    assert w["success_rate_cold"] == 1.0 and w["success_rate_warm"] == pytest.approx(2 / 3)
    # medians over the two pairs where both succeeded
    assert w["median_iterations_cold"] == 400 and w["median_iterations_warm"] == 75
    assert w["median_ms_cold"] == 4.0 and w["median_ms_warm"] == 0.75
    report = markdown_report({"results": [], "summary": [], "warm_vs_cold": [w]})
    assert "| osqp | default | 3 | 100.0% / 66.7% | 400 / 75 | 4 / 0.75 |" in report


def test_warm_start_lowers_session_iterations_in_the_quick_benchmark(tmp_path):
    out = tmp_path / "wc.json"
    argv = ["qp", "--quick", "--problems", "cl-", "--solver", "osqp", "--solver", "proxqp"]
    assert cli.main([*argv, "--json", str(out), "--no-cross-check"]) == 0
    doc = json.loads(out.read_text())
    wc = {w["solver"]: w for w in doc["warm_vs_cold"]}
    for solver in ("osqp", "proxqp"):
        assert wc[solver]["pairs"] > 0
        assert wc[solver]["median_iterations_warm"] < wc[solver]["median_iterations_cold"]
