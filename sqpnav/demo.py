"""The built-in demo: two pedestrians crossing the robot's path, in closed loop.

The robot starts at the origin facing +x, the goal is (6, 0); pedestrian 1
starts at (3, 1) walking at 0.6 m/s toward −y, pedestrian 2 at (4, −1.2)
walking at 0.7 m/s toward +y (docs/crowd_benchmark.md, scenario ``corridor``).
The pedestrians move with
their true constant velocity; every step the robot receives their current
positions and velocities with the demo's track covariance
(σ_pos = 0.15 m, σ_vel = 0.3 m/s) and predicts them forward with the
constant-velocity model (``q_pos``, ``q_vel`` per-step noise).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TextIO

import numpy as np

from sqpnav._validation import nonnegative, positive_int
from sqpnav.config import PlannerConfig
from sqpnav.models.unicycle import Unicycle
from sqpnav.planner import Planner, PlanResult
from sqpnav.prediction.gaussian import GaussianPrediction

__all__ = ["DemoResult", "demo_scenario", "plot_demo", "run_demo"]

#: the demo's pedestrians: [x, y, vx, vy] [m, m, m/s, m/s]
DEMO_PEDESTRIANS = np.array([[3.0, 1.0, 0.0, -0.6], [4.0, -1.2, 0.0, 0.7]])
DEMO_RADII = np.array([0.35, 0.35])
DEMO_TRACK_COV = np.diag([0.15**2, 0.15**2, 0.3**2, 0.3**2])
DEMO_GOAL = np.array([6.0, 0.0])


def demo_scenario() -> dict[str, np.ndarray]:
    """The demo's initial robot state, goal, pedestrian states and radii."""
    return {
        "state": np.zeros(3),
        "goal": DEMO_GOAL.copy(),
        "pedestrians": DEMO_PEDESTRIANS.copy(),
        "radii": DEMO_RADII.copy(),
    }


@dataclass
class DemoResult:
    """Closed-loop record of the demo (T steps, T >= 1).

    ``robot`` (T+1, 3) states ``[x, y, θ]`` [m, m, rad], ``pedestrians``
    (T+1, 2, 2) positions [m], ``plans`` the PlanResult of every step,
    ``clearance`` (T+1,) distance to the nearest pedestrian minus both radii
    [m] along the true motion, ``reached`` whether the goal was reached,
    ``collisions`` the number of entries of ``clearance`` below zero,
    ``plan_ms`` (T,) planning time per step [ms], ``dt`` the step [s],
    ``predictions`` the prediction handed to the planner at every step.
    """

    robot: np.ndarray
    pedestrians: np.ndarray
    plans: list[PlanResult]
    clearance: np.ndarray
    reached: bool
    collisions: int
    plan_ms: np.ndarray
    dt: float = 0.1
    predictions: list[GaussianPrediction] = field(default_factory=list)

    def summary(self) -> dict[str, float | int | bool | str]:
        """Headline numbers as a JSON-friendly dict.

        Keys: ``reached`` (bool), ``steps``, ``time_s`` [s], ``collisions``,
        ``min_clearance_m`` [m], ``median_plan_ms``, ``max_plan_ms`` [ms] and
        ``statuses`` (``"status: count, ..."`` over the steps).
        """
        statuses: dict[str, int] = {}
        for p in self.plans:
            statuses[p.status.value] = statuses.get(p.status.value, 0) + 1
        return {
            "reached": self.reached,
            "steps": len(self.plans),
            "time_s": round(len(self.plans) * self.dt, 6),
            "collisions": self.collisions,
            "min_clearance_m": float(self.clearance.min()),
            "median_plan_ms": float(np.median(self.plan_ms)),
            "max_plan_ms": float(np.max(self.plan_ms)),
            "statuses": ", ".join(f"{k}: {v}" for k, v in sorted(statuses.items())),
        }


def run_demo(
    config: PlannerConfig | None = None,
    max_steps: int = 200,
    q_pos: float = 0.05,
    q_vel: float = 0.05,
    goal_tolerance: float = 0.1,
    out: TextIO | None = None,
) -> DemoResult:
    """Run the closed loop until the goal is within ``goal_tolerance`` [m] or ``max_steps``.

    Parameters
    ----------
    config : PlannerConfig, optional
        The planner's configuration (default: ``PlannerConfig()``; step ``dt`` [s]).
    max_steps : int
        Closed-loop steps at most (>= 1).
    q_pos, q_vel : float
        Per-step process noise of the constant-velocity prediction [m], [m/s] (>= 0).
    goal_tolerance : float
        The run ends when the robot is this close to the goal [m] (>= 0).
    out : text stream, optional
        Receives one line per step when given.

    Raises
    ------
    ConfigError
        Naming the argument when one is out of range.
    """
    positive_int("max_steps", max_steps)
    nonnegative("q_pos", q_pos)
    nonnegative("q_vel", q_vel)
    nonnegative("goal_tolerance", goal_tolerance)
    cfg = config if config is not None else PlannerConfig()
    planner = Planner(cfg)
    model = Unicycle()
    sc = demo_scenario()
    x, goal, peds, radii = sc["state"], sc["goal"], sc["pedestrians"], sc["radii"]
    robot = [x.copy()]
    ped_pos = [peds[:, :2].copy()]
    plans: list[PlanResult] = []
    preds: list[GaussianPrediction] = []
    ms: list[float] = []
    clear = [float(np.min(np.linalg.norm(peds[:, :2] - x[:2], axis=1) - radii - cfg.robot_radius))]
    if out is not None:
        out.write(
            f"{'t[s]':>6} {'v[m/s]':>7} {'w[rad/s]':>8} {'clear[m]':>9} "
            f"{'margin[m]':>9} {'ms':>7}  status\n"
        )
    reached = False
    for step in range(max_steps):
        pred = GaussianPrediction.constant_velocity(
            peds, np.stack([DEMO_TRACK_COV] * len(peds)), radii, cfg.horizon, cfg.dt, q_pos, q_vel
        )
        t0 = time.perf_counter()
        res = planner.plan(x, goal, pred)
        ms.append((time.perf_counter() - t0) * 1e3)
        plans.append(res)
        preds.append(pred)
        x = model.step(x, res.control, cfg.dt)
        peds = peds.copy()
        peds[:, :2] += cfg.dt * peds[:, 2:]
        robot.append(x.copy())
        ped_pos.append(peds[:, :2].copy())
        d = float(np.min(np.linalg.norm(peds[:, :2] - x[:2], axis=1) - radii - cfg.robot_radius))
        clear.append(d)
        if out is not None:
            out.write(
                f"{(step + 1) * cfg.dt:6.2f} {res.control[0]:7.3f} {res.control[1]:8.3f} "
                f"{d:9.3f} {res.min_margin:9.3f} {ms[-1]:7.2f}  {res.status.value}\n"
            )
        if np.linalg.norm(x[:2] - goal) <= goal_tolerance:
            reached = True
            break
    clearance = np.asarray(clear)
    return DemoResult(
        robot=np.asarray(robot),
        pedestrians=np.asarray(ped_pos),
        plans=plans,
        clearance=clearance,
        reached=reached,
        collisions=int(np.sum(clearance < 0.0)),
        plan_ms=np.asarray(ms),
        dt=cfg.dt,
        predictions=preds,
    )


def plot_demo(result: DemoResult, path: str, every: int = 10) -> None:
    """Trajectories, the plan every ``every`` steps and the first prediction's 2σ ellipses (PNG)."""
    from sqpnav.viz import covariance_ellipse, require_matplotlib

    plt = require_matplotlib()
    fig, ax = plt.subplots(figsize=(8, 5))
    ax.plot(result.robot[:, 0], result.robot[:, 1], "k-", lw=2, label="robot")
    colors = ["tab:red", "tab:blue", "tab:green", "tab:purple"]
    for j in range(result.pedestrians.shape[1]):
        c = colors[j % len(colors)]
        ax.plot(
            result.pedestrians[:, j, 0],
            result.pedestrians[:, j, 1],
            "--",
            color=c,
            label=f"pedestrian {j + 1}",
        )
    for i in range(0, len(result.plans), every):
        plan = result.plans[i]
        ax.plot(plan.states[:, 0], plan.states[:, 1], "-", color="0.6", lw=0.8)
        ax.plot(*plan.states[0, :2], "o", color="0.3", ms=3)
    # the prediction of the first step: 2σ ellipses now, half-way and at the horizon
    pred = result.predictions[0]
    for j in range(pred.num_obstacles):
        for k in range(0, pred.horizon + 1, max(1, pred.horizon // 2)):
            e = covariance_ellipse(pred.means[j, k], pred.covariances[j, k], 2.0)
            ax.plot(e[:, 0], e[:, 1], color=colors[j % len(colors)], lw=0.8, alpha=0.7)
    ax.plot(*DEMO_GOAL, "k*", ms=14, label="goal")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("sqpnav demo: robot, plans every 1 s (grey), first prediction's 2σ ellipses")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
