"""Closed loop through a crossing crowd: predict, plan, apply the first control, repeat.

    python examples/crossing_crowd.py [--people 6] [--steps 90] [--seed 0] [--no-plot]

The robot drives from (0, 0) to (8, 0) while ``--people`` pedestrians cross its path in
both directions. The people walk at about 1 m/s and change their velocity a little every
step (a random walk, seeded); the robot does not know their future, only their present
state with an uncertainty. Each control period the script predicts every person as a
constant-velocity Gaussian (the closed form of docs/theory.md), calls
``planner.plan`` (warm-started from the previous plan), and moves the robot with the
first control through the unicycle model. It prints one line per second and a summary
(goal reached, smallest clearance between the robot's and a person's disc, statuses,
median planning time); the figure shows the paths, coloured by time, and the clearance
and speed over time.
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

import sqpnav

# ---------------------------------------------------------------- parameters
DT = 0.1  # control period [s]
HORIZON = 25  # stages (2.5 s)
GOAL = np.array([8.0, 0.0])  # [m]
ROBOT_RADIUS = 0.25  # [m]
PERSON_RADIUS = 0.3  # [m]
WALK_SPEED = 1.0  # [m/s]
VELOCITY_NOISE = 0.02  # per-step velocity change of the people, std per axis [m/s]
TRACK_COV = np.diag([0.05**2, 0.05**2, 0.1**2, 0.1**2])  # state uncertainty [m², m²/s²]
Q_POS, Q_VEL = 0.02, 0.05  # the prediction's per-step process noise [m], [m/s]
GOAL_TOLERANCE = 0.2  # [m]


def crowd(rng: np.random.Generator, people: int) -> np.ndarray:
    """Initial states (people, 4) [x, y, vx, vy]: half walk up, half down, at x ∈ [2, 6]."""
    x = rng.uniform(2.0, 6.0, people)
    up = np.arange(people) % 2 == 0
    y = np.where(up, -rng.uniform(2.0, 4.0, people), rng.uniform(2.0, 4.0, people))
    vy = np.where(up, WALK_SPEED, -WALK_SPEED) * rng.uniform(0.8, 1.2, people)
    return np.column_stack([x, y, rng.normal(0.0, 0.1, people), vy])


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--people", type=int, default=6, help="pedestrians, >= 1")
    ap.add_argument("--steps", type=int, default=90, help="control steps at most")
    ap.add_argument("--seed", type=int, default=0, help="seed of the crowd")
    ap.add_argument("--solver", default="piqp", help="QP solver")
    ap.add_argument("--out", default="crossing_crowd.png", help="figure path (PNG)")
    ap.add_argument("--no-plot", action="store_true", help="print only, no figure")
    args = ap.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    people = crowd(rng, args.people)
    # no wall-clock time budget: with the default (dt / 2) a loaded machine cuts plans short
    # and the closed loop would depend on the load (docs/planner.md, the time budget)
    config = sqpnav.PlannerConfig(
        horizon=HORIZON, dt=DT, robot_radius=ROBOT_RADIUS, delta=0.01, solver=args.solver,
        time_budget_ms=None,
    )  # fmt: skip
    planner = sqpnav.Planner(config)
    model = sqpnav.Unicycle()
    x = np.zeros(3)
    robot, humans, clearance, speed, ms, statuses = [x], [people[:, :2]], [], [], [], Counter()
    for step in range(args.steps):
        prediction = sqpnav.GaussianPrediction.constant_velocity(
            people, [TRACK_COV] * len(people), [PERSON_RADIUS] * len(people),
            horizon=HORIZON, dt=DT, q_pos=Q_POS, q_vel=Q_VEL,
        )  # fmt: skip
        result = planner.plan(x, GOAL, prediction)
        statuses[result.status.value] += 1
        ms.append(result.timings["total"])
        x = model.step(x, result.control, DT)  # the robot moves with the first control
        people = people.copy()
        people[:, 2:] += rng.normal(0.0, VELOCITY_NOISE, (len(people), 2))
        people[:, :2] += DT * people[:, 2:]  # the people move on, whatever was predicted
        gap = np.linalg.norm(people[:, :2] - x[:2], axis=1) - ROBOT_RADIUS - PERSON_RADIUS
        robot.append(x)
        humans.append(people[:, :2])
        clearance.append(float(gap.min()))
        speed.append(float(result.control[0]))
        if step % 10 == 9:
            print(
                f"t = {(step + 1) * DT:4.1f} s  x = ({x[0]:5.2f}, {x[1]:5.2f})  "
                f"v = {result.control[0]:.2f} m/s  clearance {clearance[-1]:5.2f} m  "
                f"{result.status.value}"
            )
        if np.linalg.norm(x[:2] - GOAL) < GOAL_TOLERANCE:
            break
    reached = bool(np.linalg.norm(x[:2] - GOAL) < GOAL_TOLERANCE)
    print(f"goal reached: {reached} after {len(speed) * DT:.1f} s")
    print(f"smallest clearance: {min(clearance):.3f} m (negative = the discs overlapped)")
    print(f"statuses: {dict(statuses)}; median plan {np.median(ms):.2f} ms")

    if args.no_plot:
        return
    from sqpnav.viz import require_matplotlib

    plt = require_matplotlib()
    robot_xy, humans_xy = np.array(robot)[:, :2], np.array(humans)
    t = DT * np.arange(len(robot_xy))
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4.5), width_ratios=[1.4, 1])
    for j in range(humans_xy.shape[1]):
        ax.plot(*humans_xy[:, j].T, color="0.7", lw=0.8)
        ax.scatter(*humans_xy[:, j].T, c=t, s=6, cmap="viridis")
    sc = ax.scatter(*robot_xy.T, c=t, s=10, cmap="viridis", zorder=3)
    ax.plot(*robot_xy.T, color="C3", lw=2.0, label="robot", zorder=4)
    ax.plot(*GOAL, "*", ms=14, color="k", label="goal")
    fig.colorbar(sc, ax=ax, label="time [s]")
    ax.set_aspect("equal")
    ax.set_xlim(-1.0, 9.0)
    ax.set_ylim(-5.0, 5.0)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{args.people} crossing people, seed {args.seed}")
    ax.legend(fontsize=8, loc="upper left")
    ax2.plot(t[1:], clearance, label="clearance [m]")
    ax2.plot(t[1:], speed, label="v [m/s]")
    ax2.axhline(0.0, color="k", lw=0.8)
    ax2.set_xlabel("time [s]")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
