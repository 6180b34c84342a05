"""Cost of ``--record``: crowd-benchmark episodes with and without MCAP recording, A/B in one run.

Each episode runs twice in this process, alternately plain (``run_episode``)
and recorded (``record_episode`` to a temporary directory, written and
closed), in an order that flips every episode, so both arms see the same load.
Each run builds a fresh policy (timed in both arms alike): a planner after
``reset()`` does not plan exactly like a fresh one, so reusing one would make the
arms' episodes differ for a reason that is not the recording.
Reports wall time and process CPU time per arm, the ratio, the bytes written,
and the load average; the episodes of both arms must have identical outcomes
and step counts (the recording only wraps the policy).

Example (the figure in docs/ros2.md)::

    nice -n 10 python benchmarks/bench_record.py --planner sqp --episodes 100 --json record.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from sqpnav.ros.record import record_episode, recording_name
from sqpnav.sim import get_scenario, make_policy, run_episode


def main(argv: list[str] | None = None) -> int:
    """Run the A/B comparison; returns the exit code (1 if the two arms' episodes differ)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--planner", default="sqp", help="policy name (default: %(default)s)")
    p.add_argument("--scenario", default="circle_crossing", help="scenario (default: %(default)s)")
    p.add_argument("--humans", type=int, default=5, help="humans (default: %(default)s)")
    p.add_argument("--episodes", type=int, default=100, help="episodes (default: %(default)s)")
    p.add_argument("--json", default=None, help="write the result as JSON")
    args = p.parse_args(argv)
    sc = get_scenario(args.scenario, humans=args.humans)
    wall = {"plain": 0.0, "record": 0.0}
    cpu = {"plain": 0.0, "record": 0.0}
    nbytes = 0
    mismatched = 0  # episodes whose two arms differ in any robot state
    steps = 0
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.episodes):
            order = ("plain", "record") if i % 2 == 0 else ("record", "plain")
            logs = {}
            for arm in order:
                w0, c0 = time.perf_counter(), time.process_time()
                policy = make_policy(args.planner, sc)  # fresh: a reset planner is not one
                if arm == "plain":
                    logs[arm] = run_episode(sc, i, policy)
                else:
                    path = Path(tmp) / recording_name(args.planner, sc, i)
                    logs[arm] = record_episode(sc, i, policy, path, planner=args.planner)
                wall[arm] += time.perf_counter() - w0
                cpu[arm] += time.process_time() - c0
            nbytes += (Path(tmp) / recording_name(args.planner, sc, i)).stat().st_size
            a, b = logs["plain"], logs["record"]
            steps += a.steps
            same = a.steps == b.steps and np.array_equal(a.robot_states, b.robot_states)
            mismatched += int(not same)
    out = {
        "planner": args.planner,
        "scenario": sc.name,
        "humans": sc.humans,
        "episodes": args.episodes,
        "steps": steps,
        "wall_s": wall,
        "cpu_s": cpu,
        "wall_ratio": wall["record"] / wall["plain"],
        "cpu_ratio": cpu["record"] / cpu["plain"],
        "record_ms_per_step_cpu": 1e3 * (cpu["record"] - cpu["plain"]) / max(steps, 1),
        "bytes": nbytes,
        "mismatched_episodes": mismatched,
        "loadavg": list(os.getloadavg()),
    }
    print(json.dumps(out, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    return 1 if mismatched else 0


if __name__ == "__main__":
    sys.exit(main())
