"""Static worlds of the crowd simulator: wall polygons, their occupancy grid, routes, sight.

A :class:`WallMap` holds the walls of a scenario twice, in two exact forms of the
same geometry:

* ``polygons`` — counter-clockwise vertex lists [m]: what the ORCA humans and the
  ORCA robot get as ``pyrvo`` obstacles, what the robot's collision check and the
  line-of-sight test use;
* ``grid`` — an :class:`~sqpnav.maps.OccupancyGrid`: what a map-based planner gets
  (the static-obstacle term, routes on the inflated map).

Built from polygons (:meth:`WallMap.from_polygons`) the grid is their
rasterization (a cell is occupied when its centre is inside a polygon or an edge
crosses it); built from a grid (:meth:`WallMap.from_grid`, e.g. a map_server YAML +
PGM file) the polygons are the occupied cells merged into rectangles
(:func:`grid_rectangles`), so the collision geometry is exactly the grid's cells.

Geometry used by the simulator (all vectorized):

* robot–wall collision: the robot's swept segment over a step is closer than its
  radius to a wall edge, or starts inside a wall polygon
  (:meth:`WallMap.swept_clearance`);
* line of sight: a point is visible from the robot when the segment between them
  crosses no wall edge (:meth:`WallMap.line_of_sight`; a person is sensed when
  the line to its centre is clear);
* routes for humans and robot: :func:`sqpnav.maps.plan_route` on the map inflated
  by a clearance (:meth:`WallMap.route`); free-space samples
  (:meth:`WallMap.sample_free`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from sqpnav._validation import FloatArray, as_array, positive
from sqpnav.errors import InputError
from sqpnav.maps import OccupancyGrid, SignedDistanceField, plan_route
from sqpnav.sim.geometry import point_to_segment_distance, segment_segment_distance

#: cell size of the coarse routing field [m] (:attr:`WallMap.coarse_sdf`)
ROUTE_RESOLUTION = 0.1

__all__ = ["WallMap", "grid_rectangles", "points_in_polygons", "polygon_edges", "rectangle"]


def _ccw(poly: FloatArray) -> FloatArray:
    """The polygon with counter-clockwise vertex order (shoelace sign)."""
    x, y = poly[:, 0], poly[:, 1]
    area2 = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return poly if area2 >= 0.0 else poly[::-1].copy()


def polygon_edges(polygons: Sequence[FloatArray]) -> FloatArray:
    """All polygon edges as segments (S, 2, 2) ``[[a], [b]]`` [m] (closed polygons)."""
    segs = [np.stack([p, np.roll(p, -1, axis=0)], axis=1) for p in polygons if len(p) >= 2]
    return np.concatenate(segs).astype(np.float64) if segs else np.zeros((0, 2, 2))


def points_in_polygons(points: ArrayLike, polygons: Sequence[FloatArray]) -> np.ndarray:
    """Whether each point (P, 2) [m] lies strictly inside any polygon (even-odd rule), (P,) bool."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    polys = [q for q in polygons if len(q) >= 3]
    if not polys or p.shape[0] == 0:
        return np.zeros(p.shape[0], dtype=bool)
    return _inside(p, polygon_edges(polys), np.cumsum([0] + [len(q) for q in polys[:-1]]))


def _inside(p: FloatArray, segs: FloatArray, starts: np.ndarray) -> np.ndarray:
    """Even-odd test of points (P, 2) against polygons given as edges and first-edge indices."""
    if p.shape[0] == 0 or segs.shape[0] == 0:
        return np.zeros(p.shape[0], dtype=bool)
    a, b = segs[None, :, 0], segs[None, :, 1]
    y = p[:, 1:2]
    crosses = (a[..., 1] > y) != (b[..., 1] > y)  # (P, S)
    dy = b[..., 1] - a[..., 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = a[..., 0] + (y - a[..., 1]) * (b[..., 0] - a[..., 0]) / np.where(dy != 0, dy, 1.0)
    hit = crosses & (p[:, 0:1] < x_at)
    parity = np.add.reduceat(hit.astype(np.int64), starts, axis=1) % 2  # (P, polygons)
    return np.asarray(parity.any(axis=1))


def grid_rectangles(
    grid: OccupancyGrid, *, threshold: int = 50, unknown_is_occupied: bool = False
) -> list[FloatArray]:
    """The occupied cells of ``grid`` merged into rectangles, as world polygons (4, 2) [m].

    Each row's runs of occupied cells are merged with the identical runs of the
    rows above them (a run ends where the next row's run differs), so the union of
    the rectangles is exactly the union of the occupied cells, and axis-aligned
    walls give few rectangles. Corners are in the world frame (the grid's origin
    pose applied), counter-clockwise.

    Parameters
    ----------
    grid : OccupancyGrid
    threshold : int
        Cells with a value ≥ ``threshold`` [%] are occupied.
    unknown_is_occupied : bool
        Whether unknown cells (−1) count as occupied.
    """
    occ = grid.occupied_mask(threshold=threshold, unknown_is_occupied=unknown_is_occupied)
    h = occ.shape[0]
    open_runs: dict[tuple[int, int], int] = {}  # (j0, j1) -> first row
    boxes: list[tuple[int, int, int, int]] = []  # (i0, i1, j0, j1), i1/j1 exclusive
    for i in range(h + 1):
        runs: set[tuple[int, int]] = set()
        if i < h:
            row = np.concatenate([[False], occ[i], [False]])
            d = np.flatnonzero(np.diff(row.astype(np.int8)))
            runs = {(int(a), int(b)) for a, b in zip(d[::2], d[1::2], strict=True)}
        for run in list(open_runs):
            if run not in runs:
                boxes.append((open_runs.pop(run), i, run[0], run[1]))
        for run in runs:
            open_runs.setdefault(run, i)
    res = grid.resolution
    out = []
    for i0, i1, j0, j1 in sorted(boxes):
        uv = res * np.array([[j0, i0], [j1, i0], [j1, i1], [j0, i1]], dtype=np.float64)
        out.append(grid.grid_to_world(uv))
    return out


@dataclass(frozen=True, eq=False)
class WallMap:
    """The walls of a scenario: polygons and their occupancy grid (see the module docstring).

    Attributes
    ----------
    polygons : tuple of ndarray, shape (V, 2)
        Wall polygons, counter-clockwise vertices [m].
    grid : OccupancyGrid
        The same walls as an occupancy grid (0 free, 100 occupied).
    name : str
        Where the map came from (a scenario name or a file).
    """

    polygons: tuple[FloatArray, ...]
    grid: OccupancyGrid
    name: str = ""
    _segments: FloatArray = field(init=False, repr=False)
    _starts: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        polys = tuple(
            _ccw(as_array(f"polygons[{k}]", p, (None, 2))) for k, p in enumerate(self.polygons)
        )
        for k, p in enumerate(polys):
            if len(p) < 3:
                raise InputError(f"polygons[{k}] needs at least 3 vertices, got {len(p)}")
            p.setflags(write=False)
        object.__setattr__(self, "polygons", polys)
        segs = polygon_edges(polys)
        segs.setflags(write=False)
        object.__setattr__(self, "_segments", segs)
        object.__setattr__(self, "_starts", np.cumsum([0] + [len(q) for q in polys[:-1]]))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_polygons(
        cls,
        polygons: Sequence[ArrayLike],
        resolution: float = 0.05,
        margin: float = 1.0,
        name: str = "",
        bounds: Sequence[float] | None = None,
    ) -> WallMap:
        """Walls from polygons [m].

        The grid covers ``bounds = (x_min, y_min, x_max, y_max)`` [m], by default
        the polygons' bounding box plus ``margin`` [m] (beyond the grid a planner
        sees unknown space, i.e. an obstacle).
        """
        polys = [as_array(f"polygons[{k}]", p, (None, 2)) for k, p in enumerate(polygons)]
        if not polys:
            raise InputError("polygons must hold at least one polygon")
        if bounds is None:
            pts = np.vstack(polys)
            m = positive("margin", margin)
            lo, hi = pts.min(axis=0) - m, pts.max(axis=0) + m
            bounds = (lo[0], lo[1], hi[0], hi[1])
        grid = OccupancyGrid.from_polygons(polys, resolution, bounds)
        return cls(tuple(polys), grid, name)

    @classmethod
    def from_grid(cls, grid: OccupancyGrid, name: str = "", threshold: int = 50) -> WallMap:
        """Walls from an occupancy grid: polygons = occupied cells merged into rectangles.

        Unknown cells count as free for the polygons (a map's unknown outside is
        normally walled off); the grid is kept as given.
        """
        rects = grid_rectangles(grid, threshold=threshold, unknown_is_occupied=False)
        if not rects:
            raise InputError(f"map {name or grid.frame_id!r} has no occupied cell")
        return cls(tuple(rects), grid, name)

    # ------------------------------------------------------------------ derived
    @property
    def segments(self) -> FloatArray:
        """Wall edges (S, 2, 2) [m]."""
        return self._segments

    @cached_property
    def sdf(self) -> SignedDistanceField:
        """Signed distance field of the grid (unknown cells and the outside as obstacles)."""
        return SignedDistanceField.from_grid(self.grid)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` [m] of the polygons."""
        pts = np.vstack(self.polygons)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    # ------------------------------------------------------------------ geometry
    def inside(self, points: ArrayLike) -> np.ndarray:
        """Whether each point (P, 2) [m] lies inside a wall polygon, (P,) bool."""
        return _inside(
            np.asarray(points, dtype=np.float64).reshape(-1, 2), self._segments, self._starts
        )

    def clearance(self, points: ArrayLike) -> FloatArray:
        """Signed distance (P,) [m] of points (P, 2) to the walls (negative inside a wall)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        s = self._segments
        d = point_to_segment_distance(p[:, None, :], s[None, :, 0], s[None, :, 1]).min(axis=1)
        return np.asarray(np.where(self.inside(p), -d, d))

    def swept_clearance(self, start: ArrayLike, end: ArrayLike, radius: float) -> float:
        """Surface clearance [m] of a disc of ``radius`` [m] moving from ``start`` to ``end`` (2,).

        ``min over edges of dist(segment start→end, edge) − radius``; negative when
        the disc touches a wall during the move or the start lies inside a wall.
        """
        a = np.asarray(start, dtype=np.float64).reshape(1, 2)
        b = np.asarray(end, dtype=np.float64).reshape(1, 2)
        s = self._segments
        d = float(np.min(segment_segment_distance(a, b, s[:, 0], s[:, 1])))
        if bool(self.inside(a)[0]):
            return -d - float(radius)
        return d - float(radius)

    def line_of_sight(self, origin: ArrayLike, targets: ArrayLike) -> np.ndarray:
        """Whether each target (M, 2) [m] is visible from ``origin`` (2,) [m], (M,) bool.

        Visible: the segment origin→target does not cross or touch a wall edge
        (segment–segment distance > 0). A target inside a wall is not visible.
        Non-finite targets are not visible.
        """
        o = np.asarray(origin, dtype=np.float64).reshape(2)
        t = np.asarray(targets, dtype=np.float64).reshape(-1, 2)
        ok = np.all(np.isfinite(t), axis=1)
        out = np.zeros(t.shape[0], dtype=bool)
        if not ok.any():
            return out
        tt = t[ok]
        s = self._segments
        d = segment_segment_distance(
            o[None, None, :], tt[:, None, :], s[None, :, 0], s[None, :, 1]
        ).min(axis=1)
        out[ok] = (d > 1e-12) & ~self.inside(tt)
        return out

    @cached_property
    def coarse_sdf(self) -> SignedDistanceField:
        """Field of the grid coarsened to cells of at least :data:`ROUTE_RESOLUTION` [m].

        A coarse cell is occupied when any of its fine cells is (or is unknown), so
        the coarse obstacles contain the fine ones and a route that keeps a clearance
        on the coarse field keeps it on the fine one.
        """
        g = self.grid
        f = max(1, round(ROUTE_RESOLUTION / g.resolution))
        if f == 1:
            return self.sdf
        occ = g.occupied_mask()
        h, w = -(-occ.shape[0] // f) * f, -(-occ.shape[1] // f) * f
        pad = np.ones((h, w), dtype=bool)
        pad[: occ.shape[0], : occ.shape[1]] = occ
        coarse = pad.reshape(h // f, f, w // f, f).any(axis=(1, 3))
        grid = OccupancyGrid.from_mask(coarse, g.resolution * f, tuple(g.origin), g.frame_id)
        return SignedDistanceField.from_grid(grid)

    def segment_clear(self, start: ArrayLike, goal: ArrayLike, clearance: float) -> bool:
        """Whether the straight segment keeps ``clearance`` [m] from the walls (polygons, grid)."""
        a = np.asarray(start, dtype=np.float64).reshape(2)
        b = np.asarray(goal, dtype=np.float64).reshape(2)
        s = self._segments
        d = float(np.min(segment_segment_distance(a[None], b[None], s[:, 0], s[:, 1])))
        if d < clearance or bool(self.inside(a[None])[0]):
            return False
        n = max(2, int(np.ceil(np.linalg.norm(b - a) / (0.5 * self.grid.resolution))) + 1)
        t = np.linspace(0.0, 1.0, n)[:, None]
        return bool(np.all(self.sdf.values(a + t * (b - a)) >= clearance))

    def route(
        self, start: ArrayLike, goal: ArrayLike, clearance: float, *, coarse: bool = False
    ) -> FloatArray:
        """Shortest route (K, 2) [m] keeping ``clearance`` [m] (:func:`sqpnav.maps.plan_route`).

        The straight segment when it keeps the clearance; else the route on
        :attr:`sdf`, or on :attr:`coarse_sdf` with ``coarse`` (faster, a little
        longer, same guarantee).
        """
        if self.segment_clear(start, goal, clearance):
            return np.array([start, goal], dtype=np.float64).reshape(2, 2)
        sdf = self.coarse_sdf if coarse else self.sdf
        cells = np.asarray(plan_route(sdf, start, goal, clearance, simplify=False))
        return _shortcut(cells, sdf, clearance)

    def sample_free(
        self,
        rng: np.random.RandomState,
        clearance: float,
        region: tuple[float, float, float, float] | None = None,
        max_draws: int = 10_000,
    ) -> FloatArray | None:
        """A uniform point (2,) [m] of ``region`` at least ``clearance`` [m] from every wall.

        ``region = (x_min, y_min, x_max, y_max)`` (default: :attr:`bounds`);
        ``None`` when ``max_draws`` draws found none.
        """
        x0, y0, x1, y1 = region if region is not None else self.bounds
        for _ in range(max_draws):
            p = np.array(
                [x0 + (x1 - x0) * rng.random_sample(), y0 + (y1 - y0) * rng.random_sample()]
            )
            if (
                float(self.clearance(p[None])[0]) >= clearance
                and float(self.sdf.values(p)) >= clearance
            ):
                return p
        return None


def _shortcut(route: FloatArray, sdf: SignedDistanceField, clearance: float) -> FloatArray:
    """Greedy line-of-sight shortcuts of a grid route (K, 2) [m].

    From each kept vertex to the farthest later vertex whose straight segment keeps
    ``clearance`` [m] at samples every half cell (all candidates checked in one field
    evaluation).
    """
    keep = [0]
    i, k = 0, len(route)
    step = 0.5 * sdf.resolution
    while i < k - 1:
        cand = route[i + 1 :]
        length = np.linalg.norm(cand - route[i], axis=1)
        n = max(2, int(np.ceil(float(length.max()) / step)) + 1)
        t = np.linspace(0.0, 1.0, n)
        pts = route[i][None, None, :] + t[None, :, None] * (cand - route[i])[:, None, :]
        ok = np.all(sdf.values(pts) >= clearance, axis=1)
        ok[0] = True  # neighbouring cells of the route are always joined
        j = i + 1 + int(np.flatnonzero(ok)[-1])
        keep.append(j)
        i = j
    return np.asarray(route[keep])


def rectangle(x0: float, y0: float, x1: float, y1: float) -> FloatArray:
    """Axis-aligned rectangle ``[x0, x1] × [y0, y1]`` as a counter-clockwise polygon (4, 2) [m]."""
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=np.float64)
