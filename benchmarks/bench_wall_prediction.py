"""How often the SQP policy's prediction of people is exceeded on the wall scenes, along / across.

For the simulated humans of the wall scenes (``orca`` robot, ground-truth positions),
every person walking faster than 0.05 m/s at step ``t`` is predicted at constant
velocity (the velocity over the last step) ``k`` steps ahead; the error is split
along and across that velocity and compared (``|e| > z·σ``, counted half: one
side) with the one-sided ``δ`` bound
``z·σ`` (``z = Φ⁻¹(1 − δ)``) of :class:`sqpnav.sim.adapters.CrowdMotionModel`'s
isotropic standard deviation (along) and its across-velocity one for each
``--cross-ratio`` (docs/walls.md, "The people's prediction on the wall scenes").

    nice -n 10 python benchmarks/bench_wall_prediction.py --episodes 8 --cross-ratio 1,0.5
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from scipy.stats import norm

from sqpnav.prediction import GaussianPrediction
from sqpnav.sim import get_scenario, make_policy
from sqpnav.sim.adapters import CrowdMotionModel
from sqpnav.sim.sensing import SensingConfig
from sqpnav.sim.world import run_episode

SCENES = ("hallway", "doorway", "blind_corner", "office")
STEPS = (2, 5, 10)
SPEED_BINS = ((0.05, 0.5), (0.5, 0.9), (0.9, 2.0))


def errors(scenes: list[str], first: int, episodes: int, horizon: int) -> np.ndarray:
    """Rows ``(speed [m/s], k, along error [m], across error [m])`` of every prediction."""
    rows = []
    for name in scenes:
        sc = get_scenario(name)
        policy = make_policy("orca", sc)
        for i in range(first, first + episodes):
            h = run_episode(sc, i, policy, SensingConfig()).human_positions  # (T+1, M, 2)
            for t in range(1, h.shape[0] - horizon):
                v = (h[t] - h[t - 1]) / sc.dt
                speed = np.hypot(v[:, 0], v[:, 1])
                moving = speed >= 0.05
                u = v[moving] / speed[moving, None]
                for k in STEPS:
                    e = (h[t + k] - (h[t] + v * k * sc.dt))[moving]
                    along = np.sum(e * u, axis=1)
                    across = e[:, 1] * u[:, 0] - e[:, 0] * u[:, 1]
                    rows.append(np.column_stack([speed[moving], np.full(len(u), k), along, across]))
    return np.concatenate(rows) if rows else np.zeros((0, 4))


def main(argv: list[str] | None = None) -> int:
    """Print the exceedance table."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--episodes", type=int, default=8, help="episodes per scene (1..500)")
    p.add_argument("--first", type=int, default=5000, help="first episode index (>= 0)")
    p.add_argument("--scene", default=",".join(SCENES))
    p.add_argument("--cross-ratio", default="1,0.5", help="comma-separated ratios in [0, 1]")
    p.add_argument("--delta", type=float, default=0.01, help="one-sided risk in (0, 0.5)")
    args = p.parse_args(argv)
    if not 1 <= args.episodes <= 500 or args.first < 0 or not 0.0 < args.delta < 0.5:
        p.error("--episodes in 1..500, --first >= 0, --delta in (0, 0.5)")
    ratios = [float(r) for r in args.cross_ratio.split(",") if r]
    models = [CrowdMotionModel(cross_ratio=r) for r in ratios]
    dt, horizon = 0.25, max(STEPS)
    m = models[0]
    p0 = np.diag([m.pos_std**2] * 2 + [m.vel_std**2] * 2)
    walk = GaussianPrediction.constant_velocity(
        np.zeros((1, 4)),
        p0[None],
        np.array([0.3]),
        horizon,
        dt,
        process_noise=m._noise(dt, m.accel_std),
    ).covariances[0, :, 0, 0]  # isotropic variance per step [m²]
    z = float(norm.ppf(1.0 - args.delta))
    e = errors([s for s in args.scene.split(",") if s], args.first, args.episodes, horizon)
    k = e[:, 1].astype(int)
    head = " | ".join(f"across, ratio {r:g}" for r in ratios)
    print(f"| speed [m/s] | k | n | along | {head} |")
    print("| --- " * (4 + len(ratios)) + "|")
    for lo, hi in SPEED_BINS:
        for kk in STEPS:
            sel = (e[:, 0] >= lo) & (e[:, 0] < hi) & (k == kk)
            if not np.any(sel):
                continue
            var = walk[kk]
            along = np.mean(np.abs(e[sel, 2]) > z * np.sqrt(var)) / 2
            cells = []
            for mm in models:
                r = mm.cross_ratios(e[sel, 0])
                s = np.sqrt(mm.pos_std**2 + r**2 * (var - mm.pos_std**2))
                cells.append(f"{np.mean(np.abs(e[sel, 3]) > z * s) / 2:.4f}")
            print(
                f"| [{lo}, {hi}) | {kk} | {int(sel.sum())} | {along:.4f} | "
                + " | ".join(cells)
                + " |"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
