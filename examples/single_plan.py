"""One plan between two crossing pedestrians: the plan, the predictions, the margins.

    python examples/single_plan.py [--delta 0.01] [--solver piqp] [--out FILE.png] [--no-plot]

The robot stands at the origin facing +x with its goal at (6, 0); two pedestrians cross
its path (the scenario of ``sqpnav demo``). Their constant-velocity tracks are predicted
over the horizon as Gaussians (closed form, docs/theory.md "Prediction"), the planner
solves one chance-constrained SQP step, and the script prints the status, the first
control, the smallest margin per person and the timings, then checks the margin
certificate by Monte Carlo: at each stage the fraction of sampled pedestrian positions
within the safety radius stays below δ wherever the margin is ≥ 0. The figure shows the
plan, the predicted means with their 2σ ellipses every 0.5 s, and the margins over the
horizon.
"""

from __future__ import annotations

import argparse

import numpy as np

import sqpnav

# ---------------------------------------------------------------- parameters
HORIZON = 25  # stages
DT = 0.1  # [s]
ROBOT_RADIUS = 0.25  # [m]
GOAL = (6.0, 0.0)  # [m]
TRACKS = [[3.0, 1.0, 0.0, -0.6], [4.0, -1.2, 0.0, 0.7]]  # [x, y, vx, vy] [m, m/s]
TRACK_COV = np.diag([0.15**2, 0.15**2, 0.3**2, 0.3**2])  # [m², m²/s²]
PERSON_RADIUS = 0.35  # [m]
Q_POS, Q_VEL = 0.05, 0.05  # per-step process noise [m], [m/s]
SAMPLES = 20_000  # Monte Carlo samples per stage and person


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--delta", type=float, default=0.01, help="risk per constraint, (0, 0.5]")
    ap.add_argument("--solver", default="piqp", help="QP solver (sqpnav.available_solvers())")
    ap.add_argument("--out", default="single_plan.png", help="figure path (PNG)")
    ap.add_argument("--no-plot", action="store_true", help="print only, no figure")
    args = ap.parse_args(argv)

    people = sqpnav.GaussianPrediction.constant_velocity(
        TRACKS, [TRACK_COV] * len(TRACKS), [PERSON_RADIUS] * len(TRACKS),
        horizon=HORIZON, dt=DT, q_pos=Q_POS, q_vel=Q_VEL,
    )  # fmt: skip
    # one plan, iterated to convergence: no time budget (the default, dt / 2, would cut a
    # first plan that also builds the solver on a slow machine; see docs/planner.md)
    config = sqpnav.PlannerConfig(
        horizon=HORIZON, dt=DT, robot_radius=ROBOT_RADIUS, delta=args.delta, solver=args.solver,
        time_budget_ms=None,
    )  # fmt: skip
    result = sqpnav.Planner(config).plan(np.zeros(3), np.array(GOAL), people)
    v, w = result.control
    print(f"status {result.status.value}, {result.iterations} SQP iterations")
    print(f"first control: v = {v:.3f} m/s, w = {w:.3f} rad/s")
    print("smallest margin per person [m]:", np.round(result.margins.min(axis=0), 3))
    print(f"planning time {result.timings['total']:.1f} ms (the first plan builds the solver)")

    # the certificate: margin >= 0 at stage k => Pr(||p_k - o_kj|| <= R_j) <= delta
    rng = np.random.default_rng(0)
    worst = 0.0
    for j in range(people.num_obstacles):
        for k in range(1, HORIZON + 1):
            if result.margins[k - 1, j] < 0.0:
                continue
            o = rng.multivariate_normal(people.means[j, k], people.covariances[j, k], SAMPLES)
            hit = np.linalg.norm(o - result.states[k, :2], axis=1) <= ROBOT_RADIUS + PERSON_RADIUS
            worst = max(worst, float(hit.mean()))
    print(f"largest sampled collision frequency at a non-negative margin: {worst:.4f}")
    print(f"(delta = {args.delta}; with {SAMPLES} samples the 3-sigma noise is ±0.002)")

    if args.no_plot:
        return
    from sqpnav.viz import covariance_ellipse, require_matplotlib

    plt = require_matplotlib()
    fig, (ax, axm) = plt.subplots(1, 2, figsize=(11, 4.2), width_ratios=[1.6, 1])
    ax.plot(*result.states[:, :2].T, "o-", ms=3, color="C0", label="plan")
    ax.add_patch(plt.Circle((0, 0), ROBOT_RADIUS, color="C0", alpha=0.3))
    ax.plot(*GOAL, "*", ms=14, color="k", label="goal")
    for j in range(people.num_obstacles):
        ax.plot(*people.means[j].T, "--", color=f"C{j + 1}", label=f"person {j} (mean)")
        for k in range(0, HORIZON + 1, 5):
            e = covariance_ellipse(people.means[j, k], people.covariances[j, k], 2.0)
            ax.plot(*e.T, color=f"C{j + 1}", lw=0.8, alpha=0.5 + 0.5 * k / HORIZON)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"one plan, δ = {args.delta} ({result.status.value})")
    ax.legend(fontsize=8, loc="lower left")
    t = DT * np.arange(1, HORIZON + 1)
    for j in range(people.num_obstacles):
        axm.plot(t, result.margins[:, j], color=f"C{j + 1}", label=f"person {j}")
    axm.axhline(0.0, color="k", lw=0.8)
    axm.set_xlabel("stage time [s]")
    axm.set_ylabel("margin [m] (≥ 0: Pr ≤ δ)")
    axm.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
