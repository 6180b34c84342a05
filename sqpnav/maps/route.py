"""Global routes on an occupancy grid and a per-stage reference that follows them.

:func:`plan_route` finds the shortest 8-connected path between two points
through the cells whose signed distance to the obstacles is at least the
robot's radius (the inflated map), with :func:`scipy.sparse.csgraph.dijkstra`
on the grid graph (edge lengths ``res`` and ``res·√2``; a diagonal step is
allowed only when both cells it cuts past are free, so the route never
squeezes between two diagonal obstacle cells), then shortens it by
line-of-sight shortcuts on the same inflated map.

:class:`PathReference` turns a route (a polyline) into what a local planner
consumes each step: the robot's progress ``s`` along the path (its projection,
searched forward from the last progress so that loops and corridors running
back next to each other do not make it jump), a per-stage position reference
advancing at the reference speed, and a carrot (lookahead point) for the
terminal cost.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import dijkstra

from sqpnav._validation import as_array, nonnegative, positive, positive_int
from sqpnav.errors import InputError
from sqpnav.maps.grid import OccupancyGrid
from sqpnav.maps.sdf import SignedDistanceField

__all__ = ["NoRouteError", "PathReference", "plan_route", "shortcut"]


class NoRouteError(InputError):
    """No route exists between the two points on the inflated map."""


def _free_mask(sdf: SignedDistanceField, clearance: float) -> NDArray[np.bool_]:
    return np.asarray(sdf.values_grid >= clearance)


def _cell_world(
    sdf: SignedDistanceField, i: NDArray[np.int64], j: NDArray[np.int64]
) -> NDArray[np.float64]:
    c, s = np.cos(sdf.origin[2]), np.sin(sdf.origin[2])
    u = (j + 0.5) * sdf.resolution
    v = (i + 0.5) * sdf.resolution
    return np.stack([sdf.origin[0] + c * u - s * v, sdf.origin[1] + s * u + c * v], axis=-1)


def _nearest_cell(sdf: SignedDistanceField, p: NDArray[np.float64]) -> tuple[int, int]:
    q = sdf._to_index(p[None])[0]
    h, w = sdf.values_grid.shape
    return int(np.clip(np.round(q[1]), 0, h - 1)), int(np.clip(np.round(q[0]), 0, w - 1))


def plan_route(
    grid: OccupancyGrid | SignedDistanceField,
    start: ArrayLike,
    goal: ArrayLike,
    clearance: float,
    *,
    simplify: bool = True,
    start_escape: float = 0.0,
) -> NDArray[np.float64]:
    """Shortest route (K, 2) [m] from ``start`` (2,) to ``goal`` (2,) keeping ``clearance`` [m].

    Parameters
    ----------
    grid : OccupancyGrid or SignedDistanceField
        The map (a field is built from a grid; pass the field to reuse it).
    start, goal : (2,) arrays
        World positions [m]; the route's first and last points.
    clearance : float
        Smallest signed distance [m] to the obstacles along the route at the
        cell centres (the robot radius plus a margin).
    simplify : bool
        Remove the grid's staircase by line-of-sight shortcuts.
    start_escape : float
        [m], ≥ 0. A ``start`` closer than ``clearance`` to an obstacle but
        outside it (a robot that stopped next to a wall to let people pass) is
        joined by a straight segment to the nearest cell centre within this
        distance that keeps the clearance, and the route goes on from there
        (0: such a start raises, as before). The first segment is the only part
        of the route closer than ``clearance`` to the obstacles.

    Raises
    ------
    NoRouteError
        ``start`` or ``goal`` is closer than ``clearance`` to an obstacle (and,
        for the start, no free cell lies within ``start_escape``), or no route
        keeps it.
    """
    sdf = grid if isinstance(grid, SignedDistanceField) else SignedDistanceField.from_grid(grid)
    a = as_array("start", start, (2,))
    b = as_array("goal", goal, (2,))
    clr = nonnegative("clearance", clearance)
    escape = nonnegative("start_escape", start_escape)
    free = _free_mask(sdf, clr)
    h, w = free.shape
    entry: tuple[int, int] | None = None
    for name, p in (("start", a), ("goal", b)):
        d = float(sdf.values(p))
        if d < clr:
            if name == "start" and escape > 0.0 and d >= 0.0:
                entry = _nearest_free_cell(sdf, free, p, escape)
            if entry is None:
                raise NoRouteError(
                    f"{name} {p.tolist()} is {d:.3f} m from an obstacle, closer than "
                    f"clearance {clr}"
                )
    si, sj = _nearest_cell(sdf, a) if entry is None else entry
    gi, gj = _nearest_cell(sdf, b)
    if not (free[si, sj] and free[gi, gj]):
        raise NoRouteError(f"start or goal cell lies in the inflated obstacles (clearance {clr})")
    idx = np.arange(h * w).reshape(h, w)
    rows, cols, lens = [], [], []
    res = sdf.resolution
    for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
        i0, i1 = max(0, -di), h - max(0, di)
        j0, j1 = max(0, -dj), w - max(0, dj)
        src = free[i0:i1, j0:j1]
        dst = free[i0 + di : i1 + di, j0 + dj : j1 + dj]
        ok = src & dst
        if di and dj:  # no corner cutting past an obstacle cell
            ok &= free[i0 + di : i1 + di, j0:j1] & free[i0:i1, j0 + dj : j1 + dj]
        u = idx[i0:i1, j0:j1][ok]
        v = idx[i0 + di : i1 + di, j0 + dj : j1 + dj][ok]
        rows += [u, v]
        cols += [v, u]
        step = res * (np.sqrt(2.0) if di and dj else 1.0)
        lens += [np.full(u.size, step)] * 2
    graph = sp.csr_matrix(
        (np.concatenate(lens), (np.concatenate(rows), np.concatenate(cols))), shape=(h * w, h * w)
    )
    start_node, goal_node = int(idx[si, sj]), int(idx[gi, gj])
    dist, pred = dijkstra(graph, indices=start_node, return_predecessors=True, min_only=False)
    if not np.isfinite(dist[goal_node]):
        raise NoRouteError(f"no route from {a.tolist()} to {b.tolist()} keeps clearance {clr} m")
    nodes = [goal_node]
    while nodes[-1] != start_node:
        nodes.append(int(pred[nodes[-1]]))
    nodes.reverse()
    cells = np.array(nodes, dtype=np.int64)
    pts = _cell_world(sdf, cells // w, cells % w)
    if entry is not None:  # the start's segment to its free cell, then the cells
        route = np.vstack([a, pts[:-1], b]) if len(pts) > 1 else np.vstack([a, pts, b])
        if not simplify:
            return route
        return np.vstack([a, shortcut(route[1:], sdf, clr)])
    route = np.vstack([a, pts[1:-1], b]) if len(pts) > 2 else np.vstack([a, b])
    return shortcut(route, sdf, clr) if simplify else route


def _nearest_free_cell(
    sdf: SignedDistanceField, free: NDArray[np.bool_], p: NDArray[np.float64], radius: float
) -> tuple[int, int] | None:
    """The free cell (row, column) whose centre is nearest to ``p`` (2,) [m], within ``radius``."""
    si, sj = _nearest_cell(sdf, p)
    n = int(np.ceil(radius / sdf.resolution)) + 1
    h, w = free.shape
    i0, i1 = max(0, si - n), min(h, si + n + 1)
    j0, j1 = max(0, sj - n), min(w, sj + n + 1)
    ii, jj = np.nonzero(free[i0:i1, j0:j1])
    if ii.size == 0:
        return None
    ii, jj = ii + i0, jj + j0
    d = np.linalg.norm(_cell_world(sdf, ii, jj) - p, axis=1)
    k = int(np.argmin(d))
    if d[k] > radius:
        return None
    return int(ii[k]), int(jj[k])


def _segment_clear(
    sdf: SignedDistanceField, p: NDArray[np.float64], q: NDArray[np.float64], clearance: float
) -> bool:
    n = max(2, int(np.ceil(np.linalg.norm(q - p) / (0.25 * sdf.resolution))) + 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return bool(np.all(sdf.values(p + t * (q - p)) >= clearance))


def shortcut(route: ArrayLike, sdf: SignedDistanceField, clearance: float) -> NDArray[np.float64]:
    """Drop the vertices of ``route`` (K, 2) [m] that a segment keeping ``clearance`` skips.

    Greedy string pulling: from each kept vertex, jump to the farthest later
    vertex reachable by a segment whose sampled field values (every res/4)
    stay ≥ ``clearance``. Endpoints are kept.
    """
    r = as_array("route", route, (None, 2))
    if len(r) <= 2:
        return r
    keep = [0]
    i = 0
    while i < len(r) - 1:
        j = len(r) - 1
        while j > i + 1 and not _segment_clear(sdf, r[i], r[j], clearance):
            j -= 1
        keep.append(j)
        i = j
    return r[keep]


@dataclass
class PathReference:
    """Progress along a route and the per-stage reference a local planner tracks.

    Parameters
    ----------
    path : (K, 2) array
        Route vertices [m], K ≥ 2 (consecutive duplicates are dropped).
    search_window : float
        How far [m] ahead of (and 0.5 m behind) the last progress the
        projection searches.

    Attributes
    ----------
    progress : float
        Arc length [m] of the robot's last projection onto the path.
    length : float
        Total arc length [m].
    """

    path: NDArray[np.float64]
    search_window: float = 3.0
    progress: float = 0.0
    _s: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        p = as_array("path", self.path, (None, 2))
        keep = np.ones(len(p), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9
        p = p[keep]
        if len(p) < 2:
            raise InputError(f"path needs at least 2 distinct vertices, got {len(p)}")
        self.path = p
        self.search_window = positive("search_window", self.search_window)
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
        self._s = np.concatenate([[0.0], np.cumsum(seg)])
        self.progress = float(np.clip(nonnegative("progress", self.progress), 0.0, self.length))

    @property
    def length(self) -> float:
        """Total arc length [m]."""
        return float(self._s[-1])

    def point_at(self, s: ArrayLike) -> NDArray[np.float64]:
        """Path points (..., 2) [m] at arc lengths ``s`` (...,) [m], clamped to [0, length]."""
        sv = np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)
        x = np.interp(sv, self._s, self.path[:, 0])
        y = np.interp(sv, self._s, self.path[:, 1])
        return np.stack([x, y], axis=-1)

    def project(self, position: ArrayLike) -> float:
        """Update and return the progress [m]: the nearest path point within the search window.

        Only the part of the path between ``progress − 0.5 m`` and
        ``progress + search_window`` is searched, so the progress never jumps
        to a far part of the path that passes close by.
        """
        p = as_array("position", position, (2,))
        lo, hi = self.progress - 0.5, self.progress + self.search_window
        a, b = self.path[:-1], self.path[1:]
        d = b - a
        L2 = np.einsum("ij,ij->i", d, d)
        t = np.clip(np.einsum("ij,ij->i", p - a, d) / L2, 0.0, 1.0)
        s = self._s[:-1] + t * np.sqrt(L2)
        s = np.clip(s, lo, hi)  # restrict to the window, then re-evaluate the distance there
        foot = self.point_at(s)
        dist = np.linalg.norm(foot - p, axis=1)
        k = int(np.argmin(dist))
        self.progress = float(np.clip(s[k], 0.0, self.length))
        return self.progress

    def stage_reference(
        self, position: ArrayLike, speed: float, dt: float, horizon: int, lookahead: float = 1.0
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Per-stage reference (N, 2) [m] and carrot (2,) [m] from the robot's ``position`` (2,).

        Stage ``k = 1..N`` gets the path point at ``s + k·speed·dt``, the carrot
        is the point at ``s + N·speed·dt + lookahead`` (both clamped at the
        path's end, so near the goal they settle on it).
        """
        s0 = self.project(position)
        v = nonnegative("speed", speed)
        step = positive("dt", dt)
        n = positive_int("horizon", horizon)
        ahead = s0 + v * step * np.arange(1, n + 1)
        carrot = self.point_at(s0 + v * step * n + nonnegative("lookahead", lookahead))
        return self.point_at(ahead), carrot
