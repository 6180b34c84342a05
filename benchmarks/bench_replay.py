"""Closed loop among recorded people (ETH/UCY replay), every planner on the same episodes.

Robot 0.3 m, people 0.3 m, v_max 1 m/s; people detected within 6 m with 0.1 m noise
and 5 % misses, through sqpnav's tracker. Arms (name: planner and options):

- ``sqp``: the SQP policy with the recorded-people prediction (leave-one-scene-out fit
  + online conformal scale, ``motion_model="recorded"``) and the least-risk rule when
  no plan meets every constraint (``no_safe_plan="least_risk"``);
- ``sqp_motion``: ``sqp`` with the fitted mean prediction instead of constant velocity
  (``motion_model="recorded_motion"``, :mod:`sqpnav.prediction.fitted`);
- ``sqp_keep``: the same prediction, slack plans executed as they are;
- ``sqp_confirmed``: ``sqp`` planning on the confirmed tracks only (no
  :class:`~sqpnav.sim.tentative.TentativePeople` for the people not yet confirmed);
- ``sqp_crowd``: the crowd benchmark's SQP policy unchanged (ORCA-fitted prediction);
- ``sqp_backup``: ``sqp`` allowed to reverse (``v_bounds = (−0.5, 1)``);
- ``sqp_holonomic``: ``sqp`` planning for and driving a holonomic robot
  (:class:`~sqpnav.models.Holonomic`, speed ≤ v_max in any direction);
- ``deterministic``: the SQP with δ → 0.5 on the same prediction;
- ``sampling``, ``orca``, ``straight``: the baselines.

    python benchmarks/bench_replay.py --episodes 100 \
        --arms sqp,deterministic,sampling,orca,straight \
        --json replay.json [--workers 2] [--scene eth,hotel,zara1]

Prints one table per scene and pooled (success, collision, of which unavoidable,
timeout, nav time, path length, min clearance, plan ms median / p95), and the
collisions with a person who had been in the recording for less than
``APPEARED_TIME`` (1 s) before (``appeared``: the tracker needs 3 detections, 0.5 s,
to confirm a track, and the robot at least one more step to react).
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
import time
from typing import Any

from sqpnav.sim import SensingConfig, get_scenario, make_tasks, run_sweep, summarize
from sqpnav.sim.runner import public_rows, restore_step_times, step_times

ARMS: dict[str, tuple[str, dict[str, Any]]] = {
    "sqp": ("sqp", {"motion_model": "recorded", "no_safe_plan": "least_risk"}),
    "sqp_motion": ("sqp", {"motion_model": "recorded_motion", "no_safe_plan": "least_risk"}),
    "sqp_keep": ("sqp", {"motion_model": "recorded"}),
    "sqp_confirmed": (
        "sqp",
        {"motion_model": "recorded", "no_safe_plan": "least_risk", "tentative_people": False},
    ),
    "sqp_crowd": ("sqp", {}),
    "sqp_backup": (
        "sqp",
        {"motion_model": "recorded", "no_safe_plan": "least_risk", "v_bounds": (-0.5, 1.0)},
    ),
    "sqp_holonomic": (
        "sqp",
        {"motion_model": "recorded", "no_safe_plan": "least_risk", "robot_model": "holonomic"},
    ),
    "deterministic": ("deterministic", {"motion_model": "recorded"}),
    "sampling": ("sampling", {}),
    "orca": ("orca", {}),
    "straight": ("straight", {}),
}

COLUMNS = (
    "success",
    "collision",
    "unavoidable",
    "avoidable_collision",
    "timeout",
    "nav_time",
    "path_length",
    "min_distance",
    "plan_ms_median",
    "plan_ms_p95",
    "plan_cpu_ms_p95",
)


#: a collision with a person present for less than this [s] counts as ``appeared``
APPEARED_TIME = 1.0


def appeared_counts(rows: list[dict[str, Any]]) -> dict[tuple[str, str], tuple[int, int]]:
    """Per (planner, scenario): collisions with a person that had just appeared, and of
    those the ones classified avoidable."""
    out: dict[tuple[str, str], tuple[int, int]] = {}
    for r in rows:
        key = (r["planner"], r["scenario"])
        a, b = out.get(key, (0, 0))
        t = r.get("collider_present_time")
        if r.get("collision") and t is not None and t < APPEARED_TIME:
            a += 1
            b += int(bool(r.get("avoidable_collision")))
        out[key] = (a, b)
    return out


def merged_rows(paths: list[str]) -> list[dict[str, Any]]:
    """The episode rows of several result files (each episode's plan times restored)."""
    rows: list[dict[str, Any]] = []
    for path in paths:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
        chunk = [dict(r) for r in data["episodes"]]
        restore_step_times(chunk, data)
        rows.extend(chunk)
    return rows


def _fmt(v: Any) -> str:
    return "-" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))


def _save_partial(
    arm: str,
    before: list[dict[str, Any]],
    done: dict[int, dict[str, Any]],
    sensing: SensingConfig,
    path: str | None,
    indices: list[int],
    chunk: list[dict[str, Any]],
) -> None:
    """``run_sweep``'s ``on_rows``: write what the run has so far."""
    for i, r in zip(indices, chunk, strict=True):
        done[i] = dict(r, planner=arm)
    _report(before + [done[i] for i in sorted(done)], sensing, path, final=False)


def _report(
    rows: list[dict[str, Any]], sensing: SensingConfig, path: str | None, final: bool
) -> None:
    """Print the table (``final``) and write the JSON (after every arm: a long run keeps
    what it has)."""
    summary = summarize(rows)
    pooled_rows = [dict(r, scenario="pooled") for r in rows]
    summary += summarize(pooled_rows)
    appeared = appeared_counts(rows + pooled_rows)
    if final:
        print("| planner | scene | " + " | ".join(COLUMNS) + " | appeared (avoidable) |")
        print("| --- | --- |" + " --- |" * (len(COLUMNS) + 1))
    for s in summary:
        a, b = appeared.get((s["planner"], s["scenario"]), (0, 0))
        s["appeared_collisions"], s["appeared_avoidable"] = a, b
        if final:
            cells = [_fmt(s.get(c)) for c in COLUMNS]
            print(f"| {s['planner']} | {s['scenario']} | " + " | ".join(cells) + f" | {a} ({b}) |")
    if path:
        with open(path, "w", encoding="utf-8") as f:
            json.dump(
                {
                    "summary": summary,
                    "episodes": public_rows(rows),
                    **step_times(rows),
                    "arms": {a: [ARMS[a][0], repr(ARMS[a][1])] for a in ARMS},
                    "sensing": sensing.to_dict() | {"detection_range": 6.0},
                },
                f,
                indent=1,
                default=str,
            )


def main(argv: list[str] | None = None) -> int:
    """Run the arms and print the tables."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--arms", default="sqp,deterministic,sampling,orca,straight")
    p.add_argument("--scene", default="eth,hotel,zara1")
    p.add_argument(
        "--seed-offset",
        type=int,
        default=0,
        help="first episode index (default 0: episodes 0..K-1; development runs use others)",
    )
    p.add_argument("--workers", type=int, default=2)
    p.add_argument(
        "--chunk-size",
        type=int,
        default=None,
        help="episodes per job: the JSON is rewritten after each (default: the runner's)",
    )
    p.add_argument("--json", default=None)
    p.add_argument(
        "--report",
        default=None,
        metavar="FILE[,FILE...]",
        help="run nothing: print the tables of these JSON files together (arms run apart); "
        "with --json, write them as one file",
    )
    args = p.parse_args(argv)
    if args.episodes < 1 or args.seed_offset < 0 or args.workers < 1:
        p.error("--episodes and --workers must be >= 1 and --seed-offset >= 0")
    if args.chunk_size is not None and args.chunk_size < 1:
        p.error(f"--chunk-size must be >= 1, got {args.chunk_size}")
    sensing = SensingConfig(
        mode="tracker", detection_std=0.1, detection_range=6.0, miss_probability=0.05
    )
    if args.report:
        rows = merged_rows(args.report.split(","))
        _report(rows, sensing, args.json, final=True)
        return 0
    scenarios = [get_scenario(s) for s in args.scene.split(",") if s]
    rows = []
    for arm in [a for a in args.arms.split(",") if a]:
        planner, opts = ARMS[arm]
        t0 = time.perf_counter()
        tasks = make_tasks(
            scenarios, [planner], args.episodes, args.seed_offset, sensing, {planner: opts}
        )
        save = functools.partial(_save_partial, arm, list(rows), {}, sensing, args.json)
        arm_rows = run_sweep(tasks, workers=args.workers, chunk_size=args.chunk_size, on_rows=save)
        for r in arm_rows:
            r["planner"] = arm
        rows += arm_rows
        print(f"{arm}: {len(arm_rows)} episodes in {time.perf_counter() - t0:.0f} s", flush=True)
        _report(rows, sensing, args.json, final=False)
    _report(rows, sensing, args.json, final=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
