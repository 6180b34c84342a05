"""Crowd benchmark on the wall scenarios: every arm on the same seeds, comfort terms on/off.

Scenarios: ``hallway``, ``doorway``, ``blind_corner``, ``office`` (docs/walls.md), seeds
``1000 + i``, ground-truth sensing with occluding walls. Arms (name: planner and options):

- ``sqp``: the SQP policy with the map (static-obstacle term) and the route reference;
- ``sqp_comfort``: the same with the three comfort terms on (``COMFORT``: personal
  space, time to collision, spatiotemporal clearance);
- ``sqp_no_give_way``: ``sqp`` without the route follower's give-way rule at doors
  (``sqpnav.maps.GiveWay``; ``sqp_policy(give_way=False)``);
- ``sqp_keep``: ``sqp`` with slack plans executed as they are (``no_safe_plan="keep"``,
  no least-risk rule);
- ``sqp_delta05``: ``sqp`` at a per-constraint risk δ = 0.05 instead of 0.01;
- ``sqp_reactive``: ``sqp`` with the interaction-aware prediction: people deflecting from
  the robot's previous plan by gains estimated online (``sqp_policy(reactive="plan")``; the
  wall scenes' default for part of session 12, ``WALL_REACTIVE``, off again: docs/walls.md);
- ``sqp_not_reactive``: ``sqp`` with ``sqp_policy(reactive=False)`` explicitly (the same
  as ``sqp`` while ``WALL_REACTIVE`` is off);
- ``sqp_reactive_ref``: ``sqp`` with people deflecting from the reference the robot is
  about to track instead (``sqp_policy(reactive="reference")``);
- ``deterministic``: the SQP with δ → 0.5 (the static term too);
- ``sampling``: the sampling MPC baseline with the map as a cost, on a carrot of the route;
- ``orca``: CrowdNav's ORCA robot with the walls as ORCA obstacles, on a carrot of the route;
- ``straight``: straight at the goal (a lower bound).

``--offset 5000`` runs development episodes 5000.. instead of the benchmark's 0...
The rows are saved to ``--json`` after every chunk; a rerun with the same file skips the
episodes already there (so a long sweep survives an interruption). ``--markdown`` writes
the summary table (``sqpnav.cli.sim.markdown_table``).

    nice -n 10 python benchmarks/bench_walls.py --episodes 300 --workers 1 \
        --arms sqp,sqp_comfort,deterministic,sampling,orca,straight \
        --json walls.json --markdown walls.md
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from sqpnav.cli.sim import markdown_table
from sqpnav.config import ComfortSettings
from sqpnav.sim import get_scenario, make_tasks, run_sweep, summarize
from sqpnav.sim.runner import public_rows, restore_step_times, step_times

SCENES = ("hallway", "doorway", "blind_corner", "office")

#: the comfort terms' weights in the planner config (docs/maps.md "Comfort terms"): the
#: values of tests/test_comfort_terms.py's closed loop with all three on
COMFORT: dict[str, Any] = {
    "comfort": ComfortSettings(personal_space=2.0, clearance=30.0, ttc=1.0),
}

ARMS: dict[str, tuple[str, dict[str, Any]]] = {
    "sqp": ("sqp", {}),
    "sqp_comfort": ("sqp", COMFORT),
    "sqp_no_give_way": ("sqp", {"give_way": False}),
    "sqp_keep": ("sqp", {"no_safe_plan": "keep"}),
    "sqp_delta05": ("sqp", {"delta": 0.05}),
    "sqp_reactive": ("sqp", {"reactive": "plan"}),
    "sqp_not_reactive": ("sqp", {"reactive": False}),
    "sqp_reactive_ref": ("sqp", {"reactive": "reference"}),
    "deterministic": ("deterministic", {}),
    "sampling": ("sampling", {}),
    "orca": ("orca", {}),
    "straight": ("straight", {}),
}

#: the arms asked for by name only (variants of the risk handling and of the prediction)
NAMED_ONLY = (
    "sqp_keep",
    "sqp_delta05",
    "sqp_reactive",
    "sqp_not_reactive",
    "sqp_reactive_ref",
)
#: the arms a sweep runs unless ``--arms`` says otherwise
DEFAULT_ARMS = tuple(a for a in ARMS if a not in NAMED_ONLY)


def _key(row: dict[str, Any]) -> tuple[str, str, int]:
    return (row["planner"], row["scenario"], int(row["episode"]))


def _save(path: Path, rows: list[dict[str, Any]], meta: dict[str, Any]) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    report = {"summary": summarize(rows), "episodes": public_rows(rows), **meta}
    report.update(step_times(rows))
    tmp.write_text(json.dumps(report, indent=1, default=str), encoding="utf-8")
    os.replace(tmp, path)


def _load(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    report = json.loads(path.read_text(encoding="utf-8"))
    rows = report.get("episodes", [])
    restore_step_times(rows, report)
    return rows


def main(argv: list[str] | None = None) -> int:
    """Run the arms on the wall scenarios and print / write the tables."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--episodes", type=int, default=300)
    p.add_argument("--offset", type=int, default=0, help="first episode index (development: 5000)")
    p.add_argument("--arms", default=",".join(DEFAULT_ARMS))
    p.add_argument("--scene", default=",".join(SCENES))
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--json", default=None)
    p.add_argument("--markdown", default=None)
    args = p.parse_args(argv)
    arms = [a for a in args.arms.split(",") if a]
    bad = [a for a in arms if a not in ARMS]
    if bad:
        p.error(f"unknown arm(s) {bad}; known: {', '.join(ARMS)}")
    scenarios = [get_scenario(s) for s in args.scene.split(",") if s]
    path = Path(args.json) if args.json else None
    rows = _load(path) if path else []
    done = {_key(r) for r in rows}
    meta = {
        "arms": {a: [ARMS[a][0], ARMS[a][1]] for a in arms},
        "scenarios": [sc.to_dict() for sc in scenarios],
        "episodes_per_arm": args.episodes,
    }
    for arm in arms:
        planner, opts = ARMS[arm]
        for sc in scenarios:
            tasks = make_tasks([sc], [planner], args.episodes, args.offset, None, {planner: opts})
            todo = [t for t in tasks if (arm, sc.name, t.index) not in done]
            if not todo:
                continue
            t0, c0 = time.perf_counter(), time.process_time()

            def on_rows(_idx: list[int], new: list[dict[str, Any]], arm: str = arm) -> None:
                for r in new:
                    r["planner"] = arm
                rows.extend(new)
                if path:
                    _save(path, rows, meta)

            run_sweep(todo, workers=args.workers, on_rows=on_rows)
            print(
                f"{arm} / {sc.name}: {len(todo)} episodes in {time.perf_counter() - t0:.0f} s "
                f"wall, {time.process_time() - c0:.0f} s CPU (this process)",
                flush=True,
            )
    summary = summarize(
        sorted(
            rows,
            key=lambda r: (arms.index(r["planner"]) if r["planner"] in arms else 99, r["scenario"]),
        )
    )
    table = markdown_table(summary)
    print(table)
    if args.markdown:
        Path(args.markdown).write_text(table, encoding="utf-8")
    if path:
        _save(path, rows, meta)
    return 0


if __name__ == "__main__":
    sys.exit(main())
