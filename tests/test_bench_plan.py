"""``sqpnav bench plan``: closed-loop planner timing (library functions and command line)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sqpnav.bench.plan import crossing_crowd, fit_exponent, run_plan_bench, time_closed_loop
from sqpnav.cli import main
from sqpnav.errors import ConfigError


def test_crossing_crowd_is_seeded_and_density_grows_the_box() -> None:
    a, b = crossing_crowd(12, seed=3), crossing_crowd(12, seed=3)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, crossing_crowd(12, seed=4))
    assert a.shape == (12, 4)
    assert np.all((a[:, 0] >= 1.5) & (a[:, 0] <= 6.0))
    sparse = crossing_crowd(40, seed=0, density=0.2)  # 40 / 0.2 / 5 = 40 m of box
    assert sparse[:, 0].max() > 6.0
    assert np.all(sparse[:, 0] <= 1.5 + 40.0)
    speeds = np.abs(a[:, 3])
    assert np.all((speeds >= 0.3) & (speeds <= 0.8))


def test_fit_exponent_recovers_a_power_law() -> None:
    rows = [{"N": n, "M": m, "t": 0.02 * (n * m) ** 1.5} for n in (10, 20) for m in (1, 4, 9)]
    assert fit_exponent(rows, "t") == pytest.approx(1.5, abs=1e-12)
    rows.append({"N": 25, "M": 0, "t": 5.0})  # M = 0 rows are left out
    assert fit_exponent(rows, "t") == pytest.approx(1.5, abs=1e-12)
    assert np.isnan(fit_exponent([{"N": 25, "M": 10, "t": 1.0}], "t"))


def test_closed_loop_accounts_for_every_step_and_solve() -> None:
    r = time_closed_loop(10, 4, steps=4, max_iterations=1, record=True)
    assert sum(r["statuses"].values()) == 4
    assert r["qps_per_step"] >= 1
    # the solver's time is part of the planning step's wall time
    assert 0.0 < r["solver_ms"] <= r["plan_ms"]
    assert r["overhead_ratio"] >= 1.0
    assert r["iterations_per_qp"] > 0
    assert len(r["calls"]) >= 4
    assert all(qp.layout.horizon == 10 for qp, _, _ in r["calls"])
    # the first step has no previous solution to warm-start from
    assert r["calls"][0][1] is None


def test_closed_loop_cpu_percentiles_of_the_steps(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import sqpnav.bench.plan as bench_plan

    # the loop reads the process CPU clock at the start and the end of every step
    durations = [0.004] * 9 + [0.020]  # [s]: one step five times the others
    readings = iter(t for i, d in enumerate(durations) for t in (float(i), i + d))
    monkeypatch.setattr(bench_plan.time, "process_time", lambda: next(readings))
    r = time_closed_loop(8, 2, steps=len(durations), max_iterations=1)
    ms = np.array(durations) * 1e3
    assert r["plan_cpu_ms"] == pytest.approx(np.median(ms))
    assert r["plan_cpu_p95_ms"] == pytest.approx(np.percentile(ms, 95))
    assert r["plan_cpu_p99_ms"] == pytest.approx(np.percentile(ms, 99))
    assert r["cpu_p95_over_median"] == pytest.approx(np.percentile(ms, 95) / np.median(ms))


def test_closed_loop_without_people() -> None:
    r = time_closed_loop(8, 0, steps=3, max_iterations=1)
    assert r["statuses"] == {"solved": 3}
    assert r["min_clearance"] == np.inf
    assert 6.0 < r["goal_distance"] < 7.0  # it drove toward the goal 7 m ahead


def test_clearance_is_the_smallest_gap_between_robot_and_person_discs() -> None:
    # one seeded person crossing the robot's way: the planner keeps its disc clear
    r = time_closed_loop(20, 1, steps=30, max_iterations=10, seed=0)
    assert np.isfinite(r["min_clearance"])
    assert r["min_clearance"] > 0.0
    assert r["goal_distance"] < 7.0


def test_run_plan_bench_rows_exponents_and_sampling_ratio() -> None:
    doc = run_plan_bench(
        ["piqp"], horizons=(8, 12), obstacles=(2,), modes=("rti",), steps=3, sampling=True
    )
    assert [(r["N"], r["M"], r["mode"]) for r in doc["rows"]] == [(8, 2, "rti"), (12, 2, "rti")]
    (e,) = doc["exponents"]
    assert np.isfinite(e["plan"]) and np.isfinite(e["solver_time"])
    assert [(s["N"], s["M"]) for s in doc["sampling"]] == [(8, 2), (12, 2)]
    for r, s in zip(doc["rows"], doc["sampling"], strict=True):
        assert r["sampling_ratio"] == pytest.approx(s["plan_ms"] / r["plan_ms"])


@pytest.mark.parametrize(
    ("kwargs", "field", "value"),
    [
        ({"solvers": ["nosuch"]}, "solver", "'nosuch'"),
        ({"horizons": (0,)}, "horizon", "0"),
        ({"obstacles": (-1,)}, "obstacles", "-1"),
        ({"modes": ("fast",)}, "mode", "'fast'"),
        ({"steps": 0}, "steps", "0"),
        ({"repeats": 0}, "repeats", "0"),
        ({"preset": "tight"}, "preset", "'tight'"),
        ({"density": -0.5}, "density", "-0.5"),
        ({"sqp": {"multistart_backoff": 8}}, "sqp must be an SQPSettings", "dict"),
    ],
)
def test_bad_arguments_name_the_field_and_value(kwargs: dict, field: str, value: str) -> None:
    args = {"solvers": ["piqp"], **kwargs}
    with pytest.raises(ConfigError) as err:
        run_plan_bench(**args)
    assert field in str(err.value) and value in str(err.value)


def test_command_line_json_file(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "plan.json"
    argv = ["--mode", "rti", "--horizon", "8", "--obstacles", "2,3", "--steps", "2"]
    assert main(["bench", "plan", *argv, "--json", str(path)]) == 0
    doc = json.loads(path.read_text())
    assert doc["command"].startswith("sqpnav bench plan --mode rti")
    assert [(r["N"], r["M"]) for r in doc["rows"]] == [(8, 2), (8, 3)]
    assert {"plan_ms", "solver_ms", "overhead_ratio", "statuses"} <= set(doc["rows"][0])
    assert "plan ms" in capsys.readouterr().out  # the table still goes to the terminal


def test_command_line_json_to_stdout_is_pure_json(capsys) -> None:  # type: ignore[no-untyped-def]
    argv = ["--mode", "sqp", "--horizon", "6", "--obstacles", "1", "--steps", "2", "--json", "-"]
    assert main(["bench", "plan", *argv]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["rows"][0]["mode"] == "sqp" and doc["rows"][0]["max_iterations"] == 10
    assert doc["exponents"][0]["plan"] is None  # one N·M: no exponent (strict JSON null)
    assert "plan ms" in captured.err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["--obstacles", "2,x"],
            "argument --obstacles: must be comma-separated integers in [0, 1000]",
        ),
        (["--horizon", "0"], "argument --horizon: must be comma-separated integers in [1, 1000]"),
        (
            ["--mode", "rti,fast"],
            "argument --mode: unknown mode 'fast'; available: rti, sqp",
        ),
        (["--solver", "nosuch"], "argument --solver: unknown or not installed solver 'nosuch'"),
        (["--steps", "0"], "argument --steps: must be an integer in [1, 1000000], got '0'"),
        (["--density", "-1"], "argument --density: must be a number in (0, 10], got '-1'"),
        (["--json", "/nonexistent-dir/x.json"], "directory '/nonexistent-dir' does not exist"),
    ],
)
def test_command_line_rejects_bad_values(argv, message, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["bench", "plan", *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert message in captured.err and captured.err.count("\n") == 1


def test_static_map_ab_rows_alternate_and_keep_off_the_walls(capsys) -> None:  # type: ignore[no-untyped-def]
    from sqpnav.bench.plan import bench_map
    from sqpnav.maps import ObstacleCells

    argv = ["--mode", "rti", "--horizon", "10", "--obstacles", "4", "--steps", "15"]
    assert main(["bench", "plan", *argv, "--static-map", "ab", "--json", "-"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    off, on = doc["rows"]
    assert (off["static_map"], on["static_map"]) == (False, True)
    assert "min_wall_clearance" in on and "min_wall_clearance" not in off
    assert on["min_wall_clearance"] >= 0.0  # the robot's disc never touched a wall
    assert off["plan_cpu_ms"] > 0 and on["plan_cpu_ms"] > 0
    assert "with / without the static map" in captured.err
    # the corridor's walls are 1.3 m off the way (an edge on a cell border marks the cells
    # on both sides: one cell nearer)
    cells = ObstacleCells(bench_map())
    assert 1.25 - 1e-9 <= float(cells.clearance([0.0, 0.0])) <= 1.3 + 1e-9


def test_overhead_ratio_counts_only_steps_that_ran_the_solver():
    from sqpnav.bench.plan import _overhead_ratio

    plan = np.array([4.0, 6.0, 9.0, 5.0])
    solver = np.array([2.0, 0.0, 3.0, 0.0])  # steps 1 and 3: every solve cut by the deadline
    assert _overhead_ratio(plan, solver) == pytest.approx(2.5)  # median of 2 and 3
    assert _overhead_ratio(plan, np.zeros(4)) is None


def test_travel_statistics_are_those_of_the_steps_before_arrival():
    from sqpnav.bench.plan import _overhead_ratio, _travel_stats

    plan = np.array([4.0, 6.0, 9.0, 5.0, 1.0, 1.0, 1.0])  # [ms]: at rest after step 4
    cpu = plan - 0.5
    solver = np.array([2.0, 3.0, 3.0, 2.5, 0.1, 0.1, 0.1])
    t = _travel_stats(plan, cpu, solver, arrival=4)
    assert (t["arrival_step"], t["travel_steps"]) == (4, 4)
    head = plan[:4]
    assert t["travel_p95_over_median"] == pytest.approx(np.percentile(head, 95) / np.median(head))
    assert t["travel_cpu_p95_over_median"] == pytest.approx(
        np.percentile(cpu[:4], 95) / np.median(cpu[:4])
    )
    assert t["travel_overhead_ratio"] == pytest.approx(_overhead_ratio(head, solver[:4]))
    # never arrived: every step travelled
    t = _travel_stats(plan, cpu, solver, arrival=None)
    assert t["travel_steps"] == 7
    assert t["travel_p95_over_median"] == pytest.approx(np.percentile(plan, 95) / np.median(plan))
    # arrived after one step: no spread to report
    t = _travel_stats(plan, cpu, solver, arrival=1)
    assert t["travel_p95_over_median"] is None and t["travel_overhead_ratio"] is None


def test_closed_loop_reports_when_the_robot_arrived() -> None:
    far = time_closed_loop(8, 0, steps=3, max_iterations=1)
    assert far["arrival_step"] is None and far["travel_steps"] == 3  # 7 m away after 0.3 s
    near = time_closed_loop(8, 0, steps=30, max_iterations=1, goal_distance=0.8)
    # 0.8 m at up to 1 m/s: within the robot radius (0.25 m by default) after a few steps
    assert near["arrival_step"] is not None and 1 <= near["arrival_step"] < 30
    assert near["travel_steps"] == near["arrival_step"]


def test_per_step_times_are_those_the_percentiles_are_taken_of() -> None:
    r = time_closed_loop(8, 2, steps=6, max_iterations=1, per_step=True)
    ps = r["per_step"]
    assert all(len(v) == 6 for v in ps.values())
    assert r["plan_ms"] == pytest.approx(np.median(ps["plan_ms"]))
    assert r["plan_p95_ms"] == pytest.approx(np.percentile(ps["plan_ms"], 95))
    assert r["solver_ms"] == pytest.approx(np.median(ps["solver_ms"]))
    assert sorted(ps["status"]) == sorted(k for k, n in r["statuses"].items() for _ in range(n))
    assert all(q >= 1 for q in ps["qps"]) and all(i >= 1 for i in ps["iterations"])
    assert ps["start_s"] == sorted(ps["start_s"])  # the steps in order
    assert "per_step" not in time_closed_loop(8, 2, steps=2, max_iterations=1)


def test_step_minimum_spread_takes_each_steps_fastest_run() -> None:
    from sqpnav.bench.plan import step_minimum_spread

    work = {"qps": [1] * 20, "iterations": [9] * 20, "status": ["solved"] * 20}
    base = np.full(20, 2.0)
    base[3] = 3.0  # one step with more work in every run
    slow_a, slow_b = base.copy(), base.copy()
    slow_a[[5, 6]] = 6.0  # the machine slowed two steps of run a, two others of run b
    slow_b[[10, 11]] = 6.0
    runs = [
        {**work, "plan_ms": list(slow_a), "cpu_ms": list(slow_a)},
        {**work, "plan_ms": list(slow_b), "cpu_ms": list(base)},
    ]
    out = step_minimum_spread(runs)
    expect = np.percentile(base, 95) / np.median(base)
    assert out["step_min_p95_over_median"] == pytest.approx(expect)
    assert out["step_min_cpu_p95_over_median"] == pytest.approx(expect)
    assert np.percentile(slow_a, 95) / np.median(slow_a) > expect  # each run alone: worse
    assert out["same_work"] is True
    runs[1] = {**runs[1], "iterations": [9] * 19 + [10]}
    assert step_minimum_spread(runs)["same_work"] is False
    assert step_minimum_spread(runs[:1]) == {
        "step_min_p95_over_median": None,
        "step_min_cpu_p95_over_median": None,
        "same_work": None,
    }


def test_repeated_runs_do_the_same_work_and_report_the_step_minimum(capsys) -> None:  # type: ignore[no-untyped-def]
    doc = run_plan_bench(
        ["piqp"], horizons=(8,), obstacles=(3,), modes=("rti",), steps=5, repeats=2
    )
    (row,) = doc["rows"]
    assert row["same_work"] is True  # deterministic plans: the same QPs and iterations
    assert row["step_min_p95_over_median"] >= 1.0
    assert "per_step" not in row
    runs = row["p95_over_median_runs"]
    assert len(runs) == 2 and row["p95_over_median"] in runs  # the median run's is one of them
    one = run_plan_bench(["piqp"], horizons=(8,), obstacles=(3,), modes=("rti",), steps=3)
    assert one["rows"][0]["step_min_p95_over_median"] is None
    main(["bench", "plan", "--solver", "piqp", "--mode", "rti", "--horizon", "8",
          "--obstacles", "3", "--steps", "4", "--repeats", "2", "--no-progress"])  # fmt: skip
    assert "fastest of 2 runs" in capsys.readouterr().out
