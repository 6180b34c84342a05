"""Giving way at a bottleneck of the route: wait beside a door while people come through it.

A door or a gap narrower than the robot and a person side by side is used by one
of them at a time. A robot that waits *in* its mouth blocks the people on the
other side, who wait for it in turn (people do not walk through a robot): both
stand still. :class:`GiveWay` is the rule a person follows there: when someone is
coming through the narrow section towards the robot (or stands in it), the robot
waits beside its mouth, out of the way of the people who come out of it, and goes
once the section is clear.

**Narrow sections.** Along the route, sampled every ``sample`` metres, the free
width at a sample is its shortest free chord (over 16 directions, the distance to
the first obstacle one way plus that the other way: the map's signed distance
field marched in steps of its resolution; :func:`free_widths`). A run of samples
narrower than ``narrow_width`` (default: the robot's and a person's diameters plus
``passing_margin``) is a *section* (:func:`narrow_sections`): its ``centre`` is the
narrowest sample, its ``axis`` the unit vector across that sample's shortest chord
pointing the route's way (through a door: the door's axis, whatever the angle the
route crosses it at), ``[lo, hi]`` its samples' extent along the axis and
``half_width`` half the narrowest chord. Coordinates ``(along, across)`` are taken
from the centre along the axis and its left normal.

**Conflict.** The next section ahead of the robot (its arc length interval ends
after the robot's progress and starts at most ``look_ahead`` ahead) is *busy* while
the robot is neither in it (``lo ≤ along ≤ hi``, ``|across| ≤ half_width``) nor
beyond it (``along > hi``), and

* someone is in it who does not walk through it the robot's way (velocity along
  the axis ≤ ``follow_speed``), or
* someone walks against the robot's way (velocity along the axis < 0, speed ≥
  ``moving_speed``) and their constant-velocity path enters it (``|across| ≤
  half_width``, ``along`` within ``[lo − 0.1, hi + 0.1]``) within
  ``min(conflict_time, (end + mouth − progress)/speed + time_margin)`` seconds:
  before the robot could be through it, or
* someone stands (slower than ``moving_speed``) in its far mouth (``|across| ≤
  half_width``, ``hi < along ≤ hi + mouth``): they may be waiting for the robot to
  clear the way. Still standing ``standing_wait`` seconds into a wait (the robot
  then out of their way), they stopped there for good: that place is not waited
  for again.

**Waiting.** While the section is busy the reference holds at a *waiting place*,
chosen when the wait starts: among the points ``centre + (lo − α)·axis ± β·normal``
(``α`` in ``wait_back``, ``β`` in ``wait_side``: beside the door, before it) that
keep ``wait_clearance`` from the map, the one with the largest
``min(1.5, distance to the people's constant-velocity paths over conflict_time)
− 0.4·(distance to the robot) − 0.2·(distance to the centre)``. After ``clear_steps``
steps without a conflict the robot goes; after ``max_wait`` seconds of waiting it
goes regardless and does not yield at that section for ``commit_time`` seconds
(someone in the door for good must not hold it forever: the route follower's
blocked rule then takes over).

**Stuck in the mouth.** The constant-velocity test misses people who walk along
the far wall to the door and wait beside it, and a robot stopped by their
predicted discs in the near mouth (``lo − mouth ≤ along < lo``, ``|across| ≤
half_width``) blocks them in turn: nobody moves. When the robot has moved less
than ``rest_distance`` over the last ``stuck_time`` seconds there while someone is
on the far side (``hi < along ≤ hi + far_reach``, ``|across| ≤ far_reach``), it
gives way as above for at least ``yield_time`` seconds while someone is still
there (longer while the other conditions hold), at most ``max_yields`` times per
section.

**Stuck in the section.** A robot that got into the section (``lo ≤ along ≤ hi +
robot_radius``, ``|across| ≤ half_width``: its body still in it) while people come
up to its far side is worse: they press against it, it cannot go on, and nobody
passes. When it has moved less than ``rest_distance`` over the last
``back_out_time`` seconds there while someone is on the far side who does not walk
away from the section (velocity along the axis ≤ ``follow_speed``), it backs out:
the reference holds at a waiting place before the section (chosen as above) for at
least ``yield_time`` seconds, and longer while the other conditions hold. The robot
model decides how it gets there (a unicycle without reverse turns and drives out).
It counts against the same ``max_yields``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sqpnav._validation import as_array, nonnegative, positive, positive_int
from sqpnav.errors import InputError
from sqpnav.maps.route import PathReference
from sqpnav.maps.sdf import SignedDistanceField

__all__ = ["GiveWay", "NarrowSection", "free_widths", "narrow_sections"]

#: People standing within this of a place where someone stood for good are that person [m].
_SAME_PLACE = 0.3


@dataclass(frozen=True)
class NarrowSection:
    """A narrow section ``[start, end]`` of a route's arc length [m].

    Attributes
    ----------
    start, end : float
        Arc lengths [m] of its first and last narrow sample (``start ≤ end``).
    centre : ndarray, shape (2,)
        Its narrowest sample [m].
    axis : ndarray, shape (2,)
        Unit vector across its narrowest chord, pointing the route's way
        (through a door: the door's axis).
    lo, hi : float
        Extent of its samples along ``axis`` from ``centre`` [m] (``lo ≤ 0 ≤ hi``).
    half_width : float
        Half its narrowest chord [m].
    """

    start: float
    end: float
    centre: NDArray[np.float64]
    axis: NDArray[np.float64]
    lo: float
    hi: float
    half_width: float

    def coordinates(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """``(along, across)`` (M, 2) [m] of ``points`` (M, 2) [m] from ``centre``, ``axis``."""
        d = np.asarray(points, dtype=np.float64) - self.centre
        a = self.axis
        return np.stack([d @ a, d @ np.array([-a[1], a[0]])], axis=-1)


def free_widths(
    path: PathReference,
    field: SignedDistanceField,
    sample: float = 0.05,
    max_width: float = 3.0,
    directions: int = 16,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The free width at samples every ``sample`` metres along the route.

    The width at a point is its shortest free chord: over ``directions`` line
    directions through it (evenly spread over 180°), the distance to the first
    obstacle one way plus that the other way (the field marched in steps of its
    resolution). Across a corridor that is its width; in a door, the door's
    width whatever the angle the route crosses it at (a perpendicular to the
    route would miss a thin wall crossed at a slant); next to a wall's corner,
    the corridor's width, not twice the clearance.

    Parameters
    ----------
    path : PathReference
        The route.
    field : SignedDistanceField
        The map's distance field.
    sample : float
        Spacing of the samples along the route [m], > 0.
    max_width : float
        Each way is searched up to ``max_width / 2`` [m]; wider is reported as that.
    directions : int
        Chord directions tried (≥ 2).

    Returns
    -------
    s : ndarray, shape (S,)
        Arc lengths of the samples [m].
    points : ndarray, shape (S, 2)
        The samples [m].
    chords : ndarray, shape (S, 2)
        Unit direction of each sample's shortest chord (across a door: along its wall).
    widths : ndarray, shape (S,)
        Shortest free chord through each sample [m] (at most ``max_width``).
    """
    step = positive("sample", sample)
    half = 0.5 * positive("max_width", max_width)
    if positive_int("directions", directions) < 2:
        raise InputError(f"directions must be >= 2, got {directions!r}")
    s = np.linspace(0.0, path.length, max(int(np.ceil(path.length / step)), 1) + 1)
    pts = path.point_at(s)
    ang = np.pi * np.arange(int(directions)) / int(directions)
    dirs = np.stack([np.cos(ang), np.sin(ang)], axis=1)  # (D, 2)
    res = field.resolution
    r = np.arange(res, half + 1e-9, res)  # (R,)
    chord = np.zeros((len(s), len(dirs)))
    for sign in (1.0, -1.0):
        rays = pts[:, None, None, :] + sign * r[None, None, :, None] * dirs[None, :, None, :]
        vals = field.values(rays.reshape(-1, 2)).reshape(len(s), len(dirs), len(r))
        blocked = vals <= 0.0
        first = np.where(blocked.any(axis=2), np.argmax(blocked, axis=2), len(r) - 1)
        chord += r[first]
    k = np.argmin(chord, axis=1)
    return s, pts, dirs[k], np.minimum(chord[np.arange(len(s)), k], 2.0 * half)


def narrow_sections(
    path: PathReference,
    field: SignedDistanceField,
    narrow_width: float,
    sample: float = 0.05,
    merge_gap: float = 0.5,
) -> list[NarrowSection]:
    """The route's sections narrower than ``narrow_width`` [m] (see the module notes).

    Runs of narrow samples closer than ``merge_gap`` [m] are one section.
    """
    width = positive("narrow_width", narrow_width)
    s, pts, chords, widths = free_widths(path, field, sample, max_width=max(3.0, 2.0 * width))
    narrow = np.flatnonzero(widths < width)
    if narrow.size == 0:
        return []
    runs: list[list[int]] = [[int(narrow[0]), int(narrow[0])]]
    for i in narrow[1:]:
        if s[i] - s[runs[-1][1]] <= merge_gap:
            runs[-1][1] = int(i)
        else:
            runs.append([int(i), int(i)])
    out = []
    for i0, i1 in runs:
        k = i0 + int(np.argmin(widths[i0 : i1 + 1]))
        c = chords[k]
        axis = np.array([-c[1], c[0]])
        way = path.point_at(min(s[k] + 0.05, path.length)) - path.point_at(max(s[k] - 0.05, 0.0))
        if float(way @ axis) < 0.0:
            axis = -axis
        along = (pts[i0 : i1 + 1] - pts[k]) @ axis
        out.append(
            NarrowSection(
                start=float(s[i0]),
                end=float(s[i1]),
                centre=pts[k].copy(),
                axis=axis,
                lo=float(min(along.min(), 0.0)),
                hi=float(max(along.max(), 0.0)),
                half_width=0.5 * float(widths[k]),
            )
        )
    return out


@dataclass
class GiveWay:
    """The give-way rule at the route's narrow sections (see the module notes).

    Parameters
    ----------
    robot_radius : float
        [m], > 0.
    person_radius : float
        Radius of the people the section is too narrow to pass [m], > 0.
    passing_margin : float
        ``narrow_width`` default: ``2·(robot_radius + person_radius) + passing_margin`` [m].
    narrow_width : float, optional
        Width [m] below which the route is a narrow section (overrides the default).
    mouth : float
        How far each side of a section its mouth reaches [m].
    look_ahead : float
        Sections whose entry is farther ahead than this are ignored [m].
    speed : float
        The robot's speed through the section, for its crossing time [m/s].
    time_margin : float
        Added to the robot's crossing time [s].
    conflict_time : float
        Longest prediction of a person's path [s].
    moving_speed : float
        People slower than this are walking nowhere (only those in the section count) [m/s].
    follow_speed : float
        A person in the section walking the robot's way faster than this is followed [m/s].
    wait_back, wait_side : tuple of float
        Candidate offsets of the waiting place before the entry and to the sides [m].
    wait_clearance : float
        Least map clearance of a waiting place [m].
    clear_steps : int
        Steps without a conflict before the robot goes.
    max_wait : float
        Longest wait at one section [s].
    commit_time : float
        After a ``max_wait`` wait, no yielding at that section for this long [s].
    standing_wait : float
        People standing in the far mouth are waited for this long [s]; still
        standing then (the robot out of their way), they are taken to have stopped
        there for good and are not waited for again.
    stuck_time : float
        At rest this long [s] in the near mouth with someone on the far side: give way.
    rest_distance : float
        At rest: moved less than this [m] over the watched time.
    far_reach : float
        How far beyond the section (and to its sides) someone counts as on its far side [m].
    yield_time : float
        Least time [s] a stuck robot gives way (mouth or section).
    max_yields : int
        Give-way yields of a stuck robot per section (0: the stuck rules are off).
    back_out_time : float
        At rest this long [s] in the section itself with someone on the far side
        who does not walk away: back out of it (module notes).
    """

    robot_radius: float
    person_radius: float = 0.3
    passing_margin: float = 0.3
    narrow_width: float | None = None
    mouth: float = 0.9
    look_ahead: float = 3.0
    speed: float = 1.0
    time_margin: float = 1.0
    conflict_time: float = 4.0
    moving_speed: float = 0.25
    follow_speed: float = 0.3
    wait_back: tuple[float, ...] = (0.9, 1.3, 1.8)
    wait_side: tuple[float, ...] = (0.9, 1.3, 1.8)
    wait_clearance: float = 0.45
    clear_steps: int = 2
    max_wait: float = 10.0
    commit_time: float = 6.0
    standing_wait: float = 3.0
    stuck_time: float = 1.0
    rest_distance: float = 0.1
    far_reach: float = 2.5
    yield_time: float = 3.0
    max_yields: int = 2
    back_out_time: float = 2.0
    waits: int = field(default=0, init=False)
    back_outs: int = field(default=0, init=False)
    waiting: NDArray[np.float64] | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        positive("robot_radius", self.robot_radius)
        positive("person_radius", self.person_radius)
        nonnegative("passing_margin", self.passing_margin)
        if self.narrow_width is not None:
            positive("narrow_width", self.narrow_width)
        for name in (
            "mouth",
            "time_margin",
            "wait_clearance",
            "commit_time",
            "standing_wait",
            "rest_distance",
            "far_reach",
            "yield_time",
        ):
            nonnegative(name, getattr(self, name))
        for name in (
            "look_ahead",
            "speed",
            "conflict_time",
            "max_wait",
            "stuck_time",
            "back_out_time",
        ):
            positive(name, getattr(self, name))
        if not isinstance(self.max_yields, int) or self.max_yields < 0:
            raise InputError(f"max_yields must be an integer >= 0, got {self.max_yields!r}")
        nonnegative("moving_speed", self.moving_speed)
        nonnegative("follow_speed", self.follow_speed)
        if not self.wait_back or not self.wait_side:
            raise InputError("wait_back and wait_side need at least one offset each")
        positive_int("clear_steps", self.clear_steps)
        self.reset()

    @property
    def width(self) -> float:
        """The width [m] below which the route is a narrow section."""
        if self.narrow_width is not None:
            return float(self.narrow_width)
        return 2.0 * (self.robot_radius + self.person_radius) + self.passing_margin

    def reset(self) -> None:
        """Forget the sections, the wait and the clock (a new route or episode)."""
        self._path: PathReference | None = None
        self._sections: list[NarrowSection] = []
        self._time = 0.0
        self._wait_start: float | None = None
        self._clear = 0
        self._section: int | None = None
        self._committed: dict[int, float] = {}
        self._parked: dict[int, list[NDArray[np.float64]]] = {}
        self._trail: deque[tuple[float, NDArray[np.float64]]] = deque()
        self._yields: dict[int, int] = {}
        self._yield_until: dict[int, float] = {}
        self.waiting = None
        self.back_outs = 0
        self.waits = 0

    def _sections_of(self, path: PathReference, field: SignedDistanceField) -> list[NarrowSection]:
        if path is not self._path:
            self._path = path
            self._sections = narrow_sections(path, field, self.width)
            self._wait_start, self._section, self.waiting = None, None, None
            self._committed, self._parked = {}, {}
            self._yields, self._yield_until = {}, {}
        return self._sections

    def conflict(
        self,
        section: NarrowSection,
        progress: float,
        positions: NDArray[np.float64],
        velocities: NDArray[np.float64],
    ) -> bool:
        """Whether a person conflicts with the robot at ``section`` (module notes).

        ``positions``, ``velocities``: (M, 2) [m], [m/s] of the present people.
        """
        if len(positions) == 0:
            return False
        uv = section.coordinates(positions)
        along_v = velocities @ section.axis  # (M,)
        speed = np.linalg.norm(velocities, axis=1)
        lateral = np.abs(uv[:, 1]) <= section.half_width
        inside = lateral & (uv[:, 0] >= section.lo) & (uv[:, 0] <= section.hi)
        if np.any(inside & (along_v <= self.follow_speed)):
            return True
        crossing = (section.end + self.mouth - progress) / self.speed + self.time_margin
        horizon = min(self.conflict_time, crossing)
        taus = np.arange(0.0, horizon + 1e-9, 0.25)
        against = (along_v < 0.0) & (speed >= self.moving_speed)
        if not np.any(against):
            return False
        paths = positions[against, None, :] + taus[None, :, None] * velocities[against, None, :]
        cv = section.coordinates(paths.reshape(-1, 2))
        hit = (
            (np.abs(cv[:, 1]) <= section.half_width)
            & (cv[:, 0] >= section.lo - 0.1)
            & (cv[:, 0] <= section.hi + 0.1)
        )
        return bool(np.any(hit))

    def standing(
        self,
        section: NarrowSection,
        positions: NDArray[np.float64],
        velocities: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Positions (K, 2) [m] of the people standing in the far mouth of ``section``.

        Slower than ``moving_speed``, within the section's half width of its axis and
        at most ``mouth`` beyond its far end: people who may be waiting for the way
        through to clear (or who stopped there for good).
        """
        if len(positions) == 0:
            return np.zeros((0, 2))
        uv = section.coordinates(positions)
        speed = np.linalg.norm(velocities, axis=1)
        far = (
            (np.abs(uv[:, 1]) <= section.half_width)
            & (uv[:, 0] > section.hi)
            & (uv[:, 0] <= section.hi + self.mouth)
            & (speed < self.moving_speed)
        )
        return np.asarray(positions[far], dtype=np.float64)

    def _waiting_place(
        self,
        section: NarrowSection,
        field: SignedDistanceField,
        robot: NDArray[np.float64],
        positions: NDArray[np.float64],
        velocities: NDArray[np.float64],
    ) -> NDArray[np.float64] | None:
        q, t = section.centre, section.axis
        n = np.array([-t[1], t[0]])
        back = section.lo
        cands = np.array(
            [
                q + (back - a) * t + side * b * n
                for a in self.wait_back
                for b in self.wait_side
                for side in (1.0, -1.0)
            ]
        )
        ok = field.values(cands) >= self.wait_clearance
        if not np.any(ok):
            return None
        cands = cands[ok]
        if len(positions):
            taus = np.arange(0.0, self.conflict_time + 1e-9, 0.25)
            paths = (positions[:, None, :] + taus[None, :, None] * velocities[:, None, :]).reshape(
                -1, 2
            )
            away = np.linalg.norm(cands[:, None, :] - paths[None], axis=2).min(axis=1)
            away = np.minimum(away, 1.5)
        else:
            away = np.full(len(cands), 1.5)
        near = 0.4 * np.linalg.norm(cands - robot, axis=1) + 0.2 * np.linalg.norm(cands - q, axis=1)
        score = away - near
        return np.asarray(cands[int(np.argmax(score))], dtype=np.float64)

    def hold(
        self,
        path: PathReference,
        field: SignedDistanceField,
        robot: ArrayLike,
        progress: float,
        dt: float,
        positions: ArrayLike | None = None,
        velocities: ArrayLike | None = None,
    ) -> NDArray[np.float64] | None:
        """The waiting place (2,) [m] when the robot should give way this step, else ``None``.

        Call once per control step of ``dt`` [s] with the route being followed,
        the robot's position (2,) [m], its progress along the route [m] and the
        people (M, 2) positions [m] and velocities [m/s] (rows with a NaN are
        absent people and ignored).
        """
        self._time += positive("dt", dt)
        p = as_array("robot", robot, (2,))
        sections = self._sections_of(path, field)
        pos = np.zeros((0, 2)) if positions is None else _rows("positions", positions)
        vel = np.zeros((0, 2)) if velocities is None else _rows("velocities", velocities)
        if vel.shape != pos.shape:
            raise InputError(f"velocities must have shape {pos.shape}, got {vel.shape}")
        present = np.all(np.isfinite(pos), axis=1) & np.all(np.isfinite(vel), axis=1)
        pos, vel = pos[present], vel[present]
        self._trail.append((self._time, p.copy()))
        watch = max(self.stuck_time, self.back_out_time)
        while len(self._trail) > 1 and self._trail[1][0] <= self._time - watch + 1e-9:
            self._trail.popleft()
        for j, sec in enumerate(sections):
            if self._committed.get(j, -np.inf) > self._time:
                continue
            along, across = sec.coordinates(p[None])[0]
            if self._backing_out(j, sec, float(along), float(across), pos, vel):
                self._clear = 0
                return self._wait_at(j, sec, field, p, pos, vel)
        ahead = [
            i
            for i, sec in enumerate(sections)
            if sec.end >= progress and sec.start - progress <= self.look_ahead
        ]
        if not ahead:
            return self._go()
        i = ahead[0]
        sec = sections[i]
        along, across = sec.coordinates(p[None])[0]
        inside = sec.lo <= along <= sec.hi and abs(across) <= sec.half_width
        past = along > sec.hi
        if inside or past or self._committed.get(i, -np.inf) > self._time:
            return self._go()  # in the section already, or it waited there long enough
        busy = self.conflict(sec, progress, pos, vel)
        if not busy:
            standing = self.standing(sec, pos, vel)
            parked = self._parked.setdefault(i, [])
            if len(standing) and parked:
                far = np.linalg.norm(standing[:, None] - np.array(parked)[None], axis=2)
                standing = standing[far.min(axis=1) > _SAME_PLACE]
            waited = self.waiting is not None and self._section == i
            if (
                len(standing)
                and waited
                and self._wait_start is not None
                and self._time - self._wait_start >= self.standing_wait
            ):
                # still standing with the robot out of their way: they stopped there for good
                parked.extend(np.asarray(standing))
                standing = standing[:0]
            busy = len(standing) > 0
        if not busy:
            busy = self._stuck(i, sec, float(along), float(across), pos)
        if not busy:
            if self.waiting is None:
                return None
            self._clear += 1
            if self._clear >= self.clear_steps:
                return self._go()
            return self.waiting
        self._clear = 0
        return self._wait_at(i, sec, field, p, pos, vel)

    def _wait_at(
        self,
        i: int,
        section: NarrowSection,
        field: SignedDistanceField,
        robot: NDArray[np.float64],
        positions: NDArray[np.float64],
        velocities: NDArray[np.float64],
    ) -> NDArray[np.float64] | None:
        """The waiting place of section ``i`` (chosen when the wait starts), or ``None``.

        ``None`` when no place keeps ``wait_clearance`` or the wait lasted
        ``max_wait`` (then no yielding there for ``commit_time``).
        """
        if self.waiting is None or self._section != i:
            place = self._waiting_place(section, field, robot, positions, velocities)
            if place is None:
                return None
            self.waiting, self._section, self._wait_start = place, i, self._time
            self.waits += 1
        assert self._wait_start is not None
        if self._time - self._wait_start > self.max_wait:
            self._committed[i] = self._time + self.commit_time
            return self._go()
        return self.waiting

    def far_side(self, section: NarrowSection, positions: NDArray[np.float64]) -> bool:
        """Whether someone is on the far side of ``section`` (within ``far_reach``).

        ``positions``: (M, 2) [m] of the present people.
        """
        return bool(np.any(self._beyond(section, positions)))

    def _beyond(self, section: NarrowSection, positions: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Which of ``positions`` (M, 2) [m] are on the far side within ``far_reach`` (M,)."""
        if len(positions) == 0:
            return np.zeros(0, dtype=bool)
        uv = section.coordinates(positions)
        return np.asarray(
            (uv[:, 0] > section.hi)
            & (uv[:, 0] <= section.hi + self.far_reach)
            & (np.abs(uv[:, 1]) <= self.far_reach)
        )

    def at_rest(self, duration: float | None = None) -> bool:
        """Whether the robot moved less than ``rest_distance`` over the last ``duration`` [s].

        ``duration``: ``stuck_time`` by default; at most ``max(stuck_time,
        back_out_time)`` (the positions kept).
        """
        span = self.stuck_time if duration is None else float(duration)
        times = [t for t, _ in self._trail]
        if times[0] > self._time - span + 1e-9:
            return False  # not watched that long yet
        # the last position at or before the span's start, and every one after it
        first = max(k for k, t in enumerate(times) if t <= self._time - span + 1e-9)
        now = self._trail[-1][1]
        return all(
            float(np.linalg.norm(q - now)) < self.rest_distance
            for _, q in list(self._trail)[first:]
        )

    def pressing(
        self,
        section: NarrowSection,
        positions: NDArray[np.float64],
        velocities: NDArray[np.float64],
    ) -> bool:
        """Whether someone on the far side of ``section`` does not walk away from it.

        On the far side within ``far_reach`` (:meth:`far_side`) with a velocity
        along the axis ≤ ``follow_speed``: waiting for the way through, or coming.
        ``positions``, ``velocities``: (M, 2) [m], [m/s] of the present people.
        """
        beyond = self._beyond(section, positions)
        if not np.any(beyond):
            return False
        return bool(np.any(beyond & (velocities @ section.axis <= self.follow_speed)))

    def _backing_out(
        self,
        i: int,
        section: NarrowSection,
        along: float,
        across: float,
        positions: NDArray[np.float64],
        velocities: NDArray[np.float64],
    ) -> bool:
        """The stuck-in-the-section condition at section ``i`` (module notes)."""
        in_it = section.lo <= along <= section.hi + self.robot_radius
        if not in_it or abs(across) > section.half_width:
            return False
        if not self.pressing(section, positions, velocities):
            return False
        if self._time < self._yield_until.get(i, -np.inf):
            return True
        if self._yields.get(i, 0) >= self.max_yields or not self.at_rest(self.back_out_time):
            return False
        self._start_yield(i)
        self.back_outs += 1
        return True

    def _start_yield(self, i: int) -> None:
        """Count a yield at section ``i`` and hold it for ``yield_time``."""
        self._yields[i] = self._yields.get(i, 0) + 1
        self._yield_until[i] = self._time + self.yield_time

    def _stuck(
        self,
        i: int,
        section: NarrowSection,
        along: float,
        across: float,
        positions: NDArray[np.float64],
    ) -> bool:
        """The stuck-in-the-mouth condition at section ``i`` (module notes)."""
        if not self.far_side(section, positions):
            return False
        if self._time < self._yield_until.get(i, -np.inf):
            return True
        before = section.lo - self.mouth <= along < section.lo
        in_mouth = before and abs(across) <= section.half_width
        if not in_mouth or self._yields.get(i, 0) >= self.max_yields or not self.at_rest():
            return False
        self._start_yield(i)
        return True

    def _go(self) -> NDArray[np.float64] | None:
        self.waiting, self._section, self._wait_start, self._clear = None, None, None, 0
        return None


def _rows(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """``value`` as a float (M, 2) array; NaN rows (absent people) allowed."""
    arr = np.array(value, dtype=np.float64, copy=True).reshape(-1, 2) if np.size(value) else None
    if arr is None:
        return np.zeros((0, 2))
    if np.shape(value) != arr.shape or np.any(np.isinf(arr)):
        raise InputError(f"{name} must be finite (or NaN for absent) of shape (M, 2)")
    return arr
