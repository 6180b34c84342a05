"""What the slow steps of ``sqpnav bench plan`` are: work, garbage collection or the machine.

Runs the ``sqpnav bench plan`` closed loop (N = 25, M = 10 crossing people, goal 7 m
ahead, ``--solver``, RTI by default) ``--repeats`` times in one process and records per
step the wall and CPU time of ``Planner.plan``, its QPs and solver iterations, the
garbage collections during it (``gc.callbacks``) and, right after it, the CPU time of a
fixed reference workload (a few small Cholesky factorizations and a Python loop: the
same work every time, so its time is the machine's speed at that moment). The plans are
deterministic, so every repeat does the same work step by step (checked). Each of the
slowest steps of a run (above its p95) is then put down to

- ``gc``: a collection ran during it (≥ 0.1 ms);
- ``waiting``: wall time ≥ 1.25 × CPU time (the process waited for a core);
- ``work``: it is above the p95 of the steps' fastest times over the repeats too (slow in
  every repeat: more QPs or iterations than the median step);
- ``machine``: none of these (slow in this repeat only, in CPU time too: a shared core
  running slower; the reference workload's time around it says by how much).

Prints per repeat the p95 / median of wall and CPU time, the reference workload's
p95 / median, that of the CPU time divided by the machine's speed (each step's
reference time over the run's median, the median of the step and its neighbours),
the slowest steps with their cause, and the p95 / median of each step's fastest time
over the repeats (``sqpnav.bench.plan.step_minimum_spread``)::

    nice -n 10 python benchmarks/bench_plan_steps.py --steps 200 --repeats 3
"""

from __future__ import annotations

import argparse
import gc
import json
import time
from typing import Any

import numpy as np

from sqpnav.bench.plan import MODES, step_minimum_spread, time_closed_loop

_SPD = np.random.default_rng(0).standard_normal((60, 60))
_SPD = _SPD @ _SPD.T + 60.0 * np.eye(60)


def reference_work() -> float:
    """CPU time [ms] of a fixed piece of numpy and Python work (about 0.2 ms)."""
    c0 = time.thread_time()
    for _ in range(3):
        np.linalg.cholesky(_SPD)
    acc = 0.0
    for i in range(300):
        acc += i * 0.5
    return (time.thread_time() - c0) * 1e3


def one_run(solver: str, mode: str, steps: int) -> dict[str, Any]:
    """One closed loop with its per-step record, collections and reference times."""
    collections: list[tuple[float, float, int]] = []  # (start [s], duration [ms], gen)
    started: list[float] = []

    def on_gc(phase: str, info: dict[str, Any]) -> None:
        if phase == "start":
            started.append(time.perf_counter())
        elif started:
            t0 = started.pop()
            collections.append((t0, (time.perf_counter() - t0) * 1e3, int(info["generation"])))

    refs: list[float] = []
    gc.callbacks.append(on_gc)
    try:
        row = time_closed_loop(
            25, 10, steps, MODES[mode], solver=solver, per_step=True,
            between_steps=lambda: refs.append(reference_work()),
        )  # fmt: skip
    finally:
        gc.callbacks.remove(on_gc)
    ps = row["per_step"]
    gc_ms = np.zeros(steps)
    for t0, ms, _ in collections:
        k = int(np.searchsorted(ps["start_s"], t0, side="right")) - 1
        end = ps["start_s"][k] + ps["plan_ms"][k] * 1e-3 if k >= 0 else -np.inf
        if k >= 0 and t0 <= end:
            gc_ms[k] += ms
    ps["gc_ms"] = list(gc_ms)
    ps["reference_ms"] = refs
    ps["collections"] = len(collections)
    return ps


def machine_speed(reference_ms: list[float], half_window: int = 1) -> np.ndarray:
    """Each step's reference time over the run's median (the median of its ±``half_window``)."""
    ref = np.array(reference_ms)
    near = [np.median(ref[max(0, k - half_window) : k + half_window + 1]) for k in range(len(ref))]
    return np.array(near) / np.median(ref)


def causes(run: dict[str, Any], step_min: np.ndarray) -> list[dict[str, Any]]:
    """The steps of ``run`` above its p95 [ms], slowest first, each with its cause."""
    wall, cpu = np.array(run["plan_ms"]), np.array(run["cpu_ms"])
    speed = machine_speed(run["reference_ms"], 2)
    line, work_line = np.percentile(wall, 95), np.percentile(step_min, 95)
    out = []
    for k in np.argsort(wall)[::-1]:
        if wall[k] <= line:
            break
        if run["gc_ms"][k] >= 0.1:
            why = "gc"
        elif wall[k] >= 1.25 * cpu[k]:
            why = "waiting"
        elif step_min[k] >= work_line:
            why = "work"
        else:
            why = "machine"
        out.append(
            {
                "step": int(k),
                "wall_ms": float(wall[k]),
                "cpu_ms": float(cpu[k]),
                "fastest_ms": float(step_min[k]),
                "qps": int(run["qps"][k]),
                "iterations": int(run["iterations"][k]),
                "gc_ms": float(run["gc_ms"][k]),
                "machine_slowdown": float(speed[k]),
                "cause": why,
            }
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=200, help="closed-loop steps, 20..100000")
    ap.add_argument("--repeats", type=int, default=3, help="runs of the same loop, 2..50")
    ap.add_argument("--solver", default="piqp", help="backend (default piqp)")
    ap.add_argument("--mode", choices=sorted(MODES), default="rti", help="rti (default) or sqp")
    ap.add_argument("--json", help="write the per-step records and causes to this file")
    args = ap.parse_args()
    if not 20 <= args.steps <= 100_000 or not 2 <= args.repeats <= 50:
        ap.error(
            f"--steps must be 20..100000 and --repeats 2..50, got {args.steps}, {args.repeats}"
        )
    runs = [one_run(args.solver, args.mode, args.steps) for _ in range(args.repeats)]
    spread = step_minimum_spread(runs)
    step_min = np.min([r["plan_ms"] for r in runs], axis=0)
    doc: dict[str, Any] = {"args": vars(args), "spread": spread, "runs": []}
    for i, run in enumerate(runs):
        wall, cpu, ref = (np.array(run[k]) for k in ("plan_ms", "cpu_ms", "reference_ms"))
        slow = causes(run, step_min)
        tally = {
            c: sum(s["cause"] == c for s in slow) for c in ("work", "machine", "waiting", "gc")
        }
        normalized = cpu / machine_speed(run["reference_ms"])
        run["speed_normalized_cpu_p95_over_median"] = float(
            np.percentile(normalized, 95) / np.median(normalized)
        )
        print(
            f"run {i + 1}: median {np.median(wall):.2f} ms, p95/median wall "
            f"{np.percentile(wall, 95) / np.median(wall):.2f}, CPU "
            f"{np.percentile(cpu, 95) / np.median(cpu):.2f}; reference work p95/median "
            f"{np.percentile(ref, 95) / np.median(ref):.2f}, CPU over the reference's "
            f"{run['speed_normalized_cpu_p95_over_median']:.2f}; collections {run['collections']} "
            f"(in plans {sum(g > 0 for g in run['gc_ms'])}); slowest {len(slow)} steps: {tally}"
        )
        for s in slow:
            print(
                f"   step {s['step']:4d}: {s['wall_ms']:.2f} ms wall, {s['cpu_ms']:.2f} CPU, "
                f"fastest of the runs {s['fastest_ms']:.2f}, {s['qps']} QP(s) "
                f"{s['iterations']} it, machine x{s['machine_slowdown']:.2f} -> {s['cause']}"
            )
        doc["runs"].append({**run, "slow_steps": slow})
    print(
        f"each step's fastest of {args.repeats} runs: p95/median "
        f"{spread['step_min_p95_over_median']:.2f} wall, "
        f"{spread['step_min_cpu_p95_over_median']:.2f} CPU; same work in every run: "
        f"{spread['same_work']}"
    )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(doc, fh)


if __name__ == "__main__":
    main()
