"""Plug your own robot policy into the crowd simulator and render an episode.

    python examples/crowd_custom_policy.py [out.gif] [--no-plot]

A policy is any object with ``name``, ``kinematics`` ("unicycle" or
"holonomic"), ``reset()`` and ``act(observation) -> Decision``. This one
turns toward the goal and drives at it, and stops when, over the next 2 s
(8 steps of 0.25 s), the mean of any human's prediction
(``observation.predict``) comes within 1 m (surface to surface) of where the
robot would be at the same stage on its straight path. It fills
``Decision.prediction`` and ``planned_states`` so the renderer draws the
predicted 2σ ellipses and the path. Runs episode 0 of ``circle_crossing``,
prints the outcome and writes the animation (default
``crowd_custom_policy.gif``; about 6 s).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from sqpnav.sim import Decision, Observation, UnicycleCommand, get_scenario, run_episode
from sqpnav.sim.metrics import episode_metrics
from sqpnav.sim.render import render_episode


class CautiousStraight:
    name = "cautious"
    kinematics = "unicycle"

    def reset(self) -> None:
        pass

    def act(self, obs: Observation) -> Decision:
        horizon = 8  # 2 s at dt = 0.25 s
        pred = obs.predict(horizon, obs.dt)
        x, y, th = obs.robot_state
        gx, gy = obs.goal
        err = (math.atan2(gy - y, gx - x) - th + math.pi) % (2 * math.pi) - math.pi
        v = obs.v_max * max(0.0, math.cos(err))
        k = np.arange(horizon + 1)[:, None]
        path = np.array([x, y]) + k * obs.dt * v * np.array([math.cos(th), math.sin(th)])
        if pred.num_obstacles:
            gap = np.hypot(*(pred.means - path[None]).transpose(2, 0, 1)) - pred.radii[:, None]
            if np.min(gap) < obs.robot_radius + 1.0:
                v = 0.0
        w = max(-obs.w_max, min(obs.w_max, err / obs.dt))
        planned = np.column_stack([path, np.full(horizon + 1, th)])
        return Decision(UnicycleCommand(v, w), planned_states=planned, prediction=pred)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", nargs="?", default="crowd_custom_policy.gif", help=".gif or .mp4")
    ap.add_argument("--no-plot", action="store_true", help="print only, no animation")
    args = ap.parse_args()
    out = args.out
    scenario = get_scenario("circle_crossing")
    log = run_episode(scenario, 0, CautiousStraight(), record_decisions=True)
    m = episode_metrics(log)
    print(f"{m['outcome']} after {m['nav_time']:.2f} s, min distance {m['min_distance']:.2f} m")
    if args.no_plot:
        return
    render_episode(log, out)
    print("wrote", out)


if __name__ == "__main__":
    main()
