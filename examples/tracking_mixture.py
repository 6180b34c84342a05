"""Detections → tracker → mixture prediction → planner, for a pedestrian who may turn.

A pedestrian walks across the robot's path and, 1.5 s in, starts to turn
toward the robot's goal side. Noisy detections (with misses and clutter) feed
the multi-target tracker (:class:`sqpnav.tracking.Tracker`); every confirmed
track is expanded into four intentions — keep going, stop, turn left, turn
right (:func:`sqpnav.prediction.maneuver_modes`) — and the planner constrains
that mixture with one of the three strategies.

The figure has two panels: the first planning instant, with every mode's 2σ
ellipses and the plan of each strategy; and the closed loop with the chosen
strategy (executed robot path, true pedestrian path, detections).

Run::

    python examples/tracking_mixture.py --out tracking_mixture.png [--no-plot]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from sqpnav import MixturePrediction, Planner, PlannerConfig
from sqpnav.prediction import maneuver_modes
from sqpnav.tracking import ProcessNoise, Tracker

DT = 0.1  # [s] frame period = planning step
HORIZON = 25
GOAL = np.array([7.0, 0.0])  # [m]
WEIGHTS = {"straight": 0.5, "stop": 0.1, "left": 0.25, "right": 0.15}
MODE_COLORS = {
    "straight": "tab:blue",
    "stop": "tab:gray",
    "left": "tab:orange",
    "right": "tab:green",
}
STRATEGY_STYLES = {"envelope": ":", "modes": "--", "budget": "-"}


def pedestrian(t: float) -> np.ndarray:
    """True pedestrian state ``[x, y, vx, vy]`` at time ``t`` [s]: straight, then turning."""
    p0, v0, t_turn, omega = np.array([3.0, 2.6]), np.array([0.0, -0.8]), 1.5, 0.6
    if t <= t_turn:
        return np.concatenate([p0 + v0 * t, v0])
    tau = t - t_turn
    p1 = p0 + v0 * t_turn
    c, s = np.cos(omega * tau), np.sin(omega * tau)
    v = np.array([c * v0[0] - s * v0[1], s * v0[0] + c * v0[1]])  # turning left (CCW)
    dx = np.array(
        [
            (np.sin(omega * tau) * v0[0] - (1 - np.cos(omega * tau)) * v0[1]) / omega,
            ((1 - np.cos(omega * tau)) * v0[0] + np.sin(omega * tau) * v0[1]) / omega,
        ]
    )
    return np.concatenate([p1 + dx, v])


def detect(rng: np.random.Generator, t: float) -> np.ndarray:
    """One frame of detections (K, 2) [m]: the pedestrian (σ = 5 cm, 10 % misses) and clutter."""
    dets = []
    if rng.random() > 0.1:
        dets.append(pedestrian(t)[:2] + rng.normal(0.0, 0.05, 2))
    for _ in range(rng.poisson(0.5)):
        dets.append(rng.uniform([-1.0, -3.0], [8.0, 3.0]))
    return np.array(dets).reshape(-1, 2)


def mixture_from_tracks(
    states: np.ndarray, covs: np.ndarray, process_noise: np.ndarray
) -> MixturePrediction:
    """The four-intention mixture (M, K=4) of every track, with the tracker's per-step ``Q``."""
    return maneuver_modes(
        states,
        covs,
        np.full(states.shape[0], 0.3),
        HORIZON,
        DT,
        weights=WEIGHTS,
        turn_rate=0.6,
        turn_rate_std=0.15,
        deceleration=1.0,
        process_noise=process_noise,
        q_pos=0.02,
        q_vel=0.05,
    )


def ellipse(mean: np.ndarray, cov: np.ndarray, n_sigma: float = 2.0) -> np.ndarray:
    """Points (60, 2) [m] of the ``n_sigma`` ellipse of a 2×2 covariance."""
    w, v = np.linalg.eigh(cov)
    t = np.linspace(0.0, 2.0 * np.pi, 60)
    circle = np.stack([np.cos(t), np.sin(t)], axis=1)
    return mean + n_sigma * (circle * np.sqrt(np.clip(w, 0.0, None))) @ v.T


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="tracking_mixture.png", help="PNG path")
    parser.add_argument("--strategy", default="budget", choices=sorted(STRATEGY_STYLES))
    parser.add_argument("--solver", default="clarabel")
    parser.add_argument("--steps", type=int, default=15, help="closed-loop steps")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-plot", action="store_true", help="print only, no figure")
    args = parser.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    # ---------------------------------------------------------------- track
    t, frames = 0.0, []
    # walking people accelerate little *within* an intention (q = 0.05 m²/s³);
    # turning and stopping are the mixture's modes
    tracker = Tracker(
        dt=DT, measurement_std=0.05, confirm_hits=3, process_noise=ProcessNoise(q=0.05)
    )
    Q = tracker.filter.transition(DT)[1]  # the filter's per-step Q (4, 4) for the prediction
    tracks: list = []
    while not tracks or t < 1.0:  # confirm, and let the velocity estimate settle
        z = detect(rng, t)
        frames.append(z)
        tracks = tracker.update(z)
        t += DT
    t -= DT

    def estimate() -> tuple[np.ndarray, np.ndarray]:
        """Means (M, 4) and covariances (M, 4, 4) of the confirmed tracks."""
        return (
            np.stack([tr.mean for tr in tracker.tracks]),
            np.stack([tr.covariance for tr in tracker.tracks]),
        )

    # ------------------------------------------- first instant: all strategies
    x_robot = np.array([0.0, 0.0, 0.0])
    states, covs = estimate()
    mix0 = mixture_from_tracks(states, covs, Q)
    plans = {}
    for strategy in STRATEGY_STYLES:
        cfg = PlannerConfig(
            horizon=HORIZON,
            dt=DT,
            solver=args.solver,
            mixture_strategy=strategy,
            delta=0.05,
            time_budget_ms=None,  # converged plans to compare the strategies (no deadline)
        )
        res = Planner(cfg).plan(x_robot, GOAL, mix0)
        plans[strategy] = res
        rep = res.extras["mixture"]
        print(
            f"{strategy:8s} status={res.status.value:20s} cost={res.cost:8.2f} "
            f"rows={len(rep['obstacle'])} dropped={rep['dropped']} "
            f"plan={res.timings['total']:.0f} ms"
        )

    # -------------------------------------------------- closed loop, one strategy
    cfg = PlannerConfig(
        horizon=HORIZON,
        dt=DT,
        solver=args.solver,
        mixture_strategy=args.strategy,
        delta=0.05,
        time_budget_ms=None,
    )
    planner = Planner(cfg)
    path = [x_robot.copy()]
    ped_path = [pedestrian(t)[:2]]
    last = None
    for _ in range(args.steps):
        states, covs = estimate()
        res = planner.plan(x_robot, GOAL, mixture_from_tracks(states, covs, Q))
        last = res
        x_robot = planner.model.step(x_robot, res.control, DT)
        path.append(x_robot.copy())
        t += DT
        z = detect(rng, t)
        frames.append(z)
        tracker.update(z)
        ped_path.append(pedestrian(t)[:2])
    assert last is not None
    print(
        f"closed loop ({args.strategy}): {args.steps} steps, last status {last.status.value}, "
        f"min distance to pedestrian "
        f"{min(np.linalg.norm(a[:2] - b) for a, b in zip(path, ped_path, strict=True)):.2f} m"
    )

    # ------------------------------------------------------------------- plot
    if args.no_plot:
        return
    from sqpnav.viz import require_matplotlib

    plt = require_matplotlib()
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5), sharex=True, sharey=True)
    ax = axes[0]
    names = list(WEIGHTS)
    for j in range(mix0.num_obstacles):
        for m, name in enumerate(names):
            for k in range(0, HORIZON + 1, 5):
                e = ellipse(mix0.means[j, m, k], mix0.covariances[j, m, k])
                ax.plot(e[:, 0], e[:, 1], color=MODE_COLORS[name], lw=0.8, alpha=0.8)
            ax.plot(
                mix0.means[j, m, :, 0],
                mix0.means[j, m, :, 1],
                color=MODE_COLORS[name],
                lw=1.5,
                label=f"{name} (π={mix0.weights[j, m]:.2f})" if j == 0 else None,
            )
    for strategy, res in plans.items():
        ax.plot(
            res.states[:, 0],
            res.states[:, 1],
            "k",
            ls=STRATEGY_STYLES[strategy],
            lw=2,
            label=f"plan: {strategy} (cost {res.cost:.0f})",
        )
    ax.plot(*GOAL, "k*", ms=12)
    ax.set_title("modes (2σ every 0.5 s) and the plan of each strategy")
    ax.legend(fontsize=8, loc="upper right")

    ax = axes[1]
    pts = np.concatenate([f for f in frames if f.size])
    ax.plot(pts[:, 0], pts[:, 1], ".", color="0.7", ms=3, label="detections")
    P = np.array(ped_path)
    ax.plot(P[:, 0], P[:, 1], "r-", lw=2, label="pedestrian (true)")
    R = np.array(path)
    ax.plot(R[:, 0], R[:, 1], "k-", lw=2, label=f"robot ({args.strategy})")
    ax.plot(last.states[:, 0], last.states[:, 1], "k--", lw=1, label="last plan")
    ax.plot(*GOAL, "k*", ms=12)
    ax.set_title(f"closed loop: tracker → mixture → planner, {args.steps} steps")
    ax.legend(fontsize=8, loc="upper right")
    for a in axes:
        a.set_aspect("equal")
        a.grid(alpha=0.3)
        a.set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out} in {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
