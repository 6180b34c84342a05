"""The SQP crowd policy planning with a matching or a mismatched robot model.

Run::

    python benchmarks/bench_robot_models.py [--scenario square_crossing] [--humans 5]
        [--robot-model crowdnav_unicycle] [--plan-models unicycle,crowdnav_unicycle]
        [--start-vel-std 0.5 | --start-vel-std none] [--episodes 100] [--seed-offset 5000]
        [--workers 2] [--json out.json]

The simulated robot moves with ``--robot-model`` (``Scenario.robot_model``); for
each name in ``--plan-models`` the SQP policy (``sqpnav bench crowd --planner
sqp``) plans with that model instead (``sqp_policy(robot_model=...)``), on the
same episodes, and the script prints the success / collision / timeout rates
with 95 % Wilson intervals, the median plan time and the collision episodes.
``--start-vel-std`` sets the policy's step-0 velocity uncertainty of the people
(``CrowdMotionModel.start_vel_std``; ``none``: the walking ``vel_std``). The
default ``--seed-offset 5000`` keeps these design runs off the 500 test
episodes. ``sqpnav bench crowd`` has no option for the planning model (it
always plans with the robot's), hence this script.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from sqpnav.models import model_names
from sqpnav.sim import get_scenario, make_tasks, run_sweep, summarize
from sqpnav.sim.adapters import CrowdMotionModel

KEYS = ("success", "success_ci", "collision", "collision_ci", "timeout", "nav_time")


def run(
    scenario: str,
    humans: int,
    robot_model: str,
    plan_model: str,
    start_vel_std: float | None,
    episodes: int,
    seed_offset: int,
    workers: int,
) -> dict[str, Any]:
    """Summary and collision episodes of the SQP policy planning with ``plan_model``."""
    sc = get_scenario(scenario, humans=humans, robot_model=robot_model)
    motion = CrowdMotionModel(
        robot_radius=sc.robot_radius, robot_speed=sc.v_max, start_vel_std=start_vel_std
    )
    opts = {"sqp": {"robot_model": plan_model, "motion_model": motion}}
    tasks = make_tasks([sc], ["sqp"], episodes, seed_offset, planner_options=opts)
    t0 = time.perf_counter()
    rows = run_sweep(tasks, workers=workers)
    (s,) = summarize(rows)
    out = {k: s[k] for k in (*KEYS, "plan_ms_median")}
    out.update(
        robot_model=robot_model,
        plan_model=plan_model,
        start_vel_std=start_vel_std,
        wall_s=time.perf_counter() - t0,
        collisions=[r["episode"] for r in rows if r["outcome"] == "collision"],
    )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="square_crossing")
    ap.add_argument("--humans", type=int, default=5)
    ap.add_argument("--robot-model", default="crowdnav_unicycle", choices=model_names())
    ap.add_argument("--plan-models", default="unicycle,crowdnav_unicycle")
    ap.add_argument("--start-vel-std", default="0.5", help="[m/s], or 'none'")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed-offset", type=int, default=5000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    start = None if args.start_vel_std.lower() == "none" else float(args.start_vel_std)
    results = []
    for pm in args.plan_models.split(","):
        r = run(
            args.scenario,
            args.humans,
            args.robot_model,
            pm,
            start,
            args.episodes,
            args.seed_offset,
            args.workers,
        )
        results.append(r)
        ci = r["collision_ci"]
        print(
            f"robot {r['robot_model']}, plan {pm}, start_vel_std {start}: success "
            f"{r['success']:.3f} collision {r['collision']:.3f} [{ci[0]:.3f}, {ci[1]:.3f}] "
            f"timeout {r['timeout']:.3f}, plan {r['plan_ms_median']:.1f} ms median, "
            f"collisions in episodes {r['collisions']}",
            flush=True,
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
