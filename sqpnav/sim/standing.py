"""A route round the people who stand still: a static blockage is a map, not a risk.

In a dense crowd people stop and stand (CrowdNav's humans stand at their goals; in the
recordings groups stand and talk). The chance constraints keep the robot clear of a
standing person, but the planner's cost pulls it straight at its goal: when the straight
line runs through a group of standing people, the plan that meets every constraint and
costs least is to wait beside them — for ever, since they do not move. A navigation
stack's global planner would see them as obstacles in its costmap and route round them.

:class:`StandingDetour` does that for a policy without a map route: each step, the
people whose speed has been below ``standing_speed`` for ``standing_time``, and the
people who have stayed within ``stay_radius`` of where they are over the last
``stay_time`` whatever their speed (a person shuffling or creeping at 0.1–0.2 m/s in
a crowd, whose tracked speed flickers above the speed threshold, blocks the way as
much as one who stands), are static discs; when the segment from
the robot to its goal comes closer to one of them than ``robot_radius + radius +
margin``, the shortest route round them (:func:`sqpnav.maps.plan_route` on a signed
distance field of the discs) gives the planner a per-stage reference along the route at
the reference speed and a carrot beyond the last stage as its goal. With the straight
line clear (or no route: the goal itself inside a group) the planner gets the goal as
before. Moving people stay with the chance constraints alone: their prediction, not the
route, keeps the robot out of their way.
"""

from __future__ import annotations

import numpy as np

from sqpnav._validation import FloatArray, nonnegative, positive, positive_int
from sqpnav.maps import NoRouteError, PathReference, SignedDistanceField, plan_route
from sqpnav.sim.policy import Observation

__all__ = ["StandingDetour", "blocking_people", "disc_field"]


def disc_field(
    centres: FloatArray, radii: FloatArray, lower: FloatArray, upper: FloatArray, resolution: float
) -> SignedDistanceField:
    """Signed distance field [m] of discs over the box ``[lower, upper]`` (2,) [m].

    Parameters
    ----------
    centres : ndarray, shape (K, 2)
        Disc centres [m], K ≥ 1.
    radii : ndarray, shape (K,)
        Disc radii [m].
    lower, upper : ndarray, shape (2,)
        Corners of the box [m] the field covers (cell centres inside it).
    resolution : float
        Cell side [m].

    Returns
    -------
    SignedDistanceField
        Exact at the cell centres: ``min_j ‖x − c_j‖ − r_j`` (negative inside a disc).
    """
    res = positive("resolution", resolution)
    size = np.maximum(np.ceil((np.asarray(upper) - np.asarray(lower)) / res).astype(int), 1)
    xs = lower[0] + (np.arange(size[0]) + 0.5) * res
    ys = lower[1] + (np.arange(size[1]) + 0.5) * res
    gx, gy = np.meshgrid(xs, ys)  # rows along y, as the field's row 0 at the bottom
    d = np.hypot(gx[..., None] - centres[:, 0], gy[..., None] - centres[:, 1]) - radii
    vals = np.asarray(d.min(axis=-1), dtype=np.float64)
    vals.setflags(write=False)
    origin = np.array([lower[0], lower[1], 0.0])
    origin.setflags(write=False)
    return SignedDistanceField(values_grid=vals, resolution=res, origin=origin)


def blocking_people(
    start: FloatArray, goal: FloatArray, centres: FloatArray, clearance: FloatArray
) -> np.ndarray:
    """Which discs (K,) bool come closer than ``clearance`` (K,) [m] to the segment start→goal.

    ``start``, ``goal`` (2,) [m]; ``centres`` (K, 2) [m]. Point-to-segment distance.
    """
    seg = goal - start
    length2 = float(seg @ seg)
    rel = centres - start
    t = np.clip(rel @ seg / length2, 0.0, 1.0) if length2 > 0.0 else np.zeros(len(centres))
    closest = start + t[:, None] * seg
    return np.asarray(np.hypot(*(centres - closest).T) < clearance)


class StandingDetour:
    """Reference and goal round the people standing between the robot and its goal.

    Parameters
    ----------
    speed : float
        Reference speed along the route [m/s] (> 0): stage ``k = 1..N`` lies at arc
        length ``k·speed·dt``.
    horizon : int
        Stages ``N`` (≥ 1).
    dt : float
        Stage length [s] (> 0).
    standing_speed : float
        People slower than this [m/s] ... (≥ 0)
    standing_time : float
        ... for at least this long [s] (≥ 0) are static: a person who has just
        stopped, or whose track has just started at rest (every person at the start
        of an episode, a new track's zero velocity), is not yet.
    stay_radius : float or None
        A person whose sensed positions over the last ``stay_time`` all lie within
        this distance [m] (> 0) of their position now is static too, whatever their
        speed (mean speed at most ``stay_radius / stay_time``); ``None``: the speed
        test alone.
    stay_time : float
        The window [s] (> 0) of that test; a person seen for less than it is not
        static by it.
    margin : float
        Clearance [m] beyond the robot's and the person's radius that the route
        keeps and that the straight line must keep to count as clear (≥ 0).
    lookahead : float
        Carrot distance beyond the last stage [m] (≥ 0).
    resolution : float
        Grid cell [m] of the route's distance field (> 0).
    padding : float
        The grid covers the robot, the goal and the standing people plus this [m] (> 0).

    Attributes
    ----------
    route : ndarray, shape (K, 2), or None
        The last route [m] (``None`` when the last step needed none).
    """

    def __init__(
        self,
        speed: float,
        horizon: int,
        dt: float,
        standing_speed: float = 0.1,
        standing_time: float = 1.0,
        stay_radius: float | None = 0.4,
        stay_time: float = 2.0,
        margin: float = 0.15,
        lookahead: float = 1.0,
        resolution: float = 0.1,
        padding: float = 1.5,
    ) -> None:
        self.speed = positive("speed", speed)
        self.horizon = positive_int("horizon", horizon)
        self.dt = positive("dt", dt)
        self.standing_speed = nonnegative("standing_speed", standing_speed)
        self.standing_time = nonnegative("standing_time", standing_time)
        self.stay_radius = None if stay_radius is None else positive("stay_radius", stay_radius)
        self.stay_time = positive("stay_time", stay_time)
        self.margin = nonnegative("margin", margin)
        self.lookahead = nonnegative("lookahead", lookahead)
        self.resolution = positive("resolution", resolution)
        self.padding = positive("padding", padding)
        self.route: FloatArray | None = None
        self._slow_since: dict[int, float] = {}  # person id -> time [s] since it is slow
        # person id -> (times [s], positions [m]) seen over the last stay_time, oldest first
        self._seen: dict[int, tuple[list[float], list[FloatArray]]] = {}

    def reset(self) -> None:
        """Forget the last route and who has been standing (a new episode)."""
        self.route = None
        self._slow_since = {}
        self._seen = {}

    def standing(self, observation: Observation) -> np.ndarray:
        """Which sensed people (M,) bool have been slow for ``standing_time`` [s] or longer.

        Slow: slower than ``standing_speed`` [m/s]. Also standing: a person seen for
        ``stay_time`` [s] or longer whose positions over that window all lie within
        ``stay_radius`` [m] of the position now (:meth:`stayed`).

        People are told apart by ``Observation.human_ids`` (by their index without
        ids); call once per step, in order (it keeps when each one became slow).
        """
        vel = np.asarray(observation.human_velocities, dtype=np.float64).reshape(-1, 2)
        ids = observation.human_ids
        keys = np.arange(len(vel)) if ids is None else np.asarray(ids).reshape(-1)
        now = float(observation.time)
        slow = np.hypot(*vel.T) < self.standing_speed
        key_list = [int(k) for k in keys]
        since = {k: self._slow_since.get(k, now) for k, s in zip(key_list, slow, strict=True) if s}
        self._slow_since = since
        held = np.array([now - since.get(k, now) for k in key_list], dtype=np.float64)
        pos = np.asarray(observation.human_positions, dtype=np.float64).reshape(-1, 2)
        stayed = self.stayed(key_list, pos, now)
        return np.asarray((slow & (held >= self.standing_time)) | stayed)

    def stayed(self, keys: list[int], positions: FloatArray, now: float) -> np.ndarray:
        """Which people (M,) bool have stayed within ``stay_radius`` [m] for ``stay_time`` [s].

        ``keys`` (M,) person ids, ``positions`` (M, 2) [m] now, ``now`` [s]. Records
        the positions (call once per step, in order) and forgets people not seen
        now; all ``False`` with ``stay_radius=None``.
        """
        out = np.zeros(len(keys), dtype=bool)
        if self.stay_radius is None:
            return out
        start = now - self.stay_time + 1e-9
        seen: dict[int, tuple[list[float], list[FloatArray]]] = {}
        for i, key in enumerate(keys):
            times, points = self._seen.get(key, ([], []))
            times.append(now)
            points.append(positions[i].copy())
            while len(times) >= 2 and times[1] <= start:  # keep one sample at or before the window
                del times[0], points[0]
            seen[key] = (times, points)
            if times[0] <= start:
                dist = np.hypot(*(np.asarray(points) - positions[i]).T)
                out[i] = bool(dist.max() <= self.stay_radius)
        self._seen = seen
        return out

    def reference(self, observation: Observation) -> tuple[FloatArray | None, FloatArray]:
        """``(reference (N, 2) [m] or None, goal (2,) [m])`` for this step.

        ``None`` and the observation's goal when nobody standing is in the way (or
        no route round them reaches the goal); else the stages along the route and
        the carrot beyond them (the goal itself once the carrot reaches it).
        """
        goal = np.asarray(observation.goal, dtype=np.float64)[:2].copy()
        self.route = None
        pos = np.asarray(observation.human_positions, dtype=np.float64).reshape(-1, 2)
        radii = np.asarray(observation.human_radii, dtype=np.float64).reshape(-1)
        standing = self.standing(observation)
        if not len(pos) or not standing.any():
            return None, goal
        centres, r = pos[standing], radii[standing]
        robot = np.asarray(observation.robot_state, dtype=np.float64)[:2]
        clearance = observation.robot_radius + self.margin
        if not blocking_people(robot, goal, centres, r + clearance).any():
            return None, goal
        points = np.vstack([robot, goal, centres])
        lower = points.min(axis=0) - self.padding
        upper = points.max(axis=0) + self.padding
        field = disc_field(centres, r, lower, upper, self.resolution)
        try:
            route = plan_route(field, robot, goal, clearance, start_escape=1.0)
        except NoRouteError:
            return None, goal
        self.route = route
        path = PathReference(route) if len(route) >= 2 else None
        if path is None:
            return None, goal
        s = np.arange(1, self.horizon + 1) * self.speed * self.dt
        stages = path.point_at(s)
        end = float(s[-1]) + self.lookahead
        carrot = goal if end >= path.length else path.point_at(end)
        return np.asarray(stages), np.asarray(carrot, dtype=np.float64)
