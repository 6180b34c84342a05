"""Run a small crowd benchmark from Python and print the summary.

    python examples/crowd_benchmark_api.py [--episodes 20] [--workers 2] [--no-plot]

Runs CrowdNav's circle crossing (5 ORCA humans, invisible robot) with the
ORCA robot, the sampling MPC baseline and straight-to-goal on the first
``--episodes`` test cases (seeds 1000, 1001, ...) in a process pool, then a
Dask run of the same sweep when ``distributed`` is installed, and prints
whether both give the same rows (timings aside). The figure (``--out``) shows each
planner's success and collision rates with their 95 % Wilson intervals. About 3 s with
the defaults.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

from sqpnav.sim import get_scenario, make_tasks, run_sweep, summarize
from sqpnav.sim.runner import TIMING_FIELDS


def plot(summary: list[dict], out: str) -> None:
    """Success and collision rates per planner with their 95 % intervals."""
    import numpy as np

    from sqpnav.viz import require_matplotlib

    plt = require_matplotlib()
    fig, ax = plt.subplots(figsize=(6, 3.5))
    x = np.arange(len(summary))
    for offset, metric, color in ((-0.2, "success", "C2"), (0.2, "collision", "C3")):
        value = np.array([s[metric] for s in summary])
        ci = np.array([s[f"{metric}_ci"] for s in summary]).T
        ax.bar(x + offset, value, 0.4, color=color, label=metric)
        err = np.clip([value - ci[0], ci[1] - value], 0.0, None)  # rounding: never < 0
        ax.errorbar(x + offset, value, yerr=err, fmt="none", c="k")
    ax.set_xticks(x, [s["planner"] for s in summary])
    ax.set_ylim(0.0, 1.0)
    ax.set_ylabel("rate (95 % CI)")
    ax.set_title(f"circle crossing, {summary[0]['episodes']} episodes")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--episodes", type=int, default=20, help="test cases per planner")
    ap.add_argument("--workers", type=int, default=2, help="process-pool size")
    ap.add_argument("--out", default="crowd_benchmark_api.png", help="figure path (PNG)")
    ap.add_argument("--no-plot", action="store_true", help="print only, no figure")
    args = ap.parse_args()
    scenario = get_scenario("circle_crossing")
    tasks = make_tasks([scenario], ["orca", "sampling", "straight"], episodes=args.episodes)
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        rows = run_sweep(tasks, executor=pool)
    summary = summarize(rows)
    for s in summary:
        lo, hi = s["success_ci"]
        print(
            f"{s['planner']:9s} success {s['success']:.2f} [{lo:.2f}, {hi:.2f}]  "
            f"collision {s['collision']:.2f}  timeout {s['timeout']:.2f}  "
            f"nav time {s['nav_time'] or float('nan'):.2f} s  "
            f"plan {s['plan_ms_median']:.2f} ms (median)"
        )
    if not args.no_plot:
        plot(summary, args.out)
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
