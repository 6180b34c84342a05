"""Straight-to-goal baseline: drive at the goal, ignoring everyone."""

from __future__ import annotations

import math

from sqpnav.sim.policy import Decision, Kinematics, Observation, UnicycleCommand

__all__ = ["StraightToGoalPolicy"]


class StraightToGoalPolicy:
    """Unicycle that turns toward the goal and drives straight at it.

    ``ω = clip(e/dt, ±w_max)`` for the heading error ``e`` (wrapped to
    [−π, π)); ``v = min(v_max, d/dt)·max(0, cos e)`` for the goal distance
    ``d``, so it turns in place when facing away and stops on the goal.
    Humans and walls are ignored: a lower bound on what prediction buys.
    """

    name = "straight"
    kinematics: Kinematics = "unicycle"

    def reset(self) -> None:
        """Stateless."""

    def act(self, observation: Observation) -> Decision:
        """Command toward the goal."""
        o = observation
        dx, dy = float(o.goal[0] - o.robot_state[0]), float(o.goal[1] - o.robot_state[1])
        d = math.hypot(dx, dy)
        err = (math.atan2(dy, dx) - float(o.robot_state[2]) + math.pi) % (2 * math.pi) - math.pi
        w = min(max(err / o.dt, -o.w_max), o.w_max)
        v = min(o.v_max, d / o.dt) * max(0.0, math.cos(err))
        return Decision(UnicycleCommand(v, w))
