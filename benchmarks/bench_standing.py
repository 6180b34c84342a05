"""Who stands, for the route round standing people: the speed rule alone against the stay rule.

Runs the SQP policy on the same episodes with two :class:`sqpnav.sim.standing.StandingDetour`
arms, one after the other, and prints success / collision / timeout per arm and the
episodes whose outcome differs:

- ``speed``: people slower than 0.1 m/s for 1 s stand (``stay_radius=None``);
- ``stay``: also a person whose sensed positions over the last ``--stay-time`` seconds
  all lie within ``--stay-radius`` of the position now (the default detour).

Square and circle crossing take the crowd benchmark's SQP policy; the recorded scenes
(``eth``, ``hotel``, ``zara1``) the recorded-people benchmark's ``sqp`` arm (calibrated
prediction, tracker sensing: ``benchmarks/bench_replay.py``).

Examples
--------
::

    python benchmarks/bench_standing.py --scenario square_crossing --humans 20 \\
        --episodes 120 --seed-offset 5000 --workers 1
    python benchmarks/bench_standing.py --scenario eth,hotel,zara1 --episodes 60 \\
        --seed-offset 2000 --workers 1
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from sqpnav.sim import SensingConfig, get_scenario, make_tasks, run_sweep
from sqpnav.sim.adapters import default_horizon
from sqpnav.sim.standing import StandingDetour

REPLAY_SCENES = ("eth", "hotel", "zara1")
OUTCOMES = ("success", "collision", "timeout")


def main(argv: list[str] | None = None) -> int:
    """Run both arms and print their counts and the changed episodes."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--scenario", default="square_crossing", help="scenario name(s), comma list")
    p.add_argument("--humans", type=int, default=20, help="people (crossing scenarios), 1..100")
    p.add_argument("--episodes", type=int, default=40, help="episodes per scenario, 1..10000")
    p.add_argument("--seed-offset", type=int, default=5000, help="first episode index, >= 0")
    p.add_argument("--arms", default="speed,stay", help="comma list of: speed, stay")
    p.add_argument("--stay-radius", type=float, default=0.4, help="stay arm's radius [m], > 0")
    p.add_argument("--stay-time", type=float, default=2.0, help="stay arm's window [s], > 0")
    p.add_argument("--workers", type=int, default=1, help="worker processes, 1..64")
    p.add_argument("--json", default=None, help="write the rows here")
    args = p.parse_args(argv)
    if not 1 <= args.humans <= 100 or not 1 <= args.episodes <= 10000:
        p.error("--humans must be in 1..100 and --episodes in 1..10000")
    if args.seed_offset < 0 or not 1 <= args.workers <= 64:
        p.error("--seed-offset must be >= 0 and --workers in 1..64")
    if not (args.stay_radius > 0 and args.stay_time > 0):
        p.error(
            f"--stay-radius and --stay-time must be > 0, got {args.stay_radius}, {args.stay_time}"
        )
    arms = [a for a in args.arms.split(",") if a]
    if not arms or any(a not in ("speed", "stay") for a in arms):
        p.error(f"--arms must be a comma list of speed, stay; got {args.arms!r}")
    names = [s for s in args.scenario.split(",") if s]
    scenarios = [
        get_scenario(s) if s in REPLAY_SCENES else get_scenario(s, humans=args.humans)
        for s in names
    ]
    replay = [s in REPLAY_SCENES for s in names]
    if any(replay) and not all(replay):
        p.error("--scenario: recorded scenes and crossing scenarios run apart")
    sensing = None
    base: dict[str, Any] = {}
    if all(replay):
        sensing = SensingConfig(
            mode="tracker", detection_std=0.1, detection_range=6.0, miss_probability=0.05
        )
        base = {"motion_model": "recorded", "no_safe_plan": "least_risk"}
    sc = scenarios[0]
    outcomes: dict[str, dict[tuple[str, int], str]] = {}
    all_rows: list[dict[str, Any]] = []
    for arm in arms:
        radius = None if arm == "speed" else args.stay_radius
        detour = StandingDetour(
            sc.v_max, default_horizon(sc.dt), sc.dt, stay_radius=radius, stay_time=args.stay_time
        )
        opts = {**base, "standing_detour": detour}
        tasks = make_tasks(
            scenarios, ["sqp"], args.episodes, args.seed_offset, sensing, {"sqp": opts}
        )
        t0 = time.perf_counter()
        rows = run_sweep(tasks, workers=args.workers)
        outcomes[arm] = {(r["scenario"], r["episode"]): r["outcome"] for r in rows}
        counts = " / ".join(str(sum(r["outcome"] == o for r in rows)) for o in OUTCOMES)
        avoidable = sum(bool(r["avoidable_collision"]) for r in rows)
        print(
            f"{arm}: success / collision / timeout {counts}, avoidable {avoidable} "
            f"({len(rows)} episodes, {time.perf_counter() - t0:.0f} s)",
            flush=True,
        )
        all_rows += [
            {k: v for k, v in r.items() if not k.startswith("_")} | {"arm": arm} for r in rows
        ]
    if len(arms) == 2:
        a, b = (outcomes[x] for x in arms)
        for key in sorted(a):
            if a[key] != b[key]:
                print(f"  {key[0]} {key[1]}: {arms[0]} {a[key]} -> {arms[1]} {b[key]}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(all_rows, f, indent=1, default=str)
    return 0


if __name__ == "__main__":
    sys.exit(main())
