"""Every script of the examples gallery runs in its ``--no-plot`` mode and shows what it claims.

Each example runs as a subprocess (fast settings, in a temporary folder) and its printed
result is checked: the margin certificate holds by Monte Carlo, the closed loop reaches
the goal without touching anyone, the solvers agree on the QP's optimum, the two
executors give the same crowd rows. The gallery page (docs/gallery.md) lists the same
scripts in the same order.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# (script, fast arguments), simple -> advanced: the gallery's order
EXAMPLES = [
    ("single_plan.py", []),
    ("crossing_crowd.py", []),
    ("inspect_qp.py", ["--preset", "default"]),
    ("tracking_mixture.py", ["--steps", "4"]),
    ("walls_and_comfort.py", []),
    ("custom_model.py", []),
    ("crowd_custom_policy.py", []),
    ("crowd_benchmark_api.py", ["--episodes", "2", "--workers", "1"]),
]


def _run(script: str, args: list[str], cwd: Path) -> str:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), *args, "--no-plot"],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, f"{script} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def _number(pattern: str, text: str) -> float:
    match = re.search(pattern, text)
    assert match, f"{pattern!r} not in the output:\n{text}"
    return float(match.group(1))


def test_every_example_is_in_the_gallery_in_order():
    scripts = sorted(p.name for p in (ROOT / "examples").glob("*.py"))
    missing = sorted(set(scripts) - {s for s, _ in EXAMPLES})
    assert not missing, (
        f"examples not in the gallery: {missing}; add each to EXAMPLES here (fast arguments, "
        "and a check of what it prints) and to docs/gallery.md, with a --no-plot switch"
    )
    assert sorted(s for s, _ in EXAMPLES) == scripts, "EXAMPLES names a script that is gone"
    gallery = (ROOT / "docs" / "gallery.md").read_text(encoding="utf-8")
    positions = [gallery.find(f"examples/{s}") for s, _ in EXAMPLES]
    assert -1 not in positions and positions == sorted(positions)


@pytest.mark.parametrize(("script", "args"), EXAMPLES, ids=[s for s, _ in EXAMPLES])
def test_example_runs_without_plot(script, args, tmp_path):
    out = _run(script, args, tmp_path)
    assert not list(tmp_path.iterdir()), "--no-plot must not write files"
    if script == "single_plan.py":
        assert "status solved" in out
        # margin >= 0 => sampled collision frequency <= delta (+ 3-sigma Monte Carlo noise)
        assert _number(r"non-negative margin: ([\d.]+)", out) <= 0.01 + 0.0025
    elif script == "crossing_crowd.py":
        assert "goal reached: True" in out
        assert _number(r"smallest clearance: (-?[\d.]+) m", out) > 0.0
    elif script == "inspect_qp.py":
        gaps = [float(g) for g in re.findall(r"best \+ ([\d.e+-]+)\)\s.*found=True", out)]
        objective = _number(r"objective ([\d.]+)", out)
        assert len(gaps) >= 3 and max(gaps) <= 1e-4 * (1.0 + objective)
    elif script == "tracking_mixture.py":
        assert re.search(r"closed loop \(budget\): 4 steps, last status solved", out)
        # centre distance above robot radius 0.25 + pedestrian radius 0.3: the discs never touch
        assert _number(r"min distance to pedestrian ([\d.]+) m", out) > 0.55
    elif script == "walls_and_comfort.py":
        runs = re.findall(
            r"goal ([\d.]+) s, wall clearance \(grid cells\) (-?[\d.]+) m, "
            r"gap to the person (-?[\d.]+) m",
            out,
        )
        assert len(runs) == 2, out  # both runs reach the goal through the door
        (_, wall_off, gap_off), (_, wall_on, gap_on) = runs
        # the robot's disc never touches a wall cell, measured on the grid itself
        assert float(wall_off) >= 0.0 and float(wall_on) >= 0.0
        # the personal-space term keeps the robot farther from the person
        assert float(gap_on) > float(gap_off) > 0.0
    elif script == "custom_model.py":
        assert "implements DynamicsModel: True" in out
        assert _number(r"central differences: ([\d.e+-]+)", out) < 1e-6
        assert _number(r"from the circle of radius [\d.]+ m: ([\d.e+-]+)", out) < 1e-12
        assert _number(r"Euler end point after \d+ steps is ([\d.]+) m", out) > 0.05
        if "plan with the arc model" in out:
            assert re.search(r"plan with the arc model: solved", out)
    elif script == "crowd_custom_policy.py":
        assert re.match(r"(success|collision|timeout) after [\d.]+ s", out)
    elif script == "crowd_benchmark_api.py":
        assert re.search(r"^orca\s+success", out, re.M)
        if "dask ==" in out:
            assert "dask == process pool: True" in out
