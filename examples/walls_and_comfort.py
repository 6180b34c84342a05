"""Walls, a route through a door, and a comfort cost around a person standing by it.

    python examples/walls_and_comfort.py [--personal-space 2.0] [--out FILE.png] [--no-plot]

A 0.2 m wall with a 1.4 m door separates the robot from its goal straight behind it. The
wall is an occupancy grid (built from polygons here; ``sqpnav.maps.load_map_server`` reads
a ROS map_server YAML + PGM the same way) handed to the planner as its static map: every
stage of every plan carries linearized half-spaces from the nearest occupied cells, with
their own heavy slack (docs/maps.md). A ``RouteFollower`` plans a route through the door
on the inflated grid and turns it into the per-stage reference. A person stands beside
the door; the loop runs twice, without and with the personal-space comfort term
(``ComfortSettings(personal_space=...)``), and prints for each the arrival time, the
smallest clearance to the wall cells (the exact distance of the driven path to the
occupied cell squares, not the planner's linearized rows) and the smallest distance to
the person. The figure shows the map, both paths and the person.
"""

from __future__ import annotations

import argparse

import numpy as np

from sqpnav import GaussianPrediction, Planner, PlannerConfig
from sqpnav.config import ComfortSettings
from sqpnav.maps import OccupancyGrid, RouteFollower
from sqpnav.models import Unicycle

# ---------------------------------------------------------------- parameters
WALLS = [  # [m] a wall along y = 0 with a door at x in [1.3, 2.7]
    [(-5.0, -0.1), (1.3, -0.1), (1.3, 0.1), (-5.0, 0.1)],
    [(2.7, -0.1), (6.0, -0.1), (6.0, 0.1), (2.7, 0.1)],
]
BOUNDS = (-5.0, -5.0, 6.0, 5.0)  # map extent [m]: x_min, y_min, x_max, y_max
RESOLUTION = 0.05  # [m per cell]
START = (0.0, -3.5, np.pi / 2)  # [m, m, rad]
GOAL = (0.0, 3.5)  # [m]
PERSON = (2.3, 0.9)  # a person standing beside the door, on the far side [m]
PERSON_RADIUS = 0.3  # [m]
ROBOT_RADIUS = 0.25  # [m]
STEPS = 200  # control steps of DT
DT = 0.1  # [s]


def run(personal_space: float) -> dict[str, object]:
    """One closed loop through the door; the path and its figures."""
    grid = OccupancyGrid.from_polygons(WALLS, RESOLUTION, BOUNDS)
    config = PlannerConfig(
        dt=DT, robot_radius=ROBOT_RADIUS, time_budget_ms=None,
        comfort=ComfortSettings(personal_space=personal_space),
    )  # fmt: skip
    planner = Planner(config, static_map=grid)
    follower = RouteFollower(grid, GOAL, clearance=ROBOT_RADIUS + 0.1, horizon=config.horizon)
    person = GaussianPrediction.constant_velocity(
        [[*PERSON, 0.0, 0.0]], [np.diag([0.05**2, 0.05**2, 0.05**2, 0.05**2])],
        [PERSON_RADIUS], horizon=config.horizon, dt=DT, q_pos=0.01, q_vel=0.02,
    )  # fmt: skip
    model, x = Unicycle(), np.array(START, dtype=float)
    path, arrival = [x[:2].copy()], None
    for step in range(STEPS):
        reference, carrot = follower.reference(x[:2], DT)
        result = planner.plan(x, carrot, person, reference=reference)
        x = model.step(x, result.control, DT)
        path.append(x[:2].copy())
        if np.hypot(*(x[:2] - GOAL)) < 0.2:
            arrival = (step + 1) * DT
            break
    xy = np.array(path)
    cells = planner.static_map  # the ObstacleCells the planner built once from the grid
    assert cells is not None
    return {
        "path": xy,
        "arrival": arrival,
        "wall_clearance": float(cells.clearance(xy).min() - ROBOT_RADIUS),
        "person_distance": float(np.hypot(*(xy - PERSON).T).min() - ROBOT_RADIUS - PERSON_RADIUS),
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument(
        "--personal-space", type=float, default=2.0,
        help="weight of the personal-space term in the second run (>= 0)",
    )  # fmt: skip
    ap.add_argument("--out", default="walls_and_comfort.png", help="figure path (PNG)")
    ap.add_argument("--no-plot", action="store_true", help="print only, no figure")
    args = ap.parse_args(argv)
    if args.personal_space < 0:
        ap.error(f"--personal-space must be >= 0, got {args.personal_space}")

    runs = {
        "no comfort": run(0.0),
        f"personal space {args.personal_space:g}": run(args.personal_space),
    }
    for name, r in runs.items():
        arrival = "not reached" if r["arrival"] is None else f"{r['arrival']:.1f} s"
        print(
            f"{name}: goal {arrival}, wall clearance (grid cells) {r['wall_clearance']:.3f} m, "
            f"gap to the person {r['person_distance']:.3f} m"
        )
    if args.no_plot:
        return
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 5))
    for wall in WALLS:
        ax.fill(*np.array(wall).T, color="0.3")
    for (name, r), colour in zip(runs.items(), ("tab:blue", "tab:orange"), strict=True):
        ax.plot(*np.asarray(r["path"]).T, color=colour, label=name)
    ax.add_patch(plt.Circle(PERSON, PERSON_RADIUS, color="tab:red", alpha=0.5, label="person"))
    ax.plot(*GOAL, "k*", ms=12, label="goal")
    ax.set(xlim=(-2.5, 4.5), ylim=(-4, 4), aspect="equal", xlabel="x [m]", ylabel="y [m]")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
