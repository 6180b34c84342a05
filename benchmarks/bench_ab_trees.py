"""A/B planner timing between two sqpnav trees, interleaved in one run.

Each round runs, for every tree in turn (alternating which goes first), one
child process with ``PYTHONPATH=<tree>`` that times the closed-loop RTI step
(``max_iterations=1``) and the SQP step (``max_iterations=10``) at ``N = 25``,
``M = 10`` with :func:`sqpnav.bench.plan.time_closed_loop` (the case of
``benchmarks/bench_planner.py``) and reports the median wall time per plan and
the process CPU time per plan. The medians over rounds are printed with the
load average, as a Markdown table::

    python benchmarks/bench_ab_trees.py /work/wt/before /work/main --rounds 5 --steps 60

Both trees must have ``sqpnav.bench.plan.time_closed_loop`` (every tree since
issue 4).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

CHILD = r"""
import json, sys, time
import sqpnav
from sqpnav.bench.plan import time_closed_loop
steps, solver = int(sys.argv[1]), sys.argv[2]
out = {"file": sqpnav.__file__}
time_closed_loop(25, 10, 5, 1, "default", solver)  # warm-up (imports, first builds)
for name, its in (("rti", 1), ("sqp", 10)):
    c0 = time.process_time()
    r = time_closed_loop(25, 10, steps, its, "default", solver)
    out[name] = {"plan_ms": r["plan_ms"], "cpu_ms": (time.process_time() - c0) * 1e3 / steps,
                 "solver_ms": r["solver_ms"], "statuses": r["statuses"]}
print(json.dumps(out))
"""


def _run(tree: str, steps: int, solver: str) -> dict:
    env = dict(os.environ, PYTHONPATH=tree)
    p = subprocess.run(
        [sys.executable, "-c", CHILD, str(steps), solver],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    """Command line (see the module docstring)."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("trees", nargs=2, help="the two source trees (A, B)")
    p.add_argument("--rounds", type=int, default=5, help="interleaved rounds, 1..50")
    p.add_argument("--steps", type=int, default=60, help="closed-loop steps per case, 5..1000")
    p.add_argument("--solver", default="piqp", help="solver backend (default: piqp)")
    p.add_argument("--json", default=None, help="also write every round here")
    args = p.parse_args(argv)
    if not (1 <= args.rounds <= 50 and 5 <= args.steps <= 1000):
        p.error("--rounds in 1..50, --steps in 5..1000")
    runs: dict[str, list[dict]] = {t: [] for t in args.trees}
    loads = []
    for r in range(args.rounds):
        order = args.trees if r % 2 == 0 else args.trees[::-1]
        for tree in order:
            runs[tree].append(_run(tree, args.steps, args.solver))
        loads.append(os.getloadavg()[0])
        print(f"round {r + 1}/{args.rounds} done, load {loads[-1]:.2f}", file=sys.stderr)
    print(
        f"solver {args.solver}, N = 25, M = 10, {args.steps} steps, {args.rounds} rounds, "
        f"load average (1 min) {min(loads):.2f}..{max(loads):.2f}\n"
    )
    print("| case | tree | plan ms (median of rounds) | CPU ms per plan | solver ms |")
    print("| --- | --- | --- | --- | --- |")
    for case in ("rti", "sqp"):
        for tree in args.trees:
            rows = [run[case] for run in runs[tree]]
            med = {
                k: statistics.median(x[k] for x in rows) for k in ("plan_ms", "cpu_ms", "solver_ms")
            }
            print(
                f"| {case} | {tree} | {med['plan_ms']:.3f} | {med['cpu_ms']:.3f} | "
                f"{med['solver_ms']:.3f} |"
            )
        a, b = (statistics.median(x[case]["cpu_ms"] for x in runs[t]) for t in args.trees)
        print(f"| {case} | B / A CPU | {b / a:.3f} | | |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"trees": args.trees, "loads": loads, "runs": runs}, fh, indent=1)


if __name__ == "__main__":
    main()
