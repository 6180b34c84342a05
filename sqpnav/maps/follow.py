"""Route following: the local planner's per-stage reference along a route, replanned when blocked.

:class:`RouteFollower` holds a route (given, or planned on the map with
:func:`~sqpnav.maps.plan_route`), follows it with a
:class:`~sqpnav.maps.PathReference` and hands the planner, each control step,
the per-stage reference ``r_1..r_N`` (N, 2) and the carrot (the planner's
terminal goal), so the robot follows corridors and doors instead of heading
straight for a goal behind a wall::

    follower = RouteFollower(field, goal, clearance=0.35)
    ref, carrot = follower.reference(state[:2], dt)
    result = planner.plan(state, carrot, prediction, reference=ref)

**Blocked.** When the progress along the route has grown by less than
``progress_epsilon`` [m] over the last ``blocked_time`` [s] while the robot is
still farther than ``goal_tolerance`` from the goal (a person standing in the
door, an obstacle missing from the map, a local minimum), the follower
replans: it plans a new route from the robot's position on the map with a
disc of ``block_radius`` [m] marked as an obstacle where the route is blocked
(the route point ``block_ahead`` [m] ahead of the robot; the radius shrinks
so that the robot and its clearance stay outside it), so that the new
route takes another way; when there is none it replans on the unmodified map
(a fresh route from where the robot now is), and so it does when the other
way is more than ``max_detour`` longer than that fresh route. ``replans`` counts them,
``blocked_at`` holds the marked centres.

**Giving way.** With a :class:`~sqpnav.maps.GiveWay` rule and the people passed to
:meth:`RouteFollower.reference`, the reference holds at a waiting place beside a
narrow section of the route (a door) while people come through it towards the
robot (:mod:`sqpnav.maps.give_way`); the blocked watch is paused meanwhile.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sqpnav._validation import as_array, nonnegative, positive
from sqpnav.errors import InputError
from sqpnav.maps.give_way import GiveWay
from sqpnav.maps.grid import OccupancyGrid
from sqpnav.maps.route import NoRouteError, PathReference, plan_route
from sqpnav.maps.sdf import SignedDistanceField

__all__ = ["RouteFollower"]


class RouteFollower:
    """A global route turned into the planner's per-stage reference, replanned when blocked.

    The route being followed is ``self.path``, a :class:`~sqpnav.maps.PathReference`
    (``None`` until the first route exists); :attr:`route` is its polyline.

    Parameters
    ----------
    field : SignedDistanceField or OccupancyGrid
        The map (a grid is turned into its field once).
    goal : (2,)
        Goal position [m].
    clearance : float
        Distance [m] the route keeps from the obstacles (robot radius plus a
        margin; see :func:`~sqpnav.maps.plan_route`).
    route : (K, 2), optional
        A route to follow (default: planned from ``start`` when given, else
        from the first position passed to :meth:`reference`).
    start : (2,), optional
        Where to plan the first route from.
    speed : float
        Reference speed along the route [m/s] (the per-stage spacing is
        ``speed·dt``), > 0.
    horizon : int
        Stages ``N`` of the reference.
    lookahead : float
        Carrot distance [m] beyond the last stage.
    blocked_time : float
        [s], > 0: the window over which the progress is watched.
    progress_epsilon : float
        [m], ≥ 0: least progress over ``blocked_time`` that is not "blocked".
    block_radius : float
        [m], > 0: radius of the disc marked as an obstacle when replanning.
    block_ahead : float
        [m], ≥ 0: where along the route, ahead of the robot, the disc goes.
    goal_tolerance : float
        [m]: no replanning within this distance of the goal.
    block_memory : float
        [s], > 0: how long a marked disc stays marked (later routes may use the
        place again: the person in the door has moved on).
    max_detour : float
        [m], ≥ 0: a route around the marked disc is taken only when it is at
        most this much longer than the shortest route from the robot on the
        unmarked map; a longer one is dropped and the robot keeps its way
        (people in a corridor block it for a few seconds: going round the
        building is not worth it).
    sight_clearance : float, optional
        [m], ≥ 0: stages (and the carrot) that the robot cannot see from where
        it is (the segment to them comes closer than this to an obstacle: behind
        a door frame, round a corner) are set to the last stage it can see, so
        that the planner's reference and terminal goal never pull it straight at
        the far side of a wall (a local minimum pressed against the wall when the
        route turns back behind it). ``None``: no such check.
    give_way : GiveWay, optional
        The rule for the route's narrow sections (wait beside a door while people
        come through it); ``None`` (default): never wait.
    sight_time : float, optional
        [s], > 0: the reference speed is limited by the free distance the robot
        can see along the route, ``min(speed, max(sight_speed, d/sight_time))``,
        ``d`` the arc length to the first route point hidden from the robot (the
        segment to it touches an obstacle; sampled every two cells up to the
        reference's reach): round a blind corner it comes at a speed it can stop
        from, and gives the people coming round it time to see it. ``None``
        (default): no limit.
    sight_speed : float
        [m/s], ≥ 0: the least reference speed under ``sight_time``.

    Attributes
    ----------
    replans : int
        Routes planned after the first one.
    blocked_at : list of ndarray, shape (2,)
        Centres [m] of the discs marked when replanning.
    """

    def __init__(
        self,
        field: SignedDistanceField | OccupancyGrid,
        goal: ArrayLike,
        clearance: float,
        *,
        route: ArrayLike | None = None,
        start: ArrayLike | None = None,
        speed: float = 1.0,
        horizon: int = 25,
        lookahead: float = 1.0,
        blocked_time: float = 3.0,
        progress_epsilon: float = 0.3,
        block_radius: float = 0.6,
        block_ahead: float = 0.8,
        goal_tolerance: float = 0.5,
        block_memory: float = 15.0,
        max_detour: float = 6.0,
        sight_clearance: float | None = None,
        give_way: GiveWay | None = None,
        sight_time: float | None = None,
        sight_speed: float = 0.3,
    ) -> None:
        if isinstance(field, OccupancyGrid):
            field = SignedDistanceField.from_grid(field)
        if not isinstance(field, SignedDistanceField):
            raise InputError(
                "field must be a SignedDistanceField or an OccupancyGrid, "
                f"got {type(field).__name__}"
            )
        self.field = field
        self.goal = as_array("goal", goal, (2,))
        self.clearance = positive("clearance", clearance)
        self.speed = positive("speed", speed)
        if isinstance(horizon, bool) or not isinstance(horizon, int | np.integer) or horizon < 1:
            raise InputError(f"horizon must be a positive integer, got {horizon!r}")
        self.horizon = int(horizon)
        self.lookahead = nonnegative("lookahead", lookahead)
        self.blocked_time = positive("blocked_time", blocked_time)
        self.progress_epsilon = nonnegative("progress_epsilon", progress_epsilon)
        self.block_radius = positive("block_radius", block_radius)
        self.block_ahead = nonnegative("block_ahead", block_ahead)
        self.goal_tolerance = nonnegative("goal_tolerance", goal_tolerance)
        self.block_memory = positive("block_memory", block_memory)
        self.max_detour = nonnegative("max_detour", max_detour)
        self.sight_clearance = (
            None if sight_clearance is None else nonnegative("sight_clearance", sight_clearance)
        )
        if give_way is not None and not isinstance(give_way, GiveWay):
            raise InputError(f"give_way must be a GiveWay or None, got {type(give_way).__name__}")
        self.give_way = give_way
        self.sight_time = None if sight_time is None else positive("sight_time", sight_time)
        self.sight_speed = nonnegative("sight_speed", sight_speed)
        # a robot that stopped closer than the clearance to a wall (yielding) still gets
        # a route: from its position to the nearest cell that keeps the clearance
        self._escape = self.clearance + self.field.resolution
        self._given = None if route is None else as_array("route", route, (None, 2))
        self._start = None if start is None else as_array("start", start, (2,))
        self.reset()

    def reset(self) -> None:
        """Forget the progress, the replans and the marked discs (back to the first route)."""
        self.replans = 0
        self.blocked_at: list[NDArray[np.float64]] = []
        # (time marked, (centre [m], radius [m]))
        self._marked: list[tuple[float, tuple[NDArray[np.float64], float]]] = []
        self._history: deque[tuple[float, float]] = deque()
        self._time = 0.0
        if self.give_way is not None:
            self.give_way.reset()
        self.path: PathReference | None = None
        if self._given is not None:
            self.path = PathReference(self._given)
        elif self._start is not None:
            self.path = PathReference(
                plan_route(
                    self.field, self._start, self.goal, self.clearance, start_escape=self._escape
                )
            )

    # ------------------------------------------------------------------ per step
    def reference(
        self,
        position: ArrayLike,
        dt: float,
        people: tuple[ArrayLike, ArrayLike] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The per-stage reference (N, 2) [m] and the carrot (2,) [m] from ``position`` (2,).

        Call once per control step of ``dt`` [s]: the call advances the
        follower's clock, watches the progress and replans when blocked.
        ``people``: their positions (M, 2) [m] and velocities (M, 2) [m/s]
        (NaN rows: absent), for the give-way rule; while it holds, every stage
        and the carrot are its waiting place.

        Raises
        ------
        NoRouteError
            No route from the first position to the goal keeps the clearance.
        """
        p = as_array("position", position, (2,))
        step = positive("dt", dt)
        if self.path is None:
            self.path = PathReference(
                plan_route(self.field, p, self.goal, self.clearance, start_escape=self._escape)
            )
        s = self.path.project(p)
        self._time += step
        self._history.append((self._time, s))
        while self._history and self._history[0][0] < self._time - self.blocked_time - 1e-9:
            self._history.popleft()
        if self.give_way is not None:
            pos, vel = (None, None) if people is None else people
            place = self.give_way.hold(self.path, self.field, p, s, step, pos, vel)
            if place is not None:
                self._history.clear()  # waiting on purpose is not being blocked
                return np.repeat(place[None], self.horizon, axis=0), place.copy()
        if self._blocked(p):
            self._replan(p)
        ref, carrot = self.path.stage_reference(
            p, self.reference_speed(p, s, step), step, self.horizon, lookahead=self.lookahead
        )
        if self.sight_clearance is not None:
            ref, carrot = self._in_sight(p, ref, carrot)
        return ref, carrot

    def reference_speed(self, p: NDArray[np.float64], progress: float, dt: float) -> float:
        """The reference speed [m/s] at ``p`` (2,) [m], ``progress`` [m] along the route.

        ``speed``, limited by the visible free distance with ``sight_time`` (the
        constructor's notes).
        """
        if self.sight_time is None or self.path is None:
            return self.speed
        reach = self.speed * dt * self.horizon + self.lookahead
        res = self.field.resolution
        s = progress + np.arange(2.0 * res, reach + 1e-9, 2.0 * res)
        s = s[s <= self.path.length]
        if s.size == 0:
            return self.speed
        pts = self.path.point_at(s)  # (S, 2)
        n = int(np.ceil(reach / (0.5 * res)))
        t = np.linspace(0.0, 1.0, max(n, 2) + 1)[:, None, None]
        samples = p + t * (pts - p)  # (T, S, 2)
        seen = self.field.values(samples.reshape(-1, 2)).reshape(samples.shape[:2])
        # the robot may stand closer to a wall than that: only look beyond its own cell
        near = np.linalg.norm(samples - p, axis=2) < 2.0 * res
        hidden = np.flatnonzero(~np.all((seen > 0.0) | near, axis=0))
        free = reach if hidden.size == 0 else float(s[hidden[0]] - progress)
        return float(min(self.speed, max(self.sight_speed, free / self.sight_time)))

    def _in_sight(
        self, p: NDArray[np.float64], ref: NDArray[np.float64], carrot: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Stages (and the carrot) past the first one hidden from ``p`` by a wall, set to it.

        A stage is in sight when the straight segment from ``p`` to it keeps
        ``sight_clearance`` from the obstacles (the field sampled every half
        cell). Stage 1 is always kept.
        """
        clr = float(self.sight_clearance)  # type: ignore[arg-type]
        pts = np.vstack([ref, carrot[None]])
        n = int(
            np.ceil(float(np.linalg.norm(pts - p, axis=1).max()) / (0.5 * self.field.resolution))
        )
        t = np.linspace(0.0, 1.0, max(n, 2) + 1)[:, None, None]
        samples = p + t * (pts - p)  # (S, N+1, 2)
        seen = self.field.values(samples.reshape(-1, 2)).reshape(samples.shape[:2]).min(axis=0)
        seen = seen >= clr - 1e-9
        # the robot itself may stand closer to a wall than that: only look beyond it
        seen |= np.linalg.norm(pts - p, axis=1) < self.field.resolution
        hidden = np.flatnonzero(~seen[1:-1]) + 1  # stage 1 always kept
        if hidden.size == 0 and seen[-1]:
            return ref, carrot
        last = int(hidden[0]) - 1 if hidden.size else len(ref) - 1
        out = ref.copy()
        out[last + 1 :] = ref[last]
        return out, ref[last].copy()

    @property
    def route(self) -> NDArray[np.float64]:
        """The route (K, 2) [m] being followed (empty before the first one)."""
        return np.zeros((0, 2)) if self.path is None else self.path.path.copy()

    def _blocked(self, p: NDArray[np.float64]) -> bool:
        """No progress over a full ``blocked_time`` window, away from the goal."""
        if float(np.hypot(*(p - self.goal))) <= self.goal_tolerance:
            return False
        t0, s0 = self._history[0]
        t1, s1 = self._history[-1]
        if t1 - t0 < self.blocked_time - 1e-9:
            return False
        return s1 - s0 < self.progress_epsilon

    def _replan(self, p: NDArray[np.float64]) -> None:
        """A new route from ``p`` around a disc marked at the blocked place (or without it)."""
        assert self.path is not None
        centre = self.path.point_at(self.path.progress + self.block_ahead)
        self._marked = [(t, c) for t, c in self._marked if t > self._time - self.block_memory]
        # the robot must stay outside the disc and its clearance, or no route can start
        radius = float(np.hypot(*(centre - p))) - self.clearance - self.field.resolution
        radius = min(self.block_radius, radius)
        discs = [*(c for _, c in self._marked), *([(centre, radius)] if radius > 0 else [])]
        blocked = self._with_discs(discs)
        try:  # the shortest way from here on the map as it is
            fresh: NDArray[np.float64] | None = plan_route(
                self.field, p, self.goal, self.clearance, start_escape=self._escape
            )
        except NoRouteError:
            fresh = None
        route: NDArray[np.float64] | None
        try:
            route = plan_route(blocked, p, self.goal, self.clearance, start_escape=self._escape)
            if fresh is not None and _length(route) > _length(fresh) + self.max_detour:
                # people in a corridor block it for a while: waiting beats going round
                # the building (a map with no other way gets here too, through the raise)
                raise NoRouteError(
                    f"detour of {_length(route):.1f} m for a {_length(fresh):.1f} m way"
                )
            self.blocked_at.append(centre)
            if radius > 0:
                self._marked.append((self._time, (centre, radius)))
        except NoRouteError:
            route = fresh
        if route is not None:
            self.path = PathReference(route)
        self.replans += 1
        self._history.clear()

    def _with_discs(self, discs: list[tuple[NDArray[np.float64], float]]) -> SignedDistanceField:
        """The field with disc obstacles ``(centre (2,) [m], radius [m])``.

        The union's distance is the minimum of the distances (exact outside both).
        """
        f = self.field
        rows, cols = f.values_grid.shape
        jj, ii = np.meshgrid(np.arange(cols), np.arange(rows))
        c, s = np.cos(f.origin[2]), np.sin(f.origin[2])
        u, v = (jj + 0.5) * f.resolution, (ii + 0.5) * f.resolution
        x = f.origin[0] + c * u - s * v
        y = f.origin[1] + s * u + c * v
        vals = np.array(f.values_grid)
        for ctr, rad in discs:
            vals = np.minimum(vals, np.hypot(x - ctr[0], y - ctr[1]) - rad)
        vals.setflags(write=False)
        return SignedDistanceField(values_grid=vals, resolution=f.resolution, origin=f.origin)


def _length(route: NDArray[np.float64]) -> float:
    """Arc length [m] of a polyline (K, 2)."""
    return float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())
