"""The obstacle cells of a map as points with a spatial index: exact clearance, nearest cells.

:class:`ObstacleCells` keeps the centres of the *boundary* obstacle cells of a
:class:`~sqpnav.maps.SignedDistanceField` (obstacle cells with a free
4-neighbour; the field is negative exactly on the obstacle cells, the ring of
unknown cells around the map included) in a :class:`scipy.spatial.cKDTree`,
built once per map. Outside the obstacles the nearest occupied cell *square*
is always a boundary cell's, so:

* :meth:`ObstacleCells.clearance` is the exact Euclidean distance [m] from a
  point to the union of the occupied cell squares (the distance field's value,
  negative, inside them);
* :meth:`ObstacleCells.nearest` gives the nearest boundary cells of a point,
  which the static-obstacle term (:mod:`sqpnav.terms.static_obstacles`) turns
  into half-spaces.

The tree replaces a per-step crop of the map: a query touches only the cells
near the query points, whatever the map's size.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from sqpnav import kernels
from sqpnav.kernels.cells import (
    bucket_cells,
    clearance_into,
    nearest_into,
    occupied_into,
    sector_rows_into,
    warm_up_cells,
)
from sqpnav.maps.grid import OccupancyGrid
from sqpnav.maps.sdf import SignedDistanceField

__all__ = ["ObstacleCells"]

#: nearest cell centres examined first per point by the tree's :meth:`ObstacleCells.clearance`
#: (more where the nearest square's centre may lie beyond them)
_CLEARANCE_CANDIDATES = 4
#: clearance reported where there is no obstacle cell at all [m]
FAR = 1e6
#: side [m] of the buckets of the compiled clearance (:mod:`sqpnav.kernels.cells`), at least a cell
_BUCKET_SIZE = 0.25


class ObstacleCells:
    """Boundary obstacle cells of a map, indexed for nearest-cell queries.

    Parameters
    ----------
    field : SignedDistanceField or OccupancyGrid
        The map (a grid is turned into its field with
        :meth:`SignedDistanceField.from_grid`, unknown cells as obstacles).

    Attributes
    ----------
    field : SignedDistanceField
    points : ndarray, shape (P, 2)
        World coordinates [m] of the boundary cells' centres (read-only).
    half_size : float
        Half the cell side [m].
    axes : ndarray, shape (2, 2)
        The grid's unit axes ``e_u``, ``e_v`` in the world frame (rows).
    """

    def __init__(self, field: SignedDistanceField | OccupancyGrid) -> None:
        if isinstance(field, OccupancyGrid):
            field = SignedDistanceField.from_grid(field)
        if not isinstance(field, SignedDistanceField):
            raise TypeError(
                "field must be a SignedDistanceField or an OccupancyGrid, "
                f"got {type(field).__name__}"
            )
        self.field = field
        occ = field.values_grid < 0.0
        self._occupied = occ
        free = ~occ
        touches_free = np.zeros_like(occ)
        touches_free[1:, :] |= free[:-1, :]
        touches_free[:-1, :] |= free[1:, :]
        touches_free[:, 1:] |= free[:, :-1]
        touches_free[:, :-1] |= free[:, 1:]
        ii, jj = np.nonzero(occ & touches_free)
        res = field.resolution
        c, s = np.cos(field.origin[2]), np.sin(field.origin[2])
        self.axes = np.array([[c, s], [-s, c]])
        uv = np.column_stack([(jj + 0.5) * res, (ii + 0.5) * res])
        pts = field.origin[:2] + uv @ self.axes
        pts.setflags(write=False)
        self.axes.setflags(write=False)
        self.points: NDArray[np.float64] = pts
        #: :attr:`points` and one far point at index ``count`` (absent neighbours' index)
        self.padded_points = np.vstack([pts, np.full((1, 2), FAR)])
        self.padded_points.setflags(write=False)
        self.half_size = 0.5 * res
        self._aligned = bool(field.origin[2] == 0.0)
        self._tree = cKDTree(pts) if pts.shape[0] else None
        side = max(1, round(_BUCKET_SIZE / res))
        order, starts, BH, BW = bucket_cells(ii, jj, occ.shape, side)
        self._buckets = (kernels.plain(pts), order, starts, BH, BW, side * res)
        self._origin = kernels.plain(field.origin)
        self._axes = kernels.plain(self.axes)
        self._occupied_plain = np.ascontiguousarray(occ)
        self._padded_plain = kernels.plain(self.padded_points)
        warm_up_cells()  # compiled now, not in the first plan

    @property
    def count(self) -> int:
        """Number of boundary cells ``P``."""
        return int(self.points.shape[0])

    def support(self, normals: NDArray[np.float64]) -> NDArray[np.float64]:
        """``h·(|nᵀe_u| + |nᵀe_v|)`` (...,): how far a cell square reaches along ``normals``.

        ``normals`` (..., 2) are unit vectors.
        """
        a = normals if self._aligned else normals @ self.axes.T
        return np.asarray(self.half_size * np.abs(a).sum(axis=-1))

    def nearest(
        self, points: ArrayLike, k: int, radius: float
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """The ``k`` nearest boundary cells within ``radius`` [m] of each point (..., 2).

        Returns distances (..., k) [m] to the cell centres, in increasing order
        (``inf`` where fewer cells are that near), and indices (..., k) into
        :attr:`points` (``count`` where absent). Cells at equal distances come in
        increasing index order (the tree's own order among them is arbitrary).
        """
        p = np.asarray(points, dtype=np.float64)
        lead = p.shape[:-1]
        if self._tree is None:
            return np.full((*lead, k), np.inf), np.full((*lead, k), 0, dtype=np.int64)
        flat = p.reshape(-1, 2)
        if kernels.ENABLED:
            centres, order, starts, BH, BW, size = self._buckets
            d = np.empty((flat.shape[0], k))
            i = np.empty((flat.shape[0], k), dtype=np.int64)
            nearest_into(kernels.plain(flat), centres, order, starts, BH, BW, size,
                         self._origin, self._axes, self._aligned, float(radius), d,
                         i)  # fmt: skip
            return d.reshape(*lead, k), i.reshape(*lead, k)
        dq, iq = self._tree.query(flat, k=k, distance_upper_bound=radius)
        d = np.asarray(dq, dtype=np.float64).reshape(-1, k)
        i = np.asarray(iq, dtype=np.int64).reshape(-1, k)
        absent = ~(d < radius)  # the tree keeps d == radius; absent as `count`
        i[absent] = self.count
        d[absent] = np.inf
        rank = np.lexsort((i, d), axis=-1)  # ties by index
        d = np.take_along_axis(d, rank, axis=-1)
        i = np.take_along_axis(i, rank, axis=-1)
        return d.reshape(*lead, k), i.reshape(*lead, k)

    def clearance(self, points: ArrayLike) -> NDArray[np.float64]:
        """Distance (...,) [m] from points (..., 2) to the nearest occupied cell square.

        Exact outside the obstacles; inside an occupied square it is the distance
        field's (negative) value, so that it keeps pointing out of the obstacle.
        :data:`FAR` when the map has no obstacle cell.
        """
        p = np.asarray(points, dtype=np.float64)
        lead = p.shape[:-1]
        if self._tree is None:
            return np.full(lead, FAR)
        flat = p.reshape(-1, 2)
        if kernels.ENABLED:
            dist, inside = self._compiled_clearance(flat)
        else:
            dist, inside = self._tree_clearance(flat), self.occupied(flat)
        if np.any(inside):
            dist = np.where(inside, np.minimum(self.field.values(flat), 0.0), dist)
        return np.asarray(dist.reshape(lead))

    def _tree_clearance(self, flat: NDArray[np.float64]) -> NDArray[np.float64]:
        """Distance (n,) [m] from points (n, 2) to the nearest boundary cell square, by the tree.

        The nearest square's centre lies within ``best + h·√2`` of the point
        (``best`` the distance to the nearest square among the candidates, ``h``
        half a cell), so the nearest :data:`_CLEARANCE_CANDIDATES` centres are asked
        for first, and four times as many again for the points whose farthest
        candidate is still that near.
        """
        tree = self._tree
        assert tree is not None  # the callers return FAR for a map without cells
        reach = self.half_size * np.sqrt(2.0)
        n = flat.shape[0]
        best = np.empty(n)
        todo = np.arange(n)
        k = min(_CLEARANCE_CANDIDATES, self.count)
        while todo.size:
            pts = flat[todo]
            d, idx = tree.query(pts, k=k)
            d, idx = np.reshape(d, (-1, k)), np.reshape(idx, (-1, k))
            rel = pts[:, None, :] - self.points[idx]  # (n, k, 2)
            if not self._aligned:
                rel = rel @ self.axes.T  # grid-frame offsets
            gap = np.abs(rel)
            gap -= self.half_size
            np.maximum(gap, 0.0, out=gap)
            sq = np.sqrt(np.einsum("nkd,nkd->nk", gap, gap).min(axis=1))
            best[todo] = sq
            if k >= self.count:
                break
            more = d[:, -1] <= sq + reach + 1e-12
            todo = todo[more]
            k = min(4 * k, self.count)
        return best

    def sector_rows(
        self, positions: NDArray[np.float64], dist: NDArray[np.float64],
        idx: NDArray[np.int64], K: int, clearance: float,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:  # fmt: skip
        """The static term's rows (N, K, 2), (N, K) from :meth:`nearest`'s cells (compiled).

        :func:`sqpnav.kernels.cells.sector_rows_into`: per stage and direction
        sector the first (nearest) candidate, its half-space ``nᵀp ≥ nᵀo +
        support + clearance``; zeros where a sector has none. Only with
        :data:`sqpnav.kernels.ENABLED` (:class:`~sqpnav.terms.StaticObstacles`
        computes the same with numpy otherwise).
        """
        N = positions.shape[0]
        normals = np.empty((N, K, 2))
        rhs = np.empty((N, K))
        sector_rows_into(kernels.plain(positions), kernels.plain(dist),
                         kernels.plain(idx, np.int64), self._padded_plain, self.count, K,
                         self._axes, self._aligned, self.half_size, clearance, normals,
                         rhs)  # fmt: skip
        return normals, rhs

    def _compiled_clearance(
        self, flat: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Distances (n,) to the nearest boundary square and :meth:`occupied` (n,), compiled.

        :func:`sqpnav.kernels.cells.clearance_into` on points (n, 2).
        """
        centres, order, starts, BH, BW, size = self._buckets
        n = flat.shape[0]
        dist = np.empty(n)
        inside = np.empty(n, dtype=np.bool_)
        clearance_into(kernels.plain(flat), centres, order, starts, BH, BW, size, self._origin,
                       self._axes, self._aligned, self.field.resolution, self.half_size,
                       self._occupied_plain, FAR, dist, inside)  # fmt: skip
        return dist, inside

    def occupied(self, points: ArrayLike) -> NDArray[np.bool_]:
        """Whether points (..., 2) lie in an obstacle cell (off the lattice counts as one)."""
        p = np.asarray(points, dtype=np.float64)
        if kernels.ENABLED and p.ndim == 2:
            out = np.empty(p.shape[0], dtype=np.bool_)
            occupied_into(kernels.plain(p), self._origin, self._axes, self._aligned,
                          self.field.resolution, self._occupied_plain, out)  # fmt: skip
            return out
        uv = p - self.field.origin[:2]
        if not self._aligned:
            uv = uv @ self.axes.T
        ij = np.floor(uv / self.field.resolution).astype(np.int64)
        h, w = self._occupied.shape
        j, i = ij[..., 0], ij[..., 1]
        on = (i >= 0) & (i < h) & (j >= 0) & (j < w)
        return np.where(on, self._occupied[np.clip(i, 0, h - 1), np.clip(j, 0, w - 1)], True)
