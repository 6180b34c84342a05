"""`sqpnav demo`: the corridor scenario in closed loop reaches the goal without collision."""

from __future__ import annotations

import json

import numpy as np

from sqpnav.cli import main
from sqpnav.config import PlannerConfig
from sqpnav.demo import run_demo


def test_demo_reaches_goal_without_collision():
    res = run_demo(PlannerConfig(solver="osqp"), max_steps=150)
    assert res.reached
    assert res.collisions == 0
    assert res.clearance.min() > 0.0
    # the robot really had to deal with the pedestrians: it passed within 1 m of one
    assert res.clearance.min() < 1.0
    assert np.all(np.isfinite(res.robot))


def test_demo_cli_json_summary(tmp_path, capsys):
    out = tmp_path / "summary.json"
    code = main(
        ["demo", "--quiet", "--json", str(out), "--solver", "clarabel", "--max-steps", "150"]
    )
    assert code == 0
    data = json.loads(out.read_text())
    assert data["reached"] is True and data["collisions"] == 0
    assert data["steps"] > 10 and data["min_clearance_m"] > 0


def test_demo_cli_rejects_bad_config(capsys):
    code = main(["demo", "--quiet", "--delta", "0.9"])
    assert code == 2
    err = capsys.readouterr().err
    assert "argument --delta: must be in (0, 0.5], got '0.9'" in err
    assert len(err.strip().splitlines()) == 1


def test_demo_cli_plot(tmp_path):
    png = tmp_path / "demo.png"
    assert main(["demo", "--quiet", "--plot", str(png), "--max-steps", "150"]) == 0
    assert png.stat().st_size > 10_000
