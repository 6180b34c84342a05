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

A planner that tracks a per-stage reference (the SQP planner's ``reference``)
gets one from :class:`RouteReference`, a :class:`sqpnav.maps.RouteFollower` on the
route: stage ``k = 1..N`` at arc length ``s + k·speed·dt`` along the route and the
carrot ``lookahead`` beyond the last stage as its terminal goal, replanned around
the blocked place when the robot makes no progress, so the robot follows corridors
and doors instead of heading for a goal behind a wall.
"""

from __future__ import annotations

import numpy as np

from sqpnav._validation import FloatArray, positive
from sqpnav.maps import GiveWay, NoRouteError, PathReference, RouteFollower, plan_route
from sqpnav.sim.policy import Observation

__all__ = ["RouteCarrot", "RouteReference"]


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


class RouteReference:
    """Per-stage reference and carrot along ``Observation.route`` for a planner's ``reference``.

    A :class:`sqpnav.maps.RouteFollower` per episode on the observation's map
    (``Observation.static_map.sdf``), started on the observation's route: stage
    ``k = 1..N`` at arc length ``s + k·speed·dt`` ahead of the robot's progress, the
    carrot ``lookahead`` beyond the last stage as the planner's goal, and a new route
    around the blocked place when the progress stalls (the follower's rule). Stages
    the robot cannot see (a wall closer than its radius to the segment to them:
    behind a door frame, round a corner) are set to the last one it can
    (``RouteFollower(sight_clearance=robot radius)``), so the reference never pulls
    the robot at the far side of a wall.

    Parameters
    ----------
    speed : float
        Reference speed along the route [m/s] (> 0).
    horizon : int
        Stages ``N``.
    dt : float
        Stage length [s].
    lookahead : float
        Carrot distance beyond the last stage [m].
    clearance_margin : float
        A replanned route keeps the robot's radius plus this [m] from the walls.
    give_way : bool
        Wait beside the route's narrow sections (doors) while the observed people
        come through them (:class:`sqpnav.maps.GiveWay` with the robot's radius,
        the people's largest radius and ``speed``); ``False``: never wait.
    sight_time : float, optional
        The reference speed limited by the free distance the robot sees along the
        route (``RouteFollower(sight_time=)``, [s]); ``None``: no limit.
    wide_clearance : float, optional
        [m]: when a route from the robot's start to the goal keeps this much from
        the walls (:func:`sqpnav.maps.plan_route` on the observation's map), the
        robot follows it instead of the observation's route (which keeps only its
        radius plus a margin): it takes corners wide, away from the inner corner
        that the people turning there cut, and sees round them earlier. ``None``:
        the observation's route.
    """

    def __init__(
        self,
        speed: float,
        horizon: int,
        dt: float,
        lookahead: float = 1.0,
        clearance_margin: float = 0.1,
        give_way: bool = False,
        sight_time: float | None = None,
        wide_clearance: float | None = None,
    ) -> None:
        self.speed = positive("speed", speed)
        self.horizon = int(horizon)
        self.dt = positive("dt", dt)
        self.lookahead = float(lookahead)
        self.clearance_margin = float(clearance_margin)
        self.give_way = bool(give_way)
        self.sight_time = sight_time
        self.wide_clearance = wide_clearance
        self.follower: RouteFollower | None = None
        self._route: FloatArray | None = None

    def reset(self) -> None:
        """Forget the route, the progress and the replans (a new episode)."""
        self.follower = None
        self._route = None

    def reference(self, observation: Observation) -> tuple[FloatArray | None, FloatArray]:
        """``(reference (N, 2) [m] or None, goal (2,) [m])`` for this step.

        Without a route (or a map): no reference and the goal. With them: the
        follower's stages along the route and its carrot (the goal itself once the
        carrot reaches the route's end).
        """
        route, wm = observation.route, observation.static_map
        if route is None or len(route) < 2 or wm is None:
            return None, np.asarray(observation.goal, dtype=np.float64).copy()
        if self.follower is None or self._route is None or not np.array_equal(self._route, route):
            self._route = np.array(route, dtype=np.float64)
            radii = np.asarray(observation.human_radii, dtype=np.float64)
            radii = radii[np.isfinite(radii)]
            rule = None
            if self.give_way:
                rule = GiveWay(
                    robot_radius=observation.robot_radius,
                    person_radius=float(radii.max()) if radii.size else 0.3,
                    speed=self.speed,
                )
            follow = self._route
            if self.wide_clearance is not None:
                try:
                    follow = plan_route(
                        wm.sdf, observation.robot_state[:2], observation.goal, self.wide_clearance
                    )
                except NoRouteError:  # no such route: the observation's
                    pass
            self.follower = RouteFollower(
                wm.sdf,
                observation.goal,
                observation.robot_radius + self.clearance_margin,
                route=follow,
                speed=self.speed,
                horizon=self.horizon,
                lookahead=self.lookahead,
                sight_clearance=observation.robot_radius,
                give_way=rule,
                sight_time=self.sight_time,
            )
        people = (observation.human_positions, observation.human_velocities)
        stages, carrot = self.follower.reference(observation.robot_state[:2], self.dt, people)
        return np.asarray(stages), np.asarray(carrot)
