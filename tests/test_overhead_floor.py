"""The replay of ``benchmarks/bench_overhead_floor.py`` solves the loop's very QPs.

The floor benchmark times recorded QPs replayed with the least Python; its numbers
mean something only if the replay solves what the planner solved. Checked here: a
short loop recorded and replayed at every level gives the planner's own solutions
bit for bit (the same PIQP session settings, setup and scaling refreshes), and the
summary's ratios are the medians of the per-QP ratios.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from sqpnav import kernels

pytestmark = pytest.mark.skipif(not kernels.ENABLED, reason="numba is not installed")

_PATH = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_overhead_floor.py"


@pytest.fixture(scope="module")
def floor():
    spec = importlib.util.spec_from_file_location("bench_overhead_floor", _PATH)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # (its dataclass looks its module up)
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop(spec.name, None)


@pytest.fixture(scope="module")
def recording(floor):
    # 30 steps: past the session's first scaling refresh (every 25 updates)
    return floor.record(30)


def test_recording_holds_one_qp_per_rti_step(floor, recording):
    assert len(recording.runs) == len(recording.qps) == len(recording.solutions) == 30
    assert [s for s, _, _ in recording.runs] == list(range(30))
    assert all(z is not None for z in recording.solutions)


@pytest.mark.parametrize(
    "level", ["bare", "fill", "fused", "minimal", "session", "verified", "sqp"]
)
def test_every_level_solves_the_recorded_qps(floor, recording, level):
    out = floor.replay(recording, level)
    assert len(out["z"]) == len(recording.qps) - 1  # the setup is left out
    for z, want in zip(out["z"], recording.solutions[1:], strict=True):
        np.testing.assert_array_equal(z, want)
    assert np.all(out["piqp_cpu"] <= out["cpu"] + 1e-6)  # PIQP's calls are part of the total


def test_summary_is_the_median_of_the_per_qp_ratios(floor):
    total = np.array([2.0, 3.0, 4.0, 10.0])
    own = np.array([1.0, 2.0, 2.0, 2.0])
    travelling = np.array([True, True, False, False])
    s = floor.summary(total, own, total * 2, own, travelling)
    assert s["cpu_ratio"] == pytest.approx(np.median([2.0, 1.5, 2.0, 5.0]))
    assert s["wall_ratio"] == pytest.approx(2 * s["cpu_ratio"])
    assert s["travel_cpu_ratio"] == pytest.approx(1.75)
    assert s["total_cpu_ms"] == pytest.approx(3500.0)
