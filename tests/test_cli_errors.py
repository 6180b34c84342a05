"""The ``sqpnav`` command line: bad values fail early and clearly, JSON output is clean.

Every bad value must give exit code 2 and one line on stderr that names the
option and the value, with no traceback and nothing on stdout, before any
solver runs; valid tiny runs must print strict JSON with the documented keys
(on stdout with ``--json -``, the tables then going to stderr).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from sqpnav.cli import main

pytest.importorskip("rich")


def _strict_json(text: str):
    def reject(token: str):
        raise ValueError(f"non-standard JSON constant {token}")

    return json.loads(text, parse_constant=reject)


def _paths(tmp_path: Path) -> dict[str, str]:
    afile = tmp_path / "afile"
    afile.write_text("not a directory\n")
    return {
        "missing": str(tmp_path / "no_such_dir" / "out.json"),
        "under_file": str(afile / "out.json"),
        "txt": str(tmp_path / "episode.txt"),
        "nofile": str(tmp_path / "absent.json"),
    }


TINY_CROWD = ["bench", "crowd", "--episodes", "1", "--planner", "straight", "--workers", "1"]
TINY_GUARANTEE = ["bench", "guarantee", "--episodes", "1", "--humans", "1", "--samples", "20"]
TINY_QP = ["bench", "qp", "--quick", "--problems", "step-N10-M2", "--solver", "piqp"]

# (argv, option, value the message must quote)
BAD = [
    (["demo", "--max-steps", "0"], "--max-steps", "'0'"),
    (["demo", "--max-steps", "-3"], "--max-steps", "'-3'"),
    (["demo", "--horizon", "0"], "--horizon", "'0'"),
    (["demo", "--max-iterations", "0"], "--max-iterations", "'0'"),
    (["demo", "--delta", "0"], "--delta", "'0'"),
    (["demo", "--delta", "1.5"], "--delta", "'1.5'"),
    (["demo", "--delta", "nan"], "--delta", "'nan'"),
    (["demo", "--q-pos", "-1"], "--q-pos", "'-1'"),
    (["demo", "--solver", "nosuch"], "--solver", "'nosuch'"),
    (["demo", "--json", "{missing}"], "--json", "{missing}"),
    (["demo", "--plot", "{under_file}"], "--plot", "{under_file}"),
    (["bench", "qp", "list", "--limit", "0"], "--limit", "'0'"),
    (["bench", "qp", "--limit", "-1"], "--limit", "'-1'"),
    (["bench", "qp", "--solver", "nosuch"], "--solver", "'nosuch'"),
    (["bench", "qp", "--solver", "piqp,,osqp"], "--solver", "'piqp,,osqp'"),
    (["bench", "qp", "--preset", "nosuch"], "--preset", "'nosuch'"),
    (["bench", "qp", "--time-limit", "-1"], "--time-limit", "'-1'"),
    (["bench", "qp", "--time-limit", "0"], "--time-limit", "'0'"),
    (["bench", "qp", "--quick", "--problems", "nosuchproblem"], "--problems", "'nosuchproblem'"),
    (["bench", "qp", "--json", "{missing}"], "--json", "{missing}"),
    (["bench", "qp", "--csv", "{under_file}"], "--csv", "{under_file}"),
    (["bench", "qp", "--report", "{missing}"], "--report", "{missing}"),
    (["bench", "qp", "--plot", "{missing}"], "--plot", "{missing}"),
    (["bench", "qp", "export", "--out", "{under_file}"], "--out", "{under_file}"),
    ([*TINY_CROWD, "--episodes", "0"], "--episodes", "'0'"),
    ([*TINY_CROWD, "--humans", "-1"], "--humans", "'-1'"),
    ([*TINY_CROWD, "--humans", "5,,x"], "--humans", "'5,,x'"),
    ([*TINY_CROWD, "--humans", "5,,7"], "--humans", "'5,,7'"),
    ([*TINY_CROWD, "--scenario", "nosuch"], "--scenario", "'nosuch'"),
    ([*TINY_CROWD, "--scenario", "corridor", "--humans", "5"], "--humans", "5"),
    (["bench", "crowd", "--episodes", "1", "--planner", "warp"], "--planner", "warp"),
    ([*TINY_CROWD, "--workers", "0"], "--workers", "'0'"),
    ([*TINY_CROWD, "--seed-offset", "-1"], "--seed-offset", "'-1'"),
    ([*TINY_CROWD, "--q-vel", "-0.1"], "--q-vel", "'-0.1'"),
    ([*TINY_CROWD, "--json", "{missing}"], "--json", "{missing}"),
    ([*TINY_CROWD, "--csv", "{under_file}"], "--csv", "{under_file}"),
    ([*TINY_GUARANTEE, "--episodes", "0"], "--episodes", "'0'"),
    ([*TINY_GUARANTEE, "--humans", "0"], "--humans", "'0'"),
    ([*TINY_GUARANTEE, "--delta", "0"], "--delta", "'0'"),
    ([*TINY_GUARANTEE, "--delta", "1.5"], "--delta", "'1.5'"),
    ([*TINY_GUARANTEE, "--samples", "0"], "--samples", "'0'"),
    ([*TINY_GUARANTEE, "--solver", "nosuch"], "--solver", "'nosuch'"),
    ([*TINY_GUARANTEE, "--json", "{missing}"], "--json", "{missing}"),
    (["render", "--fps", "0"], "--fps", "'0'"),
    (["render", "--seed", "-1"], "--seed", "'-1'"),
    (["render", "--seed-offset", "-1"], "--seed-offset", "'-1'"),  # bench crowd's spelling
    (["render", "--planner", "straight", "--out", "{txt}"], "--out", "{txt}"),
    (["render", "--metrics", "{nofile}", "--out", "{txt}"], "--metrics", "{nofile}"),
]


@pytest.mark.parametrize(("argv", "option", "value"), BAD, ids=[" ".join(b[0]) for b in BAD])
def test_bad_value_is_one_line_naming_option_and_value(argv, option, value, tmp_path, capsys):
    paths = _paths(tmp_path)
    argv = [a.format(**paths) for a in argv]
    value = value.format(**paths)
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("sqpnav")
    assert "error:" in lines[0] and option in lines[0] and value in lines[0]
    assert "Traceback" not in err
    # nothing was created next to the inputs (no output file, no directory)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_bad_value_leaves_an_existing_output_file_alone(tmp_path, capsys):
    out = tmp_path / "summary.json"
    out.write_text("precious\n")
    assert main(["demo", "--json", str(out), "--delta", "0.9"]) == 2
    assert out.read_text() == "precious\n"
    assert "argument --delta" in capsys.readouterr().err


def test_bench_qp_refuses_to_resume_from_a_foreign_json_and_keeps_it(tmp_path, capsys):
    path = tmp_path / "results.json"
    path.write_text('{"results": [{"x": 1}]}')
    assert main([*TINY_QP, "--no-cross-check", "--json", str(path)]) == 2
    err = capsys.readouterr().err
    assert "argument --json" in err and str(path) in err and "not a bench qp results" in err
    assert path.read_text() == '{"results": [{"x": 1}]}'
    path.write_text("{broken")
    assert main([*TINY_QP, "--no-cross-check", "--json", str(path)]) == 2
    assert "invalid JSON" in capsys.readouterr().err
    assert path.read_text() == "{broken"


def test_render_rejects_a_json_that_is_not_a_crowd_report(tmp_path, capsys):
    path = tmp_path / "r.json"
    path.write_text('{"summary": [{"solver": "piqp"}]}')
    assert main(["render", "--metrics", str(path), "--out", str(tmp_path / "m.png")]) == 2
    err = capsys.readouterr().err
    assert "argument --metrics" in err and "not a bench crowd JSON report" in err
    assert not (tmp_path / "m.png").exists()


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root writes anywhere")
def test_output_in_a_read_only_directory(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["demo", "--json", str(ro / "s.json")]) == 2
    finally:
        ro.chmod(0o700)
    err = capsys.readouterr().err
    assert "argument --json" in err and "s.json" in err


def test_no_command_and_bench_without_benchmark_exit_2(capsys):
    assert main([]) == 2
    assert main(["bench"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "qp" in err and "crowd" in err and "guarantee" in err


HELP = [
    ["demo"],
    ["bench", "qp"],
    ["bench", "crowd"],
    ["bench", "guarantee"],
    ["render"],
]


@pytest.mark.parametrize("cmd", HELP, ids=[" ".join(c) for c in HELP])
def test_help_states_outputs_and_exit_codes(cmd, capsys):
    assert main([*cmd, "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())  # undo the line wrapping
    assert "Exit code: 0" in text and "2 bad option" in text
    assert "(default:" in text
    if cmd != ["render"]:
        assert "--json: {" in text  # the keys of the JSON document


# ---------------------------------------------------------------- valid tiny runs

DEMO_KEYS = {
    "reached",
    "steps",
    "time_s",
    "collisions",
    "min_clearance_m",
    "median_plan_ms",
    "max_plan_ms",
    "statuses",
    "config",  # the configuration the run used (docs/config.md)
}


def test_demo_json_to_stdout_is_the_only_stdout(capsys):
    code = main(["demo", "--max-steps", "3", "--json", "-"])
    out, _ = capsys.readouterr()
    doc = _strict_json(out)
    assert set(doc) == DEMO_KEYS
    assert doc["steps"] == 3 and doc["reached"] is False
    assert code == 1  # documented: goal not reached


def test_demo_json_file(tmp_path, capsys):
    path = tmp_path / "d.json"
    code = main(["demo", "--max-steps", "2", "--quiet", "--json", str(path)])
    assert capsys.readouterr().out == ""
    doc = _strict_json(path.read_text())
    assert set(doc) == DEMO_KEYS and doc["steps"] == 2
    assert code == (0 if doc["reached"] and doc["collisions"] == 0 else 1)


def test_bench_qp_json_to_stdout_tables_to_stderr(capsys):
    argv = [*TINY_QP, "--preset", "low,default", "--no-cross-check", "--json", "-"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    doc = _strict_json(out)
    assert set(doc) == {"results", "summary", "warm_vs_cold", "references", "meta", "config"}
    assert {(r["solver"], r["preset"]) for r in doc["results"]} == {
        ("piqp", "low"),
        ("piqp", "default"),
    }
    assert all(r["problem"].startswith("step-N10-M2") for r in doc["results"])
    assert {"success", "runtime_ms", "iterations", "objective_error"} <= set(doc["results"][0])
    assert {"success_rate", "median_ms", "shifted_geomean_ms"} <= set(doc["summary"][0])
    assert "sqpnav bench qp" in err  # the table's title went to stderr


def test_bench_qp_list_and_comma_separated_filters(capsys):
    assert main(["bench", "qp", "list", "--quick", "--problems", "step-N10-M2,step-N15"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    names = [ln.split()[0] for ln in lines[:-1]]
    assert names and all(n.startswith(("step-N10-M2", "step-N15")) for n in names)
    assert any(n.startswith("step-N15") for n in names)
    assert lines[-1] == f"{len(names)} problems"


CROWD_SUMMARY_KEYS = {"planner", "scenario", "humans", "episodes", "success", "success_ci"}


def test_bench_crowd_json_to_stdout_table_to_stderr(capsys):
    argv = [*TINY_CROWD, "--humans", "1,2", "--no-progress", "--json", "-"]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    doc = _strict_json(out)
    assert set(doc) == {"summary", "episodes", "plan_ms", "plan_cpu_ms", "config"}
    # per-episode plan wall and CPU times, for resume
    assert len(doc["plan_ms"]) == len(doc["plan_cpu_ms"]) == len(doc["episodes"])
    assert [s["humans"] for s in doc["summary"]] == [1, 2]
    assert all(CROWD_SUMMARY_KEYS <= set(s) for s in doc["summary"])
    assert len(doc["episodes"]) == 2 and doc["config"]["planners"] == ["straight"]
    assert "crowd benchmark" in err


def test_bench_crowd_csv_and_json_files(tmp_path, capsys):
    js, cs = tmp_path / "c.json", tmp_path / "c.csv"
    argv = [*TINY_CROWD, "--humans", "1", "--no-progress", "--json", str(js), "--csv", str(cs)]
    assert main(argv) == 0
    assert "crowd benchmark" in capsys.readouterr().out
    doc = _strict_json(js.read_text())
    assert doc["config"]["episodes"] == 1 and doc["config"]["seed_offset"] == 0
    header, row = cs.read_text().splitlines()
    assert header.startswith("planner,scenario,humans,episode,seed") and row.startswith("straight")


def test_bench_crowd_resume_keeps_the_per_step_cpu_times(tmp_path, capsys):
    js = tmp_path / "c.json"
    argv = [*TINY_CROWD, "--episodes", "2", "--humans", "1", "--no-progress", "--json", str(js)]
    assert main(argv) == 0
    first = _strict_json(js.read_text())
    steps = first["plan_cpu_ms"]
    assert all(len(ms) == e["steps"] for ms, e in zip(steps, first["episodes"], strict=True))
    pooled = np.concatenate([np.asarray(ms, dtype=float) for ms in steps])
    assert first["summary"][0]["plan_cpu_ms_p95"] == pytest.approx(np.percentile(pooled, 95))
    # a second run resumes every row: the summary is rebuilt from the saved step times
    assert main(argv) == 0
    again = _strict_json(js.read_text())
    assert again["plan_cpu_ms"] == first["plan_cpu_ms"]
    assert again["summary"][0]["plan_cpu_ms_p95"] == first["summary"][0]["plan_cpu_ms_p95"]


GUARANTEE_KEYS = {
    "config",
    "checked",
    "hits",
    "mean_frequency",
    "max_frequency",
    "max_lower_bound",
    "per_stage_frequency",
    "episodes",
    "collision_episodes",
    "collision_rate",
    "collision_rate_ci",
    "success_episodes",
    "delta",
    "delta_total",
    "unsolved_steps",
    "steps",
    "passed",
}


def test_bench_guarantee_json_to_stdout_report_to_stderr(capsys):
    code = main([*TINY_GUARANTEE, "--horizon", "3", "--no-progress", "--json", "-"])
    out, err = capsys.readouterr()
    doc = _strict_json(out)
    assert set(doc) == GUARANTEE_KEYS
    assert doc["episodes"] == 1 and len(doc["per_stage_frequency"]) == 3
    assert doc["config"]["samples"] == 20
    assert code == (0 if doc["passed"] else 1)
    assert "result: " + ("PASS" if doc["passed"] else "FAIL") in err


def test_bench_qp_module_entry_point_returns_2(capsys):
    from sqpnav.cli import bench_qp as cli

    assert cli.main(["qp", "--limit", "0"]) == 2
    assert "argument --limit" in capsys.readouterr().err


def test_write_json_is_strict_and_leaves_the_document_alone(tmp_path, capsys):
    import numpy as np

    from sqpnav.cli import write_json

    doc = {"nan": float("nan"), "arr": np.array([np.inf, 1.0]), "n": np.int64(4), "t": (1, -np.inf)}
    write_json(doc, "-")
    assert _strict_json(capsys.readouterr().out) == {
        "nan": None,
        "arr": [None, 1.0],
        "n": 4,
        "t": [1, None],
    }
    assert np.isnan(doc["nan"]) and np.isinf(doc["arr"][0])  # the input is not modified
    path = tmp_path / "x.json"
    write_json(doc, str(path))
    assert _strict_json(path.read_text())["arr"] == [None, 1.0]
