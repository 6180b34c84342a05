"""CrowdNav's ORCA robot baseline: a holonomic ORCA agent with the humans as neighbours."""

from __future__ import annotations

from typing import Any

import numpy as np

from sqpnav.sim.crowd import OrcaParams, new_orca_simulator, preferred_velocity
from sqpnav.sim.policy import Decision, HolonomicCommand, Kinematics, Observation
from sqpnav.sim.routing import RouteCarrot

__all__ = ["OrcaRobotPolicy"]


class OrcaRobotPolicy:
    """Holonomic ORCA robot, as CrowdNav's ``ORCA.predict`` for the robot.

    Each step an RVO simulator (kept across steps while the number of
    sensed humans is unchanged, as CrowdNav does) holds the robot as agent 0
    (radius ``robot_radius + 0.01 + safety_space``, max speed ``v_max``, its
    current velocity, preferred velocity = the unit vector to the goal, or
    the goal offset within 1 m, scaled by ``v_max``) and every sensed human
    (radius + 0.01, max speed ``human_max_speed`` = 1, its sensed velocity,
    preferred velocity zero; CrowdNav does not know the humans' goals). One
    ORCA step; the robot's new velocity is the command. Static walls in the
    observation become RVO obstacles, and with a route in the observation
    (wall scenarios) the preferred velocity points to a carrot ``lookahead``
    metres ahead on it (:class:`~sqpnav.sim.routing.RouteCarrot`) instead of
    straight at the goal.

    Parameters
    ----------
    params : OrcaParams, optional
        CrowdNav's ORCA parameters by default (``safety_space`` 0 as in
        CrowdNav's published test setup).
    human_max_speed : float
        Max speed given to the human agents (CrowdNav's ``max_speed`` 1).
    lookahead : float
        Carrot distance along the route [m].
    """

    name = "orca"
    kinematics: Kinematics = "holonomic"

    def __init__(
        self,
        params: OrcaParams | None = None,
        human_max_speed: float = 1.0,
        lookahead: float = 1.5,
    ) -> None:
        self.params = params if params is not None else OrcaParams()
        self.human_max_speed = float(human_max_speed)
        self.carrot = RouteCarrot(lookahead)
        self._sim: Any = None
        self._n = -1

    def reset(self) -> None:
        """Drop the RVO simulator (a new one is built at the first step) and the route."""
        self._sim = None
        self._n = -1
        self.carrot.reset()

    def act(self, observation: Observation) -> Decision:
        """One ORCA step for the robot."""
        o = observation
        p = self.params
        m = o.human_positions.shape[0]
        params = (p.neighbor_dist, p.max_neighbors, p.time_horizon, p.time_horizon_obst)
        pos = (float(o.robot_state[0]), float(o.robot_state[1]))
        vel = (float(o.robot_velocity[0]), float(o.robot_velocity[1]))
        if self._sim is None or self._n != m:
            sim = new_orca_simulator(o.dt, p, list(o.walls))
            sim.add_agent(
                pos, *params, o.robot_radius + p.radius_padding + p.safety_space, o.v_max, vel
            )
            for i in range(m):
                sim.add_agent(
                    (float(o.human_positions[i, 0]), float(o.human_positions[i, 1])),
                    *params,
                    float(o.human_radii[i]) + p.radius_padding,
                    self.human_max_speed,
                    (float(o.human_velocities[i, 0]), float(o.human_velocities[i, 1])),
                )
            self._sim, self._n = sim, m
        else:
            sim = self._sim
            sim.set_agent_position(0, pos)
            sim.set_agent_velocity(0, vel)
            for i in range(m):
                sim.set_agent_position(
                    i + 1, (float(o.human_positions[i, 0]), float(o.human_positions[i, 1]))
                )
                sim.set_agent_velocity(
                    i + 1, (float(o.human_velocities[i, 0]), float(o.human_velocities[i, 1]))
                )
        target = self.carrot.goal(o)
        pref = preferred_velocity(o.robot_state[None, :2], target[None, :], np.array([o.v_max]))[0]
        sim.set_agent_pref_velocity(0, (float(pref[0]), float(pref[1])))
        for i in range(m):
            sim.set_agent_pref_velocity(i + 1, (0.0, 0.0))
        sim.do_step()
        vx, vy = sim.get_agent_velocity(0).to_tuple()
        return Decision(HolonomicCommand(float(vx), float(vy)))
