"""Sweeps: determinism, Dask LocalCluster == process pool, CLI handlers and JSON schema."""

from __future__ import annotations

import argparse
import json
import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from sqpnav.cli.sim import register_crowd, register_render
from sqpnav.sim.runner import TIMING_FIELDS, make_tasks, public_rows, run_sweep, summarize
from sqpnav.sim.scenarios import get_scenario
from sqpnav.sim.world import run_episode

pytest.importorskip("pyrvo")


def _strip(rows):
    return [
        {k: v for k, v in r.items() if k not in TIMING_FIELDS and not k.startswith("_")}
        for r in rows
    ]


def _tiny_tasks():
    scenarios = [get_scenario("circle_crossing"), get_scenario("corridor", time_limit=3.0)]
    return make_tasks(scenarios, ["orca", "sampling", "straight"], 2)


def test_episodes_are_deterministic():
    sc = get_scenario("corridor", time_limit=3.0)
    from sqpnav.sim.planners import make_policy

    a = run_episode(sc, 1, make_policy("sampling", sc))
    b = run_episode(sc, 1, make_policy("sampling", sc))
    np.testing.assert_array_equal(a.robot_states, b.robot_states)
    np.testing.assert_array_equal(a.human_positions, b.human_positions)


def test_dask_local_cluster_equals_process_pool():
    distributed = pytest.importorskip("distributed")
    tasks = _tiny_tasks()
    with ProcessPoolExecutor(max_workers=2) as pool:
        ref = run_sweep(tasks, executor=pool, chunk_size=2)
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        got = run_sweep(tasks, executor=client.get_executor(), chunk_size=3)
    serial = run_sweep(tasks, workers=1)
    assert len(ref) == len(tasks)
    assert _strip(got) == _strip(ref) == _strip(serial)
    assert [r["episode"] for r in ref] == [t.index for t in tasks]


def _parser():
    p = argparse.ArgumentParser("sqpnav")
    sub = p.add_subparsers()
    bench = sub.add_parser("bench").add_subparsers()
    register_crowd(bench)
    register_render(sub)
    return p


SUMMARY_KEYS = {
    "planner",
    "scenario",
    "humans",
    "episodes",
    "success",
    "collision",
    "timeout",
    "nav_time",
    "success_ci",
    "collision_ci",
    "timeout_ci",
    "nav_time_ci",
    "path_length",
    "spl",
    "min_distance",
    "danger_frequency",
    "intrusion_time",
    "jerk",
    "plan_ms_median",
    "plan_ms_p95",
    "plan_ms_max",
    "plan_cpu_ms_median",
    "plan_cpu_ms_p95",
    "plan_cpu_ms_max",
    "solver_failures",
    "fallbacks",
}
EPISODE_KEYS = {
    "planner",
    "scenario",
    "humans",
    "episode",
    "seed",
    "outcome",
    "success",
    "collision",
    "timeout",
    "nav_time",
    "path_length",
    "spl",
    "min_distance",
    "danger_frequency",
    "intrusion_time",
    "jerk",
    "plan_ms_median",
    "plan_ms_p95",
    "plan_ms_max",
    "plan_cpu_ms_median",
    "plan_cpu_ms_p95",
    "plan_cpu_ms_max",
    "solver_failures",
    "fallbacks",
}


def test_cli_crowd_json_schema(tmp_path, capsys):
    out = tmp_path / "out.json"
    csv_out = tmp_path / "out.csv"
    args = _parser().parse_args(
        [
            "bench",
            "crowd",
            "--scenario",
            "circle_crossing",
            "--humans",
            "5",
            "--episodes",
            "2",
            "--planner",
            "orca,straight",
            "--json",
            str(out),
            "--csv",
            str(csv_out),
            "--workers",
            "1",
            "--no-progress",
        ]
    )
    assert args.func(args) == 0
    rep = json.loads(out.read_text())
    assert set(rep) >= {"summary", "episodes"}
    assert [s["planner"] for s in rep["summary"]] == ["orca", "straight"]
    for s in rep["summary"]:
        assert SUMMARY_KEYS <= set(s)
        assert s["episodes"] == 2 and s["humans"] == 5 and s["scenario"] == "circle_crossing"
        assert s["success"] + s["collision"] + s["timeout"] == pytest.approx(1.0)
        assert len(s["success_ci"]) == 2
    assert len(rep["episodes"]) == 4
    for e in rep["episodes"]:
        assert EPISODE_KEYS <= set(e)
        assert e["outcome"] in ("success", "collision", "timeout")
    assert [e["seed"] for e in rep["episodes"][:2]] == [1000, 1001]
    assert len(csv_out.read_text().splitlines()) == 5
    assert "crowd benchmark" in capsys.readouterr().out


def test_cli_unknown_planner_lists_available(capsys):
    args = _parser().parse_args(
        [
            "bench",
            "crowd",
            "--episodes",
            "1",
            "--planner",
            "warp,orca",
            "--workers",
            "1",
            "--no-progress",
        ]
    )
    assert args.func(args) == 2
    err = capsys.readouterr().err
    assert "warp" in err and "available planners:" in err and "orca" in err


def test_cli_render_gif_and_metrics_plot(tmp_path):
    gif = tmp_path / "ep.gif"
    args = _parser().parse_args(
        [
            "render",
            "--scenario",
            "circle_crossing",
            "--seed",
            "0",
            "--planner",
            "straight",
            "--out",
            str(gif),
        ]
    )
    assert args.func(args) == 0
    assert gif.stat().st_size > 0
    rows = run_sweep(
        make_tasks([get_scenario("circle_crossing")], ["orca", "straight"], 3), workers=1
    )
    rep = tmp_path / "r.json"
    rep.write_text(json.dumps({"summary": summarize(rows), "episodes": public_rows(rows)}))
    png = tmp_path / "m.png"
    args = _parser().parse_args(["render", "--metrics", str(rep), "--out", str(png)])
    assert args.func(args) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_render_with_plan_and_prediction(tmp_path):
    from dataclasses import replace

    from sqpnav.sim.planners import make_policy
    from sqpnav.sim.render import render_episode

    sc = get_scenario("corridor", time_limit=0.5)
    log = run_episode(sc, 0, make_policy("sampling", sc), record_decisions=True)
    assert log.decisions[0].planned_states is not None and log.decisions[0].prediction is not None
    log = replace(log, robot_states=log.robot_states[:4], human_positions=log.human_positions[:4])
    out = render_episode(log, tmp_path / "plan.gif")
    assert out.stat().st_size > 0


def test_cli_scheduler_option_runs_on_dask(tmp_path):
    distributed = pytest.importorskip("distributed")
    out_dask = tmp_path / "dask.json"
    out_pool = tmp_path / "pool.json"
    common = ["bench", "crowd", "--episodes", "3", "--planner", "orca", "--no-progress"]
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        args = _parser().parse_args(
            [*common, "--scheduler", cluster.scheduler_address, "--json", str(out_dask)]
        )
        assert args.func(args) == 0
    args = _parser().parse_args([*common, "--workers", "2", "--json", str(out_pool)])
    assert args.func(args) == 0
    a = json.loads(out_dask.read_text())["episodes"]
    b = json.loads(out_pool.read_text())["episodes"]
    assert _strip(a) == _strip(b)


def test_step_times_round_trip_through_a_saved_report():
    from sqpnav.sim.runner import restore_step_times, step_times

    rows = [
        {"_plan_ms": [1.0, math.nan], "_plan_cpu_ms": [0.5, 0.25]},
        {"_plan_ms": [2.0], "_plan_cpu_ms": [math.inf]},
    ]
    saved = json.loads(json.dumps(step_times(rows)))  # strict JSON: no NaN literals
    assert saved == {"plan_ms": [[1.0, None], [2.0]], "plan_cpu_ms": [[0.5, 0.25], [None]]}
    back: list[dict] = [{}, {}]
    restore_step_times(back, saved)
    assert back[0]["_plan_ms"][0] == 1.0 and math.isnan(back[0]["_plan_ms"][1])
    assert back[0]["_plan_cpu_ms"] == [0.5, 0.25] and math.isnan(back[1]["_plan_cpu_ms"][0])
    # a report written before the CPU time was recorded: the rows get no CPU times
    old: list[dict] = [{}, {}]
    restore_step_times(old, {"plan_ms": saved["plan_ms"]})
    assert all("_plan_cpu_ms" not in r for r in old) and old[1]["_plan_ms"] == [2.0]
