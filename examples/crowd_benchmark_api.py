"""Run a small crowd benchmark from Python and print the summary.

    python examples/crowd_benchmark_api.py [--episodes 20] [--workers 2]

Runs CrowdNav's circle crossing (5 ORCA humans, invisible robot) with the
ORCA robot, the seed's sampling MPC and straight-to-goal on the first
``--episodes`` test cases (seeds 1000, 1001, ...) in a process pool, then a
Dask run of the same sweep when ``distributed`` is installed, and prints
whether both give the same rows (timings aside). About 3 s with the defaults.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

from sqpnav.sim import get_scenario, make_tasks, run_sweep, summarize
from sqpnav.sim.runner import TIMING_FIELDS


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--episodes", type=int, default=20, help="test cases per planner")
    ap.add_argument("--workers", type=int, default=2, help="process-pool size")
    args = ap.parse_args()
    scenario = get_scenario("circle_crossing")
    tasks = make_tasks([scenario], ["orca", "sampling", "straight"], episodes=args.episodes)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = run_sweep(tasks, executor=pool)
    for s in summarize(rows):
        lo, hi = s["success_ci"]
        print(
            f"{s['planner']:9s} success {s['success']:.2f} [{lo:.2f}, {hi:.2f}]  "
            f"collision {s['collision']:.2f}  timeout {s['timeout']:.2f}  "
            f"nav time {s['nav_time'] or float('nan'):.2f} s  "
            f"plan {s['plan_ms_median']:.2f} ms (median)"
        )
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        return
    with (
        LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        dask_rows = run_sweep(tasks, executor=client.get_executor())

    def strip(rs: list[dict]) -> list[dict]:
        return [{k: v for k, v in r.items() if k not in TIMING_FIELDS and k[0] != "_"} for r in rs]

    print("dask == process pool:", strip(dask_rows) == strip(rows))


if __name__ == "__main__":
    main()
