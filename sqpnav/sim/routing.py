"""Route following for the simulator's policies: a carrot on the robot's global route.

In the wall scenarios every observation carries the robot's global route
(``Observation.route``, computed once per episode on the map inflated by the
robot's radius + 0.1 m, as a navigation stack's global planner would). A local
policy that only knows how to drive to a goal (the ORCA robot, the sampling MPC)
follows the route by driving to a *carrot*: the route point ``lookahead`` metres
of arc length ahead of the robot's progress along it
(:class:`sqpnav.maps.PathReference`: progress searched forward from the last one,
so corridors that run back next to each other do not make it jump). Without a
route the carrot is the goal itself.
"""

from __future__ import annotations

import numpy as np

from sqpnav._validation import FloatArray, positive
from sqpnav.maps import PathReference
from sqpnav.sim.policy import Observation

__all__ = ["RouteCarrot"]


class RouteCarrot:
    """The goal a route-unaware policy drives to: a carrot on ``Observation.route``.

    Parameters
    ----------
    lookahead : float
        Arc length [m] of the carrot ahead of the robot's progress (> 0).
    """

    def __init__(self, lookahead: float = 1.5) -> None:
        self.lookahead = positive("lookahead", lookahead)
        self._route: FloatArray | None = None
        self._ref: PathReference | None = None

    def reset(self) -> None:
        """Forget the route and the progress (a new episode)."""
        self._route = None
        self._ref = None

    def goal(self, observation: Observation) -> FloatArray:
        """The carrot (2,) [m]: the route point ``lookahead`` ahead, or the goal without a route.

        A new route (a different array) restarts the progress at zero.
        """
        route = observation.route
        if route is None or len(route) < 2:
            return np.asarray(observation.goal, dtype=np.float64).copy()
        if self._route is None or not np.array_equal(self._route, route):
            self._route = np.array(route, dtype=np.float64)
            self._ref = PathReference(self._route)
        ref = self._ref
        assert ref is not None
        s = ref.project(observation.robot_state[:2])
        if s + self.lookahead >= ref.length:
            return np.asarray(observation.goal, dtype=np.float64).copy()
        return np.asarray(ref.point_at(s + self.lookahead), dtype=np.float64)
