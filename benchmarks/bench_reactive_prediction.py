"""How often the interaction-aware prediction is exceeded where it matters, with the SQP robot.

On the wall scenes (or any scenario), the SQP policy with ``reactive=True`` drives; at every
step, for every person in sight, the base prediction (the scenes' ``CrowdMotionModel``) and
the deflected one (``sqpnav.sim.reactive.ReactiveCrowdModel``) of stage ``k`` are compared
with where the person really is ``k`` steps later. The tail that a chance constraint bounds
is the one towards the robot: with ``n`` the unit vector from the predicted mean to the
robot's position at that time, the prediction is exceeded when ``nᵀ(o − μ) > z·sqrt(nᵀΣn)``,
``z = Φ⁻¹(1 − δ)`` (the half-space's one-sided bound; target ``δ``). Rows split by the
person's estimated gain (reactive evidence ``ĝ ≥ 0.1`` or not) and by the distance to the
robot (``≤ 3 m``: the pairs that constrain a plan).

    nice -n 10 python benchmarks/bench_reactive_prediction.py --episodes 10 --delta 0.01
    nice -n 10 python benchmarks/bench_reactive_prediction.py --scene circle_crossing --episodes 10
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np
from scipy.stats import norm

from sqpnav.sim import get_scenario, make_policy
from sqpnav.sim.sensing import SensingConfig
from sqpnav.sim.world import run_episode

SCENES = ("hallway", "doorway", "blind_corner", "office")
STEPS = (2, 5, 10)


class _Recorder:
    """Forwards to a ReactiveCrowdModel, keeping the base and deflected predictions."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.rows: list[tuple[int, np.ndarray, Any, Any, np.ndarray]] = []

    def __call__(self, observation: Any, horizon: int, dt: float) -> Any:
        pred = self.inner(observation, horizon, dt)
        base = self.inner.base(observation, horizon, dt)
        ids = np.asarray(observation.human_ids).reshape(-1)
        self.rows.append((observation.step, ids, base, pred, self.inner.last_gains.copy()))
        return pred

    def observe_plan(self, states: Any) -> None:
        self.inner.observe_plan(states)

    def reset(self) -> None:
        self.inner.reset()
        self.rows = []


def exceedances(scenes: list[str], first: int, episodes: int, z: float) -> np.ndarray:
    """Rows ``(k, gain, distance [m], base exceeded, deflected exceeded, deflection [m])``."""
    out = []
    for name in scenes:
        sc = get_scenario(name)
        for i in range(first, first + episodes):
            policy: Any = make_policy("sqp", sc, {"reactive": True})
            rec = _Recorder(policy.predictor)
            policy.predictor = rec
            log = run_episode(sc, i, policy, SensingConfig())
            humans, robot = log.human_positions, log.robot_states[:, :2]
            t_end = humans.shape[0] - 1
            for step, ids, base, pred, gains in rec.rows:
                m = ids.size
                for k in STEPS:
                    if step + k > t_end or k > base.horizon:
                        continue
                    truth = humans[step + k, ids]
                    r = robot[step + k]
                    dist = np.hypot(*(robot[step] - humans[step, ids]).T)
                    flags = []
                    for p in (base, pred):
                        mu = p.means[:m, k]
                        cov = p.covariances[:m, k]
                        n = r - mu
                        n = n / np.maximum(np.hypot(n[:, 0], n[:, 1]), 1e-9)[:, None]
                        s = np.sqrt(np.einsum("mi,mij,mj->m", n, cov, n))
                        flags.append(np.sum(n * (truth - mu), axis=1) > z * s)
                    shift = np.hypot(*(pred.means[:m, k] - base.means[:m, k]).T)
                    out.append(np.column_stack([np.full(m, k), gains, dist, *flags, shift]))
    return np.concatenate(out) if out else np.zeros((0, 6))


def main(argv: list[str] | None = None) -> int:
    """Print the exceedance table."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--episodes", type=int, default=10, help="episodes per scene (1..500)")
    p.add_argument("--first", type=int, default=5000, help="first episode index (>= 0)")
    p.add_argument("--scene", default=",".join(SCENES))
    p.add_argument("--delta", type=float, default=0.01, help="risk level in (0, 0.5)")
    a = p.parse_args(argv)
    if not 1 <= a.episodes <= 500 or a.first < 0 or not 0 < a.delta < 0.5:
        p.error("--episodes in 1..500, --first >= 0, --delta in (0, 0.5)")
    rows = exceedances(a.scene.split(","), a.first, a.episodes, float(norm.ppf(1 - a.delta)))
    print(f"target {a.delta}; scenes {a.scene}; episodes {a.first}..{a.first + a.episodes - 1}")
    print("| k | people | n | base | deflected | deflection > 1 cm | mean deflection [m] |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for k in STEPS:
        for label, mask in (
            ("all", np.ones(len(rows), bool)),
            ("gain >= 0.1", rows[:, 1] >= 0.1),
            ("within 3 m", rows[:, 2] <= 3.0),
            ("gain >= 0.1, within 3 m", (rows[:, 1] >= 0.1) & (rows[:, 2] <= 3.0)),
        ):
            sel = mask & (rows[:, 0] == k)
            n = int(sel.sum())
            if n == 0:
                continue
            b, d = rows[sel, 3].mean(), rows[sel, 4].mean()
            moved, mean_shift = (rows[sel, 5] > 0.01).mean(), rows[sel, 5].mean()
            print(f"| {k} | {label} | {n} | {b:.4f} | {d:.4f} | {moved:.3f} | {mean_shift:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
