"""Render one episode per wall scenario as a small GIF for the docs (docs/img/walls_*.gif).

Each GIF shows the walls, the robot's route (dotted), the robot and its plan, the
people (grey and dotted while a wall hides them from the robot) and the predicted 2σ
ellipses, every second step at 60 dpi (each file well under 1.5 MB).

    python benchmarks/render_walls.py [--planner sqp] [--episode 0] [--out docs/img]
    python benchmarks/render_walls.py --scene doorway --episode 3 --suffix _worst
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sqpnav.sim import get_scenario, make_policy, run_episode
from sqpnav.sim.metrics import episode_metrics
from sqpnav.sim.render import render_episode

SCENES = ("hallway", "doorway", "blind_corner", "office")


def main(argv: list[str] | None = None) -> int:
    """Render the episodes and print their outcomes and file sizes."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--planner", default="sqp")
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--scene", default=",".join(SCENES))
    p.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs" / "img"))
    p.add_argument("--frame-step", type=int, default=2)
    p.add_argument("--dpi", type=float, default=60.0)
    p.add_argument("--suffix", default="", help="file name walls_<scene><suffix>.gif")
    args = p.parse_args(argv)
    out = Path(args.out)
    for name in [s for s in args.scene.split(",") if s]:
        sc = get_scenario(name)
        log = run_episode(sc, args.episode, make_policy(args.planner, sc), record_decisions=True)
        m = episode_metrics(log)
        path = out / f"walls_{name}{args.suffix}.gif"
        title = f"{name}, {args.planner}, episode {args.episode}: {log.outcome} at {log.time:.1f} s"
        render_episode(log, path, title=title, frame_step=args.frame_step, dpi=args.dpi)
        print(
            f"{name}: {log.outcome} in {log.time:.2f} s, min distance {m['min_distance']:.2f} m, "
            f"min wall {m['min_wall_distance']:.2f} m -> {path} "
            f"({path.stat().st_size / 1e6:.2f} MB)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
