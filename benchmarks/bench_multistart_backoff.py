"""Crowd outcomes with and without the multistart backoff (SQPSettings.multistart_backoff).

Run::

    python benchmarks/bench_multistart_backoff.py [--scenario square_crossing] [--humans 10]
        [--episodes 300] [--backoff 8] [--workers 2] [--json out.json]

Runs the SQP crowd policy (``sqpnav bench crowd --planner sqp``) on the same
CrowdNav test episodes twice, with ``multistart_backoff = 0`` (the default)
and with ``--backoff``, and prints for each the success / collision / timeout
rates with 95 % Wilson intervals and the median / p95 plan time, then every
episode whose outcome differs between the two. ``sqpnav bench crowd`` has no
option for planner settings, hence this script.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from sqpnav.config import SQPSettings
from sqpnav.sim import get_scenario, make_tasks, run_sweep, summarize

KEYS = ("success", "success_ci", "collision", "collision_ci", "timeout", "nav_time")


def run(scenario: str, humans: int, episodes: int, backoff: int, workers: int) -> dict[str, Any]:
    """Summary and per-episode outcomes of the SQP policy with ``multistart_backoff``."""
    sc = get_scenario(scenario, humans=humans)
    opts = {"sqp": {"sqp": SQPSettings(multistart_backoff=backoff)}}
    tasks = make_tasks([sc], ["sqp"], episodes=episodes, planner_options=opts)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        rows = run_sweep(tasks, executor=pool)
    (s,) = summarize(rows)
    out = {k: s[k] for k in (*KEYS, "plan_ms_median", "plan_ms_p95")}
    out["backoff"] = backoff
    out["seconds"] = time.perf_counter() - t0
    out["outcomes"] = [r["outcome"] for r in sorted(rows, key=lambda r: r["episode"])]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--scenario", default="square_crossing", help="crowd scenario name")
    ap.add_argument("--humans", type=int, default=10, help="number of humans")
    ap.add_argument("--episodes", type=int, default=300, help="test episodes per setting")
    ap.add_argument("--backoff", type=int, default=8, help="multistart_backoff to compare with 0")
    ap.add_argument("--workers", type=int, default=2, help="process-pool size")
    ap.add_argument("--json", dest="json_path", help="write both summaries and the differences")
    args = ap.parse_args()
    if args.episodes < 1 or args.backoff < 1 or args.workers < 1 or args.humans < 1:
        ap.error("--episodes, --backoff, --workers and --humans must be >= 1")
    runs = [
        run(args.scenario, args.humans, args.episodes, b, args.workers) for b in (0, args.backoff)
    ]
    for r in runs:
        lo, hi = r["success_ci"]
        clo, chi = r["collision_ci"]
        print(
            f"backoff {r['backoff']}: success {r['success']:.3f} [{lo:.3f}, {hi:.3f}]  "
            f"collision {r['collision']:.3f} [{clo:.3f}, {chi:.3f}]  timeout {r['timeout']:.3f}  "
            f"plan {r['plan_ms_median']:.2f} / {r['plan_ms_p95']:.1f} ms (median / p95)  "
            f"{r['seconds']:.0f} s"
        )
    a, b = runs[0]["outcomes"], runs[1]["outcomes"]
    diff = [(i, x, y) for i, (x, y) in enumerate(zip(a, b, strict=True)) if x != y]
    print(f"episodes with different outcomes: {len(diff)}")
    for i, x, y in diff:
        print(f"  episode {i}: {x} -> {y}")
    if args.json_path:
        with open(args.json_path, "w", encoding="utf-8") as fh:
            json.dump({"runs": runs, "differences": diff}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
