"""Render the worst episodes of a ``bench_replay.py`` run as GIFs.

Reads the JSON of ``benchmarks/bench_replay.py``, picks, for one arm, the
collisions classified avoidable (smallest minimum clearance first; then the
unavoidable ones if there are fewer), reruns each episode with the same
planner, options and sensing (episodes are deterministic) and writes
``<out>/replay_<arm>_<scene>_<episode>.gif`` with the plans and the predicted
2σ ellipses. Prints one line per episode: scene, episode, outcome, kind, how
long the colliding person had been in the recording.

    python benchmarks/render_replay_worst.py replay.json --arm sqp --count 3 --out docs/img
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sqpnav.sim import SensingConfig, get_scenario
from sqpnav.sim.planners import make_policy
from sqpnav.sim.render import render_episode
from sqpnav.sim.world import run_episode


def main(argv: list[str] | None = None) -> int:
    """Pick and render; exit 1 when the run has no episode of the arm."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_replay import ARMS  # the arms of the run, from the script beside this one

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("report")
    p.add_argument("--arm", default="sqp")
    p.add_argument("--count", type=int, default=3)
    p.add_argument("--out", default=".")
    p.add_argument("--fps", type=int, default=8)
    args = p.parse_args(argv)
    with open(args.report, encoding="utf-8") as f:
        report = json.load(f)
    rows = [r for r in report["episodes"] if r["planner"] == args.arm]
    if not rows:
        print(f"no episodes of arm {args.arm!r} in {args.report}", file=sys.stderr)
        return 1
    collided = [r for r in rows if r["collision"]]
    collided.sort(key=lambda r: (not r["avoidable_collision"], r["min_distance"] or 0.0))
    sensing = SensingConfig(
        mode="tracker", detection_std=0.1, detection_range=6.0, miss_probability=0.05
    )
    planner, opts = ARMS[args.arm]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for r in collided[: args.count]:
        sc = get_scenario(r["scenario"])
        policy = make_policy(planner, sc, dict(opts))
        log = run_episode(sc, int(r["episode"]), policy, sensing, record_decisions=True)
        name = out / f"replay_{args.arm}_{r['scenario']}_{r['episode']}.gif"
        title = f"{args.arm} · {r['scenario']} episode {r['episode']} · {log.outcome}"
        if log.collision:
            title += f" ({log.collision})"
        render_episode(log, name, fps=args.fps, title=title)
        print(
            r["scenario"],
            r["episode"],
            log.outcome,
            log.collision,
            r.get("collider_present_time"),
            name,
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
