"""Same behaviour across two sqpnav trees: per-episode outcomes and closed-loop plans.

``record`` runs the SQP crowd policy on seeded CrowdNav episodes with whichever
``sqpnav`` is importable (e.g. ``PYTHONPATH=/path/to/older/tree``) and saves, per
episode, the outcome, time, steps, the robot's states and every step's planned
states to an ``.npz``. Every episode gets a new policy (so that results do not
depend on the episodes run before it in the same process, whatever the tree's
``reset()`` does). In a tree with robot models (issue 10) the simulated robot
and the planner use sqpnav's move-then-turn ``unicycle`` and the policy's
prediction keeps the older step-0 velocity spread (``start_vel_std=None``): the
behaviour before robot models existed. ``compare`` reads two such files and
reports how many episodes differ in outcome or time, and how far the robot
states and the plans differ on the steps both runs share::

    PYTHONPATH=/work/wt/before python benchmarks/bench_same_behaviour.py record \\
        --scenario circle_crossing --humans 5 --episodes 500 --out before_c5.npz
    python benchmarks/bench_same_behaviour.py record \\
        --scenario circle_crossing --humans 5 --episodes 500 --out after_c5.npz
    python benchmarks/bench_same_behaviour.py compare before_c5.npz after_c5.npz

See ``docs/models.md`` (Same behaviour with sqpnav's unicycle) for the measured tables.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import numpy as np


def _policy_and_scenario(scenario: str, humans: int):
    from sqpnav.sim import get_scenario
    from sqpnav.sim.planners import make_policy

    sc = get_scenario(scenario, humans=humans)
    opts: dict = {}
    if any(f.name == "robot_model" for f in dataclasses.fields(sc)):  # a tree with models
        from sqpnav.sim.adapters import CrowdMotionModel

        sc = dataclasses.replace(sc, robot_model="unicycle")
        opts = {"motion_model": CrowdMotionModel(start_vel_std=None)}
    return sc, (lambda: make_policy("sqp", sc, dict(opts)))


def _episode(scenario: str, humans: int, index: int) -> dict[str, np.ndarray | str | float]:
    """One episode with a new policy: outcome, time, steps, robot states, plans."""
    from sqpnav.sim.world import run_episode

    sc, new_policy = _policy_and_scenario(scenario, humans)
    log = run_episode(sc, index, new_policy(), record_decisions=True)
    plans = [d.planned_states for d in log.decisions]
    out: dict[str, np.ndarray | str | float] = {
        "outcome": str(log.outcome),
        "time": float(log.time),
        "steps": float(log.steps),
        "robot": np.asarray(log.robot_states),
    }
    if plans and all(p is not None for p in plans):
        out["plans"] = np.stack([np.asarray(p)[:, :3] for p in plans])
    return out


def record(args: argparse.Namespace) -> None:
    """Run and save the episodes (see the module docstring)."""
    from concurrent.futures import ProcessPoolExecutor

    idx = list(range(args.seed_offset, args.seed_offset + args.episodes))
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as pool:
            n = len(idx)
            logs = list(pool.map(_episode, [args.scenario] * n, [args.humans] * n, idx))
    else:
        logs = [_episode(args.scenario, args.humans, i) for i in idx]
    children = os.times()
    out: dict[str, np.ndarray] = {}
    for i, log in zip(idx, logs, strict=True):
        out[f"robot_{i}"] = np.asarray(log["robot"])
        if "plans" in log:
            out[f"plans_{i}"] = np.asarray(log["plans"])
    outcomes = [str(log["outcome"]) for log in logs]
    out["episodes"] = np.asarray(idx)
    out["outcomes"] = np.array(outcomes)
    out["times"] = np.array([float(log["time"]) for log in logs])  # type: ignore[arg-type]
    out["steps"] = np.array([float(log["steps"]) for log in logs])  # type: ignore[arg-type]
    np.savez_compressed(args.out, **out)
    wall = time.perf_counter() - t_wall
    cpu = time.process_time() - t_cpu + children.children_user + children.children_system
    rates = {o: outcomes.count(o) / len(outcomes) for o in ("success", "collision", "timeout")}
    print(json.dumps({"file": args.out, **rates, "wall_s": round(wall, 1), "cpu_s": round(cpu, 1)}))


def compare(args: argparse.Namespace) -> None:
    """Compare two recorded files episode by episode (see the module docstring)."""
    a, b = np.load(args.a), np.load(args.b)
    if not np.array_equal(a["episodes"], b["episodes"]):
        sys.exit("the two files hold different episodes")
    differ_outcome = differ_time = 0
    rows = []
    max_state = max_plan = 0.0
    first_diverge: list[tuple[int, float]] = []
    for n, i in enumerate(a["episodes"]):
        oa, ob = str(a["outcomes"][n]), str(b["outcomes"][n])
        ta, tb = float(a["times"][n]), float(b["times"][n])
        ra, rb = a[f"robot_{i}"], b[f"robot_{i}"]
        T = min(len(ra), len(rb))
        ds = np.abs(ra[:T] - rb[:T]).max(axis=1)
        pa, pb = a.get(f"plans_{i}"), b.get(f"plans_{i}")
        dp = np.zeros(0)
        if pa is not None and pb is not None:
            S = min(len(pa), len(pb))
            dp = np.abs(pa[:S] - pb[:S]).max(axis=(1, 2))
        if oa != ob:
            differ_outcome += 1
        if abs(ta - tb) > 1e-9:
            differ_time += 1
        if oa != ob or abs(ta - tb) > 1e-9:
            # the first step where the robot states part by more than 1 mm
            k = int(np.argmax(ds > 1e-3)) if np.any(ds > 1e-3) else -1
            rows.append(
                {
                    "episode": int(i),
                    "a": [oa, ta],
                    "b": [ob, tb],
                    "first_step_over_1mm": k,
                    "max_state_diff_before": float(ds[:k].max(initial=0.0)) if k > 0 else None,
                }
            )
        else:
            max_state = max(max_state, float(ds.max(initial=0.0)))
            max_plan = max(max_plan, float(dp.max(initial=0.0)))
        if np.any(ds > 1e-6):
            first_diverge.append((int(i), float(ds.max())))
    report = {
        "episodes": int(a["episodes"].size),
        "outcomes_a": {
            o: int(np.sum(a["outcomes"] == o)) for o in ("success", "collision", "timeout")
        },
        "outcomes_b": {
            o: int(np.sum(b["outcomes"] == o)) for o in ("success", "collision", "timeout")
        },
        "differ_in_outcome": differ_outcome,
        "differ_in_time": differ_time,
        "same_outcome_max_state_diff": max_state,
        "same_outcome_max_plan_diff": max_plan,
        "episodes_with_state_diff_over_1e-6": len(first_diverge),
        "differing": rows,
    }
    print(json.dumps(report, indent=1))


def main(argv: list[str] | None = None) -> None:
    """Command line: ``record`` or ``compare``."""
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="record [--scenario NAME] [--humans M] [--episodes K] [--seed-offset I] "
        "[--workers W] --out FILE.npz; compare A.npz B.npz",
    )
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record", help="run episodes and save outcomes, states and plans")
    r.add_argument("--scenario", default="circle_crossing")
    r.add_argument("--humans", type=int, default=5)
    r.add_argument("--episodes", type=int, default=500)
    r.add_argument("--seed-offset", type=int, default=0)
    r.add_argument("--workers", type=int, default=1, help="processes, 1..8 (default 1)")
    r.add_argument("--out", required=True)
    c = sub.add_parser("compare", help="compare two recorded files")
    c.add_argument("a")
    c.add_argument("b")
    args = p.parse_args(argv)
    if args.cmd == "record":
        if not (
            1 <= args.episodes <= 10000
            and 0 <= args.humans <= 100
            and args.seed_offset >= 0
            and 1 <= args.workers <= 8
        ):
            p.error(
                "--episodes in 1..10000, --humans in 0..100, --seed-offset >= 0, --workers 1..8"
            )
        record(args)
    else:
        compare(args)


if __name__ == "__main__":
    main()
